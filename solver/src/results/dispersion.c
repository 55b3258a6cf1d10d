#include <math.h>
#include "dispersion.h"
#include "../log.h"
#include "../exactsum.h"

/* Volume of a sphere of radius a below the plane at height h from its centre. */
static PetscReal CapBelow(PetscReal a, PetscReal h)
{
  if (h <= -a) return 0;
  if (h >= a) return 4.0 / 3.0 * PETSC_PI * a * a * a;
  return PETSC_PI * (a + h) * (a + h) * (2.0 * a - h) / 3.0;
}

PetscReal DispersionSphereSlab(PetscReal a, PetscReal lo, PetscReal hi) { return CapBelow(a, hi) - CapBelow(a, lo); }

PetscErrorCode DispersionSeries(MPI_Comm comm, const DispersionParams *p, PetscInt n, const PetscReal y[], const PetscInt species[], PetscReal Cj[], PetscReal *C, PetscReal *Csigma)
{
  const PetscInt K = p->species;
  ExactInt      *sum;
  PetscInt      *count, present = 0;
  PetscReal      phi = 0, weighted = 0, seg = 0;

  PetscFunctionBeginUser;
  PetscCall(PetscCalloc2(K, &sum, K, &count));
  for (PetscInt i = 0; i < n; i++) {
    sum[species[i]] += ExactFromDouble(fabs(y[i] / p->width - 0.5)); // (3.1)
    count[species[i]]++;
  }
  PetscCall(ExactAllreduce(comm, sum, (PetscMPIInt)K));
  LogTraffic(TRAFFIC_REDUCTIONS, 0);
  PetscCallMPI(MPI_Allreduce(MPI_IN_PLACE, count, (PetscMPIInt)K, MPIU_INT, MPI_SUM, comm));
  for (PetscInt j = 0; j < K; j++) {
    Cj[j] = count[j] ? ExactToDouble(sum[j]) / count[j] : 0;
    if (!count[j]) continue;
    present++;
    weighted += Cj[j] * p->phi_bulk[j]; // (3.2)
    phi += p->phi_bulk[j];
  }
  *C = phi > 0 ? weighted / phi : 0;
  for (PetscInt i = 0; i < K; i++) // (3.3), over the species present, in a fixed order
    for (PetscInt j = 0; j < K; j++)
      if (count[i] && count[j]) seg += fabs(Cj[i] - Cj[j]);
  *Csigma = present ? 4.0 / present * seg / present : 0;
  PetscCall(PetscFree2(sum, count));
  PetscFunctionReturn(0);
}

PetscErrorCode DispersionProfiles(MPI_Comm comm, const DispersionParams *p, PetscInt n, const PetscReal y[], const PetscReal radius[], const PetscInt species[], PetscReal phi[], PetscReal phi_j[])
{
  const PetscInt  K = p->species, B = p->bins;
  const PetscReal dy = p->width / B, slab = p->slab_area * dy;
  ExactInt       *v;

  PetscFunctionBeginUser;
  PetscCall(PetscCalloc1(K * B, &v));
  for (PetscInt i = 0; i < n; i++) {
    const PetscReal a = radius[i];
    const PetscInt  lo = PetscMax(0, (PetscInt)floor((y[i] - a) / dy)), hi = PetscMin(B - 1, (PetscInt)floor((y[i] + a) / dy));
    for (PetscInt b = lo; b <= hi; b++) v[species[i] * B + b] += ExactFromDouble(DispersionSphereSlab(a, b * dy - y[i], (b + 1) * dy - y[i]) / slab);
  }
  PetscCall(ExactAllreduce(comm, v, (PetscMPIInt)(K * B)));
  for (PetscInt b = 0; b < B; b++) {
    ExactInt total = 0;
    for (PetscInt j = 0; j < K; j++) {
      phi_j[j * B + b] = ExactToDouble(v[j * B + b]);
      total += v[j * B + b];
    }
    phi[b] = ExactToDouble(total);
  }
  PetscCall(PetscFree(v));
  PetscFunctionReturn(0);
}
