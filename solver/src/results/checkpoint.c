#include <fcntl.h>
#include <math.h>
#include <stdlib.h>
#include <unistd.h>
#include <hdf5.h>
#include <petscviewerhdf5.h>
#include "checkpoint.h"
#include "output.h"
#include "hcall.h"
#include "../fluid/lattice.h"
#include "../log.h"
#include "../particles/record.h"
#include "../case/limits.h"

_Static_assert(RECORD_FIXED == LIMITS_RECORD_FIXED, "the particle limit of -check (case/limits.h) counts the record's reals");

/* What must match for a checkpoint to belong to a case: the lattice and the physics. */
typedef struct {
  long long nx, ny, nz, walls;
  double    dx, dt, tau, force;
} CheckpointLattice;

static void LatticeOf(const Case *c, CheckpointLattice *l)
{
  *l = (CheckpointLattice){c->nx, c->ny, c->nz, c->walls, c->dx, c->dt, c->tau, c->force};
}

/* The populations of the owned nodes as one vector of 27 fields per node. */
static PetscErrorCode PopulationVector(const Fluid *fl, DM *da27, Vec *v)
{
  PetscFunctionBeginUser;
  PetscCall(DMDACreateCompatibleDMDA(fl->da, LATTICE_Q, da27));
  PetscCall(DMCreateGlobalVector(*da27, v));
  PetscCall(PetscObjectSetName((PetscObject)*v, "populations"));
  PetscFunctionReturn(0);
}

static PetscErrorCode CopyPopulations(const Fluid *fl, DM da27, Vec v, PetscBool to_vector)
{
  PetscScalar ****a;
  double         *f = fl->f;

  PetscFunctionBeginUser;
  PetscCall(DMDAVecGetArrayDOF(da27, v, &a));
  for (PetscInt z = 0; z < fl->lz; z++)
    for (PetscInt y = 0; y < fl->ly; y++)
      for (PetscInt x = 0; x < fl->lx; x++)
        for (int i = 0; i < LATTICE_Q; i++) {
          PetscScalar *p = &a[fl->zs + z][fl->ys + y][fl->xs + x][i];
          double      *q = &f[FluidPost(fl, i, x, y, z)];
          if (to_vector) *p = *q;
          else *q = *p;
        }
  PetscCall(DMDAVecRestoreArrayDOF(da27, v, &a));
  PetscFunctionReturn(0);
}

/* The exact sums of the fluid's state as pairs of 64-bit halves (exactint.h), and back. */
static void SplitExact(const CheckpointState *s, long long v[14])
{
  const ExactInt x[7] = {s->mass0, s->momentum0[0], s->momentum0[1], s->momentum0[2], s->wall_impulse[0], s->wall_impulse[1], s->wall_impulse[2]};

  for (int k = 0; k < 7; k++) ExactToHalves(x[k], &v[2 * k]);
}

static void JoinExact(const long long v[14], CheckpointState *s)
{
  s->mass0 = ExactFromHalves(&v[0]);
  for (int e = 0; e < 3; e++) {
    s->momentum0[e]    = ExactFromHalves(&v[2 + 2 * e]);
    s->wall_impulse[e] = ExactFromHalves(&v[8 + 2 * e]);
  }
}

static PetscErrorCode WriteState(const char *path, const Case *c, const CheckpointState *s)
{
  hid_t             file, space, dset;
  CheckpointLattice l;
  long long         exact[14];
  const hsize_t     n = 14;
  const long long   step = s->step;

  PetscFunctionBeginUser;
  LatticeOf(c, &l);
  SplitExact(s, exact);
  HCALL(file = H5Fopen(path, H5F_ACC_RDWR, H5P_DEFAULT));
  PetscCall(ResultWriteTextAttribute_Private(file, "format", CHECKPOINT_FORMAT));
  PetscCall(ResultWriteTextAttribute_Private(file, "scene", c->has_particles ? "suspension" : "fluid"));
  PetscCall(ResultWriteAttribute_Private(file, "step", H5T_NATIVE_LLONG, &step));
  PetscCall(ResultWriteAttribute_Private(file, "length", H5T_NATIVE_DOUBLE, &s->length));
  PetscCall(ResultWriteAttribute_Private(file, "wall_time", H5T_NATIVE_DOUBLE, &s->wall_time));
  PetscCall(ResultWriteAttribute_Private(file, "nx", H5T_NATIVE_LLONG, &l.nx));
  PetscCall(ResultWriteAttribute_Private(file, "ny", H5T_NATIVE_LLONG, &l.ny));
  PetscCall(ResultWriteAttribute_Private(file, "nz", H5T_NATIVE_LLONG, &l.nz));
  PetscCall(ResultWriteAttribute_Private(file, "walls", H5T_NATIVE_LLONG, &l.walls));
  PetscCall(ResultWriteAttribute_Private(file, "dx", H5T_NATIVE_DOUBLE, &l.dx));
  PetscCall(ResultWriteAttribute_Private(file, "dt", H5T_NATIVE_DOUBLE, &l.dt));
  PetscCall(ResultWriteAttribute_Private(file, "tau", H5T_NATIVE_DOUBLE, &l.tau));
  PetscCall(ResultWriteAttribute_Private(file, "force", H5T_NATIVE_DOUBLE, &l.force));
  HCALL(space = H5Screate_simple(1, &n, NULL));
  HCALL(dset = H5Dcreate2(file, "exact_sums", H5T_NATIVE_LLONG, space, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT));
  HCALL(H5Dwrite(dset, H5T_NATIVE_LLONG, H5S_ALL, H5S_ALL, H5P_DEFAULT, exact));
  HCALL(H5Dclose(dset));
  HCALL(H5Sclose(space));
  HCALL(H5Fclose(file));
  PetscFunctionReturn(0);
}

