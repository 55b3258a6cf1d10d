#include <math.h>
#include "scene.h"
#include "decomposition.h"
#include "log.h"

#define PACKING_TOLERANCE 0.002 // largest overlap left by the packing, of the smaller radius

static PetscInt SpeciesOf(const Psd *p, PetscReal a)
{
  PetscInt best = 0;

  for (PetscInt j = 1; j < p->K; j++)
    if (fabs(p->radius[j] - a) < fabs(p->radius[best] - a)) best = j;
  return best;
}

/* Owned particles: the explicit list, or the random packing; every rank keeps those whose centre
   its subdomain holds. On a refused packing *msg is set and nothing is placed. */
static PetscErrorCode PlaceParticles(DEM *dem, const Case *c, const SceneUnits *u, PackingInfo *info, char *msg, size_t len)
{
  const PetscInt N = c->npositions ? c->npositions : c->psd.N;
  PetscReal     *x, *a;
  PetscInt      *sp;

  PetscFunctionBeginUser;
  PetscCall(PetscMemzero(info, sizeof(*info)));
  PetscCall(PetscMalloc3(3 * N + 1, &x, N + 1, &a, N + 1, &sp));
  if (c->npositions) {
    for (PetscInt i = 0; i < N; i++) {
      for (int e = 0; e < 3; e++) x[3 * i + e] = c->positions[4 * i + e] / u->L;
      a[i]  = c->positions[4 * i + 3] / u->L;
      sp[i] = SpeciesOf(&c->psd, c->positions[4 * i + 3]);
    }
  } else {
    PetscInt k = 0;
    for (PetscInt j = 0; j < c->psd.K; j++)
      for (PetscInt q = 0; q < c->psd.count[j]; q++, k++) {
        a[k]  = c->psd.radius[j] / u->L;
        sp[k] = j;
      }
    PetscCall(PackingRandom(dem->comm, dem->dom.L, (PetscBool)(c->walls != WALLS_NONE), N, a, c->seed, PACKING_TOLERANCE, c->packing_iterations, x, info));
    if (!info->converged) {
      PetscCall(PetscSNPrintf(msg, len, "particles.volume_fraction = %g: the random packing did not converge: the largest overlap is %.3g of the smaller radius after %" PetscInt_FMT " iterations (%.1f s), above the %g it must reach (phi_rcp = %.4f); more particles.packing_iterations (%" PetscInt_FMT " now) or a lower volume fraction", (double)c->volume_fraction, (double)info->max_overlap, info->iterations, (double)info->seconds, PACKING_TOLERANCE, (double)c->psd.phi_rcp, c->packing_iterations));
      PetscCall(PetscFree3(x, a, sp));
      PetscFunctionReturn(0);
    }
  }
  for (PetscInt i = 0; i < N; i++) {
    PetscReal v[3] = {0, 0, 0};
    PetscBool mine = PETSC_TRUE;
    for (int d = 0; d < 3; d++) mine = (PetscBool)(mine && DEMDomainOwnerIndex(&dem->dom, d, x[3 * i + d]) == dem->dom.coord[d]);
    if (!mine) continue;
    if (c->velocities)
      for (int e = 0; e < 3; e++) v[e] = c->velocities[3 * i + e] * u->T / u->L;
    PetscCall(ParticlesAddOwned(&dem->p, i, sp[i], a[i], 1.0, &x[3 * i], v));
  }
  PetscCall(PetscFree3(x, a, sp));
  PetscFunctionReturn(0);
}

/* The fluid's parameters from the case, in lattice units (as CreateParticles gives the DEM its own). */
static void FluidParamsOf(const Case *c, FluidParams *p)
{
  *p = (FluidParams){
    .nodes      = {c->nx, c->ny_lattice, c->nz},
    .split      = {c->split[0], c->split[1], c->split[2]},
    .walls      = (PetscBool)(c->walls != WALLS_NONE),
    .tau        = c->tau,
    .forced     = CaseHasForce(c),
    .force      = c->force,
    .shear_wave = (PetscBool)(c->initial == INITIAL_SHEAR_WAVE),
    .amplitude  = c->initial_amplitude * c->dt / c->dx,
    .wavenumber = c->initial_wavenumber,
    .rows       = c->ny,
  };
}

/* What the fluid's diagnostics read beside it, from the case. */
static void DiagnosticsParamsOf(const Case *c, DiagnosticsParams *p)
{
  *p = (DiagnosticsParams){
    .rows              = c->ny,
    .offset            = c->lattice_offset,
    .bins              = c->profile_bins,
    .dx                = c->dx,
    .dt                = c->dt,
    .density           = c->density,
    .pressure_gradient = c->pressure_gradient,
    .width             = c->width,
    .force             = c->force,
  };
}

