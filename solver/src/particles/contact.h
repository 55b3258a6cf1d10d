#ifndef LBDEM_CONTACT_H
#define LBDEM_CONTACT_H

#include <petscsys.h>

/* Hertz-Mindlin contact with tangential history and Coulomb friction, as LIGGGHTS
   (Kloss et al. 2012; DESIGN.md 4), one material for every sphere and wall:
     1/E* = 2 (1 - v^2)/E, 1/G* = 4 (2 - v)(1 + v)/E, R* = R1 R2/(R1 + R2) (R for a plane),
     m* = m1 m2/(m1 + m2) (m for a fixed wall), S_n = 2 E* sqrt(R* d), S_t = 8 G* sqrt(R* d),
     k_n = 4/3 E* sqrt(R* d), k_t = S_t, gamma_{n,t} = -2 sqrt(5/6) beta sqrt(S_{n,t} m*),
     beta = ln e / sqrt(ln^2 e + pi^2),
     F_n = k_n d - gamma_n v_n, F_t = -k_t s_t - gamma_t v_t, |F_t| <= mu |F_n| (2.6). */

typedef struct {
  PetscReal Estar, Gstar; // DEM units
  PetscReal beta, mu;
  PetscReal h; // time step of the history update (a substep), DEM units
} ContactLaw;

/* Effective moduli of two spheres of Young's modulus E and Poisson ratio nu. */
void ContactLawSet(ContactLaw *, PetscReal E, PetscReal nu, PetscReal restitution, PetscReal friction, PetscReal h);

/* Normal stiffness k_n and damping gamma_n at overlap d (for the time-step criterion (2.7)). */
void ContactNormal(const ContactLaw *, PetscReal Rstar, PetscReal mstar, PetscReal d, PetscReal *kn, PetscReal *gn);

/* One contact, in its canonical frame: n is the unit normal from A to B, d > 0 the overlap,
   aA and aB the lever arms (aB = 0 for a plane), vA, wA, vB, wB the velocities (zero for a wall).
   s is the history, updated in place. Returns the force on B (the force on A is -F) and the
   torques on A and B; *energy gets the normal elastic energy 2/5 k_n d^2. */
void ContactHertzMindlin(const ContactLaw *, PetscReal Rstar, PetscReal mstar, const PetscReal n[3], PetscReal d, PetscReal aA, PetscReal aB, const PetscReal vA[3], const PetscReal wA[3], const PetscReal vB[3], const PetscReal wB[3], PetscReal s[3], PetscReal F[3], PetscReal TA[3], PetscReal TB[3], PetscReal *energy);

/* Pair contacts in batches of up to CONTACT_BATCH, structure of arrays: the same operations in the
   same order as ContactHertzMindlin (and as its caller forms R*, m*, n and d), with its branches
   as selects, so that the loop over a batch vectorizes and every lane has the bits the scalar
   function gives. In: sep (B - A), r2, radii, m*, velocities, history s. Out: F (on B), the
   torques, the normal elastic energy, the overlap d / min(aA, aB), s updated. */
#define CONTACT_BATCH 16

typedef struct {
  PetscReal sep[3][CONTACT_BATCH], r2[CONTACT_BATCH];
  PetscReal aA[CONTACT_BATCH], aB[CONTACT_BATCH], mstar[CONTACT_BATCH]; // m* = mA mB / (mA + mB)
  PetscReal vA[3][CONTACT_BATCH], wA[3][CONTACT_BATCH], vB[3][CONTACT_BATCH], wB[3][CONTACT_BATCH];
  PetscReal s[3][CONTACT_BATCH];
  PetscReal F[3][CONTACT_BATCH], TA[3][CONTACT_BATCH], TB[3][CONTACT_BATCH], energy[CONTACT_BATCH], overlap[CONTACT_BATCH];
} ContactBatch;

void ContactHertzMindlinBatch(const ContactLaw *, PetscInt m, ContactBatch *);

#endif
