/* The coverage of coupling/coverage.c against exact geometry, for tests/solver/test_coverage.py:
   for a sphere of radius R (lattice spacings) at `samples` random centres, the summed coverage of
   the cells it touches against its volume 4/3 pi R^3, and whether every cell wholly inside or
   outside got exactly 1 or 0 (its eight corners decide it). One JSON object on stdout. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include "../src/coupling/coverage.h"

int main(int argc, char **argv)
{
  const double R = argc > 1 ? atof(argv[1]) : 2.5;
  const int    samples = argc > 2 ? atoi(argv[2]) : 200;
  double       worst = 0, mean = 0;
  long         wrong_whole = 0, whole = 0;

  srand(12345);
  for (int t = 0; t < samples; t++) {
    double c[3], sum = 0;
    int    lo[3], hi[3];
    for (int e = 0; e < 3; e++) c[e] = 100 + rand() / (double)RAND_MAX;
    for (int e = 0; e < 3; e++) {
      lo[e] = (int)floor(c[e] - R) - 1;
      hi[e] = (int)floor(c[e] + R) + 1;
    }
    for (int z = lo[2]; z <= hi[2]; z++)
      for (int y = lo[1]; y <= hi[1]; y++)
        for (int x = lo[0]; x <= hi[0]; x++) {
          const double eps = CoverageCell(c[0] - x, c[1] - y, c[2] - z, R);
          int          inside = 0;
          for (int k = 0; k < 8; k++) {
            const double dx = x + (k & 1) - c[0], dy = y + ((k >> 1) & 1) - c[1], dz = z + ((k >> 2) & 1) - c[2];
            inside += dx * dx + dy * dy + dz * dz <= R * R;
          }
          if (inside == 8) { // the ball is convex: all corners in, the cell is in
            whole++;
            wrong_whole += eps != 1.0;
          } else if (inside == 0) { // no corner in: outside unless the sphere pokes through a face
            double near = 0;
            const double p[3] = {c[0] - x, c[1] - y, c[2] - z};
            for (int e = 0; e < 3; e++) {
              const double d = p[e] < 0 ? -p[e] : (p[e] > 1 ? p[e] - 1 : 0);
              near += d * d;
            }
            if (near >= R * R) {
              whole++;
              wrong_whole += eps != 0.0;
            }
          }
          sum += eps;
        }
    {
      const double err = sum / (4.0 / 3.0 * M_PI * R * R * R) - 1;
      mean += err / samples;
      if (fabs(err) > fabs(worst)) worst = err;
    }
  }
  printf("{\"radius\": %.17g, \"samples\": %d, \"worst_relative_error\": %.17g, \"mean_relative_error\": %.17g, \"whole_cells\": %ld, \"whole_cells_wrong\": %ld}\n", R, samples, worst, mean, whole, wrong_whole);
  return 0;
}