static PetscErrorCode GatherParticles(MPI_Comm, const Particles *, long long *, PetscReal **, long long *, PetscReal **);
static PetscErrorCode WriteParticleData(hid_t, const Case *, const CheckpointDEMState *, long long, const PetscReal *, long long, const PetscReal *);
static int            Commit(const char *tmp, const char *path);

PetscErrorCode CheckpointWrite(const Case *c, const Fluid *fl, const CheckpointState *s, const Particles *p, const CheckpointDEMState *ps)
{
  char        tmp[PETSC_MAX_PATH_LEN + 8];
  PetscViewer viewer;
  DM          da27;
  Vec         v;
  PetscMPIInt rank;
  PetscReal  *rec = NULL, *hist = NULL;
  long long   N = 0, H = 0;
  int         ok = 1;

  PetscFunctionBeginUser;
  PetscCall(PetscLogEventBegin(LOG_OUTPUT, 0, 0, 0, 0));
  PetscCallMPI(MPI_Comm_rank(fl->comm, &rank));
  if (p) PetscCall(GatherParticles(fl->comm, p, &N, &rec, &H, &hist));
  PetscCall(PetscSNPrintf(tmp, sizeof(tmp), "%s.tmp", c->checkpoint_file));
  PetscCall(PopulationVector(fl, &da27, &v));
  PetscCall(CopyPopulations(fl, da27, v, PETSC_TRUE));
  PetscCall(PetscViewerHDF5Open(fl->comm, tmp, FILE_MODE_WRITE, &viewer));
  PetscCall(VecView(v, viewer));
  PetscCall(PetscViewerDestroy(&viewer));
  PetscCall(VecDestroy(&v));
  PetscCall(DMDestroy(&da27));
  if (!rank) {
    PetscCall(WriteState(tmp, c, s));
    if (p) { // a suspension: the particles beside the populations, in the same file
      hid_t file;
      HCALL(file = H5Fopen(tmp, H5F_ACC_RDWR, H5P_DEFAULT));
      PetscCall(WriteParticleData(file, c, ps, N, rec, H, hist));
      HCALL(H5Fclose(file));
      PetscCall(PetscFree2(rec, hist));
    }
    ok = Commit(tmp, c->checkpoint_file);
  }
  PetscCallMPI(MPI_Bcast(&ok, 1, MPI_INT, 0, fl->comm));
  PetscCheck(ok, fl->comm, PETSC_ERR_FILE_WRITE, "cannot write the checkpoint %s", c->checkpoint_file);
  PetscCall(PetscLogEventEnd(LOG_OUTPUT, 0, 0, 0, 0));
  PetscFunctionReturn(0);
}

static herr_t ReadAttribute(hid_t file, const char *name, hid_t type, void *value)
{
  hid_t  attr;
  herr_t err;

  if (H5Aexists(file, name) <= 0) return -1;
  attr = H5Aopen(file, name, H5P_DEFAULT);
  if (attr < 0) return -1;
  err = H5Aread(attr, type, value);
  H5Aclose(attr);
  return err;
}

/* Open a checkpoint for reading, checking that it is of the case's scene (fluid, dry or
   suspension); on a refusal, -1 with *why saying why. A checkpoint without the scene attribute
   is one of a fluid. */
static hid_t OpenCheckpoint(const char *path, const Case *c, char *why, size_t len)
{
  const PetscBool dry = (PetscBool)(c->has_particles && !c->has_fluid), suspension = (PetscBool)(c->has_particles && c->has_fluid);

  hid_t file = -1, type;
  char *format = NULL, *scene = NULL;

  why[0] = 0;
  if (access(path, R_OK)) {
    snprintf(why, len, "cannot be read");
    return -1;
  }
  H5E_BEGIN_TRY
  {
    file = H5Fopen(path, H5F_ACC_RDONLY, H5P_DEFAULT);
    if (file < 0) snprintf(why, len, "not an HDF5 file, or damaged");
    else {
      PetscBool is_dry, is_suspension;
      type = H5Tcopy(H5T_C_S1);
      H5Tset_size(type, H5T_VARIABLE);
      H5Tset_cset(type, H5T_CSET_UTF8);
      (void)ReadAttribute(file, "scene", type, &scene);
      is_dry        = (PetscBool)(scene && !strcmp(scene, "dry"));
      is_suspension = (PetscBool)(scene && !strcmp(scene, "suspension"));
      if (ReadAttribute(file, "format", type, &format) < 0 || !format || strcmp(format, CHECKPOINT_FORMAT)) snprintf(why, len, "not an lbdem checkpoint (format %s, expected %s)", format ? format : "missing", CHECKPOINT_FORMAT);
      else if (dry && !is_dry) snprintf(why, len, "a checkpoint of a scene with a fluid; this case is a dry DEM scene (particles, no fluid)");
      else if (!dry && is_dry) snprintf(why, len, "a checkpoint of a dry DEM scene (particles, no fluid); this case has a fluid");
      else if (suspension && !is_suspension) snprintf(why, len, "a checkpoint of a fluid without particles; this case is a suspension (fluid and particles)");
      else if (!suspension && is_suspension) snprintf(why, len, "a checkpoint of a suspension (fluid and particles); this case has no particles");
      H5Tclose(type);
      if (why[0]) {
        H5Fclose(file);
        file = -1;
      }
    }
  }
  H5E_END_TRY;
  if (format) H5free_memory(format);
  if (scene) H5free_memory(scene);
  return file;
}

