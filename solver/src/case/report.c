#include <math.h>
#include "keys.h"
#include "../emit.h"

/* The case's reports: the -check JSON (DESIGN.md 4b) with the inputs as resolved, and the
   resolved case YAML kept in the result, both written from the key table (keys.c). */

typedef enum {
  AS_YAML,
  AS_JSON
} Format;

/* Whether the resolved case holds a row: in the scene, kept, and given where it may be absent. */
static PetscBool Stored(const Case *c, const CaseKey *k)
{
  if (!KeyInScene(c, k->scene) || (k->flags & KEY_NOSTORE)) return PETSC_FALSE;
  if (!strcmp(k->name, "particles.positions")) return (PetscBool)(c->npositions > 0);
  if (!strcmp(k->name, "particles.velocities")) return (PetscBool)(c->velocities != NULL);
  if (k->offset < 0) return (PetscBool)(k->read != NULL); // the rest of the psd goes with particles.psd.type
  if (k->given == KEY_ABSENT) return (PetscBool)(k->type == KEY_INT ? *(const PetscInt *)((const char *)c + k->offset) != 0 : *(const PetscReal *)((const char *)c + k->offset) > 0);
  return PETSC_TRUE;
}

static void List(FILE *fp, const PetscReal *v, PetscInt n, Format f)
{
  if (f == AS_JSON) {
    EmitJSONRealList(fp, v, n);
    return;
  }
  fputc('[', fp);
  for (PetscInt i = 0; i < n; i++) fprintf(fp, "%s%.17g", i ? ", " : "", (double)v[i]);
  fputc(']', fp);
}

static void Real(FILE *fp, double v, Format f)
{
  if (f == AS_JSON) EmitJSONRealValue(fp, v);
  else fprintf(fp, "%.17g", v);
}

static void Name(FILE *fp, const char *s, Format f)
{
  if (f == AS_JSON) EmitJSONString(fp, s);
  else fputs(s, fp);
}

/* The size distribution as the species built from it, so that the case re-runs as it ran. */
static const char *const psd_types[] = {"weibull", "species", "bidisperse", "moments", "monodisperse", "species"}; // PsdType's, PSD_EXPLICIT last

static void PsdYAML(FILE *fp, const Case *c, const char **previous)
{
  fprintf(fp, "species # %s\n", psd_types[c->psd.type]);
  EmitYAMLKey(fp, "particles.psd.type", "particles.psd.radius");
  List(fp, c->psd.radius, c->psd.K, AS_YAML);
  fputc('\n', fp);
  EmitYAMLKey(fp, "particles.psd.radius", "particles.psd.number_fraction");
  List(fp, c->psd.fraction, c->psd.K, AS_YAML);
  *previous = "particles.psd.number_fraction";
}

/* The value of one of the hand rows. */
static void HandValue(FILE *fp, const Case *c, const CaseKey *k, Format f, const char **previous)
{
  if (!strcmp(k->name, "particles.positions")) List(fp, c->positions, 4 * c->npositions, f);
  else if (!strcmp(k->name, "particles.velocities")) List(fp, c->velocities, 3 * c->npositions, f);
  else if (!strcmp(k->name, "dem.substeps")) fprintf(fp, "%" PetscInt_FMT, c->dem_substeps);
  else if (!strcmp(k->name, "particles.hydrodynamic_radius")) {
    if (c->hydrodynamic_radius == RADIUS_CONSTANT) Real(fp, c->hydrodynamic_radius_k, f);
    else Name(fp, k->choices[c->hydrodynamic_radius], f);
  } else if (!strcmp(k->name, "particles.psd.type")) {
    if (f == AS_YAML) PsdYAML(fp, c, previous);
    else EmitJSONString(fp, psd_types[c->psd.type]);
  }
}

/* The value of a row as resolved. */
static void Value(FILE *fp, const Case *c, const CaseKey *k, Format f, const char **previous)
{
  const char *at = (const char *)c + k->offset;

  if (k->offset < 0) {
    HandValue(fp, c, k, f, previous);
    return;
  }
  switch (k->type) {
  case KEY_REAL: Real(fp, *(const PetscReal *)at, f); break;
  case KEY_INT: fprintf(fp, "%" PetscInt_FMT, *(const PetscInt *)at); break;
  case KEY_BOOL: fputs(*(const int *)at ? "true" : "false", fp); break;
  case KEY_CHOICE: Name(fp, k->choices[*(const int *)at], f); break;
  case KEY_STRING:
    if (f == AS_JSON) EmitJSONString(fp, at);
    else EmitYAMLString(fp, at);
    break;
  case KEY_REALS: List(fp, (const PetscReal *)at, (PetscInt)(k->size / sizeof(PetscReal)), f); break;
  }
}

/* The case as it was resolved (every key the scene reads, with its value), for the result file's root. */
PetscErrorCode CaseResolvedYAML(const Case *c, char **text)
{
  char       *s = NULL;
  size_t      n = 0;
  FILE       *fp;
  const char *previous = NULL;

  PetscFunctionBeginUser;
  fp = open_memstream(&s, &n);
  PetscCheck(fp, PETSC_COMM_SELF, PETSC_ERR_MEM, "cannot write the resolved case");
  for (PetscInt i = 0; i < CaseKeyCount; i++) {
    const CaseKey *k = &CaseKeys[i];
    if (!Stored(c, k)) continue;
    EmitYAMLKey(fp, previous, k->name);
    previous = k->name;
    Value(fp, c, k, AS_YAML, &previous);
    fputc('\n', fp);
  }
  PetscCheck(!fclose(fp), PETSC_COMM_SELF, PETSC_ERR_MEM, "cannot write the resolved case");
  PetscCall(PetscStrallocpy(s, text)); // the caller frees it with PetscFree
  free(s);
  PetscFunctionReturn(0);
}