/* The DEM of a particle scene on the DMDA da, with its particles placed or read back. */
static PetscErrorCode CreateParticles(Scene *s, DM da, char *refusal, size_t len)
{
  const Case     *c    = s->c;
  const PetscReal L[3] = {(PetscReal)c->nx, (PetscReal)c->ny, (PetscReal)c->nz};
  const DEMWalls  walls = c->walls == WALLS_ROUGH ? DEM_WALLS_SPHERES : c->walls == WALLS_SMOOTH ? DEM_WALLS_PLANES : DEM_WALLS_NONE;
  DEM            *dem  = &s->dem;

  PetscFunctionBeginUser;
  s->u = (SceneUnits){c->dx, c->dem_dt, c->particle_density * c->dx * c->dx * c->dx};
  PetscCall(ParticlesLogRegister());
  PetscCall(DEMCreate(da, L, walls, c->wall_radius / s->u.L, c->max_radius / s->u.L, c->dem_skin / s->u.L, s->coupled, dem));
  ContactLawSet(&dem->law, c->young_modulus * s->u.T * s->u.T / (c->particle_density * s->u.L * s->u.L), c->poisson_ratio, c->restitution, c->friction, 1.0 / c->dem_substeps);
  dem->substeps       = c->dem_substeps;
  dem->h              = 1.0 / c->dem_substeps;
  dem->fixed          = c->fixed;
  dem->check_exchange = c->dem_check_exchange;
  dem->held_forces    = s->coupled;
  dem->full_refresh   = s->coupled;
  for (int e = 0; e < 3; e++) dem->gravity[e] = c->gravity[e] * s->u.T * s->u.T / s->u.L;
  s->N = c->npositions ? c->npositions : c->psd.N;
  if (s->restarted) { // the particles of the checkpoint, checked against the case, instead of a packing
    char why[512];
    PetscCall(CheckpointReadDEM(s->comm, c, &dem->dom, c->restart, &dem->p, &s->particle_state, why, sizeof(why)));
    if (why[0]) PetscCall(PetscSNPrintf(refusal, len, "-restart %s: %s", c->restart, why));
  } else PetscCall(PlaceParticles(dem, c, &s->u, &s->packing, refusal, len));
  PetscFunctionReturn(0);
}

PetscErrorCode SceneParticleMomentum(Scene *s, ExactInt P[3])
{
  const Particles *p = &s->dem.p;
  const PetscReal  r = s->c->particle_density / s->c->density; // DEM units to the fluid's

  PetscFunctionBeginUser;
  P[0] = P[1] = P[2] = 0;
  for (PetscInt i = 0; i < p->nlocal; i++)
    for (int e = 0; e < 3; e++) P[e] += ExactFromDouble(p->mass[i] * p->v[3 * i + e] * r);
  PetscCall(ExactAllreduce(s->comm, P, 3));
  PetscFunctionReturn(0);
}

PetscErrorCode SceneStart(MPI_Comm comm, const Case *c, Scene *s, char *refusal, size_t len)
{
  char why[512];

  PetscFunctionBeginUser;
  PetscCall(PetscMemzero(s, sizeof(*s)));
  refusal[0] = 0;
  s->c       = c;
  s->comm    = comm;
  PetscCallMPI(MPI_Comm_rank(comm, &s->rank));
  PetscCallMPI(MPI_Comm_size(comm, &s->size));
  s->has_fluid     = c->has_fluid;
  s->has_particles = c->has_particles;
  s->coupled       = (PetscBool)(c->has_fluid && c->has_particles);
  s->restarted     = (PetscBool)(c->restart[0] != 0);
  if (s->restarted && s->has_fluid) { // the header first: a checkpoint that does not fit builds nothing
    PetscCall(CheckpointReadState(comm, c, c->restart, &s->fluid_state, why, sizeof(why)));
    if (why[0]) PetscCall(PetscSNPrintf(refusal, len, "-restart %s: %s", c->restart, why));
  }
  PetscFunctionReturn(0);
}

/* The particles' state at the first step: a restart's as the checkpoint left it (the ghosts too,
   where the coverage of the first step needs them), else set up; and the mass of those that move. */
