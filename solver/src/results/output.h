#ifndef LBDEM_OUTPUT_H
#define LBDEM_OUTPUT_H

#include <hdf5.h>
#include "diagnostics.h"

/* The result file (DESIGN.md 4b; the layout is documented in solver/RESULT.md). Rank 0 writes
   it with the HDF5 API in single-writer/multiple-reader mode: every row is flushed, readers may
   open it while the run goes on, and a killed run leaves every flushed row readable. */

#define RESULT_FORMAT "lbdem-result/1"

typedef struct {
  PetscMPIInt rank;
  char        path[PETSC_MAX_PATH_LEN];
  hid_t       file;
  hid_t       step, series[SERIES_N];
  PetscBool   has_series[SERIES_N];
  hid_t       profile_step, profile_velocity;
  hsize_t     rows, profile_rows, bins;
  PetscInt    series_interval, profile_interval;
} Result;

typedef struct {
  PetscReal collide_stream, halo, diagnostics, output, total, mlups;
} ResultTiming;

PetscErrorCode ResultCreate(MPI_Comm, const Case *, PetscInt restart_step, Result *, PetscBool *created);
PetscErrorCode ResultAppendSeries(Result *, const SeriesRow *);
PetscErrorCode ResultAppendProfile(Result *, PetscInt step, const PetscReal velocity[]);
PetscErrorCode ResultFinish(Result *, const char *status, const char *message, const ResultTiming *);

#endif
