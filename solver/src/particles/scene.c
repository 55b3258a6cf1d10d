#include <math.h>
#include <petscdmda.h>
#include "scene.h"
#include "dem.h"
#include "packing.h"
#include "../results/output.h"
#include "../results/checkpoint.h"
#include "../results/dispersion.h"
#include "../log.h"

#define PACKING_TOLERANCE 0.002 // largest overlap left by the packing, of the smaller radius
#define PROGRESS_SECONDS  1.0

/* DEM units: length dx, time the step dem.dt, mass rho_p dx^3. The conversions, in one place. */
typedef struct {
  PetscReal L, T, M; // SI size of the units
} Units;

static PetscInt SpeciesOf(const Psd *p, PetscReal a)
{
  PetscInt best = 0;

  for (PetscInt j = 1; j < p->K; j++)
    if (fabs(p->radius[j] - a) < fabs(p->radius[best] - a)) best = j;
  return best;
}

/* Owned particles: the explicit list, or the random packing; every rank keeps those whose centre
   its subdomain holds. On a refused packing *msg is set and nothing is placed. */
static PetscErrorCode PlaceParticles(DEM *dem, const Case *c, const Units *u, PackingInfo *info, char *msg, size_t len)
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
      PetscCall(PetscSNPrintf(msg, len, "particles.volume_fraction = %g: the random packing did not converge: the largest overlap is %.3g of the smaller radius after %" PetscInt_FMT " iterations (%.1f s), above the %g it must reach (phi_rcp = %.4f)", (double)c->volume_fraction, (double)info->max_overlap, info->iterations, (double)info->seconds, PACKING_TOLERANCE, (double)c->psd.phi_rcp));
      PetscCall(PetscFree3(x, a, sp));
      PetscFunctionReturn(0);
    }
  }
  for (PetscInt i = 0; i < N; i++) {
    PetscReal v[3] = {0, 0, 0};
    if (DEMDomainOwnerIndex(&dem->dom, 1, x[3 * i + 1]) != dem->dom.coord[1] || DEMDomainOwnerIndex(&dem->dom, 2, x[3 * i + 2]) != dem->dom.coord[2]) continue;
    if (c->velocities)
      for (int e = 0; e < 3; e++) v[e] = c->velocities[3 * i + e] * u->T / u->L;
    PetscCall(ParticlesAddOwned(&dem->p, i, sp[i], a[i], 1.0, &x[3 * i], v));
  }
  PetscCall(PetscFree3(x, a, sp));
  PetscFunctionReturn(0);
}

