#ifndef LBDEM_COVERAGE_H
#define LBDEM_COVERAGE_H

/* Solid coverage epsilon of one lattice cell by one sphere (the paper's figure 2): the fraction
   of the cell's volume inside the sphere. Lengths in lattice spacings: the cell is the unit cube
   [0, 1)^3 and (cx, cy, cz) the sphere's centre relative to its lower corner (node i owns the
   cell [i, i + 1), as the DEM ownership does; pitfall 11 of the peer notes).

   Cells wholly inside or outside are exactly 1 or 0. A cell the surface cuts is split into
   eight, COVERAGE_DEPTH times, and each smallest piece h^3 the surface still cuts takes the
   linear estimate clamp(1/2 + (R - d)/h - 0.084 h/R) of its centre's distance d (TCLB's
   curvature-corrected estimate, applied at h = 1/4 instead of 1). Measured worst error of the
   summed coverage of a sphere against its volume, over random centres: 0.08% at R = 2.5, 0.013%
   at R = 5, 0.36% at R = 1 (tests/solver/test_coverage.py asserts 0.5% and 0.1%). */
#define COVERAGE_DEPTH 2

double CoverageCell(double cx, double cy, double cz, double R);

#endif
