#ifndef LBDEM_DERIVE_H
#define LBDEM_DERIVE_H

#include "case.h"

/* SI to lattice units (2.4): nodes, dt, the lattice viscosity and force. */
void CaseDeriveLattice(Case *);
/* The checks that join keys; the species built, the radii's defaults, the lattice across rough walls. */
void CaseDeriveChecks(Case *);

#endif
