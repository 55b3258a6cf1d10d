#include <petscversion.h>
#include "output.h"
#include "hcall.h"
#include <stdlib.h>
#include <unistd.h>
#include "../log.h"
#include "xdmf.h"
#include "../provenance.h"

static const char *const SERIES_NAME[SERIES_N] = {"time", "L_over_W", "mean_velocity", "Re_c", "eta_s", "mass_error", "momentum_error", "max_mach", "wall_time"};
/* Units in the CF conventions' UDUNITS spelling (attribute "units"; files before 0.6 have "unit" in
   the spelling "m/s", which the reader still takes). */
static const char *const SERIES_UNIT[SERIES_N] = {"s", "1", "m s-1", "1", "Pa s", "1", "1", "1", "s"};

PetscErrorCode ResultWriteTextAttribute_Private(hid_t obj, const char *name, const char *value)
{
  hid_t type, space, attr;

  PetscFunctionBeginUser;
  if (H5Aexists(obj, name) > 0) HCALL(H5Adelete(obj, name));
  HCALL(type = H5Tcopy(H5T_C_S1));
  HCALL(H5Tset_size(type, H5T_VARIABLE));
  HCALL(H5Tset_cset(type, H5T_CSET_UTF8));
  HCALL(space = H5Screate(H5S_SCALAR));
  HCALL(attr = H5Acreate2(obj, name, type, space, H5P_DEFAULT, H5P_DEFAULT));
  HCALL(H5Awrite(attr, type, &value));
  HCALL(H5Aclose(attr));
  HCALL(H5Sclose(space));
  HCALL(H5Tclose(type));
  PetscFunctionReturn(0);
}

PetscErrorCode ResultWriteAttribute_Private(hid_t obj, const char *name, hid_t type, const void *value)
{
  hid_t space, attr;

  PetscFunctionBeginUser;
  if (H5Aexists(obj, name) > 0) HCALL(H5Adelete(obj, name));
  HCALL(space = H5Screate(H5S_SCALAR));
  HCALL(attr = H5Acreate2(obj, name, type, space, H5P_DEFAULT, H5P_DEFAULT));
  HCALL(H5Awrite(attr, type, value));
  HCALL(H5Aclose(attr));
  HCALL(H5Sclose(space));
  PetscFunctionReturn(0);
}

/* An empty dataset of rows x width that grows by rows, chunked and extendible. */
static PetscErrorCode CreateGrowing(hid_t group, const char *name, hid_t type, hsize_t width, const char *unit, hid_t *dset)
{
  const int     rank    = width ? 2 : 1;
  const hsize_t dims[2] = {0, width}, maxdims[2] = {H5S_UNLIMITED, width}, chunk[2] = {width ? 64 : 1024, width};
  hid_t         space, plist;

  PetscFunctionBeginUser;
  HCALL(space = H5Screate_simple(rank, dims, maxdims));
  HCALL(plist = H5Pcreate(H5P_DATASET_CREATE));
  HCALL(H5Pset_chunk(plist, rank, chunk));
  HCALL(*dset = H5Dcreate2(group, name, type, space, H5P_DEFAULT, plist, H5P_DEFAULT));
  PetscCall(ResultWriteTextAttribute_Private(*dset, "units", unit));
  HCALL(H5Pclose(plist));
  HCALL(H5Sclose(space));
  PetscFunctionReturn(0);
}

/* Append one row (width values, or one value when width is 0) at index row. */
static PetscErrorCode AppendRow(hid_t dset, hid_t type, hsize_t row, hsize_t width, const void *values)
{
  const int     rank     = width ? 2 : 1;
  const hsize_t dims[2]  = {row + 1, width}, start[2] = {row, 0}, count[2] = {1, width ? width : 1};
  hid_t         filespace, memspace;

  PetscFunctionBeginUser;
  HCALL(H5Dset_extent(dset, dims));
  HCALL(filespace = H5Dget_space(dset));
  HCALL(H5Sselect_hyperslab(filespace, H5S_SELECT_SET, start, NULL, count, NULL));
  HCALL(memspace = H5Screate_simple(rank, count, NULL));
  HCALL(H5Dwrite(dset, type, memspace, filespace, H5P_DEFAULT, values));
  HCALL(H5Sclose(memspace));
  HCALL(H5Sclose(filespace));
  HCALL(H5Dflush(dset));
  PetscFunctionReturn(0);
}

static PetscErrorCode WriteArray(hid_t group, const char *name, hsize_t n, const double *values, const char *unit)
{
  hid_t space, dset;

  PetscFunctionBeginUser;
  HCALL(space = H5Screate_simple(1, &n, NULL));
  HCALL(dset = H5Dcreate2(group, name, H5T_NATIVE_DOUBLE, space, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT));
  HCALL(H5Dwrite(dset, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, values));
  PetscCall(ResultWriteTextAttribute_Private(dset, "units", unit));
  HCALL(H5Dclose(dset));
  HCALL(H5Sclose(space));
  PetscFunctionReturn(0);
}

static const char *const PSERIES_NAME[PSERIES_N] = {"max_overlap", "contacts", "kinetic_energy", "rotational_energy", "elastic_energy", "total_energy", "momentum_x", "momentum_y", "momentum_z", "particles_outside", "hydrodynamic_force_x", "hydrodynamic_force_y", "hydrodynamic_force_z"};
static const char *const PSERIES_UNIT[PSERIES_N] = {"1", "1", "J", "J", "J", "J", "kg m s-1", "kg m s-1", "kg m s-1", "1", "N", "N", "N"};

/* A growing dataset of rows x dims[0] x ... (rank - 1 fixed dimensions), chunked by row. */
static PetscErrorCode CreateGrowingChunked(hid_t group, const char *name, int rank, const hsize_t dims[], hsize_t chunk_rows, const char *unit, hid_t *dset)
{
  hsize_t d[5] = {0}, maxd[5] = {H5S_UNLIMITED}, chunk[5] = {chunk_rows};
  hid_t   space, plist;

  PetscFunctionBeginUser;
  for (int k = 1; k < rank; k++) d[k] = maxd[k] = chunk[k] = dims[k - 1];
  HCALL(space = H5Screate_simple(rank, d, maxd));
  HCALL(plist = H5Pcreate(H5P_DATASET_CREATE));
  HCALL(H5Pset_chunk(plist, rank, chunk));
  HCALL(*dset = H5Dcreate2(group, name, H5T_NATIVE_DOUBLE, space, H5P_DEFAULT, plist, H5P_DEFAULT));
  PetscCall(ResultWriteTextAttribute_Private(*dset, "units", unit));
  HCALL(H5Pclose(plist));
  HCALL(H5Sclose(space));
  PetscFunctionReturn(0);
}