static PetscErrorCode StartParticles(Scene *s)
{
  const MPI_Comm            comm = s->comm;
  DEM                      *dem  = &s->dem;
  const CheckpointDEMState *r    = &s->particle_state;
  ExactInt                  m    = 0;

  PetscFunctionBeginUser;
  if (s->restarted) { // the state after the checkpoint's step: forces, torques and history as the run left them
    if (s->coupled) { // the coverage of the first step needs the ghosts
      PetscCall(DEMMigrate(&dem->dom, &dem->p));
      PetscCall(DEMBorders(&dem->dom, &dem->p));
    }
    dem->stats.max_overlap = s->rank ? 0 : r->max_overlap; // rank 0 carries the totals, the others add nothing
    dem->stats.contacts    = s->rank ? 0 : r->contacts;
    dem->stats.elastic     = s->rank ? 0 : r->elastic;
    dem->dom.outside       = s->rank ? 0 : r->outside;
    for (int e = 0; e < 3; e++) dem->wall_impulse[e] = s->rank ? 0 : r->wall_impulse[e];
  } else PetscCall(DEMSetUp(dem));
  for (PetscInt i = 0; i < dem->p.nlocal && !dem->fixed; i++) m += ExactFromDouble(dem->p.mass[i]);
  PetscCall(ExactAllreduce(comm, &m, 1));
  s->mass = ExactToDouble(m);
  PetscFunctionReturn(0);
}

/* The fluid's state at the first step: a restart's populations and balance, else (coupled) the
   fluid inside the particles moving with them and the balance of fluid and particles together. */
static PetscErrorCode StartFluid(Scene *s)
{
  const Case *c = s->c;

  PetscFunctionBeginUser;
  if (s->restarted) { // continue where the checkpoint left off (rank 0 carries the wall impulse so far)
    const CheckpointState *r = &s->fluid_state;
    PetscCall(CheckpointLoadFluid(c->restart, &s->fl));
    s->d.length = r->length;
    s->d.mass0  = r->mass0;
    for (int e = 0; e < 3; e++) {
      s->d.momentum0[e]     = r->momentum0[e];
      s->fl.wall_impulse[e] = s->rank ? 0 : r->wall_impulse[e];
    }
    if (r->force != c->force) { // a fork's new gradient: its balance counts the old force's steps at the old force
      const double nodes = (double)s->fl.nx * s->fl.ny * s->fl.nz;
      s->d.momentum0[0] += ExactFromDouble((double)r->step * (r->force - c->force) * nodes);
    }
  } else if (s->coupled) { // the fluid inside the particles moves with them; the balance holds for fluid and particles together
    ExactInt P[3], inside[3];
    PetscCall(CouplingMap(&s->cp));
    PetscCall(CouplingInitialFluid(&s->cp));
    PetscCall(DiagnosticsStartBalance(&s->d));
    PetscCall(SceneParticleMomentum(s, P));
    PetscCall(CouplingInternalMomentum(&s->cp, inside)); // as the balance counts it (CouplingHeldMomentum)
    for (int e = 0; e < 3; e++) s->d.momentum0[e] += P[e] - inside[e];
  }
  PetscFunctionReturn(0);
}

PetscErrorCode SceneBuild(Scene *s, char *refusal, size_t len)
{
  const Case    *c    = s->c;
  const MPI_Comm comm = s->comm;

  PetscFunctionBeginUser;
  refusal[0] = 0;
  if (s->has_fluid) {
    FluidParams       fp;
    DiagnosticsParams dp;
    FluidParamsOf(c, &fp);
    DiagnosticsParamsOf(c, &dp);
    PetscCall(FluidCreate(comm, &fp, &s->fl));
    PetscCall(DMViewFromOptions(s->fl.da, NULL, "-dm_view"));
    PetscCall(DiagnosticsCreate(&dp, &s->fl, &s->d));
  }
  if (s->has_particles) {
    if (!s->has_fluid) { // a dry scene: the lattice decomposes the domain all the same
      PetscCall(DecompositionCreateDMDA(comm, c->walls == WALLS_NONE ? DM_BOUNDARY_PERIODIC : DM_BOUNDARY_NONE, c->nx, c->ny, c->nz, c->split, &s->da));
      PetscCall(DMSetFromOptions(s->da));
      PetscCall(DMSetUp(s->da));
      PetscCall(DMViewFromOptions(s->da, NULL, "-dm_view"));
    }
    PetscCall(CreateParticles(s, s->has_fluid ? s->fl.da : s->da, refusal, len));
    if (refusal[0]) {
      PetscCall(SceneDestroy(s));
      PetscFunctionReturn(0);
    }
  }
  if (s->coupled) { // the hydrodynamic radius a + (q + r / a) / a (coupling/radius.h)
    PetscReal q = 0, r = 0;
    if (c->hydrodynamic_radius == RADIUS_CALIBRATED) q = COUPLING_RADIUS_K;
    else if (c->hydrodynamic_radius == RADIUS_CONSTANT) q = c->hydrodynamic_radius_k;
    else if (c->hydrodynamic_radius == RADIUS_FITTED) CouplingFittedDelta(c->tau, &q, &r);
    PetscCall(CouplingCreate(&s->fl, &s->dem, c->lattice_offset, c->tau, c->density / c->particle_density, c->hydrodynamic_torque, q, r, &s->cp));
  }

  if (s->has_particles) PetscCall(StartParticles(s));
  if (s->has_fluid) PetscCall(StartFluid(s));
  PetscFunctionReturn(0);
}

