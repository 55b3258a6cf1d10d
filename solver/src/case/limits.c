#include <math.h>
#include "limits.h"

#define LIMITS_MAX_MPI_COUNT 2147483647.0 // an MPI count or displacement is an int

void LimitsCheckLattice(Case *c)
{
  const PetscReal nodes = (PetscReal)c->nx * c->ny_lattice * c->nz;

  if (c->has_fluid && !(isfinite(c->dt) && c->dt > 0)) CaseError(c, "fluid.viscosity = %g: gives the time step dt = c_s^2 (tau - 1/2) dx^2 / nu = %g s (2.4), not a finite positive number; a viscosity above %g m^2/s gives one", (double)c->viscosity, (double)c->dt, (double)(c->nu * c->dx * c->dx / PETSC_MAX_REAL));
  else if (c->has_fluid && !isfinite(c->force)) CaseError(c, "fluid.pressure_gradient = %g: the lattice force G dt^2 / (rho dx) (2.4) at dt = %g s (from fluid.viscosity = %g m^2/s) is %g, not a finite number; the expected Mach number would be far above stability.max_mach = %g", (double)c->pressure_gradient, (double)c->dt, (double)c->viscosity, (double)c->force, (double)c->max_mach);
  if (nodes > PETSC_MAX_INT) CaseError(c, "domain: %" PetscInt_FMT " x %" PetscInt_FMT " x %" PetscInt_FMT " = %.4g lattice nodes, more than the %d that PETSc's PetscInt (%d bits) counts; lattice.dx of at least %.4g m fits", c->nx, c->ny_lattice, c->nz, (double)nodes, PETSC_MAX_INT, (int)(8 * sizeof(PetscInt)), (double)(c->dx * cbrt(nodes / PETSC_MAX_INT) * (1 + 1e-9)));
  else if (c->has_fluid && c->snapshot_interval > 0 && 4 * nodes > LIMITS_MAX_MPI_COUNT) CaseError(c, "output.snapshot_interval = %" PetscInt_FMT ": a snapshot gathers 4 values of each of the %.4g nodes on rank 0, more than the %.0f an MPI count holds; snapshots need at most %.0f nodes (or output.snapshot_interval: 0)", c->snapshot_interval, (double)nodes, LIMITS_MAX_MPI_COUNT, floor(LIMITS_MAX_MPI_COUNT / 4));
}

void LimitsCheckParticleCount(Case *c, PetscReal number)
{
  const PetscReal most = PetscMin((PetscReal)PETSC_MAX_INT, floor(LIMITS_MAX_MPI_COUNT / (LIMITS_RECORD_FIXED + 4 * LIMITS_CONTACTS)));

  if (number > most) CaseError(c, "particles.volume_fraction = %g: fills the %g x %g x %g m box with %.4g particles (the smallest of radius %g m), more than the %.0f a checkpoint gathers within MPI's int counts; a volume fraction up to %.4g fits", (double)c->volume_fraction, (double)c->length, (double)c->width, (double)c->depth, (double)number, (double)c->psd.radius[0], (double)most, (double)(c->volume_fraction * most / number));
}

PetscBool LimitsCheckSteps(Case *c, const char *key, PetscReal value, PetscReal steps)
{
  if (steps > PETSC_MAX_INT) {
    CaseError(c, "%s = %g: needs %.4g steps of dt = %g s, more than the %d the step counter (PetscInt) holds; a run of at most %d steps (run.steps), restarted from its checkpoint, goes on", key, (double)value, (double)steps, (double)c->dt, PETSC_MAX_INT, PETSC_MAX_INT);
    return PETSC_FALSE;
  }
  if (steps < 1) {
    CaseError(c, "%s = %g: shorter than one time step, dt = %g s", key, (double)value, (double)c->dt);
    return PETSC_FALSE;
  }
  return PETSC_TRUE;
}

/* A safety net under the checks that name their keys: a non-finite value here means some input
   reached a derived quantity unchecked; the refusal says which quantity. */
void LimitsCheckReport(Case *c)
{
  const struct {
    const char *name;
    PetscReal   value;
  } q[] = {
    {"lattice.dt", c->dt},
    {"lattice.force", c->force},
    {"mach", c->mach},
    {"memory_bytes", c->memory_bytes},
    {"dem_dt_max", c->has_particles ? c->dem_dt_max : 0},
    {"dem_dt_ratio", c->has_particles ? c->dem_dt_ratio : 0},
    {"resolution", c->psm_resolution},
    {"covered_fraction", c->covered_fraction},
    {"coupling_memory_bytes", c->coupling_memory_bytes},
  };

  if (c->errors.n) return;
  for (size_t i = 0; i < sizeof(q) / sizeof(q[0]); i++)
    if (!isfinite(q[i].value)) CaseError(c, "%s = %g: derived from the case but not a finite number; check the values of the case's keys for extremes", q[i].name, (double)q[i].value);
  if (c->has_particles) {
    const Psd *p = &c->psd;
    for (PetscInt j = 0; j < p->K; j++)
      if (!isfinite(p->bulk_volume_fraction[j]) || !isfinite(p->number_fraction[j])) CaseError(c, "particles: species %" PetscInt_FMT " (radius %g m) has a volume fraction of %g, not a finite number", j + 1, (double)p->radius[j], (double)p->bulk_volume_fraction[j]);
  }
}
