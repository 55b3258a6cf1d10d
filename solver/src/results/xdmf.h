#ifndef LBDEM_XDMF_H
#define LBDEM_XDMF_H

#include <petscsys.h>

/* The XDMF description of the snapshots in a result file, so ParaView opens them directly: a
   temporal collection of the fluid fields on the lattice (node-centred 3DCoRectMesh at the
   node centres) and of the particles (Polyvertex), each a hyperslab of the growing datasets
   under /snapshots. Written to a temporary file and renamed after every snapshot. */

typedef struct {
  const char *h5;         // the result file's name, as the XDMF refers to it (same folder)
  PetscInt    nx, ny, nz; // fields: lattice nodes (0: no fields)
  PetscReal   dx;
  PetscReal   y0;         // fields: y of the first row of node centres in the particles' frame (m)
  PetscInt    particles; // particles in each snapshot (0: none)
  PetscInt    species;   // datasets under /snapshots/particles: id, radius, species (N)
  PetscInt    count;     // snapshots written
  PetscReal  *time;      // their times (s)
} XdmfLayout;

PetscErrorCode XdmfWrite(const char *path, const XdmfLayout *);

#endif
