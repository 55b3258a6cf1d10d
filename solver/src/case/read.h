#ifndef LBDEM_READ_H
#define LBDEM_READ_H

#include "keys.h"

/* Reading keys from the PETSc options database (options.c): a YAML key a.b.c is the option
   -a_b_c. Each reader parses strictly and records a refusal naming the key, the value and the
   row's limit (keys.h); a value that does not parse is NaN or left at the default, reported once. */

PetscErrorCode OptionString(const char *key, char *val, size_t len, PetscBool *set);
PetscErrorCode OptionHasSection(const char *prefix, PetscBool *has);
PetscBool      ParseReal(const char *s, PetscReal *v);

PetscErrorCode KeyReadReal(Case *, const CaseKey *, PetscReal *, PetscBool *given);
PetscErrorCode KeyReadInt(Case *, const CaseKey *, PetscInt *, PetscBool *given);
PetscErrorCode KeyReadChoice(Case *, const CaseKey *, PetscInt *, PetscBool *given);
/* A list (YAML lists arrive as comma lists): *v allocated, NULL when empty; no limits applied. */
PetscErrorCode KeyReadReals(Case *, const CaseKey *, PetscInt *n, PetscReal **v, PetscBool *given);

/* Every key of the table the scene reads, in the table's order (hand rows through their reader). */
PetscErrorCode CaseReadKeys(Case *);

/* The hand readers of keys.c's rows that a flat row does not fit (read.c). */
PetscErrorCode ReadPositions(Case *, const CaseKey *);
PetscErrorCode ReadVelocities(Case *, const CaseKey *);
PetscErrorCode ReadPsd(Case *, const CaseKey *);
PetscErrorCode ReadHydrodynamicRadius(Case *, const CaseKey *);
PetscErrorCode ReadSubsteps(Case *, const CaseKey *);

#endif
