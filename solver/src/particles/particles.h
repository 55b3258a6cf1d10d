#ifndef LBDEM_PARTICLES_H
#define LBDEM_PARTICLES_H

#include <petscsys.h>

/* Particle storage (DESIGN.md 3): structure of arrays, owned particles first, then ghosts after
   nlocal (as LAMMPS). Vectors are stored as three consecutive values per particle. Units inside
   are DEM units: length dx, time the step dt, mass rho_p dx^3 (conversions in scene.c).

   Contact history lives on each owned particle: a list of partners sorted by key (the partner's
   id, or a negative key for a wall) with the tangential displacement s_t (DESIGN.md 4). The pair
   is always evaluated in one canonical frame, from the particle with the smaller id, so both
   owners of a pair hold the same bits and the list travels with its particle on migration.
   Between rebuilds the Verlet lists hold the history (dem.h); DEMStoreHistory puts it back here
   before a migration or a checkpoint. */

#define PARTICLES_MAX_CONTACTS 96 // a 3.9 um sphere among 1 um ones may touch some 60
#define KEY_PLANE_LOWER        (-1)
#define KEY_PLANE_UPPER        (-2)
#define KEY_WALL_SPHERE(w)     (-3 - (PetscInt64)(w)) // fixed wall sphere w

typedef struct {
  PetscInt    n, nlocal, cap; // stored (owned + ghosts), owned, allocated
  PetscInt64 *id;
  PetscInt   *species;
  PetscReal  *radius, *mass, *inertia;
  PetscReal  *x;  // position, periodic coordinates wrapped into [0, L)
  PetscReal  *xb;    // position in this rank's frame, x + shift: the image near the subdomain (cells, coverage)
  PetscReal  *shift; // whole periods from x to xb (exact multiples of L)
  PetscInt   *image_of; // a ghost that is a periodic image of a particle this rank owns: that slot; else -1
  PetscReal  *v, *w, *f, *t; // velocity, angular velocity, contact force and torque
  PetscReal  *fh, *th;       // force and torque from outside the DEM (the fluid), held over a step
  PetscReal  *vc;            // velocity the coupling last moved the fluid inside with (coupling/psm.c), owned
  PetscReal  *wc;            // angular velocity it last spun that fluid with, owned
  /* history of owned particles */
  PetscInt   *nhist;
  PetscInt64 *hkey; // [PARTICLES_MAX_CONTACTS i + k]
  PetscReal  *hs;   // [3 (PARTICLES_MAX_CONTACTS i + k) + d]
} Particles;

/* PETSc log events of the particle phases (STYLE.md rule 7), registered by ParticlesLogRegister(). */
extern PetscLogEvent LOG_DEM_EXCHANGE, LOG_DEM_FORCE, LOG_DEM_NEIGHBOR, LOG_DEM_PACKING;
PetscErrorCode       ParticlesLogRegister(void);

PetscErrorCode ParticlesCreate(Particles *);
PetscErrorCode ParticlesReserve(Particles *, PetscInt cap);
PetscErrorCode ParticlesDestroy(Particles *);
/* Append one owned particle (before any ghosts exist). */
PetscErrorCode ParticlesAddOwned(Particles *, PetscInt64 id, PetscInt species, PetscReal radius, PetscReal density, const PetscReal x[3], const PetscReal v[3]);
/* Move particle src into slot dst (both owned), history included. */
void ParticlesCopy(Particles *, PetscInt dst, PetscInt src);

#endif
