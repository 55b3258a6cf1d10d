#include <math.h>
#include "exchange.h"
#include "record.h"
#include "../log.h"
#include "../decomposition.h"

#define FORWARD_WIDTH 12 // x[3], v[3], w[3], and with the frames shift[3]

PetscErrorCode DEMDomainCreate(DM da, PetscBool walls, PetscReal offset, DEMDomain *dom)
{
  const PetscInt    *own[3];
  const PetscMPIInt *nb;
  PetscInt           M[3], P[3], s[3], l[3];

  PetscFunctionBeginUser;
  PetscCall(PetscMemzero(dom, sizeof(*dom)));
  PetscCall(PetscObjectGetComm((PetscObject)da, &dom->comm));
  PetscCallMPI(MPI_Comm_rank(dom->comm, &dom->rank));
  PetscCall(DMDAGetInfo(da, NULL, &M[0], &M[1], &M[2], &P[0], &P[1], &P[2], NULL, NULL, NULL, NULL, NULL, NULL));
  PetscCall(DMDAGetCorners(da, &s[0], &s[1], &s[2], &l[0], &l[1], &l[2]));
  PetscCall(DMDAGetOwnershipRanges(da, &own[0], &own[1], &own[2]));
  PetscCall(DMDAGetNeighbors(da, &nb));
  dom->offset = offset;
  for (int d = 0; d < 3; d++) {
    const PetscReal o = d == 1 ? offset : 0;
    dom->nodes[d]    = M[d];
    dom->L[d]        = (PetscReal)M[d] - 2 * o;
    dom->periodic[d] = (PetscBool)(d != 1 || !walls);
    dom->lo[d]       = (PetscReal)s[d] - o;
    dom->hi[d]       = (PetscReal)(s[d] + l[d]) - o;
    dom->P[d]        = P[d];
    PetscCall(PetscMalloc1(P[d] + 1, &dom->edge[d]));
    dom->edge[d][0] = 0;
    for (PetscInt k = 0; k < P[d]; k++) {
      dom->edge[d][k + 1] = dom->edge[d][k] + own[d][k];
      if (dom->edge[d][k] == s[d]) dom->coord[d] = k;
    }
    for (int side = 0; side < 2; side++) {
      const int   o[3] = {d == 0 ? 2 * side - 1 : 0, d == 1 ? 2 * side - 1 : 0, d == 2 ? 2 * side - 1 : 0};
      PetscMPIInt r    = nb[(o[2] + 1) * 9 + (o[1] + 1) * 3 + (o[0] + 1)];
      dom->nb[d][side] = r < 0 ? MPI_PROC_NULL : r;
    }
  }
  if (walls && s[1] == 0) dom->nb[1][0] = MPI_PROC_NULL;
  if (walls && s[1] + l[1] == M[1]) dom->nb[1][1] = MPI_PROC_NULL;
  PetscFunctionReturn(0);
}

PetscErrorCode DEMDomainSetHalo(DEMDomain *dom, PetscReal halo)
{
  PetscInt k = 0;

  PetscFunctionBeginUser;
  for (PetscInt q = 0; q < dom->nswap; q++) PetscCall(PetscFree(dom->swap[q].list));
  PetscCall(PetscFree(dom->swap));
  dom->halo  = halo;
  dom->nswap = 0;
  for (int d = 0; d < 3; d++) {
    PetscBool returns;
    dom->hops[d] = DecompositionHops(dom->edge[d], dom->P[d], dom->periodic[d], halo, &returns);
    PetscCheck(!returns, dom->comm, PETSC_ERR_SUP, "the %" PetscInt_FMT " subdomains along dimension %d are too thin for a halo of %g nodes across the period: a particle would come back to its own rank as a ghost of another", dom->P[d], d, (double)halo);
    dom->nswap += 2 * dom->hops[d];
  }
  PetscCall(PetscCalloc1(dom->nswap + 1, &dom->swap));
  for (int d = 0; d < 3; d++)
    for (PetscInt h = 0; h < dom->hops[d]; h++)
      for (int side = 0; side < 2; side++, k++) {
        dom->swap[k].d    = d;
        dom->swap[k].side = side;
        dom->swap[k].hop  = (int)h + 1;
      }
  PetscFunctionReturn(0);
}

