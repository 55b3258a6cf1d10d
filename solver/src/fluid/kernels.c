#include <math.h>
#include <stdint.h>
#include <immintrin.h>
#include "kernels.h"

#define KERNEL_BLOCK 64 // nodes per block: 27 x 64 new populations (14 KB) stay in L1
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
/* Copy n doubles to memory with non-temporal (streaming) stores: the 27 output rows are not
   read again this step, so writing them past the caches saves the read-for-ownership of every
   line (a third of the traffic; 39 against 28 MLUPS for a plain copy of the 54 streams here).
   Unaligned ends are stored normally. */
static inline void StreamStore(double *restrict dst, const double *restrict src, size_t n)
{
  size_t x = 0;

#if defined(__AVX512F__)
  const size_t lane = 8;
#elif defined(__AVX__)
  const size_t lane = 4;
#else
  const size_t lane = 2;
#endif
  for (; x < n && ((uintptr_t)(dst + x) % (lane * sizeof(double))); x++) dst[x] = src[x];
  for (; x + lane <= n; x += lane) {
#if defined(__AVX512F__)
    _mm512_stream_pd(dst + x, _mm512_loadu_pd(src + x));
#elif defined(__AVX__)
    _mm256_stream_pd(dst + x, _mm256_loadu_pd(src + x));
#else
    _mm_stream_pd(dst + x, _mm_loadu_pd(src + x));
#endif
  }
  for (; x < n; x++) dst[x] = src[x];
}

/* Write g into the x ghost at slot, a double before the row or just after it. Where slot opens
   a line of its own padding (kernels.h), the whole line is streamed with g in every lane: no
   read for ownership, and nothing else lives there. Otherwise (the end of a row whose length
   is not a whole number of lines) the line holds the row's last nodes, just stored through the
   cache, and a plain store is as cheap. */
static inline void StreamStoreGhost(double *slot, double g, bool line_is_padding)
{
  if (!line_is_padding) {
    *slot = g;
    return;
  }
  double *line = (double *)((uintptr_t)slot & ~(uintptr_t)63);
#if defined(__AVX512F__)
  _mm512_stream_pd(line, _mm512_set1_pd(g));
#elif defined(__AVX__)
  _mm256_stream_pd(line, _mm256_set1_pd(g));
  _mm256_stream_pd(line + 4, _mm256_set1_pd(g));
#else
  for (int k = 0; k < 8; k += 2) _mm_stream_pd(line + k, _mm_set1_pd(g));
#endif
}

void KernelStreamFence(void) { _mm_sfence(); }

size_t KernelBlock(void) { return KERNEL_BLOCK; }

/* c . v for a lattice direction whose components are -1, 0 or 1, as adds and subtracts only.
   The loops over directions are unrolled, so c is a constant and the zero terms vanish; without
   -ffast-math a multiplication by 0.0 would not (0 x Inf is NaN), and the kernel would spend a
   third of its instructions on them. -0.0 is the exact identity of addition. */
static inline double Dot(const int c[3], double vx, double vy, double vz)
{
  double s = -0.0;

  if (c[0]) s = c[0] > 0 ? s + vx : s - vx;
  if (c[1]) s = c[1] > 0 ? s + vy : s - vy;
  if (c[2]) s = c[2] > 0 ? s + vz : s - vz;
  return s;
}

