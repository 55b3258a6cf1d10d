/* exactint.h: order-free sums in 128-bit fixed point (DESIGN.md principle 3).

   Every total that crosses rows or ranks is an ExactInt: fixed to units of 2^-64 and added as
   integers, so any order and any split over ranks give the same bits. Free of MPI and PETSc (the
   kernels use it); exactsum.h adds them over ranks. */

#ifndef LBDEM_EXACTINT_H
#define LBDEM_EXACTINT_H

#include <math.h>
#include <stdint.h>

/* Values below 2^-64 are dropped; magnitudes up to 2^63 are held. */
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

/* An exact sum as two 64-bit halves, the signed high one first (a file's pair of integers), and
   back. */
static inline void ExactToHalves(ExactInt v, long long out[2])
{
  out[0] = (long long)(v >> 64);
  out[1] = (long long)(unsigned long long)(v & (ExactInt)0xFFFFFFFFFFFFFFFFull);
}
static inline ExactInt ExactFromHalves(const long long in[2]) { return ((ExactInt)in[0] << 64) | (ExactInt)(unsigned long long)in[1]; }

/* An exact sum as three whole numbers below 2^42, 2^42 and 2^43 in magnitude: doubles that a
   sum in doubles (MPI's, a reverse sum over ghosts) adds without rounding, in any order; and
   back. */
static inline void ExactToPieces(ExactInt v, double c[3])
{
  const unsigned __int128 u = (unsigned __int128)v, mask = ((unsigned __int128)1 << 42) - 1;

  c[0] = (double)(uint64_t)(u & mask);
  c[1] = (double)(uint64_t)((u >> 42) & mask);
  c[2] = (double)(int64_t)(v >> 84); // arithmetic shift: the signed top
}
static inline ExactInt ExactFromPieces(const double c[3]) { return (ExactInt)(int64_t)c[0] + (ExactInt)(int64_t)c[1] * ((ExactInt)1 << 42) + (ExactInt)(int64_t)c[2] * ((ExactInt)1 << 84); }

#endif