PetscErrorCode DEMDomainDestroy(DEMDomain *dom)
{
  PetscFunctionBeginUser;
  for (int d = 0; d < 3; d++) PetscCall(PetscFree(dom->edge[d]));
  for (PetscInt k = 0; k < dom->nswap; k++) PetscCall(PetscFree(dom->swap[k].list));
  PetscCall(PetscFree(dom->swap));
  PetscCall(PetscFree(dom->sendbuf));
  PetscCall(PetscFree(dom->recvbuf));
  PetscCall(PetscFree(dom->need));
  for (int side = 0; side < 2; side++) {
    PetscCall(PetscFree(dom->fsend[side]));
    PetscCall(PetscFree(dom->frecv[side]));
  }
  PetscFunctionReturn(0);
}

PetscInt DEMDomainOwnerIndex(const DEMDomain *dom, int d, PetscReal x)
{
  PetscInt node = (PetscInt)floor(x + (d == 1 ? dom->offset : 0)), k = 0;

  node = PetscMin(PetscMax(node, 0), dom->nodes[d] - 1);
  while (k < dom->P[d] - 1 && node >= dom->edge[d][k + 1]) k++;
  return k;
}

static PetscErrorCode Reserve(PetscReal **buf, size_t *cap, size_t need)
{
  PetscReal *q;

  PetscFunctionBeginUser;
  if (need <= *cap) PetscFunctionReturn(0);
  need = PetscMax(need, 2 * *cap);
  PetscCall(PetscMalloc1(need, &q));
  if (*cap) PetscCall(PetscArraycpy(q, *buf, *cap)); // the migration packs as it grows
  PetscCall(PetscFree(*buf));
  *buf = q;
  *cap = need;
  PetscFunctionReturn(0);
}

/* Send n doubles to dest and receive what source sends, growing the receive buffer. */
static PetscErrorCode Swap(DEMDomain *dom, PetscMPIInt dest, PetscMPIInt source, PetscInt n, PetscInt *m, int tag)
{
  PetscMPIInt sn = (PetscMPIInt)n, rn = 0;

  PetscFunctionBeginUser;
  if (dest == dom->rank && source == dom->rank) { // a periodic image of this rank's own: a copy
    PetscCall(Reserve(&dom->recvbuf, &dom->recvcap, (size_t)n + 1));
    PetscCall(PetscArraycpy(dom->recvbuf, dom->sendbuf, n));
    *m = n;
    PetscFunctionReturn(0);
  }
  if (dest != MPI_PROC_NULL) { // the count, then the values
    LogTraffic(TRAFFIC_PARTICLES, sizeof(sn));
    LogTraffic(TRAFFIC_PARTICLES, (size_t)n * sizeof(PetscReal));
  }
  PetscCallMPI(MPI_Sendrecv(&sn, 1, MPI_INT, dest, tag, &rn, 1, MPI_INT, source, tag, dom->comm, MPI_STATUS_IGNORE));
  if (source == MPI_PROC_NULL) rn = 0;
  PetscCall(Reserve(&dom->recvbuf, &dom->recvcap, (size_t)rn + 1));
  PetscCallMPI(MPI_Sendrecv(dom->sendbuf, sn, MPI_DOUBLE, dest, tag + 1, dom->recvbuf, rn, MPI_DOUBLE, source, tag + 1, dom->comm, MPI_STATUS_IGNORE));
  *m = rn;
  PetscFunctionReturn(0);
}

static void WrapPeriodic(const DEMDomain *dom, PetscReal *x)
{
  for (int d = 0; d < 3; d++) {
    if (!dom->periodic[d]) continue;
    if (x[d] >= dom->L[d]) x[d] -= dom->L[d];
    else if (x[d] < 0) x[d] += dom->L[d];
    if (x[d] >= dom->L[d]) x[d] = 0; // -tiny + L rounds to L
  }
}

