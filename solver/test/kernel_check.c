/* The PSM row kernel against the plain one, for tests/solver/test_psm_kernel.py: one row of n
   nodes with random populations, collided by KernelCollideStreamRow_PSM (with a few covered
   nodes, random B and one or two solids each) and by KernelCollideStreamRow_BGK, each forced and
   not: every population a node no solid covers writes, its x ghosts included, must have the same
   bits (kernels.h). One JSON object on stdout; exit 1 on a mismatch. */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "../src/fluid/kernels.h"

#define Q 27
#define N 50   // nodes of the row (not a whole number of vectors)
#define PAD 16 // doubles around each population's row: its x ghosts and their lines
#define S (N + 2 * PAD)

static double Uniform(double lo, double hi) { return lo + (hi - lo) * rand() / (double)RAND_MAX; }

/* The row read from populations 0 .. 26 of the first half of f, written to the second half. */
static void Offsets(ptrdiff_t read[Q], ptrdiff_t write[Q])
{
  for (int i = 0; i < Q; i++) {
    read[i]  = (ptrdiff_t)i * S + PAD;
    write[i] = (ptrdiff_t)(Q + i) * S + PAD;
  }
}

static void Scratch(KernelScratch *s)
{
  double *a = calloc((6 + KERNEL_ROW_SOLIDS) * (size_t)N, sizeof(double));

  *s = (KernelScratch){a, a + N, {a + 2 * N, a + 3 * N, a + 4 * N}, a + 5 * N, {0}};
  KernelRowSolidsLayout(&s->solids, a + 6 * N, N);
}

int main(void)
{
  static const int covered[] = {1, 3, 4, 5, 17, 30, 31, 47}; // the row's ends not: their x ghosts are compared
  const size_t     nc = sizeof(covered) / sizeof(covered[0]);
  ptrdiff_t        read[Q], write[Q];
  long             compared = 0, differ = 0;

  srand(2026);
  Offsets(read, write);
  for (int forced = 0; forced < 2; forced++) {
    double       *f0 = aligned_alloc(64, 2 * Q * S * sizeof(double)), *f1 = aligned_alloc(64, 2 * Q * S * sizeof(double));
    int           first[sizeof(covered) / sizeof(covered[0]) + 1];
    double        B[sizeof(covered) / sizeof(covered[0])];
    KernelSolid   solid[2 * sizeof(covered) / sizeof(covered[0])];
    KernelScratch s0, s1;
    KernelRowSums sums;
    const KernelParams p = {.omega = 1.0 / 0.8, .force = {forced ? 2e-5 : 0.0, forced ? -1e-5 : 0.0, 0.0}};
    int                m = 0;

    for (size_t k = 0; k < 2 * Q * S; k++) f0[k] = Uniform(-1e-3, 1e-3); // deviations f_i - w_i
    memcpy(f1, f0, 2 * Q * S * sizeof(double));
    for (size_t c = 0; c < nc; c++) {
      B[c]     = Uniform(0.05, 1.0);
      first[c] = m;
      for (int k = 0; k < 1 + (int)(c % 2); k++) {
        solid[m] = (KernelSolid){.B = B[c] / (1 + (int)(c % 2)), .u = {Uniform(-0.02, 0.02), Uniform(-0.02, 0.02), Uniform(-0.02, 0.02)}};
        m++;
      }
    }
    first[nc] = m;
    Scratch(&s0);
    Scratch(&s1);
    {
      const KernelCover cover = {nc, covered, B, first, solid};
      if (forced) {
        KernelCollideStreamRow_PSMForced(f0, read, write, N, &p, &s0, &sums, &cover);
        KernelCollideStreamRow_BGKForced(f1, read, write, N, &p, &s1, &sums);
      } else {
        KernelCollideStreamRow_PSM(f0, read, write, N, &p, &s0, &sums, &cover);
        KernelCollideStreamRow_BGK(f1, read, write, N, &p, &s1, &sums);
      }
    }
    KernelStreamFence();
    for (int i = 0; i < Q; i++) { // the x ghosts, from nodes 0 and N - 1 (kernels.h)
      compared += 2;
      differ += memcmp(&f0[write[i] - 1], &f1[write[i] - 1], sizeof(double)) != 0;
      differ += memcmp(&f0[write[i] + N], &f1[write[i] + N], sizeof(double)) != 0;
    }
    for (int x = 0; x < N; x++) {
      int is_covered = 0;
      for (size_t c = 0; c < nc; c++) is_covered |= covered[c] == x;
      if (is_covered) continue;
      for (int i = 0; i < Q; i++) {
        compared++;
        differ += memcmp(&f0[write[i] + x], &f1[write[i] + x], sizeof(double)) != 0;
      }
    }
    free(f0);
    free(f1);
    free(s0.rho);
    free(s1.rho);
  }
  printf("{\"compared\": %ld, \"differ\": %ld}\n", compared, differ);
  return differ ? 1 : 0;
}