static PetscErrorCode CreateGrowingN(hid_t group, const char *name, int rank, const hsize_t dims[], const char *unit, hid_t *dset)
{
  PetscFunctionBeginUser;
  PetscCall(CreateGrowingChunked(group, name, rank, dims, 16, unit, dset));
  PetscFunctionReturn(0);
}

static PetscErrorCode AppendRowN(hid_t dset, hsize_t row, const double *values)
{
  hsize_t dims[5], start[5] = {row}, count[5] = {1};
  hid_t   filespace, memspace;
  int     rank;

  PetscFunctionBeginUser;
  HCALL(filespace = H5Dget_space(dset));
  HCALL(rank = H5Sget_simple_extent_dims(filespace, dims, NULL));
  HCALL(H5Sclose(filespace));
  for (int k = 1; k < rank; k++) count[k] = dims[k];
  dims[0] = row + 1;
  HCALL(H5Dset_extent(dset, dims));
  HCALL(filespace = H5Dget_space(dset));
  HCALL(H5Sselect_hyperslab(filespace, H5S_SELECT_SET, start, NULL, count, NULL));
  HCALL(memspace = H5Screate_simple(rank, count, NULL));
  HCALL(H5Dwrite(dset, H5T_NATIVE_DOUBLE, memspace, filespace, H5P_DEFAULT, values));
  HCALL(H5Sclose(memspace));
  HCALL(H5Sclose(filespace));
  HCALL(H5Dflush(dset));
  PetscFunctionReturn(0);
}

/* The particle datasets of /series: dispersion and segregation. */
static PetscErrorCode CreateDispersion(Result *r, const Case *c, hid_t series)
{
  const hsize_t K = (hsize_t)c->psd.K, one[1] = {K};

  PetscFunctionBeginUser;
  r->species = K;
  PetscCall(CreateGrowingN(series, "C_j", 2, one, "1", &r->cj));
  PetscCall(CreateGrowingN(series, "C", 1, NULL, "1", &r->c));
  if (K >= 2) PetscCall(CreateGrowingN(series, "C_sigma", 1, NULL, "1", &r->csigma)); // (3.3) needs two species
  PetscFunctionReturn(0);
}

/* /profiles: the bins across the channel, with u_x (fluid scenes) and phi, phi_j (particle
   scenes) in rows of one step. */
static PetscErrorCode CreateProfiles(Result *r, const Case *c)
{
  const hsize_t K = (hsize_t)c->psd.K, two[2] = {K, (hsize_t)c->profile_bins}, bins[1] = {(hsize_t)c->profile_bins};
  hid_t         profiles;
  PetscReal    *y;

  PetscFunctionBeginUser;
  r->bins = (hsize_t)c->profile_bins;
  HCALL(profiles = H5Gcreate2(r->file, "profiles", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT));
  PetscCall(PetscMalloc1(c->profile_bins, &y));
  for (PetscInt b = 0; b < c->profile_bins; b++) y[b] = (b + 0.5) * c->width / c->profile_bins;
  PetscCall(WriteArray(profiles, "y", r->bins, y, "m"));
  PetscCall(PetscFree(y));
  PetscCall(CreateGrowing(profiles, "step", H5T_NATIVE_LLONG, 0, "1", &r->profile_step));
  if (r->fluid) PetscCall(CreateGrowing(profiles, "velocity", H5T_NATIVE_DOUBLE, r->bins, "m s-1", &r->profile_velocity));
  if (r->particles) {
    PetscCall(CreateGrowingN(profiles, "phi", 2, bins, "1", &r->phi));
    PetscCall(CreateGrowingN(profiles, "phi_j", 3, two, "1", &r->phi_j));
  }
  HCALL(H5Gclose(profiles));
  PetscFunctionReturn(0);
}

PetscErrorCode ResultAppendDispersion(Result *r, const PetscReal Cj[], PetscReal C, PetscReal Csigma)
{
  PetscFunctionBeginUser;
  if (r->rank) PetscFunctionReturn(0);
  PetscCall(AppendRowN(r->cj, r->rows, Cj));
  PetscCall(AppendRowN(r->c, r->rows, &C));
  if (r->species >= 2) PetscCall(AppendRowN(r->csigma, r->rows, &Csigma));
  PetscFunctionReturn(0);
}

PetscErrorCode ResultAppendParticleProfile(Result *r, PetscInt step, const PetscReal phi[], const PetscReal phi_j[])
{
  const long long s = step;

  PetscFunctionBeginUser;
  if (r->rank) PetscFunctionReturn(0);
  PetscCall(PetscLogEventBegin(LOG_OUTPUT, 0, 0, 0, 0));
  PetscCall(AppendRowN(r->phi, r->profile_rows, phi));
  PetscCall(AppendRowN(r->phi_j, r->profile_rows, phi_j));
  if (!r->fluid) { // with fluid the velocity row comes next and writes the step
    PetscCall(AppendRow(r->profile_step, H5T_NATIVE_LLONG, r->profile_rows, 0, &s)); // step last: the row is whole
    r->profile_rows++;
  }
  PetscCall(PetscLogEventEnd(LOG_OUTPUT, 0, 0, 0, 0));
  PetscFunctionReturn(0);
}

/* A growing S x N x 3 dataset. */
static PetscErrorCode CreateGrowing3(hid_t group, const char *name, hsize_t n, const char *unit, hid_t *dset)
{
  const hsize_t dims[3] = {0, n, 3}, maxdims[3] = {H5S_UNLIMITED, n, 3}, chunk[3] = {1, n ? n : 1, 3};
  hid_t         space, plist;

  PetscFunctionBeginUser;
  HCALL(space = H5Screate_simple(3, dims, maxdims));
  HCALL(plist = H5Pcreate(H5P_DATASET_CREATE));
  HCALL(H5Pset_chunk(plist, 3, chunk));
  HCALL(*dset = H5Dcreate2(group, name, H5T_NATIVE_DOUBLE, space, H5P_DEFAULT, plist, H5P_DEFAULT));
  PetscCall(ResultWriteTextAttribute_Private(*dset, "units", unit));
  HCALL(H5Pclose(plist));
  HCALL(H5Sclose(space));
  PetscFunctionReturn(0);
}