PetscErrorCode DEMMigrate(DEMDomain *dom, Particles *p)
{

  PetscFunctionBeginUser;
  PetscCall(PetscLogEventBegin(LOG_DEM_EXCHANGE, 0, 0, 0, 0));
  p->n         = p->nlocal; // ghosts are rebuilt afterwards
  dom->outside = 0;
  for (PetscInt i = 0; i < p->nlocal; i++) {
    WrapPeriodic(dom, &p->x[3 * i]);
    if (!dom->periodic[1] && (p->x[3 * i + 1] < 0 || p->x[3 * i + 1] > dom->L[1])) dom->outside++;
  }
  for (int d = 0; d < 3; d++) {
    if (dom->P[d] == 1) continue;
    for (int side = 0; side < 2; side++) {
      size_t   k = 0;
      PetscInt m;
      for (PetscInt i = 0; i < p->nlocal;) {
        const PetscInt to = DEMDomainOwnerIndex(dom, d, p->x[3 * i + d]);
        PetscInt       hop = to - dom->coord[d]; // subdomains to go, the short way round when periodic
        if (dom->periodic[d] && 2 * hop > dom->P[d]) hop -= dom->P[d];
        if (dom->periodic[d] && 2 * hop < -dom->P[d]) hop += dom->P[d];
        if (!hop || (side == 1) != (hop > 0)) {
          i++;
          continue;
        }
        PetscCheck(hop == 1 || hop == -1, PETSC_COMM_SELF, PETSC_ERR_PLIB, "particle %" PetscInt64_FMT " moved more than one subdomain between rebuilds", p->id[i]);
        PetscCall(Reserve(&dom->sendbuf, &dom->sendcap, k + RECORD_FIXED + 4 * (size_t)p->nhist[i]));
        ParticleRecordPack(p, i, dom->sendbuf + k);
        k += (size_t)RecordLength(dom->sendbuf + k);
        ParticlesCopy(p, i, p->nlocal - 1);
        p->nlocal--;
        p->n--;
      }
      PetscCall(Swap(dom, dom->nb[d][side], dom->nb[d][1 - side], (PetscInt)k, &m, 100 + 2 * (2 * d + side)));
      for (PetscInt q = 0; q < m; q += RecordLength(dom->recvbuf + q)) PetscCall(ParticleRecordUnpack(p, dom->recvbuf + q));
    }
  }
  for (PetscInt i = 0; i < p->nlocal; i++)
    for (int e = 0; e < 3; e++) {
      p->xb[3 * i + e]    = p->x[3 * i + e];
      p->shift[3 * i + e] = 0;
    }
  PetscCall(PetscLogEventEnd(LOG_DEM_EXCHANGE, 0, 0, 0, 0));
  PetscFunctionReturn(0);
}

/* The period shift of what a swap along d sends across this rank's face on side: +L down
   through y = 0, -L up through y = L, else none. */
static inline PetscReal FaceShift(const DEMDomain *dom, int d, int side)
{
  return side == 0 ? (dom->lo[d] == 0 ? dom->L[d] : 0) : (dom->hi[d] == dom->L[d] ? -dom->L[d] : 0);
}

static PetscErrorCode ListAppend(DEMSwap *sw, PetscInt i)
{
  PetscFunctionBeginUser;
  if (sw->nlist >= sw->caplist) {
    PetscInt *q;
    sw->caplist = PetscMax(64, 2 * sw->caplist);
    PetscCall(PetscMalloc1(sw->caplist, &q));
    if (sw->nlist) PetscCall(PetscArraycpy(q, sw->list, sw->nlist));
    PetscCall(PetscFree(sw->list));
    sw->list = q;
  }
  sw->list[sw->nlist++] = i;
  PetscFunctionReturn(0);
}

/* Swaps go by dimension, then hop, then side. The first hop of either side sends from all that
   is stored when the dimension begins (owned particles and the ghosts of earlier dimensions);
   a later hop forwards, of what the same side's last hop received, what still lies within the
   halo of the face it crosses (LAMMPS Comm::borders with several needs). */
