#include <math.h>
#include "keys.h"
#include "read.h"
#include "../emit.h"

/* Every key of a case file (DESIGN.md 4a), once. Rows of a section are contiguous and a key's
   parents come before it, so the resolved case is written in this order (report.c); a row
   whose scene depends on another key comes after that key (read.c reads in this order). */

#define AT(f)   .offset = offsetof(Case, f), .size = sizeof(((Case *)0)->f)
#define BY_HAND .offset = -1, .size = 0
#define POS     .flags = KEY_MIN | KEY_MIN_OPEN, .min = 0 // > 0
#define NONNEG  .flags = KEY_MIN, .min = 0               // >= 0
#define ATLEAST1 .flags = KEY_MIN, .min = 1

static const char *const walls[]   = {"smooth", "none", "rough", NULL}; // WallType's order
static const char *const initial[] = {"rest", "shear_wave", NULL};     // InitialType's order
static const char *const psd[]     = {"weibull", "species", "bidisperse", "moments", "monodisperse", NULL}; // PsdType's
static const char *const radius[]  = {"contact", "calibrated", "fitted", NULL}; // RadiusType's
static const char *const autos[]   = {"auto", NULL};

const CaseKey CaseKeys[] = {
  {"name", KEY_STRING, "", KEY_DERIVED, 0, "the file name", 0, 0, 0, NULL, IN_ANY, AT(name), NULL, "used in logs and progress lines"},

  {"domain.length", KEY_REAL, "m", KEY_REQUIRED, POS, .scene = IN_ANY, AT(length), .help = "X, the flow direction, periodic; a whole multiple of lattice.dx"},
  {"domain.width", KEY_REAL, "m", KEY_REQUIRED, POS, .scene = IN_ANY, AT(width), .help = "W, across the channel (y), between the walls; a whole multiple of lattice.dx"},
  {"domain.depth", KEY_REAL, "m", KEY_REQUIRED, POS, .scene = IN_ANY, AT(depth), .help = "Z, the neutral direction, periodic; a whole multiple of lattice.dx"},

  {"lattice.dx", KEY_REAL, "m", KEY_REQUIRED, POS, .scene = IN_ANY, AT(dx), .help = "lattice spacing"},
  {"lattice.tau", KEY_REAL, "1", KEY_OPTIONAL, 1.0, .flags = KEY_MIN | KEY_MIN_OPEN, .min = 0.5, .scene = IN_ANY, AT(tau), .help =
   "BGK relaxation time (a warning below 0.55); with the viscosity it fixes the time step dt = (tau - 1/2) dx^2 / (3 nu) (2.4)"},

  {"fluid.density", KEY_REAL, "kg m-3", KEY_REQUIRED, POS, .scene = IN_FLUID, AT(density), .help = "fluid density; 1 in lattice units"},
  {"fluid.viscosity", KEY_REAL, "m2 s-1", KEY_REQUIRED, POS, .scene = IN_FLUID, AT(viscosity), .help = "kinematic viscosity nu"},
  {"fluid.pressure_gradient", KEY_REAL, "Pa m-1", KEY_OPTIONAL, 0, .scene = IN_FLUID, AT(pressure_gradient), .help =
   "G along +x, applied as a body-force density (Guo's scheme); 0: no forcing term at all"},
  {"fluid.initial.type", KEY_CHOICE, "", KEY_OPTIONAL, 0, "rest", .choices = initial, .scene = IN_FLUID, AT(initial), .help = "rest, or shear_wave (verification; needs walls.type: none)"},
  {"fluid.initial.amplitude", KEY_REAL, "m s-1", KEY_OPTIONAL, 0, .scene = IN_SHEAR_WAVE, AT(initial_amplitude), .help = "shear wave: U in u_x = U sin(2 pi k y / W)"},
  {"fluid.initial.wavenumber", KEY_INT, "1", KEY_OPTIONAL, 1, ATLEAST1, .scene = IN_SHEAR_WAVE, AT(initial_wavenumber), .help = "shear wave: k"},

  {"walls.type", KEY_CHOICE, "", KEY_OPTIONAL, 0, "smooth", .choices = walls, .scene = IN_ANY, AT(walls), .help =
   "smooth: halfway bounce-back at y = 0 and y = W; none: y periodic; rough: wall spheres (needs particles), the lattice then reaching to their centre planes y = -a_w and W + a_w (-check reports ny_lattice and lattice_offset)"},
  {"walls.sphere_radius", KEY_REAL, "m", KEY_DERIVED, 0, "the smallest particle radius", POS, .scene = IN_ROUGH, AT(wall_radius), .help = "rough walls: a_w, the wall spheres' radius"},

  {"run.steps", KEY_INT, "1", KEY_ABSENT, 0, "no rule", POS, .scene = IN_ANY, AT(run_steps), .help = "stop after this many steps"},
  {"run.length_over_width", KEY_REAL, "1", KEY_ABSENT, 0, "no rule", POS, .scene = IN_ANY, AT(run_length_over_width), .help = "stop at the first step where L/W (3.4) reaches this"},
  {"run.time", KEY_REAL, "s", KEY_ABSENT, 0, "no rule", POS, .scene = IN_ANY, AT(run_time), .help = "stop at the first step at or after this simulated time"},
  {"run.max_wall_time", KEY_REAL, "s", KEY_ABSENT, 0, "no limit", POS, .scene = IN_ANY, AT(run_max_wall_time), .help = "then stop with status stopped and exit code 4 (a checkpoint written)"},

  {"output.file", KEY_STRING, "", KEY_OPTIONAL, 0, "result.h5", .scene = IN_ANY, AT(output_file), .help = "the result file (-output FILE overrides); see solver/RESULT.md"},
  {"output.series_interval", KEY_INT, "1", KEY_OPTIONAL, 100, ATLEAST1, .scene = IN_ANY, AT(series_interval), .help = "one row of /series every this many steps, and at the last step"},
  {"output.profile_interval", KEY_INT, "1", KEY_OPTIONAL, 1000, ATLEAST1, .scene = IN_ANY, AT(profile_interval), .help = "one row of /profiles every this many steps, and at the last step"},
  {"output.profile_bins", KEY_INT, "1", KEY_DERIVED, 0, "min(50, nodes across)", ATLEAST1, .scene = IN_ANY, AT(profile_bins), .help = "bins across y for the profiles; at most the nodes across W"},
  {"output.snapshot_interval", KEY_INT, "1", KEY_OPTIONAL, 0, NONNEG, .scene = IN_ANY, AT(snapshot_interval), .help =
   "snapshots of the fluid fields and of the particles at step 0 and every this many steps, with output.file + .xdmf beside the result for ParaView; 0: none"},
  {"output.checkpoint_interval", KEY_INT, "1", KEY_OPTIONAL, 0, NONNEG, .scene = IN_ANY, AT(checkpoint_interval), .help =
   "a checkpoint every this many steps; 0: only when stopped by a signal or run.max_wall_time"},
  {"output.checkpoint_file", KEY_STRING, "", KEY_DERIVED, 0, "output.file + .checkpoint.h5", .flags = KEY_NOSTORE, .scene = IN_ANY, AT(checkpoint_file), .help =
   "written to checkpoint_file + .tmp, then renamed over the previous one"},

  {"stability.max_mach", KEY_REAL, "1", KEY_OPTIONAL, 0.3, POS, .scene = IN_ANY, AT(max_mach), .help =
   "refuse an expected Mach number above this (DESIGN.md 5: the Poiseuille centreline between walls with the Krieger-Dougherty viscosity of a suspension, G t / rho in a periodic box)"},
  {"stability.max_dem_dt_ratio", KEY_REAL, "1", KEY_OPTIONAL, 0.5, POS, .scene = IN_ANY, AT(max_dem_dt_ratio), .help = "DEM time-step limit, dt_DEM / dt_max (2.7)"},
  {"stability.max_overlap", KEY_REAL, "1", KEY_OPTIONAL, 0.1, POS, .scene = IN_PARTICLES, AT(max_overlap), .help =
   "the largest overlap a run may reach, of the smaller radius of the pair (else unstable, exit 3); also the overlap of the (2.7) criterion"},

  {"particles.density", KEY_REAL, "kg m-3", KEY_REQUIRED, POS, .scene = IN_PARTICLES, AT(particle_density), .help = "particle density rho_p"},
  {"particles.positions", KEY_REALS, "m", KEY_ABSENT, 0, "a random packing", .scene = IN_PARTICLES, BY_HAND, ReadPositions,
   "explicit particles instead of the packing: one flat list, x, y, z, radius per particle; no psd or volume_fraction then"},
  {"particles.velocities", KEY_REALS, "m s-1", KEY_ABSENT, 0, "zero", .scene = IN_PARTICLES, BY_HAND, ReadVelocities, "with positions: vx, vy, vz per particle"},
  {"particles.volume_fraction", KEY_REAL, "1", KEY_REQUIRED, .flags = KEY_MIN | KEY_MIN_OPEN | KEY_MAX | KEY_MAX_OPEN, .min = 0, .max = 1, .scene = IN_PACKING, AT(volume_fraction), .help =
   "bulk phi over X W Z; the species counts fill it to within half a smallest particle; refused at or above phi_rcp (2.13) of the distribution built"},
  {"particles.psd.type", KEY_CHOICE, "", KEY_REQUIRED, .choices = psd, .scene = IN_PACKING, BY_HAND, ReadPsd, "the size distribution"},
  {"particles.psd.shape", KEY_REAL, "1", KEY_REQUIRED, POS, .scene = IN_PACKING, BY_HAND, NULL, "weibull: lambda_1 of (2.12)"},
  {"particles.psd.scale", KEY_REAL, "m", KEY_REQUIRED, POS, .scene = IN_PACKING, BY_HAND, NULL, "weibull: lambda_2 of (2.12), the Weibull of a - min_radius"},
  {"particles.psd.min_radius", KEY_REAL, "m", KEY_REQUIRED, POS, .scene = IN_PACKING, BY_HAND, NULL, "weibull: the smallest species radius"},
  {"particles.psd.max_radius", KEY_REAL, "m", KEY_REQUIRED, POS, .scene = IN_PACKING, BY_HAND, NULL, "weibull: the largest species radius, a whole number of radius_step above min_radius"},
  {"particles.psd.radius_step", KEY_REAL, "m", KEY_REQUIRED, POS, .scene = IN_PACKING, BY_HAND, NULL,
   "weibull: species at min_radius + j step; species j's number fraction is the Weibull probability of its bin, normalised over the bins"},
  {"particles.psd.radius", KEY_REALS, "m", KEY_REQUIRED, POS, .scene = IN_PACKING, BY_HAND, NULL, "species: increasing radii, one per species; monodisperse: the one radius"},
  {"particles.psd.number_fraction", KEY_REALS, "1", KEY_ABSENT, 0, "volume_fraction", NONNEG, .scene = IN_PACKING, BY_HAND, NULL, "species: one per radius, summing to 1 (or volume_fraction)"},
  {"particles.psd.volume_fraction", KEY_REALS, "1", KEY_ABSENT, 0, "number_fraction", NONNEG, .scene = IN_PACKING, BY_HAND, NULL, "species: one per radius, summing to 1 (or number_fraction)"},
  {"particles.psd.small_radius", KEY_REAL, "m", KEY_REQUIRED, POS, .scene = IN_PACKING, BY_HAND, NULL, "bidisperse: a_S"},
  {"particles.psd.large_radius", KEY_REAL, "m", KEY_REQUIRED, POS, .scene = IN_PACKING, BY_HAND, NULL, "bidisperse: a_L, above a_S"},
  {"particles.psd.small_number_fraction", KEY_REAL, "1", KEY_REQUIRED, .flags = KEY_MIN | KEY_MIN_OPEN | KEY_MAX | KEY_MAX_OPEN, .min = 0, .max = 1, .scene = IN_PACKING, BY_HAND, NULL,
   "bidisperse: N_S"},
  {"particles.psd.moments", KEY_REALS, "[m, m2, 1]", KEY_REQUIRED, .scene = IN_PACKING, BY_HAND, NULL,
   "moments: [M1, M2, M3], the bidisperse distribution of these moments, solved from (3.5) in closed form (Table 2 of the paper)"},
  {"particles.contact.young_modulus", KEY_REAL, "Pa", KEY_REQUIRED, POS, .scene = IN_PARTICLES, AT(young_modulus), .help = "E of every sphere and wall"},
  {"particles.contact.poisson_ratio", KEY_REAL, "1", KEY_OPTIONAL, 0.3, .flags = KEY_MIN | KEY_MIN_OPEN | KEY_MAX | KEY_MAX_OPEN, .min = -1, .max = 0.5, .scene = IN_PARTICLES, AT(poisson_ratio), .help =
   "nu"},
  {"particles.contact.restitution", KEY_REAL, "1", KEY_OPTIONAL, 0.8, .flags = KEY_MIN | KEY_MIN_OPEN | KEY_MAX, .min = 0, .max = 1, .scene = IN_PARTICLES, AT(restitution), .help =
   "e; beta = ln e / sqrt(ln^2 e + pi^2)"},
  {"particles.contact.friction", KEY_REAL, "1", KEY_OPTIONAL, 0.5, NONNEG, .scene = IN_PARTICLES, AT(friction), .help = "Coulomb mu; 0: no tangential force"},
  {"particles.seed", KEY_INT, "1", KEY_OPTIONAL, 1, NONNEG, .scene = IN_PARTICLES, AT(seed), .help = "seed of the random packing (the same configuration on any rank count)"},
  {"particles.packing_iterations", KEY_INT, "1", KEY_OPTIONAL, 400000, ATLEAST1, .scene = IN_PARTICLES, AT(packing_iterations), .help = "FIRE iterations the packing may take before it is refused"},
  {"particles.fixed", KEY_BOOL, "", KEY_OPTIONAL, 0, .scene = IN_PARTICLES, AT(fixed), .help = "hold every particle still"},
  {"particles.gravity", KEY_REALS, "m s-2", KEY_OPTIONAL, 0, "[0, 0, 0]", .scene = IN_PARTICLES, AT(gravity), .help = "body acceleration on the particles, [gx, gy, gz]"},
  {"particles.hydrodynamic_torque", KEY_BOOL, "", KEY_OPTIONAL, 0, .scene = IN_SUSPENSION, AT(hydrodynamic_torque), .help =
   "suspensions: the fluid's torque turns the particles (the paper transmits none); refused in a dry scene"},
  {"particles.hydrodynamic_radius", KEY_REAL, "", KEY_OPTIONAL, 0, "contact", .choices = radius, .scene = IN_SUSPENSION, BY_HAND, ReadHydrodynamicRadius,
   "suspensions: the radius the coupling covers cells with: contact (a, the paper's), fitted (a + delta(tau, a/dx) dx^2 / a,"
   " tau 0.6 to 1.5, a/dx from 2.5), calibrated (a + 1.07 dx^2 / a, tau 1) or a number k (a + k dx^2 / a, |k| at most a_min / dx);"
   " fitted's drag is within 2% from a/dx 5; at a node two solids reach each covers its own radius a (solver/PSM.md). contact is the default"},

  {"dem.dt", KEY_REAL, "s", KEY_REQUIRED, POS, .scene = IN_DRY, AT(dem_dt), .help = "the step of a dry scene; refused with a fluid (the fluid's dt (2.4) is the step)"},
  {"dem.substeps", KEY_INT, "1", KEY_OPTIONAL, 1, ATLEAST1, .choices = autos, .scene = IN_PARTICLES, BY_HAND, ReadSubsteps,
   "DEM substeps per step; auto: the fewest that bring dt_DEM/dt_max under stability.max_dem_dt_ratio"},
  {"dem.skin", KEY_REAL, "m", KEY_DERIVED, -1, "a_min / 10", NONNEG, .scene = IN_PARTICLES, AT(dem_skin), .help =
   "the Verlet lists' skin: lists, ghosts and owners rebuilt once some particle has moved more than half of it; 0: rebuilt every step. Results do not depend on it, bitwise"},
  {"dem.check_exchange", KEY_BOOL, "", KEY_OPTIONAL, 0, .scene = IN_PARTICLES, AT(dem_check_exchange), .help =
   "self-check of the ghosts and reverse sums every step (exit 1 otherwise); for verification, it costs time"},
};

