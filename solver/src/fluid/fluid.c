#include <math.h>
#include <stdlib.h>
#include <sys/mman.h>
#include "fluid.h"
#include "lattice.h"
#include "../log.h"

/* The state at t = 0 with velocity u0: rest, or a shear wave u_x = U sin(2 pi k y / W). Stored
   post-collision, as the pull kernel expects: the equilibrium of the raw momentum u0 - F/2 (so
   that the physical velocity is u0), collided once in place, without streaming. Then step n
   sees exactly n force impulses. */
static PetscErrorCode CollideInitial(Fluid *);

static PetscErrorCode FluidInitialState(Fluid *fl, const Case *c)
{
  const double U = c->initial_amplitude * c->dt / c->dx;
  double       feq[LATTICE_Q];
  double      *pre = fl->f[1];

  PetscFunctionBeginUser;
  for (PetscInt z = 0; z < fl->lz; z++)
    for (PetscInt y = 0; y < fl->ly; y++) {
      const double u0 = c->initial == INITIAL_SHEAR_WAVE ? U * sin(2.0 * PETSC_PI * c->initial_wavenumber * (fl->ys + y + 0.5) / c->ny) : 0.0;
      const double u[3] = {u0 - 0.5 * fl->kp.force[0], -0.5 * fl->kp.force[1], -0.5 * fl->kp.force[2]};
      KernelEquilibrium(0.0, u, feq);
      for (PetscInt x = 0; x < fl->lx; x++)
        for (int i = 0; i < LATTICE_Q; i++) pre[i * fl->slab + FLUID_NODE(fl, x, y, z)] = feq[i];
    }
  PetscCall(CollideInitial(fl));
  PetscFunctionReturn(0);
}

/* The initial collision, in place, of the equilibria in f[1] (see FluidInitialState). */
static PetscErrorCode CollideInitial(Fluid *fl)
{
  ptrdiff_t none[LATTICE_Q] = {0};
  double   *pre = fl->f[1];

  PetscFunctionBeginUser;
  for (PetscInt z = 0; z < fl->lz; z++)
    for (PetscInt y = 0; y < fl->ly; y++) {
      const size_t n = FLUID_NODE(fl, 0, y, z);
      if (fl->forced) KernelCollideStreamRow_BGKForced(pre + n, fl->f[0] + n, fl->slab, none, fl->lx, &fl->kp, &fl->scratch, &fl->rows[z * fl->ly + y]);
      else KernelCollideStreamRow_BGK(pre + n, fl->f[0] + n, fl->slab, none, fl->lx, &fl->kp, &fl->scratch, &fl->rows[z * fl->ly + y]);
    }
  KernelStreamFence();
  fl->cur = 0;
  PetscFunctionReturn(0);
}