/* Rank 0 reads the header and checks it against the case; *why is empty when it fits. */
static void ReadHeader(const char *path, const Case *c, CheckpointState *s, char *why, size_t len)
{
  CheckpointLattice want, have;
  hid_t             file, dset;
  long long         step, exact[14];
  herr_t            err = 0;

  why[0] = 0;
  LatticeOf(c, &want);
  if ((file = OpenCheckpoint(path, c, why, len)) < 0) return;
  H5E_BEGIN_TRY
  {
    err |= ReadAttribute(file, "step", H5T_NATIVE_LLONG, &step);
    err |= ReadAttribute(file, "length", H5T_NATIVE_DOUBLE, &s->length);
    err |= ReadAttribute(file, "wall_time", H5T_NATIVE_DOUBLE, &s->wall_time);
    err |= ReadAttribute(file, "nx", H5T_NATIVE_LLONG, &have.nx);
    err |= ReadAttribute(file, "ny", H5T_NATIVE_LLONG, &have.ny);
    err |= ReadAttribute(file, "nz", H5T_NATIVE_LLONG, &have.nz);
    err |= ReadAttribute(file, "walls", H5T_NATIVE_LLONG, &have.walls);
    err |= ReadAttribute(file, "dx", H5T_NATIVE_DOUBLE, &have.dx);
    err |= ReadAttribute(file, "dt", H5T_NATIVE_DOUBLE, &have.dt);
    err |= ReadAttribute(file, "tau", H5T_NATIVE_DOUBLE, &have.tau);
    err |= ReadAttribute(file, "force", H5T_NATIVE_DOUBLE, &have.force);
    dset = H5Dopen2(file, "exact_sums", H5P_DEFAULT);
    err |= dset < 0 ? -1 : H5Dread(dset, H5T_NATIVE_LLONG, H5S_ALL, H5S_ALL, H5P_DEFAULT, exact);
    if (dset >= 0) H5Dclose(dset);
    if (H5Lexists(file, "populations", H5P_DEFAULT) <= 0) err = -1;
    H5Fclose(file);
  }
  H5E_END_TRY;
  if (err < 0) snprintf(why, len, "damaged: a part of the checkpoint is missing or unreadable");
  else if (have.nx != want.nx || have.ny != want.ny || have.nz != want.nz) snprintf(why, len, "belongs to another case: lattice %lld x %lld x %lld, this case has %lld x %lld x %lld", have.nx, have.ny, have.nz, want.nx, want.ny, want.nz);
  else if (have.walls != want.walls || have.dx != want.dx || have.dt != want.dt || have.tau != want.tau || (have.force != want.force && !c->fork))
    snprintf(why, len, "belongs to another case: walls, lattice.dx, lattice.tau, the viscosity or the pressure gradient differ (tau %g vs %g, dt %g vs %g, force %g vs %g)", have.tau, want.tau, have.dt, want.dt, have.force, want.force);
  else {
    s->step  = (PetscInt)step;
    s->force = have.force;
    JoinExact(exact, s);
  }
}

PetscErrorCode CheckpointReadState(MPI_Comm comm, const Case *c, const char *path, CheckpointState *s, char *why, size_t len)
{
  PetscMPIInt rank;

  PetscFunctionBeginUser;
  PetscCallMPI(MPI_Comm_rank(comm, &rank));
  PetscCall(PetscMemzero(s, sizeof(*s)));
  if (!rank) ReadHeader(path, c, s, why, len);
  PetscCallMPI(MPI_Bcast(why, (PetscMPIInt)len, MPI_CHAR, 0, comm));
  PetscCallMPI(MPI_Bcast(s, sizeof(*s), MPI_BYTE, 0, comm));
  PetscFunctionReturn(0);
}

/* The populations into the fluid, whatever the rank count that wrote them. Rank 0 keeps the
   exact wall impulse of the run so far; the others start from zero (only the sum counts). */
PetscErrorCode CheckpointLoadFluid(const char *path, Fluid *fl)
{
  PetscViewer viewer;
  DM          da27;
  Vec         v;

  PetscFunctionBeginUser;
  PetscCall(PopulationVector(fl, &da27, &v));
  PetscCall(PetscViewerHDF5Open(fl->comm, path, FILE_MODE_READ, &viewer));
  PetscCall(VecLoad(v, viewer));
  PetscCall(PetscViewerDestroy(&viewer));
  PetscCall(CopyPopulations(fl, da27, v, PETSC_FALSE));
  FluidFillGhostsX(fl);
  PetscCall(VecDestroy(&v));
  PetscCall(DMDestroy(&da27));
  PetscFunctionReturn(0);
}

/* Dry DEM scenes. One record per particle while it travels (gather, broadcast), DEM units. */
#define DEM_RECORD 27 // the file's columns: the record's first 26 (record.h), then its contacts
#define DEM_NHIST (DEM_RECORD - 1)
#define DEM_DOUBLE_N 13

/* What must match for a dry checkpoint to belong to a case. */
typedef struct {
  long long nx, ny, nz, walls, particles, species, substeps, fixed;
  double    v[DEM_DOUBLE_N]; // in the order of DEM_DOUBLE_NAME
} CheckpointDEMCase;

static const char *const DEM_DOUBLE_NAME[DEM_DOUBLE_N] = {"lattice.dx", "dem.dt", "particles.density", "particles.contact.young_modulus", "particles.contact.poisson_ratio", "particles.contact.restitution", "particles.contact.friction", "walls.sphere_radius", "gravity_x", "gravity_y", "gravity_z", "largest_radius", "smallest_radius"};

