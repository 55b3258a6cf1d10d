/* events.h: the run's JSON event lines on stdout (DESIGN.md 6): start, progress, end. */

#ifndef LBDEM_EVENTS_H
#define LBDEM_EVENTS_H

#include "scene.h"
#include "progress.h"

/* One JSON object a line, rank 0 only (log.h), in the order a run gives them: start, progress
   (at most every -progress_interval seconds, and once at the end), end. */

/* What the run is: its case, stop rule (at step, a restart's start), ranks, modules, nodes and,
   with particles, their number, substeps and packing. */
PetscErrorCode EventStart(const Scene *, PetscInt step);
/* Where it is in the unit it stops on, the seconds left at the recent pace (pace takes this
   sample), L/W and MLUPS for a fluid, particle-steps for particles. wall: the wall_time column;
   rate_seconds: the seconds of this run's steps_run steps. */
PetscErrorCode EventProgress(const Scene *, ProgressPace *pace, PetscInt step, double wall, double rate_seconds, PetscInt steps_run);
/* How it ended: status, step, the DEM's list rebuilds, message. */
PetscErrorCode EventEnd(const Scene *, const char *status, PetscInt step, const char *message);

#endif
