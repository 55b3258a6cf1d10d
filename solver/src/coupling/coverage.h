/* coverage.h: the solid coverage eps of one lattice cell by one sphere (the paper's figure 2).

   Lengths in lattice spacings; a pure function, the same bits wherever it is called. The method
   and its measured accuracy: solver/PSM.md "Coverage". */

#ifndef LBDEM_COVERAGE_H
#define LBDEM_COVERAGE_H

/* Solid coverage epsilon of one lattice cell by one sphere (the paper's figure 2): the fraction
   of the cell's volume inside the sphere. Lengths in lattice spacings: the cell is the unit cube
   [0, 1)^3 and (cx, cy, cz) the sphere's centre relative to its lower corner (node i owns the
   cell [i, i + 1), as the DEM ownership does; pitfall 11 of the peer notes).

   Cells wholly inside or outside are exactly 1 or 0; a cut cell takes the exact volume below a
   plane (Scardovelli & Zaleski 2000), and spheres below COVERAGE_FINE spacings have such cells
   split into eight first (solver/PSM.md "Coverage"; tests/solver/test_coverage.py asserts 0.5%
   of a sphere's volume at R = 2.5 and 0.1% at 5 and 9.75). */
#define COVERAGE_FINE 4.0

double CoverageCell(double cx, double cy, double cz, double R);

#endif
