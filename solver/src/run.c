#include <math.h>
#include "run.h"
#include "scene.h"
#include "events.h"
#include "fluid/lattice.h"
#include "results/series.h"
#include "log.h"

/* The step loop in the shape of LAMMPS's Verlet::run: each step a stop check, the scene's step,
   the guards, then each output where this step is due for it. The loop owns its state (below):
   the step, the stop request (its one reduction a step), the clocks and what it wrote last. */

#define PROGRESS_SECONDS 1.0 // default pace of the progress lines (-progress_interval)

typedef enum {
  STATUS_COMPLETED,
  STATUS_UNSTABLE,
  STATUS_STOPPED
} RunStatus;

static const char *const STATUS_NAME[3] = {"completed", "unstable", "stopped"};

typedef struct {
  PetscInt     step, step0; // now, and where this run began (a restart's checkpoint step)
  PetscInt     stop;        // a stop request of any rank this step: 0 none, 1 a signal, 2 run.max_wall_time
  RunStatus    status;
  char         message[1024];
  double       run_start, start; // wall clock of this run's first step, and of step 0 (a restart's wall time runs on)
  double       last_progress, progress_interval;
  ProgressPace pace;
  PetscInt     last_row, last_profile, last_snapshot; // steps last written, -1: none
  DEMTotals    totals;                                // of the last series row
} Loop;

static PetscBool StopRuleReached(const Scene *s, PetscInt step)
{
  const Case *c = s->c;

  if (c->run_steps > 0 && step >= c->run_steps) return PETSC_TRUE;
  if (c->run_time > 0 && step >= (PetscInt)ceil(c->run_time / c->dt - 1e-9)) return PETSC_TRUE;
  if (s->has_fluid && c->run_length_over_width > 0 && s->d.length / c->ny >= c->run_length_over_width) return PETSC_TRUE;
  return PETSC_FALSE;
}

static PetscBool Due(PetscInt interval, PetscInt step) { return (PetscBool)(interval > 0 && step % interval == 0); }

/* The stop request of this rank, before a step (a signal, or run.max_wall_time, which is per
   run), made every rank's by the loop's one reduction: the step it comes before is the last. */
static PetscErrorCode StopRequest(const Scene *s, Loop *L, volatile sig_atomic_t *stop_signal)
{
  const PetscReal max_wall = s->c->run_max_wall_time;

  PetscFunctionBeginUser;
  L->stop = *stop_signal ? 1 : (max_wall > 0 && MPI_Wtime() - L->run_start > max_wall ? 2 : 0);
  if (s->size > 1) {
    LogTraffic(TRAFFIC_REDUCTIONS, 0);
    PetscCallMPI(MPI_Allreduce(MPI_IN_PLACE, &L->stop, 1, MPIU_INT, MPI_MAX, s->comm));
  }
  PetscFunctionReturn(0);
}

/* The fluid's guards, every step (DESIGN.md 5): a NaN or Inf, or a Mach number above 1. */
static PetscErrorCode FluidGuard(Scene *s, Loop *L)
{
  PetscInt node[3];

  PetscFunctionBeginUser;
  PetscCall(DiagnosticsAfterStep(&s->d));
  if (!(s->d.nonfinite || s->d.umax2 > LATTICE_CS2)) PetscFunctionReturn(0);
  PetscCall(DiagnosticsLocateFault(&s->d, node));
  L->status = STATUS_UNSTABLE;
  PetscCall(PetscSNPrintf(L->message, sizeof(L->message), "%s at step %" PetscInt_FMT " (t = %g s), node (%" PetscInt_FMT ", %" PetscInt_FMT ", %" PetscInt_FMT ")", s->d.nonfinite ? "NaN or Inf in the fluid" : "Mach number above 1", L->step, L->step * (double)s->c->dt, node[0], node[1], node[2]));
  PetscFunctionReturn(0);
}

/* The run-time guards of the particles (DESIGN.md 5), at each series row: non-finite state,
   overlaps above the bound, particles outside the walls. */
static PetscBool ParticleGuard(const Scene *s, const DEMTotals *t, PetscInt step, char *message, size_t len)
{
  const Case *c = s->c;

  if (!isfinite(t->kinetic) || !isfinite(t->max_overlap)) PetscSNPrintf(message, len, "NaN or Inf in the particles at step %" PetscInt_FMT " (t = %g s)", step, step * (double)c->dt);
  else if (t->max_overlap > c->max_overlap) PetscSNPrintf(message, len, "largest overlap %.4g of the smaller radius above stability.max_overlap = %g at step %" PetscInt_FMT " (t = %g s); %s or the velocities are too large", (double)t->max_overlap, (double)c->max_overlap, step, step * (double)c->dt, s->has_fluid ? "the DEM step (dem.substeps)" : "dem.dt");
  else if (t->outside > 0) PetscSNPrintf(message, len, "%" PetscInt_FMT " particles outside the walls at step %" PetscInt_FMT " (t = %g s)", t->outside, step, step * (double)c->dt);
  else return PETSC_FALSE;
  return PETSC_TRUE;
}

