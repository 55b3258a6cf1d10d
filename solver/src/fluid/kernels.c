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

   One pass over the row: each node reads its 27 populations where the step's pattern puts them
   (kernels.h), takes the moments (2.3), relaxes them with BGK (2.2) and stores them back; the
   row sums for the diagnostics are taken afterwards in a short scalar loop (a vector reduction
   would reorder the additions). */
/* Copy n doubles from the block buffer back into the lattice with plain stores: in place, the
   lines were just read and are in cache, so a store costs no read for ownership, and a line
   goes back to memory once, when the cache evicts it. */
static inline void StoreRow(double *dst, const double *restrict src, size_t n)
{
  size_t x = 0;

#if defined(__AVX512F__)
  for (; x + 8 <= n; x += 8) _mm512_storeu_pd(dst + x, _mm512_loadu_pd(src + x));
  if (x < n) { // the tail in one masked store (GCC makes a scalar loop a call to memmove, 5% of a step at lx = 50)
    const __mmask8 tail = (__mmask8)((1u << (n - x)) - 1);
    _mm512_mask_storeu_pd(dst + x, tail, _mm512_maskz_loadu_pd(tail, src + x));
  }
#else
  for (; x < n; x++) dst[x] = src[x];
#endif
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

#define PSM_LANES 8 // covered nodes collided side by side, one 512-bit vector of each quantity
size_t KernelLanes(void) { return PSM_LANES; }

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

/* c^T M c for a lattice direction c, M symmetric with diagonal m and doubled off-diagonal
   (2 m_xy, 2 m_xz, 2 m_yz) in o: adds and subtracts only, as Dot. */
static inline double Quad(const int c[3], double mxx, double myy, double mzz, double oxy, double oxz, double oyz)
{
  double s = -0.0;

  if (c[0]) s += mxx;
  if (c[1]) s += myy;
  if (c[2]) s += mzz;
  if (c[0] && c[1]) s = c[0] == c[1] ? s + oxy : s - oxy;
  if (c[0] && c[2]) s = c[0] == c[2] ? s + oxz : s - oxz;
  if (c[1] && c[2]) s = c[1] == c[2] ? s + oyz : s - oyz;
  return s;
}

/* The lanes of the window from w that the covered nodes c .. c + m - 1 fill (on), their B, and
   their solids' sums in the solids' order: sum B_n, U = sum B_n u_n, T = sum B_n u_n u_n (diagonal
   Td, doubled off-diagonal To) and tr T. */
static inline __attribute__((always_inline)) void GatherSolids(const KernelCover *cover, size_t c, size_t m, size_t w, int64_t on[], double B[], double Bs[], double U[3][PSM_LANES], double Td[3][PSM_LANES], double To[3][PSM_LANES], double tr[])
{
  for (size_t k = 0; k < PSM_LANES; k++) {
    on[k] = 0;
    B[k] = Bs[k] = tr[k] = 0;
    for (int e = 0; e < 3; e++) U[e][k] = Td[e][k] = To[e][k] = 0;
  }
  for (size_t q = c; q < c + m; q++) { // each covered node's solids, summed in their order
    const size_t k = (size_t)cover->x[q] - w;
    double       b = 0, u[3] = {0, 0, 0}, td[3] = {0, 0, 0}, to[3] = {0, 0, 0}, t = 0;
    for (int n = cover->first[q]; n < cover->first[q + 1]; n++) {
      const KernelSolid *o = &cover->solid[n];
      b += o->B;
      for (int e = 0; e < 3; e++) {
        u[e] += o->B * o->u[e];
        td[e] += o->B * o->u[e] * o->u[e];
      }
      to[0] += 2.0 * o->B * o->u[0] * o->u[1];
      to[1] += 2.0 * o->B * o->u[0] * o->u[2];
      to[2] += 2.0 * o->B * o->u[1] * o->u[2];
      t += o->B * (o->u[0] * o->u[0] + o->u[1] * o->u[1] + o->u[2] * o->u[2]);
    }
    on[k] = 1;
    B[k]  = cover->B[q];
    Bs[k] = b;
    tr[k] = t;
    for (int e = 0; e < 3; e++) {
      U[e][k]  = u[e];
      Td[e][k] = td[e];
      To[e][k] = to[e];
    }
  }
}

/* Each solid's momentum at the covered nodes c .. c + m - 1 of the window from w, B_n (F + 2 j -
   rho u - rho u_n) with the fluid's velocity v of the window's lanes, and where forced the
   plain kernel's u_x of the node corrected for the fluid's share of the force. */
static inline __attribute__((always_inline)) void SolidMomenta(const KernelParams *p, bool forced, const KernelCover *cover, size_t c, size_t m, size_t w, const double v[3][PSM_LANES], const KernelScratch *s)
{
  for (size_t q = c; q < c + m; q++) { // each solid's momentum
    const size_t k = (size_t)cover->x[q] - w, x = (size_t)cover->x[q];
    const double rho = 1.0 + s->rho[x], j[3] = {s->j[0][x], s->j[1][x], s->j[2][x]};
    for (int n = cover->first[q]; n < cover->first[q + 1]; n++) {
      KernelSolid *o = &cover->solid[n];
      for (int e = 0; e < 3; e++) o->dp[e] = o->B * ((forced ? p->force[e] : 0.0) + 2.0 * j[e] - rho * (v[e][k] + o->u[e]));
    }
    if (forced) s->ux[x] += -0.5 * cover->B[q] * p->force[0] / rho; // u_x here less u_x of the plain kernel
  }
}

/* The covered nodes c .. c + m - 1 of the block that starts at x0, all within the window of
   PSM_LANES nodes from w = x[c], collided again with (2.9) into the block buffer, side by side in
   vector lanes: lane k is node w + k, whose populations and moments (from the row pass: the same
   populations) load as vectors; lanes no solid covers are computed and not stored. The solids of
   a node enter the fluid's update only through their sum
     sum_n B_n f^eq_i(rho, u_n) = w_i (d sum_n B_n + rho (3 c_i.U + 9/2 c_i.T.c_i - 3/2 tr T)),
   U = sum_n B_n u_n, T = sum_n B_n u_n u_n, so a node pays the same whatever number of solids
   cover it. Each solid's momentum is its own, B_n (F + 2 j - rho u - rho u_n), as kernels.h. */
static inline __attribute__((always_inline)) void CollideWindowPSM(const double *lattice, const ptrdiff_t in[], double *restrict row, size_t x0, const KernelParams *p, bool forced, const KernelCover *cover, size_t c, size_t m, const KernelScratch *s)
{
  const double omega = p->omega, fx = forced ? p->force[0] : 0.0, fy = forced ? p->force[1] : 0.0, fz = forced ? p->force[2] : 0.0;
  const size_t w = (size_t)cover->x[c];
  double       f[LATTICE_Q][PSM_LANES], B[PSM_LANES], Bs[PSM_LANES], U[3][PSM_LANES], Td[3][PSM_LANES], To[3][PSM_LANES], tr[PSM_LANES], v[3][PSM_LANES];
  int64_t      on[PSM_LANES]; // as wide as a double, so the lanes stay PSM_LANES
  double *restrict out = row + (w - x0); // lane k's place in the block buffer
  const double *restrict dr = s->rho + w, *restrict jx = s->j[0] + w, *restrict jy = s->j[1] + w, *restrict jz = s->j[2] + w;

  for (int i = 0; i < LATTICE_Q; i++)
    for (size_t k = 0; k < PSM_LANES; k++) f[i][k] = lattice[in[i] + (ptrdiff_t)(w + k)];
  GatherSolids(cover, c, m, w, on, B, Bs, U, Td, To, tr);
  for (size_t k = 0; k < PSM_LANES; k++) { // in vector lanes
    const double dd = dr[k], a = 1.0 + dd, Bk = B[k], wf = 1.0 - Bk, wo = wf * omega; // the fluid's share of the node and its relaxation
    const double Fx = wf * fx, Fy = wf * fy, Fz = wf * fz, source = 1.0 - 0.5 * wo;           // its share of the force; Guo's prefactor for wo
    const double vx = (jx[k] + 0.5 * Fx) / a, vy = (jy[k] + 0.5 * Fy) / a, vz = (jz[k] + 0.5 * Fz) / a;
    const double usq = vx * vx + vy * vy + vz * vz, uF = vx * Fx + vy * Fy + vz * Fz, b = -1.5 * usq;
    const double sd = dd * Bs[k], st = -1.5 * tr[k], Ux = U[0][k], Uy = U[1][k], Uz = U[2][k];
    const double txx = Td[0][k], tyy = Td[1][k], tzz = Td[2][k], txy = To[0][k], txz = To[1][k], tyz = To[2][k];
    { // the rest population: its bounce-back is -B f^eq_0
      const double feq = LATTICE_W[0] * (dd + a * b), acc = LATTICE_W[0] * (sd + a * st);
      double       g0  = f[0][k] + wo * (feq - f[0][k]) - Bk * feq + acc;
      if (forced) g0 -= source * LATTICE_W[0] * 3.0 * uF;
      if (on[k]) out[k] = g0;
    }
#pragma GCC unroll 13
    for (int i = 1; i < LATTICE_Q; i += 2) { // the pairs (i, -i), as in the row pass
      const double cu = Dot(LATTICE_C[i], vx, vy, vz), W = LATTICE_W[i];
      const double sym = W * (dd + a * (4.5 * cu * cu + b)), asym = 3.0 * W * a * cu;
      const double cU = Dot(LATTICE_C[i], Ux, Uy, Uz), cTc = Quad(LATTICE_C[i], txx, tyy, tzz, txy, txz, tyz);
      const double ssym = W * (sd + a * (4.5 * cTc + st)), sasym = 3.0 * W * a * cU; // the solids' equilibria, summed
      const double fp = f[i][k], fm = f[i + 1][k];
      double       gp = fp + wo * (sym + asym - fp) + Bk * (fm - fp - (sym - asym)) + ssym + sasym;
      double       gm = fm + wo * (sym - asym - fm) + Bk * (fp - fm - (sym + asym)) + ssym - sasym;
      if (forced) {
        const double cF = Dot(LATTICE_C[i], Fx, Fy, Fz), t = source * W * (9.0 * cu * cF - 3.0 * uF), sa = source * W * 3.0 * cF;
        gp += t + sa;
        gm += t - sa;
      }
      if (on[k]) {
        out[i * KERNEL_BLOCK + k]       = gp;
        out[(i + 1) * KERNEL_BLOCK + k] = gm;
      }
    }
    v[0][k] = vx;
    v[1][k] = vy;
    v[2][k] = vz;
  }
  SolidMomenta(p, forced, cover, c, m, w, v, s);
}
#endif

/* Collide nodes x0 .. x1 - 1 of the row: node x's population i is read at f[in[i] + x] and its
   new value stored at out[out_at[i] + x + shift] (the lattice itself, or the block buffer). The
   moments go to the scratch arrays. The 27-loops are unrolled so the populations stay in
   registers, and the compiler vectorises across x: no node stores where another node reads (the
   AA pattern, kernels.h), whence ivdep. */
static inline __attribute__((always_inline)) void CollideNodes(const double *f, const ptrdiff_t in[], double *out, const ptrdiff_t out_at[], ptrdiff_t shift, size_t x0, size_t x1, const KernelParams *p, KernelScratch *s, const double sa[], const double sb[], const double sc[], const bool forced)
{
  double *restrict rho = s->rho, *restrict ux = s->ux, *restrict jxs = s->j[0], *restrict jys = s->j[1], *restrict jzs = s->j[2], *restrict u2 = s->usq;
  const double     omega = p->omega, fx = forced ? p->force[0] : 0.0, fy = forced ? p->force[1] : 0.0, fz = forced ? p->force[2] : 0.0;

#pragma GCC ivdep
  for (size_t x = x0; x < x1; x++) {
    const ptrdiff_t k = (ptrdiff_t)x + shift; // place in out
    double f_[LATTICE_Q], d = 0, jx = -0.0, jy = -0.0, jz = -0.0;
#pragma GCC unroll 27
    for (int i = 0; i < LATTICE_Q; i++) {
      f_[i] = f[in[i] + (ptrdiff_t)x];
      d += f_[i];
      if (LATTICE_C[i][0]) jx = LATTICE_C[i][0] > 0 ? jx + f_[i] : jx - f_[i];
      if (LATTICE_C[i][1]) jy = LATTICE_C[i][1] > 0 ? jy + f_[i] : jy - f_[i];
      if (LATTICE_C[i][2]) jz = LATTICE_C[i][2] > 0 ? jz + f_[i] : jz - f_[i];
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
      double       g   = f_[0] + omega * (feq - f_[0]);
      if (forced) g -= sc[0] * uf;
      out[out_at[0] + k] = g;
    }
#pragma GCC unroll 13
    for (int i = 1; i < LATTICE_Q; i += 2) {
      const double cu   = Dot(LATTICE_C[i], vx, vy, vz);
      const double sym  = LATTICE_W[i] * (d + a * (4.5 * cu * cu + b));
      const double asym = 3.0 * LATTICE_W[i] * a * cu;
      double       gp   = f_[i] + omega * (sym + asym - f_[i]);
      double       gm   = f_[i + 1] + omega * (sym - asym - f_[i + 1]);
      if (forced) {
        const double t = sb[i] * cu - sc[i] * uf;
        gp += t + sa[i];
        gm += t - sa[i];
      }
      out[out_at[i] + k]     = gp;
      out[out_at[i + 1] + k] = gm;
    }
    rho[x] = d;
    ux[x]  = vx;
    jxs[x] = jx;
    jys[x] = jy;
    jzs[x] = jz;
    u2[x]  = usq;
  }
}

/* One row (kernels.h). A row no solid covers is collided straight into the lattice. A covered
   row goes through the block buffer: the covered nodes of each block are collided again from the
   same populations (which the lattice still holds) before the block is stored back. */
static inline void CollideStreamRow(double *f, const ptrdiff_t read[], const ptrdiff_t write[], size_t n, const KernelParams *p, KernelScratch *s, KernelRowSums *sums, const bool forced, const KernelCover *cover)
{
  const double *restrict rho = s->rho, *restrict ux = s->ux, *restrict jxs = s->j[0], *restrict jys = s->j[1], *restrict jzs = s->j[2], *restrict u2 = s->usq;
  const double           fx = forced ? p->force[0] : 0.0, fy = forced ? p->force[1] : 0.0, fz = forced ? p->force[2] : 0.0;
  const double           source = 1.0 - 0.5 * p->omega; // Guo's prefactor (1 - 1/(2 tau))
  double                 sa[LATTICE_Q], sb[LATTICE_Q], sc[LATTICE_Q]; // Guo's source, split into row constants
  double                 umax2 = 0;

  for (int i = 0; i < LATTICE_Q; i++) {
    const double cf = LATTICE_C[i][0] * fx + LATTICE_C[i][1] * fy + LATTICE_C[i][2] * fz;
    /* S_i = (1 - 1/(2 tau)) w_i [3 (c_i - u).F + 9 (c_i.u)(c_i.F)] = sa_i + sb_i (c_i.u) - sc_i (u.F) */
    sa[i] = source * LATTICE_W[i] * 3.0 * cf;
    sb[i] = source * LATTICE_W[i] * 9.0 * cf;
    sc[i] = source * LATTICE_W[i] * 3.0;
  }
#if !defined(LBDEM_FLUID_ONLY) // (solver/Makefile: build/fluid-only, the clear fluid's baseline)
  if (cover) {
    double *restrict row = s->row;
    ptrdiff_t        block[LATTICE_Q];
    size_t           c = 0; // next covered node
    for (int i = 0; i < LATTICE_Q; i++) block[i] = (ptrdiff_t)(i * KERNEL_BLOCK);
    for (size_t x0 = 0; x0 < n; x0 += KERNEL_BLOCK) {
      const size_t nb = n - x0 < KERNEL_BLOCK ? n - x0 : KERNEL_BLOCK;
      CollideNodes(f, read, row, block, -(ptrdiff_t)x0, x0, x0 + nb, p, s, sa, sb, sc, forced);
      while (c < cover->n && (size_t)cover->x[c] < x0 + nb) { // a window of PSM_LANES nodes from the next covered one
        const size_t x = (size_t)cover->x[c], end = x + PSM_LANES < x0 + nb ? x + PSM_LANES : x0 + nb;
        size_t       m   = 0;
        while (c + m < cover->n && (size_t)cover->x[c + m] < end) m++;
        CollideWindowPSM(f, read, row, x0, p, forced, cover, c, m, s);
        c += m;
      }
      for (int i = 0; i < LATTICE_Q; i++) StoreRow(f + write[i] + x0, row + i * KERNEL_BLOCK, nb);
    }
  } else
#endif
    CollideNodes(f, read, f, write, 0, 0, n, p, s, sa, sb, sc, forced);
  /* x is periodic within the row: the ghost before node 0 is node n - 1 and the ghost after
     node n - 1 is node 0, for the populations that cross them (c_x = +1 and -1). */
  for (int i = 0; i < LATTICE_Q; i++) {
    double *r = f + write[i];
    if (LATTICE_C[i][0] > 0) StreamStoreGhost(r - 1, r[n - 1], (uintptr_t)r % 64 == 0);
    if (LATTICE_C[i][0] < 0) StreamStoreGhost(r + n, r[0], (uintptr_t)r % 64 == 0 && (uintptr_t)(r + n) % 64 == 0);
  }
  ExactInt erho = 0, ejx = 0, ejy = 0, ejz = 0, eux = 0, ejabs = 0; // in registers: sums may alias the row
  bool     finite = true;
  for (size_t x0 = 0; x0 < n; x0 += EXACT_CHUNK) {
    const size_t x1 = x0 + EXACT_CHUNK < n ? x0 + EXACT_CHUNK : n;
    double       srho = 0, sjx = 0, sjy = 0, sjz = 0, sux = 0, sjabs = 0;
    for (size_t x = x0; x < x1; x++) {
      srho += rho[x];
      sux += ux[x];
      sjx += jxs[x];
      sjy += jys[x];
      sjz += jzs[x];
      sjabs += fabs(jxs[x]) + fabs(jys[x]) + fabs(jzs[x]);
      umax2 = u2[x] > umax2 ? u2[x] : umax2;
    }
    if (!isfinite(srho + sux + sjabs)) { // |j| finite: so is each j (a sum of finite terms that overflows is not finite either)
      finite = false;
      continue;
    }
    erho += ExactFromDouble(srho);
    ejx += ExactFromDouble(sjx);
    ejy += ExactFromDouble(sjy);
    ejz += ExactFromDouble(sjz);
    eux += ExactFromDouble(sux);
    ejabs += ExactFromDouble(sjabs);
  }
  *sums = (KernelRowSums){.rho = erho, .j = {ejx, ejy, ejz}, .ux = eux, .jabs = ejabs, .umax2 = umax2, .finite = finite};
}

void KernelCollideStreamRow_BGK(double *f, const ptrdiff_t read[], const ptrdiff_t write[], size_t n, const KernelParams *p, KernelScratch *s, KernelRowSums *sums)
{
  CollideStreamRow(f, read, write, n, p, s, sums, false, NULL);
}

void KernelCollideStreamRow_BGKForced(double *f, const ptrdiff_t read[], const ptrdiff_t write[], size_t n, const KernelParams *p, KernelScratch *s, KernelRowSums *sums)
{
  CollideStreamRow(f, read, write, n, p, s, sums, true, NULL);
}

void KernelCollideStreamRow_PSM(double *f, const ptrdiff_t read[], const ptrdiff_t write[], size_t n, const KernelParams *p, KernelScratch *s, KernelRowSums *sums, const KernelCover *cover)
{
  CollideStreamRow(f, read, write, n, p, s, sums, false, cover);
}

void KernelCollideStreamRow_PSMForced(double *f, const ptrdiff_t read[], const ptrdiff_t write[], size_t n, const KernelParams *p, KernelScratch *s, KernelRowSums *sums, const KernelCover *cover)
{
  CollideStreamRow(f, read, write, n, p, s, sums, true, cover);
}