/* All particles on rank 0, ordered by id (ids are 0 .. N-1), SI. */
static PetscErrorCode Snapshot(DEM *dem, const Units *u, Result *r, PetscInt step, PetscInt N)
{
  const Particles *p = &dem->p;
  PetscMPIInt      rank, size, n = (PetscMPIInt)(11 * p->nlocal), *counts = NULL, *displs = NULL;
  PetscReal       *send, *recv = NULL, *x = NULL, *v = NULL, *w = NULL, *a = NULL;
  PetscInt64      *id = NULL;
  PetscInt        *sp = NULL;

  PetscFunctionBeginUser;
  PetscCallMPI(MPI_Comm_rank(dem->comm, &rank));
  PetscCallMPI(MPI_Comm_size(dem->comm, &size));
  PetscCall(PetscMalloc1(n + 1, &send));
  for (PetscInt i = 0; i < p->nlocal; i++) {
    PetscReal *b = send + 11 * i;
    b[0]         = (PetscReal)p->id[i];
    b[1]         = p->radius[i] * u->L;
    b[2]         = p->species[i];
    for (int e = 0; e < 3; e++) {
      b[3 + e] = p->x[3 * i + e] * u->L;
      b[6 + e] = p->v[3 * i + e] * u->L / u->T;
    }
    b[9]  = 0;
    b[10] = 0;
  }
  if (!rank) PetscCall(PetscMalloc2(size, &counts, size, &displs));
  PetscCallMPI(MPI_Gather(&n, 1, MPI_INT, counts, 1, MPI_INT, 0, dem->comm));
  if (!rank) {
    PetscInt total = 0;
    for (PetscMPIInt q = 0; q < size; q++) {
      displs[q] = (PetscMPIInt)total;
      total += counts[q];
    }
    PetscCheck(total == 11 * N, PETSC_COMM_SELF, PETSC_ERR_PLIB, "snapshot: %" PetscInt_FMT " particles on the ranks, %" PetscInt_FMT " in the scene", total / 11, N);
    PetscCall(PetscMalloc1(total + 1, &recv));
  }
  PetscCallMPI(MPI_Gatherv(send, n, MPIU_REAL, recv, counts, displs, MPIU_REAL, 0, dem->comm));
  /* angular velocity travels separately: three more values each */
  {
    PetscReal *ws, *wr = NULL;
    PetscMPIInt nw = (PetscMPIInt)(4 * p->nlocal);
    PetscCall(PetscMalloc1(nw + 1, &ws));
    for (PetscInt i = 0; i < p->nlocal; i++) {
      ws[4 * i] = (PetscReal)p->id[i];
      for (int e = 0; e < 3; e++) ws[4 * i + 1 + e] = p->w[3 * i + e] / u->T;
    }
    if (!rank) {
      for (PetscMPIInt q = 0; q < size; q++) {
        counts[q] = counts[q] / 11 * 4;
        displs[q] = displs[q] / 11 * 4;
      }
      PetscCall(PetscMalloc1(4 * N + 1, &wr));
    }
    PetscCallMPI(MPI_Gatherv(ws, nw, MPIU_REAL, wr, counts, displs, MPIU_REAL, 0, dem->comm));
    if (!rank) {
      PetscCall(PetscMalloc6(N + 1, &id, N + 1, &a, N + 1, &sp, 3 * N + 1, &x, 3 * N + 1, &v, 3 * N + 1, &w));
      for (PetscInt q = 0; q < N; q++) {
        const PetscReal *b = recv + 11 * q;
        const PetscInt   i = (PetscInt)b[0];
        id[i]              = i;
        a[i]               = b[1];
        sp[i]              = (PetscInt)b[2];
        for (int e = 0; e < 3; e++) {
          x[3 * i + e] = b[3 + e];
          v[3 * i + e] = b[6 + e];
        }
      }
      for (PetscInt q = 0; q < N; q++) {
        const PetscInt i = (PetscInt)wr[4 * q];
        for (int e = 0; e < 3; e++) w[3 * i + e] = wr[4 * q + 1 + e];
      }
    }
    PetscCall(ResultAppendSnapshot(r, step, N, id, a, sp, x, v, w));
    PetscCall(PetscFree(ws));
    PetscCall(PetscFree(wr));
  }
  if (!rank) PetscCall(PetscFree6(id, a, sp, x, v, w));
  PetscCall(PetscFree(send));
  PetscCall(PetscFree(recv));
  if (!rank) PetscCall(PetscFree2(counts, displs));
  PetscFunctionReturn(0);
}

/* Owned particles in SI across the channel: centre y, radius, species. */
static PetscErrorCode ParticlesAcross(const DEM *dem, const Units *u, PetscReal **y, PetscReal **a)
{
  const Particles *p = &dem->p;

  PetscFunctionBeginUser;
  PetscCall(PetscMalloc2(p->nlocal + 1, y, p->nlocal + 1, a));
  for (PetscInt i = 0; i < p->nlocal; i++) {
    (*y)[i] = p->x[3 * i + 1] * u->L;
    (*a)[i] = p->radius[i] * u->L;
  }
  PetscFunctionReturn(0);
}

static void DispersionSetup(const Case *c, DispersionParams *d)
{
  d->species   = c->psd.K;
  d->phi_bulk  = c->psd.bulk_volume_fraction;
  d->width     = c->width;
  d->slab_area = c->length * c->depth;
  d->bins      = c->profile_bins;
}

