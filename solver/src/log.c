#include "log.h"
#include "emit.h"

PetscLogEvent LOG_COLLIDE_STREAM, LOG_HALO, LOG_DIAGNOSTICS, LOG_OUTPUT;
PetscLogEvent LOG_PSM_COVERAGE, LOG_PSM_COLLIDE, LOG_PSM_FORCES;
PetscLogStage LOG_STAGE_SETUP, LOG_STAGE_STEPPING;
Traffic       LOG_TRAFFIC[TRAFFIC_KINDS];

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

PetscErrorCode LogEventOpen(LogLine *line, PetscMPIInt rank, const char *event)
{
  PetscFunctionBeginUser;
  line->rank = rank;
  line->text = NULL;
  line->len  = 0;
  line->fp   = open_memstream(&line->text, &line->len);
  PetscCheck(line->fp, PETSC_COMM_SELF, PETSC_ERR_MEM, "cannot write the %s event", event);
  fputs("{\"event\": ", line->fp);
  EmitJSONString(line->fp, event);
  PetscFunctionReturn(0);
}

PetscErrorCode LogEventPrint(LogLine *line)
{
  PetscFunctionBeginUser;
  fputc('}', line->fp);
  fclose(line->fp);
  if (!line->rank) {
    fputs(line->text, stdout);
    fputc('\n', stdout);
    fflush(stdout);
  }
  free(line->text);
  line->fp   = NULL;
  line->text = NULL;
  PetscFunctionReturn(0);
}