static PetscErrorCode AppendRow3(hid_t dset, hsize_t row, hsize_t n, const double *values)
{
  const hsize_t dims[3] = {row + 1, n, 3}, start[3] = {row, 0, 0}, count[3] = {1, n, 3};
  hid_t         filespace, memspace;

  PetscFunctionBeginUser;
  HCALL(H5Dset_extent(dset, dims));
  HCALL(filespace = H5Dget_space(dset));
  HCALL(H5Sselect_hyperslab(filespace, H5S_SELECT_SET, start, NULL, count, NULL));
  HCALL(memspace = H5Screate_simple(3, count, NULL));
  HCALL(H5Dwrite(dset, H5T_NATIVE_DOUBLE, memspace, filespace, H5P_DEFAULT, values));
  HCALL(H5Sclose(memspace));
  HCALL(H5Sclose(filespace));
  HCALL(H5Dflush(dset));
  PetscFunctionReturn(0);
}

/* /species (DESIGN.md 4b): radius, count, bulk_volume_fraction; moments as attributes. */
static PetscErrorCode WriteSpecies(Result *r, const Case *c)
{
  const Psd *p = &c->psd;
  hid_t      g, space, dset;
  hsize_t    K = (hsize_t)p->K;
  long long  count[PSD_MAX_SPECIES];
  double     phi = p->phi;

  PetscFunctionBeginUser;
  HCALL(g = H5Gcreate2(r->file, "species", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT));
  PetscCall(WriteArray(g, "radius", K, p->radius, "m"));
  PetscCall(WriteArray(g, "number_fraction", K, p->number_fraction, "1"));
  PetscCall(WriteArray(g, "bulk_volume_fraction", K, p->bulk_volume_fraction, "1"));
  for (PetscInt j = 0; j < p->K; j++) count[j] = p->count[j];
  HCALL(space = H5Screate_simple(1, &K, NULL));
  HCALL(dset = H5Dcreate2(g, "count", H5T_NATIVE_LLONG, space, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT));
  HCALL(H5Dwrite(dset, H5T_NATIVE_LLONG, H5S_ALL, H5S_ALL, H5P_DEFAULT, count));
  PetscCall(ResultWriteTextAttribute_Private(dset, "units", "1"));
  HCALL(H5Dclose(dset));
  HCALL(H5Sclose(space));
  PetscCall(ResultWriteAttribute_Private(g, "M1", H5T_NATIVE_DOUBLE, &p->M1));
  PetscCall(ResultWriteAttribute_Private(g, "M2", H5T_NATIVE_DOUBLE, &p->M2));
  PetscCall(ResultWriteAttribute_Private(g, "M3", H5T_NATIVE_DOUBLE, &p->M3));
  PetscCall(ResultWriteAttribute_Private(g, "phi_rcp", H5T_NATIVE_DOUBLE, &p->phi_rcp));
  PetscCall(ResultWriteAttribute_Private(g, "volume_fraction", H5T_NATIVE_DOUBLE, &phi));
  PetscCall(ResultWriteTextAttribute_Private(g, "attribute_units", "M1: m, M2: m2, M3 and phi_rcp and volume_fraction: 1"));
  HCALL(H5Gclose(g));
  PetscFunctionReturn(0);
}

/* A one-dimensional attribute of n values. */
static PetscErrorCode WriteArrayAttribute(hid_t obj, const char *name, hid_t type, hsize_t n, const void *value)
{
  hid_t space, attr;

  PetscFunctionBeginUser;
  if (H5Aexists(obj, name) > 0) HCALL(H5Adelete(obj, name));
  HCALL(space = H5Screate_simple(1, &n, NULL));
  HCALL(attr = H5Acreate2(obj, name, type, space, H5P_DEFAULT, H5P_DEFAULT));
  HCALL(H5Awrite(attr, type, value));
  HCALL(H5Aclose(attr));
  HCALL(H5Sclose(space));
  PetscFunctionReturn(0);
}

/* The provenance of the result (solver/RESULT.md): who wrote it, with what, where and when. */
static PetscErrorCode WriteProvenance(hid_t file)
{
  Provenance p;
  char       now[32];

  PetscFunctionBeginUser;
  PetscCall(ProvenanceGet(&p));
  ProvenanceNow(now, sizeof(now));
  PetscCall(ResultWriteTextAttribute_Private(file, "solver_version", p.solver_version));
  PetscCall(ResultWriteTextAttribute_Private(file, "git_commit", p.git_commit));
  PetscCall(ResultWriteTextAttribute_Private(file, "build_flags", p.build_flags));
  PetscCall(ResultWriteTextAttribute_Private(file, "petsc_version", p.petsc));
  PetscCall(ResultWriteTextAttribute_Private(file, "hdf5_version", p.hdf5));
  PetscCall(ResultWriteTextAttribute_Private(file, "mpi_version", p.mpi));
  PetscCall(ResultWriteTextAttribute_Private(file, "host", p.host));
  PetscCall(ResultWriteTextAttribute_Private(file, "started_at", now));
  PetscCall(ResultWriteTextAttribute_Private(file, "ended_at", "")); // written by ResultFinish
  PetscFunctionReturn(0);
}

/* /lattice: its nodes, spacing, step and physics in lattice units. */
static PetscErrorCode WriteLattice(hid_t file, const Case *c)
{
  const long long n[3]  = {c->nx, c->ny, c->nz};
  const char     *nn[3] = {"nx", "ny", "nz"};
  hid_t           lattice;

  PetscFunctionBeginUser;
  HCALL(lattice = H5Gcreate2(file, "lattice", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT));
  for (int e = 0; e < 3; e++) PetscCall(ResultWriteAttribute_Private(lattice, nn[e], H5T_NATIVE_LLONG, &n[e]));
  PetscCall(ResultWriteAttribute_Private(lattice, "dx", H5T_NATIVE_DOUBLE, &c->dx));
  PetscCall(ResultWriteAttribute_Private(lattice, "dt", H5T_NATIVE_DOUBLE, &c->dt));
  PetscCall(ResultWriteAttribute_Private(lattice, "tau", H5T_NATIVE_DOUBLE, &c->tau));
  PetscCall(ResultWriteAttribute_Private(lattice, "viscosity", H5T_NATIVE_DOUBLE, &c->nu));
  PetscCall(ResultWriteAttribute_Private(lattice, "force", H5T_NATIVE_DOUBLE, &c->force));
  HCALL(H5Gclose(lattice));
  PetscFunctionReturn(0);
}

/* /snapshots, empty: its step and, as the scene has them, the particles' datasets (id, species
   and radius written by the first snapshot) and the fluid's fields. */
