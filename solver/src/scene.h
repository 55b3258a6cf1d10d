/* scene.h: a scene, built from only the modules its case needs (DESIGN.md principle 2).

   SceneStart and SceneBuild make it (or refuse, with the reason), SceneStep advances every part
   one step in the order of DESIGN.md 3 (solver/PSM.md "One step"), SceneWriteCheckpoint saves
   it; collective over the run's communicator. */

#ifndef LBDEM_SCENE_H
#define LBDEM_SCENE_H

#include "case/case.h"
#include "fluid/fluid.h"
#include "particles/dem.h"
#include "particles/packing.h"
#include "coupling/psm.h"
#include "results/diagnostics.h"
#include "results/checkpoint.h"

/* A fluid (clear fluid), particles (a dry DEM scene), or both with the PSM coupling (a
   suspension). One step runs them in the order of DESIGN.md 3:
     coverage of the nodes by the spheres -> collide and stream (BGK, forcing, PSM) and walls ->
     hydrodynamic force and torque onto the owning particles -> DEM step (half kick, drift,
     migration and ghosts, contact forces, half kick; substeps hold the fluid's force) ->
     the new velocities to the ghosts.
   Units: the fluid in lattice units (dx, dt, rho_f); the particles in DEM units (length dx, time
   the step dt, mass rho_p dx^3). */

typedef struct {
  PetscReal L, T, M; // SI size of the DEM units
} SceneUnits;

typedef struct {
  const Case *c;
  MPI_Comm    comm;
  PetscMPIInt rank, size;
  PetscBool   has_fluid, has_particles, coupled;
  Fluid       fl;
  Diagnostics d;
  DM          da; // a dry scene's own DMDA (a suspension's particles use the fluid's)
  DEM         dem;
  SceneUnits  u;
  PetscInt    N;       // particles
  PetscReal   mass;    // of the moving particles, DEM units (gravity's impulse per step)
  PackingInfo packing; // of a new run's random packing
  Coupling    cp;
  /* a restart: the state the checkpoint holds */
  PetscBool          restarted;
  CheckpointState    fluid_state;
  CheckpointDEMState particle_state;
} Scene;

/* SceneStart: what the scene has, and with -restart the fluid checkpoint's header (a checkpoint
   that does not fit sets *refusal). SceneBuild: the modules, with the particles placed (packing,
   explicit positions, or the checkpoint); a case that cannot start (a packing that does not
   converge, a particle checkpoint that does not fit) sets *refusal and keeps nothing built. */
PetscErrorCode SceneStart(MPI_Comm, const Case *, Scene *, char *refusal, size_t len);
PetscErrorCode SceneBuild(Scene *, char *refusal, size_t len);
PetscErrorCode SceneStep(Scene *);
PetscErrorCode SceneDestroy(Scene *);
/* A restarted scene's checkpoint step and the wall time its run had taken by then (-1 and 0
   for a new run). */
PetscInt  SceneRestartStep(const Scene *);
PetscReal SceneRestartWallTime(const Scene *);
/* The checkpoint of the scene as it stands after step (DESIGN.md 6): the fluid's populations
   and balances, the particles' records, their contact history and last pass; wall: the
   wall_time column so far. The inverse of SceneBuild's restart. */
PetscErrorCode SceneWriteCheckpoint(Scene *, PetscInt step, PetscReal wall);
/* Momentum of the particles, exact over all ranks, in the fluid's lattice units. */
PetscErrorCode SceneParticleMomentum(Scene *, ExactInt P[3]);

#endif