static void DEMCaseOf(const Case *c, CheckpointDEMCase *l)
{
  const double v[DEM_DOUBLE_N] = {c->dx, c->dem_dt, c->particle_density, c->young_modulus, c->poisson_ratio, c->restitution, c->friction, c->wall_radius, c->gravity[0], c->gravity[1], c->gravity[2], c->max_radius, c->min_radius};

  l->nx        = c->nx;
  l->ny        = c->ny;
  l->nz        = c->nz;
  l->walls     = c->walls;
  l->particles = c->npositions ? c->npositions : c->psd.N;
  l->species   = c->psd.K;
  l->substeps  = c->dem_substeps;
  l->fixed     = c->fixed;
  for (int k = 0; k < DEM_DOUBLE_N; k++) l->v[k] = v[k];
}

/* The radius and species the case gives particle id (as scene.c places them), DEM units. */
static void CaseParticle(const Case *c, long long id, double *radius, long long *species)
{
  if (c->npositions) {
    const PetscReal a = c->positions[4 * id + 3];
    PetscInt        best = 0;
    for (PetscInt j = 1; j < c->psd.K; j++)
      if (fabs(c->psd.radius[j] - a) < fabs(c->psd.radius[best] - a)) best = j;
    *radius  = a / c->dx;
    *species = best;
    return;
  }
  *species = 0;
  for (long long first = 0; *species < c->psd.K - 1 && id >= first + c->psd.count[*species]; (*species)++) first += c->psd.count[*species];
  *radius = c->psd.radius[*species] / c->dx;
}

static PetscErrorCode WriteDataset(hid_t file, const char *name, hid_t type, hsize_t n, hsize_t width, const void *data)
{
  const hsize_t dims[2] = {n, width};
  hid_t         space, dset;

  PetscFunctionBeginUser;
  HCALL(space = H5Screate_simple(width ? 2 : 1, dims, NULL));
  HCALL(dset = H5Dcreate2(file, name, type, space, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT));
  HCALL(H5Dwrite(dset, type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data));
  HCALL(H5Dclose(dset));
  HCALL(H5Sclose(space));
  PetscFunctionReturn(0);
}

/* Rank 0: the particles into an open file from the gathered records (rec: N records ordered by
   id; hist: the history of each in that order, key and s_t). */
static PetscErrorCode WriteParticleData(hid_t file, const Case *c, const CheckpointDEMState *s, long long N, const PetscReal *rec, long long H, const PetscReal *hist)
{
  CheckpointDEMCase l;
  const long long   step = s->step;
  long long        *ll;
  double           *d;
  const char *const vec[7] = {"particles/position", "particles/velocity", "particles/angular_velocity", "particles/force", "particles/torque", "particles/coupling_velocity", "particles/coupling_angular_velocity"};

  PetscFunctionBeginUser;
  DEMCaseOf(c, &l);
  PetscCall(ResultWriteTextAttribute_Private(file, "units", "DEM units: length lattice.dx, time dem.dt, mass particles.density dx^3"));
  PetscCall(ResultWriteAttribute_Private(file, "step", H5T_NATIVE_LLONG, &step));
  PetscCall(ResultWriteAttribute_Private(file, "wall_time", H5T_NATIVE_DOUBLE, &s->wall_time));
  PetscCall(ResultWriteAttribute_Private(file, "max_overlap", H5T_NATIVE_DOUBLE, &s->max_overlap));
  {
    long long pass[4] = {s->contacts, s->outside, 0, 0};
    ExactToHalves(s->elastic, &pass[2]);
    const hsize_t   four    = 4;
    hid_t           space, attr;
    HCALL(space = H5Screate_simple(1, &four, NULL));
    HCALL(attr = H5Acreate2(file, "last_pass", H5T_NATIVE_LLONG, space, H5P_DEFAULT, H5P_DEFAULT));
    HCALL(H5Awrite(attr, H5T_NATIVE_LLONG, pass));
    HCALL(H5Aclose(attr));
    HCALL(H5Sclose(space));
  }
  {
    long long     wall[6];
    const hsize_t six = 6;
    hid_t         space, attr;
    for (int e = 0; e < 3; e++) ExactToHalves(s->wall_impulse[e], &wall[2 * e]);
    HCALL(space = H5Screate_simple(1, &six, NULL));
    HCALL(attr = H5Acreate2(file, "wall_impulse", H5T_NATIVE_LLONG, space, H5P_DEFAULT, H5P_DEFAULT));
    HCALL(H5Awrite(attr, H5T_NATIVE_LLONG, wall));
    HCALL(H5Aclose(attr));
    HCALL(H5Sclose(space));
  }
  PetscCall(ResultWriteAttribute_Private(file, "nx", H5T_NATIVE_LLONG, &l.nx));
  PetscCall(ResultWriteAttribute_Private(file, "ny", H5T_NATIVE_LLONG, &l.ny));
  PetscCall(ResultWriteAttribute_Private(file, "nz", H5T_NATIVE_LLONG, &l.nz));
  PetscCall(ResultWriteAttribute_Private(file, "walls", H5T_NATIVE_LLONG, &l.walls));
  PetscCall(ResultWriteAttribute_Private(file, "particles", H5T_NATIVE_LLONG, &l.particles));
  PetscCall(ResultWriteAttribute_Private(file, "species", H5T_NATIVE_LLONG, &l.species));
  PetscCall(ResultWriteAttribute_Private(file, "substeps", H5T_NATIVE_LLONG, &l.substeps));
  PetscCall(ResultWriteAttribute_Private(file, "fixed", H5T_NATIVE_LLONG, &l.fixed));
  for (int k = 0; k < DEM_DOUBLE_N; k++) PetscCall(ResultWriteAttribute_Private(file, DEM_DOUBLE_NAME[k], H5T_NATIVE_DOUBLE, &l.v[k]));
  {
    hid_t g;
    HCALL(g = H5Gcreate2(file, "particles", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT));
    HCALL(H5Gclose(g));
  }
  PetscCall(PetscMalloc2(N + H + 1, &ll, 3 * (N + H) + 1, &d));
  for (int k = 0; k < 3; k++) { // id, species, contacts
    const int col = k == 0 ? 0 : k == 1 ? 1 : DEM_NHIST;
    for (long long i = 0; i < N; i++) ll[i] = (long long)rec[DEM_RECORD * i + col];
    PetscCall(WriteDataset(file, k == 0 ? "particles/id" : k == 1 ? "particles/species" : "particles/contacts", H5T_NATIVE_LLONG, (hsize_t)N, 0, ll));
  }
  for (int k = 0; k < 3; k++) { // radius, mass, inertia
    for (long long i = 0; i < N; i++) d[i] = rec[DEM_RECORD * i + 2 + k];
    PetscCall(WriteDataset(file, k == 0 ? "particles/radius" : k == 1 ? "particles/mass" : "particles/inertia", H5T_NATIVE_DOUBLE, (hsize_t)N, 0, d));
  }
  for (int k = 0; k < 7; k++) {
    for (long long i = 0; i < N; i++)
      for (int e = 0; e < 3; e++) d[3 * i + e] = rec[DEM_RECORD * i + 5 + 3 * k + e];
    PetscCall(WriteDataset(file, vec[k], H5T_NATIVE_DOUBLE, (hsize_t)N, 3, d));
  }
  for (long long h = 0; h < H; h++) {
    ll[h] = (long long)hist[4 * h];
    for (int e = 0; e < 3; e++) d[3 * h + e] = hist[4 * h + 1 + e];
  }
  PetscCall(WriteDataset(file, "particles/contact_key", H5T_NATIVE_LLONG, (hsize_t)H, 0, ll));
  PetscCall(WriteDataset(file, "particles/contact_displacement", H5T_NATIVE_DOUBLE, (hsize_t)H, 3, d));
  PetscCall(PetscFree2(ll, d));
  PetscFunctionReturn(0);
}

