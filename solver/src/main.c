static const char help[] = "lbdem: particle-resolved suspension flow (D3Q27 lattice Boltzmann on a PETSc DMDA).\n"
                           "Usage: lbdem CASE.yaml [-check] [-output FILE] [-KEY VALUE ...]\n";

#include <signal.h>
#include <math.h>
#include "case/case.h"
#include "fluid/fluid.h"
#include "fluid/lattice.h"
#include "results/diagnostics.h"
#include "results/output.h"
#include "results/checkpoint.h"
#include "particles/scene.h"
#include "log.h"

/* Exit codes (DESIGN.md 6) */
enum {
  EXIT_DONE     = 0,
  EXIT_OTHER    = 1,
  EXIT_REFUSED  = 2,
  EXIT_UNSTABLE = 3,
  EXIT_STOPPED  = 4
};

#define PROGRESS_SECONDS 1.0 // default pace of the progress lines (-progress_interval)

static volatile sig_atomic_t stop_signal = 0;

static void OnStopSignal(int sig) { stop_signal = sig; }

static PetscErrorCode InstallSignalHandlers(void)
{
  struct sigaction sa;

  PetscFunctionBeginUser;
  PetscCall(PetscMemzero(&sa, sizeof(sa)));
  sa.sa_handler = OnStopSignal;
  sigemptyset(&sa.sa_mask);
  PetscCheck(!sigaction(SIGTERM, &sa, NULL) && !sigaction(SIGINT, &sa, NULL), PETSC_COMM_SELF, PETSC_ERR_SYS, "cannot install signal handlers");
  PetscFunctionReturn(0);
}

static PetscBool StopRuleReached(const Case *c, PetscInt step, const Diagnostics *d)
{
  if (c->run_steps > 0 && step >= c->run_steps) return PETSC_TRUE;
  if (c->run_time > 0 && step >= (PetscInt)ceil(c->run_time / c->dt - 1e-9)) return PETSC_TRUE;
  if (c->run_length_over_width > 0 && d->length / c->ny >= c->run_length_over_width) return PETSC_TRUE;
  return PETSC_FALSE;
}

static PetscErrorCode Refuse(MPI_Comm comm, const Case *c)
{
  PetscMPIInt rank;

  PetscFunctionBeginUser;
  PetscCallMPI(MPI_Comm_rank(comm, &rank));
  for (PetscInt i = 0; i < c->errors.n && !rank; i++) fprintf(stderr, "lbdem: error: %s\n", c->errors.text[i]);
  fflush(stderr);
  PetscFunctionReturn(0);
}

/* The step loop: stream and collide, guards, series rows, profiles, progress, stop rules. */
/* A snapshot of the fluid fields (SI) into the result file, gathered on rank 0. */
static PetscErrorCode SnapshotFields(const Case *c, const Fluid *fl, Result *result, PetscInt step)
{
  PetscReal  *u, *rho;
  const size_t n = (size_t)fl->nx * fl->ny * fl->nz;

  PetscFunctionBeginUser;
  PetscCall(PetscLogEventBegin(LOG_OUTPUT, 0, 0, 0, 0));
  PetscCall(FluidGatherFields(fl, &u, &rho));
  if (u) {
    for (size_t k = 0; k < 3 * n; k++) u[k] *= c->dx / c->dt;
    for (size_t k = 0; k < n; k++) rho[k] *= c->density;
  }
  PetscCall(ResultAppendFields(result, step, u, rho));
  if (u) PetscCall(PetscFree2(u, rho));
  PetscCall(PetscLogEventEnd(LOG_OUTPUT, 0, 0, 0, 0));
  PetscFunctionReturn(0);
}

/* The state a checkpoint holds, from the run as it stands. */
static PetscErrorCode Snapshot(const Fluid *fl, const Diagnostics *d, PetscInt step, double wall, CheckpointState *s)
{
  PetscFunctionBeginUser;
  s->step      = step;
  s->length    = d->length;
  s->wall_time = wall;
  s->mass0     = d->mass0;
  for (int e = 0; e < 3; e++) {
    s->momentum0[e]    = d->momentum0[e];
    s->wall_impulse[e] = fl->wall_impulse[e];
  }
  PetscCall(ExactAllreduce(fl->comm, s->wall_impulse, 3));
  PetscFunctionReturn(0);
}

