#include <math.h>
#include <unistd.h>
#include "stability.h"
#include "limits.h"
#include "../decomposition.h"
#include "../exactint.h"
#include "../fluid/lattice.h"

#define TAU_WARN 0.55 // BGK grows fragile as tau approaches 1/2
/* What PETSc's DMDA itself holds per node (local-to-global map, scatters): measured, 22 B per
   node for a dry scene of 4e6 and 1.6e7 nodes on one rank (max RSS). */
#define DMDA_BYTES_PER_NODE 24.0

/* The particles' reach beyond a subdomain, in nodes: contact (the two largest radii, a rough
   wall's sphere among them) and coverage (one node); the runtime adds the Verlet skin only where
   it still fits (particles/dem.c). */
static PetscReal StabilityHalo(const Case *c)
{
  const PetscReal amax = c->walls == WALLS_ROUGH ? PetscMax(c->max_radius, c->wall_radius) : c->max_radius;

  return (2 * amax + c->dx) / c->dx;
}

/* The process grid for `size` ranks (decomposition.h), and the most ranks the case takes; halo:
   the particles' reach in nodes (0 without particles). Refused where no grid is workable, with the
   largest rank count below that is. */
static void StabilityGrid(Case *c, PetscMPIInt size, PetscReal halo)
{
  const PetscBool periodic[3] = {PETSC_TRUE, (PetscBool)(c->walls == WALLS_NONE), PETSC_TRUE};
  const PetscInt  n[3]        = {c->nx, c->ny_lattice, c->nz};

  c->max_ranks = DecompositionMaxRanks(n, periodic, halo);
  if (c->grid[0]) { // the user's: its product, and each dimension workable
    const char *axis = "xyz";
    for (int e = 0; e < 3; e++) c->split[e] = c->grid[e];
    if ((PetscInt64)c->grid[0] * c->grid[1] * c->grid[2] != size) CaseError(c, "-process_grid = %" PetscInt_FMT ",%" PetscInt_FMT ",%" PetscInt_FMT ": %" PetscInt64_FMT " ranks, not the %d of the run", c->grid[0], c->grid[1], c->grid[2], (PetscInt64)c->grid[0] * c->grid[1] * c->grid[2], size);
    for (int e = 0; e < 3; e++) {
      PetscInt most = 0;
      if (DecompositionWorkable(n[e], c->grid[e], DecompositionGrain(e), periodic[e], halo)) continue;
      for (PetscInt P = 1; P <= n[e]; P++)
        if (DecompositionWorkable(n[e], P, DecompositionGrain(e), periodic[e], halo)) most = P;
      CaseError(c, "-process_grid = %" PetscInt_FMT ",%" PetscInt_FMT ",%" PetscInt_FMT ": %" PetscInt_FMT " ranks along %c do not split its %" PetscInt_FMT " nodes into parts of a node at least (x in chunks of %d), a periodic length split in two or more keeping the particles' halo of %.4g nodes beyond its thickest part; at most %" PetscInt_FMT, c->grid[0], c->grid[1], c->grid[2], c->grid[e], axis[e], n[e], EXACT_CHUNK, (double)halo, most);
    }
    return;
  }
  if (!DecompositionGrid(n, periodic, halo, size, c->split)) {
    PetscInt best = 1, grid[3];
    for (PetscInt r = PetscMin(size - 1, (PetscInt)PetscMin(c->max_ranks, PETSC_MAX_INT)); r > 1; r--)
      if (DecompositionGrid(n, periodic, halo, r, grid)) {
        best = r;
        break;
      }
    if (halo > 0) CaseError(c, "ranks = %d: the %" PetscInt_FMT " x %" PetscInt_FMT " x %" PetscInt_FMT " nodes cannot be split into %d subdomains of at least one node (x in chunks of %d), where a periodic length split in two or more keeps the DEM halo of %.4g nodes (2 a_max + dx) beyond its thickest subdomain; the largest workable rank count below it is %" PetscInt_FMT " (at most %" PetscInt64_FMT " in all)", size, n[0], n[1], n[2], size, EXACT_CHUNK, (double)halo, best, c->max_ranks);
    else CaseError(c, "ranks = %d: the %" PetscInt_FMT " x %" PetscInt_FMT " x %" PetscInt_FMT " nodes cannot be split into %d subdomains of at least one node (x in chunks of %d); the largest workable rank count below it is %" PetscInt_FMT " (at most %" PetscInt64_FMT " in all)", size, n[0], n[1], n[2], size, EXACT_CHUNK, best, c->max_ranks);
  }
}