PetscErrorCode DEMBorders(DEMDomain *dom, Particles *p)
{
  PetscInt last = 0; // the stored particles when the current dimension began

  PetscFunctionBeginUser;
  PetscCall(PetscLogEventBegin(LOG_DEM_EXCHANGE, 0, 0, 0, 0));
  p->n = p->nlocal;
  for (PetscInt q = 0; q < dom->nswap; q++) {
    DEMSwap        *sw = &dom->swap[q];
    const int       d = sw->d, side = sw->side;
    const PetscReal shift = FaceShift(dom, d, side);
    PetscInt        from, to, m;

    if (sw->hop == 1 && side == 0) last = p->n; // a new dimension: ghosts of earlier ones travel on (edges and corners)
    from      = sw->hop == 1 ? 0 : dom->swap[q - 2].first; // the same side's last hop received these
    to        = sw->hop == 1 ? last : dom->swap[q - 2].first + dom->swap[q - 2].nrecv;
    sw->nlist = 0;
    if (dom->nb[d][side] != MPI_PROC_NULL)
      for (PetscInt i = from; i < to; i++) {
        const PetscReal xb = p->xb[3 * i + d];
        if (side == 0 ? xb < dom->lo[d] + dom->halo : xb >= dom->hi[d] - dom->halo) PetscCall(ListAppend(sw, i));
      }
    PetscCall(Reserve(&dom->sendbuf, &dom->sendcap, (size_t)sw->nlist * BORDER_WIDTH + 1));
    for (PetscInt k = 0; k < sw->nlist; k++) ParticleBorderPack(p, sw->list[k], d, shift, dom->sendbuf + (size_t)k * BORDER_WIDTH);
    PetscCall(Swap(dom, dom->nb[d][side], dom->nb[d][1 - side], sw->nlist * BORDER_WIDTH, &m, 200 + 2 * (2 * d + side)));
    m /= BORDER_WIDTH;
    PetscCall(ParticlesReserve(p, p->n + m));
    sw->first = p->n;
    sw->nrecv = m;
    for (PetscInt k = 0; k < m; k++) {
      const PetscReal *b = dom->recvbuf + (size_t)k * BORDER_WIDTH;
      const PetscInt   i = p->n++;
      if (dom->nb[d][side] == dom->rank) { // sent to itself: an image of an owned particle
        const PetscInt src = sw->list[k];
        p->image_of[i]     = src < p->nlocal ? src : p->image_of[src];
      } else p->image_of[i] = -1;
      ParticleBorderUnpack(p, i, b);
    }
  }
  /* Which ghosts the contacts need refreshed between rebuilds: those of other ranks, and the
     images of this rank's own particles that another rank, or a needed image, is made from
     (swaps in reverse: an image comes after what it copies). */
  if (p->n > dom->capneed) {
    dom->capneed = PetscMax(p->n, 2 * dom->capneed);
    PetscCall(PetscFree(dom->need));
    PetscCall(PetscMalloc1(dom->capneed, &dom->need));
  }
  for (PetscInt i = 0; i < p->n; i++) dom->need[i] = (unsigned char)(i >= p->nlocal && p->image_of[i] < 0);
  for (PetscInt q = dom->nswap - 1; q >= 0; q--) {
    const DEMSwap  *sw   = &dom->swap[q];
    const PetscBool self = (PetscBool)(dom->nb[sw->d][sw->side] == dom->rank);
    for (PetscInt k = 0; k < sw->nlist; k++)
      if (!self || dom->need[sw->first + k]) dom->need[sw->list[k]] = 1;
  }
  PetscCall(PetscLogEventEnd(LOG_DEM_EXCHANGE, 0, 0, 0, 0));
  PetscFunctionReturn(0);
}

/* field holds width values per stored particle; what ghosts hold is added to the particle they
   copy, walking the swaps of the last DEMBorders in reverse (ghosts of ghosts first). */
