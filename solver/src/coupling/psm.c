#include <math.h>
#include "psm.h"
#include "coverage.h"
#include "../log.h"

/* -psm_force_scale s (debug, default 1, not a case key): the weight B (2.8) of the nodes
   particles cover times s, so the coupling's force on fluid (2.9) and particle (2.11) is s
   times its own, momentum still balanced. The perturbation of tests/solver/test_viscosity.py;
   scaling only the force on free particles would leave a Stokes suspension's steady state as
   it is (force-free spheres). Read before the case, which refuses options nobody read. */
static PetscReal psm_force_scale = 1.0;
/* -psm_reuse_coverage false (debug): every map computes every particle's coverage afresh, the
   second code path of tests/solver/test_psm_reuse.py (the same bits either way). */
static PetscBool psm_reuse_coverage = PETSC_TRUE;

PetscErrorCode CouplingDebugOptions(void)
{
  PetscFunctionBeginUser;
  PetscCall(PetscOptionsGetReal(NULL, NULL, "-psm_force_scale", &psm_force_scale, NULL));
  PetscCall(PetscOptionsGetBool(NULL, NULL, "-psm_reuse_coverage", &psm_reuse_coverage, NULL));
  PetscFunctionReturn(0);
}

PetscErrorCode CouplingCreate(Fluid *fl, DEM *dem, PetscReal offset, PetscReal tau, PetscReal to_dem, PetscBool torque, PetscReal radius_q, PetscReal radius_r, Coupling *cp)
{
  PetscFunctionBeginUser;
  PetscCall(PetscMemzero(cp, sizeof(*cp)));
  cp->fl     = fl;
  cp->dem    = dem;
  cp->offset = offset;
  cp->tau    = tau;
  cp->to_dem = to_dem;
  cp->torque   = torque;
  cp->radius_q = radius_q;
  cp->radius_r = radius_r;
  cp->enlarged = (PetscBool)(radius_q != 0 || radius_r != 0);
  cp->force_scale = psm_force_scale;
  PetscCall(PetscCalloc1(fl->ly * fl->lz + 1, &cp->solids.row_first));
  PetscCall(PetscCalloc1(fl->lx * fl->ly * fl->lz + 1, &cp->count));
  fl->solids = &cp->solids;
  PetscFunctionReturn(0);
}

PetscErrorCode CouplingDestroy(Coupling *cp)
{
  PetscFunctionBeginUser;
  cp->fl->solids = NULL;
  PetscCall(PetscFree(cp->solids.row_first));
  PetscCall(PetscFree3(cp->solids.x, cp->solids.B, cp->solids.solid_first));
  PetscCall(PetscFree(cp->solids.solid));
  PetscCall(PetscFree(cp->count));
  PetscCall(PetscFree(cp->ent));
  PetscCall(PetscFree(cp->sorted));
  PetscCall(PetscFree(cp->ent_core));
  PetscCall(PetscFree(cp->prev));
  PetscCall(PetscFree(cp->prev_core));
  PetscCall(PetscFree(cp->rec));
  PetscCall(PetscFree(cp->prev_rec));
  PetscCall(PetscFree(cp->sorted_core));
  PetscCall(PetscFree2(cp->acc, cp->chunks));
  PetscCall(PetscFree(cp->wall_ent));
  PetscFunctionReturn(0);
}

static PetscErrorCode ReserveEntries(Coupling *cp, PetscInt need)
{
  CouplingEntry *e;

  PetscFunctionBeginUser;
  if (need <= cp->capent) PetscFunctionReturn(0);
  need = PetscMax(need, 2 * cp->capent);
  PetscCall(PetscMalloc1(need, &e));
  if (cp->nent) PetscCall(PetscArraycpy(e, cp->ent, cp->nent));
  PetscCall(PetscFree(cp->ent));
  cp->ent = e;
  if (cp->enlarged) {
    PetscReal *c;
    PetscCall(PetscMalloc1(need, &c));
    if (cp->nent) PetscCall(PetscArraycpy(c, cp->ent_core, cp->nent));
    PetscCall(PetscFree(cp->ent_core));
    cp->ent_core = c;
  }
  cp->capent = need;
  PetscFunctionReturn(0);
}

