#include <ctype.h>
#include <math.h>
#include <unistd.h>
#include <petscsys.h>
#include "case.h"
#include "stability.h"
#include "../fluid/lattice.h"

/* Reading the case: every key of DESIGN.md 4a is read here as a string and parsed strictly, so
   a refusal can name the key, the value and the limit. YAML nesting becomes underscores in the
   options database (domain.length is -domain_length). */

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

static void OptionName(const char *key, char *opt, size_t len)
{
  size_t k = 0;

  opt[k++] = '-';
  for (const char *s = key; *s && k + 1 < len; s++) opt[k++] = *s == '.' ? '_' : *s;
  opt[k] = 0;
}

static PetscErrorCode GetString(const char *key, char *val, size_t len, PetscBool *set)
{
  char opt[256];

  PetscFunctionBeginUser;
  OptionName(key, opt, sizeof(opt));
  val[0] = 0;
  PetscCall(PetscOptionsGetString(NULL, NULL, opt, val, len, set));
  PetscFunctionReturn(0);
}

static PetscBool ParseReal(const char *s, PetscReal *v)
{
  char  *end;
  double d;

  while (isspace((unsigned char)*s)) s++;
  if (!*s) return PETSC_FALSE;
  d = strtod(s, &end);
  while (isspace((unsigned char)*end)) end++;
  if (*end || !isfinite(d)) return PETSC_FALSE;
  *v = d;
  return PETSC_TRUE;
}

/* A real value; *set tells whether the case gave it. */
static PetscErrorCode GetReal(Case *c, const char *key, PetscReal def, PetscReal *v, PetscBool *set)
{
  char      s[256];
  PetscBool given;

  PetscFunctionBeginUser;
  *v = def;
  PetscCall(GetString(key, s, sizeof(s), &given));
  if (given && !ParseReal(s, v)) {
    CaseError(c, "%s = %s: not a number", key, s);
    *v    = NAN; // reported once: the range checks below pass over NaN
    given = PETSC_FALSE;
  }
  if (set) *set = given;
  PetscFunctionReturn(0);
}

/* A real value the case must give. */
static PetscErrorCode GetRequiredReal(Case *c, const char *key, const char *unit, PetscReal *v)
{
  char      s[256];
  PetscBool set;

  PetscFunctionBeginUser;
  PetscCall(GetString(key, s, sizeof(s), &set));
  if (!set) {
    CaseError(c, "%s: missing; give it in %s", key, unit);
    *v = NAN;
  } else PetscCall(GetReal(c, key, NAN, v, NULL));
  PetscFunctionReturn(0);
}

static PetscErrorCode GetInt(Case *c, const char *key, PetscInt def, PetscInt *v, PetscBool *set)
{
  char      s[256];
  PetscBool given;
  PetscReal r;

  PetscFunctionBeginUser;
  *v = def;
  PetscCall(GetString(key, s, sizeof(s), &given));
  if (given) {
    if (!ParseReal(s, &r) || r != floor(r) || fabs(r) > 1e15) {
      CaseError(c, "%s = %s: not a whole number", key, s);
      given = PETSC_FALSE;
    } else *v = (PetscInt)r;
  }
  if (set) *set = given;
  PetscFunctionReturn(0);
}

/* One of a list of names; returns its index in *v. */
static PetscErrorCode GetChoice(Case *c, const char *key, const char *const names[], PetscInt n, PetscInt def, PetscInt *v)
{
  char      s[256], list[256] = "";
  PetscBool given;

  PetscFunctionBeginUser;
  *v = def;
  PetscCall(GetString(key, s, sizeof(s), &given));
  if (!given) PetscFunctionReturn(0);
  for (PetscInt i = 0; i < n; i++) {
    if (!strcmp(s, names[i])) {
      *v = i;
      PetscFunctionReturn(0);
    }
    PetscCall(PetscStrlcat(list, i ? " | " : "", sizeof(list)));
    PetscCall(PetscStrlcat(list, names[i], sizeof(list)));
  }
  CaseError(c, "%s = %s: not one of %s", key, s, list);
  PetscFunctionReturn(0);
}

static void RequirePositive(Case *c, const char *key, PetscReal v)
{
  if (v <= 0) CaseError(c, "%s = %g: must be positive", key, (double)v);
}

