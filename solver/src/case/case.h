#ifndef LBDEM_CASE_H
#define LBDEM_CASE_H

#include <petscsys.h>
#include "psd.h"

/* The case (DESIGN.md 4a): read from YAML through the PETSc options database, validated,
   and converted from SI to lattice units in one place. Its keys are declared once, in the
   table of keys.c (keys.h): case.c loads, options.c and read.c read, derive.c derives, and
   report.c writes the -check report and the resolved case. */

typedef enum {
  WALLS_SMOOTH,
  WALLS_NONE,
  WALLS_ROUGH
} WallType;

/* particles.hydrodynamic_radius: the radius the coupling covers cells with (solver/PSM.md) */
typedef enum {
  RADIUS_CONTACT,    // a, the paper's
  RADIUS_CALIBRATED, // a + 1.07 dx^2 / a, tau = 1
  RADIUS_FITTED,     // a + delta(tau, a/dx) dx^2 / a (coupling/radius.h)
  RADIUS_CONSTANT    // a + k dx^2 / a with the case's own k, any tau (a number given)
} RadiusType;

typedef enum {
  INITIAL_REST,
  INITIAL_SHEAR_WAVE
} InitialType;

#define CASE_MAX_MESSAGES 64
#define CASE_MESSAGE_LEN  512

typedef struct {
  PetscInt n;
  char     text[CASE_MAX_MESSAGES][CASE_MESSAGE_LEN];
} CaseMessages;

typedef struct {
  /* As given (SI) */
  char        name[256];
  char        path[PETSC_MAX_PATH_LEN];
  PetscReal   length, width, depth; // X, W, Z (m)
  PetscReal   dx, tau;
  PetscBool   has_fluid;
  PetscReal   density, viscosity, pressure_gradient; // kg/m^3, m^2/s, Pa/m
  InitialType initial;
  PetscReal   initial_amplitude; // m/s
  PetscInt    initial_wavenumber;
  WallType    walls;
  PetscInt    run_steps;         // 0: not given
  PetscReal   run_length_over_width, run_time, run_max_wall_time; // 0: not given
  char        output_file[PETSC_MAX_PATH_LEN];
  char        checkpoint_file[PETSC_MAX_PATH_LEN];
  PetscInt    series_interval, profile_interval, profile_bins, snapshot_interval, checkpoint_interval;
  PetscReal   max_mach, max_dem_dt_ratio;
  PetscBool   check; // -check: report, run nothing
  char        restart[PETSC_MAX_PATH_LEN]; // -restart CHECKPOINT: continue that run
  PetscBool   fork;                        // -fork: with -restart, a new run from that state: G, friction and restitution may differ

  /* Derived, lattice units */
  PetscInt  nx, ny, nz;     // ny: nodes across the channel, W / dx
  PetscInt  ny_lattice;     // lattice nodes across y: ny, or (W + 2 a_w) / dx with rough walls and fluid
  PetscReal lattice_offset; // lattice y of the channel's y = 0: a_w / dx with rough walls and fluid, else 0
  PetscReal dt;         // s, from (2.4)
  PetscReal nu;         // lattice viscosity c_s^2 (tau - 1/2)
  PetscReal force;      // body-force density along x in lattice units
  PetscReal mach;       // expected Mach number (DESIGN.md 5)
  PetscInt  steps;      // steps the stop rule implies (-1: not known beforehand)
  PetscInt  split[3];   // the process grid: ranks along x, y, z (decomposition.h)
  PetscInt64 max_ranks; // the most ranks the case takes
  PetscInt   check_ranks; // -check_ranks N: check for N ranks (0: the ranks started)
  PetscInt   grid[3];     // -process_grid px,py,pz (0: choose it)
  PetscReal memory_bytes;

  /* Particles and DEM (a dry scene: particles without fluid; DESIGN.md 4a), SI */
  PetscBool  has_particles;
  PetscReal  volume_fraction, particle_density; // bulk phi over X W Z, kg/m^3
  Psd        psd;                               // species and counts (psd.c)
  PetscReal  young_modulus, poisson_ratio, restitution, friction;
  PetscInt   seed;
  PetscInt   npositions;             // explicit particles (0: random packing)
  PetscReal *positions, *velocities; // x, y, z, radius (m) and vx, vy, vz (m/s) per particle
  PetscBool  fixed;
  PetscBool  hydrodynamic_torque; // suspensions: the fluid's torque turns the particles
  RadiusType hydrodynamic_radius;   // suspensions: the radius the coupling covers cells with (PSM.md)
  PetscReal  hydrodynamic_radius_k; // RADIUS_CONSTANT: k in a + k dx^2 / a
  PetscBool  hydrodynamic_radius_given; // the case names it (else the default, fitted)
  PetscReal  gravity[3];  // m/s^2
  PetscReal  wall_radius; // a_w of rough walls (m)
  PetscInt   dem_substeps;
  PetscBool  dem_substeps_auto;
  PetscReal  dem_dt;                   // s, the step of a dry scene (dem.dt), or of the fluid (2.4)
  PetscReal  dem_dt_max, dem_dt_ratio; // (2.7) and dt_DEM / dt_max per substep
  PetscReal  max_overlap;              // stability.max_overlap: run-time guard, of the smaller radius
  PetscReal  min_radius, max_radius;   // of the particles (m)
  PetscReal  psm_resolution;           // suspensions: a_min / dx
  PetscReal  covered_fraction;         // suspensions: estimated share of the nodes that solids cover
  PetscReal  coupling_memory_bytes;    // suspensions: the coupling arrays and the particles
  PetscInt   packing_iterations;       // particles.packing_iterations: FIRE iterations allowed
  PetscBool  dem_check_exchange;       // dem.check_exchange: self-check of ghosts and reverse sums
  PetscReal  dem_skin;                 // dem.skin (m): the Verlet lists' skin; negative: the default, a_min / 10

  CaseMessages errors, warnings;
} Case;

PetscErrorCode CaseLoad(MPI_Comm, int, char **, Case *);
PetscErrorCode CaseCheckReport(MPI_Comm, const Case *);
PetscErrorCode CaseResolvedYAML(const Case *, char **);
PetscErrorCode CaseModules(const Case *, const char *[], PetscInt *);
PetscErrorCode CaseDestroyParticles(Case *);

/* Record a refusal or a warning: "key = value: why, and the limit". */
void CaseError(Case *, const char *, ...) PETSC_ATTRIBUTE_FORMAT(2, 3);
void CaseWarning(Case *, const char *, ...) PETSC_ATTRIBUTE_FORMAT(2, 3);

PetscBool CaseHasForce(const Case *);
PetscBool CaseHasWalls(const Case *);

#endif
