#include <math.h>
#include "psd.h"

/* Two-point distribution with mean M1, variance M2, skewness M3 (3.5): with p the number fraction
   of the small radius, the standardised points are -sqrt((1-p)/p) and sqrt(p/(1-p)), whose skewness
   (1 - 2p)/sqrt(p(1-p)) = M3 gives (4 + M3^2)(p^2 - p) + 1 = 0, so
   p = 1/2 + M3 / (2 sqrt(4 + M3^2)). */
PetscBool PsdSolveMoments(PetscReal M1, PetscReal M2, PetscReal M3, PetscReal *aS, PetscReal *aL, PetscReal *NS)
{
  const PetscReal p = 0.5 + 0.5 * M3 / sqrt(4.0 + M3 * M3), s = sqrt(M2);

  *NS = p;
  *aS = M1 - s * sqrt((1.0 - p) / p);
  *aL = M1 + s * sqrt(p / (1.0 - p));
  return (PetscBool)(M1 > 0 && M2 > 0 && *aS > 0 && p > 0 && p < 1);
}

static PetscReal WeibullCDF(PetscReal x, PetscReal l1, PetscReal l2) { return x <= 0 ? 0.0 : 1.0 - exp(-pow(x / l2, l1)); }

void PsdWeibullFractions(PetscReal l1, PetscReal l2, PetscReal step, PetscInt K, PetscReal fraction[])
{
  const PetscReal total = WeibullCDF((K - 0.5) * step, l1, l2);

  for (PetscInt j = 0; j < K; j++) fraction[j] = (WeibullCDF((j + 0.5) * step, l1, l2) - WeibullCDF((j - 0.5) * step, l1, l2)) / total;
}

static PetscReal Volume(PetscReal a) { return 4.0 / 3.0 * PETSC_PI * a * a * a; }

PetscReal PsdNumber(const Psd *p, PetscReal phi, PetscReal V)
{
  PetscReal mean = 0;

  for (PetscInt j = 0; j < p->K; j++) mean += p->fraction[j] * Volume(p->radius[j]);
  return mean > 0 ? phi * V / mean : 0;
}

void PsdCounts(Psd *p, PetscReal phi, PetscReal V)
{
  PetscReal mean = 0, carry = 0, number = 0;

  /* Error diffusion from the largest species down: each rounds its share of the volume plus what
     the larger ones left over, so the smallest species ends within half of its own volume. */
  for (PetscInt j = 0; j < p->K; j++) mean += p->fraction[j] * Volume(p->radius[j]);
  for (PetscInt j = p->K - 1; j >= 0; j--) {
    const PetscReal want = phi * V * p->fraction[j] * Volume(p->radius[j]) / mean + carry, v = Volume(p->radius[j]);
    const PetscReal n    = p->fraction[j] > 0 || want > 0.5 * v ? PetscMax(0, round(want / v)) : 0;
    p->count[j]          = n < PETSC_MAX_INT / PSD_MAX_SPECIES ? (PetscInt)n : PETSC_MAX_INT / PSD_MAX_SPECIES; // no overflow; -check refuses by p->number
    number += n;
    carry                = want - p->count[j] * v;
  }
  p->N      = 0;
  p->phi    = 0;
  p->number = number;
  for (PetscInt j = 0; j < p->K; j++) p->N += p->count[j];
  for (PetscInt j = 0; j < p->K; j++) {
    p->number_fraction[j]      = p->N ? (PetscReal)p->count[j] / p->N : 0;
    p->bulk_volume_fraction[j] = p->count[j] * Volume(p->radius[j]) / V;
    p->phi += p->bulk_volume_fraction[j];
  }
  PsdMoments(p);
}

void PsdMoments(Psd *p)
{
  PetscReal m1 = 0, m2 = 0, m3 = 0;

  p->M1 = p->M2 = p->M3 = 0;
  p->phi_rcp            = PSD_RCP_MONO;
  if (p->N <= 0) return;
  for (PetscInt j = 0; j < p->K; j++) m1 += p->count[j] * p->radius[j];
  m1 /= p->N;
  for (PetscInt j = 0; j < p->K; j++) {
    const PetscReal d = p->radius[j] - m1;
    m2 += p->count[j] * d * d;
    m3 += p->count[j] * d * d * d;
  }
  m2 /= p->N;
  m3 /= p->N;
  p->M1 = m1;
  p->M2 = m2;
  p->M3 = m2 > 0 ? m3 / pow(m2, 1.5) : 0;
  /* (2.13): sqrt(M2)/M1 and M2 M3/M1^2 are both dimensionless. */
  p->phi_rcp = PSD_RCP_MONO + PSD_RCP_C1 * sqrt(m2) / m1 + PSD_RCP_C2 * m2 * p->M3 / (m1 * m1);
}