PetscErrorCode DEMReverseSum(DEMDomain *dom, Particles *p, PetscReal *field, PetscInt width)
{
  PetscFunctionBeginUser;
  PetscCall(PetscLogEventBegin(LOG_DEM_EXCHANGE, 0, 0, 0, 0));
  for (PetscInt q = dom->nswap - 1; q >= 0; q--) {
    const DEMSwap *sw = &dom->swap[q];
    const int      d = sw->d, side = sw->side;
    PetscInt       m;
    PetscCall(Reserve(&dom->sendbuf, &dom->sendcap, (size_t)sw->nrecv * width + 1));
    for (PetscInt k = 0; k < sw->nrecv * width; k++) dom->sendbuf[k] = field[(size_t)sw->first * width + k];
    PetscCall(Swap(dom, dom->nb[d][1 - side], dom->nb[d][side], sw->nrecv * width, &m, 300 + 2 * (2 * d + side)));
    PetscCheck(m == sw->nlist * width, PETSC_COMM_SELF, PETSC_ERR_PLIB, "reverse sum: %" PetscInt_FMT " values back for %" PetscInt_FMT " sent", m, sw->nlist * width);
    for (PetscInt k = 0; k < sw->nlist; k++)
      for (PetscInt e = 0; e < width; e++) field[(size_t)sw->list[k] * width + e] += dom->recvbuf[(size_t)k * width + e];
  }
  PetscCall(PetscLogEventEnd(LOG_DEM_EXCHANGE, 0, 0, 0, 0));
  PetscFunctionReturn(0);
}

/* Forward communication (LAMMPS comm->forward_comm) between rebuilds: each ghost gets its
   owner's position x, velocity and angular velocity, and with frames its period shift (xb = x +
   shift, the shift of the swaps added), along the lists of the last DEMBorders, in the same order,
   so ghosts of ghosts get the new values too. A rank's images of its own particles are copied in
   place, or left as they are when the caller reads only the particles themselves. The two sides
   of one hop go at once: neither sends what the other brings. */
PetscErrorCode DEMForward(DEMDomain *dom, Particles *p, PetscBool frames, PetscBool images)
{
  const PetscInt width = frames ? FORWARD_WIDTH : FORWARD_WIDTH - 3;

  PetscFunctionBeginUser;
  PetscCall(PetscLogEventBegin(LOG_DEM_EXCHANGE, 0, 0, 0, 0));
  for (PetscInt q0 = 0; q0 < dom->nswap; q0 += 2) { // swaps q0 (side 0) and q0 + 1 (side 1): one hop
    MPI_Request req[4];
    PetscMPIInt nreq = 0;
    const int   d = dom->swap[q0].d;
    if (dom->nb[d][0] == MPI_PROC_NULL && dom->nb[d][1] == MPI_PROC_NULL) continue;
    for (int side = 0; side < 2; side++) {
      const DEMSwap  *sw    = &dom->swap[q0 + side];
      const PetscReal shift = FaceShift(dom, d, side);
      PetscReal      *sb, *rb;

      if (dom->nb[d][side] == dom->rank) {
        for (PetscInt k = 0; k < sw->nrecv; k++) {
          const PetscInt i = sw->list[k], g = sw->first + k;
          if (!images && !dom->need[g]) continue; // an image the contacts never read: they read the particle itself
          for (int e = 0; e < 3; e++) {
            p->x[3 * g + e] = p->x[3 * i + e];
            p->v[3 * g + e] = p->v[3 * i + e];
            p->w[3 * g + e] = p->w[3 * i + e];
          }
          if (frames)
            for (int e = 0; e < 3; e++) {
              const PetscReal s = p->shift[3 * i + e] + (e == d ? shift : 0);
              p->shift[3 * g + e] = s;
              p->xb[3 * g + e]    = p->x[3 * g + e] + s;
            }
        }
        continue;
      }
      PetscCall(Reserve(&dom->fsend[side], &dom->fsendcap[side], (size_t)sw->nlist * width + 1));
      PetscCall(Reserve(&dom->frecv[side], &dom->frecvcap[side], (size_t)sw->nrecv * width + 1));
      sb = dom->fsend[side];
      rb = dom->frecv[side];
      PetscCallMPI(MPI_Irecv(rb, (PetscMPIInt)(sw->nrecv * width), MPI_DOUBLE, dom->nb[d][1 - side], 500 + 2 * d + side, dom->comm, &req[nreq++]));
      for (PetscInt k = 0; k < sw->nlist; k++) {
        const PetscInt i = sw->list[k];
        PetscReal     *b = sb + (size_t)k * width;
        for (int e = 0; e < 3; e++) {
          b[e]     = p->x[3 * i + e];
          b[3 + e] = p->v[3 * i + e];
          b[6 + e] = p->w[3 * i + e];
          if (frames) b[9 + e] = p->shift[3 * i + e] + (e == d ? shift : 0);
        }
      }
      if (dom->nb[d][side] != MPI_PROC_NULL) LogTraffic(TRAFFIC_PARTICLES, (size_t)sw->nlist * width * sizeof(PetscReal));
      PetscCallMPI(MPI_Isend(sb, (PetscMPIInt)(sw->nlist * width), MPI_DOUBLE, dom->nb[d][side], 500 + 2 * d + side, dom->comm, &req[nreq++]));
    }
    if (!nreq) continue;
    PetscCallMPI(MPI_Waitall(nreq, req, MPI_STATUSES_IGNORE));
    for (int side = 0; side < 2; side++) {
      const DEMSwap *sw = &dom->swap[q0 + side];
      if (dom->nb[d][side] == dom->rank) continue;
      for (PetscInt k = 0; k < sw->nrecv; k++) {
        const PetscReal *b = dom->frecv[side] + (size_t)k * width;
        const PetscInt   g = sw->first + k;
        for (int e = 0; e < 3; e++) {
          p->x[3 * g + e] = b[e];
          p->v[3 * g + e] = b[3 + e];
          p->w[3 * g + e] = b[6 + e];
          if (frames) {
            p->shift[3 * g + e] = b[9 + e];
            p->xb[3 * g + e]    = b[e] + b[9 + e];
          }
        }
      }
    }
  }
  PetscCall(PetscLogEventEnd(LOG_DEM_EXCHANGE, 0, 0, 0, 0));
  PetscFunctionReturn(0);
}