static PetscErrorCode CreateSnapshots(Result *r, const Case *c)
{
  hid_t g;

  PetscFunctionBeginUser;
  HCALL(g = H5Gcreate2(r->file, "snapshots", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT));
  PetscCall(CreateGrowing(g, "step", H5T_NATIVE_LLONG, 0, "1", &r->snap_step));
  if (r->particles) {
    hid_t   pg, space, dset;
    hsize_t N = (hsize_t)c->psd.N;
    r->snap_n = N;
    HCALL(pg = H5Gcreate2(g, "particles", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT));
    for (int k = 0; k < 3; k++) {
      HCALL(space = H5Screate_simple(1, &N, NULL));
      HCALL(dset = H5Dcreate2(pg, k == 0 ? "id" : k == 1 ? "species" : "radius", k < 2 ? H5T_NATIVE_LLONG : H5T_NATIVE_DOUBLE, space, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT));
      PetscCall(ResultWriteTextAttribute_Private(dset, "units", k < 2 ? "1" : "m"));
      HCALL(H5Dclose(dset));
      HCALL(H5Sclose(space));
    }
    PetscCall(CreateGrowing3(pg, "position", N, "m", &dset));
    HCALL(H5Dclose(dset));
    PetscCall(CreateGrowing3(pg, "velocity", N, "m s-1", &dset));
    HCALL(H5Dclose(dset));
    PetscCall(CreateGrowing3(pg, "angular_velocity", N, "s-1", &dset));
    HCALL(H5Dclose(dset));
    HCALL(H5Gclose(pg));
  }
  if (r->fluid) { // fields of every node of the lattice, one chunk a snapshot
    const hsize_t vec[4] = {(hsize_t)r->nz, (hsize_t)r->ny, (hsize_t)r->nx, 3};
    hid_t         fg;
    HCALL(fg = H5Gcreate2(g, "fields", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT));
    PetscCall(CreateGrowingChunked(fg, "velocity", 5, vec, 1, "m s-1", &r->snap_velocity));
    PetscCall(CreateGrowingChunked(fg, "density", 4, vec, 1, "kg m-3", &r->snap_density));
    HCALL(H5Gclose(fg));
    r->fields = PETSC_TRUE;
  }
  HCALL(H5Gclose(g));
  PetscFunctionReturn(0);
}

static PetscErrorCode WriteLayout(Result *r, const Case *c, PetscMPIInt size)
{
  hid_t       series;
  char       *yaml;
  const int   ranks = size;

  PetscFunctionBeginUser;
  PetscCall(ResultWriteTextAttribute_Private(r->file, "format", RESULT_FORMAT));
  PetscCall(WriteProvenance(r->file));
  PetscCall(CaseResolvedYAML(c, &yaml));
  PetscCall(ResultWriteTextAttribute_Private(r->file, "case", yaml));
  PetscCall(PetscFree(yaml));
  PetscCall(ResultWriteTextAttribute_Private(r->file, "status", "running"));
  PetscCall(ResultWriteTextAttribute_Private(r->file, "message", ""));
  PetscCall(ResultWriteAttribute_Private(r->file, "ranks", H5T_NATIVE_INT, &ranks));
  {
    const long long grid[3] = {c->split[0], c->split[1], c->split[2]};
    PetscCall(WriteArrayAttribute(r->file, "process_grid", H5T_NATIVE_LLONG, 3, grid));
  }

  PetscCall(WriteLattice(r->file, c));

  HCALL(series = H5Gcreate2(r->file, "series", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT));
  PetscCall(CreateGrowing(series, "step", H5T_NATIVE_LLONG, 0, "1", &r->step));
  for (int k = 0; k < SERIES_N; k++) {
    if (r->has_series[k]) PetscCall(CreateGrowing(series, SERIES_NAME[k], H5T_NATIVE_DOUBLE, 0, SERIES_UNIT[k], &r->series[k]));
  }
  if (r->particles) {
    for (int k = 0; k < PSERIES_N; k++)
      if (r->has_pseries[k]) PetscCall(CreateGrowing(series, PSERIES_NAME[k], H5T_NATIVE_DOUBLE, 0, PSERIES_UNIT[k], &r->pseries[k]));
    PetscCall(CreateDispersion(r, c, series));
  }
  HCALL(H5Gclose(series));
  PetscCall(CreateProfiles(r, c));
  if (r->particles) PetscCall(WriteSpecies(r, c));
  if (c->snapshot_interval > 0) PetscCall(CreateSnapshots(r, c)); // made now: in SWMR mode datasets may grow, but none may be created
  PetscFunctionReturn(0);
}

/* The XDMF file beside the result (result.h5 -> result.xdmf), for ParaView; written from the
   first snapshot on. */
static PetscErrorCode SetUpXdmf(Result *r)
{
  char        path[PETSC_MAX_PATH_LEN], *dot;
  const char *base = strrchr(r->path, '/');
  XdmfLayout  l;

  PetscFunctionBeginUser;
  PetscCall(PetscStrncpy(path, r->path, sizeof(path)));
  dot = strrchr(path, '.');
  if (dot && !strchr(dot, '/')) *dot = 0;
  PetscCall(PetscStrlcat(path, ".xdmf", sizeof(path)));
  l = (XdmfLayout){r->fields ? r->nx : 0, r->ny, r->nz, r->dx, (0.5 - r->lattice_offset) * r->dx, (PetscInt)r->snap_n};
  PetscCall(XdmfSetUp(&r->xdmf, path, base ? base + 1 : r->path, &l));
  PetscFunctionReturn(0);
}

PetscErrorCode ResultAppendFields(Result *r, const PetscReal velocity[], const PetscReal density[])
{
  PetscFunctionBeginUser;
  if (r->rank) PetscFunctionReturn(0);
  PetscCall(PetscLogEventBegin(LOG_OUTPUT, 0, 0, 0, 0));
  PetscCall(AppendRowN(r->snap_velocity, r->snap_rows, velocity));
  PetscCall(AppendRowN(r->snap_density, r->snap_rows, density));
  PetscCall(PetscLogEventEnd(LOG_OUTPUT, 0, 0, 0, 0));
  PetscFunctionReturn(0);
}

PetscErrorCode ResultCommitSnapshot(Result *r, PetscInt step)
{
  const long long s = step;

  PetscFunctionBeginUser;
  if (r->rank) PetscFunctionReturn(0);
  PetscCall(PetscLogEventBegin(LOG_OUTPUT, 0, 0, 0, 0));
  PetscCall(AppendRow(r->snap_step, H5T_NATIVE_LLONG, r->snap_rows, 0, &s)); // step last: the snapshot is whole
  r->snap_rows++;
  PetscCall(XdmfAppend(&r->xdmf, step * r->dt)); // once the snapshot is whole in the result file
  PetscCall(PetscLogEventEnd(LOG_OUTPUT, 0, 0, 0, 0));
  PetscFunctionReturn(0);
}

