#include <unistd.h>
#include "case.h"
#include "read.h"
#include "derive.h"
#include "stability.h"
#include "limits.h"

/* Loading the case (DESIGN.md 4a): the YAML and the command line into the options database,
   the key table read from it (options.c, read.c), the command-line flags, the derived values
   (derive.c) and the criteria (stability.c, limits.c). */

static void AddMessage(CaseMessages *m, const char *fmt, va_list ap)
{
  if (m->n >= CASE_MAX_MESSAGES) return;
  vsnprintf(m->text[m->n], CASE_MESSAGE_LEN, fmt, ap);
  m->n++;
}

void CaseError(Case *c, const char *fmt, ...)
{
  va_list ap;

  va_start(ap, fmt);
  AddMessage(&c->errors, fmt, ap);
  va_end(ap);
}

void CaseWarning(Case *c, const char *fmt, ...)
{
  va_list ap;

  va_start(ap, fmt);
  AddMessage(&c->warnings, fmt, ap);
  va_end(ap);
}

static void DefaultName(const char *path, char *name, size_t len)
{
  const char *base = strrchr(path, '/');
  size_t      k    = 0;

  base = base ? base + 1 : path;
  for (const char *s = base; *s && *s != '.' && k + 1 < len; s++) name[k++] = *s;
  name[k] = 0;
}

/* -check, -check_ranks, -process_grid, -restart, -fork: flags of the command line only. */
static PetscErrorCode ReadCommandLine(Case *c)
{
  static const CaseKey ranks = {"check_ranks", KEY_INT, "1", KEY_OPTIONAL, 0, .scene = IN_ANY, .offset = -1, .help = "-check: the ranks to check for"};
  PetscBool            set;
  char                 s[PETSC_MAX_PATH_LEN];

  PetscFunctionBeginUser;
  PetscCall(PetscOptionsHasName(NULL, NULL, "-check", &c->check));
  /* -check -check_ranks N: the checks and the process grid for N ranks, from one process */
  PetscCall(KeyReadInt(c, &ranks, &c->check_ranks, &set));
  if (set && c->check_ranks < 1) CaseError(c, "-check_ranks = %" PetscInt_FMT ": the ranks to check for must be at least 1", c->check_ranks);
  if (set && !c->check) CaseError(c, "-check_ranks = %" PetscInt_FMT ": goes with -check (a run takes the ranks it is started on)", c->check_ranks);
  /* -process_grid px,py,pz: this grid instead of the one of least cost (decomposition.h) */
  PetscCall(OptionString("process_grid", s, sizeof(s), &set));
  if (set) {
    int  g[3], used = 0;
    char end;
    if (sscanf(s, "%d,%d,%d%n%c", &g[0], &g[1], &g[2], &used, &end) != 3 || (size_t)used != strlen(s) || g[0] < 1 || g[1] < 1 || g[2] < 1) CaseError(c, "-process_grid = %s: give three whole numbers of ranks at least 1, along x, y and z: px,py,pz", s);
    else
      for (int e = 0; e < 3; e++) c->grid[e] = g[e];
  }
  PetscCall(PetscOptionsHasName(NULL, NULL, "-progress_interval", &set)); // read by the step loop
  PetscCall(PetscOptionsGetString(NULL, NULL, "-restart", c->restart, sizeof(c->restart), &set));
  if (set && !c->restart[0]) CaseError(c, "-restart: give the checkpoint file to continue from");
  PetscCall(PetscOptionsHasName(NULL, NULL, "-fork", &c->fork));
  if (c->fork && !c->restart[0]) CaseError(c, "-fork: a fork starts from a checkpoint; give -restart CHECKPOINT too");
  PetscFunctionReturn(0);
}

/* Keys a scene refuses with a reason of its own, rather than as unused. */
static PetscErrorCode RefuseOutOfScene(Case *c)
{
  char      s[256];
  PetscBool set;

  PetscFunctionBeginUser;
  if (c->has_particles && c->has_fluid) {
    PetscCall(OptionString("dem.dt", s, sizeof(s), &set));
    if (set) CaseError(c, "dem.dt = %s: with fluid the step follows from (2.4), dt = c_s^2 (tau - 1/2) dx^2 / nu; leave dem.dt out (dem.substeps divides it)", s);
  }
  if (c->has_particles && !c->has_fluid) {
    PetscCall(OptionString("particles.hydrodynamic_torque", s, sizeof(s), &set));
    if (set) CaseError(c, "particles.hydrodynamic_torque = %s: a dry scene has no fluid, so no hydrodynamic torque", s);
  }
  PetscFunctionReturn(0);
}

