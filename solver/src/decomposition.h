#ifndef LBDEM_DECOMPOSITION_H
#define LBDEM_DECOMPOSITION_H

#include <petscsys.h>

/* The process grid (DESIGN.md 3). The DMDA splits n nodes over P ranks as PETSc does by default,
   the first n % P parts one node longer. x, the flow direction, is not split: each rank holds
   whole rows, so that the fluid's row sums are the same for any grid. Particles need ghosts
   within a halo of each subdomain; where subdomains are thinner, ghosts come over several of
   them (particles/exchange.c), so only the fluid's one node per rank bounds the grid, and, along a
   periodic length split in two or more, a particle must not come back to its own rank as a
   ghost of another: L minus the thickest part at least the halo. */

/* The first node of part k of n nodes split into P (k = 0 .. P). */
static inline PetscInt DecompositionEdge(PetscInt n, PetscInt P, PetscInt k) { return k * (n / P) + PetscMin(k, n % P); }

/* How many subdomains deep a halo of `halo` nodes reaches from any face of any part of the split
   edge[0 .. P] (the swaps per side of the particle exchange), across the period where periodic and
   up to a wall where not. Where returns is given, it tells whether a particle could come back to
   its own rank through the others (periodic, P > 1, L - thickest < halo). */
PetscInt DecompositionHops(const PetscInt edge[], PetscInt P, PetscBool periodic, PetscReal halo, PetscBool *returns);

/* Whether P parts of n nodes are workable: at least one node each and, with particles (halo > 0,
   in nodes), no particle coming back to its own rank along a periodic length. */
PetscBool DecompositionWorkable(PetscInt n, PetscInt P, PetscBool periodic, PetscReal halo);

/* The grid [1, py, pz] of `size` ranks with the least halo surface per rank (ny/py + nz/pz, of
   the workable ones; the smaller py where two tie). Returns PETSC_FALSE where none is workable. */
PetscBool DecompositionGrid(PetscInt ny, PetscInt nz, PetscBool periodic_y, PetscReal halo, PetscInt size, PetscInt grid[3]);

/* The most ranks a grid takes: the largest workable py times the largest workable pz. */
PetscInt64 DecompositionMaxRanks(PetscInt ny, PetscInt nz, PetscBool periodic_y, PetscReal halo);

#endif