static PetscErrorCode ReserveRecords(Coupling *cp, PetscInt need)
{
  PetscFunctionBeginUser;
  if (need <= cp->caprec) PetscFunctionReturn(0);
  cp->caprec = PetscMax(need, 2 * cp->caprec);
  PetscCall(PetscFree(cp->rec));
  PetscCall(PetscMalloc1(cp->caprec, &cp->rec));
  PetscFunctionReturn(0);
}

/* A sphere's centre in the lattice frame (sphere: as CouplingEntry). */
static void SphereCentre(const Coupling *cp, PetscInt sphere, PetscReal X[3])
{
  const PetscReal *xb = sphere >= 0 ? &cp->dem->p.xb[3 * sphere] : &cp->dem->wall_xb[3 * (-1 - sphere)];

  X[0] = xb[0];
  X[1] = xb[1] + cp->offset;
  X[2] = xb[2];
}

/* The arm r from the centre of the entry's sphere to its node's centre (owned x, y, z), and the
   sphere's velocity u_s = v + w x r there. */
static void SolidAt(const Coupling *cp, const CouplingEntry *e, PetscInt x, PetscInt y, PetscInt z, PetscReal r[3], PetscReal u[3])
{
  static const PetscReal zero[3] = {0, 0, 0}; // wall spheres are at rest
  const Fluid           *fl = cp->fl;
  const PetscReal       *v  = e->sphere >= 0 ? &cp->dem->p.v[3 * e->sphere] : zero, *w = e->sphere >= 0 ? &cp->dem->p.w[3 * e->sphere] : zero;
  PetscReal              X[3];

  SphereCentre(cp, e->sphere, X);
  r[0] = x + fl->xs + 0.5 - X[0];
  r[1] = y + fl->ys + 0.5 - X[1];
  r[2] = z + fl->zs + 0.5 - X[2];
  u[0] = v[0] + w[1] * r[2] - w[2] * r[1];
  u[1] = v[1] + w[2] * r[0] - w[0] * r[2];
  u[2] = v[2] + w[0] * r[1] - w[1] * r[0];
}

/* The owned cells a sphere of radius a centred at X (lattice frame) covers (sphere: as
   CouplingEntry), and with an enlarged radius their coverage by its own radius a_core. */
