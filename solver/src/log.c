#include "log.h"

PetscLogEvent LOG_COLLIDE_STREAM, LOG_HALO, LOG_DIAGNOSTICS, LOG_OUTPUT;
PetscLogEvent LOG_PSM_COVERAGE, LOG_PSM_COLLIDE, LOG_PSM_FORCES;
PetscLogStage LOG_STAGE_SETUP, LOG_STAGE_STEPPING;

PetscErrorCode LogRegister(void)
{
  PetscClassId classid;

  PetscFunctionBeginUser;
  PetscCall(PetscLogDefaultBegin());
  PetscCall(PetscClassIdRegister("lbdem", &classid));
  PetscCall(PetscLogEventRegister("CollideStream", classid, &LOG_COLLIDE_STREAM));
  PetscCall(PetscLogEventRegister("Halo", classid, &LOG_HALO));
  PetscCall(PetscLogEventRegister("Diagnostics", classid, &LOG_DIAGNOSTICS));
  PetscCall(PetscLogEventRegister("Output", classid, &LOG_OUTPUT));
  PetscCall(PetscLogEventRegister("PSMCoverage", classid, &LOG_PSM_COVERAGE));
  PetscCall(PetscLogEventRegister("PSMCollide", classid, &LOG_PSM_COLLIDE));
  PetscCall(PetscLogEventRegister("PSMForces", classid, &LOG_PSM_FORCES));
  PetscCall(PetscLogStageRegister("Setup", &LOG_STAGE_SETUP));
  PetscCall(PetscLogStageRegister("Stepping", &LOG_STAGE_STEPPING));
  PetscFunctionReturn(0);
}

/* Seconds spent in an event during the stepping stage, on this rank. */
PetscErrorCode LogEventSeconds(PetscLogEvent event, PetscReal *seconds)
{
  PetscEventPerfInfo info;

  PetscFunctionBeginUser;
  PetscCall(PetscLogEventGetPerfInfo(LOG_STAGE_STEPPING, event, &info));
  *seconds = info.time;
  PetscFunctionReturn(0);
}

void LogPrintEvent(PetscMPIInt rank, const char *fmt, ...)
{
  va_list ap;

  if (rank) return;
  va_start(ap, fmt);
  vfprintf(stdout, fmt, ap);
  va_end(ap);
  fputc('\n', stdout);
  fflush(stdout);
}
