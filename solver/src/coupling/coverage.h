#ifndef LBDEM_COVERAGE_H
#define LBDEM_COVERAGE_H

/* Solid coverage epsilon of one lattice cell by one sphere (the paper's figure 2): the fraction
   of the cell's volume inside the sphere. Lengths in lattice spacings: the cell is the unit cube
   [0, 1)^3 and (cx, cy, cz) the sphere's centre relative to its lower corner (node i owns the
   cell [i, i + 1), as the DEM ownership does; pitfall 11 of the peer notes).

   Cells wholly inside or outside are exactly 1 or 0. In a cell the surface cuts, the sphere is
   taken as a plane: normal to the direction of the cell's centre, at the radius less the mean
   sagitta h^2 / (12 R) of a sphere over a square of side h, and the cell's volume below the plane
   is exact (Scardovelli & Zaleski 2000). Spheres below COVERAGE_FINE spacings, more curved, have
   such cells split into eight first. Measured worst error of the summed coverage of a sphere
   against its volume over 200 random centres (solver/test/coverage_check.c): 0.04% at R = 2.5,
   0.04% at R = 5, 0.006% at R = 9.75, 0.6% at R = 1 (tests/solver/test_coverage.py asserts 0.5%
   at R = 2.5 and 0.1% at 5 and 9.75). The plain linear estimate clamp(1/2 + R - d) is 25% off
   at R = 1. */
#define COVERAGE_FINE 4.0

double CoverageCell(double cx, double cy, double cz, double R);

#endif