static PetscErrorCode AddSphere(Coupling *cp, PetscInt sphere, const PetscReal X[3], PetscReal a, PetscReal a_core)
{
  const Fluid   *fl = cp->fl;
  const PetscInt lo[3] = {fl->xs, fl->ys, fl->zs}, hi[3] = {fl->xs + fl->lx, fl->ys + fl->ly, fl->zs + fl->lz};
  PetscInt       b[3], t[3];

  PetscFunctionBeginUser;
  for (int e = 0; e < 3; e++) {
    b[e] = PetscMax(lo[e], (PetscInt)floor(X[e] - a));
    t[e] = PetscMin(hi[e] - 1, (PetscInt)floor(X[e] + a));
    if (t[e] < b[e]) PetscFunctionReturn(0);
  }
  PetscCall(ReserveEntries(cp, cp->nent + (t[0] - b[0] + 1) * (t[1] - b[1] + 1) * (t[2] - b[2] + 1)));
  for (PetscInt k = b[2]; k <= t[2]; k++)
    for (PetscInt j = b[1]; j <= t[1]; j++) {
      /* along the row, the cells wholly inside: those whose farthest corner is within a, an
         interval found from the farthest distance across the row; the others are computed */
      const PetscReal fy = PetscMax(fabs(j - X[1]), fabs(j + 1 - X[1])), fz = PetscMax(fabs(k - X[2]), fabs(k + 1 - X[2]));
      const PetscReal ny = j > X[1] ? j - X[1] : (j + 1 < X[1] ? X[1] - j - 1 : 0), nz = k > X[2] ? k - X[2] : (k + 1 < X[2] ? X[2] - k - 1 : 0);
      const PetscReal in2 = a * a - fy * fy - fz * fz, in = in2 > 0 ? sqrt(in2) : -1, out2 = a * a - ny * ny - nz * nz;
      const PetscInt  ilo = in > 0 ? (PetscInt)ceil(X[0] - in) : 1, ihi = in > 0 ? (PetscInt)floor(X[0] + in) - 1 : 0; // [i, i + 1) inside [X - in, X + in]
      PetscInt        i0 = b[0], i1 = t[0];
      if (out2 <= 0) continue; // the row misses the sphere
      { // and the cells beyond its chord, a cell short of it for rounding
        const PetscReal half = sqrt(out2);
        i0 = PetscMax(i0, (PetscInt)floor(X[0] - half) - 1);
        i1 = PetscMin(i1, (PetscInt)floor(X[0] + half) + 1);
      }
      for (PetscInt i = i0; i <= i1; i++) {
        const PetscReal eps = i >= ilo && i <= ihi ? 1.0 : CoverageCell(X[0] - i, X[1] - j, X[2] - k, a);
        CouplingEntry  *q;
        if (eps <= 0) continue;
        q         = &cp->ent[cp->nent++];
        q->node   = ((k - fl->zs) * fl->ly + (j - fl->ys)) * fl->lx + (i - fl->xs);
        q->sphere = sphere;
        q->eps    = eps;
        if (cp->enlarged) cp->ent_core[cp->nent - 1] = a_core >= a || (eps == 1.0 && (fy * fy + fz * fz + PetscSqr(PetscMax(fabs(i - X[0]), fabs(i + 1 - X[0]))) <= a_core * a_core)) ? eps : CoverageCell(X[0] - i, X[1] - j, X[2] - k, a_core);
      }
    }
  PetscFunctionReturn(0);
}

/* Particles in increasing id (slot breaks the tie of a sphere seen twice, through a periodic
   image): their entries are made in key order. */
typedef struct {
  PetscInt64 id;
  PetscInt   slot;
} IdSlot;

static int CompareIdSlot(const void *a, const void *b)
{
  const IdSlot *p = a, *q = b;

  if (p->id != q->id) return p->id < q->id ? -1 : 1;
  return (p->slot > q->slot) - (p->slot < q->slot);
}

static int CompareWallKey(const void *a, const void *b)
{
  const PetscInt64 p = ((const IdSlot *)a)->id, q = ((const IdSlot *)b)->id;

  return (p > q) - (p < q);
}

/* The entries by node (row, then x): a stable counting sort of the walls' entries and then the
   particles', so that within a node the solids stay in key order and every sum over them runs in
   one order on any rank count. */
static PetscErrorCode SortByNode(Coupling *cp, PetscInt nodes)
{
  const PetscInt total = cp->nwall_ent + cp->nent;

  PetscFunctionBeginUser;
  if (total > cp->capsorted) {
    cp->capsorted = PetscMax(total, 2 * cp->capsorted);
    PetscCall(PetscFree(cp->sorted));
    PetscCall(PetscMalloc1(cp->capsorted, &cp->sorted));
    if (cp->enlarged) {
      PetscCall(PetscFree(cp->sorted_core));
      PetscCall(PetscMalloc1(cp->capsorted, &cp->sorted_core));
    }
  }
  PetscCall(PetscArrayzero(cp->count, nodes + 1));
  for (PetscInt q = 0; q < cp->nwall_ent; q++) cp->count[cp->wall_ent[q].node + 1]++;
  for (PetscInt q = 0; q < cp->nent; q++) cp->count[cp->ent[q].node + 1]++;
  for (PetscInt n = 0; n < nodes; n++) cp->count[n + 1] += cp->count[n];
  for (PetscInt q = 0; q < cp->nwall_ent; q++) {
    const PetscInt at = cp->count[cp->wall_ent[q].node]++;
    cp->sorted[at] = cp->wall_ent[q];
    if (cp->enlarged) cp->sorted_core[at] = cp->wall_ent[q].eps; // wall spheres keep their radius
  }
  for (PetscInt q = 0; q < cp->nent; q++) {
    const PetscInt at = cp->count[cp->ent[q].node]++;
    cp->sorted[at] = cp->ent[q];
    if (cp->enlarged) cp->sorted_core[at] = cp->ent_core[q];
  }
  cp->nsorted = total;
  PetscFunctionReturn(0);
}