/* The populations are 54 streams through memory at once; on 4 KiB pages the TLB misses cost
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

PetscErrorCode FluidCreate(MPI_Comm comm, const Case *c, Fluid *fl)
{
  const PetscMPIInt *nb;
  const DMBoundaryType by = c->walls == WALLS_NONE ? DM_BOUNDARY_PERIODIC : DM_BOUNDARY_NONE;

  PetscFunctionBeginUser;
  PetscCall(PetscMemzero(fl, sizeof(*fl)));
  fl->comm = comm;
  fl->nx   = c->nx;
  fl->ny   = c->ny_lattice; // the channel, and the rough walls' layers where the lattice reaches into them
  fl->nz   = c->nz;
  PetscCallMPI(MPI_Comm_rank(comm, &fl->rank));
  /* x is never split (c->split[0] = 1): every rank owns whole rows along the flow, so the row
     sums of the kernel do not depend on the rank count. */
  PetscCall(DMDACreate3d(comm, DM_BOUNDARY_PERIODIC, by, DM_BOUNDARY_PERIODIC, DMDA_STENCIL_BOX, c->nx, c->ny_lattice, c->nz, c->split[0], c->split[1], c->split[2], 1, 1, NULL, NULL, NULL, &fl->da));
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
  fl->wall_lower = (PetscBool)(c->walls != WALLS_NONE && fl->ys == 0);
  fl->wall_upper = (PetscBool)(c->walls != WALLS_NONE && fl->ys + fl->ly == c->ny_lattice);
  if (fl->wall_lower) fl->neighbour[1][0] = MPI_PROC_NULL;
  if (fl->wall_upper) fl->neighbour[1][1] = MPI_PROC_NULL;

  fl->gx   = (fl->lx + FLUID_XPAD + 1 + FLUID_XPAD - 1) / FLUID_XPAD * FLUID_XPAD; // pad, owned row, ghost
  fl->gy   = fl->ly + 2;
  fl->gz   = fl->lz + 2;
  fl->slab = (size_t)fl->gx * fl->gy * fl->gz;
  for (int i = 0; i < LATTICE_Q; i++) fl->pull[i] = -((ptrdiff_t)LATTICE_C[i][0] + (ptrdiff_t)LATTICE_C[i][1] * fl->gx + (ptrdiff_t)LATTICE_C[i][2] * fl->gx * fl->gy);
  for (int k = 0; k < 2; k++) PetscCall(AllocatePopulations(LATTICE_Q * fl->slab, &fl->f[k]));
  PetscCall(PetscMalloc6(fl->lx + KernelLanes(), &fl->scratch.rho, fl->lx + KernelLanes(), &fl->scratch.ux, fl->lx + KernelLanes(), &fl->scratch.j[0], fl->lx + KernelLanes(), &fl->scratch.j[1], fl->lx + KernelLanes(), &fl->scratch.j[2], fl->lx + KernelLanes(), &fl->scratch.usq));
  PetscCall(PetscMalloc1(LATTICE_Q * KernelBlock(), &fl->scratch.row));
  PetscCall(PetscCalloc1(fl->ly * fl->lz, &fl->rows));
  fl->buffer_len = 9 * (size_t)PetscMax(fl->gy * fl->gz, PetscMax(fl->gx * fl->gz, fl->gx * fl->gy));
  for (int k = 0; k < 2; k++) PetscCall(PetscMalloc1(fl->buffer_len, &fl->buffer[k]));

  fl->forced      = CaseHasForce(c);
  fl->kp.omega    = 1.0 / c->tau;
  fl->kp.force[0] = c->force;

  PetscCall(FluidInitialState(fl, c));
  PetscFunctionReturn(0);
}

/* Send the owned plane next to face s of dimension d (y or z) to that neighbour, for the
   populations that cross it, and receive the neighbour's into the ghost plane on the other side.
   The planes span the x ghosts and the z planes the y ghosts too, so edges and corners follow.
   x needs no exchange: it is periodic and never split, and the kernel writes each row's x
   ghosts with the row (KernelCollideStreamRow). */
