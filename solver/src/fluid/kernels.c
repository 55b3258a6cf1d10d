#include <math.h>
#include "kernels.h"
#include "lattice.h"

void KernelEquilibrium(double drho, const double u[3], double feq[])
{
  const double usq = u[0] * u[0] + u[1] * u[1] + u[2] * u[2];

  for (int i = 0; i < LATTICE_Q; i++) {
    const double cu = LATTICE_C[i][0] * u[0] + LATTICE_C[i][1] * u[1] + LATTICE_C[i][2] * u[2];
    feq[i]          = LATTICE_W[i] * (drho + (1.0 + drho) * (3.0 * cu + 4.5 * cu * cu - 1.5 * usq));
  }
}

/* The populations are stored as deviations f_i - w_i from the rest state, and the density as
   rho - 1, so that round-off does not swamp the small velocity terms (mass and momentum hold
   to about 1e-15 per step instead of 1e-12).

   Two passes over the row: moments (2.3) from the 27 pulled populations, then the BGK update
   (2.2) population by population. Both inner loops run over contiguous x and vectorise; the
   second pass re-reads the row from cache. */
static inline void CollideStreamRow(const double *restrict src, double *restrict dst, size_t slab, const ptrdiff_t pull[], size_t n, const KernelParams *p, KernelScratch *s, KernelRowSums *sums, const bool forced)
{
  double *restrict rho = s->rho, *restrict ux = s->ux, *restrict uy = s->uy, *restrict uz = s->uz;
  const double     omega = p->omega, fx = forced ? p->force[0] : 0.0, fy = forced ? p->force[1] : 0.0, fz = forced ? p->force[2] : 0.0;
  const double     source = 1.0 - 0.5 * omega; // Guo's prefactor (1 - 1/(2 tau))
  double           srho = 0, sjx = 0, sjy = 0, sjz = 0, sux = 0, sjabs = 0, umax2 = 0;

  for (size_t x = 0; x < n; x++) rho[x] = ux[x] = uy[x] = uz[x] = 0.0;
  for (int i = 0; i < LATTICE_Q; i++) {
    const double *restrict fi = src + i * slab + pull[i];
    const double cx = LATTICE_C[i][0], cy = LATTICE_C[i][1], cz = LATTICE_C[i][2];
    for (size_t x = 0; x < n; x++) {
      const double f = fi[x];
      rho[x] += f;
      ux[x] += cx * f;
      uy[x] += cy * f;
      uz[x] += cz * f;
    }
  }
  for (size_t x = 0; x < n; x++) {
    const double jx = ux[x], jy = uy[x], jz = uz[x], inv = 1.0 / (1.0 + rho[x]);
    srho += rho[x];
    sjx += jx;
    sjy += jy;
    sjz += jz;
    sjabs += fabs(jx) + fabs(jy) + fabs(jz);
    ux[x] = (jx + 0.5 * fx) * inv; // the half-force velocity of Guo's scheme
    uy[x] = (jy + 0.5 * fy) * inv;
    uz[x] = (jz + 0.5 * fz) * inv;
    sux += ux[x];
    const double u2 = ux[x] * ux[x] + uy[x] * uy[x] + uz[x] * uz[x];
    umax2           = u2 > umax2 ? u2 : umax2;
  }
  for (int i = 0; i < LATTICE_Q; i++) {
    const double *restrict fi = src + i * slab + pull[i];
    double *restrict       gi = dst + i * slab;
    const double           cx = LATTICE_C[i][0], cy = LATTICE_C[i][1], cz = LATTICE_C[i][2], w = LATTICE_W[i];
    for (size_t x = 0; x < n; x++) {
      const double cu  = cx * ux[x] + cy * uy[x] + cz * uz[x];
      const double usq = ux[x] * ux[x] + uy[x] * uy[x] + uz[x] * uz[x];
      const double feq = w * (rho[x] + (1.0 + rho[x]) * (3.0 * cu + 4.5 * cu * cu - 1.5 * usq));
      double       g   = fi[x] - omega * (fi[x] - feq);
      if (forced) g += source * w * (3.0 * ((cx - ux[x]) * fx + (cy - uy[x]) * fy + (cz - uz[x]) * fz) + 9.0 * cu * (cx * fx + cy * fy + cz * fz));
      gi[x] = g;
    }
  }
  sums->rho   = srho;
  sums->j[0]  = sjx;
  sums->j[1]  = sjy;
  sums->j[2]  = sjz;
  sums->ux    = sux;
  sums->jabs  = sjabs;
  sums->umax2 = umax2;
}

void KernelCollideStreamRow_BGK(const double *restrict src, double *restrict dst, size_t slab, const ptrdiff_t pull[], size_t n, const KernelParams *p, KernelScratch *s, KernelRowSums *sums)
{
  CollideStreamRow(src, dst, slab, pull, n, p, s, sums, false);
}

void KernelCollideStreamRow_BGKForced(const double *restrict src, double *restrict dst, size_t slab, const ptrdiff_t pull[], size_t n, const KernelParams *p, KernelScratch *s, KernelRowSums *sums)
{
  CollideStreamRow(src, dst, slab, pull, n, p, s, sums, true);
}