/* The end of the sorted entries of the node entry q is on. */
static inline PetscInt NodeEnd(const Coupling *cp, PetscInt q)
{
  PetscInt end = q;

  while (end < cp->nsorted && cp->sorted[end].node == cp->sorted[q].node) end++;
  return end;
}

/* The covered nodes of each row from the sorted entries: the summed coverage, B (2.8), each
   solid's share and its velocity at the node (what FluidStep reads). */
static PetscErrorCode CoverNodes(Coupling *cp, PetscInt rows)
{
  const Fluid    *fl = cp->fl;
  const PetscReal th = cp->tau - 0.5;
  FluidSolids    *so = &cp->solids;

  PetscFunctionBeginUser;
  if (cp->nsorted > so->cap_solids) {
    so->cap_solids = PetscMax(cp->nsorted, 2 * so->cap_solids);
    PetscCall(PetscFree(so->solid));
    PetscCall(PetscMalloc1(so->cap_solids, &so->solid));
  }
  if (cp->nsorted + 1 > so->cap_nodes) {
    so->cap_nodes = PetscMax(cp->nsorted + 1, 2 * so->cap_nodes);
    PetscCall(PetscFree3(so->x, so->B, so->solid_first));
    PetscCall(PetscMalloc3(so->cap_nodes, &so->x, so->cap_nodes, &so->B, so->cap_nodes + 1, &so->solid_first));
  }
  so->nnodes = so->nsolids = 0;
  for (PetscInt q = 0, r = 0; r < rows; r++) {
    const PetscInt y = r % fl->ly, z = r / fl->ly;
    so->row_first[r] = so->nnodes;
    while (q < cp->nsorted && cp->sorted[q].node < (r + 1) * fl->lx) {
      const PetscInt node = cp->sorted[q].node;
      const PetscInt end  = NodeEnd(cp, q);
      const int      lone = end - q == 1;                // one solid: its share is the node's B
      const int      own  = cp->enlarged && !lone;       // solids share the node: each counts its own radius's coverage
      PetscReal      sum  = 0, e, B;
      PetscBool      particle = PETSC_FALSE; // a particle (not only wall spheres) covers the node
      for (PetscInt m = q; m < end; m++) {
        sum += own ? cp->sorted_core[m] : cp->sorted[m].eps;
        if (cp->sorted[m].sphere >= 0) particle = PETSC_TRUE;
      }
      e = PetscMin(sum, 1.0);
      B = e * th / ((1.0 - e) + th);
      if (particle) B *= cp->force_scale;
      so->x[so->nnodes]           = node - r * fl->lx;
      so->B[so->nnodes]           = B;
      so->solid_first[so->nnodes] = so->nsolids;
      for (; q < end; q++) {
        KernelSolid *s = &so->solid[so->nsolids++];
        PetscReal    arm[3];
        s->B = lone ? B : (sum > 0 ? B * (own ? cp->sorted_core[q] : cp->sorted[q].eps) / sum : 0);
        SolidAt(cp, &cp->sorted[q], node - r * fl->lx, y, z, arm, s->u);
      }
      so->nnodes++;
    }
  }
  so->row_first[rows]         = so->nnodes;
  so->solid_first[so->nnodes] = so->nsolids;
  PetscFunctionReturn(0);
}

