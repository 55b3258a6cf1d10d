/* psm.h: the partially saturated method (the paper's 2.1, 2.8-2.11; solver/PSM.md).

   CouplingCreate joins a Fluid and a DEM, which know nothing of each other; each step
   CouplingMap fills the fluid's FluidSolids, FluidStep collides with them, and CouplingForces
   hands each owned particle the force and torque its solids took, summed exactly (the same bits
   on any rank count). The momentum balance of a suspension: CouplingHeldMomentum. */

#ifndef LBDEM_PSM_H
#define LBDEM_PSM_H

#include "../fluid/fluid.h"
#include "../particles/dem.h"
#include "radius.h"

/* The partially saturated method (DESIGN.md 4; the paper's section 2.1, Noble & Torczynski
   1998): joins the fluid and the particles, which know nothing of each other.
   - CouplingMap: the coverage eps (coverage.h) of every owned node by every sphere that
     reaches it (owned particles, ghosts, wall spheres), the weighting B (2.8) of each node from
     its summed coverage (capped at 1), each solid's share B_n = B eps_n / sum eps and its
     rigid-body velocity u_s = v + w x r at the node. Solids of a node are sorted by key, so
     every sum over them runs in one order on any rank count (solver/PSM.md "One step"). At a
     node two or more solids reach, each counts its coverage by its own radius a, not by its
     hydrodynamic radius: enlarged shells do not fill the gap between close particles
     (solver/PSM.md "Shells at shared nodes").
   - FluidStep then collides the covered nodes with (2.9) and (2.10) and gives each solid the
     momentum it took from the fluid.
   - CouplingForces: F = sum over nodes of that momentum (and T = sum r x it), summed exactly
     (exactsum.h) across the ranks a sphere spans and handed to its owner as the force held over
     the next DEM step. Wall spheres and fixed particles are walls: what they take goes into the
     fluid's wall impulse, so the momentum balance stays closed.
   Frames: the DEM works in the channel frame (y = 0 at the inner edge of the lower wall), the
   lattice in its own; they differ by `offset` in y where the lattice reaches into rough walls. */

/* The coverage is computed for a particle's centre rounded to a multiple of 1 / COUPLING_QUANTUM
   lattice spacings (its velocity at a node uses the exact centre): a particle that moves a few
   thousandths of dx a step keeps its coverage for several steps, and CouplingMap reuses it
   (solver/PSM.md "Coverage in time"). A power of 2, so that the rounding is exact. */
#define COUPLING_QUANTUM 256.0

/* One sphere's coverage of one owned node. Its velocity at the node and the arm r from its
   centre follow from the node and the sphere (SolidAt in psm.c). */
typedef struct {
  PetscInt  node;   // owned node, (z ly + y) lx + x
  PetscInt  sphere; // stored particle k >= 0, or wall sphere -1 - k
  PetscReal eps;    // coverage, by the hydrodynamic radius
} CouplingEntry;

/* A particle's entries in one map: its key (id, quantized centre, radii) and where they are. */
typedef struct {
  PetscInt64 id;
  PetscReal  X[3], a, a_core;
  PetscInt   start, count;
} CouplingRecord;

typedef struct {
  Fluid        *fl;
  DEM          *dem;
  PetscReal     offset;   // lattice y of the channel's y = 0
  PetscReal     tau;
  PetscReal     to_dem;   // momentum, fluid lattice units (rho_f dx^4 / dt) to DEM units (rho_p ...)
  PetscBool     torque;   // particles.hydrodynamic_torque
  PetscReal     force_scale; // -psm_force_scale (debug, default 1): B of particle nodes times it
  PetscReal     radius_q, radius_r; // the hydrodynamic radius is a + (q + r / a) / a (0, 0: contact; radius.h)
  FluidSolids   solids;   // what FluidStep reads
  PetscInt      nent, capent;
  CouplingEntry *ent;      // the particles' entries, this map, in id order
  PetscBool     enlarged;  // a hydrodynamic radius beyond a: ent_core and sorted_core are kept
  PetscReal    *ent_core, *sorted_core; // each entry's coverage by the particle's own radius a
  /* last map's particle entries, kept for the next (CouplingMap reuses a sphere's entries while
     its quantized centre and radii are the same: the same entries AddSphere would make) */
  PetscInt      capprev;
  CouplingEntry *prev;
  PetscReal    *prev_core;
  PetscInt      nrec, caprec, nprev_rec, capprev_rec;
  CouplingRecord *rec, *prev_rec; // this map's spheres and the last's
  PetscInt64    spheres_mapped, spheres_reused; // over every map of this run, this rank: particles (and images), and those whose entries a map took from the one before
  PetscInt      nwall_ent;
  CouplingEntry *wall_ent; // the wall spheres' entries, made by the first map, in key order
  PetscInt      nsorted, capsorted, *count; // count: the counting sort's, one per owned node
  CouplingEntry *sorted;   // walls' and particles' entries by node (row, x), then key
  PetscInt      capacc;
  ExactInt     *acc;    // force and torque of each stored particle, this rank's nodes
  PetscReal    *chunks; // the same as exact 42-bit pieces, for the reverse sum
  /* totals of the last CouplingForces, all ranks, fluid lattice units */
  ExactInt      force_total[3]; // on all particles (fixed ones included; wall spheres not)
  ExactInt      force_free[3];  // on the particles that move
  ExactInt      exchanged[3];   // given to every solid, wall spheres and fixed particles too
  PetscInt      covered_nodes;  // this rank, last map
} Coupling;

