#include <math.h>
#include "read.h"

/* The hand readers of the rows a flat table does not fit (keys.c): the explicit particles, the
   size distribution's parameters by its kind, the hydrodynamic radius (a name or a number) and
   the DEM substeps (a number or auto). Names, units, defaults and limits come from the rows. */

static const CaseKey *Row(const char *name)
{
  const CaseKey *k = KeyFind(name);

  PetscCheckAbort(k, PETSC_COMM_SELF, PETSC_ERR_PLIB, "no row %s in the key table", name);
  return k;
}

static PetscErrorCode Real(Case *c, const char *name, PetscReal *v)
{
  PetscFunctionBeginUser;
  PetscCall(KeyReadReal(c, Row(name), v, NULL));
  PetscFunctionReturn(0);
}

PetscErrorCode ReadPositions(Case *c, const CaseKey *k)
{
  PetscInt  n;
  PetscBool psd, set;
  char      s[256];

  PetscFunctionBeginUser;
  PetscCall(KeyReadReals(c, k, &n, &c->positions, NULL));
  if (n % 4) CaseError(c, "particles.positions: %" PetscInt_FMT " numbers; give x, y, z, radius (m) for each particle", n);
  c->npositions = n / 4;
  if (!c->npositions) PetscFunctionReturn(0);
  c->psd.type = PSD_EXPLICIT;
  PetscCall(OptionHasSection("particles_psd_", &psd));
  if (psd) CaseError(c, "particles.psd: not used with particles.positions (the species are the radii listed)");
  PetscCall(OptionString("particles.volume_fraction", s, sizeof(s), &set));
  if (set) CaseError(c, "particles.volume_fraction = %s: not used with particles.positions", s);
  PetscFunctionReturn(0);
}

PetscErrorCode ReadVelocities(Case *c, const CaseKey *k)
{
  PetscInt  n;
  PetscBool set;

  PetscFunctionBeginUser;
  PetscCall(KeyReadReals(c, k, &n, &c->velocities, &set));
  if (set && n && !c->npositions) CaseError(c, "particles.velocities: needs particles.positions");
  else if (n && n != 3 * c->npositions) CaseError(c, "particles.velocities: %" PetscInt_FMT " numbers for %" PetscInt_FMT " particles; give vx, vy, vz (m/s) for each", n, c->npositions);
  PetscFunctionReturn(0);
}

/* Weibull (2.12): species at min_radius + j step, their fractions the Weibull's bins. */
static PetscErrorCode ReadWeibull(Case *c)
{
  PetscReal l1, l2, amin, amax, step;

  PetscFunctionBeginUser;
  PetscCall(Real(c, "particles.psd.shape", &l1));
  PetscCall(Real(c, "particles.psd.scale", &l2));
  PetscCall(Real(c, "particles.psd.min_radius", &amin));
  PetscCall(Real(c, "particles.psd.max_radius", &amax));
  PetscCall(Real(c, "particles.psd.radius_step", &step));
  if (amin > 0 && amax <= amin) CaseError(c, "particles.psd.max_radius = %g: must exceed particles.psd.min_radius = %g", (double)amax, (double)amin);
  if (l1 > 0 && l2 > 0 && amin > 0 && amax > amin && step > 0) {
    const PetscReal k = (amax - amin) / step;
    if (fabs(k - round(k)) > 1e-6 * PetscMax(1.0, k)) CaseError(c, "particles.psd.radius_step = %g: max_radius - min_radius = %g is not a whole multiple of it", (double)step, (double)(amax - amin));
    else if (round(k) + 1 > PSD_MAX_SPECIES) CaseError(c, "particles.psd.radius_step = %g: gives %.0f species, more than the %d allowed", (double)step, round(k) + 1, PSD_MAX_SPECIES);
    else {
      c->psd.K = (PetscInt)round(k) + 1;
      for (PetscInt j = 0; j < c->psd.K; j++) c->psd.radius[j] = amin + j * step;
      PsdWeibullFractions(l1, l2, step, c->psd.K, c->psd.fraction);
    }
  }
  PetscFunctionReturn(0);
}

