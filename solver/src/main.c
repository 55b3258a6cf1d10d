static const char help[] = "lbdem: particle-resolved suspension flow (D3Q27 lattice Boltzmann on a PETSc DMDA).\n"
                           "Usage: lbdem CASE.yaml [-check] [-output FILE] [-KEY VALUE ...]\n"
                           "       lbdem -version (PETSc's banner, then one JSON line: the solver's provenance)\n"
                           "       lbdem -keys (the case's keys, one JSON line each: cases/README.md's reference)\n";

#include <signal.h>
#include "case/case.h"
#include "case/keys.h"
#include "run.h"
#include "coupling/psm.h"
#include "log.h"
#include "emit.h"
#include "provenance.h"

static volatile sig_atomic_t stop_signal = 0;

static void OnStopSignal(int sig) { stop_signal = sig; }

static PetscErrorCode InstallSignalHandlers(void)
{
  struct sigaction sa;

  PetscFunctionBeginUser;
  PetscCall(PetscMemzero(&sa, sizeof(sa)));
  sa.sa_handler = OnStopSignal;
  sigemptyset(&sa.sa_mask);
  PetscCheck(!sigaction(SIGTERM, &sa, NULL) && !sigaction(SIGINT, &sa, NULL), PETSC_COMM_SELF, PETSC_ERR_SYS, "cannot install signal handlers");
  PetscFunctionReturn(0);
}

static PetscErrorCode Refuse(MPI_Comm comm, const Case *c)
{
  PetscMPIInt rank;

  PetscFunctionBeginUser;
  PetscCallMPI(MPI_Comm_rank(comm, &rank));
  for (PetscInt i = 0; i < c->errors.n && !rank; i++) fprintf(stderr, "lbdem: error: %s\n", c->errors.text[i]);
  fflush(stderr);
  PetscFunctionReturn(0);
}

/* After PETSc's own answer to -version (its banner), the solver's provenance as one JSON line. */
static PetscErrorCode PrintVersion(MPI_Comm comm)
{
  Provenance  p;
  PetscMPIInt rank;

  PetscFunctionBeginUser;
  PetscCallMPI(MPI_Comm_rank(comm, &rank));
  PetscCall(ProvenanceGet(&p));
  if (!rank) {
    fputs("{\"event\": \"version\"", stdout);
    ProvenanceEmitJSON(stdout, &p);
    fputs("}\n", stdout);
    fflush(stdout);
  }
  PetscFunctionReturn(0);
}

static PetscErrorCode Main(int argc, char **argv, int *code)
{
  MPI_Comm  comm = PETSC_COMM_WORLD;
  Case     *c;
  PetscBool version, keys;
  PetscMPIInt rank;

  PetscFunctionBeginUser;
  PetscCall(PetscOptionsHasName(NULL, NULL, "-keys", &keys));
  if (keys) {
    PetscCallMPI(MPI_Comm_rank(comm, &rank));
    if (!rank) KeysPrintJSON(stdout);
    fflush(stdout);
    *code = EXIT_DONE;
    PetscFunctionReturn(0);
  }
  PetscCall(PetscOptionsHasName(NULL, NULL, "-version", &version));
  if (version) {
    PetscCall(PrintVersion(comm));
    *code = EXIT_DONE;
    PetscFunctionReturn(0);
  }
  PetscCall(LogRegister());
  PetscCall(InstallSignalHandlers());
  PetscCall(CouplingDebugOptions());
  PetscCall(PetscNew(&c));
  PetscCall(CaseLoad(comm, argc, argv, c));
  if (c->check) {
    PetscCall(CaseCheckReport(comm, c));
    *code = c->errors.n ? EXIT_REFUSED : EXIT_DONE;
  } else if (c->errors.n) {
    PetscCall(Refuse(comm, c));
    *code = EXIT_REFUSED;
  } else PetscCall(Run(comm, c, &stop_signal, code));
  PetscCall(CaseDestroyParticles(c));
  PetscCall(PetscFree(c));
  PetscFunctionReturn(0);
}

int main(int argc, char **argv)
{
  int            code = EXIT_OTHER;
  PetscErrorCode ierr;

  PetscCall(PetscInitialize(&argc, &argv, NULL, help));
  ierr = Main(argc, argv, &code);
  if (ierr) code = EXIT_OTHER;
  ierr = PetscFinalize();
  return ierr ? EXIT_OTHER : code;
}
