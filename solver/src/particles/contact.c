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