/* A length that must be a whole number of lattice spacings: returns the number of nodes. */
static PetscInt Nodes(Case *c, const char *key, PetscReal length)
{
  const PetscReal n = length / c->dx;

  if (!(length > 0) || !(c->dx > 0)) return 0; // refused elsewhere
  if (fabs(n - round(n)) > 1e-6 * PetscMax(1.0, n) || round(n) < 1) {
    CaseError(c, "%s = %g: not a whole multiple of lattice.dx = %g (%.6g spacings)", key, (double)length, (double)c->dx, (double)n);
    return 0;
  }
  return (PetscInt)round(n);
}

/* Any option whose name starts with prefix (a section the case gives). */
static PetscErrorCode HasSection(const char *prefix, PetscBool *has)
{
  PetscInt n;
  char   **names, **values;
  size_t   len = strlen(prefix);

  PetscFunctionBeginUser;
  *has = PETSC_FALSE;
  PetscCall(PetscOptionsLeftGet(NULL, &n, &names, &values));
  for (PetscInt i = 0; i < n; i++)
    if (!strncmp(names[i], prefix, len)) *has = PETSC_TRUE;
  PetscCall(PetscOptionsLeftRestore(NULL, &n, &names, &values));
  PetscFunctionReturn(0);
}

static void DefaultName(const char *path, char *name, size_t len)
{
  const char *base = strrchr(path, '/');
  size_t      k    = 0;

  base = base ? base + 1 : path;
  for (const char *s = base; *s && *s != '.' && k + 1 < len; s++) name[k++] = *s;
  name[k] = 0;
}

static PetscErrorCode ReadCase(Case *c)
{
  static const char *const walls[]   = {"smooth", "none", "rough"};
  static const char *const initial[] = {"rest", "shear_wave"};
  PetscBool                set, fluid, particles, dem;
  PetscInt                 choice;
  char                     s[PETSC_MAX_PATH_LEN];

  PetscFunctionBeginUser;
  PetscCall(HasSection("fluid_", &fluid));
  PetscCall(HasSection("particles_", &particles));
  PetscCall(HasSection("dem_", &dem));
  c->has_fluid = fluid;

  PetscCall(GetString("name", c->name, sizeof(c->name), &set));
  if (!set || !c->name[0]) DefaultName(c->path, c->name, sizeof(c->name));

  PetscCall(GetRequiredReal(c, "domain.length", "m", &c->length));
  PetscCall(GetRequiredReal(c, "domain.width", "m", &c->width));
  PetscCall(GetRequiredReal(c, "domain.depth", "m", &c->depth));
  PetscCall(GetRequiredReal(c, "lattice.dx", "m", &c->dx));
  PetscCall(GetReal(c, "lattice.tau", 1.0, &c->tau, NULL));

  if (fluid) {
    PetscCall(GetRequiredReal(c, "fluid.density", "kg/m^3", &c->density));
    PetscCall(GetRequiredReal(c, "fluid.viscosity", "m^2/s (kinematic)", &c->viscosity));
    PetscCall(GetReal(c, "fluid.pressure_gradient", 0, &c->pressure_gradient, NULL));
    PetscCall(GetChoice(c, "fluid.initial.type", initial, 2, INITIAL_REST, &choice));
    c->initial = (InitialType)choice;
    if (c->initial == INITIAL_SHEAR_WAVE) {
      PetscCall(GetReal(c, "fluid.initial.amplitude", 0, &c->initial_amplitude, NULL));
      PetscCall(GetInt(c, "fluid.initial.wavenumber", 1, &c->initial_wavenumber, NULL));
    }
  }
  PetscCall(GetChoice(c, "walls.type", walls, 3, WALLS_SMOOTH, &choice));
  c->walls = (WallType)choice;

  PetscCall(GetInt(c, "run.steps", 0, &c->run_steps, NULL));
  PetscCall(GetReal(c, "run.length_over_width", 0, &c->run_length_over_width, NULL));
  PetscCall(GetReal(c, "run.time", 0, &c->run_time, NULL));
  PetscCall(GetReal(c, "run.max_wall_time", 0, &c->run_max_wall_time, NULL));

  PetscCall(GetString("output.file", c->output_file, sizeof(c->output_file), &set));
  if (!set || !c->output_file[0]) PetscCall(PetscStrncpy(c->output_file, "result.h5", sizeof(c->output_file)));
  PetscCall(GetString("output", s, sizeof(s), &set)); // -output FILE on the command line
  if (set && s[0]) PetscCall(PetscStrncpy(c->output_file, s, sizeof(c->output_file)));
  PetscCall(GetInt(c, "output.series_interval", 100, &c->series_interval, NULL));
  PetscCall(GetInt(c, "output.profile_interval", 1000, &c->profile_interval, NULL));
  PetscCall(GetInt(c, "output.profile_bins", 0, &c->profile_bins, NULL));
  PetscCall(GetInt(c, "output.snapshot_interval", 0, &c->snapshot_interval, NULL));
  PetscCall(GetInt(c, "output.checkpoint_interval", 0, &c->checkpoint_interval, NULL));
  PetscCall(GetString("output.checkpoint_file", c->checkpoint_file, sizeof(c->checkpoint_file), &set));
  if (!set || !c->checkpoint_file[0]) PetscCall(PetscSNPrintf(c->checkpoint_file, sizeof(c->checkpoint_file), "%s.checkpoint.h5", c->output_file));

  PetscCall(GetReal(c, "stability.max_mach", 0.3, &c->max_mach, NULL));
  PetscCall(GetReal(c, "stability.max_dem_dt_ratio", 0.5, &c->max_dem_dt_ratio, NULL));

  PetscCall(PetscOptionsHasName(NULL, NULL, "-check", &c->check));
  PetscCall(PetscOptionsHasName(NULL, NULL, "-progress_interval", &set)); // read by the step loop
  PetscCall(PetscOptionsGetString(NULL, NULL, "-restart", c->restart, sizeof(c->restart), &set));
  if (set && !c->restart[0]) CaseError(c, "-restart: give the checkpoint file to continue from");

  /* Sections this version cannot run yet are refused by name, before anything is built. */
  if (particles && fluid) CaseError(c, "particles: a case with both fluid and particles needs the PSM coupling, which is not available in this version");
  else if (particles) CaseError(c, "particles: dry DEM scenes (particles without fluid) are not available in this version");
  else if (!fluid) CaseError(c, "fluid: missing; a case needs a fluid block (density, viscosity)");
  if (dem && !particles) CaseError(c, "dem: this scene has no particles, so it does not use the dem block");
  PetscFunctionReturn(0);
}