/* The suspension's relative viscosity eta_s / eta_f at the bulk volume fraction: Krieger &
   Dougherty (1959) with phi_rcp of (2.13), (1 - phi / phi_rcp)^(-2.5 phi_rcp), the correlation
   the paper compares with (its figure 20); 1 for clear fluid. */
static PetscReal RelativeViscosity(const Case *c)
{
  const PetscReal phi = c->psd.phi, rcp = c->psd.phi_rcp;

  if (!(c->has_fluid && c->has_particles && phi > 0 && rcp > phi)) return 1.0;
  return pow(1.0 - phi / rcp, -2.5 * rcp);
}

/* Largest velocity the run can expect (m/s): the Poiseuille centreline G W^2 / (8 rho nu eta_r)
   between walls, with the suspension's relative viscosity eta_r (1 for clear fluid); free
   acceleration G t / rho in a periodic box. The run-time guard watches the Mach number itself. */
static PetscReal ExpectedVelocity(const Case *c, PetscReal duration)
{
  const PetscReal g = fabs(c->pressure_gradient) / c->density;
  PetscReal       u = c->walls == WALLS_NONE ? g * duration : g * c->width * c->width / (8.0 * c->viscosity * RelativeViscosity(c));

  return u + fabs(c->initial_amplitude);
}

/* Steps the stop rule implies (the rule that stops first); the length rule is estimated from the
   mean Poiseuille velocity G W^2 / (12 rho nu eta_r). The count must fit the step counter. */
static void ImpliedSteps(Case *c)
{
  PetscReal   steps = PETSC_MAX_REAL, value = 0;
  const char *key   = NULL;

  if (c->run_steps > 0) {
    steps = (PetscReal)c->run_steps;
    key   = "run.steps";
    value = (PetscReal)c->run_steps;
  }
  if (c->run_time > 0 && ceil(c->run_time / c->dt - 1e-9) < steps) {
    steps = ceil(c->run_time / c->dt - 1e-9);
    key   = "run.time";
    value = c->run_time;
  }
  if (c->run_length_over_width > 0) {
    const PetscReal L = c->run_length_over_width * c->width, g = fabs(c->pressure_gradient) / c->density;
    PetscReal       t = PETSC_MAX_REAL;
    if (g > 0 && c->walls == WALLS_NONE) t = sqrt(2.0 * L / g);
    else if (g > 0) t = L / (g * c->width * c->width / (12.0 * c->viscosity * RelativeViscosity(c)));
    else if (!key) CaseError(c, "run.length_over_width = %g: the fluid does not move without fluid.pressure_gradient, so the channel length is never reached", (double)c->run_length_over_width);
    if (t < PETSC_MAX_REAL && ceil(t / c->dt) < steps) {
      steps = ceil(t / c->dt);
      key   = "run.length_over_width";
      value = c->run_length_over_width;
    }
  }
  c->steps = -1;
  if (key && LimitsCheckSteps(c, key, value, steps)) c->steps = (PetscInt)steps;
}

static PetscReal PhysicalMemory(void)
{
  const long pages = sysconf(_SC_PHYS_PAGES), size = sysconf(_SC_PAGESIZE);

  return pages > 0 && size > 0 ? (PetscReal)pages * size : PETSC_MAX_REAL;
}