/* The radius a particle of radius a (lattice spacings) covers cells with: a + delta / a, delta =
   q + r / a (radius.h: 0 for the contact radius, 1.07 for calibrated, delta(tau, a/dx) fitted). */
static inline PetscReal CouplingHydrodynamicRadius(const Coupling *cp, PetscReal a) { return a + (cp->radius_q + cp->radius_r / a) / a; }

/* The volume of the fluid a particle of radius a (lattice spacings) carries inside it, as the
   internal mass counts it: that of its own radius a (not its hydrodynamic radius), and for
   particles lighter than the fluid rho_p / rho_f of it, which keeps the explicit correction
   stable (solver/PSM.md "What a suspension accelerates at: the internal mass"). */
static inline PetscReal CouplingInternalVolume(const Coupling *cp, PetscReal a)
{
  const PetscReal share = cp->to_dem > 1 ? 1 / cp->to_dem : 1; // to_dem = rho_f / rho_p

  return share * 4.0 / 3.0 * PETSC_PI * a * a * a;
}

/* The moment of inertia of that fluid about the particle's centre, 2/5 V a^2: the internal
   inertia, the internal mass's counterpart for the torque. Without it the explicit torque
   coupling spins the fluid of the whole covered ball each step and gives its angular momentum
   to a sphere of inertia 2/5 m a^2; with a hydrodynamic radius a_h > a the ball's inertia,
   growing as a_h^5, exceeds the particle's for a neutrally buoyant one, and the spin grows by
   about 1.3 a step (a dense suspension between rough walls, fitted radius at a/dx 2.5:
   unstable at step 51; solver/PSM.md). */
static inline PetscReal CouplingInternalInertia(const Coupling *cp, PetscReal a) { return 0.4 * CouplingInternalVolume(cp, a) * a * a; }

PetscErrorCode CouplingDebugOptions(void); // -psm_force_scale (psm.c)
PetscErrorCode CouplingCreate(Fluid *, DEM *, PetscReal offset, PetscReal tau, PetscReal to_dem, PetscBool torque, PetscReal radius_q, PetscReal radius_r, Coupling *);
PetscErrorCode CouplingMap(Coupling *);
/* The force and torque of each owned particle from the momentum its solids took this step, plus
   the internal mass: the fluid inside a particle (the PSM keeps fluid at every node) moves with
   it, and the momentum it took to follow the particle since the last step, rho_f V_p (v - v_c),
   is given back, so that a suspension under G accelerates at G / rho as DESIGN.md 4 asks (the
   paper's section 2.1 leaves it out); and with the torque, the internal inertia's angular
   momentum I_f (w - w_c) the same way. In steady motion both are zero. */
PetscErrorCode CouplingForces(Coupling *);
/* sum rho_f V_p v_c over the particles that move, all ranks: the momentum of the fluid inside
   them as the internal mass counts it, which the momentum balance takes off the particles'. */
PetscErrorCode CouplingInternalMomentum(Coupling *, ExactInt P[3]);
/* The momentum balance of a suspension (fluid lattice units), for the fluid's series at step:
   held = what the particles hold beyond their start (their momentum P, DEM units, times
   to_fluid = rho_p / rho_f), less what the walls and gravity gave them (mass: of the particles
   that move), less what the solids took from the fluid in this step, which the fluid's moments
   of the row (before this step's collision) do not show yet, less the fluid inside them, which
   the fluid counts already (CouplingInternalMomentum); scale: the sum of those terms' sizes. */
PetscErrorCode CouplingHeldMomentum(Coupling *, PetscInt step, PetscReal mass, PetscReal to_fluid, const PetscReal P[3], PetscReal held[3], PetscReal *scale);
/* A new run's fluid at the covered nodes: moving with the solids, eps u_s (their mean where they
   cover a node more than once), so that no particle starts by dragging fluid at rest inside it
   (peer notes, pitfall 8). After CouplingMap. */
PetscErrorCode CouplingInitialFluid(Coupling *);
PetscErrorCode CouplingDestroy(Coupling *);

#endif
