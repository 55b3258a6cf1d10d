/* radius.h: the hydrodynamic radius a particle covers the lattice with, and the fitted delta.

   Constants and one pure function; the drag errors they correct and how delta was fitted:
   solver/PSM.md "The smallest particles and any tau: the fitted radius". */

#ifndef LBDEM_RADIUS_H
#define LBDEM_RADIUS_H

#include <petscsys.h>

/* A particle of radius a (its contacts keep a) covers a + delta dx^2 / a:
   - calibrated: delta = 1.07, fitted at tau = 1 and a/dx = 12 and 16;
   - fitted: delta(tau, a/dx) = q(tau) + r(tau) dx / a, q and r quadratic in tau - 1, fitted over
     tau = 0.6 to 1.5 and a/dx = 2.5 to 8 (cases/verification/small_particles.py). Outside tau in
     [COUPLING_FIT_TAU_MIN, COUPLING_FIT_TAU_MAX] or below a/dx = COUPLING_FIT_A_MIN the case is
     refused. */
#define COUPLING_RADIUS_K    1.07
#define COUPLING_FIT_TAU_MIN 0.6
#define COUPLING_FIT_TAU_MAX 1.5
#define COUPLING_FIT_A_MIN   2.5

static const PetscReal COUPLING_DELTA_Q[3] = {1.1002, 3.1302, 0.4288};   // q(tau): 1, (tau - 1), (tau - 1)^2
static const PetscReal COUPLING_DELTA_R[3] = {-0.5506, -4.1491, -1.7284}; // r(tau), the same powers

/* q and r of the fitted delta at tau: delta(tau, a/dx) = q + r dx / a. */
static inline void CouplingFittedDelta(PetscReal tau, PetscReal *q, PetscReal *r)
{
  const PetscReal t = tau - 1;

  *q = COUPLING_DELTA_Q[0] + t * (COUPLING_DELTA_Q[1] + t * COUPLING_DELTA_Q[2]);
  *r = COUPLING_DELTA_R[0] + t * (COUPLING_DELTA_R[1] + t * COUPLING_DELTA_R[2]);
}

#endif