const PetscInt CaseKeyCount = (PetscInt)(sizeof(CaseKeys) / sizeof(CaseKeys[0]));

/* The table writes choices and bools through int-sized members. */
_Static_assert(sizeof(WallType) == sizeof(int) && sizeof(InitialType) == sizeof(int) && sizeof(PetscBool) == sizeof(int), "enum members are ints");

const CaseKey *KeyFind(const char *name)
{
  for (PetscInt i = 0; i < CaseKeyCount; i++)
    if (!strcmp(CaseKeys[i].name, name)) return &CaseKeys[i];
  return NULL;
}

const char *KeySceneName(KeyScene s)
{
  static const char *const names[] = {"any", "fluid", "shear wave", "particles", "suspension", "dry scene", "packing", "explicit particles", "rough walls"};
  return names[s];
}

const char *KeyTypeName(KeyType t)
{
  static const char *const names[] = {"real", "int", "bool", "string", "choice", "real list"};
  return names[t];
}

PetscInt KeyChoiceCount(const CaseKey *k)
{
  PetscInt n = 0;
  while (k->choices && k->choices[n]) n++;
  return n;
}

PetscBool KeyInScene(const Case *c, KeyScene s)
{
  switch (s) {
  case IN_ANY: return PETSC_TRUE;
  case IN_FLUID: return c->has_fluid;
  case IN_SHEAR_WAVE: return (PetscBool)(c->has_fluid && c->initial == INITIAL_SHEAR_WAVE);
  case IN_PARTICLES: return c->has_particles;
  case IN_SUSPENSION: return (PetscBool)(c->has_particles && c->has_fluid);
  case IN_DRY: return (PetscBool)(c->has_particles && !c->has_fluid);
  case IN_PACKING: return (PetscBool)(c->has_particles && !c->npositions);
  case IN_EXPLICIT: return (PetscBool)(c->has_particles && c->npositions);
  case IN_ROUGH: return (PetscBool)(c->has_particles && c->walls == WALLS_ROUGH);
  }
  return PETSC_FALSE;
}