/* The species' radii and fractions: whether they hold (positive increasing radii, fractions
   not negative and summing to 1). */
static PetscBool SpeciesValid(Case *c, PetscInt n, const PetscReal *a, const PetscReal *f, const char *which)
{
  PetscReal sum = 0;
  PetscBool ok  = PETSC_TRUE;

  for (PetscInt j = 0; j < n; j++) {
    if (a[j] <= 0 || (j && a[j] <= a[j - 1])) {
      CaseError(c, "particles.psd.radius: item %" PetscInt_FMT " = %g: radii must be positive and increasing", j + 1, (double)a[j]);
      ok = PETSC_FALSE;
    }
    if (f[j] < 0) {
      CaseError(c, "particles.psd.%s: item %" PetscInt_FMT " = %g: must not be negative", which, j + 1, (double)f[j]);
      ok = PETSC_FALSE;
    }
    sum += f[j];
  }
  if (ok && fabs(sum - 1) > 1e-6) {
    CaseError(c, "particles.psd.%s: the fractions sum to %.9g, not 1", which, (double)sum);
    ok = PETSC_FALSE;
  }
  return ok;
}

static PetscErrorCode ReadSpecies(Case *c)
{
  PetscReal *a, *nf, *vf, norm = 0;
  PetscInt   n, nn, nv;

  PetscFunctionBeginUser;
  PetscCall(KeyReadReals(c, Row("particles.psd.radius"), &n, &a, NULL));
  PetscCall(KeyReadReals(c, Row("particles.psd.number_fraction"), &nn, &nf, NULL));
  PetscCall(KeyReadReals(c, Row("particles.psd.volume_fraction"), &nv, &vf, NULL));
  if (!n) CaseError(c, "particles.psd.radius: missing; give the radius of each species (m)");
  else if (n > PSD_MAX_SPECIES) CaseError(c, "particles.psd.radius: %" PetscInt_FMT " species, more than the %d allowed", n, PSD_MAX_SPECIES);
  else if ((nn > 0) == (nv > 0)) CaseError(c, "particles.psd: give either number_fraction or volume_fraction, one per species");
  else if ((nn ? nn : nv) != n) CaseError(c, "particles.psd.%s: %" PetscInt_FMT " values for %" PetscInt_FMT " radii", nn ? "number_fraction" : "volume_fraction", nn ? nn : nv, n);
  else if (SpeciesValid(c, n, a, nn ? nf : vf, nn ? "number_fraction" : "volume_fraction")) {
    c->psd.K = n;
    for (PetscInt j = 0; j < n; j++) {
      c->psd.radius[j]   = a[j];
      c->psd.fraction[j] = nn ? nf[j] : vf[j] / (a[j] * a[j] * a[j]);
      norm += c->psd.fraction[j];
    }
    for (PetscInt j = 0; j < n; j++) c->psd.fraction[j] /= norm;
  }
  PetscCall(PetscFree(a));
  PetscCall(PetscFree(nf));
  PetscCall(PetscFree(vf));
  PetscFunctionReturn(0);
}

static void SetTwoSpecies(Case *c, PetscReal aS, PetscReal aL, PetscReal NS)
{
  c->psd.K           = 2;
  c->psd.radius[0]   = aS;
  c->psd.radius[1]   = aL;
  c->psd.fraction[0] = NS;
  c->psd.fraction[1] = 1 - NS;
}

