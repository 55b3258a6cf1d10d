#ifndef LBDEM_STABILITY_H
#define LBDEM_STABILITY_H

#include "case.h"

/* The criteria of DESIGN.md 5, checked by -check and before every run. */
PetscErrorCode StabilityCheck(Case *, PetscMPIInt);

#endif