/* A row of phi and phi_j across y (exact sphere-slab volumes). */
static PetscErrorCode ProfileRowDEM(DEM *dem, const Case *c, const Units *u, Result *r, PetscInt step)
{
  DispersionParams d;
  PetscReal       *y, *a, *phi, *phi_j;

  PetscFunctionBeginUser;
  DispersionSetup(c, &d);
  PetscCall(ParticlesAcross(dem, u, &y, &a));
  PetscCall(PetscMalloc2(d.bins, &phi, d.bins * d.species, &phi_j));
  PetscCall(DispersionProfiles(dem->comm, &d, dem->p.nlocal, y, a, dem->p.species, phi, phi_j));
  PetscCall(ResultAppendParticleProfile(r, step, phi, phi_j));
  PetscCall(PetscFree2(phi, phi_j));
  PetscCall(PetscFree2(y, a));
  PetscFunctionReturn(0);
}

static PetscErrorCode SeriesRowDEM(DEM *dem, const Case *c, const Units *u, Result *r, PetscInt step, PetscReal time, PetscReal wall, DEMTotals *t)
{
  DispersionParams d;
  PetscReal       *y, *a, *Cj, C, Csigma;
  const PetscReal E = u->M * u->L * u->L / (u->T * u->T), P = u->M * u->L / u->T;
  PetscReal       v[PSERIES_N];
  SeriesRow       row;

  PetscFunctionBeginUser;
  PetscCall(DEMGetTotals(dem, t));
  v[PSERIES_MAX_OVERLAP]       = t->max_overlap;
  v[PSERIES_CONTACTS]          = t->contacts;
  v[PSERIES_KINETIC_ENERGY]    = t->kinetic * E;
  v[PSERIES_ROTATIONAL_ENERGY] = t->rotational * E;
  v[PSERIES_ELASTIC_ENERGY]    = t->elastic * E;
  v[PSERIES_TOTAL_ENERGY]      = (t->kinetic + t->rotational + t->elastic) * E;
  for (int e = 0; e < 3; e++) v[PSERIES_MOMENTUM_X + e] = t->momentum[e] * P;
  v[PSERIES_PARTICLES_OUTSIDE] = t->outside;
  PetscCall(PetscMemzero(&row, sizeof(row)));
  row.step                    = step;
  row.value[SERIES_TIME]      = time;
  row.value[SERIES_WALL_TIME] = wall;
  DispersionSetup(c, &d);
  PetscCall(ParticlesAcross(dem, u, &y, &a));
  PetscCall(PetscMalloc1(d.species, &Cj));
  PetscCall(DispersionSeries(dem->comm, &d, dem->p.nlocal, y, dem->p.species, Cj, &C, &Csigma));
  PetscCall(ResultAppendDispersion(r, Cj, C, Csigma));
  PetscCall(PetscFree(Cj));
  PetscCall(PetscFree2(y, a));
  PetscCall(ResultAppendParticleSeries(r, v));
  PetscCall(ResultAppendSeries(r, &row));
  PetscFunctionReturn(0);
}

