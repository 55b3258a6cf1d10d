#include <fcntl.h>
#include <unistd.h>
#include <hdf5.h>
#include <petscviewerhdf5.h>
#include "checkpoint.h"
#include "output.h"
#include "../fluid/lattice.h"
#include "../log.h"

#define HCALL(call) PetscCheck((call) >= 0, PETSC_COMM_SELF, PETSC_ERR_LIB, "HDF5 call failed: %s", #call)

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
  double         *f = fl->f[fl->cur];

  PetscFunctionBeginUser;
  PetscCall(DMDAVecGetArrayDOF(da27, v, &a));
  for (PetscInt z = 0; z < fl->lz; z++)
    for (PetscInt y = 0; y < fl->ly; y++)
      for (PetscInt x = 0; x < fl->lx; x++)
        for (int i = 0; i < LATTICE_Q; i++) {
          PetscScalar *p = &a[fl->zs + z][fl->ys + y][fl->xs + x][i];
          double      *q = &f[i * fl->slab + FLUID_NODE(fl, x, y, z)];
          if (to_vector) *p = *q;
          else *q = *p;
        }
  PetscCall(DMDAVecRestoreArrayDOF(da27, v, &a));
  PetscFunctionReturn(0);
}

/* Exact sums as pairs of 64-bit halves. */
static void SplitExact(const CheckpointState *s, long long v[14])
{
  const ExactInt x[7] = {s->mass0, s->momentum0[0], s->momentum0[1], s->momentum0[2], s->wall_impulse[0], s->wall_impulse[1], s->wall_impulse[2]};

  for (int k = 0; k < 7; k++) {
    v[2 * k]     = (long long)(x[k] >> 64);
    v[2 * k + 1] = (long long)(unsigned long long)(x[k] & (ExactInt)0xFFFFFFFFFFFFFFFFull);
  }
}

static void JoinExact(const long long v[14], CheckpointState *s)
{
  ExactInt x[7];

  for (int k = 0; k < 7; k++) x[k] = ((ExactInt)v[2 * k] << 64) | (ExactInt)(unsigned long long)v[2 * k + 1];
  s->mass0 = x[0];
  for (int e = 0; e < 3; e++) {
    s->momentum0[e]    = x[1 + e];
    s->wall_impulse[e] = x[4 + e];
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

PetscErrorCode CheckpointWrite(const Case *c, const Fluid *fl, const CheckpointState *s)
{
  char        tmp[PETSC_MAX_PATH_LEN + 8];
  PetscViewer viewer;
  DM          da27;
  Vec         v;
  PetscMPIInt rank;
  int         ok = 1;

  PetscFunctionBeginUser;
  PetscCall(PetscLogEventBegin(LOG_OUTPUT, 0, 0, 0, 0));
  PetscCallMPI(MPI_Comm_rank(fl->comm, &rank));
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
    int fd = open(tmp, O_RDONLY); // on disk before it replaces the previous checkpoint
    if (fd < 0 || fsync(fd) || close(fd) || rename(tmp, c->checkpoint_file)) ok = 0;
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

/* Rank 0 reads the header and checks it against the case; *why is empty when it fits. */
static void ReadHeader(const char *path, const Case *c, CheckpointState *s, char *why, size_t len)
{
  CheckpointLattice want, have;
  hid_t             file, type, dset;
  char             *format = NULL;
  long long         step, exact[14];
  herr_t            err = 0;

  why[0] = 0;
  LatticeOf(c, &want);
  if (access(path, R_OK)) {
    snprintf(why, len, "cannot be read");
    return;
  }
  H5E_BEGIN_TRY
  {
    file = H5Fopen(path, H5F_ACC_RDONLY, H5P_DEFAULT);
    if (file < 0) {
      snprintf(why, len, "not an HDF5 file, or damaged");
      goto done;
    }
    type = H5Tcopy(H5T_C_S1);
    H5Tset_size(type, H5T_VARIABLE);
    H5Tset_cset(type, H5T_CSET_UTF8);
    if (ReadAttribute(file, "format", type, &format) < 0 || !format || strcmp(format, CHECKPOINT_FORMAT)) {
      snprintf(why, len, "not an lbdem checkpoint (format %s, expected %s)", format ? format : "missing", CHECKPOINT_FORMAT);
      H5Tclose(type);
      H5Fclose(file);
      goto done;
    }
    H5Tclose(type);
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
  else if (have.walls != want.walls || have.dx != want.dx || have.dt != want.dt || have.tau != want.tau || have.force != want.force)
    snprintf(why, len, "belongs to another case: walls, lattice.dx, lattice.tau, the viscosity or the pressure gradient differ (tau %g vs %g, dt %g vs %g, force %g vs %g)", have.tau, want.tau, have.dt, want.dt, have.force, want.force);
  else {
    s->step = (PetscInt)step;
    JoinExact(exact, s);
  }
done:
  if (format) H5free_memory(format);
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
  PetscCall(VecDestroy(&v));
  PetscCall(DMDestroy(&da27));
  PetscFunctionReturn(0);
}
