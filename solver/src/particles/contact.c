#include <math.h>
#include "contact.h"

void ContactLawSet(ContactLaw *law, PetscReal E, PetscReal nu, PetscReal restitution, PetscReal friction, PetscReal h)
{
  const PetscReal le = log(restitution);

  law->Estar = E / (2.0 * (1.0 - nu * nu));
  law->Gstar = E / (4.0 * (2.0 - nu) * (1.0 + nu));
  law->beta  = restitution >= 1 ? 0.0 : le / sqrt(le * le + PETSC_PI * PETSC_PI);
  law->mu    = friction;
  law->h     = h;
}

#define SQRT_FIVE_SIXTHS 0.91287092917527685576

void ContactNormal(const ContactLaw *law, PetscReal Rstar, PetscReal mstar, PetscReal d, PetscReal *kn, PetscReal *gn)
{
  const PetscReal sq = sqrt(Rstar * d);

  *kn = 4.0 / 3.0 * law->Estar * sq;
  *gn = -2.0 * SQRT_FIVE_SIXTHS * law->beta * sqrt(2.0 * law->Estar * sq * mstar);
}

static inline void Cross(const PetscReal a[3], const PetscReal b[3], PetscReal c[3])
{
  c[0] = a[1] * b[2] - a[2] * b[1];
  c[1] = a[2] * b[0] - a[0] * b[2];
  c[2] = a[0] * b[1] - a[1] * b[0];
}

void ContactHertzMindlin(const ContactLaw *law, PetscReal Rstar, PetscReal mstar, const PetscReal n[3], PetscReal d, PetscReal aA, PetscReal aB, const PetscReal vA[3], const PetscReal wA[3], const PetscReal vB[3], const PetscReal wB[3], PetscReal s[3], PetscReal F[3], PetscReal TA[3], PetscReal TB[3], PetscReal *energy)
{
  const PetscReal sq = sqrt(Rstar * d);
  const PetscReal kn = 4.0 / 3.0 * law->Estar * sq, Sn = 2.0 * law->Estar * sq, St = 8.0 * law->Gstar * sq;
  const PetscReal gn = -2.0 * SQRT_FIVE_SIXTHS * law->beta * sqrt(Sn * mstar);
  PetscReal       arm[3], rot[3], v[3], vn, vt[3], Fn, Ft[3];

  /* Velocity of B relative to A at the contact point: v_B - v_A - (a_A w_A + a_B w_B) x n. */
  for (int e = 0; e < 3; e++) arm[e] = aA * wA[e] + aB * wB[e];
  Cross(arm, n, rot);
  for (int e = 0; e < 3; e++) v[e] = vB[e] - vA[e] - rot[e];
  vn = v[0] * n[0] + v[1] * n[1] + v[2] * n[2];
  for (int e = 0; e < 3; e++) vt[e] = v[e] - vn * n[e];
  Fn      = kn * d - gn * vn; // (2.6), normal part
  *energy = 0.4 * kn * d * d; // 8/15 E* sqrt(R*) d^(5/2)

  if (law->mu > 0) {
    const PetscReal kt = St, gt = -2.0 * SQRT_FIVE_SIXTHS * law->beta * sqrt(St * mstar);
    PetscReal       old, sn, now, shear, limit;

    /* Accumulate, then rotate the displacement into the current contact plane, keeping its length. */
    for (int e = 0; e < 3; e++) s[e] += vt[e] * law->h;
    old = sqrt(s[0] * s[0] + s[1] * s[1] + s[2] * s[2]);
    sn  = s[0] * n[0] + s[1] * n[1] + s[2] * n[2];
    for (int e = 0; e < 3; e++) s[e] -= sn * n[e];
    now = sqrt(s[0] * s[0] + s[1] * s[1] + s[2] * s[2]);
    if (now > 0)
      for (int e = 0; e < 3; e++) s[e] *= old / now;
    for (int e = 0; e < 3; e++) Ft[e] = -kt * s[e];
    shear = kt * old;
    limit = law->mu * fabs(Fn);
    if (shear > limit) { // sliding: the spring is cut back to the Coulomb limit, no damping
      const PetscReal ratio = limit / shear;
      for (int e = 0; e < 3; e++) {
        Ft[e] *= ratio;
        s[e] = -Ft[e] / kt;
      }
    } else
      for (int e = 0; e < 3; e++) Ft[e] -= gt * vt[e];
  } else Ft[0] = Ft[1] = Ft[2] = 0;

  for (int e = 0; e < 3; e++) F[e] = Fn * n[e] + Ft[e];
  /* Torques (2.5): -F_t acts on A at +a_A n, F_t on B at -a_B n. */
  Cross(n, Ft, rot);
  for (int e = 0; e < 3; e++) {
    TA[e] = -aA * rot[e];
    TB[e] = -aB * rot[e];
  }
}

