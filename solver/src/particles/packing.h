#ifndef LBDEM_PACKING_H
#define LBDEM_PACKING_H

#include <petscsys.h>

/* The initial random configuration (DESIGN.md 4): centres drawn uniformly from one seeded
   stream (xoshiro256**), inside the channel (a <= y <= W - a) when there are walls, then the
   overlaps removed by minimising the harmonic overlap energy sum d^2/2 with FIRE (Bitzek et al.
   2006) over a Verlet list, until the largest overlap is below tol of the smaller radius. Rank 0
   computes it and broadcasts it, so the configuration is the same for any rank count. */

typedef struct {
  PetscInt  iterations;
  PetscReal max_overlap; // largest d / min(a1, a2) at the end
  PetscReal seconds;
  PetscBool converged;
} PackingInfo;

PetscErrorCode PackingRandom(MPI_Comm, const PetscReal L[3], PetscBool walls, PetscInt n, const PetscReal radius[], PetscInt64 seed, PetscReal tol, PetscInt max_iterations, PetscReal x[], PackingInfo *);

#endif
