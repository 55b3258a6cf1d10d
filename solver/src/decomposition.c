#include "decomposition.h"
#include "exactint.h"

PetscInt DecompositionGrain(int d) { return d == 0 ? EXACT_CHUNK : 1; }

void DecompositionEdges(PetscInt n, PetscInt P, PetscInt grain, PetscInt edge[])
{
  const PetscInt units = (n + grain - 1) / grain; // the last unit may be short

  for (PetscInt k = 0; k <= P; k++) edge[k] = PetscMin(n, grain * (k * (units / P) + PetscMin(k, units % P)));
}

/* The thickest of the P parts: the first, or the whole where P = 1. */
static PetscInt Thickest(PetscInt n, PetscInt P, PetscInt grain)
{
  const PetscInt units = (n + grain - 1) / grain;

  return PetscMin(n, grain * (units / P + (units % P ? 1 : 0)));
}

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

PetscBool DecompositionWorkable(PetscInt n, PetscInt P, PetscInt grain, PetscBool periodic, PetscReal halo)
{
  if (P < 1 || P > (n + grain - 1) / grain) return PETSC_FALSE;
  return (PetscBool)(!(halo > 0) || !periodic || P == 1 || (PetscReal)(n - Thickest(n, P, grain)) >= halo);
}

PetscBool DecompositionGrid(const PetscInt n[3], const PetscBool periodic[3], PetscReal halo, PetscInt size, PetscInt grid[3])
{
  PetscReal best = PETSC_MAX_REAL;

  grid[0] = grid[1] = grid[2] = 0;
  for (PetscInt px = 1; px <= size; px++) {
    if (size % px || !DecompositionWorkable(n[0], px, DecompositionGrain(0), periodic[0], halo)) continue;
    for (PetscInt py = 1; py <= size / px; py++) {
      const PetscInt pz = size / px / py;
      if (px * py * pz != size || !DecompositionWorkable(n[1], py, 1, periodic[1], halo) || !DecompositionWorkable(n[2], pz, 1, periodic[2], halo)) continue;
      /* the largest subdomain's nodes and faces: the step waits for the slowest rank */
      const PetscReal lx = (PetscReal)Thickest(n[0], px, DecompositionGrain(0)), ly = (PetscReal)Thickest(n[1], py, 1), lz = (PetscReal)Thickest(n[2], pz, 1);
      const PetscReal cost = lx * ly * lz + ly * lz + lx * lz + lx * ly; // whole numbers: ties are exact
      if (cost < best) {
        best    = cost;
        grid[0] = px;
        grid[1] = py;
        grid[2] = pz;
      }
    }
  }
  return grid[0] ? PETSC_TRUE : PETSC_FALSE;
}

PetscInt64 DecompositionMaxRanks(const PetscInt n[3], const PetscBool periodic[3], PetscReal halo)
{
  PetscInt64 ranks = 1;

  for (int d = 0; d < 3; d++) {
    PetscInt most = 0;
    for (PetscInt P = 1; P <= n[d]; P++)
      if (DecompositionWorkable(n[d], P, DecompositionGrain(d), periodic[d], halo)) most = P;
    ranks *= most;
  }
  return ranks;
}

PetscErrorCode DecompositionCreateDMDA(MPI_Comm comm, DMBoundaryType by, PetscInt nx, PetscInt ny, PetscInt nz, const PetscInt grid[3], DM *da)
{
  PetscInt *lx = NULL;

  PetscFunctionBeginUser;
  if (grid[0] > 1) { // at chunk edges (PETSc's default split would cut through chunks)
    PetscInt *edge;
    PetscCall(PetscMalloc2(grid[0] + 1, &edge, grid[0], &lx));
    DecompositionEdges(nx, grid[0], DecompositionGrain(0), edge);
    for (PetscInt k = 0; k < grid[0]; k++) lx[k] = edge[k + 1] - edge[k];
    PetscCall(DMDACreate3d(comm, DM_BOUNDARY_PERIODIC, by, DM_BOUNDARY_PERIODIC, DMDA_STENCIL_BOX, nx, ny, nz, grid[0], grid[1], grid[2], 1, 1, lx, NULL, NULL, da));
    PetscCall(PetscFree2(edge, lx));
  } else PetscCall(DMDACreate3d(comm, DM_BOUNDARY_PERIODIC, by, DM_BOUNDARY_PERIODIC, DMDA_STENCIL_BOX, nx, ny, nz, grid[0], grid[1], grid[2], 1, 1, NULL, NULL, NULL, da));
  PetscFunctionReturn(0);
}
