#ifndef LBDEM_EXACTSUM_H
#define LBDEM_EXACTSUM_H

#include <math.h>
#include <petscsys.h>

/* Order-free sums (DESIGN.md principle 3): each double is fixed to a 128-bit integer in units
   of 2^-64 and integers are added, so any split over ranks gives the same bits. Values below
   2^-64 are dropped; magnitudes up to 2^63 are held. */
typedef __int128 ExactInt;

/* Times 2^64 (exact, as ldexp(x, 64)), truncated: below 2^63 in one instruction through int64,
   which truncates alike, instead of the library's conversion to 128 bits. */
static inline ExactInt ExactFromDouble(double x)
{
  const double y = x * 0x1p64;

  return fabs(y) < 0x1p63 ? (ExactInt)(int64_t)y : (ExactInt)y;
}
static inline double   ExactToDouble(ExactInt v) { return ldexp((double)v, -64); }

PetscErrorCode ExactAllreduce(MPI_Comm, ExactInt[], PetscMPIInt);

#endif