/* The inputs as resolved, one member a dotted key (the lists of explicit particles left out). */
static void InputsJSON(FILE *fp, const Case *c)
{
  const char *previous = NULL;
  PetscBool   first    = PETSC_TRUE;

  fputs(", \"inputs\": {", fp);
  for (PetscInt i = 0; i < CaseKeyCount; i++) {
    const CaseKey *k = &CaseKeys[i];
    if (!Stored(c, k) || !strcmp(k->name, "particles.positions") || !strcmp(k->name, "particles.velocities")) continue;
    fputs(first ? "" : ", ", fp);
    EmitJSONString(fp, k->name);
    fputs(": ", fp);
    Value(fp, c, k, AS_JSON, &previous);
    first = PETSC_FALSE;
  }
  fputc('}', fp);
}

static void JSONMessages(FILE *fp, const CaseMessages *m)
{
  fputc('[', fp);
  for (PetscInt i = 0; i < m->n; i++) {
    if (i) fputs(", ", fp);
    EmitJSONString(fp, m->text[i]);
  }
  fputc(']', fp);
}
PetscErrorCode CaseCheckReport(MPI_Comm comm, const Case *c)
{
  PetscMPIInt rank;
  const char *modules[12];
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
  EmitJSONString(fp, c->name);
  fputs(", \"modules\": [", fp);
  for (PetscInt i = 0; i < nmod; i++) {
    fprintf(fp, "%s", i ? ", " : "");
    EmitJSONString(fp, modules[i]);
  }
  fprintf(fp, "], \"lattice\": {\"nx\": %" PetscInt_FMT, c->nx);
  EmitJSONInt(fp, "ny", c->ny);
  EmitJSONInt(fp, "nz", c->nz);
  EmitJSONReal(fp, "nodes", (double)c->nx * c->ny * c->nz);
  EmitJSONReal(fp, "dx", c->dx);
  EmitJSONReal(fp, "dt", c->dt);
  EmitJSONReal(fp, "tau", c->tau);
  EmitJSONReal(fp, "viscosity", c->nu);
  EmitJSONReal(fp, "force", c->force);
  fputc('}', fp);
  if (c->has_particles) {
    const Psd *p = &c->psd;
    if (c->has_fluid) {
      EmitJSONReal(fp, "mach", c->mach);
      EmitJSONReal(fp, "resolution", c->psm_resolution);
      EmitJSONReal(fp, "covered_fraction", c->covered_fraction);
      EmitJSONReal(fp, "coupling_memory_bytes", c->coupling_memory_bytes);
      EmitJSONInt(fp, "ny_lattice", c->ny_lattice);
      EmitJSONReal(fp, "lattice_offset", c->lattice_offset);
    } else fputs(", \"mach\": null", fp);
    EmitJSONReal(fp, "dem_dt_ratio", c->dem_dt_ratio);
    EmitJSONInt(fp, "dem_substeps", c->dem_substeps);
    EmitJSONReal(fp, "dem_dt_max", c->dem_dt_max);
    fputs(", \"species\": {\"radius\": ", fp);
    EmitJSONRealList(fp, p->radius, p->K);
    EmitJSONReals(fp, "number_fraction", p->number_fraction, p->K);
    fputs(", \"count\": [", fp);
    for (PetscInt j = 0; j < p->K; j++) fprintf(fp, "%s%" PetscInt_FMT, j ? ", " : "", p->count[j]);
    fputc(']', fp);
    EmitJSONReals(fp, "bulk_volume_fraction", p->bulk_volume_fraction, p->K);
    EmitJSONReal(fp, "M1", p->M1);
    EmitJSONReal(fp, "M2", p->M2);
    EmitJSONReal(fp, "M3", p->M3);
    EmitJSONReal(fp, "phi_rcp", p->phi_rcp);
    EmitJSONReal(fp, "volume_fraction", p->phi);
    fputc('}', fp);
    EmitJSONInt(fp, "particle_count", p->N);
  } else {
    EmitJSONReal(fp, "mach", c->mach);
    fputs(", \"dem_dt_ratio\": null, \"dem_substeps\": null", fp);
  }
  if (c->steps >= 0) EmitJSONInt(fp, "steps", c->steps);
  else fputs(", \"steps\": null", fp);
  fprintf(fp, ", \"ranks\": [%" PetscInt_FMT ", %" PetscInt_FMT ", %" PetscInt_FMT "]", c->split[0], c->split[1], c->split[2]);
  fprintf(fp, ", \"process_grid\": [%" PetscInt_FMT ", %" PetscInt_FMT ", %" PetscInt_FMT "], \"max_ranks\": %" PetscInt64_FMT, c->split[0], c->split[1], c->split[2], c->max_ranks);
  EmitJSONReal(fp, "memory_bytes", round(c->memory_bytes));
  fputs(", \"output\": ", fp);
  EmitJSONString(fp, c->output_file);
  InputsJSON(fp, c);
  fputs("}\n", fp);
  fflush(fp);
  PetscFunctionReturn(0);
}