/* Rows of an earlier result file up to a step, kept for a restart. */
typedef struct {
  hsize_t    rows, profile_rows, bins;
  long long *step, *profile_step;
  double    *series[SERIES_N], *velocity;
  /* dry scenes: particle series, C_j, C, C_sigma; phi and phi_j profiles */
  double    *pseries[PSERIES_N], *cj, *c, *csigma, *phi, *phi_j;
  hsize_t    species, bins_dry;
} KeptRows;

static herr_t ReadWhole(hid_t file, const char *name, hid_t type, hsize_t *n, void **data, size_t size)
{
  hid_t    dset, space;
  hsize_t  dims[H5S_MAX_RANK] = {0};
  hssize_t points;

  dset = H5Dopen2(file, name, H5P_DEFAULT);
  if (dset < 0) return -1;
  space  = H5Dget_space(dset);
  points = H5Sget_simple_extent_npoints(space);
  H5Sget_simple_extent_dims(space, dims, NULL);
  H5Sclose(space);
  *n    = dims[0];
  *data = malloc(((size_t)(points > 0 ? points : 0) + 1) * size);
  if (H5Dread(dset, type, H5S_ALL, H5S_ALL, H5P_DEFAULT, *data) < 0) {
    H5Dclose(dset);
    return -1;
  }
  return H5Dclose(dset);
}

/* The rows an uninterrupted run would have by `step`: on the interval and not after it (a
   stopped run also wrote a row at its last step, which a continued run does not have). */
static void KeepOnInterval(const long long *steps, hsize_t *rows, PetscInt step, PetscInt interval)
{
  while (*rows > 0 && (steps[*rows - 1] > step || steps[*rows - 1] % interval)) (*rows)--;
}

/* Read the rows of the result being continued whose step is at most `step` (a row counts once
   its step is there; a partial row of a killed run is dropped). Readable after any kill:
   the file is opened as an SWMR reader. */
static PetscBool KeepRows(const Result *r, const Case *cs, PetscInt step, KeptRows *k)
{
  hid_t   fapl, file;
  hsize_t n;
  herr_t  err = 0;

  PetscMemzero(k, sizeof(*k));
  k->species  = (hsize_t)cs->psd.K;
  k->bins_dry = (hsize_t)cs->profile_bins;
  fapl = H5Pcreate(H5P_FILE_ACCESS);
  H5Pset_libver_bounds(fapl, H5F_LIBVER_LATEST, H5F_LIBVER_LATEST);
  H5E_BEGIN_TRY
  {
    file = H5Fopen(r->path, H5F_ACC_RDONLY | H5F_ACC_SWMR_READ, fapl);
    if (file >= 0) {
      err |= ReadWhole(file, "series/step", H5T_NATIVE_LLONG, &k->rows, (void **)&k->step, sizeof(long long));
      if (err) k->rows = 0;
      KeepOnInterval(k->step, &k->rows, step, r->series_interval);
      for (int c = 0; c < SERIES_N && !err; c++) {
        char name[64];
        if (!r->has_series[c]) continue;
        snprintf(name, sizeof(name), "series/%s", SERIES_NAME[c]);
        err |= ReadWhole(file, name, H5T_NATIVE_DOUBLE, &n, (void **)&k->series[c], sizeof(double));
        if (n < k->rows) k->rows = n;
      }
      if (r->particles) { // the particle series and the dispersion rows (written before their step)
        for (int c = 0; c < PSERIES_N + 3 && !err; c++) {
          char     name[64];
          double **to = c < PSERIES_N ? &k->pseries[c] : c == PSERIES_N ? &k->cj : c == PSERIES_N + 1 ? &k->c : &k->csigma;
          if (c == PSERIES_N + 2 && k->species < 2) continue; // C_sigma needs two species
          if (c < PSERIES_N && !r->has_pseries[c]) continue;
          snprintf(name, sizeof(name), "series/%s", c < PSERIES_N ? PSERIES_NAME[c] : c == PSERIES_N ? "C_j" : c == PSERIES_N + 1 ? "C" : "C_sigma");
          err |= ReadWhole(file, name, H5T_NATIVE_DOUBLE, &n, (void **)to, sizeof(double));
          if (n < k->rows) k->rows = n;
        }
      }
      err |= ReadWhole(file, "profiles/step", H5T_NATIVE_LLONG, &k->profile_rows, (void **)&k->profile_step, sizeof(long long));
      if (err) k->profile_rows = 0;
      KeepOnInterval(k->profile_step, &k->profile_rows, step, r->profile_interval);
      if (r->particles) {
        err |= ReadWhole(file, "profiles/phi", H5T_NATIVE_DOUBLE, &n, (void **)&k->phi, sizeof(double));
        if (n < k->profile_rows) k->profile_rows = n;
        err |= ReadWhole(file, "profiles/phi_j", H5T_NATIVE_DOUBLE, &n, (void **)&k->phi_j, sizeof(double));
        if (n < k->profile_rows) k->profile_rows = n;
      }
      if (r->fluid) err |= ReadWhole(file, "profiles/velocity", H5T_NATIVE_DOUBLE, &n, (void **)&k->velocity, sizeof(double));
      if (n < k->profile_rows) k->profile_rows = n;
      H5Fclose(file);
    }
  }
  H5E_END_TRY;
  H5Pclose(fapl);
  return file >= 0 && err >= 0 ? PETSC_TRUE : PETSC_FALSE;
}

static void FreeKept(KeptRows *k)
{
  free(k->step);
  free(k->profile_step);
  free(k->velocity);
  for (int c = 0; c < SERIES_N; c++) free(k->series[c]);
  for (int c = 0; c < PSERIES_N; c++) free(k->pseries[c]);
  free(k->cj);
  free(k->c);
  free(k->csigma);
  free(k->phi);
  free(k->phi_j);
}

/* Row `row` of a dataset of rank dimensions (count: 1, then the others' lengths) into to. */
static PetscErrorCode ReadRow(hid_t dset, hsize_t row, int rank, const hsize_t count[], double *to)
{
  const hsize_t start[5] = {row};
  hid_t         fs, ms;

  PetscFunctionBeginUser;
  HCALL(fs = H5Dget_space(dset));
  HCALL(H5Sselect_hyperslab(fs, H5S_SELECT_SET, start, NULL, count, NULL));
  HCALL(ms = H5Screate_simple(rank, count, NULL));
  HCALL(H5Dread(dset, H5T_NATIVE_DOUBLE, ms, fs, H5P_DEFAULT, to));
  HCALL(H5Sclose(ms));
  HCALL(H5Sclose(fs));
  PetscFunctionReturn(0);
}

/* The snapshots of the run being continued, up to `step` and on the interval, copied one at a
   time (fields and particles, as the scene has them) from the old file, still in place. */
