#include <math.h>
#include "dem.h"

static inline void MinImage(const DEMDomain *dom, PetscReal d[3])
{
  for (int e = 0; e < 3; e++) {
    if (!dom->periodic[e]) continue;
    if (d[e] > 0.5 * dom->L[e]) d[e] -= dom->L[e];
    else if (d[e] < -0.5 * dom->L[e]) d[e] += dom->L[e];
  }
}

/* Wall spheres (DESIGN.md 4): centres on y = -a_w and y = W + a_w in a square layer whose
   spacing, close to 2 a_w, fits the periodic lengths. A rank stores those of the layers it
   borders that lie within its halo, periodic images included (they share their key). */
static PetscErrorCode DEMWallSpheres(DEM *dem)
{
  DEMDomain     *dom = &dem->dom;
  const PetscReal a  = dem->wall_radius;
  const PetscInt  nx = PetscMax(1, (PetscInt)floor(dom->L[0] / (2 * a) + 1e-9)), nz = PetscMax(1, (PetscInt)floor(dom->L[2] / (2 * a) + 1e-9));
  const PetscReal sx = dom->L[0] / nx, sz = dom->L[2] / nz;
  const PetscInt  mx = (PetscInt)ceil(dom->halo / sx) + 1, mz = (PetscInt)ceil(dom->halo / sz) + 1;
  PetscInt        cap = 0;

  PetscFunctionBeginUser;
  dem->nwall = 0;
  for (int layer = 0; layer < 2; layer++) {
    if (layer == 0 ? dom->lo[1] > 0 : dom->hi[1] < dom->L[1]) continue;
    for (PetscInt k = -mz; k < nz + mz; k++)
      for (PetscInt i = -mx; i < nx + mx; i++) {
        const PetscReal xb[3] = {(i + 0.5) * sx, layer == 0 ? -a : dom->L[1] + a, (k + 0.5) * sz};
        PetscBool       in    = PETSC_TRUE;
        for (int e = 0; e < 3; e++)
          if (xb[e] < dom->lo[e] - dom->halo || xb[e] > dom->hi[e] + dom->halo) in = PETSC_FALSE;
        if (!in) continue;
        if (dem->nwall == cap) {
          PetscInt64 *key;
          PetscReal  *x, *y;
          cap = PetscMax(256, 2 * cap);
          PetscCall(PetscMalloc3(cap, &key, 3 * cap, &x, 3 * cap, &y));
          if (dem->nwall) {
            PetscCall(PetscArraycpy(key, dem->wall_key, dem->nwall));
            PetscCall(PetscArraycpy(x, dem->wall_x, 3 * dem->nwall));
            PetscCall(PetscArraycpy(y, dem->wall_xb, 3 * dem->nwall));
          }
          PetscCall(PetscFree3(dem->wall_key, dem->wall_x, dem->wall_xb));
          dem->wall_key = key;
          dem->wall_x   = x;
          dem->wall_xb  = y;
        }
        {
          const PetscInt iw = ((i % nx) + nx) % nx, kw = ((k % nz) + nz) % nz, w = dem->nwall++;
          dem->wall_key[w] = KEY_WALL_SPHERE((layer * nz + kw) * nx + iw);
          for (int e = 0; e < 3; e++) dem->wall_xb[3 * w + e] = xb[e];
          dem->wall_x[3 * w + 0] = (iw + 0.5) * sx;
          dem->wall_x[3 * w + 1] = xb[1];
          dem->wall_x[3 * w + 2] = (kw + 0.5) * sz;
        }
      }
  }
  PetscFunctionReturn(0);
}

PetscErrorCode DEMCreate(DM da, const PetscReal L[3], DEMWalls walls, PetscReal wall_radius, PetscReal amax, DEM *dem)
{
  PetscInt M[3];

  PetscFunctionBeginUser;
  PetscCall(DMDAGetInfo(da, NULL, &M[0], &M[1], &M[2], NULL, NULL, NULL, NULL, NULL, NULL, NULL, NULL, NULL));
  PetscCall(PetscMemzero(dem, sizeof(*dem)));
  PetscCall(PetscObjectGetComm((PetscObject)da, &dem->comm));
  dem->walls       = walls;
  dem->wall_radius = walls == DEM_WALLS_SPHERES ? wall_radius : 0;
  dem->amax        = PetscMax(amax, dem->wall_radius);
  dem->substeps    = 1;
  dem->h           = 1.0;
  /* The halo: contact reach (two largest radii) plus one lattice spacing (DESIGN.md 3). */
  PetscCall(DEMDomainCreate(da, (PetscBool)(walls != DEM_WALLS_NONE), 2 * dem->amax + 1.0, 0.5 * (M[1] - L[1]), &dem->dom)); // the lattice may reach into rough walls
  for (int e = 0; e < 3; e++) PetscCheck(fabs(dem->dom.L[e] - L[e]) < 1e-9 * L[e], dem->comm, PETSC_ERR_PLIB, "DEM box and DMDA disagree");
  PetscCall(ParticlesCreate(&dem->p));
  if (walls == DEM_WALLS_SPHERES) PetscCall(DEMWallSpheres(dem));
  PetscFunctionReturn(0);
}

