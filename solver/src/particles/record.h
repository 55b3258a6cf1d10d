#ifndef LBDEM_RECORD_H
#define LBDEM_RECORD_H

#include "particles.h"

/* One particle as a flat record of doubles, the one layout that migration (exchange.c) and
   checkpoints (results/checkpoint.c) share: id, species, radius, mass, inertia, position,
   velocity, angular velocity, contact force and torque, the velocity and angular velocity the
   coupling last moved the fluid inside with, held force and torque, the number of contacts in its history, then
   (key, s_t) for each of them. Integers travel exactly (|id| and keys below 2^53). */
#define RECORD_FIXED 33
#define RECORD_NHIST (RECORD_FIXED - 1)

static inline PetscInt RecordLength(const PetscReal *b) { return RECORD_FIXED + 4 * (PetscInt)b[RECORD_NHIST]; }

/* A ghost's share of a particle (LAMMPS AtomVec::pack_border with its pbc argument): id, species,
   radius, mass, inertia, x, the frame position xb and the frame shift (both moved by shift along
   d: a period where the swap crosses the box's face), v, w. BORDER_WIDTH doubles. */
#define BORDER_WIDTH 20
void ParticleBorderPack(const Particles *, PetscInt i, int d, PetscReal shift, PetscReal *b);
/* b as the stored ghost g: no history, no forces. */
void ParticleBorderUnpack(Particles *, PetscInt g, const PetscReal *b);

/* Particle i into b (RecordLength of it doubles). */
void ParticleRecordPack(const Particles *, PetscInt i, PetscReal *b);
/* The record b as a new owned particle (after the owned ones, before any ghost). */
PetscErrorCode ParticleRecordUnpack(Particles *, const PetscReal *b);

#endif
