#include <math.h>
#include <stdlib.h>
#include <sys/mman.h>
#include "fluid.h"
#include "lattice.h"
#include "../log.h"
#include "../decomposition.h"

/* The state at t = 0 of row (y, z): each node at rest density with its initial velocity, the
   row's u0 (rest, or a shear wave) or what FluidSetInitialVelocity gave it. Stored post-collision,
   as the first step expects: the equilibrium of the raw momentum u - F/2 (so that the physical
   velocity is u), collided once in place, without streaming (the node-local half of the AA
   pattern, FluidStep). Then step n sees exactly n force impulses, and the row sums hold the
   initial moments. */
static void CollideInitialRow(Fluid *fl, PetscInt y, PetscInt z)
{
  const size_t n = FLUID_NODE(fl, 0, y, z);
  double       feq[LATTICE_Q];

  for (PetscInt x = 0; x < fl->lx; x++) {
    const double *node = fl->initial ? &fl->initial[4 * ((z * fl->ly + y) * fl->lx + x)] : NULL;
    const double *own  = node && node[3] ? node : NULL; // a velocity FluidSetInitialVelocity gave
    const double  u[3] = {own ? own[0] : fl->u0[y], own ? own[1] : 0.0, own ? own[2] : 0.0};
    const double  v[3] = {u[0] - 0.5 * fl->kp.force[0], u[1] - 0.5 * fl->kp.force[1], u[2] - 0.5 * fl->kp.force[2]};
    KernelEquilibrium(0.0, v, feq);
    for (int i = 0; i < LATTICE_Q; i++) fl->f[i * fl->slab + n + x] = feq[i];
  }
  if (fl->forced) KernelCollideStreamRow_BGKForced(fl->f + n, fl->read[1], fl->write[1], fl->lx, &fl->kp, &fl->scratch, &fl->rows[z * fl->ly + y]);
  else KernelCollideStreamRow_BGK(fl->f + n, fl->read[1], fl->write[1], fl->lx, &fl->kp, &fl->scratch, &fl->rows[z * fl->ly + y]);
}

static PetscErrorCode FluidInitialState(Fluid *fl)
{
  PetscFunctionBeginUser;
  for (PetscInt z = 0; z < fl->lz; z++)
    for (PetscInt y = 0; y < fl->ly; y++) CollideInitialRow(fl, y, z);
  KernelStreamFence();
  fl->phase = 0;
  PetscFunctionReturn(0);
}

/* The populations are 27 streams through memory at once; on 4 KiB pages the TLB misses cost
   about a fifth of the step here, so ask for transparent huge pages (2 MiB aligned). */
static PetscErrorCode AllocatePopulations(size_t count, double **f)
{
  const size_t huge = (size_t)2 << 20, bytes = (count * sizeof(double) + huge - 1) / huge * huge;
  void        *p;

  PetscFunctionBeginUser;
  PetscCheck(!posix_memalign(&p, huge, bytes), PETSC_COMM_SELF, PETSC_ERR_MEM, "cannot allocate %.3g GB for the populations", (double)bytes / 1e9);
#ifdef MADV_HUGEPAGE
  (void)madvise(p, bytes, MADV_HUGEPAGE); // advice only: fine if refused
#endif
  memset(p, 0, bytes);
  *f = (double *)p;
  PetscFunctionReturn(0);
}