/* A series row (wall: its wall_time); a row on the interval starts the largest overlap anew (a
   stop row off it leaves it to the checkpoint, for the next row on the interval). */
static PetscErrorCode WriteRow(Scene *s, Result *r, Loop *L, double wall)
{
  PetscFunctionBeginUser;
  PetscCall(SeriesWriteRow(r, s, L->step, wall, &L->totals));
  L->last_row = L->step;
  if (s->has_particles && Due(s->c->series_interval, L->step)) DEMResetMaxOverlap(&s->dem);
  PetscFunctionReturn(0);
}

static PetscErrorCode WriteProfile(Scene *s, Result *r, Loop *L)
{
  PetscFunctionBeginUser;
  PetscCall(SeriesWriteProfile(r, s, L->step));
  L->last_profile = L->step;
  PetscFunctionReturn(0);
}

static PetscErrorCode WriteSnapshot(Scene *s, Result *r, Loop *L)
{
  PetscFunctionBeginUser;
  PetscCall(SeriesWriteSnapshot(r, s, L->step));
  L->last_snapshot = L->step;
  PetscFunctionReturn(0);
}

static PetscErrorCode WriteProgress(const Scene *s, Loop *L)
{
  PetscFunctionBeginUser;
  L->last_progress = MPI_Wtime();
  PetscCall(EventProgress(s, &L->pace, L->step, L->last_progress - L->start, L->last_progress - L->run_start, L->step - L->step0));
  PetscFunctionReturn(0);
}

/* The scene and its result file, in an order that a kill or a refusal leaves right: a fluid
   scene's file exists before its lattice is built (a kill during start-up leaves it, whole), a
   particle scene's only once its particles are placed, so that a packing or a checkpoint that
   does not fit leaves nothing written. Where the case cannot start, it says why on stderr and
   *ready is false, with nothing left to destroy. */
static PetscErrorCode SetUp(MPI_Comm comm, const Case *c, Scene *s, Result *r, Loop *L, PetscBool *ready)
{
  PetscBool   created = PETSC_TRUE;
  PetscMPIInt rank;

  PetscFunctionBeginUser;
  *ready = PETSC_FALSE;
  PetscCallMPI(MPI_Comm_rank(comm, &rank)); // a refused scene is zeroed, its rank too
  PetscCall(SceneStart(comm, c, s, L->message, sizeof(L->message)));
  if (!L->message[0] && !s->has_particles) PetscCall(ResultCreate(comm, c, SceneRestartStep(s), r, &created));
  if (!L->message[0] && created) PetscCall(SceneBuild(s, L->message, sizeof(L->message)));
  if (L->message[0]) { // refused, nothing written
    if (!rank) fprintf(stderr, "lbdem: error: %s\n", L->message);
    PetscFunctionReturn(0);
  }
  if (created && s->has_particles) PetscCall(ResultCreate(comm, c, SceneRestartStep(s), r, &created));
  if (!created) {
    if (!rank) fprintf(stderr, "lbdem: error: output.file = %s: %s\n", c->output_file, s->restarted ? "the result file to continue cannot be read, or its copy cannot be written" : "cannot be created");
    PetscCall(SceneDestroy(s));
    PetscFunctionReturn(0);
  }
  *ready = PETSC_TRUE;
  PetscFunctionReturn(0);
}

/* Where the loop starts: at 0 with the particles' row and the first snapshot, or at a restart's
   checkpoint step, whose rows the continued result keeps only on their interval (a stopped run's
   extra row is not kept). */
static PetscErrorCode Begin(Scene *s, Result *r, Loop *L)
{
  const Case *c = s->c;

  PetscFunctionBeginUser;
  L->progress_interval = PROGRESS_SECONDS;
  PetscCall(PetscOptionsGetReal(NULL, NULL, "-progress_interval", &L->progress_interval, NULL));
  L->step = L->step0 = s->restarted ? SceneRestartStep(s) : 0;
  L->last_row = L->last_profile = L->last_snapshot = -1;
  if (s->restarted && s->has_particles) {
    L->last_row      = Due(c->series_interval, L->step) ? L->step : -1;
    L->last_profile  = Due(c->profile_interval, L->step) ? L->step : -1;
    L->last_snapshot = Due(c->snapshot_interval, L->step) ? L->step : -1;
  } else if (s->restarted) L->last_row = L->last_profile = L->step;
  PetscCall(EventStart(s, L->step));
  if (!s->restarted && s->has_particles) PetscCall(WriteRow(s, r, L, 0)); // the particles' state at the start
  if (!s->restarted && c->snapshot_interval > 0) PetscCall(WriteSnapshot(s, r, L));
  PetscFunctionReturn(0);
}

