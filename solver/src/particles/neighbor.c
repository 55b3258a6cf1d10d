#include <math.h>
#include <stdlib.h>
#include <stdint.h>
#include "dem.h"

/* Verlet lists with a skin (LAMMPS neighbor, fix neigh/history): at a rebuild, linked cells over
   the owned box and the halo give every pair within a_i + a_j + skin that touches an owned
   particle, once; ordered by (id A, id B) so that the force pass adds each particle's contacts in
   the order of its partners' ids. The tangential history of the contacts goes into the owned
   particles' records before a rebuild (DEMStoreHistory) and comes back out of them after it, by
   the partner's key: it survives the rebuild and the migration between. */

#define CONTACT_MARGIN 1e-6 // dx: the lists look this far beyond the skin (rounding)

static PetscErrorCode BuildCells(DEM *dem)
{
  const DEMDomain *dom = &dem->dom;
  const Particles *p   = &dem->p;
  const PetscInt   n   = p->n + dem->nwall;
  PetscInt         ncell;

  PetscFunctionBeginUser;
  for (int e = 0; e < 3; e++) {
    const PetscReal ext = dom->hi[e] - dom->lo[e] + 2 * dom->halo;
    dem->nc[e]          = PetscMax(1, (PetscInt)floor(ext / (2 * dem->amax + dem->lists.skin + CONTACT_MARGIN))); // cells of the largest reach: each particle searches a_i + a_max + skin around it, 3 x 3 rows at most
    dem->cell_size[e]   = ext / dem->nc[e];
    dem->cell_lo[e]     = dom->lo[e] - dom->halo;
  }
  ncell = dem->nc[0] * dem->nc[1] * dem->nc[2];
  if (ncell + n + 1 > dem->ncap) {
    PetscCall(PetscFree3(dem->start, dem->order, dem->sorted));
    dem->ncap = 2 * (ncell + n + 1);
    PetscCall(PetscMalloc3(dem->ncap, &dem->start, dem->ncap, &dem->order, 4 * dem->ncap, &dem->sorted));
  }
  /* counting sort of the particles, then the wall spheres, by cell: each cell row is contiguous */
  for (PetscInt c = 0; c <= ncell; c++) dem->start[c] = 0;
  for (PetscInt j = 0; j < n; j++) {
    const PetscReal *xb = j < p->n ? &p->xb[3 * j] : &dem->wall_xb[3 * (j - p->n)];
    PetscInt         c[3];
    for (int e = 0; e < 3; e++) c[e] = PetscMin(PetscMax((PetscInt)floor((xb[e] - dem->cell_lo[e]) / dem->cell_size[e]), 0), dem->nc[e] - 1);
    dem->order[j] = (c[2] * dem->nc[1] + c[1]) * dem->nc[0] + c[0]; // the cell, for now
    dem->start[dem->order[j] + 1]++;
  }
  for (PetscInt c = 0; c < ncell; c++) dem->start[c + 1] += dem->start[c];
  {
    PetscInt *fill, *cell; // next free slot of each cell; the cell of each item
    PetscCall(PetscMalloc2(ncell + 1, &fill, n + 1, &cell));
    PetscCall(PetscArraycpy(cell, dem->order, n));
    PetscCall(PetscArraycpy(fill, dem->start, ncell));
    for (PetscInt j = 0; j < n; j++) {
      const PetscInt   k  = fill[cell[j]]++;
      const PetscReal *xb = j < p->n ? &p->xb[3 * j] : &dem->wall_xb[3 * (j - p->n)];
      dem->order[k]       = j;
      for (int e = 0; e < 3; e++) dem->sorted[4 * k + e] = xb[e];
      dem->sorted[4 * k + 3] = j < p->n ? p->radius[j] : dem->wall_radius;
    }
    PetscCall(PetscFree2(fill, cell));
  }
  PetscFunctionReturn(0);
}

typedef DEMPairEntry PairEntry;
typedef DEMSortKey   SortKey;

static int PairEntryCompare(const void *x, const void *y)
{
  const PairEntry *a = (const PairEntry *)x, *b = (const PairEntry *)y;

  if (a->ida != b->ida) return a->ida < b->ida ? -1 : 1;
  if (a->idb != b->idb) return a->idb < b->idb ? -1 : 1;
  return 0;
}