static PetscErrorCode Run(MPI_Comm comm, const Case *c, const CheckpointState *restart, int *code)
{
  PetscMPIInt  rank, size;
  Fluid        fl;
  Diagnostics  d;
  Result       result;
  ResultTiming timing = {0};
  SeriesRow    row;
  PetscReal   *velocity;
  PetscBool    created;
  PetscInt     step = 0, last_series = -1, last_profile = -1;
  double       start, last_progress, wall0 = 0, run_start;
  PetscInt     step0 = 0;
  PetscReal    progress_interval = PROGRESS_SECONDS;
  const char  *status = "completed", *modules[8];
  char         message[512] = "", list[256] = "";
  PetscInt     nmod;

  PetscFunctionBeginUser;
  PetscCallMPI(MPI_Comm_rank(comm, &rank));
  PetscCallMPI(MPI_Comm_size(comm, &size));
  PetscCall(PetscOptionsGetReal(NULL, NULL, "-progress_interval", &progress_interval, NULL));
  PetscCall(PetscLogStagePush(LOG_STAGE_SETUP));
  PetscCall(ResultCreate(comm, c, restart ? restart->step : -1, &result, &created));
  if (!created) {
    if (!rank) fprintf(stderr, "lbdem: error: output.file = %s: %s\n", c->output_file, restart ? "the result file to continue cannot be read, or its copy cannot be written" : "cannot be created");
    *code = EXIT_REFUSED;
    PetscCall(PetscLogStagePop());
    PetscFunctionReturn(0);
  }
  PetscCall(FluidCreate(comm, c, &fl));
  PetscCall(DMViewFromOptions(fl.da, NULL, "-dm_view"));
  PetscCall(DiagnosticsCreate(c, &fl, &d));
  if (restart) { // continue where the checkpoint left off (rank 0 carries the wall impulse so far)
    PetscCall(CheckpointLoadFluid(c->restart, &fl));
    step = last_series = last_profile = restart->step;
    d.length = restart->length;
    d.mass0  = restart->mass0;
    for (int e = 0; e < 3; e++) {
      d.momentum0[e]       = restart->momentum0[e];
      fl.wall_impulse[e] = rank ? 0 : restart->wall_impulse[e];
    }
    wall0 = restart->wall_time;
    step0 = restart->step;
  }
  PetscCall(PetscMalloc1(c->profile_bins, &velocity));
  PetscCall(CaseModules(c, modules, &nmod));
  for (PetscInt i = 0; i < nmod; i++) {
    PetscCall(PetscStrlcat(list, i ? ", \"" : "\"", sizeof(list)));
    PetscCall(PetscStrlcat(list, modules[i], sizeof(list)));
    PetscCall(PetscStrlcat(list, "\"", sizeof(list)));
  }
  LogPrintEvent(rank, "{\"event\": \"start\", \"name\": \"%s\", \"steps\": %" PetscInt_FMT ", \"ranks\": %d, \"modules\": [%s], \"nodes\": [%" PetscInt_FMT ", %" PetscInt_FMT ", %" PetscInt_FMT "]}", c->name, c->steps, size, list, c->nx, c->ny, c->nz);
  PetscCall(PetscLogStagePop());

  if (c->snapshot_interval > 0 && !restart) PetscCall(SnapshotFields(c, &fl, &result, 0));
  PetscCall(PetscLogStagePush(LOG_STAGE_STEPPING));
  run_start = MPI_Wtime();
  start = last_progress = run_start - wall0; // the wall_time column runs on across restarts
  while (!StopRuleReached(c, step, &d)) {
    const double elapsed = MPI_Wtime() - run_start; // run.max_wall_time is per run
    PetscInt     stop    = stop_signal ? 1 : (c->run_max_wall_time > 0 && elapsed > c->run_max_wall_time ? 2 : 0);

    PetscCall(FluidStep(&fl));
    step++;
    PetscCall(DiagnosticsAfterStep(&d, stop));
    if (d.nonfinite || d.umax2 > LATTICE_CS2) {
      PetscInt node[3];
      PetscCall(DiagnosticsLocateFault(&d, node));
      status = "unstable";
      PetscCall(PetscSNPrintf(message, sizeof(message), "%s at step %" PetscInt_FMT " (t = %g s), node (%" PetscInt_FMT ", %" PetscInt_FMT ", %" PetscInt_FMT ")", d.nonfinite ? "NaN or Inf in the fluid" : "Mach number above 1", step, step * (double)c->dt, node[0], node[1], node[2]));
      break;
    }
    if (step % c->series_interval == 0) {
      PetscCall(DiagnosticsSeries(&d, step, MPI_Wtime() - start, &row));
      PetscCall(ResultAppendSeries(&result, &row));
      last_series = step;
    }
    if (step % c->profile_interval == 0) {
      PetscCall(DiagnosticsProfile(&d, velocity));
      PetscCall(ResultAppendProfile(&result, step, velocity));
      last_profile = step;
    }
    if (c->snapshot_interval > 0 && step % c->snapshot_interval == 0) PetscCall(SnapshotFields(c, &fl, &result, step));
    if (MPI_Wtime() - last_progress >= progress_interval) {
      last_progress = MPI_Wtime();
      LogPrintEvent(rank, "{\"event\": \"progress\", \"step\": %" PetscInt_FMT ", \"steps\": %" PetscInt_FMT ", \"L_over_W\": %.9g, \"time\": %.9g, \"wall\": %.3f, \"mlups\": %.4g}", step, c->steps, (double)(d.length / c->ny), step * (double)c->dt, last_progress - start,
                 (double)fl.nx * fl.ny * fl.nz * (step - step0) / (last_progress - run_start) / 1e6);
    }
    if (c->checkpoint_interval > 0 && step % c->checkpoint_interval == 0 && !d.stop) {
      CheckpointState s;
      PetscCall(Snapshot(&fl, &d, step, MPI_Wtime() - start, &s));
      PetscCall(CheckpointWrite(c, &fl, &s));
    }
    if (d.stop) {
      CheckpointState s;
      PetscCall(Snapshot(&fl, &d, step, MPI_Wtime() - start, &s));
      PetscCall(CheckpointWrite(c, &fl, &s));
      status = "stopped";
      PetscCall(PetscSNPrintf(message, sizeof(message), "%s at step %" PetscInt_FMT "; checkpoint %s", d.stop == 2 ? "run.max_wall_time reached" : "stopped by a signal", step, c->checkpoint_file));
      break;
    }
  }
  /* The last step always has its row, unless the run went unstable there. */
  if (strcmp(status, "unstable") && step > 0 && last_series != step) {
    PetscCall(DiagnosticsSeries(&d, step, MPI_Wtime() - start, &row));
    PetscCall(ResultAppendSeries(&result, &row));
  }
  if (strcmp(status, "unstable") && step > 0 && last_profile != step) {
    PetscCall(DiagnosticsProfile(&d, velocity));
    PetscCall(ResultAppendProfile(&result, step, velocity));
  }
  timing.total = MPI_Wtime() - run_start;
  PetscCall(PetscLogStagePop());

  PetscCall(LogEventSeconds(LOG_COLLIDE_STREAM, &timing.collide_stream));
  PetscCall(LogEventSeconds(LOG_HALO, &timing.halo));
  PetscCall(LogEventSeconds(LOG_DIAGNOSTICS, &timing.diagnostics));
  PetscCall(LogEventSeconds(LOG_OUTPUT, &timing.output));
  timing.mlups = timing.total > 0 ? (double)fl.nx * fl.ny * fl.nz * (step - step0) / timing.total / 1e6 : 0;
  if (!message[0]) PetscCall(PetscSNPrintf(message, sizeof(message), "completed %" PetscInt_FMT " steps, L/W = %.6g", step, (double)(d.length / c->ny)));
  PetscCall(ResultFinish(&result, status, message, &timing));
  LogPrintEvent(rank, "{\"event\": \"progress\", \"step\": %" PetscInt_FMT ", \"steps\": %" PetscInt_FMT ", \"L_over_W\": %.9g, \"time\": %.9g, \"wall\": %.3f, \"mlups\": %.4g}", step, c->steps, (double)(d.length / c->ny), step * (double)c->dt, (double)timing.total, (double)timing.mlups);
  LogPrintEvent(rank, "{\"event\": \"end\", \"status\": \"%s\", \"step\": %" PetscInt_FMT ", \"message\": \"%s\"}", status, step, message);
  *code = !strcmp(status, "completed") ? EXIT_DONE : !strcmp(status, "unstable") ? EXIT_UNSTABLE : EXIT_STOPPED;

  PetscCall(PetscFree(velocity));
  PetscCall(DiagnosticsDestroy(&d));
  PetscCall(FluidDestroy(&fl));
  PetscFunctionReturn(0);
}

