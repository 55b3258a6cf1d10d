#ifndef LBDEM_EXACTSUM_H
#define LBDEM_EXACTSUM_H

#include <petscsys.h>

#include "exactint.h"

/* The exact sums of every rank, added on every rank. */
PetscErrorCode ExactAllreduce(MPI_Comm, ExactInt[], PetscMPIInt);

#endif