/* The history of owned particle i with partner key, from its record (sorted by key). */
static PetscBool FindHistory(const Particles *p, PetscInt i, PetscInt64 key, PetscReal s[3])
{
  const PetscInt MC = PARTICLES_MAX_CONTACTS;
  PetscInt       lo = 0, hi = p->nhist[i];

  while (lo < hi) {
    const PetscInt mid = (lo + hi) / 2;
    if (p->hkey[MC * i + mid] < key) lo = mid + 1;
    else hi = mid;
  }
  if (lo < p->nhist[i] && p->hkey[MC * i + lo] == key) {
    for (int e = 0; e < 3; e++) s[e] = p->hs[3 * (MC * i + lo) + e];
    return PETSC_TRUE;
  }
  s[0] = s[1] = s[2] = 0;
  return PETSC_FALSE;
}

static PetscErrorCode ReserveOwned(DEMLists *l, PetscInt n)
{
  PetscFunctionBeginUser;
  if (n + 1 <= l->capown) PetscFunctionReturn(0);
  l->capown = PetscMax(n + 1, 2 * l->capown);
  PetscCall(PetscFree(l->wfirst));
  PetscCall(PetscFree5(l->plane_s, l->x0, l->im, l->iI, l->plane_touch));
  PetscCall(PetscMalloc1(l->capown + 1, &l->wfirst));
  PetscCall(PetscMalloc5(6 * l->capown, &l->plane_s, 3 * l->capown, &l->x0, l->capown, &l->im, l->capown, &l->iI, 2 * l->capown, &l->plane_touch));
  PetscFunctionReturn(0);
}

static PetscErrorCode ReservePairs(DEMLists *l, PetscInt n)
{
  PetscFunctionBeginUser;
  if (n + 1 <= l->cappair) PetscFunctionReturn(0);
  l->cappair = PetscMax(n + 1, 2 * l->cappair);
  PetscCall(PetscFree4(l->pair, l->s, l->touch, l->pc));
  PetscCall(PetscFree3(l->hit, l->sep, l->flag));
  PetscCall(PetscMalloc4(l->cappair, &l->pair, 3 * l->cappair, &l->s, l->cappair, &l->touch, 3 * l->cappair, &l->pc));
  PetscCall(PetscMalloc3(l->cappair + 1, &l->hit, 4 * (l->cappair + 1), &l->sep, l->cappair + 1, &l->flag));
  PetscFunctionReturn(0);
}

static PetscErrorCode ReserveWalls(DEMLists *l, PetscInt n)
{
  PetscInt      *wj;
  PetscReal     *ws;
  unsigned char *wt;

  PetscFunctionBeginUser;
  if (n + 1 <= l->capwc) PetscFunctionReturn(0);
  l->capwc = PetscMax(n + 1, 2 * l->capwc);
  PetscCall(PetscMalloc3(l->capwc, &wj, 3 * l->capwc, &ws, l->capwc, &wt));
  if (l->nwc) { // the list grows while it is built
    PetscCall(PetscArraycpy(wj, l->wj, l->nwc));
    PetscCall(PetscArraycpy(ws, l->ws, 3 * l->nwc));
    PetscCall(PetscArraycpy(wt, l->wtouch, l->nwc));
  }
  PetscCall(PetscFree3(l->wj, l->ws, l->wtouch));
  l->wj     = wj;
  l->ws     = ws;
  l->wtouch = wt;
  PetscFunctionReturn(0);
}

/* Grow a buffer of n items of size bytes, keeping the first keep of them. */
static PetscErrorCode Grow(void **buf, PetscInt *cap, PetscInt need, size_t size, PetscInt keep)
{
  void *q;

  PetscFunctionBeginUser;
  if (need <= *cap) PetscFunctionReturn(0);
  *cap = PetscMax(need, 2 * *cap);
  PetscCall(PetscMalloc((size_t)*cap * size, &q));
  if (keep) PetscCall(PetscMemcpy(q, *buf, (size_t)keep * size));
  PetscCall(PetscFree(*buf));
  *buf = q;
  PetscFunctionReturn(0);
}

/* The pair entries in the order of (id A, id B): a radix sort of 64-bit keys (ids below 2^32),
   bytes that no key varies in skipped; qsort otherwise. */