PetscErrorCode CouplingMap(Coupling *cp)
{
  const Fluid     *fl   = cp->fl;
  const DEM       *dem  = cp->dem;
  const Particles *p    = &dem->p;
  const PetscInt   rows = fl->ly * fl->lz, nodes = rows * fl->lx;
  IdSlot          *by_id;

  PetscFunctionBeginUser;
  PetscCall(PetscLogEventBegin(LOG_PSM_COVERAGE, 0, 0, 0, 0));
  if (!cp->wall_ent) { // the wall spheres never move: their entries once, in key order, kept
    PetscCall(PetscMalloc1(dem->nwall + 1, &by_id));
    for (PetscInt k = 0; k < dem->nwall; k++) by_id[k] = (IdSlot){dem->wall_key[k], k};
    qsort(by_id, (size_t)dem->nwall, sizeof(*by_id), CompareWallKey);
    cp->nent = 0;
    for (PetscInt q = 0; q < dem->nwall; q++) {
      PetscReal X[3];
      SphereCentre(cp, -1 - by_id[q].slot, X);
      PetscCall(AddSphere(cp, -1 - by_id[q].slot, X, dem->wall_radius, dem->wall_radius));
    }
    PetscCall(PetscFree(by_id));
    cp->nwall_ent = cp->nent;
    PetscCall(PetscMalloc1(cp->nwall_ent + 1, &cp->wall_ent));
    PetscCall(PetscArraycpy(cp->wall_ent, cp->ent, cp->nwall_ent));
  }
  /* the particles' entries, in id order (wall keys are negative and come first); each at its
     quantized centre, taken from the last map where that had the same key */
  PetscCall(PetscMalloc1(p->n + 1, &by_id));
  for (PetscInt k = 0; k < p->n; k++) by_id[k] = (IdSlot){p->id[k], k};
  qsort(by_id, (size_t)p->n, sizeof(*by_id), CompareIdSlot);
  PetscCall(ReserveRecords(cp, p->n));
  cp->nent = cp->nrec = 0;
  for (PetscInt q = 0, r = 0; q < p->n; q++) {
    const PetscInt       k = by_id[q].slot;
    const PetscReal      a = p->radius[k], a_h = CouplingHydrodynamicRadius(cp, a);
    const CouplingRecord *last = NULL;
    CouplingRecord       *rec  = &cp->rec[cp->nrec++];
    *rec = (CouplingRecord){.id = p->id[k], .a = a_h, .a_core = a, .start = cp->nent};
    SphereCentre(cp, k, rec->X);
    for (int e = 0; e < 3; e++) rec->X[e] = round(rec->X[e] * COUPLING_QUANTUM) / COUPLING_QUANTUM;
    while (psm_reuse_coverage && r < cp->nprev_rec && cp->prev_rec[r].id < rec->id) r++;
    for (PetscInt t = r; psm_reuse_coverage && t < cp->nprev_rec && cp->prev_rec[t].id == rec->id && !last; t++) {
      const CouplingRecord *o = &cp->prev_rec[t];
      if (o->X[0] == rec->X[0] && o->X[1] == rec->X[1] && o->X[2] == rec->X[2] && o->a == a_h && o->a_core == a) last = o;
    }
    if (last) { // the same entries as AddSphere would make, under this map's slot
      PetscCall(ReserveEntries(cp, cp->nent + last->count));
      for (PetscInt m = 0; m < last->count; m++) {
        cp->ent[cp->nent + m]        = cp->prev[last->start + m];
        cp->ent[cp->nent + m].sphere = k;
        if (cp->enlarged) cp->ent_core[cp->nent + m] = cp->prev_core[last->start + m];
      }
      cp->nent += last->count;
      cp->spheres_reused++;
    } else PetscCall(AddSphere(cp, k, rec->X, a_h, a));
    rec->count = cp->nent - rec->start;
  }
  PetscCall(PetscFree(by_id));
  PetscCall(SortByNode(cp, nodes));
  PetscCall(CoverNodes(cp, rows));
  cp->covered_nodes = cp->solids.nnodes;
  cp->spheres_mapped += p->n;
  { // this map's particle entries and records become the last map's
    CouplingEntry  *e = cp->ent;
    PetscReal      *c = cp->ent_core;
    CouplingRecord *r = cp->rec;
    const PetscInt  cap = cp->capent, nr = cp->nrec, capr = cp->caprec;
    cp->ent = cp->prev, cp->ent_core = cp->prev_core, cp->capent = cp->capprev, cp->nent = 0;
    cp->prev = e, cp->prev_core = c, cp->capprev = cap;
    cp->rec = cp->prev_rec, cp->caprec = cp->capprev_rec, cp->nrec = 0;
    cp->prev_rec = r, cp->capprev_rec = capr, cp->nprev_rec = nr;
  }
  PetscCall(PetscLogEventEnd(LOG_PSM_COVERAGE, 0, 0, 0, 0));
  PetscFunctionReturn(0);
}

