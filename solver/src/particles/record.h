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

/* Particle i into b (RecordLength of it doubles). */
void ParticleRecordPack(const Particles *, PetscInt i, PetscReal *b);
/* The record b as a new owned particle (after the owned ones, before any ghost). */
PetscErrorCode ParticleRecordUnpack(Particles *, const PetscReal *b);

#endif