static PetscErrorCode ReadCase(Case *c)
{
  PetscBool set, dem;
  char      s[PETSC_MAX_PATH_LEN];

  PetscFunctionBeginUser;
  PetscCall(OptionHasSection("fluid_", &c->has_fluid));
  PetscCall(OptionHasSection("particles_", &c->has_particles));
  PetscCall(OptionHasSection("dem_", &dem));
#if defined(LBDEM_FLUID_ONLY) // solver/Makefile: build/fluid-only, bench/fluid.py's clear-fluid baseline
  if (c->has_fluid && c->has_particles) CaseError(c, "fluid and particles: this build of lbdem (LBDEM_FLUID_ONLY, the benchmark's clear-fluid baseline) has no coupling; run solver/build/lbdem");
#endif
  PetscCall(RefuseOutOfScene(c));
  PetscCall(CaseReadKeys(c));
  if (!c->name[0]) DefaultName(c->path, c->name, sizeof(c->name));
  PetscCall(OptionString("output", s, sizeof(s), &set)); // -output FILE on the command line
  if (set && s[0]) PetscCall(PetscStrncpy(c->output_file, s, sizeof(c->output_file)));
  if (!c->checkpoint_file[0]) PetscCall(PetscSNPrintf(c->checkpoint_file, sizeof(c->checkpoint_file), "%s.checkpoint.h5", c->output_file));
  PetscCall(ReadCommandLine(c));
  if (!c->has_fluid && !c->has_particles) CaseError(c, "fluid: missing; a case needs a fluid block (density, viscosity), or particles for a dry DEM scene");
  if (dem && !c->has_particles) CaseError(c, "dem: this scene has no particles, so it does not use the dem block");
  PetscFunctionReturn(0);
}

static PetscErrorCode ReportLeftovers(Case *c)
{
  PetscInt n;
  char   **names, **values;

  PetscFunctionBeginUser;
  PetscCall(PetscOptionsLeftGet(NULL, &n, &names, &values));
  for (PetscInt i = 0; i < n; i++) {
    if (!c->has_particles && (!strncmp(names[i], "particles_", 10) || !strncmp(names[i], "dem_", 4))) continue; // refused as a section
    CaseError(c, "%s = %s: unknown key, or a key this scene does not use", names[i], values[i] ? values[i] : "");
  }
  PetscCall(PetscOptionsLeftRestore(NULL, &n, &names, &values));
  PetscFunctionReturn(0);
}

PetscErrorCode CaseLoad(MPI_Comm comm, int argc, char **argv, Case *c)
{
  PetscErrorCode ierr;
  PetscMPIInt    size;

  PetscFunctionBeginUser;
  PetscCall(PetscMemzero(c, sizeof(*c)));
  PetscCallMPI(MPI_Comm_size(comm, &size));
  if (argc < 2 || argv[1][0] == '-') {
    CaseError(c, "usage: lbdem CASE.yaml [-check] [-output FILE] [-KEY VALUE ...]");
    PetscFunctionReturn(0);
  }
  PetscCall(PetscStrncpy(c->path, argv[1], sizeof(c->path)));
  if (access(c->path, R_OK)) {
    CaseError(c, "case file %s: cannot be read", c->path);
    PetscFunctionReturn(0);
  }
  /* The YAML goes in first; the command line is inserted again after it, so it wins. */
  PetscCall(PetscPushErrorHandler(PetscReturnErrorHandler, NULL));
  ierr = PetscOptionsInsertFileYAML(comm, NULL, c->path, PETSC_TRUE);
  PetscCall(PetscPopErrorHandler());
  if (ierr) {
    CaseError(c, "case file %s: not valid YAML, or not a mapping of keys", c->path);
    PetscFunctionReturn(0);
  }
  PetscCall(PetscOptionsInsert(NULL, &argc, &argv, NULL));

  PetscCall(ReadCase(c));
  PetscCall(ReportLeftovers(c));
  CaseDeriveLattice(c);
  CaseDeriveChecks(c);
  if (c->errors.n) PetscFunctionReturn(0);
  LimitsCheckLattice(c);
  if (c->errors.n) PetscFunctionReturn(0); // the criteria below need a sane lattice
  PetscCall(StabilityCheck(c, c->check_ranks > 0 ? (PetscMPIInt)PetscMin(c->check_ranks, PETSC_MPI_INT_MAX) : size));
  LimitsCheckReport(c);
  PetscFunctionReturn(0);
}
