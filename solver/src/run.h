/* run.h: Run, the one step loop every scene runs, and the solver's exit codes (DESIGN.md 6).

   Collective; builds the scene from the case, steps it until a stop rule, a guard, a signal or
   the wall-time limit, writes the result, and says how it ended in *code. */

#ifndef LBDEM_RUN_H
#define LBDEM_RUN_H

#include <signal.h>
#include "case/case.h"

/* Exit codes (DESIGN.md 6) */
enum {
  EXIT_DONE     = 0,
  EXIT_OTHER    = 1,
  EXIT_REFUSED  = 2,
  EXIT_UNSTABLE = 3,
  EXIT_STOPPED  = 4
};

/* The one step loop every scene runs (fluid, dry particles, suspension): build the scene, step
   it until a stop rule, a guard, a signal or the wall-time limit, and write the result file:
   series rows, profiles, snapshots, checkpoints and progress lines, the same for every scene.
   *code is the exit code. */
PetscErrorCode Run(MPI_Comm, const Case *, volatile sig_atomic_t *stop_signal, int *code);

#endif
