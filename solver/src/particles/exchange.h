#ifndef LBDEM_EXCHANGE_H
#define LBDEM_EXCHANGE_H

#include <petscdmda.h>
#include "particles.h"

/* Particle moves over the DMDA decomposition (STYLE.md, LAMMPS comm_brick): a particle belongs
   to the rank whose subdomain holds its centre (lattice node i covers [i, i+1) in dx; in y the
   channel starts at lattice y = offset, which is nonzero where the lattice reaches into rough
   walls).
   - DEMMigrate: owned particles that left go to the neighbour that now holds them, with their
     contact history (the record carries its own length).
   - DEMBorders: ghosts, the particles within the halo of a neighbour's subdomain, one dimension
     at a time so that edges and corners come for free. Where subdomains are thinner than the
     halo, a dimension takes several swaps per side, each forwarding what the last one received
     that still lies within the halo (LAMMPS comm_brick's multiple needs), so that ghosts come
     from as many subdomains deep as the halo reaches. Ghosts keep their true (wrapped)
     coordinates in x; the period shift goes only into shift and xb = x + shift, the frame of
     the cells and the coverage. A ghost that a rank sends itself (one rank across a periodic
     dimension) is an image of one of its own particles: image_of says which.
   - DEMForward: between rebuilds, the owners' x, v and w (and where asked the frame shift) go
     to their ghosts along the lists of the last DEMBorders (LAMMPS forward_comm).
   - DEMReverseSum: values accumulated on ghosts go back to their owners, swaps in reverse.
   DEMMigrate and DEMBorders run on rebuild steps only (particles.c, dem.c): in between, a
   particle may stray from its subdomain by half the neighbour skin, which the halo includes. */

/* One swap of DEMBorders: along dimension d, to the neighbour on side (0 lower, 1 upper), hop
   1, 2, ... of that side; what it sent (list) and where what it received is stored. */
typedef struct {
  int       d, side, hop;
  PetscInt *list, nlist, caplist; // stored slots sent
  PetscInt  first, nrecv;         // received: slots first .. first + nrecv - 1
} DEMSwap;

typedef struct {
  MPI_Comm    comm;
  PetscReal   L[3];        // box lengths in dx (x, W, z)
  PetscReal   offset;      // lattice y of the channel's y = 0 (rough walls with fluid: a_w / dx)
  PetscInt    nodes[3];    // lattice nodes along each dimension
  PetscBool   periodic[3];
  PetscReal   lo[3], hi[3]; // owned box
  PetscReal   halo;         // ghost reach, dx (the neighbour skin included): DEMDomainSetHalo
  PetscMPIInt rank;
  PetscMPIInt nb[3][2];     // [dimension][lower, upper], MPI_PROC_NULL at a wall
  PetscInt    P[3], coord[3];
  PetscInt   *edge[3]; // edge[d][k]: first node of rank k along d, k = 0..P[d]
  PetscInt    hops[3];  // swaps per side along each dimension: subdomains the halo reaches across
  DEMSwap    *swap;     // the swaps of the last DEMBorders, in order (d, hop, side), for the reverse
  PetscInt    nswap;
  unsigned char *need; // per stored particle: refreshed between rebuilds even where images are not asked for
  PetscInt       capneed;
  PetscReal  *sendbuf, *recvbuf;
  size_t      sendcap, recvcap;
  PetscReal  *fsend[2], *frecv[2]; // DEMForward's, one pair per side
  size_t      fsendcap[2], frecvcap[2];
  PetscInt    outside; // owned particles found outside the walls in the last DEMMigrate
} DEMDomain;

PetscErrorCode DEMDomainCreate(DM, PetscBool walls, PetscReal offset, DEMDomain *);
/* The ghost reach (dx) and with it the swaps each dimension needs. */
PetscErrorCode DEMDomainSetHalo(DEMDomain *, PetscReal halo);
/* Subdomains that a halo of the given reach spans beyond any subdomain of a split of n nodes into
   P (PETSc's: the first n % P get one more), across a periodic length or up to a wall: the swaps
   per side. Periodic and P > 1: also whether some particle would come back to its own rank as a
   ghost from another (L - thickest < halo), which the exchange does not handle (*returns). */
PetscInt DEMDomainHops(PetscInt n, PetscInt P, PetscBool periodic, PetscReal halo, PetscBool *returns);
PetscErrorCode DEMDomainDestroy(DEMDomain *);
/* Which rank index along d holds coordinate x (clamped at walls). */
PetscInt DEMDomainOwnerIndex(const DEMDomain *, int d, PetscReal x);
PetscErrorCode DEMMigrate(DEMDomain *, Particles *);
PetscErrorCode DEMBorders(DEMDomain *, Particles *);
PetscErrorCode DEMReverseSum(DEMDomain *, Particles *, PetscReal *field, PetscInt width);
/* frames: the shifts and xb too; images: the ghosts that image this rank's own particles too. */
PetscErrorCode DEMForward(DEMDomain *, Particles *, PetscBool frames, PetscBool images);
PetscErrorCode DEMForwardVelocities(DEMDomain *, Particles *);

#endif