static PetscErrorCode ReadMoments(Case *c)
{
  PetscReal aS, aL, NS, *m;
  PetscInt  n;

  PetscFunctionBeginUser;
  PetscCall(KeyReadReals(c, Row("particles.psd.moments"), &n, &m, NULL));
  if (n != 3) CaseError(c, "particles.psd.moments: %" PetscInt_FMT " values; give [M1 (m), M2 (m^2), M3]", n);
  else if (m[0] <= 0) CaseError(c, "particles.psd.moments: M1 = %g: the mean radius must be positive", (double)m[0]);
  else if (m[1] <= 0) CaseError(c, "particles.psd.moments: M2 = %g: the variance must be positive", (double)m[1]);
  else if (!PsdSolveMoments(m[0], m[1], m[2], &aS, &aL, &NS)) CaseError(c, "particles.psd.moments = [%g, %g, %g]: (3.5) gives a small radius of %g m; no bidisperse distribution with positive radii has these moments", (double)m[0], (double)m[1], (double)m[2], (double)aS);
  else SetTwoSpecies(c, aS, aL, NS);
  PetscCall(PetscFree(m));
  PetscFunctionReturn(0);
}

PetscErrorCode ReadPsd(Case *c, const CaseKey *k)
{
  PetscInt  type;
  PetscReal aS, aL, NS, a;
  PetscBool set;

  PetscFunctionBeginUser;
  PetscCall(KeyReadChoice(c, k, &type, &set));
  if (!set) PetscFunctionReturn(0); // refused: missing, or not one of the names
  c->psd.type = (PsdType)type;
  switch (c->psd.type) {
  case PSD_WEIBULL: PetscCall(ReadWeibull(c)); break;
  case PSD_SPECIES: PetscCall(ReadSpecies(c)); break;
  case PSD_BIDISPERSE:
    PetscCall(Real(c, "particles.psd.small_radius", &aS));
    PetscCall(Real(c, "particles.psd.large_radius", &aL));
    PetscCall(Real(c, "particles.psd.small_number_fraction", &NS));
    if (aS > 0 && aL <= aS) CaseError(c, "particles.psd.large_radius = %g: must exceed particles.psd.small_radius = %g", (double)aL, (double)aS);
    SetTwoSpecies(c, aS, aL, NS);
    break;
  case PSD_MOMENTS: PetscCall(ReadMoments(c)); break;
  case PSD_MONODISPERSE:
    PetscCall(Real(c, "particles.psd.radius", &a));
    c->psd.K           = 1;
    c->psd.radius[0]   = a;
    c->psd.fraction[0] = 1;
    break;
  default: SETERRQ(PETSC_COMM_SELF, PETSC_ERR_PLIB, "unknown psd type");
  }
  PetscFunctionReturn(0);
}

/* contact | calibrated | fitted (RadiusType's order), or a number k: a + k dx^2 / a (PSM.md). */
PetscErrorCode ReadHydrodynamicRadius(Case *c, const CaseKey *k)
{
  char     s[256];
  PetscInt i = 0;

  PetscFunctionBeginUser;
  PetscCall(OptionString(k->name, s, sizeof(s), &c->hydrodynamic_radius_given));
  c->hydrodynamic_radius = RADIUS_CONTACT; // the default, the paper's (solver/PSM.md: why fitted is not)
  if (!c->hydrodynamic_radius_given) PetscFunctionReturn(0);
  while (i < KeyChoiceCount(k) && strcmp(s, k->choices[i])) i++;
  if (i < KeyChoiceCount(k)) c->hydrodynamic_radius = (RadiusType)i;
  else if (ParseReal(s, &c->hydrodynamic_radius_k)) c->hydrodynamic_radius = RADIUS_CONSTANT;
  else CaseError(c, "particles.hydrodynamic_radius = %s: not one of contact | calibrated | fitted, or a number k (a + k dx^2 / a)", s);
  PetscFunctionReturn(0);
}

PetscErrorCode ReadSubsteps(Case *c, const CaseKey *k)
{
  char      s[256];
  PetscBool set;

  PetscFunctionBeginUser;
  PetscCall(OptionString(k->name, s, sizeof(s), &set));
  c->dem_substeps = (PetscInt)k->def;
  if (set && !strcmp(s, k->choices[0])) c->dem_substeps_auto = PETSC_TRUE;
  else PetscCall(KeyReadInt(c, k, &c->dem_substeps, NULL));
  PetscFunctionReturn(0);
}