/* Every particle gathered on rank 0 in records ordered by id (ids are 0 .. N-1), with its
   contact history in that order; the caller on rank 0 frees *rec and *hist with PetscFree2. */
static PetscErrorCode GatherParticles(MPI_Comm comm, const Particles *p, long long *Nout, PetscReal **recout, long long *Hout, PetscReal **histout)
{
  PetscMPIInt rank, size, n = 0, *counts = NULL, *displs = NULL;
  PetscReal  *rec, *all = NULL, *byid = NULL, *histid = NULL;
  long long   N = 0, H = 0, total = 0;

  PetscFunctionBeginUser;
  PetscCallMPI(MPI_Comm_rank(comm, &rank));
  PetscCallMPI(MPI_Comm_size(comm, &size));
  for (PetscInt i = 0; i < p->nlocal; i++) n += RECORD_FIXED + 4 * (PetscMPIInt)p->nhist[i];
  PetscCall(PetscMalloc1(n + 1, &rec));
  for (PetscInt i = 0, off = 0; i < p->nlocal; i++) { // the record migration uses too
    ParticleRecordPack(p, i, rec + off);
    off += RecordLength(rec + off);
  }
  if (!rank) PetscCall(PetscMalloc2(size, &counts, size, &displs));
  PetscCallMPI(MPI_Gather(&n, 1, MPI_INT, counts, 1, MPI_INT, 0, comm));
  if (!rank) {
    for (PetscMPIInt q = 0; q < size; q++) {
      displs[q] = (PetscMPIInt)total;
      total += counts[q];
    }
    PetscCall(PetscMalloc1(total + 1, &all));
  }
  PetscCallMPI(MPI_Gatherv(rec, n, MPIU_REAL, all, counts, displs, MPIU_REAL, 0, comm));
  PetscCall(PetscFree(rec));
  *recout = *histout = NULL;
  *Nout = *Hout = 0;
  if (!rank) {
    long long *at, h = 0; // the record of each id
    for (long long q = 0; q < total; q += RecordLength(all + q)) {
      N++;
      H += (long long)all[q + RECORD_NHIST];
    }
    PetscCall(PetscMalloc1(N + 1, &at));
    for (long long q = 0; q < N; q++) at[q] = -1;
    for (long long q = 0; q < total; q += RecordLength(all + q)) {
      const long long id = (long long)all[q];
      PetscCheck(id >= 0 && id < N && at[id] < 0, PETSC_COMM_SELF, PETSC_ERR_PLIB, "checkpoint: particle id %lld out of 0 .. %lld or twice", id, N - 1);
      at[id] = q;
    }
    /* ordered by id (ids are 0 .. N-1), in the file's columns: the record's first 26, and its contacts */
    PetscCall(PetscMalloc2(DEM_RECORD * N + 1, &byid, 4 * H + 1, &histid));
    for (long long i = 0; i < N; i++) {
      const PetscReal *b  = all + at[i];
      const long long  nh = (long long)b[RECORD_NHIST];
      PetscCall(PetscArraycpy(byid + DEM_RECORD * i, b, DEM_RECORD - 1));
      byid[DEM_RECORD * i + DEM_NHIST] = (PetscReal)nh;
      PetscCall(PetscArraycpy(histid + 4 * h, b + RECORD_FIXED, 4 * nh));
      h += nh;
    }
    PetscCall(PetscFree(at));
    PetscCall(PetscFree(all));
    PetscCall(PetscFree2(counts, displs));
    *Nout    = N;
    *Hout    = H;
    *recout  = byid;
    *histout = histid;
  }
  PetscFunctionReturn(0);
}

