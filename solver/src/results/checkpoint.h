#ifndef LBDEM_CHECKPOINT_H
#define LBDEM_CHECKPOINT_H

#include "../case/case.h"
#include "../fluid/fluid.h"
#include "diagnostics.h"

/* Checkpoints: everything a run needs to go on bitwise as if it had never stopped. The
   populations go through a 27-field DMDA vector in natural order (PETSc's HDF5 viewer), so a
   checkpoint restarts on any rank count; the run's scalars and exact sums are attributes.
   Written to a temporary file and renamed, so a crash while writing leaves the previous
   checkpoint whole. */

#define CHECKPOINT_FORMAT "lbdem-checkpoint/1"

typedef struct {
  PetscInt  step;
  PetscReal length;    // L (3.4), lattice units
  PetscReal wall_time; // seconds of stepping before this checkpoint
  ExactInt  mass0, momentum0[3], wall_impulse[3];
} CheckpointState;

PetscErrorCode CheckpointWrite(const Case *, const Fluid *, const CheckpointState *);
PetscErrorCode CheckpointReadState(MPI_Comm, const Case *, const char *path, CheckpointState *, char *why, size_t len);
PetscErrorCode CheckpointLoadFluid(const char *path, Fluid *);

#endif