/* DEM (2.7): dt_max = (2 / w_c)(sqrt(1 + z^2) - z), w_c = sqrt(k_n / m_min), z = gamma_n / (2 m_min w_c),
   with the Hertz k_n and gamma_n (DESIGN.md 4) of the smallest sphere against its stiffest
   partner (the largest sphere, a wall sphere, or a plane) at the largest overlap the case can
   reach: stability.max_overlap of the smallest radius (the run stops above it), or the Hertz
   peak overlap of the fastest explicit approach if larger. */
static void StabilityDEM(Case *c, PetscMPIInt size)
{
  const PetscReal amin = c->min_radius, apart = c->walls == WALLS_ROUGH ? PetscMax(c->max_radius, c->wall_radius) : c->max_radius;
  const PetscReal Rstar = c->walls == WALLS_SMOOTH ? amin : amin * apart / (amin + apart);
  const PetscReal mmin  = c->particle_density * 4.0 / 3.0 * PETSC_PI * amin * amin * amin;
  const PetscReal Estar = c->young_modulus / (2.0 * (1.0 - c->poisson_ratio * c->poisson_ratio));
  const PetscReal le = log(c->restitution), beta = c->restitution >= 1 ? 0.0 : le / sqrt(le * le + PETSC_PI * PETSC_PI);
  PetscReal       d = c->max_overlap * amin, vmax = 0, kn, gn, w, z, ratio1, need, amaxall = apart;

  if (!(amin > 0) || !(mmin > 0) || !(Estar > 0)) return;
  for (PetscInt i = 0; i < 3 * c->npositions && c->velocities; i += 3) vmax = PetscMax(vmax, sqrt(c->velocities[i] * c->velocities[i] + c->velocities[i + 1] * c->velocities[i + 1] + c->velocities[i + 2] * c->velocities[i + 2]));
  if (vmax > 0) d = PetscMax(d, pow(15.0 * mmin * (2 * vmax) * (2 * vmax) / (16.0 * Estar * sqrt(Rstar)), 0.4));
  kn = 4.0 / 3.0 * Estar * sqrt(Rstar * d);
  gn = -2.0 * sqrt(5.0 / 6.0) * beta * sqrt(2.0 * Estar * sqrt(Rstar * d) * mmin);
  w  = sqrt(kn / mmin);
  z  = gn / (2.0 * mmin * w);
  c->dem_dt_max = 2.0 / w * (sqrt(1.0 + z * z) - z);
  if (!(isfinite(c->dem_dt_max) && c->dem_dt_max > 0)) {
    CaseError(c, "particles.contact.young_modulus = %g: with particles.density = %g the step limit (2.7) of the smallest particle (radius %g m) is dt_max = %g s, not a finite positive number; the ratio of stiffness to mass is beyond what a double holds", (double)c->young_modulus, (double)c->particle_density, (double)amin, (double)c->dem_dt_max);
    return;
  }
  ratio1 = c->dem_dt / c->dem_dt_max;
  need   = ceil(ratio1 / c->max_dem_dt_ratio - 1e-12); // substeps that bring the ratio under the limit
  if (!(need <= PETSC_MAX_INT)) {
    CaseError(c, "%s: dt_DEM / dt_max = %.4g (dt_max = %g s from (2.7), particles.contact.young_modulus = %g Pa) needs %.4g DEM substeps per step for stability.max_dem_dt_ratio = %g, more than the %d a PetscInt holds", c->has_fluid ? "dem.substeps" : "dem.dt", (double)ratio1, (double)c->dem_dt_max, (double)c->young_modulus, (double)need, (double)c->max_dem_dt_ratio, PETSC_MAX_INT);
    return;
  }
  if (c->dem_substeps_auto) c->dem_substeps = PetscMax(1, (PetscInt)need);
  c->dem_dt_ratio = ratio1 / c->dem_substeps;
  if (c->dem_dt_ratio > c->max_dem_dt_ratio) {
    CaseError(c, "dem.dt = %g: dt_DEM/dt_max = %.4g with dem.substeps = %" PetscInt_FMT " exceeds stability.max_dem_dt_ratio = %g (dt_max = %.4g s from (2.7), Hertz at an overlap of %.3g m); dem.substeps: %" PetscInt_FMT " (or auto) would give %.4g",
              (double)c->dem_dt, (double)c->dem_dt_ratio, c->dem_substeps, (double)c->max_dem_dt_ratio, (double)c->dem_dt_max, (double)d, (PetscInt)need, (double)(ratio1 / need));
  }

  /* Periodic lengths hold a contact once (minimum image). A lone particle has no partner: its
     length need only keep it clear of its own image (and of the cells its image covers),
     2 a_max + 2 dx. */
  {
    const PetscReal L[3] = {c->length, c->width, c->depth};
    const char     *key[3] = {"domain.length", "domain.width", "domain.depth"};
    const PetscBool lone = (PetscBool)(c->npositions == 1 && c->walls == WALLS_NONE);
    for (int e = 0; e < 3; e++) {
      if (e == 1 && c->walls != WALLS_NONE) continue;
      if (lone && L[e] <= 2 * amaxall + 2 * c->dx) CaseError(c, "%s = %g: a periodic length must keep the particle clear of its own image, 2 a + 2 dx = %g m", key[e], (double)L[e], (double)(2 * amaxall + 2 * c->dx));
      else if (!lone && L[e] <= 4 * amaxall) CaseError(c, "%s = %g: a periodic length must exceed twice the contact reach, 4 a_max = %g m", key[e], (double)L[e], (double)(4 * amaxall));
    }
  }
}

