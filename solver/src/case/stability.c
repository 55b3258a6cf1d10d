#include <math.h>
#include <unistd.h>
#include "stability.h"
#include "../fluid/lattice.h"

#define TAU_WARN 0.55 // BGK grows fragile as tau approaches 1/2

PetscBool StabilitySplitRanks(PetscInt ny, PetscInt nz, PetscInt size, PetscInt split[3])
{
  PetscReal best = PETSC_MAX_REAL;

  split[0] = 1;
  split[1] = split[2] = 0;
  for (PetscInt py = 1; py <= size; py++) {
    const PetscInt pz = size / py;
    if (py * pz != size || py > ny || pz > nz) continue;
    const PetscReal halo = (PetscReal)ny / py + (PetscReal)nz / pz; // halo area per rank over nx
    if (halo < best) {
      best     = halo;
      split[1] = py;
      split[2] = pz;
    }
  }
  return split[1] ? PETSC_TRUE : PETSC_FALSE;
}

/* Largest velocity the run can expect (m/s): the clear-fluid Poiseuille centreline
   G W^2 / (8 rho nu) between walls, free acceleration G t / rho in a periodic box. */
static PetscReal ExpectedVelocity(const Case *c, PetscReal duration)
{
  const PetscReal g = fabs(c->pressure_gradient) / c->density;
  PetscReal       u = c->walls == WALLS_NONE ? g * duration : g * c->width * c->width / (8.0 * c->viscosity);

  return u + fabs(c->initial_amplitude);
}

/* Steps the stop rule implies; the length rule is estimated from clear-fluid flow. */
static void ImpliedSteps(Case *c)
{
  PetscReal steps = PETSC_MAX_REAL;

  if (c->run_steps > 0) steps = (PetscReal)c->run_steps;
  if (c->run_time > 0) steps = PetscMin(steps, ceil(c->run_time / c->dt - 1e-9));
  if (c->run_length_over_width > 0) {
    const PetscReal L = c->run_length_over_width * c->width, g = fabs(c->pressure_gradient) / c->density;
    PetscReal       t = PETSC_MAX_REAL;
    if (g > 0 && c->walls == WALLS_NONE) t = sqrt(2.0 * L / g);
    else if (g > 0) t = L / (g * c->width * c->width / (12.0 * c->viscosity));
    else if (steps == PETSC_MAX_REAL) CaseError(c, "run.length_over_width = %g: the fluid does not move without fluid.pressure_gradient, so the channel length is never reached", (double)c->run_length_over_width);
    if (t < PETSC_MAX_REAL) steps = PetscMin(steps, ceil(t / c->dt));
  }
  c->steps = steps < 1e15 ? (PetscInt)steps : -1;
}

static PetscReal PhysicalMemory(void)
{
  const long pages = sysconf(_SC_PHYS_PAGES), size = sysconf(_SC_PAGESIZE);

  return pages > 0 && size > 0 ? (PetscReal)pages * size : PETSC_MAX_REAL;
}

PetscErrorCode StabilityCheck(Case *c, PetscMPIInt size)
{
  PetscReal mach, duration;

  PetscFunctionBeginUser;
  if (c->tau < TAU_WARN) CaseWarning(c, "lattice.tau = %g: close to 0.5, BGK may be unstable", (double)c->tau);
  if (c->errors.n) PetscFunctionReturn(0);

  ImpliedSteps(c);
  duration = c->steps > 0 ? c->steps * c->dt : 0;
  mach     = ExpectedVelocity(c, duration) * c->dt / c->dx / sqrt(LATTICE_CS2);
  c->mach  = mach;
  if (mach > c->max_mach) {
    if (c->initial_amplitude != 0 && c->pressure_gradient == 0) CaseError(c, "fluid.initial.amplitude = %g: expected Mach number %.4g exceeds stability.max_mach = %g", (double)c->initial_amplitude, (double)mach, (double)c->max_mach);
    else CaseError(c, "fluid.pressure_gradient = %g: expected Mach number %.4g exceeds stability.max_mach = %g", (double)c->pressure_gradient, (double)mach, (double)c->max_mach);
  }

  if (!StabilitySplitRanks(c->ny, c->nz, size, c->split)) {
    PetscInt best = 1, split[3];
    for (PetscInt r = 1; r < size; r++)
      if (StabilitySplitRanks(c->ny, c->nz, r, split)) best = r;
    CaseError(c, "ranks = %d: the %" PetscInt_FMT " x %" PetscInt_FMT " nodes across y and z cannot be split into %d subdomains of at least one node; the largest workable rank count below it is %" PetscInt_FMT " (at most %" PetscInt_FMT " in all)", size, c->ny, c->nz, size, best, c->ny * c->nz);
  }
  /* Two copies of 27 populations with a ghost layer, plus one row of scratch and row sums. */
  c->memory_bytes = 2.0 * LATTICE_Q * sizeof(double) * (c->nx + 2) * (c->ny + 2.0 * PetscMax(c->split[1], 1)) * (c->nz + 2.0 * PetscMax(c->split[2], 1));
  if (c->memory_bytes > 0.9 * PhysicalMemory()) CaseError(c, "domain: the lattice of %" PetscInt_FMT " x %" PetscInt_FMT " x %" PetscInt_FMT " nodes needs %.3g GB, more than the %.3g GB of this machine", c->nx, c->ny, c->nz, (double)c->memory_bytes / 1e9, (double)PhysicalMemory() / 1e9);
  PetscFunctionReturn(0);
}
