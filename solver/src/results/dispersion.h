/* dispersion.h: dispersion C_j (3.1), C (3.2), segregation C_Sigma (3.3) and the solid fraction.

   Collective over the communicator; sums over particles are exact (exactsum.h), so the results
   do not depend on the rank count. The columns: solver/RESULT.md "Particle scenes: dispersion,
   segregation, solid fraction". */

#ifndef LBDEM_DISPERSION_H
#define LBDEM_DISPERSION_H

#include <petscsys.h>

typedef struct {
  PetscInt         species;   // K
  const PetscReal *phi_bulk;  // bulk volume fraction of each species, phi_j
  PetscReal        width;     // W, y measured from the inner edge of the lower wall
  PetscReal        slab_area; // X Z, for the profiles
  PetscInt         bins;      // profile bins across W
} DispersionParams;

/* Owned particles only: centres y (n), radii, species. C_j of an empty species is 0 and it
   takes no part in C_Sigma, whose K counts the species present. */
PetscErrorCode DispersionSeries(MPI_Comm, const DispersionParams *, PetscInt n, const PetscReal y[], const PetscInt species[], PetscReal Cj[], PetscReal *C, PetscReal *Csigma);

/* phi (bins) and phi_j (species x bins, row-major by species) across y. */
PetscErrorCode DispersionProfiles(MPI_Comm, const DispersionParams *, PetscInt n, const PetscReal y[], const PetscReal radius[], const PetscInt species[], PetscReal phi[], PetscReal phi_j[]);

/* Volume of the sphere of radius a centred at 0 lying between the planes lo < hi. */
PetscReal DispersionSphereSlab(PetscReal a, PetscReal lo, PetscReal hi);

#endif