static PetscErrorCode ReportLeftovers(Case *c)
{
  PetscInt n;
  char   **names, **values;

  PetscFunctionBeginUser;
  PetscCall(PetscOptionsLeftGet(NULL, &n, &names, &values));
  for (PetscInt i = 0; i < n; i++) {
    if (!strncmp(names[i], "particles_", 10) || !strncmp(names[i], "dem_", 4)) continue; // refused as a section
    CaseError(c, "%s = %s: unknown key, or a key this scene does not use", names[i], values[i] ? values[i] : "");
  }
  PetscCall(PetscOptionsLeftRestore(NULL, &n, &names, &values));
  PetscFunctionReturn(0);
}

/* SI to lattice units (2.4), in one place. */
static void DeriveLattice(Case *c)
{
  c->nx = Nodes(c, "domain.length", c->length);
  c->ny = Nodes(c, "domain.width", c->width);
  c->nz = Nodes(c, "domain.depth", c->depth);
  c->nu = LATTICE_CS2 * (c->tau - 0.5);
  if (c->viscosity > 0 && c->dx > 0) c->dt = c->nu * c->dx * c->dx / c->viscosity;
  if (c->density > 0 && c->dx > 0) c->force = c->pressure_gradient / c->density * c->dt * c->dt / c->dx;
  if (c->profile_bins == 0) c->profile_bins = PetscMin(50, PetscMax(c->ny, 1));
}

