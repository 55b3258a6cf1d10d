#ifndef LBDEM_EXACTSUM_H
#define LBDEM_EXACTSUM_H

#include <math.h>
#include <petscsys.h>

/* Order-free sums (DESIGN.md principle 3): each double is fixed to a 128-bit integer in units
   of 2^-64 and integers are added, so any split over ranks gives the same bits. Values below
   2^-64 are dropped; magnitudes up to 2^63 are held. */
typedef __int128 ExactInt;

static inline ExactInt ExactFromDouble(double x) { return (ExactInt)(x * 0x1p64); } // times 2^64: exact, as ldexp(x, 64)
static inline double   ExactToDouble(ExactInt v) { return ldexp((double)v, -64); }

PetscErrorCode ExactAllreduce(MPI_Comm, ExactInt[], PetscMPIInt);

#endif
