#include <math.h>
#include "derive.h"
#include "limits.h"
#include "../fluid/lattice.h"
#include "../coupling/radius.h"

/* The case's derived values: SI to lattice units (2.4), the lattice across rough walls, the
   species built, and the checks that need them (the ranges of single keys are the key table's,
   checked as they are read). */

/* A length that must be a whole number of lattice spacings: returns the number of nodes. */
static PetscInt Nodes(Case *c, const char *key, PetscReal length)
{
  const PetscReal n = length / c->dx;

  if (!(length > 0) || !(c->dx > 0)) return 0; // refused elsewhere
  if (n > PETSC_MAX_INT) {
    CaseError(c, "%s = %g: %.4g lattice spacings of lattice.dx = %g, more than the %d that PETSc's PetscInt (%d bits) counts; at most %g m", key, (double)length, (double)n, (double)c->dx, PETSC_MAX_INT, (int)(8 * sizeof(PetscInt)), (double)(c->dx * PETSC_MAX_INT));
    return 0;
  }
  if (fabs(n - round(n)) > 1e-6 * PetscMax(1.0, n) || round(n) < 1) {
    CaseError(c, "%s = %g: not a whole multiple of lattice.dx = %g (%.6g spacings)", key, (double)length, (double)c->dx, (double)n);
    return 0;
  }
  return (PetscInt)round(n);
}

/* SI to lattice units (2.4), in one place. */
void CaseDeriveLattice(Case *c)
{
  c->nx = Nodes(c, "domain.length", c->length);
  c->ny = Nodes(c, "domain.width", c->width);
  c->nz = Nodes(c, "domain.depth", c->depth);
  c->nu = LATTICE_CS2 * (c->tau - 0.5);
  if (c->viscosity > 0 && c->dx > 0) c->dt = c->nu * c->dx * c->dx / c->viscosity;
  if (c->density > 0 && c->dx > 0) c->force = c->pressure_gradient / c->density * c->dt * c->dt / c->dx;
  if (c->profile_bins == 0) c->profile_bins = PetscMin(50, PetscMax(c->ny, 1));
  if (!c->has_fluid && c->has_particles) c->dt = c->dem_dt; // a dry scene steps at dem.dt
  if (c->has_fluid && c->has_particles) c->dem_dt = c->dt;   // a suspension: the DEM steps with the fluid
}

/* Rough walls with fluid: the lattice reaches from the centre plane of the lower wall spheres
   to that of the upper ones, y in [-a_w, W + a_w], and is solid behind them (halfway
   bounce-back at its edges). Where W + 2 a_w is not a whole number of dx, each edge moves out
   to the next half spacing behind the centre plane (lattice_offset = ceil(2 a_w / dx) / 2), so
   any a_w (the paper's a_w = a_min) fits. Elsewhere the lattice spans the channel. */
static void DeriveWallLattice(Case *c)
{
  c->ny_lattice     = c->ny;
  c->lattice_offset = 0;
  if (!(c->has_fluid && c->has_particles && c->walls == WALLS_ROUGH) || !(c->wall_radius > 0) || !(c->dx > 0)) return;
  {
    const PetscReal twice = 2 * c->wall_radius / c->dx, behind = ceil(twice - 1e-6 * PetscMax(1.0, twice));
    if (behind > PETSC_MAX_INT - c->ny) {
      CaseError(c, "walls.sphere_radius = %g: %.4g lattice spacings, more than PETSc's PetscInt counts", (double)c->wall_radius, (double)twice);
      return;
    }
    c->ny_lattice     = c->ny + (PetscInt)behind;
    c->lattice_offset = 0.5 * behind;
  }
}

/* The species of particles.positions: the distinct radii, increasing, and their counts. */
static void ExplicitSpecies(Case *c, PetscReal V)
{
  Psd *p = &c->psd;

  p->K = 0;
  for (PetscInt i = 0; i < c->npositions; i++) {
    const PetscReal *q = &c->positions[4 * i];
    PetscInt         j = 0;
    if (q[3] <= 0) {
      CaseError(c, "particles.positions: particle %" PetscInt_FMT " has radius %g; radii must be positive", i + 1, (double)q[3]);
      continue;
    }
    if (q[0] < 0 || q[0] >= c->length || q[2] < 0 || q[2] >= c->depth || q[1] < 0 || q[1] >= c->width) CaseError(c, "particles.positions: particle %" PetscInt_FMT " at (%g, %g, %g) m lies outside the box [0, %g) x [0, %g) x [0, %g)", i + 1, (double)q[0], (double)q[1], (double)q[2], (double)c->length, (double)c->width, (double)c->depth);
    while (j < p->K && p->radius[j] < q[3]) j++;
    if (j < p->K && p->radius[j] == q[3]) p->count[j]++;
    else if (p->K < PSD_MAX_SPECIES) {
      for (PetscInt k = p->K; k > j; k--) {
        p->radius[k] = p->radius[k - 1];
        p->count[k]  = p->count[k - 1];
      }
      p->radius[j] = q[3];
      p->count[j]  = 1;
      p->K++;
    }
  }
  p->N   = 0;
  p->phi = 0;
  for (PetscInt j = 0; j < p->K; j++) p->N += p->count[j];
  for (PetscInt j = 0; j < p->K; j++) {
    p->fraction[j] = p->number_fraction[j] = p->N ? (PetscReal)p->count[j] / p->N : 0;
    p->bulk_volume_fraction[j]            = p->count[j] * 4.0 / 3.0 * PETSC_PI * pow(p->radius[j], 3) / V;
    p->phi += p->bulk_volume_fraction[j];
  }
  c->volume_fraction = p->phi;
  PsdMoments(p);
}

