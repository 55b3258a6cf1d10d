/* fluid.h: the lattice Boltzmann fluid, D3Q27 BGK with Guo's forcing (the paper's 2.2).

   FluidCreate builds it on a DMDA from a FluidParams in lattice units (the scene fills it from
   the case); FluidStep advances it one step in place; FluidTotals, FluidNodeMoments and
   FluidGatherFields read what the last step left (FluidPost says where). Every total is summed
   exactly, the same bits on any rank count. Solids enter only through FluidSolids, which
   coupling/ fills (their collision: solver/PSM.md "Collision (2.8)-(2.10)"). */

#ifndef LBDEM_FLUID_H
#define LBDEM_FLUID_H

#include <petscdmda.h>
#include "kernels.h"
#include "lattice.h"
#include "../exactsum.h"

/* Storage: the DMDA owns the decomposition; the populations are stored here as structure of arrays (one contiguous block per population, each with a ghost
   layer), in one array that each step updates in place (the AA pattern, fluid.c; STYLE.md
   rule 5). */

/* Storage index of node (x, y, z) of the owned box, ghosts at -1 and l. Each row along x starts
   FLUID_XPAD doubles into its stride gx (a multiple of FLUID_XPAD), so the owned part of every
   row is 64-byte aligned for the kernel's streaming stores; the ghost at x = -1 ends the line
   of padding before it, and the ghost at lx begins a line of padding where lx fills whole
   lines (gx leaves room), as the kernel's contract asks (kernels.h). */
#define FLUID_XPAD 8
#define FLUID_NODE(fl, x, y, z) ((((size_t)((z) + 1)) * (size_t)(fl)->gy + (size_t)((y) + 1)) * (size_t)(fl)->gx + (size_t)((x) + FLUID_XPAD))

/* The owned nodes that solids cover this step, row by row (row r = z ly + y), each with its
   solids in a fixed order: filled by whoever maps the solids (coupling/), read by FluidStep,
   which writes back the momentum each solid received. The fluid knows nothing of what the
   solids are. */
typedef struct {
  PetscInt     nnodes, nsolids, cap_nodes, cap_solids;
  PetscInt    *row_first;   // covered nodes of row r: row_first[r] .. row_first[r + 1] - 1
  int         *x;           // owned x of each covered node
  PetscReal   *B;           // the node's weighting B (2.8) of its summed coverage, at most 1
  PetscInt    *solid_first; // solids of node k: solid_first[k] .. solid_first[k + 1] - 1
  KernelSolid *solid;
} FluidSolids;

/* What a fluid is made of, in lattice units: its lattice and decomposition, its physics, its
   initial state (the scene fills it from the case, scene.c). */
typedef struct {
  PetscInt  nodes[3]; // global nodes; y: the channel, and the rough walls' layers where the lattice reaches into them
  PetscInt  split[3]; // ranks along x, y, z (decomposition.h)
  PetscBool walls;    // walls at both ends of y (else periodic)
  PetscReal tau;      // relaxation time
  PetscBool forced;   // a body force drives the flow
  PetscReal force;    // body-force density along x
  /* the initial u_x of lattice row y: rest, or the shear wave
     amplitude sin(2 pi wavenumber (y + 1/2) / rows) */
  PetscBool shear_wave;
  PetscReal amplitude;
  PetscInt  wavenumber, rows;
} FluidParams;

typedef struct {
  MPI_Comm      comm;
  PetscMPIInt   rank;
  DM            da;
  PetscInt      nx, ny, nz;     // global nodes
  PetscInt      xs, ys, zs;     // first owned node
  PetscInt      lx, ly, lz;     // owned nodes
  PetscInt      gx, gy, gz;     // strides: owned nodes plus the ghost layer (gx padded, see FLUID_NODE)
  size_t        slab;           // gx gy gz: doubles per population
  double       *f;              // the populations, updated in place
  PetscInt      phase;          // the next step's half of the AA pattern: 0 or 1 (FluidPost)
  ptrdiff_t     read[2][LATTICE_Q], write[2][LATTICE_Q]; // each half's places of population i, from a row's node 0
  PetscMPIInt   neighbour[3][2]; // [dimension][lower, upper], MPI_PROC_NULL at a wall
  PetscBool     split_x;         // x split over ranks: its halo is exchanged (else each row wraps itself)
  PetscBool     wall_lower, wall_upper;
  PetscBool     forced;
  KernelParams  kp;
  KernelScratch scratch;
  KernelRowSums *rows;           // ly lz rows of the last step, row = z ly + y
  ExactInt      wall_impulse[3]; // momentum given to the fluid by the walls, this rank, all steps
  double       *buffer[2];
  size_t        buffer_len;
  FluidSolids  *solids; // NULL: no solids (no PSM pass at all)
  double       *u0;      // the initial u_x of each row y (FluidCreate)
  double       *initial; // until FluidFinishInitialState: per owned node, a velocity and 1 where one was set; else NULL
} Fluid;

PetscErrorCode FluidCreate(MPI_Comm, const FluidParams *, Fluid *);
PetscErrorCode FluidStep(Fluid *);

/* Where the post-collision population i of owned node (x, y, z) of the last step is stored:
   after a step of half 1 (phase 0), at the node in the slot of -i; after a step of half 0, at
   the node x + c_i it streams to, in its own slot (a ghost, for the nodes next to the box's
   faces). */
static inline size_t FluidPost(const Fluid *fl, int i, PetscInt x, PetscInt y, PetscInt z)
{
  if (fl->phase == 0) return LATTICE_OPP[i] * fl->slab + FLUID_NODE(fl, x, y, z);
  return i * fl->slab + FLUID_NODE(fl, x + LATTICE_C[i][0], y + LATTICE_C[i][1], z + LATTICE_C[i][2]);
}

PetscErrorCode FluidTotals(const Fluid *, ExactInt *mass, ExactInt momentum[3]);
/* Before the first step only: the owned node (x, y, z) starts at rest density with velocity u
   (lattice units) instead; FluidFinishInitialState then makes the initial state anew. */
PetscErrorCode FluidSetInitialVelocity(Fluid *, PetscInt x, PetscInt y, PetscInt z, const double u[3]);
PetscErrorCode FluidFinishInitialState(Fluid *);
/* Before the first step, after the owned populations were written from outside (FluidPost; a
   checkpoint): each row's x ghosts anew, as the kernel leaves them (KernelCollideStreamRow);
   where x is split, the first step's exchange fills them. */
void FluidFillGhostsX(Fluid *);
/* The density rho and the momentum less half the force, m = j - F/2, of owned node (x, y, z), from
   the populations the last step left (FluidPost): m / rho is the node's velocity. */
void FluidNodeMoments(const Fluid *, PetscInt x, PetscInt y, PetscInt z, double *rho, double m[3]);
/* The velocity (3 per node) and density of every node, in lattice units and natural order
   (z, y, x), gathered on rank 0 (NULL elsewhere); the caller frees them with PetscFree2. */
PetscErrorCode FluidGatherFields(const Fluid *, PetscReal **velocity, PetscReal **density);
PetscErrorCode FluidDestroy(Fluid *);

#endif