static PetscErrorCode ExchangeFace(Fluid *fl, int d, int s) // d = 1 or 2
{
  double        *f = fl->f[fl->cur], *send = fl->buffer[0], *recv = fl->buffer[1];
  const PetscInt l[3] = {fl->lx, fl->ly, fl->lz};
  const int      dir = 2 * s - 1; // +1: towards the upper neighbour
  PetscInt       lo[3], hi[3], from, to;
  size_t         k = 0;

  PetscFunctionBeginUser;
  for (int e = 0; e < 3; e++) {
    lo[e] = e < d ? -1 : 0;
    hi[e] = e < d ? l[e] + 1 : l[e];
  }
  from = dir > 0 ? l[d] - 1 : 0; // owned plane sent
  to   = dir > 0 ? -1 : l[d];    // ghost plane received
  if (fl->neighbour[d][s] == fl->rank) { // periodic onto itself: copy, no message
    const ptrdiff_t shift = (ptrdiff_t)(to - from) * (d == 1 ? fl->gx : fl->gx * fl->gy);
    for (int i = 0; i < LATTICE_Q; i++) {
      if (LATTICE_C[i][d] != dir) continue;
      for (PetscInt z = (d == 2 ? from : lo[2]); z < (d == 2 ? from + 1 : hi[2]); z++)
        for (PetscInt y = (d == 1 ? from : lo[1]); y < (d == 1 ? from + 1 : hi[1]); y++)
          for (PetscInt x = lo[0]; x < hi[0]; x++) {
            const size_t n = i * fl->slab + FLUID_NODE(fl, x, y, z);
            f[n + shift]   = f[n];
          }
    }
    PetscFunctionReturn(0);
  }
  for (int i = 0; i < LATTICE_Q; i++) {
    if (LATTICE_C[i][d] != dir) continue;
    for (PetscInt z = (d == 2 ? from : lo[2]); z < (d == 2 ? from + 1 : hi[2]); z++)
      for (PetscInt y = (d == 1 ? from : lo[1]); y < (d == 1 ? from + 1 : hi[1]); y++)
        for (PetscInt x = lo[0]; x < hi[0]; x++) send[k++] = f[i * fl->slab + FLUID_NODE(fl, x, y, z)];
  }
  PetscCallMPI(MPI_Sendrecv(send, (PetscMPIInt)k, MPI_DOUBLE, fl->neighbour[d][s], 10 * d + s, recv, (PetscMPIInt)k, MPI_DOUBLE, fl->neighbour[d][1 - s], 10 * d + s, fl->comm, MPI_STATUS_IGNORE));
  if (fl->neighbour[d][1 - s] == MPI_PROC_NULL) PetscFunctionReturn(0);
  k = 0;
  for (int i = 0; i < LATTICE_Q; i++) {
    if (LATTICE_C[i][d] != dir) continue;
    for (PetscInt z = (d == 2 ? to : lo[2]); z < (d == 2 ? to + 1 : hi[2]); z++)
      for (PetscInt y = (d == 1 ? to : lo[1]); y < (d == 1 ? to + 1 : hi[1]); y++)
        for (PetscInt x = lo[0]; x < hi[0]; x++) f[i * fl->slab + FLUID_NODE(fl, x, y, z)] = recv[k++];
  }
  PetscFunctionReturn(0);
}

/* Halfway bounce-back at a smooth wall: the population that node x would pull from beyond the
   wall is its own opposite, post-collision, turned round (f_i = f_-i; the rest-state parts
   w_i = w_-i cancel, and so does their push on the two walls). Written into the ghost
   row so the kernel stays branch-free. The momentum 2 c_i f_-i given to the fluid is summed
   row by row in fixed x order, then exactly. */
