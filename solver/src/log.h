#ifndef LBDEM_LOG_H
#define LBDEM_LOG_H

#include <petscsys.h>

/* PETSc log events of every phase (STYLE.md rule 7), registered once by LogRegister(). */
extern PetscLogEvent LOG_COLLIDE_STREAM, LOG_HALO, LOG_DIAGNOSTICS, LOG_OUTPUT;
extern PetscLogEvent LOG_PSM_COVERAGE, LOG_PSM_COLLIDE, LOG_PSM_FORCES; // the coupling (coupling/psm.c)
extern PetscLogStage LOG_STAGE_SETUP, LOG_STAGE_STEPPING;

PetscErrorCode LogRegister(void);
PetscErrorCode LogEventSeconds(PetscLogEvent, PetscReal *);

/* One JSON progress line on stdout, from rank 0 only, flushed (DESIGN.md 6). */
void LogPrintEvent(PetscMPIInt rank, const char *fmt, ...) PETSC_ATTRIBUTE_FORMAT(2, 3);

#endif