static PetscErrorCode Main(int argc, char **argv, int *code)
{
  MPI_Comm comm = PETSC_COMM_WORLD;
  Case    *c;

  PetscFunctionBeginUser;
  PetscCall(LogRegister());
  PetscCall(InstallSignalHandlers());
  PetscCall(PetscNew(&c));
  PetscCall(CaseLoad(comm, argc, argv, c));
  if (c->check) {
    PetscCall(CaseCheckReport(comm, c));
    *code = c->errors.n ? EXIT_REFUSED : EXIT_DONE;
  } else if (c->errors.n) {
    PetscCall(Refuse(comm, c));
    *code = EXIT_REFUSED;
  } else if (c->has_particles && !c->has_fluid) PetscCall(RunDEM(comm, c, &stop_signal, code)); // a dry DEM scene
  else if (c->restart[0]) {
    CheckpointState state;
    char            why[512];
    PetscCall(CheckpointReadState(comm, c, c->restart, &state, why, sizeof(why)));
    if (why[0]) {
      PetscCall(PetscSNPrintf(c->errors.text[0], CASE_MESSAGE_LEN, "-restart %s: %s", c->restart, why));
      c->errors.n = 1;
      PetscCall(Refuse(comm, c));
      *code = EXIT_REFUSED;
    } else PetscCall(Run(comm, c, &state, code));
  } else PetscCall(Run(comm, c, NULL, code));
  PetscCall(CaseDestroyParticles(c));
  PetscCall(PetscFree(c));
  PetscFunctionReturn(0);
}

int main(int argc, char **argv)
{
  int            code = EXIT_OTHER;
  PetscErrorCode ierr;

  PetscCall(PetscInitialize(&argc, &argv, NULL, help));
  ierr = Main(argc, argv, &code);
  if (ierr) code = EXIT_OTHER;
  ierr = PetscFinalize();
  return ierr ? EXIT_OTHER : code;
}
