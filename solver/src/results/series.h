/* series.h: the result's rows from the scene as it stands (DESIGN.md 4b, solver/RESULT.md).

   Each writer gathers over the ranks what it needs, converts it to SI and appends it to the
   result file; collective. The run loop says when (run.c); these say what. */

#ifndef LBDEM_SERIES_H
#define LBDEM_SERIES_H

#include "../scene.h"
#include "output.h"

/* A series row at step: the particles' totals (*t, for the guards), dispersion and segregation
   and, in a suspension, the momentum the particles hold for the fluid's balance; then the fluid's
   series. wall: its wall_time. */
PetscErrorCode SeriesWriteRow(Result *, Scene *, PetscInt step, PetscReal wall, DEMTotals *t);
/* A profile row: phi and phi_j across y (exact sphere-slab volumes), then u_x. */
PetscErrorCode SeriesWriteProfile(Result *, Scene *, PetscInt step);
/* A snapshot: the fluid's fields and the particles, each gathered on rank 0 in SI. */
PetscErrorCode SeriesWriteSnapshot(Result *, Scene *, PetscInt step);

#endif