PetscErrorCode CouplingForces(Coupling *cp)
{
  Fluid             *fl  = cp->fl;
  DEM               *dem = cp->dem;
  Particles         *p   = &dem->p;
  const FluidSolids *so  = &cp->solids;
  ExactInt           tot[9] = {0};

  PetscFunctionBeginUser;
  PetscCall(PetscLogEventBegin(LOG_PSM_FORCES, 0, 0, 0, 0));
  if (p->n > cp->capacc) {
    cp->capacc = PetscMax(p->n, 2 * cp->capacc);
    PetscCall(PetscFree2(cp->acc, cp->chunks));
    PetscCall(PetscMalloc2(6 * (size_t)cp->capacc, &cp->acc, 18 * (size_t)cp->capacc, &cp->chunks));
  }
  PetscCall(PetscArrayzero(cp->acc, 6 * (size_t)p->n));
  for (PetscInt q = 0; q < so->nsolids; q++) { // solids in the order CouplingMap laid them out
    const CouplingEntry *e  = &cp->sorted[q];
    const double        *dp = so->solid[q].dp;
    if (e->sphere < 0) { // a wall sphere: a wall
      for (int d = 0; d < 3; d++) {
        fl->wall_impulse[d] -= ExactFromDouble(dp[d]);
        tot[6 + d] += ExactFromDouble(dp[d]);
      }
      continue;
    }
    {
      ExactInt *a = &cp->acc[6 * e->sphere];
      for (int d = 0; d < 3; d++) a[d] += ExactFromDouble(dp[d]);
      if (cp->torque) { // T = sum r x dp
        const PetscInt row = e->node / fl->lx;
        PetscReal      r[3], u[3];
        SolidAt(cp, e, e->node % fl->lx, row % fl->ly, row / fl->ly, r, u);
        a[3] += ExactFromDouble(r[1] * dp[2] - r[2] * dp[1]);
        a[4] += ExactFromDouble(r[2] * dp[0] - r[0] * dp[2]);
        a[5] += ExactFromDouble(r[0] * dp[1] - r[1] * dp[0]);
      }
    }
  }
  for (PetscInt k = 0; k < p->n; k++)
    for (int d = 0; d < 6; d++) ExactToPieces(cp->acc[6 * k + d], &cp->chunks[18 * k + 3 * d]);
  PetscCall(DEMReverseSum(&dem->dom, p, cp->chunks, 18));
  for (PetscInt i = 0; i < p->nlocal; i++) {
    const PetscReal Vp = CouplingInternalVolume(cp, p->radius[i]), Ip = CouplingInternalInertia(cp, p->radius[i]);
    ExactInt        F[6];
    for (int d = 0; d < 6; d++) F[d] = ExactFromPieces(&cp->chunks[18 * i + 3 * d]);
    for (int d = 0; d < 3; d++) {
      /* the internal mass: the momentum the fluid inside took to follow the particle since the
         last step, rho_f V_p (v - v_c), which the particle carries and the fluid already counts */
      const ExactInt K = dem->fixed ? 0 : ExactFromDouble(Vp * (p->v[3 * i + d] - p->vc[3 * i + d]));
      p->vc[3 * i + d] = p->v[3 * i + d];
      p->fh[3 * i + d] = dem->fixed ? 0 : ExactToDouble(F[d] + K) * cp->to_dem;
      if (dem->fixed || !cp->torque) p->th[3 * i + d] = 0;
      else { // the internal inertia: the angular momentum the fluid inside took to follow the particle's spin
        const ExactInt Kw = ExactFromDouble(Ip * (p->w[3 * i + d] - p->wc[3 * i + d]));
        p->wc[3 * i + d]  = p->w[3 * i + d];
        p->th[3 * i + d]  = ExactToDouble(F[3 + d] + Kw) * cp->to_dem;
      }
      tot[d] += F[d] + K;
      tot[6 + d] += F[d];
      if (dem->fixed) fl->wall_impulse[d] -= F[d]; // held in place: a wall
      else tot[3 + d] += F[d] + K;
    }
  }
  PetscCall(ExactAllreduce(fl->comm, tot, 9));
  for (int d = 0; d < 3; d++) {
    cp->force_total[d] = tot[d];
    cp->force_free[d]  = tot[3 + d];
    cp->exchanged[d]   = tot[6 + d];
  }
  PetscCall(PetscLogEventEnd(LOG_PSM_FORCES, 0, 0, 0, 0));
  PetscFunctionReturn(0);
}