PetscErrorCode FluidCreate(MPI_Comm comm, const FluidParams *p, Fluid *fl)
{
  const PetscMPIInt *nb;
  const DMBoundaryType by = p->walls ? DM_BOUNDARY_NONE : DM_BOUNDARY_PERIODIC;

  PetscFunctionBeginUser;
  PetscCall(PetscMemzero(fl, sizeof(*fl)));
  fl->comm = comm;
  fl->nx   = p->nodes[0];
  fl->ny   = p->nodes[1];
  fl->nz   = p->nodes[2];
  PetscCallMPI(MPI_Comm_rank(comm, &fl->rank));
  /* x splits at chunk edges only (decomposition.h), so the kernel's row sums do not depend on the
     grid. */
  PetscCall(DecompositionCreateDMDA(comm, by, p->nodes[0], p->nodes[1], p->nodes[2], p->split, &fl->da));
  PetscCall(DMSetFromOptions(fl->da));
  PetscCall(DMSetUp(fl->da));
  PetscCall(DMDAGetCorners(fl->da, &fl->xs, &fl->ys, &fl->zs, &fl->lx, &fl->ly, &fl->lz));
  PetscCall(DMDAGetNeighbors(fl->da, &nb));
  for (int d = 0; d < 3; d++)
    for (int s = 0; s < 2; s++) {
      const int   o[3] = {d == 0 ? 2 * s - 1 : 0, d == 1 ? 2 * s - 1 : 0, d == 2 ? 2 * s - 1 : 0};
      PetscMPIInt r    = nb[(o[2] + 1) * 9 + (o[1] + 1) * 3 + (o[0] + 1)];
      fl->neighbour[d][s] = r < 0 ? MPI_PROC_NULL : r;
    }
  fl->split_x    = (PetscBool)(p->split[0] > 1);
  fl->wall_lower = (PetscBool)(p->walls && fl->ys == 0);
  fl->wall_upper = (PetscBool)(p->walls && fl->ys + fl->ly == fl->ny);
  if (fl->wall_lower) fl->neighbour[1][0] = MPI_PROC_NULL;
  if (fl->wall_upper) fl->neighbour[1][1] = MPI_PROC_NULL;

  fl->gx   = (fl->lx + FLUID_XPAD + 1 + FLUID_XPAD - 1) / FLUID_XPAD * FLUID_XPAD; // pad, owned row, ghost
  fl->gy   = fl->ly + 2;
  fl->gz   = fl->lz + 2;
  fl->slab = (size_t)fl->gx * fl->gy * fl->gz;
  for (int i = 0; i < LATTICE_Q; i++) { // the two halves of the AA pattern (FluidStep)
    const ptrdiff_t c = (ptrdiff_t)LATTICE_C[i][0] + (ptrdiff_t)LATTICE_C[i][1] * fl->gx + (ptrdiff_t)LATTICE_C[i][2] * fl->gx * fl->gy;
    fl->read[0][i]    = (ptrdiff_t)(LATTICE_OPP[i] * fl->slab) - c;
    fl->write[0][i]   = (ptrdiff_t)(i * fl->slab) + c;
    fl->read[1][i]    = (ptrdiff_t)(i * fl->slab);
    fl->write[1][i]   = (ptrdiff_t)(LATTICE_OPP[i] * fl->slab);
  }
  PetscCall(AllocatePopulations(LATTICE_Q * fl->slab, &fl->f));
  PetscCall(PetscMalloc6(fl->lx, &fl->scratch.rho, fl->lx, &fl->scratch.ux, fl->lx, &fl->scratch.j[0], fl->lx, &fl->scratch.j[1], fl->lx, &fl->scratch.j[2], fl->lx, &fl->scratch.usq));
  { // a covered row's solids, one block of arrays, zero: no solids (kernels.h)
    double *block;
    PetscCall(PetscCalloc1(KERNEL_ROW_SOLIDS * (size_t)fl->lx, &block));
    KernelRowSolidsLayout(&fl->scratch.solids, block, (size_t)fl->lx);
  }
  PetscCall(PetscCalloc1(fl->ly * fl->lz, &fl->rows));
  fl->buffer_len = 9 * (size_t)PetscMax(fl->gy * fl->gz, PetscMax(fl->gx * fl->gz, fl->gx * fl->gy));
  for (int k = 0; k < 2; k++) PetscCall(PetscMalloc1(fl->buffer_len, &fl->buffer[k]));

  fl->forced      = p->forced;
  fl->kp.omega    = 1.0 / p->tau;
  fl->kp.force[0] = p->force;

  PetscCall(PetscMalloc1(fl->ly, &fl->u0));
  for (PetscInt y = 0; y < fl->ly; y++) fl->u0[y] = p->shear_wave ? p->amplitude * sin(2.0 * PETSC_PI * p->wavenumber * (fl->ys + y + 0.5) / p->rows) : 0.0;
  PetscCall(FluidInitialState(fl));
  PetscFunctionReturn(0);
}

