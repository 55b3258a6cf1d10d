/* The fluid kernel's memory pattern without its arithmetic: the copy limits of bench/fluid.py.
   aa: the solver's pattern since issue 13 (in place in one array, aa() below). pull: the one it
   had before, kept as the reference the issue measured against: each lattice update pulls 27
   doubles from 27 arrays (offset -c_i) into a block buffer of 64 nodes, and streams them into 27
   other arrays with non-temporal stores. Both run row by row over the solver's padded layout
   (FLUID_XPAD, ghost layers).
   Usage: pattern [n] [pull|aa]   (an n^3 lattice, default 96; the pull pattern by default);
   prints one JSON object with the best of the repeats in million lattice updates per second and
   in GB/s (432 B an update: 27 doubles read and 27 written). */
#include <immintrin.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <time.h>
#include "../solver/src/fluid/lattice.h"

#define XPAD 8
#define BLOCK 64

static double now(void)
{
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return t.tv_sec + 1e-9 * t.tv_nsec;
}

static double *alloc_huge(size_t count)
{
  const size_t huge = (size_t)2 << 20, bytes = (count * sizeof(double) + huge - 1) / huge * huge;
  void        *p;

  if (posix_memalign(&p, huge, bytes)) return NULL;
#ifdef MADV_HUGEPAGE
  (void)madvise(p, bytes, MADV_HUGEPAGE);
#endif
  memset(p, 0, bytes);
  return p;
}

static inline void stream_store(double *restrict dst, const double *restrict src, size_t n)
{
  size_t x = 0;
  for (; x < n && ((uintptr_t)(dst + x) % 64); x++) dst[x] = src[x];
#if defined(__AVX512F__)
  for (; x + 8 <= n; x += 8) _mm512_stream_pd(dst + x, _mm512_loadu_pd(src + x));
#else
  for (; x + 4 <= n; x += 4) _mm256_stream_pd(dst + x, _mm256_loadu_pd(src + x));
#endif
  for (; x < n; x++) dst[x] = src[x];
}

/* The AA pattern (Bailey et al. 2009) in one array, in place: an even update reads node x's 27
   populations from their own slots and writes each into its opposite's slot at x; an odd one
   reads population i from slot -i at x - c_i and writes it into slot i at x + c_i. Each node
   touches the same 27 places it read, so a step is 27 streams read and written back through the
   cache (plain stores, straight from registers as the solver's kernel stores a row no solid
   covers), not 27 read and 27 streamed elsewhere. */
static double aa(long n, long gx, long gy, size_t slab, double *f, int repeat)
{
  ptrdiff_t rd[2][LATTICE_Q], wr[2][LATTICE_Q];
  double    best = 1e30;

  for (int i = 0; i < LATTICE_Q; i++) {
    const ptrdiff_t c = LATTICE_C[i][0] + LATTICE_C[i][1] * gx + LATTICE_C[i][2] * gx * gy;
    rd[0][i] = (ptrdiff_t)(i * slab);
    wr[0][i] = (ptrdiff_t)(LATTICE_OPP[i] * slab);
    rd[1][i] = (ptrdiff_t)(LATTICE_OPP[i] * slab) - c;
    wr[1][i] = (ptrdiff_t)(i * slab) + c;
  }
  for (int r = 0; r < repeat; r++) {
    const ptrdiff_t *in = rd[r % 2], *out = wr[r % 2];
    double           t  = now();
    for (long z = 0; z < n; z++)
      for (long y = 0; y < n; y++) {
        const size_t base = ((size_t)(z + 1) * gy + (size_t)(y + 1)) * gx + XPAD;
        for (long x0 = 0; x0 < n; x0 += BLOCK) {
          const long nb = n - x0 < BLOCK ? n - x0 : BLOCK;
#pragma GCC ivdep
          for (long x = x0; x < x0 + nb; x++) { // no node stores where another reads
            double v[LATTICE_Q];
#pragma GCC unroll 27
            for (int i = 0; i < LATTICE_Q; i++) v[i] = f[in[i] + base + x];
#pragma GCC unroll 27
            for (int i = 0; i < LATTICE_Q; i++) f[out[i] + base + x] = v[i];
          }
        }
      }
    t    = now() - t;
    best = t < best ? t : best;
  }
  return best;
}

int main(int argc, char **argv)
{
  const long   n = argc > 1 ? atol(argv[1]) : 96, gx = (n + XPAD + 1 + XPAD - 1) / XPAD * XPAD, gy = n + 2, gz = n + 2;
  const int    in_place = argc > 2 && !strcmp(argv[2], "aa");
  const size_t slab = (size_t)gx * gy * gz;
  double      *a = alloc_huge(LATTICE_Q * slab), *b = in_place ? NULL : alloc_huge(LATTICE_Q * slab), row[LATTICE_Q * BLOCK];
  ptrdiff_t    in[LATTICE_Q];
  double       best = 1e30;
  const int    repeat = 20;

  if (!a || (!in_place && !b)) return 1;
  if (in_place) {
    best = aa(n, gx, gy, slab, a, repeat);
    printf("{\"n\": %ld, \"pattern\": \"aa\", \"mlups\": %.3f, \"GBps\": %.3f, \"check\": %g}\n", n, (double)n * n * n / best / 1e6, 432.0 * n * n * n / best / 1e9, a[slab / 2]);
    free(a);
    return 0;
  }
  for (int i = 0; i < LATTICE_Q; i++) in[i] = (ptrdiff_t)(i * slab) - (LATTICE_C[i][0] + LATTICE_C[i][1] * gx + LATTICE_C[i][2] * gx * gy);
  for (int r = 0; r < repeat; r++) {
    double *src = r % 2 ? b : a, *dst = r % 2 ? a : b, t = now();
    for (long z = 0; z < n; z++)
      for (long y = 0; y < n; y++) {
        const size_t base = ((size_t)(z + 1) * gy + (size_t)(y + 1)) * gx + XPAD;
        for (long x0 = 0; x0 < n; x0 += BLOCK) {
          const long nb = n - x0 < BLOCK ? n - x0 : BLOCK;
          for (long x = 0; x < nb; x++)
#pragma GCC unroll 27
            for (int i = 0; i < LATTICE_Q; i++) row[i * BLOCK + x] = src[in[i] + base + x0 + x];
          for (int i = 0; i < LATTICE_Q; i++) stream_store(dst + i * slab + base + x0, row + i * BLOCK, nb);
        }
      }
    _mm_sfence();
    t = now() - t;
    best = t < best ? t : best;
  }
  printf("{\"n\": %ld, \"pattern\": \"pull\", \"mlups\": %.3f, \"GBps\": %.3f, \"check\": %g}\n", n, (double)n * n * n / best / 1e6, 432.0 * n * n * n / best / 1e9, a[slab / 2] + b[slab / 3]);
  free(a);
  free(b);
  return 0;
}