/* The clocks of the stepping: wall_time runs on across restarts; the traffic counts its steps. */
static PetscErrorCode StartClocks(const Scene *s, Loop *L)
{
  PetscFunctionBeginUser;
  PetscCall(PetscMemzero(LOG_TRAFFIC, sizeof(LOG_TRAFFIC)));
  L->run_start = MPI_Wtime();
  L->start = L->last_progress = L->run_start - SceneRestartWallTime(s);
  ProgressPaceAdd(&L->pace, 0, ProgressMeasureAt(s->c, L->step, s->has_fluid ? (double)(s->d.length / s->c->ny) : 0).fraction);
  PetscFunctionReturn(0);
}

/* After the loop: a stop's message, and the last step's rows, which it always has unless the
   run went unstable there (a stopped dry scene keeps only its stop row). */
static PetscErrorCode End(Scene *s, Result *r, Loop *L)
{
  const Case *c = s->c;

  PetscFunctionBeginUser;
  if (L->status == STATUS_STOPPED) PetscCall(PetscSNPrintf(L->message, sizeof(L->message), "%s at step %" PetscInt_FMT "; checkpoint %s", L->stop == 2 ? "run.max_wall_time reached" : "stopped by a signal", L->step, c->checkpoint_file));
  if (L->status == STATUS_UNSTABLE || L->step == 0) PetscFunctionReturn(0);
  if (L->last_row != L->step) PetscCall(SeriesWriteRow(r, s, L->step, MPI_Wtime() - L->start, &L->totals));
  if (L->last_profile != L->step && (s->has_fluid || L->status == STATUS_COMPLETED)) PetscCall(SeriesWriteProfile(r, s, L->step));
  if (L->status == STATUS_COMPLETED && s->has_particles && c->snapshot_interval > 0 && L->last_snapshot != L->step) PetscCall(SeriesWriteSnapshot(r, s, L->step));
  PetscFunctionReturn(0);
}

/* The messages and bytes the stepping sent to other ranks, per step, of the rank that sent the
   most (the scaling report, bench/scaling.py). */
static PetscErrorCode TrafficPerStep(MPI_Comm comm, PetscInt steps, ResultTiming *t)
{
  PetscInt64   v[5] = {LOG_TRAFFIC[TRAFFIC_FLUID].messages, LOG_TRAFFIC[TRAFFIC_FLUID].bytes, LOG_TRAFFIC[TRAFFIC_PARTICLES].messages, LOG_TRAFFIC[TRAFFIC_PARTICLES].bytes, LOG_TRAFFIC[TRAFFIC_REDUCTIONS].messages};
  const double per  = steps > 0 ? 1.0 / steps : 0;

  PetscFunctionBeginUser;
  PetscCallMPI(MPI_Allreduce(MPI_IN_PLACE, v, 5, MPIU_INT64, MPI_MAX, comm));
  t->fluid_messages    = v[0] * per;
  t->fluid_bytes       = v[1] * per;
  t->particle_messages = v[2] * per;
  t->particle_bytes    = v[3] * per;
  t->reductions        = v[4] * per;
  PetscFunctionReturn(0);
}

/* The seconds of each part's events, the rates and the traffic, for the result's /timing. */
static PetscErrorCode Timing(const Scene *s, PetscInt steps, double total, ResultTiming *t)
{
  PetscFunctionBeginUser;
  PetscCall(PetscMemzero(t, sizeof(*t)));
  t->total = total;
  PetscCall(TrafficPerStep(s->comm, steps, t));
  PetscCall(LogEventSeconds(LOG_OUTPUT, &t->output));
  if (s->has_fluid) {
    PetscCall(LogEventSeconds(LOG_COLLIDE_STREAM, &t->collide_stream));
    PetscCall(LogEventSeconds(LOG_HALO, &t->halo));
    PetscCall(LogEventSeconds(LOG_DIAGNOSTICS, &t->diagnostics));
    t->mlups = total > 0 ? (double)s->fl.nx * s->fl.ny * s->fl.nz * steps / total / 1e6 : 0;
  }
  if (s->has_particles) {
    PetscCall(LogEventSeconds(LOG_DEM_FORCE, &t->dem_force));
    PetscCall(LogEventSeconds(LOG_DEM_EXCHANGE, &t->dem_exchange));
    t->packing                   = s->packing.seconds;
    t->particle_steps_per_second = total > 0 ? (double)s->N * steps / total : 0;
  }
  if (s->coupled) {
    PetscCall(LogEventSeconds(LOG_PSM_COVERAGE, &t->psm_coverage));
    PetscCall(LogEventSeconds(LOG_PSM_COLLIDE, &t->psm_collide));
    PetscCall(LogEventSeconds(LOG_PSM_FORCES, &t->psm_forces));
    {
      PetscInt64 n[2] = {s->cp.spheres_mapped, s->cp.spheres_reused};
      PetscCallMPI(MPI_Allreduce(MPI_IN_PLACE, n, 2, MPIU_INT64, MPI_SUM, s->comm));
      t->psm_coverage_reused = n[0] > 0 ? (double)n[1] / n[0] : 0;
    }
  }
  PetscFunctionReturn(0);
}