/* The counts that fill particles.volume_fraction, below phi_rcp (2.13); false: refused (the
   count beyond what the numbers hold), and nothing after should look at them. */
static PetscBool PackingCounts(Case *c, PetscReal V)
{
  if (!(V > 0 && isfinite(V) && c->volume_fraction > 0)) return PETSC_TRUE;
  LimitsCheckParticleCount(c, PsdNumber(&c->psd, c->volume_fraction, V));
  if (c->errors.n) return PETSC_FALSE;
  PsdCounts(&c->psd, c->volume_fraction, V);
  LimitsCheckParticleCount(c, c->psd.number); // the rounding carry may pile onto a tiny species
  if (c->errors.n) return PETSC_FALSE;
  if (c->volume_fraction >= c->psd.phi_rcp) CaseError(c, "particles.volume_fraction = %g: at or above the random close packing limit phi_rcp = %.4f of this distribution (2.13; M1 = %.4g m, M2 = %.4g m^2, M3 = %.4g)", (double)c->volume_fraction, (double)c->psd.phi_rcp, (double)c->psd.M1, (double)c->psd.M2, (double)c->psd.M3);
  else if (c->psd.N < 1) CaseError(c, "particles.volume_fraction = %g: fills the box with no particle", (double)c->volume_fraction);
  return PETSC_TRUE;
}

/* The hydrodynamic radius's range of tau and a/dx (solver/PSM.md, coupling/radius.h). */
static void CheckRadius(Case *c)
{
  const char *dflt = c->hydrodynamic_radius_given ? "" : " (the default)";

  if (!c->has_fluid) return;
  /* The drag error the calibration removes grows with tau (solver/PSM.md: -1.3% at tau = 0.7, -20% at 2, a/dx = 8). */
  if (c->hydrodynamic_radius == RADIUS_CALIBRATED && PetscAbsReal(c->tau - 1) > 1e-12)
    CaseError(c, "particles.hydrodynamic_radius = calibrated: its constant is fitted at lattice.tau = 1, and lattice.tau = %g; use tau = 1, hydrodynamic_radius: fitted (tau %g to %g) or hydrodynamic_radius: contact", (double)c->tau, COUPLING_FIT_TAU_MIN, COUPLING_FIT_TAU_MAX);
  if (c->hydrodynamic_radius == RADIUS_FITTED && !(c->tau >= COUPLING_FIT_TAU_MIN - 1e-12 && c->tau <= COUPLING_FIT_TAU_MAX + 1e-12))
    CaseError(c, "particles.hydrodynamic_radius = fitted%s: delta(tau, a/dx) is fitted for lattice.tau in [%g, %g], and lattice.tau = %g; use a tau in that range or hydrodynamic_radius: contact", dflt, COUPLING_FIT_TAU_MIN, COUPLING_FIT_TAU_MAX, (double)c->tau);
  if (c->hydrodynamic_radius == RADIUS_FITTED && c->min_radius / c->dx < COUPLING_FIT_A_MIN - 1e-9)
    CaseError(c, "particles.hydrodynamic_radius = fitted%s: delta(tau, a/dx) is fitted for a/dx of at least %g, and the smallest particles' a_min / dx = %.4g (radius %g m); lattice.dx at most %g m, or hydrodynamic_radius: contact", dflt, COUPLING_FIT_A_MIN, (double)(c->min_radius / c->dx), (double)c->min_radius, (double)(c->min_radius / COUPLING_FIT_A_MIN));
  if (c->hydrodynamic_radius == RADIUS_CONSTANT && !(PetscAbsReal(c->hydrodynamic_radius_k) <= c->min_radius / c->dx)) // a lattice correction: within a spacing
    CaseError(c, "particles.hydrodynamic_radius = %g: moves the smallest particles' radius by k dx / a_min = %.4g dx; a correction must stay within one lattice spacing, |k| <= a_min / dx = %.4g", (double)c->hydrodynamic_radius_k, (double)(c->hydrodynamic_radius_k * c->dx / c->min_radius), (double)(c->min_radius / c->dx));
}