/* A suspension (DESIGN.md 5): the resolution a_min / dx of the coverage (refused below
   PSM_MIN_RESOLUTION, warned below PSM_WARN_RESOLUTION), the DEM step (2.7) at the fluid's dt,
   and the covered nodes with the memory of the coupling arrays. A sphere of radius a touches
   about 4/3 pi (a/dx + 0.87)^3 cells (its radius grown by half a cell diagonal). */
#define PSM_MIN_RESOLUTION  2.0
#define PSM_WARN_RESOLUTION 2.5
#define PSM_BYTES_PER_ENTRY 120.0 // a covered node's solid: coverage, B, u_s, momentum, keys

static void StabilityPSM(Case *c, PetscMPIInt size)
{
  const PetscReal res = c->min_radius / c->dx, nodes = (PetscReal)c->nx * c->ny_lattice * c->nz;
  PetscReal       touched = 0;

  if (c->walls == WALLS_ROUGH && c->wall_radius < c->min_radius && c->wall_radius > 0) {
    if (c->wall_radius / c->dx < PSM_MIN_RESOLUTION) CaseError(c, "walls.sphere_radius = %g: a_w / dx = %.4g resolves the wall spheres with fewer than %g lattice spacings per radius; lattice.dx at most %g m", (double)c->wall_radius, (double)(c->wall_radius / c->dx), PSM_MIN_RESOLUTION, (double)(c->wall_radius / PSM_MIN_RESOLUTION));
  }
  if (res < PSM_MIN_RESOLUTION) CaseError(c, "lattice.dx = %g: a_min / dx = %.4g resolves the smallest particles (radius %g m) with fewer than %g lattice spacings per radius; lattice.dx at most %g m", (double)c->dx, (double)res, (double)c->min_radius, PSM_MIN_RESOLUTION, (double)(c->min_radius / PSM_MIN_RESOLUTION));
  else if (res < PSM_WARN_RESOLUTION) CaseWarning(c, "lattice.dx = %g: a_min / dx = %.4g is below %g, where the coverage and the drag of the smallest particles lose accuracy", (double)c->dx, (double)res, PSM_WARN_RESOLUTION);
  c->psm_resolution = res;
  StabilityDEM(c, size);
  for (PetscInt j = 0; j < c->psd.K; j++) touched += c->psd.count[j] * 4.0 / 3.0 * PETSC_PI * pow(c->psd.radius[j] / c->dx + 0.87, 3);
  if (c->walls == WALLS_ROUGH && c->wall_radius > 0) { // the wall layers: upper halves of spheres on a square of spacing about 2 a_w
    const PetscReal aw = c->wall_radius / c->dx, per = (c->length / (2 * c->wall_radius)) * (c->depth / (2 * c->wall_radius));
    touched += 2 * per * 2.0 / 3.0 * PETSC_PI * pow(aw + 0.87, 3);
  }
  c->covered_fraction = nodes > 0 ? PetscMin(1.0, touched / nodes) : 0;
  c->coupling_memory_bytes = touched * PSM_BYTES_PER_ENTRY + (PetscReal)c->psd.N * (3.0 * 8 * 23 + 96.0 * 32);
  c->memory_bytes += c->coupling_memory_bytes;
}

