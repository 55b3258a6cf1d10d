#include <math.h>
#include "packing.h"
#include "particles.h"

/* xoshiro256** (Blackman and Vigna), seeded through splitmix64: one stream, no global state. */
typedef struct {
  uint64_t s[4];
} Rng;

static uint64_t SplitMix64(uint64_t *x)
{
  uint64_t z = (*x += 0x9e3779b97f4a7c15ULL);
  z          = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z          = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

static void RngSeed(Rng *r, uint64_t seed)
{
  for (int k = 0; k < 4; k++) r->s[k] = SplitMix64(&seed);
}

static inline uint64_t Rotl(uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }

static double RngUniform(Rng *r) // [0, 1)
{
  const uint64_t result = Rotl(r->s[1] * 5, 7) * 9, t = r->s[1] << 17;

  r->s[2] ^= r->s[0];
  r->s[3] ^= r->s[1];
  r->s[1] ^= r->s[2];
  r->s[0] ^= r->s[3];
  r->s[2] ^= t;
  r->s[3] = Rotl(r->s[3], 45);
  return (double)(result >> 11) * 0x1.0p-53;
}

typedef struct {
  PetscInt         n;
  const PetscReal *a;
  PetscReal        L[3];
  PetscBool        periodic[3];
  PetscReal        skin;
  /* Verlet list (CSR, j > i) and the positions it was built at */
  PetscInt  *start, *nbr, nbrcap;
  PetscReal *x0;
  /* cells */
  PetscInt   nc[3];
  PetscInt  *head, *next;
} Packer;

static inline void Wrap(const Packer *k, PetscReal d[3])
{
  for (int e = 0; e < 3; e++) {
    if (!k->periodic[e]) continue;
    if (d[e] > 0.5 * k->L[e]) d[e] -= k->L[e];
    else if (d[e] < -0.5 * k->L[e]) d[e] += k->L[e];
  }
}

static PetscInt CellOf(const Packer *k, const PetscReal *x, PetscInt c[3])
{
  for (int e = 0; e < 3; e++) {
    PetscReal u = x[e];
    if (k->periodic[e]) u -= k->L[e] * floor(u / k->L[e]);
    c[e] = PetscMin(PetscMax((PetscInt)floor(u / k->L[e] * k->nc[e]), 0), k->nc[e] - 1);
  }
  return (c[2] * k->nc[1] + c[1]) * k->nc[0] + c[0];
}

static PetscErrorCode BuildList(Packer *k, const PetscReal *x)
{
  PetscInt m = 0;

  PetscFunctionBeginUser;
  for (PetscInt c = 0; c < k->nc[0] * k->nc[1] * k->nc[2]; c++) k->head[c] = -1;
  for (PetscInt i = k->n - 1; i >= 0; i--) {
    PetscInt c[3];
    const PetscInt cell = CellOf(k, &x[3 * i], c);
    k->next[i]          = k->head[cell];
    k->head[cell]       = i;
  }
  for (PetscInt i = 0; i < k->n; i++) {
    PetscInt c[3], cells[27], ncells = 0;
    (void)CellOf(k, &x[3 * i], c);
    /* neighbour cells, each once even when a dimension has fewer than three */
    for (int oz = -1; oz <= 1; oz++)
      for (int oy = -1; oy <= 1; oy++)
        for (int ox = -1; ox <= 1; ox++) {
          const int o[3] = {ox, oy, oz};
          PetscInt  q[3], cell;
          PetscBool skip = PETSC_FALSE;
          for (int e = 0; e < 3; e++) {
            q[e] = c[e] + o[e];
            if (k->periodic[e]) q[e] = (q[e] + k->nc[e]) % k->nc[e];
            else if (q[e] < 0 || q[e] >= k->nc[e]) skip = PETSC_TRUE;
          }
          if (skip) continue;
          cell = (q[2] * k->nc[1] + q[1]) * k->nc[0] + q[0];
          for (PetscInt t = 0; t < ncells; t++)
            if (cells[t] == cell) skip = PETSC_TRUE;
          if (!skip) cells[ncells++] = cell;
        }
    k->start[i] = m;
    for (PetscInt t = 0; t < ncells; t++)
      for (PetscInt j = k->head[cells[t]]; j >= 0; j = k->next[j]) {
        PetscReal d[3], cut = k->a[i] + k->a[j] + k->skin;
        if (j <= i) continue;
        for (int e = 0; e < 3; e++) d[e] = x[3 * j + e] - x[3 * i + e];
        Wrap(k, d);
        if (d[0] * d[0] + d[1] * d[1] + d[2] * d[2] >= cut * cut) continue;
        if (m == k->nbrcap) {
          PetscInt *q;
          k->nbrcap = PetscMax(1024, 2 * k->nbrcap);
          PetscCall(PetscMalloc1(k->nbrcap, &q));
          if (m) PetscCall(PetscArraycpy(q, k->nbr, m));
          PetscCall(PetscFree(k->nbr));
          k->nbr = q;
        }
        k->nbr[m++] = j;
      }
  }
  k->start[k->n] = m;
  PetscCall(PetscArraycpy(k->x0, x, 3 * k->n));
  PetscFunctionReturn(0);
}

/* Harmonic overlap forces; returns the energy and the largest relative overlap. */
static void Forces(const Packer *k, const PetscReal *x, PetscReal *F, PetscReal *U, PetscReal *worst)
{
  PetscReal u = 0, w = 0;

  for (PetscInt q = 0; q < 3 * k->n; q++) F[q] = 0;
  for (PetscInt i = 0; i < k->n; i++) {
    const PetscReal ai = k->a[i];
    for (PetscInt t = k->start[i]; t < k->start[i + 1]; t++) {
      const PetscInt j = k->nbr[t];
      PetscReal      d[3], r2, r, delta;
      for (int e = 0; e < 3; e++) d[e] = x[3 * j + e] - x[3 * i + e];
      Wrap(k, d);
      r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
      if (r2 >= (ai + k->a[j]) * (ai + k->a[j])) continue;
      r     = sqrt(r2);
      delta = ai + k->a[j] - r;
      u += 0.5 * delta * delta;
      w = PetscMax(w, delta / PetscMin(ai, k->a[j]));
      if (r > 0)
        for (int e = 0; e < 3; e++) {
          F[3 * i + e] -= delta * d[e] / r;
          F[3 * j + e] += delta * d[e] / r;
        }
      else F[3 * i] -= delta; // coincident centres: any direction
    }
    if (!k->periodic[1]) { // walls: the whole sphere stays in a <= y <= W - a
      const PetscReal lo = ai - x[3 * i + 1], hi = x[3 * i + 1] + ai - k->L[1];
      if (lo > 0) {
        F[3 * i + 1] += lo;
        u += 0.5 * lo * lo;
        w = PetscMax(w, lo / ai);
      }
      if (hi > 0) {
        F[3 * i + 1] -= hi;
        u += 0.5 * hi * hi;
        w = PetscMax(w, hi / ai);
      }
    }
  }
  *U     = u;
  *worst = w;
}

#define FIRE_NMIN   5
#define FIRE_FINC   1.1
#define FIRE_FDEC   0.5
#define FIRE_ALPHA0 0.1
#define FIRE_FALPHA 0.99

/* One FIRE velocity update of the n values v under the forces F (Bitzek et al. 2006): the
   velocity turned towards F, the step grown while the power F.v stays positive, else stopped. */
static void FireStep(PetscInt n, PetscReal *v, const PetscReal *F, PetscReal *dt, PetscReal dtmax, PetscReal *alpha, PetscInt *npos)
{
  PetscReal P = 0, vv = 0, ff = 0;

  for (PetscInt q = 0; q < n; q++) {
    v[q] += *dt * F[q];
    P += F[q] * v[q];
    vv += v[q] * v[q];
    ff += F[q] * F[q];
  }
  if (P > 0) {
    const PetscReal mix = ff > 0 ? *alpha * sqrt(vv / ff) : 0;
    for (PetscInt q = 0; q < n; q++) v[q] = (1 - *alpha) * v[q] + mix * F[q];
    if (++*npos > FIRE_NMIN) {
      *dt = PetscMin(*dt * FIRE_FINC, dtmax);
      *alpha *= FIRE_FALPHA;
    }
  } else {
    for (PetscInt q = 0; q < n; q++) v[q] = 0;
    *dt *= FIRE_FDEC;
    *alpha = FIRE_ALPHA0;
    *npos  = 0;
  }
}

/* Wrap into the box; keep the whole sphere inside the walls. */
static void WrapIntoBox(const Packer *k, const PetscReal a[], PetscReal x[])
{
  for (PetscInt i = 0; i < k->n; i++)
    for (int e = 0; e < 3; e++) {
      if (k->periodic[e]) {
        x[3 * i + e] -= k->L[e] * floor(x[3 * i + e] / k->L[e]);
        if (x[3 * i + e] >= k->L[e]) x[3 * i + e] = 0;
      } else x[3 * i + e] = PetscMin(PetscMax(x[3 * i + e], a[i]), k->L[e] - a[i]);
    }
}

static PetscErrorCode Pack(const PetscReal L[3], PetscBool walls, PetscInt n, const PetscReal a[], PetscInt64 seed, PetscReal tol, PetscInt max_iterations, PetscReal x[], PackingInfo *info)
{
  Packer     k;
  Rng        rng;
  PetscReal *v, *F, amin = PETSC_MAX_REAL, amax = 0, dt, dtmax, alpha = FIRE_ALPHA0, U, worst = PETSC_MAX_REAL;
  PetscInt   npos = 0, it;

  PetscFunctionBeginUser;
  PetscCall(PetscMemzero(&k, sizeof(k)));
  for (PetscInt i = 0; i < n; i++) {
    amin = PetscMin(amin, a[i]);
    amax = PetscMax(amax, a[i]);
  }
  k.n    = n;
  k.a    = a;
  k.skin = 0.3 * amin;
  for (int e = 0; e < 3; e++) {
    k.L[e]        = L[e];
    k.periodic[e] = (PetscBool)(e != 1 || !walls);
    k.nc[e]       = PetscMax(1, (PetscInt)floor(L[e] / (2 * amax + k.skin)));
  }
  PetscCall(PetscMalloc2(3 * n, &v, 3 * n, &F));
  PetscCall(PetscMalloc4(n + 1, &k.start, 3 * n, &k.x0, k.nc[0] * k.nc[1] * k.nc[2], &k.head, n, &k.next));
  k.nbr    = NULL; // grown by BuildList
  k.nbrcap = 0;
  RngSeed(&rng, (uint64_t)seed);
  for (PetscInt i = 0; i < n; i++)
    for (int e = 0; e < 3; e++) {
      const PetscReal u = RngUniform(&rng);
      x[3 * i + e]      = e == 1 && walls ? a[i] + u * (L[1] - 2 * a[i]) : u * L[e];
    }
  for (PetscInt q = 0; q < 3 * n; q++) v[q] = 0;
  /* FIRE: unit masses and stiffness; times in units of sqrt(m/k). */
  dt    = 0.05;
  dtmax = 0.25;
  PetscCall(BuildList(&k, x));
  Forces(&k, x, F, &U, &worst);
  /* to a quarter of the bound: the final clamp into the channel may add up to the wall overlap */
  for (it = 0; it < max_iterations && worst >= 0.25 * tol; it++) {
    PetscReal moved = 0;
    FireStep(3 * n, v, F, &dt, dtmax, &alpha, &npos);
    for (PetscInt q = 0; q < 3 * n; q++) x[q] += dt * v[q];
    for (PetscInt i = 0; i < n; i++) {
      PetscReal d[3];
      for (int e = 0; e < 3; e++) d[e] = x[3 * i + e] - k.x0[3 * i + e];
      moved = PetscMax(moved, d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    }
    if (sqrt(moved) > 0.5 * k.skin) PetscCall(BuildList(&k, x));
    Forces(&k, x, F, &U, &worst);
  }
  WrapIntoBox(&k, a, x);
  PetscCall(BuildList(&k, x));
  Forces(&k, x, F, &U, &worst);
  info->iterations  = it;
  info->max_overlap = worst;
  info->converged   = (PetscBool)(worst < tol);
  PetscCall(PetscFree2(v, F));
  PetscCall(PetscFree4(k.start, k.x0, k.head, k.next));
  PetscCall(PetscFree(k.nbr));
  PetscFunctionReturn(0);
}

PetscErrorCode PackingRandom(MPI_Comm comm, const PetscReal L[3], PetscBool walls, PetscInt n, const PetscReal radius[], PetscInt64 seed, PetscReal tol, PetscInt max_iterations, PetscReal x[], PackingInfo *info)
{
  PetscMPIInt rank;
  double      start = MPI_Wtime(), buf[3];

  PetscFunctionBeginUser;
  PetscCall(PetscLogEventBegin(LOG_DEM_PACKING, 0, 0, 0, 0));
  PetscCallMPI(MPI_Comm_rank(comm, &rank));
  PetscCall(PetscMemzero(info, sizeof(*info)));
  if (!rank && n > 0) PetscCall(Pack(L, walls, n, radius, seed, tol, max_iterations, x, info));
  buf[0] = (double)info->iterations;
  buf[1] = info->max_overlap;
  buf[2] = info->converged ? 1.0 : 0.0;
  PetscCallMPI(MPI_Bcast(buf, 3, MPI_DOUBLE, 0, comm));
  PetscCallMPI(MPI_Bcast(x, (PetscMPIInt)(3 * n), MPIU_REAL, 0, comm));
  info->iterations  = (PetscInt)buf[0];
  info->max_overlap = buf[1];
  info->converged   = (PetscBool)(buf[2] != 0 || n == 0);
  info->seconds     = MPI_Wtime() - start;
  PetscCall(PetscLogEventEnd(LOG_DEM_PACKING, 0, 0, 0, 0));
  PetscFunctionReturn(0);
}