PetscErrorCode RunDEM(MPI_Comm comm, const Case *c, volatile sig_atomic_t *stop_signal, int *code)
{
  const Units     u = {c->dx, c->dem_dt, c->particle_density * c->dx * c->dx * c->dx};
  const PetscReal L[3] = {(PetscReal)c->nx, (PetscReal)c->ny, (PetscReal)c->nz};
  PetscMPIInt     rank, size;
  DM              da;
  DEM             dem;
  Result          result;
  ResultTiming    timing;
  PackingInfo     info;
  DEMTotals       t;
  PetscBool       created;
  PetscInt        step = 0, step0 = 0, last_series = -1, last_snapshot = -1, last_profile = -1, N;
  double          start, last_progress, wall0 = 0, run_start;
  CheckpointDEMState restart;
  PetscReal       progress_interval = PROGRESS_SECONDS;
  const char     *modules[8], *const status_name[3] = {"completed", "unstable", "stopped"};
  int             status = 0;
  char            message[1024] = "", list[256] = "";
  PetscInt        nmod;
  const DEMWalls  walls = c->walls == WALLS_ROUGH ? DEM_WALLS_SPHERES : c->walls == WALLS_SMOOTH ? DEM_WALLS_PLANES : DEM_WALLS_NONE;

  PetscFunctionBeginUser;
  PetscCall(PetscMemzero(&timing, sizeof(timing)));
  PetscCallMPI(MPI_Comm_rank(comm, &rank));
  PetscCallMPI(MPI_Comm_size(comm, &size));
  PetscCall(PetscOptionsGetReal(NULL, NULL, "-progress_interval", &progress_interval, NULL));
  PetscCall(ParticlesLogRegister());
  PetscCall(PetscLogStagePush(LOG_STAGE_SETUP));
  PetscCall(DMDACreate3d(comm, DM_BOUNDARY_PERIODIC, c->walls == WALLS_NONE ? DM_BOUNDARY_PERIODIC : DM_BOUNDARY_NONE, DM_BOUNDARY_PERIODIC, DMDA_STENCIL_BOX, c->nx, c->ny, c->nz, c->split[0], c->split[1], c->split[2], 1, 1, NULL, NULL, NULL, &da));
  PetscCall(DMSetFromOptions(da));
  PetscCall(DMSetUp(da));
  PetscCall(DMViewFromOptions(da, NULL, "-dm_view"));
  PetscCall(DEMCreate(da, L, walls, c->wall_radius / u.L, c->max_radius / u.L, &dem));
  ContactLawSet(&dem.law, c->young_modulus * u.T * u.T / (c->particle_density * u.L * u.L), c->poisson_ratio, c->restitution, c->friction, 1.0 / c->dem_substeps);
  dem.substeps = c->dem_substeps;
  dem.h        = 1.0 / c->dem_substeps;
  dem.fixed    = c->fixed;
  dem.check_exchange = c->dem_check_exchange;
  for (int e = 0; e < 3; e++) dem.gravity[e] = c->gravity[e] * u.T * u.T / u.L;
  PetscCall(PetscMemzero(&restart, sizeof(restart)));
  if (c->restart[0]) { // the particles of the checkpoint, checked against the case, instead of a packing
    char why[512];
    PetscCall(PetscMemzero(&info, sizeof(info)));
    PetscCall(CheckpointReadDEM(comm, c, &dem.dom, c->restart, &dem.p, &restart, why, sizeof(why)));
    if (why[0]) PetscCall(PetscSNPrintf(message, sizeof(message), "-restart %s: %s", c->restart, why));
  } else PetscCall(PlaceParticles(&dem, c, &u, &info, message, sizeof(message)));
  if (message[0]) { // a packing that cannot converge or a checkpoint that does not fit: refused, nothing written
    if (!rank) fprintf(stderr, "lbdem: error: %s\n", message);
    *code = 2;
    PetscCall(PetscLogStagePop());
    PetscCall(DEMDestroy(&dem));
    PetscCall(DMDestroy(&da));
    PetscFunctionReturn(0);
  }
  N = c->npositions ? c->npositions : c->psd.N;
  PetscCall(ResultCreate(comm, c, c->restart[0] ? restart.step : -1, &result, &created));
  if (!created) {
    if (!rank) fprintf(stderr, "lbdem: error: output.file = %s: %s\n", c->output_file, c->restart[0] ? "the result file to continue cannot be read, or its copy cannot be written" : "cannot be created");
    *code = 2;
    PetscCall(PetscLogStagePop());
    PetscCall(DEMDestroy(&dem));
    PetscCall(DMDestroy(&da));
    PetscFunctionReturn(0);
  }
  if (c->restart[0]) { // the state after step restart.step: forces, torques and history as the run left them
    step = step0 = restart.step;
    wall0        = restart.wall_time;
    /* rows at the checkpoint step are kept only on their interval (a stopped run's extra row is not) */
    last_series            = step % c->series_interval ? -1 : step;
    last_profile           = step % c->profile_interval ? -1 : step;
    last_snapshot          = c->snapshot_interval > 0 && step % c->snapshot_interval == 0 ? step : -1;
    dem.stats.max_overlap  = rank ? 0 : restart.max_overlap; // rank 0 carries the totals, the others add nothing
    dem.stats.contacts     = rank ? 0 : restart.contacts;
    dem.stats.elastic      = rank ? 0 : restart.elastic;
    dem.dom.outside        = rank ? 0 : restart.outside;
  } else PetscCall(DEMSetUp(&dem));
  PetscCall(CaseModules(c, modules, &nmod));
  for (PetscInt i = 0; i < nmod; i++) {
    PetscCall(PetscStrlcat(list, i ? ", \"" : "\"", sizeof(list)));
    PetscCall(PetscStrlcat(list, modules[i], sizeof(list)));
    PetscCall(PetscStrlcat(list, "\"", sizeof(list)));
  }
  LogPrintEvent(rank, "{\"event\": \"start\", \"name\": \"%s\", \"steps\": %" PetscInt_FMT ", \"ranks\": %d, \"modules\": [%s], \"nodes\": [%" PetscInt_FMT ", %" PetscInt_FMT ", %" PetscInt_FMT "], \"particles\": %" PetscInt_FMT ", \"substeps\": %" PetscInt_FMT ", \"packing_seconds\": %.3f, \"packing_iterations\": %" PetscInt_FMT ", \"packing_overlap\": %.6g}", c->name, c->steps, size, list, c->nx, c->ny, c->nz, N, dem.substeps, (double)info.seconds, info.iterations, (double)info.max_overlap);
  if (!c->restart[0]) {
    PetscCall(SeriesRowDEM(&dem, c, &u, &result, 0, 0, 0, &t));
    last_series = 0;
  }
  if (c->snapshot_interval > 0 && !c->restart[0]) {
    PetscCall(Snapshot(&dem, &u, &result, 0, N));
    last_snapshot = 0;
  }
  PetscCall(PetscLogStagePop());

  PetscCall(PetscLogStagePush(LOG_STAGE_STEPPING));
  run_start = MPI_Wtime();
  start = last_progress = run_start - wall0; // the wall_time column runs on across restarts
  while (!((c->run_steps > 0 && step >= c->run_steps) || (c->run_time > 0 && step >= (PetscInt)ceil(c->run_time / c->dt - 1e-9)))) {
    PetscInt  stop = *stop_signal ? 1 : (c->run_max_wall_time > 0 && MPI_Wtime() - run_start > c->run_max_wall_time ? 2 : 0); // run.max_wall_time is per run
    PetscReal overlap;

    PetscCall(DEMStep(&dem));
    step++;
    PetscCallMPI(MPI_Allreduce(MPI_IN_PLACE, &stop, 1, MPIU_INT, MPI_MAX, comm));
    overlap = dem.stats.max_overlap; // before a stop row off the interval resets it
    if (step % c->series_interval == 0 || stop) {
      PetscCall(SeriesRowDEM(&dem, c, &u, &result, step, step * c->dt, MPI_Wtime() - start, &t));
      last_series = step;
      /* guards (DESIGN.md 5): non-finite state, overlaps above the bound, particles outside */
      if (!isfinite(t.kinetic) || !isfinite(t.max_overlap)) {
        status = 1;
        PetscCall(PetscSNPrintf(message, sizeof(message), "NaN or Inf in the particles at step %" PetscInt_FMT " (t = %g s)", step, step * (double)c->dt));
      } else if (t.max_overlap > c->max_overlap) {
        status = 1;
        PetscCall(PetscSNPrintf(message, sizeof(message), "largest overlap %.4g of the smaller radius above stability.max_overlap = %g at step %" PetscInt_FMT " (t = %g s); dem.dt or the velocities are too large", (double)t.max_overlap, (double)c->max_overlap, step, step * (double)c->dt));
      } else if (t.outside > 0) {
        status = 1;
        PetscCall(PetscSNPrintf(message, sizeof(message), "%" PetscInt_FMT " particles outside the walls at step %" PetscInt_FMT " (t = %g s)", t.outside, step, step * (double)c->dt));
      }
      if (status) break;
    }
    if (step % c->profile_interval == 0) {
      PetscCall(ProfileRowDEM(&dem, c, &u, &result, step));
      last_profile = step;
    }
    if (c->snapshot_interval > 0 && step % c->snapshot_interval == 0) {
      PetscCall(Snapshot(&dem, &u, &result, step, N));
      last_snapshot = step;
    }
    if (MPI_Wtime() - last_progress >= progress_interval) {
      last_progress = MPI_Wtime();
      LogPrintEvent(rank, "{\"event\": \"progress\", \"step\": %" PetscInt_FMT ", \"steps\": %" PetscInt_FMT ", \"L_over_W\": 0, \"time\": %.9g, \"wall\": %.3f, \"mlups\": 0, \"particle_steps_per_s\": %.4g}", step, c->steps, step * (double)c->dt, last_progress - start, (double)N * (step - step0) / (last_progress - run_start));
    }
    if ((c->checkpoint_interval > 0 && step % c->checkpoint_interval == 0) || stop) {
      /* the largest overlap since the last row on the interval, carried into the next row */
      CheckpointDEMState s     = {step, MPI_Wtime() - start, step % c->series_interval ? overlap : dem.stats.max_overlap, dem.stats.contacts, dem.dom.outside, dem.stats.elastic};
      PetscInt           n[2] = {s.contacts, s.outside};
      PetscCallMPI(MPI_Allreduce(MPI_IN_PLACE, &s.max_overlap, 1, MPIU_REAL, MPI_MAX, comm));
      PetscCallMPI(MPI_Allreduce(MPI_IN_PLACE, n, 2, MPIU_INT, MPI_SUM, comm));
      PetscCall(ExactAllreduce(comm, &s.elastic, 1));
      s.contacts = n[0];
      s.outside  = n[1];
      PetscCall(CheckpointWriteDEM(comm, c, &dem.p, &s));
    }
    if (stop) {
      status = 2;
      PetscCall(PetscSNPrintf(message, sizeof(message), "%s at step %" PetscInt_FMT "; checkpoint %s", stop == 2 ? "run.max_wall_time reached" : "stopped by a signal", step, c->checkpoint_file));
      break;
    }
  }
  if (!status && last_series != step) PetscCall(SeriesRowDEM(&dem, c, &u, &result, step, step * c->dt, MPI_Wtime() - start, &t));
  if (!status && last_profile != step) PetscCall(ProfileRowDEM(&dem, c, &u, &result, step));
  if (!status && c->snapshot_interval > 0 && last_snapshot != step) PetscCall(Snapshot(&dem, &u, &result, step, N));
  timing.total = MPI_Wtime() - run_start;
  PetscCall(PetscLogStagePop());
  PetscCall(LogEventSeconds(LOG_DEM_FORCE, &timing.dem_force));
  PetscCall(LogEventSeconds(LOG_DEM_EXCHANGE, &timing.dem_exchange));
  PetscCall(LogEventSeconds(LOG_OUTPUT, &timing.output));
  timing.packing                   = info.seconds;
  timing.particle_steps_per_second = timing.total > 0 ? (double)N * (step - step0) / timing.total : 0;
  if (!message[0]) PetscCall(PetscSNPrintf(message, sizeof(message), "completed %" PetscInt_FMT " steps of %" PetscInt_FMT " particles", step, N));
  PetscCall(ResultFinish(&result, status_name[status], message, &timing));
  LogPrintEvent(rank, "{\"event\": \"progress\", \"step\": %" PetscInt_FMT ", \"steps\": %" PetscInt_FMT ", \"L_over_W\": 0, \"time\": %.9g, \"wall\": %.3f, \"mlups\": 0, \"particle_steps_per_s\": %.4g}", step, c->steps, step * (double)c->dt, (double)timing.total, (double)timing.particle_steps_per_second);
  LogPrintEvent(rank, "{\"event\": \"end\", \"status\": \"%s\", \"step\": %" PetscInt_FMT ", \"message\": \"%s\"}", status_name[status], step, message);
  *code = status == 0 ? 0 : status == 1 ? 3 : 4;
  PetscCall(DEMDestroy(&dem));
  PetscCall(DMDestroy(&da));
  PetscFunctionReturn(0);
}