void KeyLimitText(const CaseKey *k, char *s, size_t len)
{
  const unsigned f = k->flags;
  size_t         n;

  s[0] = 0;
  if ((f & KEY_MIN) && (f & KEY_MAX)) {
    if ((f & KEY_MIN_OPEN) && (f & KEY_MAX_OPEN)) snprintf(s, len, "must lie strictly between %g and %g", k->min, k->max);
    else snprintf(s, len, "must lie in %c%g, %g%c", f & KEY_MIN_OPEN ? '(' : '[', k->min, k->max, f & KEY_MAX_OPEN ? ')' : ']');
  } else if (f & KEY_MIN) {
    if (k->min == 0) snprintf(s, len, "%s", f & KEY_MIN_OPEN ? "must be positive" : k->type == KEY_INT ? "must be 0 or positive" : "must not be negative");
    else snprintf(s, len, f & KEY_MIN_OPEN ? "must exceed %g" : "must be at least %g", k->min);
  } else if (f & KEY_MAX) snprintf(s, len, f & KEY_MAX_OPEN ? "must be below %g" : "must be at most %g", k->max);
  n = strlen(s);
  for (PetscInt i = 0; k->type != KEY_CHOICE && i < KeyChoiceCount(k); i++) n += (size_t)snprintf(s + n, n < len ? len - n : 0, "%s%s", i ? " | " : ", or ", k->choices[i]);
}