/* The halo of the AA pattern. Before a step of half 0, which reads population i of the nodes next
   to a face from across it (at x - c_i), each face's ghost plane is filled with the neighbour's
   owned plane (Fill). That step stores the nodes' new populations across the face too (at
   x + c_i), into the ghost plane, so before the step of half 1 these are sent back to the
   neighbour that owns them (Fold). Either way one plane of the 9 populations crossing the face
   goes each way, as for a two-array pull. */
typedef enum { HALO_FILL, HALO_FOLD } HaloKind;

/* One face exchange across face s of dimension d: the populations i with c_i[d] pointing out
   through the face, from the plane `from` of this rank to the plane `to` of the neighbour beyond
   (Fill: the owned plane next to the face into the ghost plane on the neighbour's far side;
   Fold: the ghost plane beyond the face into the neighbour's owned plane). Fills go x, y, z, each
   spanning the ghosts of those before it, so edges and corners follow; folds go z, y, x, each
   spanning the ghosts of those still to come (but not a wall's ghost rows, which the wall turns
   back, Wall). Where x is not split, the kernel wraps each row itself (kernels.h): x
   takes no exchange, and the folds span no x ghosts. */
static PetscErrorCode ExchangeFace(Fluid *fl, HaloKind kind, int d, int s)
{
  double        *f = fl->f, *send = fl->buffer[0], *recv = fl->buffer[1];
  const PetscInt l[3] = {fl->lx, fl->ly, fl->lz};
  const int      dir = 2 * s - 1; // +1: towards the upper neighbour
  PetscInt       lo[3], hi[3], from, to;
  size_t         k = 0, count = 9;

  PetscFunctionBeginUser;
  for (int e = 0; e < 3; e++) {
    const PetscBool spans = (PetscBool)(kind == HALO_FILL ? e < d : e > d ? PETSC_FALSE : e < d && (e == 1 || fl->split_x));
    lo[e]                 = spans ? -1 : 0;
    hi[e]                 = spans ? l[e] + 1 : l[e];
  }
  if (kind == HALO_FOLD && d == 2) { // a wall's ghost rows stay with the wall
    if (fl->wall_lower) lo[1] = 0;
    if (fl->wall_upper) hi[1] = l[1];
  }
  for (int e = 0; e < 3; e++)
    if (e != d) count *= (size_t)(hi[e] - lo[e]); // the 9 populations crossing a face, over the plane (the neighbour's is the same)
  if (kind == HALO_FILL) {
    from = dir > 0 ? l[d] - 1 : 0;
    to   = dir > 0 ? -1 : l[d];
  } else {
    from = dir > 0 ? l[d] : -1;
    to   = dir > 0 ? 0 : l[d] - 1;
  }
#define FOR_PLANE(p) /* the nodes (x, y, z) of plane p of dimension d */ \
  for (PetscInt z = (d == 2 ? (p) : lo[2]); z < (d == 2 ? (p) + 1 : hi[2]); z++) \
    for (PetscInt y = (d == 1 ? (p) : lo[1]); y < (d == 1 ? (p) + 1 : hi[1]); y++) \
      for (PetscInt x = (d == 0 ? (p) : lo[0]); x < (d == 0 ? (p) + 1 : hi[0]); x++)
  if (fl->neighbour[d][s] == fl->rank) { // periodic onto itself: copy, no message
    const ptrdiff_t shift = (ptrdiff_t)(to - from) * (d == 0 ? 1 : d == 1 ? fl->gx : fl->gx * fl->gy);
    for (int i = 0; i < LATTICE_Q; i++) {
      if (LATTICE_C[i][d] != dir) continue;
      const size_t slot = (size_t)(kind == HALO_FILL ? LATTICE_OPP[i] : i) * fl->slab; // where population i is (FluidPost)
      FOR_PLANE(from)
      {
        const size_t n = slot + FLUID_NODE(fl, x, y, z);
        f[n + shift]   = f[n];
      }
    }
    PetscFunctionReturn(0);
  }
  if (fl->neighbour[d][s] == MPI_PROC_NULL && fl->neighbour[d][1 - s] == MPI_PROC_NULL) PetscFunctionReturn(0); // walls on both sides
  if (fl->neighbour[d][s] != MPI_PROC_NULL) // a wall gets nothing packed
    for (int i = 0; i < LATTICE_Q; i++) {
      if (LATTICE_C[i][d] != dir) continue;
      const size_t slot = (size_t)(kind == HALO_FILL ? LATTICE_OPP[i] : i) * fl->slab;
      FOR_PLANE(from) send[k++] = f[slot + FLUID_NODE(fl, x, y, z)];
    }
  if (fl->neighbour[d][s] != MPI_PROC_NULL) LogTraffic(TRAFFIC_FLUID, k * sizeof(double));
  PetscCallMPI(MPI_Sendrecv(send, (PetscMPIInt)k, MPI_DOUBLE, fl->neighbour[d][s], 10 * d + s, recv, (PetscMPIInt)count, MPI_DOUBLE, fl->neighbour[d][1 - s], 10 * d + s, fl->comm, MPI_STATUS_IGNORE));
  if (fl->neighbour[d][1 - s] == MPI_PROC_NULL) PetscFunctionReturn(0);
  k = 0;
  for (int i = 0; i < LATTICE_Q; i++) {
    if (LATTICE_C[i][d] != dir) continue;
    const size_t slot = (size_t)(kind == HALO_FILL ? LATTICE_OPP[i] : i) * fl->slab;
    FOR_PLANE(to) f[slot + FLUID_NODE(fl, x, y, z)] = recv[k++];
  }
#undef FOR_PLANE
  PetscFunctionReturn(0);
}

