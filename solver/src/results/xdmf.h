/* xdmf.h: the XDMF description of a result's snapshots, for ParaView (solver/RESULT.md).

   XdmfSetUp, then XdmfAppend once per snapshot whose datasets are whole, then XdmfClose; rank 0
   only. The file is a whole XML document at every moment, to a reader while the run goes on and
   after a kill -9 (the top of xdmf.c says how). */

#ifndef LBDEM_XDMF_H
#define LBDEM_XDMF_H

#include <petscsys.h>

/* The XDMF description of the snapshots in a result file, so ParaView opens them directly: a
   temporal collection of the fluid fields on the lattice (node-centred 3DCoRectMesh at the
   node centres) or of the particles (Polyvertex), or, where a scene has both, of spatial
   collections of the two; each a hyperslab of the growing datasets under /snapshots.

   The first snapshot writes the file whole (to a temporary file, renamed); each later one is
   appended in place, at a cost in proportion to its own text. */

typedef struct {
  PetscInt  nx, ny, nz; // fields: lattice nodes (0: no fields)
  PetscReal dx;
  PetscReal y0;        // fields: y of the first row of node centres in the particles' frame (m)
  PetscInt  particles; // particles in each snapshot (0: none)
} XdmfLayout;

typedef struct {
  XdmfLayout layout;
  char       path[PETSC_MAX_PATH_LEN]; // the XDMF file
  char       h5[PETSC_MAX_PATH_LEN];   // the result file's name as the XDMF refers to it (same folder), XML-escaped
  int        fd;                       // -1 until the first snapshot
  PetscInt   count;                    // snapshots described
  long long  flip, reserve, eof;       // offsets: the next commit's byte, the room after the last OPEN, the end
} Xdmf;

/* Nothing is written until the first snapshot. */
PetscErrorCode XdmfSetUp(Xdmf *, const char *path, const char *h5, const XdmfLayout *);
/* Describe the next snapshot, at a time (s); its datasets must be whole in the result file. */
PetscErrorCode XdmfAppend(Xdmf *, PetscReal time);
/* Close (the file keeps its room for more snapshots: see xdmf.c). */
PetscErrorCode XdmfClose(Xdmf *);

#endif