static void ValidateRanges(Case *c)
{
  RequirePositive(c, "domain.length", c->length);
  RequirePositive(c, "domain.width", c->width);
  RequirePositive(c, "domain.depth", c->depth);
  RequirePositive(c, "lattice.dx", c->dx);
  if (c->has_fluid) {
    RequirePositive(c, "fluid.density", c->density);
    RequirePositive(c, "fluid.viscosity", c->viscosity);
  }
  if (c->initial == INITIAL_SHEAR_WAVE) {
    if (c->walls != WALLS_NONE) CaseError(c, "fluid.initial.type = shear_wave: needs walls.type = none (a periodic box)");
    if (c->initial_wavenumber < 1) CaseError(c, "fluid.initial.wavenumber = %" PetscInt_FMT ": must be at least 1", c->initial_wavenumber);
  }
  if (c->walls == WALLS_ROUGH) CaseError(c, "walls.type = rough: rough walls are made of wall spheres, which need particles (not available in this version)");
  if (c->run_steps < 0) CaseError(c, "run.steps = %" PetscInt_FMT ": must be positive", c->run_steps);
  if (c->run_length_over_width < 0) CaseError(c, "run.length_over_width = %g: must be positive", (double)c->run_length_over_width);
  if (c->run_time < 0) CaseError(c, "run.time = %g: must be positive", (double)c->run_time);
  if (c->run_max_wall_time < 0) CaseError(c, "run.max_wall_time = %g: must be positive", (double)c->run_max_wall_time);
  if (c->run_steps == 0 && c->run_length_over_width == 0 && c->run_time == 0) CaseError(c, "run: no stop rule; give run.steps, run.length_over_width or run.time");
  if (c->series_interval < 1) CaseError(c, "output.series_interval = %" PetscInt_FMT ": must be at least 1", c->series_interval);
  if (c->profile_interval < 1) CaseError(c, "output.profile_interval = %" PetscInt_FMT ": must be at least 1", c->profile_interval);
  if (c->ny > 0 && (c->profile_bins < 1 || c->profile_bins > c->ny)) CaseError(c, "output.profile_bins = %" PetscInt_FMT ": must be between 1 and the %" PetscInt_FMT " nodes across the channel", c->profile_bins, c->ny);
  if (c->snapshot_interval < 0) CaseError(c, "output.snapshot_interval = %" PetscInt_FMT ": must be 0 or positive", c->snapshot_interval);
  else if (c->snapshot_interval > 0) CaseError(c, "output.snapshot_interval = %" PetscInt_FMT ": snapshots are not available in this version (use 0)", c->snapshot_interval);
  if (c->checkpoint_interval < 0) CaseError(c, "output.checkpoint_interval = %" PetscInt_FMT ": must be 0 or positive", c->checkpoint_interval);
  if (c->tau <= 0.5) CaseError(c, "lattice.tau = %g: must exceed 0.5", (double)c->tau);
  RequirePositive(c, "stability.max_mach", c->max_mach);
  RequirePositive(c, "stability.max_dem_dt_ratio", c->max_dem_dt_ratio);
}

PetscBool CaseHasForce(const Case *c) { return c->pressure_gradient != 0 ? PETSC_TRUE : PETSC_FALSE; }

PetscBool CaseHasWalls(const Case *c) { return c->walls != WALLS_NONE ? PETSC_TRUE : PETSC_FALSE; }

PetscErrorCode CaseModules(const Case *c, const char *modules[], PetscInt *n)
{
  PetscFunctionBeginUser;
  *n             = 0;
  modules[(*n)++] = "fluid";
  if (CaseHasForce(c)) modules[(*n)++] = "forcing";
  modules[(*n)++] = CaseHasWalls(c) ? "smooth_walls" : "periodic_y";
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
  DeriveLattice(c);
  ValidateRanges(c);
  if (c->errors.n || c->nx * c->ny * c->nz == 0 || !isfinite(c->dt) || !isfinite(c->force)) PetscFunctionReturn(0); // the criteria below need a sane lattice
  PetscCall(StabilityCheck(c, size));
  PetscFunctionReturn(0);
}

/* JSON output of -check (DESIGN.md 4b) */

static void JSONString(FILE *fp, const char *s)
{
  fputc('"', fp);
  for (; *s; s++) {
    if (*s == '"' || *s == '\\') fprintf(fp, "\\%c", *s);
    else if ((unsigned char)*s < 0x20) fprintf(fp, "\\u%04x", *s);
    else fputc(*s, fp);
  }
  fputc('"', fp);
}

static void JSONMessages(FILE *fp, const CaseMessages *m)
{
  fputc('[', fp);
  for (PetscInt i = 0; i < m->n; i++) {
    if (i) fputs(", ", fp);
    JSONString(fp, m->text[i]);
  }
  fputc(']', fp);
}