static PetscErrorCode CopySnapshots(Result *r, PetscInt step, PetscInt interval)
{
  const size_t  n = (size_t)r->nx * r->ny * r->nz;
  const hsize_t N = r->snap_n;
  hid_t         fapl, file, fset[2] = {-1, -1}, pset[3] = {-1, -1, -1};
  hsize_t       rows = 0, m;
  long long    *steps = NULL, *id = NULL, *species = NULL;
  PetscReal    *u = NULL, *rho = NULL, *radius = NULL, *x = NULL, *v = NULL, *w = NULL;
  PetscInt64   *id64 = NULL;
  PetscInt     *sp = NULL;

  PetscFunctionBeginUser;
  HCALL(fapl = H5Pcreate(H5P_FILE_ACCESS));
  HCALL(H5Pset_libver_bounds(fapl, H5F_LIBVER_LATEST, H5F_LIBVER_LATEST));
  HCALL(file = H5Fopen(r->path, H5F_ACC_RDONLY | H5F_ACC_SWMR_READ, fapl));
  HCALL(H5Pclose(fapl));
  if (H5Lexists(file, "snapshots", H5P_DEFAULT) <= 0 || (r->fields && H5Lexists(file, "snapshots/fields", H5P_DEFAULT) <= 0) || (N && H5Lexists(file, "snapshots/particles", H5P_DEFAULT) <= 0)) { // the earlier run took none
    HCALL(H5Fclose(file));
    PetscFunctionReturn(0);
  }
  HCALL(ReadWhole(file, "snapshots/step", H5T_NATIVE_LLONG, &rows, (void **)&steps, sizeof(long long)));
  if (r->fields) {
    HCALL(fset[0] = H5Dopen2(file, "snapshots/fields/velocity", H5P_DEFAULT));
    HCALL(fset[1] = H5Dopen2(file, "snapshots/fields/density", H5P_DEFAULT));
    PetscCall(PetscMalloc2(3 * n, &u, n, &rho));
  }
  if (N) {
    if (rows) {
      HCALL(ReadWhole(file, "snapshots/particles/id", H5T_NATIVE_LLONG, &m, (void **)&id, sizeof(long long)));
      PetscCheck(m == N, PETSC_COMM_SELF, PETSC_ERR_FILE_UNEXPECTED, "%s: snapshots of %llu particles, the case has %llu", r->path, (unsigned long long)m, (unsigned long long)N);
      HCALL(ReadWhole(file, "snapshots/particles/species", H5T_NATIVE_LLONG, &m, (void **)&species, sizeof(long long)));
      HCALL(ReadWhole(file, "snapshots/particles/radius", H5T_NATIVE_DOUBLE, &m, (void **)&radius, sizeof(double)));
    }
    HCALL(pset[0] = H5Dopen2(file, "snapshots/particles/position", H5P_DEFAULT));
    HCALL(pset[1] = H5Dopen2(file, "snapshots/particles/velocity", H5P_DEFAULT));
    HCALL(pset[2] = H5Dopen2(file, "snapshots/particles/angular_velocity", H5P_DEFAULT));
    PetscCall(PetscMalloc5(3 * N + 1, &x, 3 * N + 1, &v, 3 * N + 1, &w, N + 1, &id64, N + 1, &sp));
    for (hsize_t i = 0; i < N && rows; i++) {
      id64[i] = id[i];
      sp[i]   = (PetscInt)species[i];
    }
  }
  for (hsize_t i = 0; i < rows; i++) {
    const hsize_t field[5] = {1, (hsize_t)r->nz, (hsize_t)r->ny, (hsize_t)r->nx, 3}, vector[3] = {1, N, 3};
    if (steps[i] > step || steps[i] % interval) continue;
    for (int k = 0; k < 2 && r->fields; k++) PetscCall(ReadRow(fset[k], i, k ? 4 : 5, field, k ? rho : u));
    for (int k = 0; k < 3 && N; k++) PetscCall(ReadRow(pset[k], i, 3, vector, k == 0 ? x : k == 1 ? v : w));
    if (r->fields) PetscCall(ResultAppendFields(r, u, rho));
    if (N) PetscCall(ResultAppendSnapshot(r, (PetscInt)N, id64, radius, sp, x, v, w));
    PetscCall(ResultCommitSnapshot(r, (PetscInt)steps[i]));
  }
  if (r->fields) PetscCall(PetscFree2(u, rho));
  if (N) PetscCall(PetscFree5(x, v, w, id64, sp));
  free(steps);
  free(id);
  free(species);
  free(radius);
  for (int k = 0; k < 2; k++)
    if (fset[k] >= 0) HCALL(H5Dclose(fset[k]));
  for (int k = 0; k < 3; k++)
    if (pset[k] >= 0) HCALL(H5Dclose(pset[k]));
  HCALL(H5Fclose(file));
  PetscFunctionReturn(0);
}

static PetscErrorCode AppendKept(Result *r, const KeptRows *k)
{
  SeriesRow row;

  PetscFunctionBeginUser;
  for (hsize_t i = 0; i < k->rows; i++) {
    row.step = (PetscInt)k->step[i];
    for (int c = 0; c < SERIES_N; c++) row.value[c] = r->has_series[c] ? k->series[c][i] : 0;
    if (r->particles) {
      PetscReal v[PSERIES_N];
      for (int c = 0; c < PSERIES_N; c++) v[c] = r->has_pseries[c] ? k->pseries[c][i] : 0;
      PetscCall(ResultAppendParticleSeries(r, v));
      PetscCall(ResultAppendDispersion(r, k->cj + i * k->species, k->c[i], k->species >= 2 ? k->csigma[i] : 0));
    }
    PetscCall(ResultAppendSeries(r, &row));
  }
  for (hsize_t i = 0; i < k->profile_rows; i++) {
    if (r->particles) PetscCall(ResultAppendParticleProfile(r, (PetscInt)k->profile_step[i], k->phi + i * k->bins_dry, k->phi_j + i * k->bins_dry * k->species));
    if (r->fluid) PetscCall(ResultAppendProfile(r, (PetscInt)k->profile_step[i], k->velocity + i * r->bins));
  }
  PetscFunctionReturn(0);
}

/* A new result file, or with restart_step >= 0 the result file of the run being continued,
   rewritten with its rows up to that step (into a new file renamed over the old one, so the
   old one stays whole until the new one is). *created says whether it worked. */
