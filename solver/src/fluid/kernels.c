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

   One pass over the row: each node pulls its 27 populations (stream), takes the moments (2.3),
   and relaxes them with BGK (2.2). The 27-loops are unrolled so the populations stay in
   registers, and the compiler vectorises across x; the row sums for the diagnostics are
   taken afterwards in a short scalar loop (a vector reduction would reorder the additions). */
static inline void CollideStreamRow(const double *restrict src, double *restrict dst, size_t slab, const ptrdiff_t pull[], size_t n, const KernelParams *p, KernelScratch *s, KernelRowSums *sums, const bool forced)
{
  double *restrict rho = s->rho, *restrict ux = s->ux, *restrict jxs = s->j[0], *restrict jys = s->j[1], *restrict jzs = s->j[2], *restrict u2 = s->usq;
  const double     omega = p->omega, fx = forced ? p->force[0] : 0.0, fy = forced ? p->force[1] : 0.0, fz = forced ? p->force[2] : 0.0;
  const double     source = 1.0 - 0.5 * omega; // Guo's prefactor (1 - 1/(2 tau))
  ptrdiff_t              in[LATTICE_Q], out[LATTICE_Q];
  double                 sa[LATTICE_Q], sb[LATTICE_Q], sc[LATTICE_Q]; // Guo's source, split into row constants
  double                 srho = 0, sjx = 0, sjy = 0, sjz = 0, sux = 0, sjabs = 0, umax2 = 0;

  for (int i = 0; i < LATTICE_Q; i++) {
    const double cf = LATTICE_C[i][0] * fx + LATTICE_C[i][1] * fy + LATTICE_C[i][2] * fz;
    in[i]           = (ptrdiff_t)(i * slab) + pull[i];
    out[i]          = (ptrdiff_t)(i * slab);
    /* S_i = (1 - 1/(2 tau)) w_i [3 (c_i - u).F + 9 (c_i.u)(c_i.F)] = sa_i + sb_i (c_i.u) - sc_i (u.F) */
    sa[i] = source * LATTICE_W[i] * 3.0 * cf;
    sb[i] = source * LATTICE_W[i] * 9.0 * cf;
    sc[i] = source * LATTICE_W[i] * 3.0;
  }
#pragma GCC ivdep
  for (size_t x = 0; x < n; x++) { // the 27 rows in and out never overlap
    double f[LATTICE_Q], d = 0, jx = 0, jy = 0, jz = 0;
#pragma GCC unroll 27
    for (int i = 0; i < LATTICE_Q; i++) {
      f[i] = src[in[i] + (ptrdiff_t)x];
      d += f[i];
      jx += LATTICE_C[i][0] * f[i];
      jy += LATTICE_C[i][1] * f[i];
      jz += LATTICE_C[i][2] * f[i];
    }
    const double inv = 1.0 / (1.0 + d);
    const double vx = (jx + 0.5 * fx) * inv, vy = (jy + 0.5 * fy) * inv, vz = (jz + 0.5 * fz) * inv; // Guo's half-force velocity
    const double usq = vx * vx + vy * vy + vz * vz, uf = vx * fx + vy * fy + vz * fz;
#pragma GCC unroll 27
    for (int i = 0; i < LATTICE_Q; i++) {
      const double cu  = LATTICE_C[i][0] * vx + LATTICE_C[i][1] * vy + LATTICE_C[i][2] * vz;
      const double feq = LATTICE_W[i] * (d + (1.0 + d) * (3.0 * cu + 4.5 * cu * cu - 1.5 * usq));
      double       g   = f[i] - omega * (f[i] - feq);
      if (forced) g += sa[i] + sb[i] * cu - sc[i] * uf;
      dst[out[i] + (ptrdiff_t)x] = g;
    }
    rho[x] = d;
    ux[x]  = vx;
    jxs[x] = jx;
    jys[x] = jy;
    jzs[x] = jz;
    u2[x]  = usq;
  }
  for (size_t x = 0; x < n; x++) {
    srho += rho[x];
    sux += ux[x];
    sjx += jxs[x];
    sjy += jys[x];
    sjz += jzs[x];
    sjabs += fabs(jxs[x]) + fabs(jys[x]) + fabs(jzs[x]);
    umax2 = u2[x] > umax2 ? u2[x] : umax2;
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
