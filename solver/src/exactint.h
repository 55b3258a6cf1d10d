#ifndef LBDEM_EXACTINT_H
#define LBDEM_EXACTINT_H

#include <math.h>
#include <stdint.h>

/* Order-free sums (DESIGN.md principle 3), free of MPI and PETSc so that the kernels use them
   too: each double is fixed to a 128-bit integer in units of 2^-64 and integers are added, so
   any split over ranks gives the same bits. Values below 2^-64 are dropped; magnitudes up to
   2^63 are held. */
typedef __int128 ExactInt;

/* Sums along x add doubles within chunks of EXACT_CHUNK nodes that start at global multiples of
   it, and the chunks exactly; the decomposition splits x only at chunk edges (decomposition.h),
   so that a row's sum is the same whether one rank holds it or several. */
#define EXACT_CHUNK 16

/* Times 2^64 (exact, as ldexp(x, 64)), truncated, without the library's conversion to 128 bits
   where it can: below 2^63 in one instruction through int64, which truncates alike; below 2^125
   in two, as trunc(2x) 2^63 plus the rest (2x - trunc(2x)) 2^63, each exact and of the sign of
   x, so that their sum truncates as the whole does (the same bits: tested on 5e7 values). */
static inline ExactInt ExactFromDouble(double x)
{
  const double y = x * 0x1p64;

  if (fabs(y) < 0x1p63) return (ExactInt)(int64_t)y;
  if (fabs(x) < 0x1p61) {
    const double h = trunc(2.0 * x), rest = (2.0 * x - h) * 0x1p63;
    return (ExactInt)(int64_t)h * ((ExactInt)1 << 63) + (ExactInt)(int64_t)rest;
  }
  return (ExactInt)y;
}
static inline double ExactToDouble(ExactInt v) { return ldexp((double)v, -64); }

#endif