PetscBool KeyWithin(const CaseKey *k, double v)
{
  const unsigned f = k->flags;

  if (isnan(v)) return PETSC_TRUE;
  if ((f & KEY_MIN) && (f & KEY_MIN_OPEN ? v <= k->min : v < k->min)) return PETSC_FALSE;
  if ((f & KEY_MAX) && (f & KEY_MAX_OPEN ? v >= k->max : v > k->max)) return PETSC_FALSE;
  return PETSC_TRUE;
}

/* A key's default as JSON: a number, a name, a bool, or null (required, derived or absent). */
static void DefaultJSON(FILE *fp, const CaseKey *k)
{
  fputs(", \"default\": ", fp);
  if (k->given != KEY_OPTIONAL) fputs("null", fp);
  else if (k->type == KEY_BOOL) fputs(k->def ? "true" : "false", fp);
  else if (k->def_text) EmitJSONString(fp, k->def_text);
  else EmitJSONRealValue(fp, k->def);
}

void KeysPrintJSON(FILE *fp)
{
  for (PetscInt i = 0; i < CaseKeyCount; i++) {
    const CaseKey *k = &CaseKeys[i];
    const char    *dot = strchr(k->name, '.');
    char           section[64], limit[256];

    snprintf(section, sizeof(section), "%.*s", dot ? (int)(dot - k->name) : 0, k->name);
    KeyLimitText(k, limit, sizeof(limit));
    fputs("{\"key\": ", fp);
    EmitJSONString(fp, k->name);
    EmitJSONKeyString(fp, "section", section);
    EmitJSONKeyString(fp, "type", KeyTypeName(k->type));
    EmitJSONKeyString(fp, "unit", k->unit);
    fprintf(fp, ", \"required\": %s", k->given == KEY_REQUIRED ? "true" : "false");
    DefaultJSON(fp, k);
    fputs(", \"default_text\": ", fp);
    if (k->given == KEY_DERIVED || k->given == KEY_ABSENT) EmitJSONString(fp, k->def_text);
    else fputs("null", fp);
    fputs(", \"min\": ", fp);
    if (k->flags & KEY_MIN) EmitJSONRealValue(fp, k->min);
    else fputs("null", fp);
    fprintf(fp, ", \"min_exclusive\": %s, \"max\": ", k->flags & KEY_MIN_OPEN ? "true" : "false");
    if (k->flags & KEY_MAX) EmitJSONRealValue(fp, k->max);
    else fputs("null", fp);
    fprintf(fp, ", \"max_exclusive\": %s, \"choices\": [", k->flags & KEY_MAX_OPEN ? "true" : "false");
    for (PetscInt j = 0; j < KeyChoiceCount(k); j++) {
      if (j) fputs(", ", fp);
      EmitJSONString(fp, k->choices[j]);
    }
    fputc(']', fp);
    EmitJSONKeyString(fp, "limit", limit);
    EmitJSONKeyString(fp, "scene", KeySceneName(k->scene));
    fprintf(fp, ", \"stored\": %s", k->flags & KEY_NOSTORE ? "false" : "true");
    EmitJSONKeyString(fp, "help", k->help);
    fputs("}\n", fp);
  }
}