static void BounceBackWall(Fluid *fl, PetscInt y, int into)
{
  double *f = fl->f[fl->cur];

  for (PetscInt z = 0; z < fl->lz; z++) {
    double row[3] = {0, 0, 0};
    for (int i = 0; i < LATTICE_Q; i++) {
      if (LATTICE_C[i][1] != into) continue;
      const int    o = LATTICE_OPP[i];
      const size_t n = FLUID_NODE(fl, 0, y, z);
      for (PetscInt x = 0; x < fl->lx; x++) {
        const double g = f[o * fl->slab + n + x];
        f[i * fl->slab + n + x + fl->pull[i]] = g;
        for (int e = 0; e < 3; e++) row[e] += 2.0 * LATTICE_C[i][e] * g;
      }
    }
    for (int e = 0; e < 3; e++) fl->wall_impulse[e] += ExactFromDouble(row[e]);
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

PetscErrorCode FluidStep(Fluid *fl)
{
  const double *src;
  double       *dst;

  PetscFunctionBeginUser;
  PetscCall(PetscLogEventBegin(LOG_HALO, 0, 0, 0, 0));
  for (int d = 1; d < 3; d++)
    for (int s = 0; s < 2; s++) PetscCall(ExchangeFace(fl, d, s));
  if (fl->wall_lower) BounceBackWall(fl, 0, +1);
  if (fl->wall_upper) BounceBackWall(fl, fl->ly - 1, -1);
  PetscCall(PetscLogEventEnd(LOG_HALO, 0, 0, 0, 0));

  /* The rows solids cover with the PSM (2.9), then the others with today's kernel; a row's new
     populations depend on nothing else this step, so the order is free. */
  src = fl->f[fl->cur];
  dst = fl->f[1 - fl->cur];
  for (int pass = FLUID_SOLIDS(fl) ? 0 : 1; pass < 2; pass++) {
    PetscCall(PetscLogEventBegin(pass ? LOG_COLLIDE_STREAM : LOG_PSM_COLLIDE, 0, 0, 0, 0));
    for (PetscInt z = 0; z < fl->lz; z++)
      for (PetscInt y = 0; y < fl->ly; y++) {
        const size_t       n       = FLUID_NODE(fl, 0, y, z);
        const PetscInt     r       = z * fl->ly + y;
        const FluidSolids *so      = FLUID_SOLIDS(fl);
        const PetscBool    covered = (PetscBool)(so && so->row_first[r + 1] > so->row_first[r]);
        if (covered != !pass) continue;
        if (covered) {
          const PetscInt    k0    = so->row_first[r];
          const KernelCover cover = {(size_t)(so->row_first[r + 1] - k0), so->x + k0, so->B + k0, so->solid_first + k0, so->solid};
          if (fl->forced) KernelCollideStreamRow_PSMForced(src + n, dst + n, fl->slab, fl->pull, fl->lx, &fl->kp, &fl->scratch, &fl->rows[r], &cover);
          else KernelCollideStreamRow_PSM(src + n, dst + n, fl->slab, fl->pull, fl->lx, &fl->kp, &fl->scratch, &fl->rows[r], &cover);
        } else if (fl->forced) KernelCollideStreamRow_BGKForced(src + n, dst + n, fl->slab, fl->pull, fl->lx, &fl->kp, &fl->scratch, &fl->rows[r]);
        else KernelCollideStreamRow_BGK(src + n, dst + n, fl->slab, fl->pull, fl->lx, &fl->kp, &fl->scratch, &fl->rows[r]);
      }
    if (pass) {
      KernelStreamFence();
      PetscCall(PetscLogFlops((fl->forced ? 420.0 : 330.0) * fl->lx * fl->ly * fl->lz));
    }
    PetscCall(PetscLogEventEnd(pass ? LOG_COLLIDE_STREAM : LOG_PSM_COLLIDE, 0, 0, 0, 0));
  }
  fl->cur = 1 - fl->cur;
  PetscFunctionReturn(0);
}

PetscErrorCode FluidSetInitialVelocity(Fluid *fl, PetscInt x, PetscInt y, PetscInt z, const double u[3])
{
  const double v[3] = {u[0] - 0.5 * fl->kp.force[0], u[1] - 0.5 * fl->kp.force[1], u[2] - 0.5 * fl->kp.force[2]};
  double       feq[LATTICE_Q];
  double      *pre = fl->f[1]; // the equilibria the initial state was collided from

  PetscFunctionBeginUser;
  KernelEquilibrium(0.0, v, feq);
  for (int i = 0; i < LATTICE_Q; i++) pre[i * fl->slab + FLUID_NODE(fl, x, y, z)] = feq[i];
  PetscFunctionReturn(0);
}

PetscErrorCode FluidFinishInitialState(Fluid *fl)
{
  PetscFunctionBeginUser;
  PetscCall(CollideInitial(fl));
  PetscFunctionReturn(0);
}

void FluidFillGhostsX(Fluid *fl)
{
  double *f = fl->f[fl->cur];

  for (PetscInt z = 0; z < fl->lz; z++)
    for (PetscInt y = 0; y < fl->ly; y++)
      for (int i = 0; i < LATTICE_Q; i++) {
        double *row = f + i * fl->slab + FLUID_NODE(fl, 0, y, z);
        if (LATTICE_C[i][0] > 0) row[-1] = row[fl->lx - 1];
        if (LATTICE_C[i][0] < 0) row[fl->lx] = row[0];
      }
}

/* Mass deviation (mass minus nodes) and raw momentum of the current post-collision
   populations, summed exactly. */
PetscErrorCode FluidTotals(const Fluid *fl, ExactInt *mass, ExactInt momentum[3])
{
  const double *f = fl->f[fl->cur];

  PetscFunctionBeginUser;
  *mass = momentum[0] = momentum[1] = momentum[2] = 0;
  for (PetscInt z = 0; z < fl->lz; z++)
    for (PetscInt y = 0; y < fl->ly; y++) {
      double m = 0, j[3] = {0, 0, 0};
      for (PetscInt x = 0; x < fl->lx; x++)
        for (int i = 0; i < LATTICE_Q; i++) {
          const double g = f[i * fl->slab + FLUID_NODE(fl, x, y, z)];
          m += g;
          for (int e = 0; e < 3; e++) j[e] += LATTICE_C[i][e] * g;
        }
      *mass += ExactFromDouble(m);
      for (int e = 0; e < 3; e++) momentum[e] += ExactFromDouble(j[e]);
    }
  PetscFunctionReturn(0);
}

PetscErrorCode FluidGatherFields(const Fluid *fl, PetscReal **velocity, PetscReal **density)
{
  const double *f = fl->f[fl->cur];
  const size_t  n = (size_t)fl->lx * fl->ly * fl->lz;
  double       *mine;
  PetscInt      box[4] = {fl->ys, fl->ly, fl->zs, fl->lz}, *boxes = NULL;
  PetscMPIInt   rank, size, *counts = NULL, *displs = NULL;
  double       *all = NULL;

  PetscFunctionBeginUser;
  PetscCallMPI(MPI_Comm_rank(fl->comm, &rank));
  PetscCallMPI(MPI_Comm_size(fl->comm, &size));
  PetscCall(PetscMalloc1(4 * n, &mine));
  for (PetscInt z = 0, k = 0; z < fl->lz; z++)
    for (PetscInt y = 0; y < fl->ly; y++)
      for (PetscInt x = 0; x < fl->lx; x++, k++) {
        double d = 0, j[3] = {0, 0, 0};
        for (int i = 0; i < LATTICE_Q; i++) {
          const double g = f[i * fl->slab + FLUID_NODE(fl, x, y, z)];
          d += g;
          for (int e = 0; e < 3; e++) j[e] += LATTICE_C[i][e] * g;
        }
        for (int e = 0; e < 3; e++) mine[4 * k + e] = (j[e] - 0.5 * fl->kp.force[e]) / (1.0 + d); // post-collision, less half the force
        mine[4 * k + 3] = 1.0 + d;
      }
  if (!rank) PetscCall(PetscMalloc4(4 * size, &boxes, size, &counts, size, &displs, 4 * (size_t)fl->nx * fl->ny * fl->nz, &all));
  PetscCallMPI(MPI_Gather(box, 4, MPIU_INT, boxes, 4, MPIU_INT, 0, fl->comm));
  if (!rank)
    for (PetscMPIInt r = 0, off = 0; r < size; r++) {
      counts[r] = (PetscMPIInt)(4 * fl->nx * boxes[4 * r + 1] * boxes[4 * r + 3]);
      displs[r] = off;
      off += counts[r];
    }
  PetscCallMPI(MPI_Gatherv(mine, (PetscMPIInt)(4 * n), MPI_DOUBLE, all, counts, displs, MPI_DOUBLE, 0, fl->comm));
  *velocity = *density = NULL;
  if (!rank) {
    PetscCall(PetscMalloc2(3 * (size_t)fl->nx * fl->ny * fl->nz, velocity, (size_t)fl->nx * fl->ny * fl->nz, density));
    for (PetscMPIInt r = 0; r < size; r++) { // each rank's block holds whole rows along x
      const double *b = all + displs[r];
      for (PetscInt z = 0, k = 0; z < boxes[4 * r + 3]; z++)
        for (PetscInt y = 0; y < boxes[4 * r + 1]; y++)
          for (PetscInt x = 0; x < fl->nx; x++, k++) {
            const size_t g = ((size_t)(boxes[4 * r + 2] + z) * fl->ny + boxes[4 * r] + y) * fl->nx + x;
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
  for (int k = 0; k < 2; k++) {
    free(fl->f[k]);
    PetscCall(PetscFree(fl->buffer[k]));
  }
  PetscCall(PetscFree6(fl->scratch.rho, fl->scratch.ux, fl->scratch.j[0], fl->scratch.j[1], fl->scratch.j[2], fl->scratch.usq));
  PetscCall(PetscFree(fl->scratch.row));
  PetscCall(PetscFree(fl->rows));
  PetscCall(DMDestroy(&fl->da));
  PetscFunctionReturn(0);
}