/* Halfway bounce-back at a smooth wall, for the nodes of row y next to it: the population i that
   node x would receive from beyond the wall (c_i[1] = into) is its own opposite, post-collision,
   turned round (f_i = f_-i; the rest-state parts w_i = w_-i cancel, and so does their push on the
   two walls). So before each step, population i goes where the coming half reads it (read) from
   where the last half stored -i (write): before half 0 into the wall's ghost row, before half 1
   out of it; the kernel stays branch-free. The momentum 2 c_i f_-i given to the fluid is summed
   in fixed x order within chunks along x, then exactly (exactint.h): after the moves, so that
   their cache misses overlap instead of waiting on the sum one by one. */
static void Wall(Fluid *fl, PetscInt y, int into)
{
  const ptrdiff_t *read = fl->read[fl->phase], *wrote = fl->write[1 - fl->phase];

  for (PetscInt z = 0; z < fl->lz; z++) {
    double *node0 = fl->f + FLUID_NODE(fl, 0, y, z);
    for (int i = 0; i < LATTICE_Q; i++) // the moves first, a row at a time (the rows are disjoint)
      if (LATTICE_C[i][1] == into) memcpy(node0 + read[i], node0 + wrote[LATTICE_OPP[i]], (size_t)fl->lx * sizeof(double));
    for (PetscInt x0 = 0; x0 < fl->lx; x0 += EXACT_CHUNK) { // then the impulse, from the cache, in chunks along x
      double row[3] = {0, 0, 0};
      for (int i = 0; i < LATTICE_Q; i++)
        if (LATTICE_C[i][1] == into)
          for (PetscInt x = x0; x < PetscMin(x0 + EXACT_CHUNK, fl->lx); x++)
            for (int e = 0; e < 3; e++) row[e] += 2.0 * LATTICE_C[i][e] * node0[read[i] + x];
      for (int e = 0; e < 3; e++) fl->wall_impulse[e] += ExactFromDouble(row[e]);
    }
  }
}

