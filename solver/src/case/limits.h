#ifndef LBDEM_LIMITS_H
#define LBDEM_LIMITS_H

#include "case.h"

/* The derived quantities of a case within what the numbers in use hold: real values finite and
   positive where they must be, counts within PetscInt (32 bits in Debian's PETSc) and within
   MPI's int counts where a gather sends them. Each failure is one refusal naming the key, the
   value and what would pass. */

/* Largest particle count: a checkpoint gathers every particle's record (LIMITS_RECORD_FIXED
   reals and 4 per contact, up to LIMITS_CONTACTS contacts each) within one MPI int count on
   rank 0. LIMITS_RECORD_FIXED is RECORD_FIXED of particles/record.h (results/checkpoint.c
   asserts it). */
#define LIMITS_RECORD_FIXED 33
#define LIMITS_CONTACTS     16

/* After the lattice is derived, before the stability criteria: dt, force, node counts. */
void LimitsCheckLattice(Case *);

/* The particle count a volume fraction implies, before the counts are built. */
void LimitsCheckParticleCount(Case *, PetscReal number);

/* The steps a stop rule implies (steps: that rule's count as a real); key and value name it. */
PetscBool LimitsCheckSteps(Case *, const char *key, PetscReal value, PetscReal steps);

/* After the stability criteria: every real value -check reports is finite. */
void LimitsCheckReport(Case *);

#endif
