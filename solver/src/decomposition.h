/* decomposition.h: the process grid (DESIGN.md 3) and the DMDA on it.

   From the lattice's size, the rank count and the particles' halo alone: which grids are
   workable, the best one, the most ranks, and DecompositionCreateDMDA's DMDA on a grid; x splits
   only at chunk edges (exactint.h), so the fluid's sums are the same bits on any grid. */

#ifndef LBDEM_DECOMPOSITION_H
#define LBDEM_DECOMPOSITION_H

#include <petscdmda.h>

/* The process grid (DESIGN.md 3): px x py x pz ranks over the lattice's x, y and z. Along y and z
   the DMDA splits n nodes into P parts as PETSc does by default, the first n % P one node longer;
   along x, the flow direction, it splits at whole chunks of EXACT_CHUNK nodes (exactint.h), the
   first parts one chunk longer and the last part ending at nx, so that the fluid's sums along x
   are the same bits on any grid. Particles need ghosts within a halo of each subdomain; where
   subdomains are thinner, ghosts come over several of them (particles/exchange.c), so only a node
   per rank bounds the grid, and, along a periodic length split in two or more, a particle must
   not come back to its own rank as a ghost of another: L minus the thickest part at least the
   halo. */

/* The grain of the split along dimension d: EXACT_CHUNK nodes along x, one node along y and z. */
PetscInt DecompositionGrain(int d);

/* The first node of each of the P parts of n nodes at the given grain: edge[0 .. P]. */
void DecompositionEdges(PetscInt n, PetscInt P, PetscInt grain, PetscInt edge[]);

/* How many subdomains deep a halo of `halo` nodes reaches from any face of any part of the split
   edge[0 .. P] (the swaps per side of the particle exchange), across the period where periodic and
   up to a wall where not. Where returns is given, it tells whether a particle could come back to
   its own rank through the others (periodic, P > 1, L - thickest < halo). */
PetscInt DecompositionHops(const PetscInt edge[], PetscInt P, PetscBool periodic, PetscReal halo, PetscBool *returns);

/* Whether P parts of n nodes at the grain are workable: a node each at least and, with particles
   (halo > 0, in nodes), none coming back to its own rank along a periodic length. */
PetscBool DecompositionWorkable(PetscInt n, PetscInt P, PetscInt grain, PetscBool periodic, PetscReal halo);

/* The workable grid of `size` ranks whose largest subdomain has the fewest nodes plus halo faces
   (lx ly lz + ly lz + lx lz + lx ly, the thickest part along each dimension); of equal ones, the
   fewest ranks along x, then along y. n: nodes along x, y, z; periodic: along
   each. Returns PETSC_FALSE where none is workable. */
PetscBool DecompositionGrid(const PetscInt n[3], const PetscBool periodic[3], PetscReal halo, PetscInt size, PetscInt grid[3]);

/* The most ranks a grid takes: the product of the largest workable count along each dimension. */
PetscInt64 DecompositionMaxRanks(const PetscInt n[3], const PetscBool periodic[3], PetscReal halo);

/* The DMDA of the lattice on that grid (periodic in x and z, by in y; box stencil of one node),
   not yet set up. */
PetscErrorCode DecompositionCreateDMDA(MPI_Comm, DMBoundaryType by, PetscInt nx, PetscInt ny, PetscInt nz, const PetscInt grid[3], DM *);

#endif