/* The solids FluidStep collides with the PSM: none in the build with the PSM compiled out
   (solver/Makefile: build/fluid-only, the clear fluid's baseline in bench/fluid.py), which
   refuses a case of fluid and particles (case.c). */
#if defined(LBDEM_FLUID_ONLY)
#define FLUID_SOLIDS(fl) ((const FluidSolids *)NULL)
#else
#define FLUID_SOLIDS(fl) ((const FluidSolids *)(fl)->solids)
#endif

/* One step of the AA pattern (Bailey et al. 2009), in one array. Half 0: node x reads population
   i from x - c_i, where the last step left it in the slot of -i, and stores the new one at
   x + c_i in slot i, where it has streamed to. Half 1: node x reads its populations from its own
   slots and stores each new one at x in the slot of its opposite, as half 0 expects. Each node
   stores into the 27 places it read, so the lattice is read and written once a step (27 streams,
   where a pull from one array into another is 54). The steps alternate halves; FluidPost says
   where a population is between them. */
PetscErrorCode FluidStep(Fluid *fl)
{
  const HaloKind kind = fl->phase == 0 ? HALO_FILL : HALO_FOLD;

  PetscFunctionBeginUser;
  PetscCall(PetscLogEventBegin(LOG_HALO, 0, 0, 0, 0));
  for (int k = fl->split_x ? 0 : 1; k < 3; k++) {
    const int d = kind == HALO_FILL ? k : (fl->split_x ? 2 : 3) - k; // Fill x, y, z; Fold z, y, x
    for (int s = 0; s < 2; s++) PetscCall(ExchangeFace(fl, kind, d, s));
  }
  if (fl->wall_lower) Wall(fl, 0, +1);
  if (fl->wall_upper) Wall(fl, fl->ly - 1, -1);
  PetscCall(PetscLogEventEnd(LOG_HALO, 0, 0, 0, 0));

  /* The rows solids cover with the PSM (2.9), then the others with today's kernel; a row's new
     populations depend on nothing else this step, so the order is free. */
  for (int pass = FLUID_SOLIDS(fl) ? 0 : 1; pass < 2; pass++) {
    const ptrdiff_t *read = fl->read[fl->phase], *write = fl->write[fl->phase];
    PetscCall(PetscLogEventBegin(pass ? LOG_COLLIDE_STREAM : LOG_PSM_COLLIDE, 0, 0, 0, 0));
    for (PetscInt z = 0; z < fl->lz; z++)
      for (PetscInt y = 0; y < fl->ly; y++) {
        double            *row     = fl->f + FLUID_NODE(fl, 0, y, z);
        const PetscInt     r       = z * fl->ly + y;
        const FluidSolids *so      = FLUID_SOLIDS(fl);
        const PetscBool    covered = (PetscBool)(so && so->row_first[r + 1] > so->row_first[r]);
        if (covered != !pass) continue;
        if (covered) {
          const PetscInt    k0    = so->row_first[r];
          const KernelCover cover = {(size_t)(so->row_first[r + 1] - k0), so->x + k0, so->B + k0, so->solid_first + k0, so->solid};
          if (fl->forced) KernelCollideStreamRow_PSMForced(row, read, write, fl->lx, &fl->kp, &fl->scratch, &fl->rows[r], &cover);
          else KernelCollideStreamRow_PSM(row, read, write, fl->lx, &fl->kp, &fl->scratch, &fl->rows[r], &cover);
        } else if (fl->forced) KernelCollideStreamRow_BGKForced(row, read, write, fl->lx, &fl->kp, &fl->scratch, &fl->rows[r]);
        else KernelCollideStreamRow_BGK(row, read, write, fl->lx, &fl->kp, &fl->scratch, &fl->rows[r]);
      }
    if (pass) {
      KernelStreamFence();
      PetscCall(PetscLogFlops((fl->forced ? 420.0 : 330.0) * fl->lx * fl->ly * fl->lz));
    }
    PetscCall(PetscLogEventEnd(pass ? LOG_COLLIDE_STREAM : LOG_PSM_COLLIDE, 0, 0, 0, 0));
  }
  fl->phase = 1 - fl->phase;
  PetscFunctionReturn(0);
}