/* Rank 0: make the temporary file whole on disk and give it the checkpoint's name. */
static int Commit(const char *tmp, const char *path)
{
  int fd = open(tmp, O_RDONLY); // on disk before it replaces the previous checkpoint

  return !(fd < 0 || fsync(fd) || close(fd) || rename(tmp, path));
}

PetscErrorCode CheckpointWriteDEM(MPI_Comm comm, const Case *c, const Particles *p, const CheckpointDEMState *s)
{
  char        tmp[PETSC_MAX_PATH_LEN + 8];
  PetscMPIInt rank;
  PetscReal  *rec, *hist;
  long long   N, H;
  int         ok = 1;

  PetscFunctionBeginUser;
  PetscCall(PetscLogEventBegin(LOG_OUTPUT, 0, 0, 0, 0));
  PetscCallMPI(MPI_Comm_rank(comm, &rank));
  PetscCall(GatherParticles(comm, p, &N, &rec, &H, &hist));
  PetscCall(PetscSNPrintf(tmp, sizeof(tmp), "%s.tmp", c->checkpoint_file));
  if (!rank) {
    hid_t file;
    HCALL(file = H5Fcreate(tmp, H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT));
    PetscCall(ResultWriteTextAttribute_Private(file, "format", CHECKPOINT_FORMAT));
    PetscCall(ResultWriteTextAttribute_Private(file, "scene", "dry"));
    PetscCall(WriteParticleData(file, c, s, N, rec, H, hist));
    HCALL(H5Fclose(file));
    ok = Commit(tmp, c->checkpoint_file);
    PetscCall(PetscFree2(rec, hist));
  }
  PetscCallMPI(MPI_Bcast(&ok, 1, MPI_INT, 0, comm));
  PetscCheck(ok, comm, PETSC_ERR_FILE_WRITE, "cannot write the checkpoint %s", c->checkpoint_file);
  PetscCall(PetscLogEventEnd(LOG_OUTPUT, 0, 0, 0, 0));
  PetscFunctionReturn(0);
}

/* A dataset of exactly n x width values, or -1. */
static herr_t ReadDataset(hid_t file, const char *name, hid_t type, hsize_t n, hsize_t width, void *data)
{
  hid_t   dset, space;
  hsize_t dims[2] = {0, 0};
  int     r;
  herr_t  err;

  dset = H5Dopen2(file, name, H5P_DEFAULT);
  if (dset < 0) return -1;
  space = H5Dget_space(dset);
  r     = H5Sget_simple_extent_ndims(space);
  if (r == (width ? 2 : 1)) H5Sget_simple_extent_dims(space, dims, NULL);
  H5Sclose(space);
  err = r == (width ? 2 : 1) && dims[0] == n && (!width || dims[1] == width) ? H5Dread(dset, type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data) : -1;
  H5Dclose(dset);
  return err;
}

/* What a fork (-fork) may change from its checkpoint: the contact's restitution and friction
   (the pressure gradient is the fluid's, above); the rest makes another system. */
static PetscBool DEMForkMayChange(int k)
{
  return (PetscBool)(!strcmp(DEM_DOUBLE_NAME[k], "particles.contact.restitution") || !strcmp(DEM_DOUBLE_NAME[k], "particles.contact.friction"));
}

/* Rank 0: read and check the whole dry checkpoint; on success *rec holds N records ordered by
   id and *hist the contact history (key, s_t) in that order. *why is empty when it fits. */
/* The attributes of an open particle checkpoint: its step, wall time and last pass (the exact
   sums as halves), checked against the case (*why says how it does not fit). */