/* The result's status, message and timing, the last progress line and the end line. */
static PetscErrorCode Finish(Scene *s, Result *r, Loop *L, double total, int *code)
{
  const Case  *c = s->c;
  ResultTiming timing;

  PetscFunctionBeginUser;
  PetscCall(Timing(s, L->step - L->step0, total, &timing));
  if (!L->message[0]) {
    if (s->coupled) PetscCall(PetscSNPrintf(L->message, sizeof(L->message), "completed %" PetscInt_FMT " steps of %" PetscInt_FMT " particles, L/W = %.6g", L->step, s->N, (double)(s->d.length / c->ny)));
    else if (s->has_fluid) PetscCall(PetscSNPrintf(L->message, sizeof(L->message), "completed %" PetscInt_FMT " steps, L/W = %.6g", L->step, (double)(s->d.length / c->ny)));
    else PetscCall(PetscSNPrintf(L->message, sizeof(L->message), "completed %" PetscInt_FMT " steps of %" PetscInt_FMT " particles", L->step, s->N));
  }
  PetscCall(ResultFinish(r, STATUS_NAME[L->status], L->message, &timing));
  PetscCall(EventProgress(s, &L->pace, L->step, total, total, L->step - L->step0));
  PetscCall(EventEnd(s, STATUS_NAME[L->status], L->step, L->message));
  *code = L->status == STATUS_COMPLETED ? EXIT_DONE : L->status == STATUS_UNSTABLE ? EXIT_UNSTABLE : EXIT_STOPPED;
  PetscFunctionReturn(0);
}

PetscErrorCode Run(MPI_Comm comm, const Case *c, volatile sig_atomic_t *stop_signal, int *code)
{
  Scene     s;
  Result    r;
  Loop      L;
  PetscBool ready;
  double    total;

  PetscFunctionBeginUser;
  PetscCall(PetscMemzero(&L, sizeof(L)));
  PetscCall(PetscLogStagePush(LOG_STAGE_SETUP));
  PetscCall(SetUp(comm, c, &s, &r, &L, &ready));
  if (ready) PetscCall(Begin(&s, &r, &L));
  PetscCall(PetscLogStagePop());
  if (!ready) {
    *code = EXIT_REFUSED;
    PetscFunctionReturn(0);
  }

  PetscCall(PetscLogStagePush(LOG_STAGE_STEPPING));
  PetscCall(StartClocks(&s, &L));
  while (!StopRuleReached(&s, L.step)) {
    PetscCall(StopRequest(&s, &L, stop_signal));
    PetscCall(SceneStep(&s));
    L.step++;
    if (s.has_fluid) PetscCall(FluidGuard(&s, &L));
    if (L.status == STATUS_UNSTABLE) break;
    if (Due(c->series_interval, L.step) || L.stop) {
      PetscCall(WriteRow(&s, &r, &L, MPI_Wtime() - L.start));
      if (s.has_particles && ParticleGuard(&s, &L.totals, L.step, L.message, sizeof(L.message))) {
        L.status = STATUS_UNSTABLE;
        break;
      }
    }
    if (Due(c->profile_interval, L.step)) PetscCall(WriteProfile(&s, &r, &L));
    if (Due(c->snapshot_interval, L.step)) PetscCall(WriteSnapshot(&s, &r, &L));
    if (MPI_Wtime() - L.last_progress >= L.progress_interval) PetscCall(WriteProgress(&s, &L));
    if (Due(c->checkpoint_interval, L.step) || L.stop) PetscCall(SceneWriteCheckpoint(&s, L.step, MPI_Wtime() - L.start));
    if (L.stop) {
      L.status = STATUS_STOPPED;
      break;
    }
  }
  PetscCall(End(&s, &r, &L));
  total = MPI_Wtime() - L.run_start;
  PetscCall(PetscLogStagePop());

  PetscCall(Finish(&s, &r, &L, total, code));
  PetscCall(SceneDestroy(&s));
  PetscFunctionReturn(0);
}