#if !defined(LBDEM_FLUID_ONLY)
static double CollideNodePSM(const double *restrict src, size_t slab, double *restrict dst, size_t stride, const ptrdiff_t pull[], const KernelParams *p, bool forced, double B, KernelSolid *solids, int nsolids)
{
  /* The 27 directions as arrays of doubles, so that the loops below run in vector registers. */
  static const double CX[LATTICE_Q] = {0, 1, -1, 0, 0, 0, 0, 1, -1, 1, -1, 1, -1, 1, -1, 0, 0, 0, 0, 1, -1, 1, -1, 1, -1, -1, 1};
  static const double CY[LATTICE_Q] = {0, 0, 0, 1, -1, 0, 0, 1, -1, -1, 1, 0, 0, 0, 0, 1, -1, 1, -1, 1, -1, 1, -1, -1, 1, 1, -1};
  static const double CZ[LATTICE_Q] = {0, 0, 0, 0, 0, 1, -1, 0, 0, 0, 0, 1, -1, -1, 1, 1, -1, -1, 1, 1, -1, -1, 1, 1, -1, 1, -1};
  const double        omega = p->omega, w = 1.0 - B, wo = w * omega; // the fluid's share of the node and its relaxation
  const double        F[3] = {forced ? w * p->force[0] : 0.0, forced ? w * p->force[1] : 0.0, forced ? w * p->force[2] : 0.0};
  const double        source = 1.0 - 0.5 * wo; // Guo's prefactor for the relaxation (1 - B) omega
  double              f[LATTICE_Q], feq[LATTICE_Q], acc[LATTICE_Q], d = 0, j[3] = {0, 0, 0}, u[3], usq, uF, rho;

#pragma GCC unroll 27
  for (int i = 0; i < LATTICE_Q; i++) f[i] = src[i * slab + pull[i]];
#pragma GCC unroll 27
  for (int i = 0; i < LATTICE_Q; i++) {
    d += f[i];
    j[0] += CX[i] * f[i];
    j[1] += CY[i] * f[i];
    j[2] += CZ[i] * f[i];
  }
  rho = 1.0 + d;
  for (int e = 0; e < 3; e++) u[e] = (j[e] + 0.5 * F[e]) / rho; // Guo's half-force velocity
  usq = u[0] * u[0] + u[1] * u[1] + u[2] * u[2];
  uF  = u[0] * F[0] + u[1] * F[1] + u[2] * F[2];
#pragma GCC unroll 27
  for (int i = 0; i < LATTICE_Q; i++) {
    const double cu = CX[i] * u[0] + CY[i] * u[1] + CZ[i] * u[2];
    feq[i]          = LATTICE_W[i] * (d + rho * (3.0 * cu + 4.5 * cu * cu - 1.5 * usq));
    acc[i]          = 0;
  }
  /* Each solid: B_n f^eq_i(rho, u_s) (2.10); the momentum it takes, -sum_i c_i B_n Omega^s_i,
     is B_n (2 j - rho u - rho u_s) from the moments of the populations, plus its share B_n F of
     the body force. */
  for (int n = 0; n < nsolids; n++) {
    KernelSolid *s   = &solids[n];
    const double us2 = s->u[0] * s->u[0] + s->u[1] * s->u[1] + s->u[2] * s->u[2], Bn = s->B;
#pragma GCC unroll 27
    for (int i = 0; i < LATTICE_Q; i++) {
      const double cu = CX[i] * s->u[0] + CY[i] * s->u[1] + CZ[i] * s->u[2];
      acc[i] += Bn * LATTICE_W[i] * (d + rho * (3.0 * cu + 4.5 * cu * cu - 1.5 * us2));
    }
    for (int e = 0; e < 3; e++) s->dp[e] = Bn * ((forced ? p->force[e] : 0.0) + 2.0 * j[e] - rho * (u[e] + s->u[e]));
  }
  /* The fluid's part, (1 - B) BGK with Guo's source, and B (f_-i - f_i - f^eq_-i(u)) of every
     solid's operator, with the solids' f^eq_i(u_s) */
#pragma GCC unroll 27
  for (int i = 0; i < LATTICE_Q; i++) {
    const int    o  = LATTICE_OPP[i];
    const double cu = CX[i] * u[0] + CY[i] * u[1] + CZ[i] * u[2], cF = CX[i] * F[0] + CY[i] * F[1] + CZ[i] * F[2];
    double       g  = f[i] + wo * (feq[i] - f[i]) + B * (f[o] - f[i] - feq[o]) + acc[i];
    if (forced) g += source * LATTICE_W[i] * (3.0 * (cF - uF) + 9.0 * cu * cF);
    dst[i * stride] = g;
  }
  return forced ? -0.5 * B * p->force[0] / rho : 0.0; // u_x here less u_x of the plain kernel
}
#endif