/* friction: a constant at each call, so that each loop is one straight line and vectorizes */
static inline void Batch(const ContactLaw *law, PetscInt m, ContactBatch *restrict b, const int friction)
{
  const PetscReal Estar = law->Estar, Gstar = law->Gstar, beta = law->beta, mu = law->mu, h = law->h;

  for (PetscInt j = 0; j < m; j++) {
    const PetscReal aA = b->aA[j], aB = b->aB[j], r = sqrt(b->r2[j]), mstar = b->mstar[j];
    const PetscReal n0 = b->sep[0][j] / r, n1 = b->sep[1][j] / r, n2 = b->sep[2][j] / r, d = aA + aB - r, Rstar = aA * aB / (aA + aB);
    const PetscReal sq = sqrt(Rstar * d);
    const PetscReal kn = 4.0 / 3.0 * Estar * sq, Sn = 2.0 * Estar * sq, St = 8.0 * Gstar * sq;
    const PetscReal gn = -2.0 * SQRT_FIVE_SIXTHS * beta * sqrt(Sn * mstar);
    const PetscReal arm0 = aA * b->wA[0][j] + aB * b->wB[0][j], arm1 = aA * b->wA[1][j] + aB * b->wB[1][j], arm2 = aA * b->wA[2][j] + aB * b->wB[2][j];
    const PetscReal rot0 = arm1 * n2 - arm2 * n1, rot1 = arm2 * n0 - arm0 * n2, rot2 = arm0 * n1 - arm1 * n0;
    const PetscReal v0 = b->vB[0][j] - b->vA[0][j] - rot0, v1 = b->vB[1][j] - b->vA[1][j] - rot1, v2 = b->vB[2][j] - b->vA[2][j] - rot2;
    const PetscReal vn = v0 * n0 + v1 * n1 + v2 * n2;
    const PetscReal vt0 = v0 - vn * n0, vt1 = v1 - vn * n1, vt2 = v2 - vn * n2;
    const PetscReal Fn = kn * d - gn * vn;
    PetscReal       Ft0 = 0, Ft1 = 0, Ft2 = 0, c0, c1, c2;

    b->energy[j]  = 0.4 * kn * d * d;
    b->overlap[j] = d / PetscMin(aA, aB);
    if (friction) {
      const PetscReal kt = St, gt = -2.0 * SQRT_FIVE_SIXTHS * beta * sqrt(St * mstar);
      PetscReal       s0 = b->s[0][j] + vt0 * h, s1 = b->s[1][j] + vt1 * h, s2 = b->s[2][j] + vt2 * h;
      const PetscReal old = sqrt(s0 * s0 + s1 * s1 + s2 * s2), sn = s0 * n0 + s1 * n1 + s2 * n2;
      PetscReal       now, shear, limit, ratio, k;
      s0    = s0 - sn * n0;
      s1    = s1 - sn * n1;
      s2    = s2 - sn * n2;
      now   = sqrt(s0 * s0 + s1 * s1 + s2 * s2);
      k     = old / now;
      s0    = now > 0 ? s0 * k : s0;
      s1    = now > 0 ? s1 * k : s1;
      s2    = now > 0 ? s2 * k : s2;
      Ft0   = -kt * s0;
      Ft1   = -kt * s1;
      Ft2   = -kt * s2;
      shear = kt * old;
      limit = mu * fabs(Fn);
      ratio = limit / shear;
      { // sliding: the spring cut back to the Coulomb limit, no damping; else damped
        const PetscReal f0 = Ft0 * ratio, f1 = Ft1 * ratio, f2 = Ft2 * ratio;
        const int       slide = shear > limit;
        b->s[0][j] = slide ? -f0 / kt : s0;
        b->s[1][j] = slide ? -f1 / kt : s1;
        b->s[2][j] = slide ? -f2 / kt : s2;
        Ft0        = slide ? f0 : Ft0 - gt * vt0;
        Ft1        = slide ? f1 : Ft1 - gt * vt1;
        Ft2        = slide ? f2 : Ft2 - gt * vt2;
      }
    }
    b->F[0][j] = Fn * n0 + Ft0;
    b->F[1][j] = Fn * n1 + Ft1;
    b->F[2][j] = Fn * n2 + Ft2;
    c0         = n1 * Ft2 - n2 * Ft1;
    c1         = n2 * Ft0 - n0 * Ft2;
    c2         = n0 * Ft1 - n1 * Ft0;
    b->TA[0][j] = -aA * c0;
    b->TA[1][j] = -aA * c1;
    b->TA[2][j] = -aA * c2;
    b->TB[0][j] = -aB * c0;
    b->TB[1][j] = -aB * c1;
    b->TB[2][j] = -aB * c2;
  }
}

void ContactHertzMindlinBatch(const ContactLaw *law, PetscInt m, ContactBatch *b)
{
  if (law->mu > 0) Batch(law, m, b, 1);
  else Batch(law, m, b, 0);
}
