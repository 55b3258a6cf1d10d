/* checkpoint.h: what a run needs to go on bitwise as if it had never stopped, on any rank count.

   CheckpointWrite (and CheckpointWriteDEM for a dry scene) writes the fluid's populations and
   the particles' records to a temporary file renamed into place, so a crash while writing
   leaves the previous checkpoint whole; the Read/Load calls check a checkpoint against the case
   and say why one does not fit. The file's layout: solver/RESULT.md "Checkpoints". */

#ifndef LBDEM_CHECKPOINT_H
#define LBDEM_CHECKPOINT_H

#include "../case/case.h"
#include "../fluid/fluid.h"
#include "diagnostics.h"
#include "../particles/exchange.h"

#define CHECKPOINT_FORMAT "lbdem-checkpoint/1"

typedef struct {
  PetscInt  step;
  PetscReal length;    // L (3.4), lattice units
  PetscReal wall_time; // seconds of stepping before this checkpoint
  ExactInt  mass0, momentum0[3], wall_impulse[3];
  PetscReal force; // the body force the run had, lattice units (a fork, -fork, may change it)
} CheckpointState;

PetscErrorCode CheckpointReadState(MPI_Comm, const Case *, const char *path, CheckpointState *, char *why, size_t len);
PetscErrorCode CheckpointLoadFluid(const char *path, Fluid *);

/* Dry DEM scenes and suspensions: every particle in DEM units, bits as the run held them, with
   its contact history, gathered and read on rank 0 (solver/RESULT.md "Checkpoints of a dry DEM
   scene and of a suspension"). */
typedef struct {
  PetscInt  step;
  PetscReal wall_time;   // seconds of stepping before this checkpoint
  PetscReal max_overlap; // largest overlap since the last series row, all ranks (the next row reports it)
  /* the last force pass and migration, all ranks: contacts, elastic energy, particles outside */
  PetscInt  contacts, outside;
  ExactInt  elastic;
  ExactInt  wall_impulse[3]; // what the walls gave the particles so far, all ranks
} CheckpointDEMState;

/* p and ps: the particles of a suspension, written into the same file (NULL for a fluid). */
PetscErrorCode CheckpointWrite(const Case *, const Fluid *, const CheckpointState *, const Particles *p, const CheckpointDEMState *ps);
PetscErrorCode CheckpointWriteDEM(MPI_Comm, const Case *, const Particles *, const CheckpointDEMState *);
/* Checks the checkpoint against the case; *why is empty when it fits, and then the owned
   particles of this rank are added to the (empty) storage. */
PetscErrorCode CheckpointReadDEM(MPI_Comm, const Case *, const DEMDomain *, const char *path, Particles *, CheckpointDEMState *, char *why, size_t len);

#endif
