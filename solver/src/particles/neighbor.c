#include <math.h>
#include <stdlib.h>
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
    dem->nc[e]          = PetscMax(1, (PetscInt)floor(ext / (dem->amax + 0.5 * dem->lists.skin + CONTACT_MARGIN))); // cells of a_max: each particle searches a_i + a_max + skin around it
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

typedef struct {
  PetscInt64 ida, idb;
  DEMPair    pair;
} PairEntry;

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
  PetscCall(PetscFree3(l->pair, l->s, l->touch));
  PetscCall(PetscFree3(l->hit, l->sep, l->flag));
  PetscCall(PetscMalloc3(l->cappair, &l->pair, 3 * l->cappair, &l->s, l->cappair, &l->touch));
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

PetscErrorCode DEMListsBuild_Private(DEM *dem)
{
  Particles      *p   = &dem->p;
  DEMLists       *l   = &dem->lists;
  const PetscReal skin = l->skin;
  PairEntry      *ent = NULL;
  PetscInt        nent = 0, capent = 0;

  PetscFunctionBeginUser;
  PetscCall(PetscLogEventBegin(LOG_DEM_NEIGHBOR, 0, 0, 0, 0));
  PetscCall(BuildCells(dem));
  PetscCall(ReserveOwned(l, p->nlocal));
  l->nwc = 0;
  for (PetscInt i = 0; i < p->nlocal; i++) {
    const PetscReal  ai = p->radius[i], *xbi = &p->xb[3 * i];
    const PetscInt64 idi = p->id[i];
    const PetscReal  reach = ai + dem->amax + skin + CONTACT_MARGIN; // the farthest centre that can come to touch i
    PetscInt         clo[3], chi[3];

    l->wfirst[i] = l->nwc;
    for (int e = 0; e < 3; e++) {
      clo[e] = PetscMin(PetscMax((PetscInt)floor((xbi[e] - reach - dem->cell_lo[e]) / dem->cell_size[e]), 0), dem->nc[e] - 1);
      chi[e] = PetscMin(PetscMax((PetscInt)floor((xbi[e] + reach - dem->cell_lo[e]) / dem->cell_size[e]), 0), dem->nc[e] - 1);
    }
    for (PetscInt cz = clo[2]; cz <= chi[2]; cz++)
      for (PetscInt cy = clo[1]; cy <= chi[1]; cy++) {
        const PetscInt row = (cz * dem->nc[1] + cy) * dem->nc[0];
        for (PetscInt k = dem->start[row + clo[0]]; k < dem->start[row + chi[0] + 1]; k++) {
          const PetscReal *q = &dem->sorted[4 * k];
          const PetscReal  db[3] = {q[0] - xbi[0], q[1] - xbi[1], q[2] - xbi[2]}, cut = ai + q[3] + skin + CONTACT_MARGIN;
          const PetscInt   j     = dem->order[k];
          if (db[0] * db[0] + db[1] * db[1] + db[2] * db[2] >= cut * cut) continue;
          if (j >= p->n) { // a wall sphere
            PetscCall(ReserveWalls(l, l->nwc + 1));
            l->wj[l->nwc++] = j - p->n;
            continue;
          }
          {
            const PetscInt t = j < p->nlocal ? j : p->image_of[j] >= 0 ? p->image_of[j] : j; // an image of an owned particle is that particle
            PairEntry     *e;
            if (t == i) continue;                          // itself, or its own image
            if (t < p->nlocal && p->id[t] < idi) continue; // two owned particles: met from the one with the smaller id
            if (nent == capent) {
              PairEntry *q2;
              capent = PetscMax(1024, 2 * capent);
              PetscCall(PetscMalloc1(capent, &q2));
              if (nent) PetscCall(PetscArraycpy(q2, ent, nent));
              PetscCall(PetscFree(ent));
              ent = q2;
            }
            e = &ent[nent++];
            if (idi < p->id[t]) {
              e->ida    = idi;
              e->idb    = p->id[t];
              e->pair.a = i;
              e->pair.b = t;
            } else {
              e->ida    = p->id[t];
              e->idb    = idi;
              e->pair.a = t;
              e->pair.b = i;
            }
            e->pair.cut2 = (p->radius[e->pair.a] + p->radius[e->pair.b]) * (p->radius[e->pair.a] + p->radius[e->pair.b]);
          }
        }
      }
    { // this particle's wall spheres by key, each once
      PetscInt *w = &l->wj[l->wfirst[i]], nw = l->nwc - l->wfirst[i];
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
        PetscCheck(!a || dem->wall_key[w[a - 1]] != dem->wall_key[w[a]], PETSC_COMM_SELF, PETSC_ERR_PLIB, "particle %" PetscInt64_FMT " meets wall sphere %" PetscInt64_FMT " twice: the box is too small for its halo", idi, -3 - dem->wall_key[w[a]]);
        l->wtouch[l->wfirst[i] + a] = (unsigned char)FindHistory(p, i, dem->wall_key[w[a]], &l->ws[3 * (l->wfirst[i] + a)]);
      }
    }
    l->plane_touch[2 * i]     = (unsigned char)FindHistory(p, i, KEY_PLANE_UPPER, &l->plane_s[6 * i]);
    l->plane_touch[2 * i + 1] = (unsigned char)FindHistory(p, i, KEY_PLANE_LOWER, &l->plane_s[6 * i + 3]);
    for (int e = 0; e < 3; e++) l->x0[3 * i + e] = p->x[3 * i + e];
    l->im[i] = 1.0 / p->mass[i];
    l->iI[i] = 1.0 / p->inertia[i];
  }
  l->wfirst[p->nlocal] = l->nwc;

  /* the pairs in the order of (id A, id B), each once; their history from the owned one's record */
  if (nent > 1) qsort(ent, (size_t)nent, sizeof(*ent), PairEntryCompare);
  PetscCall(ReservePairs(l, nent));
  for (PetscInt q = 0; q < nent; q++) {
    const DEMPair *e = &ent[q].pair;
    const PetscInt own = e->a < p->nlocal ? e->a : e->b, other = own == e->a ? e->b : e->a;
    PetscCheck(!q || PairEntryCompare(&ent[q - 1], &ent[q]), PETSC_COMM_SELF, PETSC_ERR_PLIB, "particle %" PetscInt64_FMT " meets partner %" PetscInt64_FMT " twice: the box is too small for its halo", ent[q].ida, ent[q].idb);
    l->pair[q]  = *e;
    l->touch[q] = (unsigned char)FindHistory(p, own, p->id[other], &l->s[3 * q]);
  }
  l->npair = nent;
  PetscCall(PetscFree(ent));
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
  PetscCall(PetscFree3(l->pair, l->s, l->touch));
  PetscCall(PetscFree3(l->hit, l->sep, l->flag));
  PetscCall(PetscFree3(l->wj, l->ws, l->wtouch));
  PetscCall(PetscFree(l->wfirst));
  PetscCall(PetscFree5(l->plane_s, l->x0, l->im, l->iI, l->plane_touch));
  PetscFunctionReturn(0);
}