PetscErrorCode FluidSetInitialVelocity(Fluid *fl, PetscInt x, PetscInt y, PetscInt z, const double u[3])
{
  double *set;

  PetscFunctionBeginUser;
  PetscCheck(fl->phase == 0, fl->comm, PETSC_ERR_ORDER, "the initial velocity is set before the first step");
  if (!fl->initial) PetscCall(PetscCalloc1(4 * (size_t)fl->lx * fl->ly * fl->lz, &fl->initial));
  set = &fl->initial[4 * ((z * fl->ly + y) * fl->lx + x)];
  for (int e = 0; e < 3; e++) set[e] = u[e];
  set[3] = 1; // set
  PetscFunctionReturn(0);
}

PetscErrorCode FluidFinishInitialState(Fluid *fl)
{
  PetscFunctionBeginUser;
  PetscCall(FluidInitialState(fl));
  PetscCall(PetscFree(fl->initial));
  PetscFunctionReturn(0);
}

void FluidFillGhostsX(Fluid *fl)
{
  if (fl->split_x) return; // the next step's exchange fills them from the neighbours
  for (PetscInt z = 0; z < fl->lz; z++)
    for (PetscInt y = 0; y < fl->ly; y++)
      for (int i = 0; i < LATTICE_Q; i++) { // population i is in the slot of -i (FluidPost, phase 0)
        double *row = fl->f + FluidPost(fl, i, 0, y, z);
        if (LATTICE_C[i][0] > 0) row[-1] = row[fl->lx - 1];
        if (LATTICE_C[i][0] < 0) row[fl->lx] = row[0];
      }
}

/* Mass deviation (mass minus nodes) and raw momentum of the current post-collision
   populations, summed exactly (in chunks along x, as the kernel's row sums). */
PetscErrorCode FluidTotals(const Fluid *fl, ExactInt *mass, ExactInt momentum[3])
{
  const double *f = fl->f;

  PetscFunctionBeginUser;
  *mass = momentum[0] = momentum[1] = momentum[2] = 0;
  for (PetscInt z = 0; z < fl->lz; z++)
    for (PetscInt y = 0; y < fl->ly; y++)
      for (PetscInt x0 = 0; x0 < fl->lx; x0 += EXACT_CHUNK) {
        double m = 0, j[3] = {0, 0, 0};
        for (PetscInt x = x0; x < PetscMin(x0 + EXACT_CHUNK, fl->lx); x++)
          for (int i = 0; i < LATTICE_Q; i++) {
            const double g = f[FluidPost(fl, i, x, y, z)];
            m += g;
            for (int e = 0; e < 3; e++) j[e] += LATTICE_C[i][e] * g;
          }
        *mass += ExactFromDouble(m);
        for (int e = 0; e < 3; e++) momentum[e] += ExactFromDouble(j[e]);
      }
  PetscFunctionReturn(0);
}

void FluidNodeMoments(const Fluid *fl, PetscInt x, PetscInt y, PetscInt z, double *rho, double m[3])
{
  double d = 0, j[3] = {0, 0, 0};

  for (int i = 0; i < LATTICE_Q; i++) {
    const double g = fl->f[FluidPost(fl, i, x, y, z)];
    d += g;
    for (int e = 0; e < 3; e++) j[e] += LATTICE_C[i][e] * g;
  }
  *rho = 1.0 + d;
  for (int e = 0; e < 3; e++) m[e] = j[e] - 0.5 * fl->kp.force[e]; // post-collision, less half the force
}

