/* exactsum.h: ExactAllreduce, the exact sums (exactint.h) of every rank, on every rank. */

#ifndef LBDEM_EXACTSUM_H
#define LBDEM_EXACTSUM_H

#include <petscsys.h>

#include "exactint.h"

PetscErrorCode ExactAllreduce(MPI_Comm, ExactInt[], PetscMPIInt);

#endif