/* Species counts, moments and the defaults that follow from the radii (after the lattice). */
static void DeriveParticles(Case *c)
{
  const PetscReal V = c->length * c->width * c->depth;

  if (!c->has_particles) return;
  if (c->run_length_over_width > 0 && !c->has_fluid) CaseError(c, "run.length_over_width = %g: a dry scene has no flow; give run.steps or run.time", (double)c->run_length_over_width);
  if (c->psd.type == PSD_EXPLICIT) ExplicitSpecies(c, V);
  else if (c->psd.K > 0 && !PackingCounts(c, V)) return;
  c->min_radius = c->max_radius = 0;
  for (PetscInt j = 0; j < c->psd.K; j++)
    if (c->psd.count[j] > 0 || c->psd.type != PSD_EXPLICIT) {
      if (c->min_radius == 0) c->min_radius = c->psd.radius[j];
      c->max_radius = c->psd.radius[j];
    }
  CheckRadius(c);
  if (c->walls == WALLS_ROUGH && c->wall_radius == 0) c->wall_radius = c->min_radius;
  if (c->dem_skin < 0) c->dem_skin = 0.1 * c->min_radius;
}

/* The checks that join keys, then the derived values of the particles and the walls. */
void CaseDeriveChecks(Case *c)
{
  if (c->initial == INITIAL_SHEAR_WAVE && c->walls != WALLS_NONE) CaseError(c, "fluid.initial.type = shear_wave: needs walls.type = none (a periodic box)");
  if (c->walls == WALLS_ROUGH && !c->has_particles) CaseError(c, "walls.type = rough: rough walls are made of wall spheres, which need particles");
  if (c->run_steps == 0 && c->run_length_over_width == 0 && c->run_time == 0) CaseError(c, "run: no stop rule; give run.steps, run.length_over_width or run.time");
  if (c->ny > 0 && (c->profile_bins < 1 || c->profile_bins > c->ny)) CaseError(c, "output.profile_bins = %" PetscInt_FMT ": must be between 1 and the %" PetscInt_FMT " nodes across the channel", c->profile_bins, c->ny);
  DeriveParticles(c);
  DeriveWallLattice(c);
}

PetscBool CaseHasForce(const Case *c) { return c->pressure_gradient != 0 ? PETSC_TRUE : PETSC_FALSE; }

PetscBool CaseHasWalls(const Case *c) { return c->walls != WALLS_NONE ? PETSC_TRUE : PETSC_FALSE; }

/* The particle modules of a dry scene and of a suspension alike. */
static void ParticleModules(const Case *c, const char *modules[], PetscInt *n)
{
  modules[(*n)++] = "dem";
  modules[(*n)++] = c->npositions ? "explicit_particles" : "packing";
  modules[(*n)++] = c->walls == WALLS_ROUGH ? "rough_walls" : c->walls == WALLS_SMOOTH ? "smooth_walls" : "periodic_y";
  if (c->gravity[0] != 0 || c->gravity[1] != 0 || c->gravity[2] != 0) modules[(*n)++] = "gravity";
}

PetscErrorCode CaseModules(const Case *c, const char *modules[], PetscInt *n)
{
  PetscFunctionBeginUser;
  *n = 0;
  if (c->has_particles && !c->has_fluid) { // a dry DEM scene
    ParticleModules(c, modules, n);
    PetscFunctionReturn(0);
  }
  modules[(*n)++] = "fluid";
  if (CaseHasForce(c)) modules[(*n)++] = "forcing";
  if (c->has_particles) { // a suspension
    modules[(*n)++] = "psm";
    ParticleModules(c, modules, n);
    if (c->hydrodynamic_torque) modules[(*n)++] = "hydrodynamic_torque";
    if (c->hydrodynamic_radius == RADIUS_CALIBRATED || c->hydrodynamic_radius == RADIUS_CONSTANT) modules[(*n)++] = "calibrated_radius";
    if (c->hydrodynamic_radius == RADIUS_FITTED) modules[(*n)++] = "fitted_radius";
    PetscFunctionReturn(0);
  }
  modules[(*n)++] = CaseHasWalls(c) ? "smooth_walls" : "periodic_y";
  PetscFunctionReturn(0);
}

PetscErrorCode CaseDestroyParticles(Case *c)
{
  PetscFunctionBeginUser;
  PetscCall(PetscFree(c->positions));
  PetscCall(PetscFree(c->velocities));
  PetscFunctionReturn(0);
}
