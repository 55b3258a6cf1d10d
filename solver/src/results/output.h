/* output.h: the result file (DESIGN.md 4b; its layout: solver/RESULT.md).

   ResultCreate makes it (or a restart takes the old one up to its checkpoint); the row writers
   append and flush; rank 0 writes, in HDF5's single-writer/multiple-reader mode, so readers may
   open it while the run goes on and a killed run leaves every flushed row readable. */

#ifndef LBDEM_OUTPUT_H
#define LBDEM_OUTPUT_H

#include <hdf5.h>
#include "../case/case.h" // the result keeps the case it ran (its resolved YAML)
#include "diagnostics.h"
#include "xdmf.h"

#define RESULT_FORMAT "lbdem-result/1"

/* Particle series of a dry scene (solver/RESULT.md "particles"), beside step, time and wall_time. */
typedef enum {
  PSERIES_MAX_OVERLAP,
  PSERIES_CONTACTS,
  PSERIES_KINETIC_ENERGY,
  PSERIES_ROTATIONAL_ENERGY,
  PSERIES_ELASTIC_ENERGY,
  PSERIES_TOTAL_ENERGY,
  PSERIES_MOMENTUM_X,
  PSERIES_MOMENTUM_Y,
  PSERIES_MOMENTUM_Z,
  PSERIES_PARTICLES_OUTSIDE,
  PSERIES_HYDRO_FORCE_X, // suspensions: the fluid's force on all particles (2.11)
  PSERIES_HYDRO_FORCE_Y,
  PSERIES_HYDRO_FORCE_Z,
  PSERIES_N
} ParticleSeriesColumn;

typedef struct {
  PetscMPIInt rank;
  PetscBool   fluid, particles; // what the scene has (a dry scene: particles alone)
  hid_t       pseries[PSERIES_N];
  PetscBool   has_pseries[PSERIES_N];
  hid_t       snap_step, snap_x, snap_v, snap_w;
  hsize_t     snap_rows, snap_n;
  char        path[PETSC_MAX_PATH_LEN];
  hid_t       file;
  hid_t       step, series[SERIES_N];
  PetscBool   has_series[SERIES_N];
  hid_t       profile_step, profile_velocity;
  hsize_t     rows, profile_rows, bins;
  PetscInt    series_interval, profile_interval;
  /* particle scenes: dispersion and segregation (3.1)-(3.3), solid fraction profiles */
  hsize_t     species;
  hid_t       cj, c, csigma; // csigma only with two species or more
  hid_t       phi, phi_j;
  /* snapshots: fluid fields, and the XDMF file beside the result */
  PetscBool   fields;
  hid_t       snap_velocity, snap_density;
  Xdmf        xdmf;
  PetscInt    nx, ny, nz;
  PetscReal   dx, dt;
  PetscReal   lattice_offset; // the channel's y = 0 in lattice rows (rough walls with fluid)
} Result;

typedef struct {
  PetscReal collide_stream, halo, diagnostics, output, total, mlups;
  PetscReal dem_force, dem_exchange, packing, particle_steps_per_second; // particle scenes
  PetscReal psm_coverage, psm_collide, psm_forces, psm_coverage_reused;   // suspensions
  /* per step, of the rank that sent the most: messages and bytes to other ranks, reductions */
  PetscReal fluid_messages, fluid_bytes, particle_messages, particle_bytes, reductions;
} ResultTiming;

PetscErrorCode ResultCreate(MPI_Comm, const Case *, PetscInt restart_step, Result *, PetscBool *created);
PetscErrorCode ResultAppendSeries(Result *, const SeriesRow *);
PetscErrorCode ResultAppendProfile(Result *, PetscInt step, const PetscReal velocity[]);
/* Particle scenes: one row of particle series, written before ResultAppendSeries for the same
   row (the step is written last, so a row counts once it is whole). */
PetscErrorCode ResultAppendParticleSeries(Result *, const PetscReal values[PSERIES_N]);
/* Particle scenes: C_j (K), C and C_Sigma of the row (before ResultAppendSeries), and a profile
   row of phi (bins) and phi_j (K x bins) at a step. */
PetscErrorCode ResultAppendDispersion(Result *, const PetscReal Cj[], PetscReal C, PetscReal Csigma);
PetscErrorCode ResultAppendParticleProfile(Result *, PetscInt step, const PetscReal phi[], const PetscReal phi_j[]);
/* A snapshot is its parts, then its step: the fluid fields (rank 0 gives the velocity, nz x ny x
   nx x 3 in m/s, and density in kg/m^3 of every node in natural order), the particles (rank 0
   gives all n ordered by id; the id, radius and species datasets are written with the first
   one), each where the scene has them; ResultCommitSnapshot writes the step, which makes the
   snapshot whole, and appends it to the XDMF file beside the result. */
PetscErrorCode ResultAppendFields(Result *, const PetscReal velocity[], const PetscReal density[]);
PetscErrorCode ResultAppendSnapshot(Result *, PetscInt n, const PetscInt64 id[], const PetscReal radius[], const PetscInt species[], const PetscReal x[], const PetscReal v[], const PetscReal w[]);
PetscErrorCode ResultCommitSnapshot(Result *, PetscInt step);
/* A scalar attribute (replaced if present), and a UTF-8 text one; shared with checkpoint.c. */
PetscErrorCode ResultWriteAttribute_Private(hid_t obj, const char *name, hid_t type, const void *value);
PetscErrorCode ResultWriteTextAttribute_Private(hid_t obj, const char *name, const char *value);
PetscErrorCode ResultFinish(Result *, const char *status, const char *message, const ResultTiming *);

#endif