/* Forward communication (LAMMPS comm->forward_comm): the velocity and angular velocity of every
   owned particle go to its ghosts along the lists of the last DEMBorders, in the same order,
   so ghosts of ghosts get the new values too. Positions stay as DEMBorders left them. */
PetscErrorCode DEMForwardVelocities(DEMDomain *dom, Particles *p)
{
  PetscFunctionBeginUser;
  PetscCall(PetscLogEventBegin(LOG_DEM_EXCHANGE, 0, 0, 0, 0));
  for (PetscInt q = 0; q < dom->nswap; q++) {
    const DEMSwap *sw = &dom->swap[q];
    const int      d = sw->d, side = sw->side;
    PetscInt       m;
    PetscCall(Reserve(&dom->sendbuf, &dom->sendcap, (size_t)sw->nlist * 6 + 1));
    for (PetscInt k = 0; k < sw->nlist; k++) {
      const PetscInt i = sw->list[k];
      for (int e = 0; e < 3; e++) {
        dom->sendbuf[6 * k + e]     = p->v[3 * i + e];
        dom->sendbuf[6 * k + 3 + e] = p->w[3 * i + e];
      }
    }
    PetscCall(Swap(dom, dom->nb[d][side], dom->nb[d][1 - side], sw->nlist * 6, &m, 400 + 2 * (2 * d + side)));
    PetscCheck(m == sw->nrecv * 6, PETSC_COMM_SELF, PETSC_ERR_PLIB, "forward: %" PetscInt_FMT " values for %" PetscInt_FMT " ghosts", m, sw->nrecv);
    for (PetscInt k = 0; k < sw->nrecv; k++) {
      const PetscInt i = sw->first + k;
      for (int e = 0; e < 3; e++) {
        p->v[3 * i + e] = dom->recvbuf[6 * k + e];
        p->w[3 * i + e] = dom->recvbuf[6 * k + 3 + e];
      }
    }
  }
  PetscCall(PetscLogEventEnd(LOG_DEM_EXCHANGE, 0, 0, 0, 0));
  PetscFunctionReturn(0);
}