PetscErrorCode FluidGatherFields(const Fluid *fl, PetscReal **velocity, PetscReal **density)
{
  const size_t  n = (size_t)fl->lx * fl->ly * fl->lz;
  double       *mine;
  PetscInt      box[6] = {fl->xs, fl->lx, fl->ys, fl->ly, fl->zs, fl->lz}, *boxes = NULL;
  PetscMPIInt   rank, size, *counts = NULL, *displs = NULL;
  double       *all = NULL;

  PetscFunctionBeginUser;
  PetscCallMPI(MPI_Comm_rank(fl->comm, &rank));
  PetscCallMPI(MPI_Comm_size(fl->comm, &size));
  PetscCall(PetscMalloc1(4 * n, &mine));
  for (PetscInt z = 0, k = 0; z < fl->lz; z++)
    for (PetscInt y = 0; y < fl->ly; y++)
      for (PetscInt x = 0; x < fl->lx; x++, k++) {
        double rho, m[3];
        FluidNodeMoments(fl, x, y, z, &rho, m);
        for (int e = 0; e < 3; e++) mine[4 * k + e] = m[e] / rho;
        mine[4 * k + 3] = rho;
      }
  if (!rank) PetscCall(PetscMalloc4(6 * size, &boxes, size, &counts, size, &displs, 4 * (size_t)fl->nx * fl->ny * fl->nz, &all));
  PetscCallMPI(MPI_Gather(box, 6, MPIU_INT, boxes, 6, MPIU_INT, 0, fl->comm));
  if (!rank)
    for (PetscMPIInt r = 0, off = 0; r < size; r++) {
      counts[r] = (PetscMPIInt)(4 * boxes[6 * r + 1] * boxes[6 * r + 3] * boxes[6 * r + 5]);
      displs[r] = off;
      off += counts[r];
    }
  PetscCallMPI(MPI_Gatherv(mine, (PetscMPIInt)(4 * n), MPI_DOUBLE, all, counts, displs, MPI_DOUBLE, 0, fl->comm));
  *velocity = *density = NULL;
  if (!rank) {
    PetscCall(PetscMalloc2(3 * (size_t)fl->nx * fl->ny * fl->nz, velocity, (size_t)fl->nx * fl->ny * fl->nz, density));
    for (PetscMPIInt r = 0; r < size; r++) { // each rank's box, in its own (z, y, x) order
      const double   *b = all + displs[r];
      const PetscInt *o = &boxes[6 * r];
      for (PetscInt z = 0, k = 0; z < o[5]; z++)
        for (PetscInt y = 0; y < o[3]; y++)
          for (PetscInt x = 0; x < o[1]; x++, k++) {
            const size_t g = ((size_t)(o[4] + z) * fl->ny + o[2] + y) * fl->nx + o[0] + x;
            for (int e = 0; e < 3; e++) (*velocity)[3 * g + e] = b[4 * k + e];
            (*density)[g] = b[4 * k + 3];
          }
    }
    PetscCall(PetscFree4(boxes, counts, displs, all));
  }
  PetscCall(PetscFree(mine));
  PetscFunctionReturn(0);
}

PetscErrorCode FluidDestroy(Fluid *fl)
{
  PetscFunctionBeginUser;
  free(fl->f);
  for (int k = 0; k < 2; k++) PetscCall(PetscFree(fl->buffer[k]));
  PetscCall(PetscFree(fl->u0));
  PetscCall(PetscFree(fl->initial));
  PetscCall(PetscFree6(fl->scratch.rho, fl->scratch.ux, fl->scratch.j[0], fl->scratch.j[1], fl->scratch.j[2], fl->scratch.usq));
  PetscCall(PetscFree(fl->scratch.solids.B)); // the block's start
  PetscCall(PetscFree(fl->rows));
  PetscCall(DMDestroy(&fl->da));
  PetscFunctionReturn(0);
}