PetscErrorCode ResultCreate(MPI_Comm comm, const Case *c, PetscInt restart_step, Result *r, PetscBool *created)
{
  PetscMPIInt size;
  int         ok = 1;
  KeptRows    kept;
  char        tmp[PETSC_MAX_PATH_LEN + 8];

  PetscFunctionBeginUser;
  PetscCall(PetscMemzero(r, sizeof(*r)));
  r->xdmf.fd = -1; // no XDMF file until rank 0 sets it up
  PetscCallMPI(MPI_Comm_rank(comm, &r->rank));
  PetscCallMPI(MPI_Comm_size(comm, &size));
  PetscCall(PetscStrncpy(r->path, c->output_file, sizeof(r->path)));
  r->fluid            = c->has_fluid;
  r->particles        = c->has_particles;
  r->series_interval  = c->series_interval;
  r->profile_interval = c->profile_interval;
  r->nx               = c->nx;
  r->ny               = c->ny_lattice; // fields cover the whole lattice
  r->lattice_offset   = c->lattice_offset;
  r->nz               = c->nz;
  r->dx               = c->dx;
  r->dt               = c->dt;
  for (int k = 0; k < SERIES_N; k++) {
    r->has_series[k] = (PetscBool) !((k == SERIES_RE_C || k == SERIES_ETA_S) && !CaseHasForce(c)); // Re_c (2.14) and eta_s divide by G
    if (!r->fluid) r->has_series[k] = (PetscBool)(k == SERIES_TIME || k == SERIES_WALL_TIME);    // no fluid
  }
  for (int k = 0; k < PSERIES_N; k++) r->has_pseries[k] = (PetscBool)(r->fluid || k < PSERIES_HYDRO_FORCE_X); // the fluid's force needs a fluid
  PetscCall(PetscSNPrintf(tmp, sizeof(tmp), "%s%s", r->path, restart_step >= 0 ? ".restart" : ".new"));
  if (!r->rank) {
    hid_t fapl;
    if (restart_step >= 0) ok = KeepRows(r, c, restart_step, &kept);
    HCALL(fapl = H5Pcreate(H5P_FILE_ACCESS));
    HCALL(H5Pset_libver_bounds(fapl, H5F_LIBVER_LATEST, H5F_LIBVER_LATEST)); // needed for SWMR
    if (ok) {
      H5E_BEGIN_TRY { r->file = H5Fcreate(tmp, H5F_ACC_TRUNC, H5P_DEFAULT, fapl); }
      H5E_END_TRY;
      ok = r->file >= 0;
    }
    HCALL(H5Pclose(fapl));
    if (ok) {
      PetscCall(WriteLayout(r, c, size));
      PetscCall(SetUpXdmf(r));
      if (restart_step >= 0) {
        PetscCall(AppendKept(r, &kept));
        if (r->fields || r->snap_n) PetscCall(CopySnapshots(r, restart_step, c->snapshot_interval));
      }
      /* Only a file in SWMR mode with its whole layout takes the result's name: a kill at any
         moment leaves either the earlier file or one every reader can open. */
      HCALL(H5Fstart_swmr_write(r->file));
      ok = !rename(tmp, r->path);
      if (!ok) {
        HCALL(H5Fclose(r->file));
        (void)unlink(tmp);
      }
    }
    if (restart_step >= 0) FreeKept(&kept);
  }
  PetscCallMPI(MPI_Bcast(&ok, 1, MPI_INT, 0, comm));
  *created = ok ? PETSC_TRUE : PETSC_FALSE;
  PetscFunctionReturn(0);
}

PetscErrorCode ResultAppendSeries(Result *r, const SeriesRow *row)
{
  const long long step = row->step;

  PetscFunctionBeginUser;
  if (r->rank) PetscFunctionReturn(0);
  PetscCall(PetscLogEventBegin(LOG_OUTPUT, 0, 0, 0, 0));
  for (int k = 0; k < SERIES_N; k++)
    if (r->has_series[k]) PetscCall(AppendRow(r->series[k], H5T_NATIVE_DOUBLE, r->rows, 0, &row->value[k]));
  PetscCall(AppendRow(r->step, H5T_NATIVE_LLONG, r->rows, 0, &step)); // step last: a row counts once its step is there
  r->rows++;
  PetscCall(PetscLogEventEnd(LOG_OUTPUT, 0, 0, 0, 0));
  PetscFunctionReturn(0);
}

PetscErrorCode ResultAppendProfile(Result *r, PetscInt step, const PetscReal velocity[])
{
  const long long s = step;

  PetscFunctionBeginUser;
  if (r->rank) PetscFunctionReturn(0);
  PetscCall(PetscLogEventBegin(LOG_OUTPUT, 0, 0, 0, 0));
  PetscCall(AppendRow(r->profile_velocity, H5T_NATIVE_DOUBLE, r->profile_rows, r->bins, velocity));
  PetscCall(AppendRow(r->profile_step, H5T_NATIVE_LLONG, r->profile_rows, 0, &s));
  r->profile_rows++;
  PetscCall(PetscLogEventEnd(LOG_OUTPUT, 0, 0, 0, 0));
  PetscFunctionReturn(0);
}

PetscErrorCode ResultAppendParticleSeries(Result *r, const PetscReal values[PSERIES_N])
{
  PetscFunctionBeginUser;
  if (r->rank) PetscFunctionReturn(0);
  PetscCall(PetscLogEventBegin(LOG_OUTPUT, 0, 0, 0, 0));
  for (int k = 0; k < PSERIES_N; k++)
    if (r->has_pseries[k]) PetscCall(AppendRow(r->pseries[k], H5T_NATIVE_DOUBLE, r->rows, 0, &values[k]));
  PetscCall(PetscLogEventEnd(LOG_OUTPUT, 0, 0, 0, 0));
  PetscFunctionReturn(0);
}

