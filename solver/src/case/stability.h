#ifndef LBDEM_STABILITY_H
#define LBDEM_STABILITY_H

#include "case.h"

/* The criteria of DESIGN.md 5, checked by -check and before every run. */
PetscErrorCode StabilityCheck(Case *, PetscMPIInt);

/* Split ranks over y and z (x, the flow direction, stays whole on each rank so that row sums
   are the same for any rank count). Returns PETSC_FALSE when no split fits. */
PetscBool StabilitySplitRanks(PetscInt ny, PetscInt nz, PetscInt size, PetscInt split[3]);

#endif
