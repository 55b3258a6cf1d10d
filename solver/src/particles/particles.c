#include "particles.h"

PetscLogEvent LOG_DEM_EXCHANGE, LOG_DEM_FORCE, LOG_DEM_NEIGHBOR, LOG_DEM_PACKING;

PetscErrorCode ParticlesLogRegister(void)
{
  PetscClassId classid;

  PetscFunctionBeginUser;
  PetscCall(PetscClassIdRegister("lbdem-dem", &classid));
  PetscCall(PetscLogEventRegister("DEMExchange", classid, &LOG_DEM_EXCHANGE));
  PetscCall(PetscLogEventRegister("DEMForce", classid, &LOG_DEM_FORCE));
  PetscCall(PetscLogEventRegister("DEMNeighbor", classid, &LOG_DEM_NEIGHBOR));
  PetscCall(PetscLogEventRegister("DEMPacking", classid, &LOG_DEM_PACKING));
  PetscFunctionReturn(0);
}

PetscErrorCode ParticlesCreate(Particles *p)
{
  PetscFunctionBeginUser;
  PetscCall(PetscMemzero(p, sizeof(*p)));
  PetscCall(ParticlesReserve(p, 64));
  PetscFunctionReturn(0);
}

#define GROW(ptr, type, width) \
  do { \
    type *q_; \
    PetscCall(PetscMalloc1((size_t)(width) * cap, &q_)); \
    if (p->cap) PetscCall(PetscArraycpy(q_, ptr, (size_t)(width) * p->cap)); \
    PetscCall(PetscFree(ptr)); \
    ptr = q_; \
  } while (0)

PetscErrorCode ParticlesReserve(Particles *p, PetscInt cap)
{
  PetscFunctionBeginUser;
  if (cap <= p->cap) PetscFunctionReturn(0);
  cap = PetscMax(cap, 2 * p->cap);
  GROW(p->id, PetscInt64, 1);
  GROW(p->species, PetscInt, 1);
  GROW(p->radius, PetscReal, 1);
  GROW(p->mass, PetscReal, 1);
  GROW(p->inertia, PetscReal, 1);
  GROW(p->x, PetscReal, 3);
  GROW(p->xb, PetscReal, 3);
  GROW(p->shift, PetscReal, 3);
  GROW(p->image_of, PetscInt, 1);
  GROW(p->v, PetscReal, 3);
  GROW(p->w, PetscReal, 3);
  GROW(p->f, PetscReal, 3);
  GROW(p->t, PetscReal, 3);
  GROW(p->fh, PetscReal, 3);
  GROW(p->th, PetscReal, 3);
  GROW(p->vc, PetscReal, 3);
  GROW(p->wc, PetscReal, 3);
  GROW(p->nhist, PetscInt, 1);
  GROW(p->hkey, PetscInt64, PARTICLES_MAX_CONTACTS);
  GROW(p->hs, PetscReal, 3 * PARTICLES_MAX_CONTACTS);
  p->cap = cap;
  PetscFunctionReturn(0);
}

PetscErrorCode ParticlesDestroy(Particles *p)
{
  PetscFunctionBeginUser;
  PetscCall(PetscFree(p->id));
  PetscCall(PetscFree(p->species));
  PetscCall(PetscFree(p->radius));
  PetscCall(PetscFree(p->mass));
  PetscCall(PetscFree(p->inertia));
  PetscCall(PetscFree(p->x));
  PetscCall(PetscFree(p->xb));
  PetscCall(PetscFree(p->shift));
  PetscCall(PetscFree(p->image_of));
  PetscCall(PetscFree(p->v));
  PetscCall(PetscFree(p->w));
  PetscCall(PetscFree(p->f));
  PetscCall(PetscFree(p->t));
  PetscCall(PetscFree(p->fh));
  PetscCall(PetscFree(p->th));
  PetscCall(PetscFree(p->vc));
  PetscCall(PetscFree(p->wc));
  PetscCall(PetscFree(p->nhist));
  PetscCall(PetscFree(p->hkey));
  PetscCall(PetscFree(p->hs));
  p->n = p->nlocal = p->cap = 0;
  PetscFunctionReturn(0);
}

PetscErrorCode ParticlesAddOwned(Particles *p, PetscInt64 id, PetscInt species, PetscReal radius, PetscReal density, const PetscReal x[3], const PetscReal v[3])
{
  const PetscInt i = p->nlocal;

  PetscFunctionBeginUser;
  PetscCheck(p->n == p->nlocal, PETSC_COMM_SELF, PETSC_ERR_ORDER, "owned particles are added before any ghosts");
  PetscCall(ParticlesReserve(p, i + 1));
  p->id[i]      = id;
  p->species[i] = species;
  p->radius[i]  = radius;
  p->mass[i]    = density * 4.0 / 3.0 * PETSC_PI * radius * radius * radius;
  p->inertia[i] = 0.4 * p->mass[i] * radius * radius; // solid sphere
  p->image_of[i] = -1;
  for (int d = 0; d < 3; d++) {
    p->x[3 * i + d]  = x[d];
    p->xb[3 * i + d]    = x[d];
    p->shift[3 * i + d] = 0;
    p->v[3 * i + d]     = v[d];
    p->w[3 * i + d]  = 0;
    p->f[3 * i + d]  = 0;
    p->t[3 * i + d]  = 0;
    p->fh[3 * i + d] = 0;
    p->th[3 * i + d] = 0;
    p->vc[3 * i + d] = v[d];
    p->wc[3 * i + d] = 0;
  }
  p->nhist[i] = 0;
  p->nlocal++;
  p->n++;
  PetscFunctionReturn(0);
}

void ParticlesCopy(Particles *p, PetscInt dst, PetscInt src)
{
  if (dst == src) return;
  p->id[dst]      = p->id[src];
  p->species[dst] = p->species[src];
  p->radius[dst]  = p->radius[src];
  p->mass[dst]    = p->mass[src];
  p->inertia[dst]  = p->inertia[src];
  p->image_of[dst] = p->image_of[src];
  for (int d = 0; d < 3; d++) {
    p->x[3 * dst + d]     = p->x[3 * src + d];
    p->xb[3 * dst + d]    = p->xb[3 * src + d];
    p->shift[3 * dst + d] = p->shift[3 * src + d];
    p->v[3 * dst + d]  = p->v[3 * src + d];
    p->w[3 * dst + d]  = p->w[3 * src + d];
    p->f[3 * dst + d]  = p->f[3 * src + d];
    p->t[3 * dst + d]  = p->t[3 * src + d];
    p->fh[3 * dst + d] = p->fh[3 * src + d];
    p->th[3 * dst + d] = p->th[3 * src + d];
    p->vc[3 * dst + d] = p->vc[3 * src + d];
    p->wc[3 * dst + d] = p->wc[3 * src + d];
  }
  p->nhist[dst] = p->nhist[src];
  for (PetscInt k = 0; k < p->nhist[src]; k++) {
    p->hkey[PARTICLES_MAX_CONTACTS * dst + k] = p->hkey[PARTICLES_MAX_CONTACTS * src + k];
    for (int d = 0; d < 3; d++) p->hs[3 * (PARTICLES_MAX_CONTACTS * dst + k) + d] = p->hs[3 * (PARTICLES_MAX_CONTACTS * src + k) + d];
  }
}