static PetscErrorCode SortEntries(DEMLists *l, PetscInt n)
{
  PairEntry *e = l->ent;
  uint64_t   all_or = 0, all_and = ~(uint64_t)0;
  PetscBool  small = PETSC_TRUE;

  PetscFunctionBeginUser;
  for (PetscInt q = 0; q < n && small; q++)
    if (e[q].ida < 0 || e[q].idb < 0 || e[q].ida >= ((PetscInt64)1 << 32) || e[q].idb >= ((PetscInt64)1 << 32)) small = PETSC_FALSE;
  if (!small) {
    if (n > 1) qsort(e, (size_t)n, sizeof(*e), PairEntryCompare);
    PetscFunctionReturn(0);
  }
  PetscCall(Grow((void **)&l->key, &l->capkey, 2 * n + 2, sizeof(*l->key), 0));
  {
    SortKey *a = l->key, *b = l->key + n + 1;
    PetscCall(Grow((void **)&l->ent2, &l->capent2, n + 1, sizeof(*l->ent2), 0));
    for (PetscInt q = 0; q < n; q++) {
      a[q].key = (uint64_t)e[q].ida << 32 | (uint64_t)e[q].idb;
      a[q].at  = q;
      all_or |= a[q].key;
      all_and &= a[q].key;
    }
    for (int byte = 0; byte < 8; byte++) {
      const int shift = 8 * byte;
      PetscInt  count[257];
      SortKey  *t;
      if (!(((all_or ^ all_and) >> shift) & 0xff)) continue; // every key has this byte alike
      PetscCall(PetscArrayzero(count, 257));
      for (PetscInt q = 0; q < n; q++) count[((a[q].key >> shift) & 0xff) + 1]++;
      for (int d = 0; d < 256; d++) count[d + 1] += count[d];
      for (PetscInt q = 0; q < n; q++) b[count[(a[q].key >> shift) & 0xff]++] = a[q];
      t = a;
      a = b;
      b = t;
    }
    for (PetscInt q = 0; q < n; q++) l->ent2[q] = e[a[q].at];
    PetscCall(PetscArraycpy(e, l->ent2, n));
  }
  PetscFunctionReturn(0);
}

/* The partners owned particle i can come to touch before the next rebuild, from the cells within
   its reach: pairs into l->ent (*nent of them), wall spheres into l->wh (*nwh). */
static PetscErrorCode SearchPartners(DEM *dem, PetscInt i, PetscInt *nent, PetscInt *nwh)
{
  Particles                 *p   = &dem->p;
  DEMLists                  *l   = &dem->lists;
  const PetscReal            skin = l->skin;
  const PetscInt             nlocal = p->nlocal, nstored = p->n;
  const PetscReal *restrict  sorted = dem->sorted, *restrict radius = p->radius;
  const PetscInt64 *restrict id = p->id;
  const PetscInt *restrict   image_of = p->image_of;
  const PetscReal            ai = radius[i], *xbi = &p->xb[3 * i];
  const PetscInt64           idi = id[i];
  const PetscReal            reach = ai + dem->amax + skin + CONTACT_MARGIN; // the farthest centre that can come to touch i
  PetscInt                   clo[3], chi[3];

  PetscFunctionBeginUser;
  for (int e = 0; e < 3; e++) {
    clo[e] = PetscMin(PetscMax((PetscInt)floor((xbi[e] - reach - dem->cell_lo[e]) / dem->cell_size[e]), 0), dem->nc[e] - 1);
    chi[e] = PetscMin(PetscMax((PetscInt)floor((xbi[e] + reach - dem->cell_lo[e]) / dem->cell_size[e]), 0), dem->nc[e] - 1);
  }
  for (PetscInt cz = clo[2]; cz <= chi[2]; cz++)
    for (PetscInt cy = clo[1]; cy <= chi[1]; cy++) {
      const PetscInt row = (cz * dem->nc[1] + cy) * dem->nc[0], end = dem->start[row + chi[0] + 1];
      for (PetscInt k = dem->start[row + clo[0]]; k < end; k++) {
        const PetscReal *q = &sorted[4 * k];
        const PetscReal  db0 = q[0] - xbi[0], db1 = q[1] - xbi[1], db2 = q[2] - xbi[2], cut = ai + q[3] + skin + CONTACT_MARGIN;
        const PetscInt   j   = dem->order[k];
        PetscInt         t;
        PairEntry       *e;
        if (db0 * db0 + db1 * db1 + db2 * db2 >= cut * cut) continue;
        if (j >= nstored) { // a wall sphere
          PetscCall(Grow((void **)&l->wh, &l->capwh, 2 * (*nwh + 1), sizeof(*l->wh), 2 * *nwh));
          l->wh[2 * *nwh]     = i;
          l->wh[2 * *nwh + 1] = j - nstored;
          (*nwh)++;
          continue;
        }
        t = j < nlocal ? j : image_of[j] >= 0 ? image_of[j] : j; // an image of an owned particle is that particle
        if (t == i) continue;                                      // itself, or its own image
        if (t < nlocal && id[t] < idi) continue;                   // two owned particles: met from the one with the smaller id
        PetscCall(Grow((void **)&l->ent, &l->capent, *nent + 1, sizeof(*l->ent), *nent));
        e = &l->ent[(*nent)++];
        if (idi < id[t]) {
          e->ida    = idi;
          e->idb    = id[t];
          e->pair.a = i;
          e->pair.b = t;
        } else {
          e->ida    = id[t];
          e->idb    = idi;
          e->pair.a = t;
          e->pair.b = i;
        }
        e->pair.cut2 = (radius[e->pair.a] + radius[e->pair.b]) * (radius[e->pair.a] + radius[e->pair.b]);
      }
    }
  PetscFunctionReturn(0);
}