PetscErrorCode StabilityCheck(Case *c, PetscMPIInt size)
{
  PetscReal mach, duration;

  PetscFunctionBeginUser;
  if (c->tau < TAU_WARN) CaseWarning(c, "lattice.tau = %g: close to 0.5, BGK may be unstable", (double)c->tau);
  if (c->errors.n) PetscFunctionReturn(0);

  ImpliedSteps(c);
  duration = c->steps > 0 ? c->steps * c->dt : 0;
  mach     = c->has_fluid ? ExpectedVelocity(c, duration) * c->dt / c->dx / sqrt(LATTICE_CS2) : 0;
  c->mach  = mach;
  if (mach > c->max_mach) {
    if (c->initial_amplitude != 0 && c->pressure_gradient == 0) CaseError(c, "fluid.initial.amplitude = %g: expected Mach number %.4g exceeds stability.max_mach = %g", (double)c->initial_amplitude, (double)mach, (double)c->max_mach);
    else CaseError(c, "fluid.pressure_gradient = %g: expected Mach number %.4g exceeds stability.max_mach = %g", (double)c->pressure_gradient, (double)mach, (double)c->max_mach);
  }

  StabilityGrid(c, size, c->has_particles ? StabilityHalo(c) : 0);
  if (c->has_particles && !c->has_fluid) {
    StabilityDEM(c, size);
    /* A dry scene allocates no populations: the particles with their contact history, and the
       DMDA whose decomposition the particles share. */
    c->memory_bytes = (PetscReal)c->psd.N * (3.0 * 8 * 17 + 96.0 * 32) + DMDA_BYTES_PER_NODE * c->nx * c->ny * c->nz;
    if (c->memory_bytes > 0.9 * PhysicalMemory()) CaseError(c, "domain: the %" PetscInt_FMT " particles and the decomposition of %" PetscInt_FMT " x %" PetscInt_FMT " x %" PetscInt_FMT " nodes they share need %.3g GB, more than the %.3g GB of this machine", c->psd.N, c->nx, c->ny, c->nz, (double)c->memory_bytes / 1e9, (double)PhysicalMemory() / 1e9);
    PetscFunctionReturn(0);
  }
  /* One array of 27 populations with a ghost layer (updated in place), plus one row of scratch
     and row sums; a snapshot gathers 4 values per node on rank 0 and sorts them into 4 more. */
  c->memory_bytes = LATTICE_Q * sizeof(double) * (c->nx + 2.0 * c->split[0]) * (c->ny_lattice + 2.0 * PetscMax(c->split[1], 1)) * (c->nz + 2.0 * PetscMax(c->split[2], 1));
  c->memory_bytes += DMDA_BYTES_PER_NODE * c->nx * c->ny_lattice * c->nz;
  if (c->snapshot_interval > 0) c->memory_bytes += 8.0 * sizeof(double) * c->nx * c->ny_lattice * c->nz;
  if (c->has_particles) StabilityPSM(c, size);
  if (c->memory_bytes > 0.9 * PhysicalMemory()) CaseError(c, "domain: the lattice of %" PetscInt_FMT " x %" PetscInt_FMT " x %" PetscInt_FMT " nodes needs %.3g GB, more than the %.3g GB of this machine", c->nx, c->ny_lattice, c->nz, (double)c->memory_bytes / 1e9, (double)PhysicalMemory() / 1e9);
  PetscFunctionReturn(0);
}
