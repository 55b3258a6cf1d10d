#include <math.h>
#include "coverage.h"

/* Coverage of the cube [x0, x0 + h)^3, its corner given relative to the sphere's centre. */
static double CoverageCube(double x0, double y0, double z0, double h, double R, int depth)
{
  const double lo[3] = {x0, y0, z0};
  double       near = 0, far = 0;

  for (int e = 0; e < 3; e++) {
    const double a = lo[e], b = lo[e] + h;
    const double n = a > 0 ? a : (b < 0 ? -b : 0.0); // nearest point of the cube along e
    const double f = fabs(a) > fabs(b) ? fabs(a) : fabs(b);
    near += n * n;
    far += f * f;
  }
  if (far <= R * R) return 1.0;
  if (near >= R * R) return 0.0;
  if (depth == 0) {
    const double cx = x0 + 0.5 * h, cy = y0 + 0.5 * h, cz = z0 + 0.5 * h;
    const double e  = 0.5 + (R - sqrt(cx * cx + cy * cy + cz * cz)) / h - 0.084 * h / R;
    return e < 0 ? 0.0 : (e > 1 ? 1.0 : e);
  }
  {
    const double g = 0.5 * h;
    double       s = 0;
    for (int k = 0; k < 8; k++) s += CoverageCube(x0 + (k & 1) * g, y0 + ((k >> 1) & 1) * g, z0 + ((k >> 2) & 1) * g, g, R, depth - 1);
    return 0.125 * s;
  }
}

double CoverageCell(double cx, double cy, double cz, double R) { return CoverageCube(-cx, -cy, -cz, 1.0, R, COVERAGE_DEPTH); }