static void ReadDEMHeader(hid_t file, const Case *c, CheckpointDEMState *s, long long *step, long long pass[4], long long wall[6], char *why, size_t len)
{
  CheckpointDEMCase want, have;
  herr_t            err = 0;

  DEMCaseOf(c, &want);
  err |= ReadAttribute(file, "step", H5T_NATIVE_LLONG, step);
  err |= ReadAttribute(file, "wall_time", H5T_NATIVE_DOUBLE, &s->wall_time);
  err |= ReadAttribute(file, "max_overlap", H5T_NATIVE_DOUBLE, &s->max_overlap);
  err |= ReadAttribute(file, "last_pass", H5T_NATIVE_LLONG, pass);
  if (ReadAttribute(file, "wall_impulse", H5T_NATIVE_LLONG, wall) < 0) PetscMemzero(wall, 6 * sizeof(*wall)); // before version 0.2: none kept
  err |= ReadAttribute(file, "nx", H5T_NATIVE_LLONG, &have.nx);
  err |= ReadAttribute(file, "ny", H5T_NATIVE_LLONG, &have.ny);
  err |= ReadAttribute(file, "nz", H5T_NATIVE_LLONG, &have.nz);
  err |= ReadAttribute(file, "walls", H5T_NATIVE_LLONG, &have.walls);
  err |= ReadAttribute(file, "particles", H5T_NATIVE_LLONG, &have.particles);
  err |= ReadAttribute(file, "species", H5T_NATIVE_LLONG, &have.species);
  err |= ReadAttribute(file, "substeps", H5T_NATIVE_LLONG, &have.substeps);
  err |= ReadAttribute(file, "fixed", H5T_NATIVE_LLONG, &have.fixed);
  for (int k = 0; k < DEM_DOUBLE_N; k++) err |= ReadAttribute(file, DEM_DOUBLE_NAME[k], H5T_NATIVE_DOUBLE, &have.v[k]);
  if (err < 0) snprintf(why, len, "damaged: a part of the checkpoint is missing or unreadable");
  else if (have.nx != want.nx || have.ny != want.ny || have.nz != want.nz) snprintf(why, len, "belongs to another case: lattice %lld x %lld x %lld, this case has %lld x %lld x %lld", have.nx, have.ny, have.nz, want.nx, want.ny, want.nz);
  else {
    for (int k = 0; k < DEM_DOUBLE_N && !why[0]; k++)
      if (have.v[k] != want.v[k] && !(c->fork && DEMForkMayChange(k))) snprintf(why, len, "belongs to another case: %s is %.17g in the checkpoint, %.17g in this case", DEM_DOUBLE_NAME[k], have.v[k], want.v[k]);
    if (!why[0] && (have.walls != want.walls || have.particles != want.particles || have.species != want.species || have.substeps != want.substeps || have.fixed != want.fixed))
      snprintf(why, len, "belongs to another case: walls, particles (%lld vs %lld), species (%lld vs %lld), dem.substeps (%lld vs %lld) or particles.fixed differ", have.particles, want.particles, have.species, want.species, have.substeps, want.substeps);
  }
}

/* The n particles' records (rec: DEM_RECORD each, by id) and their numbers of contacts (nh, in
   all *H) from an open checkpoint; a negative return where a part is missing or unreadable. */
static herr_t ReadDEMRecords(hid_t file, long long n, PetscReal *rec, long long *nh, long long *H)
{
  const char *const vec[7] = {"particles/position", "particles/velocity", "particles/angular_velocity", "particles/force", "particles/torque", "particles/coupling_velocity", "particles/coupling_angular_velocity"};
  long long        *ll     = malloc((n + 1) * sizeof(long long));
  double           *d      = malloc((3 * n + 1) * sizeof(double));
  herr_t            err    = 0;

  err |= ReadDataset(file, "particles/contacts", H5T_NATIVE_LLONG, (hsize_t)n, 0, nh);
  for (long long i = 0; i < n && err >= 0; i++) {
    if (nh[i] < 0 || nh[i] > PARTICLES_MAX_CONTACTS) err = -1;
    else *H += nh[i];
  }
  for (int k = 0; k < 2 && err >= 0; k++) {
    err |= ReadDataset(file, k ? "particles/species" : "particles/id", H5T_NATIVE_LLONG, (hsize_t)n, 0, ll);
    for (long long i = 0; i < n && err >= 0; i++) rec[DEM_RECORD * i + k] = (PetscReal)ll[i];
  }
  for (int k = 0; k < 3 && err >= 0; k++) {
    err |= ReadDataset(file, k == 0 ? "particles/radius" : k == 1 ? "particles/mass" : "particles/inertia", H5T_NATIVE_DOUBLE, (hsize_t)n, 0, d);
    for (long long i = 0; i < n && err >= 0; i++) rec[DEM_RECORD * i + 2 + k] = d[i];
  }
  for (int k = 0; k < 7 && err >= 0; k++) {
    if (k >= 5 && H5Lexists(file, vec[k], H5P_DEFAULT) <= 0) { // a checkpoint from before the internal-mass (k = 5) or internal-inertia (k = 6) correction: the fluid inside moves with the particle
      for (long long i = 0; i < n; i++)
        for (int e = 0; e < 3; e++) rec[DEM_RECORD * i + 5 + 3 * k + e] = rec[DEM_RECORD * i + (k == 5 ? 8 : 11) + e];
      continue;
    }
    err |= ReadDataset(file, vec[k], H5T_NATIVE_DOUBLE, (hsize_t)n, 3, d);
    for (long long i = 0; i < n && err >= 0; i++)
      for (int e = 0; e < 3; e++) rec[DEM_RECORD * i + 5 + 3 * k + e] = d[3 * i + e];
  }
  for (long long i = 0; i < n && err >= 0; i++) rec[DEM_RECORD * i + DEM_NHIST] = (PetscReal)nh[i];
  free(ll);
  free(d);
  return err;
}

/* The contact history of the n particles (H entries: key and s_t, 4 each, by particle and
   partner) from an open checkpoint, each particle checked against the case. */
static void ReadDEMHistory(hid_t file, const Case *c, long long n, const PetscReal *rec, const long long *nh, long long H, PetscReal **hist, char *why, size_t len)
{
  long long *key = malloc((H + 1) * sizeof(long long)), h = 0;
  double    *st  = malloc((3 * H + 1) * sizeof(double));
  herr_t     err = 0;

  err |= ReadDataset(file, "particles/contact_key", H5T_NATIVE_LLONG, (hsize_t)H, 0, key);
  err |= ReadDataset(file, "particles/contact_displacement", H5T_NATIVE_DOUBLE, (hsize_t)H, 3, st);
  if (err < 0) snprintf(why, len, "damaged: a part of the checkpoint is missing or unreadable");
  else {
    *hist = malloc((4 * H + 1) * sizeof(PetscReal));
    for (long long i = 0; i < n && !why[0]; i++) {
      const PetscReal *b = rec + DEM_RECORD * i;
      double           a;
      long long        sp;
      CaseParticle(c, i, &a, &sp);
      if (b[0] != (PetscReal)i) snprintf(why, len, "damaged: particle %lld has id %.17g", i, (double)b[0]);
      else if (b[2] != a || (long long)b[1] != sp) snprintf(why, len, "belongs to another case: particle %lld has radius %.17g dx and species %lld, this case gives %.17g dx and species %lld", i, (double)b[2], (long long)b[1], a, sp);
      for (long long k = 0; k < nh[i] && !why[0]; k++, h++) {
        if (k && key[h] <= key[h - 1]) snprintf(why, len, "damaged: the contact history of particle %lld is not sorted by partner", i);
        (*hist)[4 * h] = (PetscReal)key[h];
        for (int e = 0; e < 3; e++) (*hist)[4 * h + 1 + e] = st[3 * h + e];
      }
    }
  }
  free(key);
  free(st);
}