/* Each owned particle's nwh wall spheres (l->wh) by key, each once, with their history; its
   planes' history; and what the step reads of it (its place at the rebuild, 1/m, 1/I). */
static PetscErrorCode WallLists(DEM *dem, PetscInt nwh)
{
  Particles     *p      = &dem->p;
  DEMLists      *l      = &dem->lists;
  const PetscInt nlocal = p->nlocal;
  PetscInt      *fill;

  PetscFunctionBeginUser;
  l->nwc = 0;
  PetscCall(ReserveWalls(l, nwh));
  for (PetscInt i = 0; i <= nlocal; i++) l->wfirst[i] = 0;
  for (PetscInt h = 0; h < nwh; h++) l->wfirst[l->wh[2 * h] + 1]++;
  for (PetscInt i = 0; i < nlocal; i++) l->wfirst[i + 1] += l->wfirst[i];
  l->nwc = nwh;
  PetscCall(PetscMalloc1(nlocal + 1, &fill));
  PetscCall(PetscArraycpy(fill, l->wfirst, nlocal + 1));
  for (PetscInt h = 0; h < nwh; h++) l->wj[fill[l->wh[2 * h]]++] = l->wh[2 * h + 1];
  PetscCall(PetscFree(fill));
  for (PetscInt i = 0; i < nlocal; i++) {
    PetscInt *w = &l->wj[l->wfirst[i]], nw = l->wfirst[i + 1] - l->wfirst[i];
    for (PetscInt a = 1; a < nw; a++) {
      const PetscInt t = w[a];
      PetscInt       b = a - 1;
      while (b >= 0 && dem->wall_key[w[b]] > dem->wall_key[t]) {
        w[b + 1] = w[b];
        b--;
      }
      w[b + 1] = t;
    }
    for (PetscInt a = 0; a < nw; a++) {
      PetscCheck(!a || dem->wall_key[w[a - 1]] != dem->wall_key[w[a]], PETSC_COMM_SELF, PETSC_ERR_PLIB, "particle %" PetscInt64_FMT " meets wall sphere %" PetscInt64_FMT " twice: the box is too small for its halo", p->id[i], -3 - dem->wall_key[w[a]]);
      l->wtouch[l->wfirst[i] + a] = (unsigned char)FindHistory(p, i, dem->wall_key[w[a]], &l->ws[3 * (l->wfirst[i] + a)]);
    }
    l->plane_touch[2 * i]     = (unsigned char)FindHistory(p, i, KEY_PLANE_UPPER, &l->plane_s[6 * i]);
    l->plane_touch[2 * i + 1] = (unsigned char)FindHistory(p, i, KEY_PLANE_LOWER, &l->plane_s[6 * i + 3]);
    for (int e = 0; e < 3; e++) l->x0[3 * i + e] = p->x[3 * i + e];
    l->im[i] = 1.0 / p->mass[i];
    l->iI[i] = 1.0 / p->inertia[i];
  }
  PetscFunctionReturn(0);
}

/* The nent pairs (l->ent) in the order of (id A, id B), each once, with their history from the
   owned one's record and the contact law's constants. */
static PetscErrorCode PairList(DEM *dem, PetscInt nent)
{
  Particles      *p      = &dem->p;
  DEMLists       *l      = &dem->lists;
  const PetscInt  nlocal = p->nlocal;
  const PetscReal *radius = p->radius;

  PetscFunctionBeginUser;
  PetscCall(SortEntries(l, nent));
  PetscCall(ReservePairs(l, nent));
  for (PetscInt q = 0; q < nent; q++) {
    const DEMPair *e = &l->ent[q].pair;
    const PetscInt own = e->a < nlocal ? e->a : e->b, other = own == e->a ? e->b : e->a;
    PetscCheck(!q || PairEntryCompare(&l->ent[q - 1], &l->ent[q]), PETSC_COMM_SELF, PETSC_ERR_PLIB, "particle %" PetscInt64_FMT " meets partner %" PetscInt64_FMT " twice: the box is too small for its halo", l->ent[q].ida, l->ent[q].idb);
    l->pair[q]       = *e;
    l->touch[q]      = (unsigned char)FindHistory(p, own, p->id[other], &l->s[3 * q]);
    l->pc[3 * q]     = radius[e->a];
    l->pc[3 * q + 1] = radius[e->b];
    l->pc[3 * q + 2] = p->mass[e->a] * p->mass[e->b] / (p->mass[e->a] + p->mass[e->b]);
  }
  l->npair = nent;
  PetscFunctionReturn(0);
}

