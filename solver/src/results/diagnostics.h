/* diagnostics.h: what a fluid reports about itself and the guards that stop a run.

   DiagnosticsAfterStep every step (<u>, the largest |u|^2, NaN or Inf); DiagnosticsSeries and
   DiagnosticsProfile when a row is due (the columns: solver/RESULT.md "/series"). Every sum that
   crosses ranks is exact (exactsum.h), so the rows are the same bits on any rank count. */

#ifndef LBDEM_DIAGNOSTICS_H
#define LBDEM_DIAGNOSTICS_H

#include "../fluid/fluid.h"

typedef enum {
  SERIES_TIME,
  SERIES_L_OVER_W,
  SERIES_MEAN_VELOCITY,
  SERIES_RE_C,
  SERIES_ETA_S,
  SERIES_MASS_ERROR,
  SERIES_MOMENTUM_ERROR,
  SERIES_MAX_MACH,
  SERIES_WALL_TIME,
  SERIES_N
} SeriesColumn;

typedef struct {
  PetscInt  step;
  PetscReal value[SERIES_N];
} SeriesRow;

/* What the diagnostics read beside the fluid (the scene fills it from the case). */
typedef struct {
  PetscInt  rows;              // the channel's nodes across y, W / dx
  PetscReal offset;            // lattice y of the channel's y = 0 (rough walls with fluid)
  PetscInt  bins;              // profile bins across the channel
  PetscReal dx, dt, density;   // SI: the lattice's spacing and step, rho_f
  PetscReal pressure_gradient; // G (Pa/m; 0: none), for Re_c (2.14) and eta_s
  PetscReal width;             // W (m)
  PetscReal force;             // the fluid's body force along x, lattice units (its momentum balance)
} DiagnosticsParams;

typedef struct {
  DiagnosticsParams p;
  Fluid      *fl;
  ExactInt    mass0, momentum0[3]; // initial, post-collision
  PetscReal   length;              // L (3.4) in lattice units
  PetscReal   mean_u;              // <u> of the last step, lattice units
  PetscReal   umax2;               // largest |u|^2 of the last step
  PetscBool   nonfinite;           // a NaN or Inf appeared in the last step
  PetscReal   held[3], held_scale;  // momentum held elsewhere beyond its start, and its size (lattice units)
  PetscInt   *bin_of_y;            // profile bin of each owned y, -1 outside the channel
  PetscInt   *bin_nodes;           // nodes in each profile bin, all ranks
} Diagnostics;

PetscErrorCode DiagnosticsCreate(const DiagnosticsParams *, Fluid *, Diagnostics *);
PetscErrorCode DiagnosticsStartBalance(Diagnostics *);
/* Every step: <u> for L (3.4), the largest |u|^2 and whether a NaN or Inf appeared (the guards). */
PetscErrorCode DiagnosticsAfterStep(Diagnostics *);
PetscErrorCode DiagnosticsSeries(Diagnostics *, PetscInt step, PetscReal wall, SeriesRow *);
PetscErrorCode DiagnosticsProfile(Diagnostics *, PetscReal velocity[]);
PetscErrorCode DiagnosticsLocateFault(Diagnostics *, PetscInt node[3]);
PetscErrorCode DiagnosticsDestroy(Diagnostics *);

#endif