static inline void CollideStreamRow(const double *restrict src, double *restrict dst, size_t slab, const ptrdiff_t pull[], size_t n, const KernelParams *p, KernelScratch *s, KernelRowSums *sums, const bool forced, const KernelCover *cover)
{
  double *restrict rho = s->rho, *restrict ux = s->ux, *restrict jxs = s->j[0], *restrict jys = s->j[1], *restrict jzs = s->j[2], *restrict u2 = s->usq, *restrict row = s->row;
  const double     omega = p->omega, fx = forced ? p->force[0] : 0.0, fy = forced ? p->force[1] : 0.0, fz = forced ? p->force[2] : 0.0;
  const double     source = 1.0 - 0.5 * omega; // Guo's prefactor (1 - 1/(2 tau))
  ptrdiff_t              in[LATTICE_Q], out[LATTICE_Q];
  double                 sa[LATTICE_Q], sb[LATTICE_Q], sc[LATTICE_Q]; // Guo's source, split into row constants
  double                 srho = 0, sjx = 0, sjy = 0, sjz = 0, sux = 0, sjabs = 0, umax2 = 0;
#if !defined(LBDEM_FLUID_ONLY)
  size_t c = 0; // next covered node
#endif
  double                 node0[LATTICE_Q];          // the row's first node, for the ghost after its end

  for (int i = 0; i < LATTICE_Q; i++) {
    const double cf = LATTICE_C[i][0] * fx + LATTICE_C[i][1] * fy + LATTICE_C[i][2] * fz;
    in[i]           = (ptrdiff_t)(i * slab) + pull[i];
    out[i]          = (ptrdiff_t)(i * KERNEL_BLOCK); // into the block buffer, streamed out below
    /* S_i = (1 - 1/(2 tau)) w_i [3 (c_i - u).F + 9 (c_i.u)(c_i.F)] = sa_i + sb_i (c_i.u) - sc_i (u.F) */
    sa[i] = source * LATTICE_W[i] * 3.0 * cf;
    sb[i] = source * LATTICE_W[i] * 9.0 * cf;
    sc[i] = source * LATTICE_W[i] * 3.0;
  }
  for (size_t x0 = 0; x0 < n; x0 += KERNEL_BLOCK) {
    const size_t nb = n - x0 < KERNEL_BLOCK ? n - x0 : KERNEL_BLOCK;
#pragma GCC ivdep
    for (size_t x = x0; x < x0 + nb; x++) { // the 27 rows in and out never overlap
      const ptrdiff_t k = (ptrdiff_t)(x - x0); // place in the block buffer
      double f[LATTICE_Q], d = 0, jx = -0.0, jy = -0.0, jz = -0.0;
#pragma GCC unroll 27
      for (int i = 0; i < LATTICE_Q; i++) {
        f[i] = src[in[i] + (ptrdiff_t)x];
        d += f[i];
        if (LATTICE_C[i][0]) jx = LATTICE_C[i][0] > 0 ? jx + f[i] : jx - f[i];
        if (LATTICE_C[i][1]) jy = LATTICE_C[i][1] > 0 ? jy + f[i] : jy - f[i];
        if (LATTICE_C[i][2]) jz = LATTICE_C[i][2] > 0 ? jz + f[i] : jz - f[i];
      }
      const double inv = 1.0 / (1.0 + d), a = 1.0 + d;
      const double vx = (jx + 0.5 * fx) * inv, vy = (jy + 0.5 * fy) * inv, vz = (jz + 0.5 * fz) * inv; // Guo's half-force velocity
      const double usq = vx * vx + vy * vy + vz * vz, uf = vx * fx + vy * fy + vz * fz, b = -1.5 * usq;
      /* The rest population, then the 13 pairs (i, -i) (LATTICE_OPP[i] = i + 1 for odd i): with
         c_-i = -c_i, the equilibria are a symmetric part plus or minus an antisymmetric one,
         w (rho - 1 + rho (9/2 (c.u)^2 - 3/2 u^2)) +- 3 w rho (c.u), and so is Guo's source,
         (sb (c.u) - sc (u.F)) +- sa; each pair costs about one population and a half. */
      {
        const double feq = LATTICE_W[0] * (d + a * b);
        double       g   = f[0] + omega * (feq - f[0]);
        if (forced) g -= sc[0] * uf;
        row[out[0] + k] = g;
      }
#pragma GCC unroll 13
      for (int i = 1; i < LATTICE_Q; i += 2) {
        const double cu   = Dot(LATTICE_C[i], vx, vy, vz);
        const double sym  = LATTICE_W[i] * (d + a * (4.5 * cu * cu + b));
        const double asym = 3.0 * LATTICE_W[i] * a * cu;
        double       gp   = f[i] + omega * (sym + asym - f[i]);
        double       gm   = f[i + 1] + omega * (sym - asym - f[i + 1]);
        if (forced) {
          const double t = sb[i] * cu - sc[i] * uf;
          gp += t + sa[i];
          gm += t - sa[i];
        }
        row[out[i] + k]     = gp;
        row[out[i + 1] + k] = gm;
      }
      rho[x] = d;
      ux[x]  = vx;
      jxs[x] = jx;
      jys[x] = jy;
      jzs[x] = jz;
      u2[x]  = usq;
    }
#if !defined(LBDEM_FLUID_ONLY) // (solver/Makefile: build/fluid-only, the clear fluid's baseline)
    if (cover) // the covered nodes of the block again, with (2.9), while their populations are in cache
      for (; c < cover->n && (size_t)cover->x[c] < x0 + nb; c++) {
        const size_t x = (size_t)cover->x[c];
        ux[x] += CollideNodePSM(src + x, slab, row + (x - x0), KERNEL_BLOCK, pull, p, forced, cover->B[c], &cover->solid[cover->first[c]], cover->first[c + 1] - cover->first[c]);
      }
#endif
    if (x0 == 0)
      for (int i = 0; i < LATTICE_Q; i++) node0[i] = row[out[i]];
    for (int i = 0; i < LATTICE_Q; i++) StreamStore(dst + i * slab + x0, row + i * KERNEL_BLOCK, nb);
    /* x is periodic within the row: the ghost before node 0 is node n - 1 and the ghost after
       node n - 1 is node 0, for the populations that pull across them (c_x = +1 and -1). */
    if (x0 + nb == n)
      for (int i = 0; i < LATTICE_Q; i++) {
        double *r = dst + i * slab;
        if (LATTICE_C[i][0] > 0) StreamStoreGhost(r - 1, row[out[i] + (ptrdiff_t)(nb - 1)], (uintptr_t)r % 64 == 0);
        if (LATTICE_C[i][0] < 0) StreamStoreGhost(r + n, node0[i], (uintptr_t)(r + n) % 64 == 0);
      }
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
  CollideStreamRow(src, dst, slab, pull, n, p, s, sums, false, NULL);
}

void KernelCollideStreamRow_BGKForced(const double *restrict src, double *restrict dst, size_t slab, const ptrdiff_t pull[], size_t n, const KernelParams *p, KernelScratch *s, KernelRowSums *sums)
{
  CollideStreamRow(src, dst, slab, pull, n, p, s, sums, true, NULL);
}

void KernelCollideStreamRow_PSM(const double *restrict src, double *restrict dst, size_t slab, const ptrdiff_t pull[], size_t n, const KernelParams *p, KernelScratch *s, KernelRowSums *sums, const KernelCover *cover)
{
  CollideStreamRow(src, dst, slab, pull, n, p, s, sums, false, cover);
}

void KernelCollideStreamRow_PSMForced(const double *restrict src, double *restrict dst, size_t slab, const ptrdiff_t pull[], size_t n, const KernelParams *p, KernelScratch *s, KernelRowSums *sums, const KernelCover *cover)
{
  CollideStreamRow(src, dst, slab, pull, n, p, s, sums, true, cover);
}

