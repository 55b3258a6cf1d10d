#include <math.h>
#include "coverage.h"

/* Volume of the unit cube below the plane m.q = alpha, with m >= 0 and m1 + m2 + m3 = 1
   (Scardovelli & Zaleski 2000, J. Comput. Phys. 164). */
static double PlaneCubeVolume(double m1, double m2, double m3, double alpha)
{
  double t, V;
  int    flip = 0;

  if (alpha <= 0) return 0;
  if (alpha >= 1) return 1;
  if (alpha > 0.5) { // the volume above is the mirror case
    alpha = 1 - alpha;
    flip  = 1;
  }
  if (m1 > m2) t = m1, m1 = m2, m2 = t;
  if (m2 > m3) t = m2, m2 = m3, m3 = t;
  if (m1 > m2) t = m1, m1 = m2, m2 = t;
  if (m1 < 1e-7) m1 = 1e-7; // a plane along an axis: the limit, within 1e-7
  if (m2 < 1e-7) m2 = 1e-7;
  {
    const double m12 = m1 + m2, d = 6 * m1 * m2 * m3;
    if (alpha < m1) V = alpha * alpha * alpha / d;
    else if (alpha < m2) V = alpha * (alpha - m1) / (2 * m2 * m3) + m1 * m1 / (6 * m2 * m3);
    else if (alpha < (m12 < m3 ? m12 : m3)) V = (alpha * alpha * (3 * m12 - alpha) + m1 * m1 * (m1 - 3 * alpha) + m2 * m2 * (m2 - 3 * alpha)) / d;
    else if (m3 < m12) V = (alpha * alpha * (3 - 2 * alpha) + m1 * m1 * (m1 - 3 * alpha) + m2 * m2 * (m2 - 3 * alpha) + m3 * m3 * (m3 - 3 * alpha)) / d;
    else V = (2 * alpha - m12) / (2 * m3);
  }
  return flip ? 1 - V : V;
}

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
  if (depth > 0) {
    const double g = 0.5 * h;
    double       s = 0;
    for (int k = 0; k < 8; k++) s += CoverageCube(x0 + (k & 1) * g, y0 + ((k >> 1) & 1) * g, z0 + ((k >> 2) & 1) * g, g, R, depth - 1);
    return 0.125 * s;
  }
  { /* the sphere as the plane normal to the direction of the cube's centre, at R less the mean
       sagitta h^2 / (12 R) of a sphere over a square of side h; the cube's volume below it */
    const double c[3] = {x0 + 0.5 * h, y0 + 0.5 * h, z0 + 0.5 * h}, r = sqrt(c[0] * c[0] + c[1] * c[1] + c[2] * c[2]);
    double       n[3], m[3], L1 = 0, s, below = 0;
    if (r == 0) return 1.0; // a sphere smaller than the cube's half diagonal: not a case the solver meets
    for (int e = 0; e < 3; e++) {
      n[e] = c[e] / r;
      m[e] = fabs(n[e]);
      L1 += m[e];
      if (n[e] < 0) below += n[e];
    }
    s = (R - h * h / (12.0 * R) - (n[0] * x0 + n[1] * y0 + n[2] * z0)) / h; // the cube's coordinates q: n.q < s inside
    return PlaneCubeVolume(m[0] / L1, m[1] / L1, m[2] / L1, (s - below) / L1);
  }
}

double CoverageCell(double cx, double cy, double cz, double R) { return CoverageCube(-cx, -cy, -cz, 1.0, R, R < COVERAGE_FINE ? 1 : 0); }