PetscErrorCode ResultAppendSnapshot(Result *r, PetscInt n, const PetscInt64 id[], const PetscReal radius[], const PetscInt species[], const PetscReal x[], const PetscReal v[], const PetscReal w[])
{
  PetscFunctionBeginUser;
  if (r->rank) PetscFunctionReturn(0);
  PetscCall(PetscLogEventBegin(LOG_OUTPUT, 0, 0, 0, 0));
  if (!r->snap_x) { // the layout is made by the first snapshot, in SWMR mode only datasets may grow
    hid_t      g, pg, space, dset;
    hsize_t    N = (hsize_t)n;
    long long *buf;
    PetscCall(PetscMalloc1(n + 1, &buf));
    HCALL(g = H5Gopen2(r->file, "snapshots", H5P_DEFAULT));
    HCALL(pg = H5Gopen2(g, "particles", H5P_DEFAULT));
    for (int k = 0; k < 2; k++) {
      for (PetscInt i = 0; i < n; i++) buf[i] = k ? species[i] : id[i];
      HCALL(space = H5Screate_simple(1, &N, NULL));
      HCALL(dset = H5Dopen2(pg, k ? "species" : "id", H5P_DEFAULT));
      HCALL(H5Dwrite(dset, H5T_NATIVE_LLONG, H5S_ALL, H5S_ALL, H5P_DEFAULT, buf));
      HCALL(H5Dflush(dset)); // on disk before the first snapshot's step, as its rows
      HCALL(H5Dclose(dset));
      HCALL(H5Sclose(space));
    }
    HCALL(dset = H5Dopen2(pg, "radius", H5P_DEFAULT));
    HCALL(H5Dwrite(dset, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, radius));
    HCALL(H5Dflush(dset));
    HCALL(H5Dclose(dset));
    HCALL(r->snap_x = H5Dopen2(pg, "position", H5P_DEFAULT));
    HCALL(r->snap_v = H5Dopen2(pg, "velocity", H5P_DEFAULT));
    HCALL(r->snap_w = H5Dopen2(pg, "angular_velocity", H5P_DEFAULT));
    HCALL(H5Gclose(pg));
    HCALL(H5Gclose(g));
    PetscCall(PetscFree(buf));
  }
  PetscCheck((hsize_t)n == r->snap_n, PETSC_COMM_SELF, PETSC_ERR_PLIB, "snapshot of %" PetscInt_FMT " particles, %llu expected", n, (unsigned long long)r->snap_n);
  PetscCall(AppendRow3(r->snap_x, r->snap_rows, r->snap_n, x));
  PetscCall(AppendRow3(r->snap_v, r->snap_rows, r->snap_n, v));
  PetscCall(AppendRow3(r->snap_w, r->snap_rows, r->snap_n, w));
  PetscCall(PetscLogEventEnd(LOG_OUTPUT, 0, 0, 0, 0));
  PetscFunctionReturn(0);
}

/* The final status, message and timing, written in the SWMR session before the file closes. */
PetscErrorCode ResultFinish(Result *r, const char *status, const char *message, const ResultTiming *t)
{
  hid_t timing;

  PetscFunctionBeginUser;
  if (r->rank) PetscFunctionReturn(0);
  for (int k = 0; k < SERIES_N; k++)
    if (r->has_series[k]) HCALL(H5Dclose(r->series[k]));
  HCALL(H5Dclose(r->step));
  HCALL(H5Dclose(r->profile_step));
  if (r->particles) {
    for (int k = 0; k < PSERIES_N; k++)
      if (r->has_pseries[k]) HCALL(H5Dclose(r->pseries[k]));
    HCALL(H5Dclose(r->cj));
    HCALL(H5Dclose(r->c));
    if (r->species >= 2) HCALL(H5Dclose(r->csigma));
    HCALL(H5Dclose(r->phi));
    HCALL(H5Dclose(r->phi_j));
    if (r->snap_x) {
      HCALL(H5Dclose(r->snap_x));
      HCALL(H5Dclose(r->snap_v));
      HCALL(H5Dclose(r->snap_w));
    }
  }
  if (r->fluid) HCALL(H5Dclose(r->profile_velocity));
  if (r->fields) {
    HCALL(H5Dclose(r->snap_velocity));
    HCALL(H5Dclose(r->snap_density));
  }
  if (r->snap_step) HCALL(H5Dclose(r->snap_step));
  PetscCall(XdmfClose(&r->xdmf));
  /* Still in SWMR mode: a file reopened for writing without it would be marked open for write on
     disk until closed, and a kill in between would leave a result no reader opens (h5clear). */
  PetscCall(ResultWriteTextAttribute_Private(r->file, "status", status));
  PetscCall(ResultWriteTextAttribute_Private(r->file, "message", message));
  {
    char now[32];
    ProvenanceNow(now, sizeof(now));
    PetscCall(ResultWriteTextAttribute_Private(r->file, "ended_at", now));
  }
  HCALL(timing = H5Gcreate2(r->file, "timing", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT)); // a new file each run, restarts too
  PetscCall(ResultWriteAttribute_Private(timing, "collide_stream", H5T_NATIVE_DOUBLE, &t->collide_stream));
  PetscCall(ResultWriteAttribute_Private(timing, "halo", H5T_NATIVE_DOUBLE, &t->halo));
  PetscCall(ResultWriteAttribute_Private(timing, "diagnostics", H5T_NATIVE_DOUBLE, &t->diagnostics));
  PetscCall(ResultWriteAttribute_Private(timing, "output", H5T_NATIVE_DOUBLE, &t->output));
  PetscCall(ResultWriteAttribute_Private(timing, "total", H5T_NATIVE_DOUBLE, &t->total));
  PetscCall(ResultWriteAttribute_Private(timing, "mlups", H5T_NATIVE_DOUBLE, &t->mlups));
  if (r->fluid && r->particles) {
    PetscCall(ResultWriteAttribute_Private(timing, "psm_coverage", H5T_NATIVE_DOUBLE, &t->psm_coverage));
    PetscCall(ResultWriteAttribute_Private(timing, "psm_collide", H5T_NATIVE_DOUBLE, &t->psm_collide));
    PetscCall(ResultWriteAttribute_Private(timing, "psm_forces", H5T_NATIVE_DOUBLE, &t->psm_forces));
    PetscCall(ResultWriteAttribute_Private(timing, "psm_coverage_reused", H5T_NATIVE_DOUBLE, &t->psm_coverage_reused));
  }
  if (r->particles) {
    PetscCall(ResultWriteAttribute_Private(timing, "dem_force", H5T_NATIVE_DOUBLE, &t->dem_force));
    PetscCall(ResultWriteAttribute_Private(timing, "dem_exchange", H5T_NATIVE_DOUBLE, &t->dem_exchange));
    PetscCall(ResultWriteAttribute_Private(timing, "packing", H5T_NATIVE_DOUBLE, &t->packing));
    PetscCall(ResultWriteAttribute_Private(timing, "particle_steps_per_second", H5T_NATIVE_DOUBLE, &t->particle_steps_per_second));
  }
  {
    const char *name[5]  = {"fluid_messages", "fluid_bytes", "particle_messages", "particle_bytes", "reductions"};
    const double value[5] = {t->fluid_messages, t->fluid_bytes, t->particle_messages, t->particle_bytes, t->reductions};
    for (int k = 0; k < 5; k++) PetscCall(ResultWriteAttribute_Private(timing, name[k], H5T_NATIVE_DOUBLE, &value[k]));
  }
  PetscCall(ResultWriteTextAttribute_Private(timing, "attribute_units", "s, but mlups: 1e6 lattice node updates per s, particle_steps_per_second: s-1, psm_coverage_reused: a fraction, fluid_messages .. reductions: per step, of the rank that sent the most"));
  HCALL(H5Gclose(timing));
  HCALL(H5Fclose(r->file));
  PetscFunctionReturn(0);
}
