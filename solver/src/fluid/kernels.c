#include <math.h>
#include <stdint.h>
#include <immintrin.h>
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

   One pass over the row: each node reads its 27 populations where the step's pattern puts them
   (kernels.h), takes the moments (2.3), relaxes them with BGK (2.2) and stores them back; the
   row sums for the diagnostics are taken afterwards in a short scalar loop (a vector reduction
   would reorder the additions). */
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

void KernelRowSolidsLayout(KernelRowSolids *rs, double *block, size_t n)
{
  double *a[KERNEL_ROW_SOLIDS];

  for (int k = 0; k < KERNEL_ROW_SOLIDS; k++) a[k] = block + k * n;
  *rs = (KernelRowSolids){a[0], a[1], {a[2], a[3], a[4]}, {a[5], a[6], a[7]}, {a[8], a[9], a[10]}, a[11], a[12], a[13]};
}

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

/* The moments of one node from its 27 populations (2.3), in the one order every kernel sums them. */
static inline __attribute__((always_inline)) void NodeMoments(const double f_[], double *d, double *jx, double *jy, double *jz)
{
  double m = 0, x = -0.0, y = -0.0, z = -0.0;

#pragma GCC unroll 27
  for (int i = 0; i < LATTICE_Q; i++) {
    m += f_[i];
    if (LATTICE_C[i][0]) x = LATTICE_C[i][0] > 0 ? x + f_[i] : x - f_[i];
    if (LATTICE_C[i][1]) y = LATTICE_C[i][1] > 0 ? y + f_[i] : y - f_[i];
    if (LATTICE_C[i][2]) z = LATTICE_C[i][2] > 0 ? z + f_[i] : z - f_[i];
  }
  *d  = m;
  *jx = x;
  *jy = y;
  *jz = z;
}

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

#if !defined(LBDEM_FLUID_ONLY)

/* The row's solids node by node (KernelScratch): at the covered nodes their B and their solids'
   sums in the solids' order, sum B_n, U = sum B_n u_n, T = sum B_n u_n u_n (diagonal Td, doubled
   off-diagonal To) and tr T; the other nodes hold zeros (the arrays start zero, and
   ClearRowSolids zeroes the covered nodes after their row). */