static void ReadDEMFile(const char *path, const Case *c, CheckpointDEMState *s, long long *N, PetscReal **rec, long long *H, PetscReal **hist, char *why, size_t len)
{
  CheckpointDEMCase want;
  hid_t             file;
  long long         step, pass[4], wall[6], *nh = NULL;

  DEMCaseOf(c, &want);
  why[0] = 0;
  *rec = *hist = NULL;
  *N = *H = 0;
  if ((file = OpenCheckpoint(path, c, why, len)) < 0) return;
  H5E_BEGIN_TRY
  {
    ReadDEMHeader(file, c, s, &step, pass, wall, why, len);
    if (!why[0]) {
      const long long n = want.particles;
      *rec = malloc((DEM_RECORD * n + 1) * sizeof(PetscReal));
      nh   = malloc((n + 1) * sizeof(long long));
      if (ReadDEMRecords(file, n, *rec, nh, H) < 0) snprintf(why, len, "damaged: a part of the checkpoint is missing or unreadable");
      else ReadDEMHistory(file, c, n, *rec, nh, *H, hist, why, len);
      if (!why[0]) *N = n;
    }
    H5Fclose(file);
  }
  H5E_END_TRY;
  if (!why[0]) {
    s->step     = (PetscInt)step;
    s->contacts = (PetscInt)pass[0];
    s->outside  = (PetscInt)pass[1];
    s->elastic  = ExactFromHalves(&pass[2]);
    for (int e = 0; e < 3; e++) s->wall_impulse[e] = ExactFromHalves(&wall[2 * e]);
  }
  if (why[0]) {
    free(*rec);
    free(*hist);
    *rec = *hist = NULL;
    *N = *H = 0;
  }
  free(nh);
}

PetscErrorCode CheckpointReadDEM(MPI_Comm comm, const Case *c, const DEMDomain *dom, const char *path, Particles *p, CheckpointDEMState *s, char *why, size_t len)
{
  PetscMPIInt    rank;
  long long      n[2] = {0, 0};
  PetscReal     *rec = NULL, *hist = NULL;

  PetscFunctionBeginUser;
  PetscCallMPI(MPI_Comm_rank(comm, &rank));
  PetscCall(PetscMemzero(s, sizeof(*s)));
  if (!rank) ReadDEMFile(path, c, s, &n[0], &rec, &n[1], &hist, why, len);
  PetscCallMPI(MPI_Bcast(why, (PetscMPIInt)len, MPI_CHAR, 0, comm));
  if (why[0]) PetscFunctionReturn(0);
  PetscCallMPI(MPI_Bcast(s, sizeof(*s), MPI_BYTE, 0, comm));
  PetscCallMPI(MPI_Bcast(n, 2, MPI_LONG_LONG, 0, comm));
  PetscCheck(DEM_RECORD * n[0] < PETSC_MPI_INT_MAX && 4 * n[1] < PETSC_MPI_INT_MAX, comm, PETSC_ERR_SUP, "checkpoint: %lld particles with %lld contacts are too many to broadcast at once", n[0], n[1]);
  if (rank) {
    rec  = malloc((DEM_RECORD * n[0] + 1) * sizeof(PetscReal));
    hist = malloc((4 * n[1] + 1) * sizeof(PetscReal));
  }
  PetscCallMPI(MPI_Bcast(rec, (PetscMPIInt)(DEM_RECORD * n[0]), MPIU_REAL, 0, comm));
  PetscCallMPI(MPI_Bcast(hist, (PetscMPIInt)(4 * n[1]), MPIU_REAL, 0, comm));
  for (long long q = 0, h = 0; q < n[0]; q++) {
    const PetscReal *b  = rec + DEM_RECORD * q;
    const PetscInt   nc = (PetscInt)b[DEM_NHIST];
    PetscBool        mine = PETSC_TRUE;
    for (int d = 0; d < 3; d++)
      if (DEMDomainOwnerIndex(dom, d, b[5 + d]) != dom->coord[d]) mine = PETSC_FALSE;
    if (!mine) {
      h += nc;
      continue;
    }
    { // the file's columns as the record migration uses, forces held over a step left at zero
      PetscReal r[RECORD_FIXED + 4 * PARTICLES_MAX_CONTACTS] = {0};
      PetscCall(PetscArraycpy(r, b, DEM_RECORD - 1));
      r[RECORD_NHIST] = nc;
      PetscCall(PetscArraycpy(r + RECORD_FIXED, hist + 4 * h, 4 * nc));
      PetscCall(ParticleRecordUnpack(p, r)); // the bits of the run: mass and inertia are not recomputed
      h += nc;
    }
  }
  free(rec);
  free(hist);
  PetscFunctionReturn(0);
}
