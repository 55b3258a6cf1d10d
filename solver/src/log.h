/* log.h: PETSc log events and stages of every phase, the traffic counters, the event line.

   LogRegister once; the timings and the traffic go to the result's /timing (solver/RESULT.md);
   LogEventOpen/LogEventPrint make the one-line JSON events (events.h) on rank 0. */

#ifndef LBDEM_LOG_H
#define LBDEM_LOG_H

#include <petscsys.h>

/* PETSc log events of every phase (STYLE.md rule 7), registered once by LogRegister(). */
extern PetscLogEvent LOG_COLLIDE_STREAM, LOG_HALO, LOG_DIAGNOSTICS, LOG_OUTPUT;
extern PetscLogEvent LOG_PSM_COVERAGE, LOG_PSM_COLLIDE, LOG_PSM_FORCES; // the coupling (coupling/psm.c)
extern PetscLogStage LOG_STAGE_SETUP, LOG_STAGE_STEPPING;

PetscErrorCode LogRegister(void);
PetscErrorCode LogEventSeconds(PetscLogEvent, PetscReal *);

/* What this rank sends to other ranks (itself and walls aside), by kind, counted where it is
   sent: the scaling report (bench/scaling.py) reads it per step from the result's /timing. */
typedef enum { TRAFFIC_FLUID, TRAFFIC_PARTICLES, TRAFFIC_REDUCTIONS, TRAFFIC_KINDS } TrafficKind;
typedef struct {
  PetscInt64 messages, bytes;
} Traffic;
extern Traffic LOG_TRAFFIC[TRAFFIC_KINDS];
static inline void LogTraffic(TrafficKind kind, size_t bytes)
{
  LOG_TRAFFIC[kind].messages++;
  LOG_TRAFFIC[kind].bytes += (PetscInt64)bytes;
}

/* One JSON event on stdout, from rank 0 only, as one flushed line (DESIGN.md 6): LogEventOpen
   begins {"event": NAME in memory, the caller adds its members through emit.h on line->fp, and
   LogEventPrint closes the object and prints it. */
typedef struct {
  FILE       *fp;
  char       *text;
  size_t      len;
  PetscMPIInt rank;
} LogLine;
PetscErrorCode LogEventOpen(LogLine *, PetscMPIInt rank, const char *event);
PetscErrorCode LogEventPrint(LogLine *);

#endif