PetscErrorCode CaseCheckReport(MPI_Comm comm, const Case *c)
{
  PetscMPIInt rank;
  const char *modules[8];
  PetscInt    nmod;
  FILE       *fp = stdout;

  PetscFunctionBeginUser;
  PetscCallMPI(MPI_Comm_rank(comm, &rank));
  if (rank) PetscFunctionReturn(0);
  PetscCall(CaseModules(c, modules, &nmod));
  fprintf(fp, "{\"ok\": %s, \"errors\": ", c->errors.n ? "false" : "true");
  JSONMessages(fp, &c->errors);
  fputs(", \"warnings\": ", fp);
  JSONMessages(fp, &c->warnings);
  fputs(", \"name\": ", fp);
  JSONString(fp, c->name);
  fputs(", \"modules\": [", fp);
  for (PetscInt i = 0; i < nmod; i++) {
    fprintf(fp, "%s", i ? ", " : "");
    JSONString(fp, modules[i]);
  }
  fprintf(fp, "], \"lattice\": {\"nx\": %" PetscInt_FMT ", \"ny\": %" PetscInt_FMT ", \"nz\": %" PetscInt_FMT ", \"nodes\": %.0f, \"dx\": %.17g, \"dt\": %.17g, \"tau\": %.17g, \"viscosity\": %.17g, \"force\": %.17g}", c->nx, c->ny, c->nz, (double)c->nx * c->ny * c->nz, (double)c->dx, (double)c->dt, (double)c->tau, (double)c->nu, (double)c->force);
  fprintf(fp, ", \"mach\": %.17g, \"dem_dt_ratio\": null, \"dem_substeps\": null", (double)c->mach);
  if (c->steps >= 0) fprintf(fp, ", \"steps\": %" PetscInt_FMT, c->steps);
  else fputs(", \"steps\": null", fp);
  fprintf(fp, ", \"ranks\": [%" PetscInt_FMT ", %" PetscInt_FMT ", %" PetscInt_FMT "], \"memory_bytes\": %.0f", c->split[0], c->split[1], c->split[2], (double)c->memory_bytes);
  fputs(", \"output\": ", fp);
  JSONString(fp, c->output_file);
  fputs("}\n", fp);
  fflush(fp);
  PetscFunctionReturn(0);
}

/* The case as it was resolved (every key with its value), for the result file's root. */
PetscErrorCode CaseResolvedYAML(const Case *c, char **text)
{
  static const char *walls[]   = {"smooth", "none", "rough"};
  static const char *initial[] = {"rest", "shear_wave"};
  size_t             len = 8192;
  char              *s;
  int                k;

  PetscFunctionBeginUser;
  PetscCall(PetscMalloc1(len, &s));
  k = snprintf(s, len,
               "name: \"%s\"\ndomain:\n  length: %.17g\n  width: %.17g\n  depth: %.17g\nlattice:\n  dx: %.17g\n  tau: %.17g\n"
               "fluid:\n  density: %.17g\n  viscosity: %.17g\n  pressure_gradient: %.17g\n",
               c->name, (double)c->length, (double)c->width, (double)c->depth, (double)c->dx, (double)c->tau, (double)c->density, (double)c->viscosity, (double)c->pressure_gradient);
  if (c->initial != INITIAL_REST) k += snprintf(s + k, len - k, "  initial:\n    type: %s\n    amplitude: %.17g\n    wavenumber: %" PetscInt_FMT "\n", initial[c->initial], (double)c->initial_amplitude, c->initial_wavenumber);
  k += snprintf(s + k, len - k, "walls:\n  type: %s\nrun:\n", walls[c->walls]);
  if (c->run_steps) k += snprintf(s + k, len - k, "  steps: %" PetscInt_FMT "\n", c->run_steps);
  if (c->run_length_over_width > 0) k += snprintf(s + k, len - k, "  length_over_width: %.17g\n", (double)c->run_length_over_width);
  if (c->run_time > 0) k += snprintf(s + k, len - k, "  time: %.17g\n", (double)c->run_time);
  if (c->run_max_wall_time > 0) k += snprintf(s + k, len - k, "  max_wall_time: %.17g\n", (double)c->run_max_wall_time);
  snprintf(s + k, len - k,
           "output:\n  file: \"%s\"\n  series_interval: %" PetscInt_FMT "\n  profile_interval: %" PetscInt_FMT "\n  profile_bins: %" PetscInt_FMT "\n  snapshot_interval: %" PetscInt_FMT "\n  checkpoint_interval: %" PetscInt_FMT "\n"
           "stability:\n  max_mach: %.17g\n  max_dem_dt_ratio: %.17g\n",
           c->output_file, c->series_interval, c->profile_interval, c->profile_bins, c->snapshot_interval, c->checkpoint_interval, (double)c->max_mach, (double)c->max_dem_dt_ratio);
  *text = s;
  PetscFunctionReturn(0);
}