PetscErrorCode DEMListsBuild_Private(DEM *dem)
{
  DEMLists      *l      = &dem->lists;
  const PetscInt nlocal = dem->p.nlocal, nitems = dem->p.n + dem->nwall;
  PetscInt       nent = 0, nwh = 0;

  PetscFunctionBeginUser;
  PetscCall(PetscLogEventBegin(LOG_DEM_NEIGHBOR, 0, 0, 0, 0));
  PetscCall(BuildCells(dem));
  PetscCall(ReserveOwned(l, nlocal));
  for (PetscInt item = 0; item < nitems; item++) { // the owned particles in the order of the cells, so that the rows they search are near in memory
    const PetscInt i = dem->order[item];
    if (i < nlocal) PetscCall(SearchPartners(dem, i, &nent, &nwh));
  }
  PetscCall(WallLists(dem, nwh));
  PetscCall(PairList(dem, nent));
  l->valid = PETSC_TRUE;
  l->rebuilds++;
  PetscCall(PetscLogEventEnd(LOG_DEM_NEIGHBOR, 0, 0, 0, 0));
  PetscFunctionReturn(0);
}

static inline PetscErrorCode Append(Particles *p, PetscInt i, PetscInt64 key, const PetscReal s[3])
{
  const PetscInt MC = PARTICLES_MAX_CONTACTS, k = p->nhist[i];

  PetscFunctionBeginUser;
  PetscCheck(k < MC, PETSC_COMM_SELF, PETSC_ERR_SUP, "particle %" PetscInt64_FMT " has more than the %" PetscInt_FMT " contacts its history holds", p->id[i], MC);
  p->hkey[MC * i + k] = key;
  for (int e = 0; e < 3; e++) p->hs[3 * (MC * i + k) + e] = s[e];
  p->nhist[i] = k + 1;
  PetscFunctionReturn(0);
}

/* Each owned particle's contacts of the last force evaluation into its record, sorted by key: the
   walls (negative keys: spheres, then the upper plane, then the lower), then the pairs, which come
   in the order of the partner's id. */
PetscErrorCode DEMStoreHistory(DEM *dem)
{
  Particles      *p = &dem->p;
  const DEMLists *l = &dem->lists;

  PetscFunctionBeginUser;
  if (!l->valid) PetscFunctionReturn(0); // the records hold it (set up, or read back)
  for (PetscInt i = 0; i < p->nlocal; i++) {
    p->nhist[i] = 0;
    for (PetscInt c = l->wfirst[i]; c < l->wfirst[i + 1]; c++)
      if (l->wtouch[c]) PetscCall(Append(p, i, dem->wall_key[l->wj[c]], &l->ws[3 * c]));
    if (l->plane_touch[2 * i]) PetscCall(Append(p, i, KEY_PLANE_UPPER, &l->plane_s[6 * i]));
    if (l->plane_touch[2 * i + 1]) PetscCall(Append(p, i, KEY_PLANE_LOWER, &l->plane_s[6 * i + 3]));
  }
  for (PetscInt q = 0; q < l->npair; q++) {
    const DEMPair *e = &l->pair[q];
    if (!l->touch[q]) continue;
    if (e->a < p->nlocal) PetscCall(Append(p, e->a, p->id[e->b], &l->s[3 * q]));
    if (e->b < p->nlocal) PetscCall(Append(p, e->b, p->id[e->a], &l->s[3 * q]));
  }
  PetscFunctionReturn(0);
}

PetscErrorCode DEMListsDestroy_Private(DEMLists *l)
{
  PetscFunctionBeginUser;
  PetscCall(PetscFree(l->ent));
  PetscCall(PetscFree(l->ent2));
  PetscCall(PetscFree(l->key));
  PetscCall(PetscFree(l->wh));
  PetscCall(PetscFree4(l->pair, l->s, l->touch, l->pc));
  PetscCall(PetscFree3(l->hit, l->sep, l->flag));
  PetscCall(PetscFree3(l->wj, l->ws, l->wtouch));
  PetscCall(PetscFree(l->wfirst));
  PetscCall(PetscFree5(l->plane_s, l->x0, l->im, l->iI, l->plane_touch));
  PetscFunctionReturn(0);
}