PetscErrorCode CouplingInternalMomentum(Coupling *cp, ExactInt P[3])
{
  const Particles *p = &cp->dem->p;

  PetscFunctionBeginUser;
  for (int d = 0; d < 3; d++) P[d] = 0;
  if (!cp->dem->fixed)
    for (PetscInt i = 0; i < p->nlocal; i++) {
      const PetscReal Vp = CouplingInternalVolume(cp, p->radius[i]);
      for (int d = 0; d < 3; d++) P[d] += ExactFromDouble(Vp * p->vc[3 * i + d]);
    }
  PetscCall(ExactAllreduce(cp->fl->comm, P, 3));
  PetscFunctionReturn(0);
}

PetscErrorCode CouplingHeldMomentum(Coupling *cp, PetscInt step, PetscReal mass, PetscReal to_fluid, const PetscReal P[3], PetscReal held[3], PetscReal *scale)
{
  const DEM *dem = cp->dem;
  ExactInt   wall[3], inside[3];

  PetscFunctionBeginUser;
  for (int e = 0; e < 3; e++) wall[e] = dem->wall_impulse[e];
  PetscCall(ExactAllreduce(dem->comm, wall, 3));
  PetscCall(CouplingInternalMomentum(cp, inside));
  *scale = 0;
  for (int e = 0; e < 3; e++) {
    const PetscReal Pp = P[e] * to_fluid, J = ExactToDouble(wall[e]) * to_fluid, G = step * mass * dem->gravity[e] * to_fluid, X = ExactToDouble(cp->exchanged[e]), Pin = ExactToDouble(inside[e]);
    held[e] = Pp - J - G - X - Pin;
    *scale += fabs(Pp) + fabs(J) + fabs(G) + fabs(X) + fabs(Pin);
  }
  PetscFunctionReturn(0);
}

PetscErrorCode CouplingInitialFluid(Coupling *cp)
{
  const Fluid       *fl = cp->fl;
  const FluidSolids *so = &cp->solids;

  PetscFunctionBeginUser;
  for (PetscInt z = 0; z < fl->lz; z++)
    for (PetscInt y = 0; y < fl->ly; y++) {
      const PetscInt r = z * fl->ly + y;
      for (PetscInt k = so->row_first[r]; k < so->row_first[r + 1]; k++) {
        double u[3] = {0, 0, 0}, sum = 0;
        for (PetscInt q = so->solid_first[k]; q < so->solid_first[k + 1]; q++) {
          sum += cp->sorted[q].eps;
          for (int d = 0; d < 3; d++) u[d] += cp->sorted[q].eps * so->solid[q].u[d];
        }
        if (sum > 1) // covered twice over: the mean of the solids'
          for (int d = 0; d < 3; d++) u[d] /= sum;
        PetscCall(FluidSetInitialVelocity(cp->fl, so->x[k], y, z, u));
      }
    }
  PetscCall(FluidFinishInitialState(cp->fl));
  PetscFunctionReturn(0);
}
