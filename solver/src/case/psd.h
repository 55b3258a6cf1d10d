#ifndef LBDEM_PSD_H
#define LBDEM_PSD_H

#include <petscsys.h>

/* Particle size distributions (paper section 2.3, DESIGN.md 4): species radii and number
   fractions, the counts that fill the bulk volume fraction over X W Z, and the moments of what
   was built: M1 (mean radius), M2 (variance), M3 (standardised skewness), phi_rcp (2.13). */

typedef enum {
  PSD_WEIBULL,
  PSD_SPECIES,
  PSD_BIDISPERSE,
  PSD_MOMENTS,
  PSD_MONODISPERSE,
  PSD_EXPLICIT // the species are the distinct radii of particles.positions
} PsdType;

#define PSD_MAX_SPECIES 256
#define PSD_RCP_MONO    0.634  // phi*_rcp of monodisperse spheres (2.13)
#define PSD_RCP_C1      0.0658 // c_1 of (2.13)
#define PSD_RCP_C2      0.0857 // c_2 of (2.13)

typedef struct {
  PsdType   type;
  PetscInt  K;                                // species
  PetscReal radius[PSD_MAX_SPECIES];          // m, increasing
  PetscReal fraction[PSD_MAX_SPECIES];        // number fraction asked for (sums to 1)
  PetscInt  count[PSD_MAX_SPECIES];           // particles built
  PetscReal number_fraction[PSD_MAX_SPECIES]; // count / N
  PetscReal bulk_volume_fraction[PSD_MAX_SPECIES];
  PetscInt  N;                                // particles in all
  PetscReal number;                           // particles in all before any count is capped
  PetscReal phi;                              // bulk volume fraction built
  PetscReal M1, M2, M3, phi_rcp;              // of the counts built (m, m^2, 1, 1)
} Psd;

/* A bidisperse distribution with the moments M1, M2, M3 (3.5), solved in closed form. Returns
   PETSC_FALSE when no such distribution with positive radii exists. */
PetscBool PsdSolveMoments(PetscReal M1, PetscReal M2, PetscReal M3, PetscReal *aS, PetscReal *aL, PetscReal *NS);

/* Number fractions of a Weibull (2.12) of shape l1 and scale l2, shifted to a_min and
   discretised in K bins of width step centred on a_min + j step, truncated at the last bin. */
void PsdWeibullFractions(PetscReal l1, PetscReal l2, PetscReal step, PetscInt K, PetscReal fraction[]);

/* Counts for a bulk volume fraction phi over the volume V (m^3): each species' share of the volume,
   rounded from the largest species down with the rounding error carried to the next, so that the
   volume built is within half a smallest particle of phi V and each count within about one particle
   of its number fraction. Fills count, number_fraction, bulk_volume_fraction, phi. */
void PsdCounts(Psd *, PetscReal phi, PetscReal V);

/* The number of particles PsdCounts builds, about, as a real (before any count is rounded). */
PetscReal PsdNumber(const Psd *, PetscReal phi, PetscReal V);

/* Moments M1, M2, M3 and phi_rcp (2.13) of the counts. */
void PsdMoments(Psd *);

#endif
