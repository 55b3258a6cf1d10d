#ifndef LBDEM_DEM_H
#define LBDEM_DEM_H

#include "particles.h"
#include "contact.h"
#include "exchange.h"
#include "../exactsum.h"

/* The DEM step (DESIGN.md 3 and 4): velocity Verlet for translation and rotation (2.5), contact
   forces from linked cells over the owned box and its halo, fixed wall spheres (rough walls) or
   planes (smooth walls), substeps. A step, per substep of length h:
     half kick (v += h/2 F/m, w += h/2 T/I), drift (x += h v), migrate, ghosts, forces, half kick.
   Each owned particle sums its contacts sorted by partner key, so its force has the same bits
   on any rank count. */

typedef enum {
  DEM_WALLS_NONE,
  DEM_WALLS_PLANES,
  DEM_WALLS_SPHERES
} DEMWalls;

typedef struct {
  /* pass statistics of the last force evaluation, this rank */
  PetscReal max_overlap; // largest d / min(a1, a2)
  PetscInt  contacts;    // contacts, each pair once
  ExactInt  elastic;     // normal elastic energy of the contacts
  ExactInt  wall_half[3]; // h/2 times the walls' force on the owned particles: what one kick gives
} DEMPassStats;

typedef struct {
  PetscInt64 key;
  PetscInt   j;    // stored particle, wall sphere (>= n), or -1 for a plane
  PetscReal  d[3]; // canonical separation (B - A), or the plane normal
} DEMCandidate;

typedef struct {
  MPI_Comm   comm;
  DEMDomain  dom;
  Particles  p;
  ContactLaw law;
  PetscInt   substeps;
  PetscReal  h; // substep, DEM units
  PetscReal  gravity[3];
  PetscBool  fixed;
  PetscBool  held_forces;    // the kicks add fh and th, forces from outside held over the step
  PetscBool  check_exchange; // dem.check_exchange: verify ghosts and the reverse sum every step
  PetscReal  amax; // largest radius of any sphere, walls included
  /* walls across y */
  DEMWalls   walls;
  PetscReal  wall_radius;
  PetscInt   nwall;            // wall spheres stored on this rank (images included)
  PetscInt64 *wall_key;
  PetscReal  *wall_x, *wall_xb; // true and local-frame centres
  /* linked cells over the owned box and the halo */
  PetscInt   nc[3];
  PetscReal  cell_lo[3], cell_size[3];
  PetscInt  *start, *order, ncap; // items of cell c: order[start[c] .. start[c + 1]), sorted by cell
  PetscReal *sorted;               // xb and radius of each item in that order (4 values)
  DEMCandidate *cand;
  PetscInt      ncand_cap;
  DEMPassStats  stats;
  ExactInt      wall_impulse[3]; // momentum the walls gave the particles in the kicks so far, this rank
} DEM;

PetscErrorCode DEMCreate(DM, const PetscReal L[3], DEMWalls, PetscReal wall_radius, PetscReal amax, DEM *);
PetscErrorCode DEMDestroy(DEM *);
/* After the owned particles are placed: migrate, ghosts, first forces. */
PetscErrorCode DEMSetUp(DEM *);
PetscErrorCode DEMStep(DEM *);
/* Forces and torques on the owned particles from the current positions. */
PetscErrorCode DEMForces(DEM *);
/* Self-check of the exchange: a reverse sum of (1, x) from every ghost must give each owned
   particle its number of ghost copies g and g x (the copies hold the owner's coordinates), and
   the copies summed over all ranks must be the ghosts stored. */
PetscErrorCode DEMCheckExchange(DEM *);

/* Totals over all ranks, exact: kinetic (translation, rotation), elastic, momentum; the largest
   overlap and the contacts of the last pass; owned particles outside the walls. */
typedef struct {
  PetscReal kinetic, rotational, elastic, momentum[3], max_overlap;
  PetscInt  contacts, outside, particles;
} DEMTotals;

PetscErrorCode DEMGetTotals(DEM *, DEMTotals *);

#endif