PetscErrorCode SceneStep(Scene *s)
{
  PetscFunctionBeginUser;
  if (s->coupled) PetscCall(CouplingMap(&s->cp));
  if (s->has_fluid) PetscCall(FluidStep(&s->fl));
  if (s->coupled) PetscCall(CouplingForces(&s->cp));
  if (s->has_particles) PetscCall(DEMStep(&s->dem));
  if (s->coupled) PetscCall(DEMForwardVelocities(&s->dem.dom, &s->dem.p));
  PetscFunctionReturn(0);
}

PetscInt SceneRestartStep(const Scene *s)
{
  if (!s->restarted) return -1;
  return s->has_fluid ? s->fluid_state.step : s->particle_state.step;
}

PetscReal SceneRestartWallTime(const Scene *s)
{
  if (!s->restarted) return 0;
  return s->has_fluid ? s->fluid_state.wall_time : s->particle_state.wall_time;
}

/* The particles' part of a checkpoint: the totals of the last pass and the walls' impulse over
   all ranks, and the contact history into the records the checkpoint stores. */
static PetscErrorCode CheckpointParticles(Scene *s, PetscInt step, PetscReal wall, CheckpointDEMState *ps)
{
  DEM     *dem  = &s->dem;
  PetscInt n[2] = {dem->stats.contacts, dem->dom.outside};

  PetscFunctionBeginUser;
  PetscCall(DEMStoreHistory(dem)); // the lists' contact history into the particles' records
  ps->step        = step;
  ps->wall_time   = wall;
  ps->max_overlap = dem->stats.max_overlap; // since the last row on the interval: the next one reports it
  ps->elastic     = dem->stats.elastic;
  for (int e = 0; e < 3; e++) ps->wall_impulse[e] = dem->wall_impulse[e];
  LogTraffic(TRAFFIC_REDUCTIONS, 0);
  PetscCallMPI(MPI_Allreduce(MPI_IN_PLACE, &ps->max_overlap, 1, MPIU_REAL, MPI_MAX, s->comm));
  LogTraffic(TRAFFIC_REDUCTIONS, 0);
  PetscCallMPI(MPI_Allreduce(MPI_IN_PLACE, n, 2, MPIU_INT, MPI_SUM, s->comm));
  PetscCall(ExactAllreduce(s->comm, &ps->elastic, 1));
  PetscCall(ExactAllreduce(s->comm, ps->wall_impulse, 3));
  ps->contacts = n[0];
  ps->outside  = n[1];
  PetscFunctionReturn(0);
}

PetscErrorCode SceneWriteCheckpoint(Scene *s, PetscInt step, PetscReal wall)
{
  CheckpointState    fs;
  CheckpointDEMState ps;

  PetscFunctionBeginUser;
  PetscCall(PetscMemzero(&fs, sizeof(fs)));
  PetscCall(PetscMemzero(&ps, sizeof(ps)));
  if (s->has_particles) PetscCall(CheckpointParticles(s, step, wall, &ps));
  if (!s->has_fluid) {
    PetscCall(CheckpointWriteDEM(s->comm, s->c, &s->dem.p, &ps));
    PetscFunctionReturn(0);
  }
  fs.step      = step;
  fs.length    = s->d.length;
  fs.wall_time = wall;
  fs.mass0     = s->d.mass0;
  for (int e = 0; e < 3; e++) {
    fs.momentum0[e]    = s->d.momentum0[e];
    fs.wall_impulse[e] = s->fl.wall_impulse[e];
  }
  PetscCall(ExactAllreduce(s->comm, fs.wall_impulse, 3));
  PetscCall(CheckpointWrite(s->c, &s->fl, &fs, s->has_particles ? &s->dem.p : NULL, &ps));
  PetscFunctionReturn(0);
}

PetscErrorCode SceneDestroy(Scene *s)
{
  PetscFunctionBeginUser;
  if (s->coupled && s->cp.fl) PetscCall(CouplingDestroy(&s->cp));
  if (s->has_particles && s->dem.comm) PetscCall(DEMDestroy(&s->dem));
  PetscCall(DMDestroy(&s->da));
  if (s->has_fluid && s->fl.da) {
    PetscCall(DiagnosticsDestroy(&s->d));
    PetscCall(FluidDestroy(&s->fl));
  }
  PetscCall(PetscMemzero(s, sizeof(*s)));
  PetscFunctionReturn(0);
}
