#include <stdlib.h>
#include "decomposition.h"

PetscInt DecompositionHops(const PetscInt edge[], PetscInt P, PetscBool periodic, PetscReal halo, PetscBool *returns)
{
  const PetscInt n = edge[P];
  PetscInt       hops = 0, thickest = 0;

  for (PetscInt j = 0; j < P; j++) thickest = PetscMax(thickest, edge[j + 1] - edge[j]);
  if (returns) *returns = (PetscBool)(periodic && P > 1 && (PetscReal)(n - thickest) < halo);
  if (!periodic && P == 1) return 0; // no neighbour at all
  for (PetscInt j = 0; j < P; j++)
    for (int dir = -1; dir <= 1; dir += 2) {
      /* the parts beyond part j's face on side dir, one by one, while the halo reaches into them */
      PetscReal covered = 0;
      PetscInt  h = 0, k = j;
      for (;;) {
        k += dir;
        if (k < 0 || k >= P) {
          if (!periodic) break;
          k = (k + P) % P;
        }
        if (covered >= halo) break;
        h++;
        covered += (PetscReal)(edge[k + 1] - edge[k]);
      }
      hops = PetscMax(hops, h);
    }
  return hops;
}

PetscBool DecompositionWorkable(PetscInt n, PetscInt P, PetscBool periodic, PetscReal halo)
{
  const PetscInt thickest = n / P + (n % P ? 1 : 0);

  if (P < 1 || P > n) return PETSC_FALSE;
  return (PetscBool)(!(halo > 0) || !periodic || P == 1 || (PetscReal)(n - thickest) >= halo);
}

PetscBool DecompositionGrid(PetscInt ny, PetscInt nz, PetscBool periodic_y, PetscReal halo, PetscInt size, PetscInt grid[3])
{
  PetscReal best = PETSC_MAX_REAL;

  grid[0] = 1;
  grid[1] = grid[2] = 0;
  for (PetscInt py = 1; py <= PetscMin(size, ny); py++) {
    const PetscInt pz = size / py;
    if (py * pz != size || !DecompositionWorkable(ny, py, periodic_y, halo) || !DecompositionWorkable(nz, pz, PETSC_TRUE, halo)) continue;
    const PetscReal surface = (PetscReal)ny / py + (PetscReal)nz / pz; // halo area per rank over nx
    if (surface < best) {
      best    = surface;
      grid[1] = py;
      grid[2] = pz;
    }
  }
  return grid[1] ? PETSC_TRUE : PETSC_FALSE;
}

PetscInt64 DecompositionMaxRanks(PetscInt ny, PetscInt nz, PetscBool periodic_y, PetscReal halo)
{
  PetscInt py = 0, pz = 0;

  for (PetscInt P = 1; P <= ny; P++)
    if (DecompositionWorkable(ny, P, periodic_y, halo)) py = P;
  for (PetscInt P = 1; P <= nz; P++)
    if (DecompositionWorkable(nz, P, PETSC_TRUE, halo)) pz = P;
  return (PetscInt64)py * pz;
}
