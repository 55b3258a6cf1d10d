/* provenance.h: where a result comes from (its version, commit, build, libraries, host). */

#pragma once
/* Written as the result's root attributes (solver/RESULT.md "Root attributes") and printed by
   `lbdem -version` as one JSON line. */

#include <petscsys.h>
#include <stdio.h>

#define SOLVER_VERSION "0.10.0" // 0.3: the internal mass (solver/PSM.md), particles/coupling_velocity in checkpoints; 0.3.1: the calibrated radius a + 1.07 dx^2 / a, tau = 1 only; 0.4.0: the fluid in place (AA pattern), the same results in half the memory; 0.5.0: a 3-D process grid, ghosts over several subdomains, sums along x in chunks of 16 nodes (the diagnostics may differ from 0.4 in the last bits); 0.6.0: provenance and CF units attributes in the result, progress in the stop rule's unit, -restart -fork; 0.7.0: particles.hydrodynamic_radius fitted, a + delta(tau, a/dx) dx^2 / a for tau 0.6 to 1.5 and a/dx >= 2.5 (an option; contact stays the default), and a number k for a + k dx^2 / a; the internal mass of a particle's own volume with any hydrodynamic radius (calibrated's suspensions accelerated up to 2.7% fast); 0.8.0: the internal inertia with the hydrodynamic torque (a dense suspension with an enlarged radius went unstable), particles/coupling_angular_velocity in checkpoints; 0.9.0: at a node two solids reach, each counts its coverage by its own radius (enlarged shells do not fill the gap of a close pair; solver/PSM.md); 0.10.0: a covered row collided in one pass (the same physics; covered nodes differ in the last bits, and their max_mach is that of the fluid velocity the collision uses)

typedef struct {
  const char *solver_version, *git_commit, *build_flags;
  char        petsc[64], hdf5[32], mpi[256], host[256];
} Provenance;

PetscErrorCode ProvenanceGet(Provenance *p); // of the calling rank (the result's: rank 0)
void           ProvenanceEmitJSON(FILE *fp, const Provenance *p); // the fields, as ", key: value" pairs
/* Now, in UTC, as ISO 8601 with seconds ("2026-12-21T15:24:18Z"). */
void ProvenanceNow(char *iso, size_t len);