static void FillRowSolids(const KernelCover *cover, KernelScratch *s)
{
  KernelRowSolids *rs = &s->solids;

  for (size_t q = 0; q < cover->n; q++) { // each covered node's solids, summed in their order
    const size_t x = (size_t)cover->x[q];
    double       b = 0, u[3] = {0, 0, 0}, td[3] = {0, 0, 0}, to[3] = {0, 0, 0}, t = 0;
    for (int k = cover->first[q]; k < cover->first[q + 1]; k++) {
      const KernelSolid *o = &cover->solid[k];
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
    rs->B[x]  = cover->B[q];
    rs->Bs[x] = b;
    rs->tr[x] = t;
    for (int e = 0; e < 3; e++) {
      rs->U[e][x]  = u[e];
      rs->Td[e][x] = td[e];
      rs->To[e][x] = to[e];
    }
  }
}

static void ClearRowSolids(const KernelCover *cover, KernelScratch *s)
{
  KernelRowSolids *rs = &s->solids;

  for (size_t q = 0; q < cover->n; q++) {
    const size_t x = (size_t)cover->x[q];
    rs->B[x] = rs->Bs[x] = rs->tr[x] = 0;
    for (int e = 0; e < 3; e++) rs->U[e][x] = rs->Td[e][x] = rs->To[e][x] = 0;
  }
}

/* Each solid's momentum at the row's covered nodes, B_n (F + 2 j - rho u - rho u_n), with the
   fluid's velocity u that the row pass left in the scratch. */
static void SolidMomenta(const KernelParams *p, bool forced, const KernelCover *cover, const KernelScratch *s)
{
  for (size_t q = 0; q < cover->n; q++) {
    const size_t x = (size_t)cover->x[q];
    const double rho = 1.0 + s->rho[x], j[3] = {s->j[0][x], s->j[1][x], s->j[2][x]}, v[3] = {s->ux[x], s->solids.vy[x], s->solids.vz[x]};
    for (int k = cover->first[q]; k < cover->first[q + 1]; k++) {
      KernelSolid *o = &cover->solid[k];
      for (int e = 0; e < 3; e++) o->dp[e] = o->B * ((forced ? p->force[e] : 0.0) + 2.0 * j[e] - rho * (v[e] + o->u[e]));
    }
  }
}
#endif

/* Collide the row's n nodes: node x's population i is read at f[in[i] + x] and its
   new value stored at f[out_at[i] + x]. The moments go to the scratch arrays. The 27-loops are
   unrolled so the populations stay in registers, and the compiler vectorises across x: no node
   stores where another node reads (the AA pattern, kernels.h), whence ivdep.

   With psm, each node is collided by (2.9) with the row's solids as FillRowSolids left them: the
   BGK relaxation and the force weighted by the fluid's share 1 - B, and the solids'
   non-equilibrium bounce-back (2.10) through their summed equilibria
     sum_n B_n f^eq_i(rho, u_n) = w_i (d sum_n B_n + rho (3 c_i.U + 9/2 c_i.T.c_i - 3/2 tr T)),
   so a node pays the same whatever number of solids cover it. A node with B = 0 and no solids
   gets every term of the plain collision, in the same order: the same bits. */
static inline __attribute__((always_inline)) void CollideNodes(double *f, const ptrdiff_t in[], const ptrdiff_t out_at[], size_t n, const KernelParams *p, KernelScratch *s, const double sa[], const double sb[], const double sc[], const bool forced, const bool psm)
{
  double *restrict rho = s->rho, *restrict ux = s->ux, *restrict jxs = s->j[0], *restrict jys = s->j[1], *restrict jzs = s->j[2], *restrict u2 = s->usq;
  double *restrict vys = s->solids.vy, *restrict vzs = s->solids.vz;
  const KernelRowSolids *rs = &s->solids;
  const double     omega = p->omega, fx = forced ? p->force[0] : 0.0, fy = forced ? p->force[1] : 0.0, fz = forced ? p->force[2] : 0.0;
  const double     source = 1.0 - 0.5 * omega;

#pragma GCC ivdep
  for (size_t x = 0; x < n; x++) {
    const ptrdiff_t k = (ptrdiff_t)x;
    double f_[LATTICE_Q], d, jx, jy, jz;
#pragma GCC unroll 27
    for (int i = 0; i < LATTICE_Q; i++) f_[i] = f[in[i] + (ptrdiff_t)x];
    NodeMoments(f_, &d, &jx, &jy, &jz);
    /* the fluid's share of the node, its relaxation, its share of the force and Guo's prefactor */
    const double B = psm ? rs->B[x] : 0.0, wf = 1.0 - B, wo = psm ? wf * omega : omega;
    const double Fx = psm ? wf * fx : fx, Fy = psm ? wf * fy : fy, Fz = psm ? wf * fz : fz, src = psm ? 1.0 - 0.5 * wo : source;
    const double inv = 1.0 / (1.0 + d), a = 1.0 + d;
    const double vx = (jx + 0.5 * Fx) * inv, vy = (jy + 0.5 * Fy) * inv, vz = (jz + 0.5 * Fz) * inv; // Guo's half-force velocity
    const double usq = vx * vx + vy * vy + vz * vz, uf = vx * Fx + vy * Fy + vz * Fz, b = -1.5 * usq;
    /* the solids' summed moments (zero where psm is false) */
    const double sd = psm ? d * rs->Bs[x] : 0.0, st = psm ? -1.5 * rs->tr[x] : 0.0;
    const double Ux = psm ? rs->U[0][x] : 0.0, Uy = psm ? rs->U[1][x] : 0.0, Uz = psm ? rs->U[2][x] : 0.0;
    const double txx = psm ? rs->Td[0][x] : 0.0, tyy = psm ? rs->Td[1][x] : 0.0, tzz = psm ? rs->Td[2][x] : 0.0;
    const double txy = psm ? rs->To[0][x] : 0.0, txz = psm ? rs->To[1][x] : 0.0, tyz = psm ? rs->To[2][x] : 0.0;
    /* The rest population, then the 13 pairs (i, -i) (LATTICE_OPP[i] = i + 1 for odd i): with
       c_-i = -c_i, the equilibria are a symmetric part plus or minus an antisymmetric one,
       w (rho - 1 + rho (9/2 (c.u)^2 - 3/2 u^2)) +- 3 w rho (c.u), and so is Guo's source,
       (sb (c.u) - sc (u.F)) +- sa; each pair costs about one population and a half. */
    {
      const double feq = LATTICE_W[0] * (d + a * b);
      double       g   = f_[0] + wo * (feq - f_[0]);
      if (psm) g = g - B * feq + LATTICE_W[0] * (sd + a * st); // the rest population's bounce-back is -B f^eq_0
      if (forced) g -= (psm ? src * LATTICE_W[0] * 3.0 : sc[0]) * uf;
      f[out_at[0] + k] = g;
    }
#pragma GCC unroll 13
    for (int i = 1; i < LATTICE_Q; i += 2) {
      const double cu   = Dot(LATTICE_C[i], vx, vy, vz);
      const double sym  = LATTICE_W[i] * (d + a * (4.5 * cu * cu + b));
      const double asym = 3.0 * LATTICE_W[i] * a * cu;
      double       gp   = f_[i] + wo * (sym + asym - f_[i]);
      double       gm   = f_[i + 1] + wo * (sym - asym - f_[i + 1]);
      if (psm) { // the bounce-back (2.10) weighted by B, and the solids' equilibria, summed
        const double cU = Dot(LATTICE_C[i], Ux, Uy, Uz), cTc = Quad(LATTICE_C[i], txx, tyy, tzz, txy, txz, tyz);
        const double ssym = LATTICE_W[i] * (sd + a * (4.5 * cTc + st)), sasym = 3.0 * LATTICE_W[i] * a * cU;
        const double fp = f_[i], fm = f_[i + 1];
        gp = gp + B * (fm - fp - (sym - asym)) + ssym + sasym;
        gm = gm + B * (fp - fm - (sym + asym)) + ssym - sasym;
      }
      if (forced) {
        const double cF = psm ? Dot(LATTICE_C[i], Fx, Fy, Fz) : 0.0;
        const double ta = psm ? src * LATTICE_W[i] * 3.0 * cF : sa[i], tb = psm ? src * LATTICE_W[i] * 9.0 * cF : sb[i], tc = psm ? src * LATTICE_W[i] * 3.0 : sc[i];
        const double t = tb * cu - tc * uf;
        gp += t + ta;
        gm += t - ta;
      }
      f[out_at[i] + k]     = gp;
      f[out_at[i + 1] + k] = gm;
    }
    rho[x] = d;
    ux[x]  = vx;
    jxs[x] = jx;
    jys[x] = jy;
    jzs[x] = jz;
    u2[x]  = usq;
    if (psm) {
      vys[x] = vy;
      vzs[x] = vz;
    }
  }
}

/* One row (kernels.h), straight into the lattice, in one pass: a covered row with its solids laid
   out node by node (FillRowSolids), and each solid's momentum from the moments afterwards. */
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
    FillRowSolids(cover, s);
    CollideNodes(f, read, write, n, p, s, sa, sb, sc, forced, true);
    SolidMomenta(p, forced, cover, s);
    ClearRowSolids(cover, s);
  } else
#endif
    CollideNodes(f, read, write, n, p, s, sa, sb, sc, forced, false);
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
