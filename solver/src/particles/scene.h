#ifndef LBDEM_SCENE_H
#define LBDEM_SCENE_H

#include <signal.h>
#include "../case/case.h"

/* A dry DEM scene (particles, no fluid): the lattice DMDA decomposes the domain, no populations
   are allocated; the step is dem.dt. Sets *code to the exit code of DESIGN.md 6 (0 done, 2 the
   packing was refused, 3 unstable, 4 stopped); *stop is raised by a signal handler. */
PetscErrorCode RunDEM(MPI_Comm, const Case *, volatile sig_atomic_t *stop, int *code);

#endif
