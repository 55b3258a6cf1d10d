/* kernels.h: the per-node lattice Boltzmann maths (2.2, 2.9, 2.10), one row of nodes a call.

   Free of MPI, PETSc objects and I/O (STYLE.md rule 10): the driver in fluid.c owns the arrays,
   halos and timers. A row kernel streams and collides n nodes in place at the offsets the
   caller gives (one half of the AA pattern), fills the row's exact moment sums, and for the
   PSM gives each solid the momentum it took. Populations are deviations f_i - w_i. */

#ifndef LBDEM_KERNELS_H
#define LBDEM_KERNELS_H

#include <stddef.h>
#include <stdbool.h>
#include "../exactint.h"

typedef struct {
  double omega;    // 1 / tau
  double force[3]; // body-force density in lattice units
} KernelParams;

/* Moments of one row of nodes, from the pre-collision populations: summed in fixed x order within
   chunks of EXACT_CHUNK nodes (the row's node 0 begins one) and exactly across them, so that
   ranks that split a row at chunk edges add up to the same bits. */
typedef struct {
  ExactInt rho;    // sum of the density deviation rho - 1
  ExactInt j[3];   // sum of raw momentum sum_i c_i f_i (before the half-force shift)
  ExactInt ux;     // sum of the physical velocity u_x = (j_x + F_x/2) / rho
  ExactInt jabs;   // sum of |j_x| + |j_y| + |j_z|, a momentum scale for relative errors
  double   umax2;  // largest |u|^2 in the row
  bool     finite; // every moment finite (the sums above leave out a chunk that is not)
} KernelRowSums;

/* A covered row's solids node by node, zero where none covers (kernels.c, FillRowSolids; zero
   between rows, so the arrays must start zeroed): the weighting B (2.8), the solids' sums
   sum B_n, U = sum B_n u_n, T = sum B_n u_n u_n (diagonal Td, doubled off-diagonal To) and tr T;
   and the fluid's v_y, v_z that each solid's momentum reads. */
typedef struct {
  double *B, *Bs, *U[3], *Td[3], *To[3], *tr, *vy, *vz;
} KernelRowSolids;
#define KERNEL_ROW_SOLIDS 14 // arrays in a KernelRowSolids
/* Point rs's arrays, n doubles each, into block (KERNEL_ROW_SOLIDS n doubles, zeroed). */
void KernelRowSolidsLayout(KernelRowSolids *rs, double *block, size_t n);

/* Scratch space for one row of n nodes: n doubles in each array. */
typedef struct {
  double         *rho, *ux, *j[3], *usq;
  KernelRowSolids solids;
} KernelScratch;

/* Populations are stored as deviations f_i - w_i from the fluid at rest (see kernels.c).

   Stream and BGK-collide one row of n nodes (2.2), in place, with Guo's second-order forcing
   when forced is true: node x's population i is read at f[read[i] + x] and its new value stored
   at f[write[i] + x], where f points at the row's node 0 in population 0's slab. The caller's
   offsets make the step one of the two of the AA pattern (fluid.c), in which every node stores
   only into the 27 places it read itself; so nodes and rows may go in any order, and the lattice
   is one array. Fills *sums.

   x is periodic: after the row, the kernel copies the place that node n - 1 stored to, for the
   populations with c_x = +1, into the place just before node 0's, and node 0's, for c_x = -1,
   into the place just after node n - 1's: the x ghosts of the row (written at the nodes
   themselves), or the wrap of a row written one node shifted (written at x + c_x). That is the
   whole of the x halo where the row is all of x; where ranks split x, the fluid's exchange
   (fluid.c) overwrites every place the wrap wrote before anything reads it. Where the first of those places begins a 64-byte line (a row that starts and, for
   c_x = -1, ends on line boundaries), the caller keeps the rest of that line as padding, which
   the kernel writes whole. */
void KernelCollideStreamRow_BGK(double *f, const ptrdiff_t read[], const ptrdiff_t write[], size_t n, const KernelParams *p, KernelScratch *s, KernelRowSums *sums);
void KernelCollideStreamRow_BGKForced(double *f, const ptrdiff_t read[], const ptrdiff_t write[], size_t n, const KernelParams *p, KernelScratch *s, KernelRowSums *sums);

/* Order the streaming stores of the x ghosts before anything else reads the populations. */
void KernelStreamFence(void);

/* One solid at one node of the partially saturated method (DESIGN.md 4; the paper's 2.8-2.11):
   its share B_n of the node's weighting, its rigid-body velocity at the node, and, filled by
   the PSM row kernel below, the momentum it receives, -sum_i c_i B_n Omega^s_i. */
typedef struct {
  double B;     // B_n = B(eps) eps_n / sum eps, so that the shares add to the node's B (2.8)
  double u[3];  // u_s of this solid at the node
  double dp[3]; // out: momentum given to the solid this step
} KernelSolid;

/* The nodes of one row that solids cover, in increasing x: node c is at x[c], with weighting
   B[c] (2.8) and solids solid[first[c] .. first[c + 1] - 1]. */
typedef struct {
  size_t       n;
  const int   *x;
  const double *B;
  const int   *first;
  KernelSolid *solid;
} KernelCover;

/* A row with covered nodes (2.9): the row as above, each covered node collided instead with the
   BGK relaxation weighted by 1 - B plus each solid's
   non-equilibrium bounce-back operator (2.10)
     Omega^s_i = f_-i - f_i + f^eq_i(rho, u_s) - f^eq_-i(rho, u)
   weighted by its share B_n, so that each keeps its own operator. The body force is split by B:
   the fluid takes (1 - B) F, each solid B_n F (solver/PSM.md "Collision (2.8)-(2.10)" derives
   it). Each solid's dp gets the momentum it took, B_n (2 j - rho u - rho u_s) + B_n F; the
   row's u_x sum takes the covered nodes' (j_x + (1 - B) F_x / 2) / rho. A node no solid covers
   gets the same bits as from the plain kernel. */
void KernelCollideStreamRow_PSM(double *f, const ptrdiff_t read[], const ptrdiff_t write[], size_t n, const KernelParams *p, KernelScratch *s, KernelRowSums *sums, const KernelCover *cover);
void KernelCollideStreamRow_PSMForced(double *f, const ptrdiff_t read[], const ptrdiff_t write[], size_t n, const KernelParams *p, KernelScratch *s, KernelRowSums *sums, const KernelCover *cover);

/* Equilibrium populations, as deviations f_i - w_i, for density 1 + drho and velocity u. */
void KernelEquilibrium(double drho, const double u[3], double feq[]);

#endif