PetscErrorCode DEMDestroy(DEM *dem)
{
  PetscFunctionBeginUser;
  PetscCall(PetscFree3(dem->wall_key, dem->wall_x, dem->wall_xb));
  PetscCall(PetscFree3(dem->start, dem->order, dem->sorted));
  PetscCall(PetscFree(dem->cand));
  PetscCall(ParticlesDestroy(&dem->p));
  PetscCall(DEMDomainDestroy(&dem->dom));
  PetscFunctionReturn(0);
}

static PetscErrorCode BuildCells(DEM *dem)
{
  const DEMDomain *dom = &dem->dom;
  const Particles *p   = &dem->p;
  const PetscInt   n   = p->n + dem->nwall;
  PetscInt         ncell;

  PetscFunctionBeginUser;
  for (int e = 0; e < 3; e++) {
    const PetscReal ext = dom->hi[e] - dom->lo[e] + 2 * dom->halo;
    dem->nc[e]          = PetscMax(1, (PetscInt)floor(ext / (dem->amax + 1e-6))); // cells of a_max: each particle searches a_i + a_max around it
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

static void SortCandidates(DEMCandidate *c, PetscInt n)
{
  for (PetscInt i = 1; i < n; i++) {
    const DEMCandidate t = c[i];
    PetscInt           k = i - 1;
    while (k >= 0 && c[k].key > t.key) {
      c[k + 1] = c[k];
      k--;
    }
    c[k + 1] = t;
  }
}

PetscErrorCode DEMForces(DEM *dem)
{
  Particles      *p   = &dem->p;
  const DEMDomain *dom = &dem->dom;
  const PetscInt  MC      = PARTICLES_MAX_CONTACTS;
  const PetscReal zero[3] = {0, 0, 0};

  PetscFunctionBeginUser;
  PetscCall(PetscLogEventBegin(LOG_DEM_FORCE, 0, 0, 0, 0));
  PetscCall(BuildCells(dem));
  if (!dem->cand) {
    dem->ncand_cap = 4 * MC;
    PetscCall(PetscMalloc1(dem->ncand_cap, &dem->cand));
  }
  dem->stats.contacts = 0;
  dem->stats.elastic  = 0;
  for (int e = 0; e < 3; e++) dem->stats.wall_half[e] = 0;
  for (PetscInt i = 0; i < p->nlocal; i++) {
    const PetscReal  ai = p->radius[i], *xi = &p->x[3 * i], *xbi = &p->xb[3 * i];
    const PetscInt64 idi = p->id[i];
    DEMCandidate    *cand = dem->cand;
    const PetscReal  reach = ai + dem->amax + 1e-6; // the farthest centre that can touch i
    PetscInt         nc = 0, clo[3], chi[3], h = 0, nold = p->nhist[i];
    PetscReal        F[3] = {0, 0, 0}, T[3] = {0, 0, 0}, Fw[3] = {0, 0, 0}; // Fw: of the walls alone
    PetscReal        newhs[3 * PARTICLES_MAX_CONTACTS];
    PetscInt64       newkey[PARTICLES_MAX_CONTACTS];

    for (int e = 0; e < 3; e++) {
      clo[e] = PetscMin(PetscMax((PetscInt)floor((xbi[e] - reach - dem->cell_lo[e]) / dem->cell_size[e]), 0), dem->nc[e] - 1);
      chi[e] = PetscMin(PetscMax((PetscInt)floor((xbi[e] + reach - dem->cell_lo[e]) / dem->cell_size[e]), 0), dem->nc[e] - 1);
    }
    for (PetscInt cz = clo[2]; cz <= chi[2]; cz++)
      for (PetscInt cy = clo[1]; cy <= chi[1]; cy++) {
        const PetscInt row = (cz * dem->nc[1] + cy) * dem->nc[0];
        for (PetscInt k = dem->start[row + clo[0]]; k < dem->start[row + chi[0] + 1]; k++) {
          const PetscReal *q = &dem->sorted[4 * k];
          const PetscReal  db[3] = {q[0] - xbi[0], q[1] - xbi[1], q[2] - xbi[2]}, cut = ai + q[3] + 1e-6;
          if (db[0] * db[0] + db[1] * db[1] + db[2] * db[2] >= cut * cut) continue;
          {
            const PetscInt   j    = dem->order[k];
            const PetscBool  wall = (PetscBool)(j >= p->n);
            const PetscReal  aj   = q[3];
            const PetscReal *xj   = wall ? &dem->wall_x[3 * (j - p->n)] : &p->x[3 * j];
            PetscReal        d[3], r2;
            if (j == i) continue;
            /* canonical separation B - A, A the smaller id (a wall is always B) */
            if (!wall && p->id[j] < idi)
              for (int e = 0; e < 3; e++) d[e] = xi[e] - xj[e];
            else
              for (int e = 0; e < 3; e++) d[e] = xj[e] - xi[e];
            MinImage(dom, d);
            r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
            if (r2 >= (ai + aj) * (ai + aj)) continue;
            PetscCheck(nc < dem->ncand_cap - 2, PETSC_COMM_SELF, PETSC_ERR_SUP, "particle %" PetscInt64_FMT " has more than %" PetscInt_FMT " contacts", idi, dem->ncand_cap);
            cand[nc].key = wall ? dem->wall_key[j - p->n] : p->id[j];
            cand[nc].j   = j;
            for (int e = 0; e < 3; e++) cand[nc].d[e] = d[e];
            nc++;
          }
        }
      }
    if (dem->walls == DEM_WALLS_PLANES) {
      if (xi[1] < ai) {
        cand[nc].key = KEY_PLANE_LOWER;
        cand[nc].j   = -1;
        cand[nc].d[0] = 0, cand[nc].d[1] = -1, cand[nc].d[2] = 0;
        nc++;
      }
      if (dom->L[1] - xi[1] < ai) {
        cand[nc].key = KEY_PLANE_UPPER;
        cand[nc].j   = -1;
        cand[nc].d[0] = 0, cand[nc].d[1] = 1, cand[nc].d[2] = 0;
        nc++;
      }
    }
    SortCandidates(cand, nc);
    PetscCheck(nc <= MC, PETSC_COMM_SELF, PETSC_ERR_SUP, "particle %" PetscInt64_FMT " has %" PetscInt_FMT " contacts, more than the %" PetscInt_FMT " its history holds", idi, nc, MC);
    for (PetscInt k = 0; k < nc; k++) {
      const DEMCandidate *c = &cand[k];
      PetscReal           s[3] = {0, 0, 0}, Fc[3], TA[3], TB[3], energy, n[3], delta, rel;
      PetscCheck(!k || cand[k - 1].key != c->key, PETSC_COMM_SELF, PETSC_ERR_PLIB, "particle %" PetscInt64_FMT " meets partner %" PetscInt64_FMT " twice: the box is too small for its halo", idi, c->key);
      while (h < nold && p->hkey[MC * i + h] < c->key) h++; // history of a contact that goes on
      if (h < nold && p->hkey[MC * i + h] == c->key)
        for (int e = 0; e < 3; e++) s[e] = p->hs[3 * (MC * i + h) + e];
      if (c->j < 0) { // plane: A is the particle, n points into the wall
        delta = ai - (c->key == KEY_PLANE_LOWER ? xi[1] : dom->L[1] - xi[1]);
        for (int e = 0; e < 3; e++) n[e] = c->d[e];
        ContactHertzMindlin(&dem->law, ai, p->mass[i], n, delta, ai, 0, &p->v[3 * i], &p->w[3 * i], zero, zero, s, Fc, TA, TB, &energy);
        for (int e = 0; e < 3; e++) {
          F[e] -= Fc[e];
          Fw[e] -= Fc[e];
          T[e] += TA[e];
        }
        rel = delta / ai;
        dem->stats.contacts++;
        dem->stats.elastic += ExactFromDouble(energy);
      } else if (c->j >= p->n) { // wall sphere
        const PetscReal aw = dem->wall_radius, r = sqrt(c->d[0] * c->d[0] + c->d[1] * c->d[1] + c->d[2] * c->d[2]);
        for (int e = 0; e < 3; e++) n[e] = c->d[e] / r;
        delta = ai + aw - r;
        ContactHertzMindlin(&dem->law, ai * aw / (ai + aw), p->mass[i], n, delta, ai, aw, &p->v[3 * i], &p->w[3 * i], zero, zero, s, Fc, TA, TB, &energy);
        for (int e = 0; e < 3; e++) {
          F[e] -= Fc[e];
          Fw[e] -= Fc[e];
          T[e] += TA[e];
        }
        rel = delta / PetscMin(ai, aw);
        dem->stats.contacts++;
        dem->stats.elastic += ExactFromDouble(energy);
      } else { // two particles, evaluated from A, the smaller id
        const PetscInt  j = c->j;
        const PetscBool isA = (PetscBool)(idi < p->id[j]);
        const PetscInt  A = isA ? i : j, B = isA ? j : i;
        const PetscReal aA = p->radius[A], aB = p->radius[B], r = sqrt(c->d[0] * c->d[0] + c->d[1] * c->d[1] + c->d[2] * c->d[2]);
        const PetscReal mstar = p->mass[A] * p->mass[B] / (p->mass[A] + p->mass[B]);
        for (int e = 0; e < 3; e++) n[e] = c->d[e] / r;
        delta = aA + aB - r;
        ContactHertzMindlin(&dem->law, aA * aB / (aA + aB), mstar, n, delta, aA, aB, &p->v[3 * A], &p->w[3 * A], &p->v[3 * B], &p->w[3 * B], s, Fc, TA, TB, &energy);
        for (int e = 0; e < 3; e++) {
          F[e] += isA ? -Fc[e] : Fc[e];
          T[e] += isA ? TA[e] : TB[e];
        }
        rel = delta / PetscMin(aA, aB);
        if (isA) {
          dem->stats.contacts++;
          dem->stats.elastic += ExactFromDouble(energy);
        }
      }
      dem->stats.max_overlap = PetscMax(dem->stats.max_overlap, rel);
      newkey[k] = c->key;
      for (int e = 0; e < 3; e++) newhs[3 * k + e] = s[e];
    }
    p->nhist[i] = nc;
    for (PetscInt k = 0; k < nc; k++) {
      p->hkey[MC * i + k] = newkey[k];
      for (int e = 0; e < 3; e++) p->hs[3 * (MC * i + k) + e] = newhs[3 * k + e];
    }
    for (int e = 0; e < 3; e++) {
      p->f[3 * i + e] = F[e];
      p->t[3 * i + e] = T[e];
      if (Fw[e] != 0) dem->stats.wall_half[e] += ExactFromDouble(0.5 * dem->h * Fw[e]);
    }
  }
  PetscCall(PetscLogEventEnd(LOG_DEM_FORCE, 0, 0, 0, 0));
  PetscFunctionReturn(0);
}

PetscErrorCode DEMCheckExchange(DEM *dem)
{
  Particles *p = &dem->p;
  PetscReal *field;
  PetscInt64 count[2] = {p->n - p->nlocal, 0};

  PetscFunctionBeginUser;
  PetscCall(PetscCalloc1(4 * (size_t)p->n + 4, &field));
  for (PetscInt k = p->nlocal; k < p->n; k++) {
    field[4 * k] = 1;
    for (int e = 0; e < 3; e++) field[4 * k + 1 + e] = p->x[3 * k + e];
  }
  PetscCall(DEMReverseSum(&dem->dom, p, field, 4));
  for (PetscInt i = 0; i < p->nlocal; i++) {
    const PetscReal g = field[4 * i];
    PetscCheck(g == floor(g) && g >= 0, PETSC_COMM_SELF, PETSC_ERR_PLIB, "exchange check: particle %" PetscInt64_FMT " has %g ghost copies", p->id[i], (double)g);
    for (int e = 0; e < 3; e++) PetscCheck(fabs(field[4 * i + 1 + e] - g * p->x[3 * i + e]) <= 1e-12 * g * dem->dom.L[e], PETSC_COMM_SELF, PETSC_ERR_PLIB, "exchange check: the ghosts of particle %" PetscInt64_FMT " are not at its position", p->id[i]);
    count[1] += (PetscInt64)g;
  }
  PetscCallMPI(MPI_Allreduce(MPI_IN_PLACE, count, 2, MPIU_INT64, MPI_SUM, dem->comm));
  PetscCheck(count[0] == count[1], dem->comm, PETSC_ERR_PLIB, "exchange check: %" PetscInt64_FMT " ghosts stored, %" PetscInt64_FMT " counted back by their owners", count[0], count[1]);
  PetscCall(PetscFree(field));
  PetscFunctionReturn(0);
}

PetscErrorCode DEMSetUp(DEM *dem)
{
  PetscFunctionBeginUser;
  PetscCall(DEMMigrate(&dem->dom, &dem->p));
  PetscCall(DEMBorders(&dem->dom, &dem->p));
  PetscCall(DEMForces(dem));
  PetscFunctionReturn(0);
}

static void HalfKick(DEM *dem)
{
  Particles      *p  = &dem->p;
  const PetscReal hh = 0.5 * dem->h;

  for (PetscInt i = 0; i < p->nlocal; i++) {
    const PetscReal im = 1.0 / p->mass[i], iI = 1.0 / p->inertia[i];
    for (int e = 0; e < 3; e++) {
      if (dem->held_forces) { // contacts plus the force held over the step (the fluid's)
        p->v[3 * i + e] += hh * ((p->f[3 * i + e] + p->fh[3 * i + e]) * im + dem->gravity[e]);
        p->w[3 * i + e] += hh * (p->t[3 * i + e] + p->th[3 * i + e]) * iI;
      } else {
        p->v[3 * i + e] += hh * (p->f[3 * i + e] * im + dem->gravity[e]);
        p->w[3 * i + e] += hh * p->t[3 * i + e] * iI;
      }
    }
  }
}

PetscErrorCode DEMStep(DEM *dem)
{
  Particles *p = &dem->p;

  PetscFunctionBeginUser;
  for (PetscInt sub = 0; sub < dem->substeps; sub++) {
    if (!dem->fixed) {
      HalfKick(dem);
      for (int e = 0; e < 3; e++) dem->wall_impulse[e] += dem->stats.wall_half[e];
      for (PetscInt i = 0; i < p->nlocal; i++)
        for (int e = 0; e < 3; e++) p->x[3 * i + e] += dem->h * p->v[3 * i + e];
    }
    PetscCall(DEMMigrate(&dem->dom, p));
    PetscCall(DEMBorders(&dem->dom, p));
    if (dem->check_exchange) PetscCall(DEMCheckExchange(dem));
    PetscCall(DEMForces(dem));
    if (!dem->fixed) {
      HalfKick(dem);
      for (int e = 0; e < 3; e++) dem->wall_impulse[e] += dem->stats.wall_half[e];
    }
  }
  PetscFunctionReturn(0);
}

PetscErrorCode DEMGetTotals(DEM *dem, DEMTotals *t)
{
  const Particles *p = &dem->p;
  ExactInt         sum[6] = {0};
  PetscInt64       count[3];
  PetscReal        omax = dem->stats.max_overlap;

  PetscFunctionBeginUser;
  for (PetscInt i = 0; i < p->nlocal; i++) {
    const PetscReal *v = &p->v[3 * i], *w = &p->w[3 * i];
    sum[0] += ExactFromDouble(0.5 * p->mass[i] * (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]));
    sum[1] += ExactFromDouble(0.5 * p->inertia[i] * (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]));
    for (int e = 0; e < 3; e++) sum[3 + e] += ExactFromDouble(p->mass[i] * v[e]);
  }
  sum[2]   = dem->stats.elastic;
  count[0] = dem->stats.contacts;
  count[1] = dem->dom.outside;
  count[2] = p->nlocal;
  PetscCall(ExactAllreduce(dem->comm, sum, 6));
  PetscCallMPI(MPI_Allreduce(MPI_IN_PLACE, count, 3, MPIU_INT64, MPI_SUM, dem->comm));
  PetscCallMPI(MPI_Allreduce(MPI_IN_PLACE, &omax, 1, MPIU_REAL, MPI_MAX, dem->comm));
  t->kinetic    = ExactToDouble(sum[0]);
  t->rotational = ExactToDouble(sum[1]);
  t->elastic    = ExactToDouble(sum[2]);
  for (int e = 0; e < 3; e++) t->momentum[e] = ExactToDouble(sum[3 + e]);
  t->max_overlap = omax;
  t->contacts    = (PetscInt)count[0];
  t->outside     = (PetscInt)count[1];
  t->particles   = (PetscInt)count[2];
  dem->stats.max_overlap = 0; // the next row reports the largest overlap since this one
  PetscFunctionReturn(0);
}
