#include "record.h"

void ParticleBorderPack(const Particles *p, PetscInt i, int d, PetscReal shift, PetscReal *b)
{
  b[0] = (PetscReal)p->id[i];
  b[1] = p->species[i];
  b[2] = p->radius[i];
  b[3] = p->mass[i];
  b[4] = p->inertia[i];
  for (int e = 0; e < 3; e++) {
    b[5 + e]  = p->x[3 * i + e];
    b[8 + e]  = p->xb[3 * i + e] + (e == d ? shift : 0);
    b[11 + e] = p->v[3 * i + e];
    b[14 + e] = p->w[3 * i + e];
    b[17 + e] = p->shift[3 * i + e] + (e == d ? shift : 0);
  }
}

void ParticleBorderUnpack(Particles *p, PetscInt g, const PetscReal *b)
{
  p->id[g]      = (PetscInt64)b[0];
  p->species[g] = (PetscInt)b[1];
  p->radius[g]  = b[2];
  p->mass[g]    = b[3];
  p->inertia[g] = b[4];
  p->nhist[g]   = 0;
  for (int e = 0; e < 3; e++) {
    p->x[3 * g + e]     = b[5 + e];
    p->xb[3 * g + e]    = b[8 + e];
    p->v[3 * g + e]     = b[11 + e];
    p->w[3 * g + e]     = b[14 + e];
    p->shift[3 * g + e] = b[17 + e];
    p->f[3 * g + e]     = 0;
    p->t[3 * g + e]     = 0;
    p->fh[3 * g + e]    = 0;
    p->th[3 * g + e]    = 0;
  }
}

void ParticleRecordPack(const Particles *p, PetscInt i, PetscReal *b)
{
  const PetscInt MC = PARTICLES_MAX_CONTACTS;

  b[0] = (PetscReal)p->id[i];
  b[1] = p->species[i];
  b[2] = p->radius[i];
  b[3] = p->mass[i];
  b[4] = p->inertia[i];
  for (int e = 0; e < 3; e++) {
    b[5 + e]  = p->x[3 * i + e];
    b[8 + e]  = p->v[3 * i + e];
    b[11 + e] = p->w[3 * i + e];
    b[14 + e] = p->f[3 * i + e];
    b[17 + e] = p->t[3 * i + e];
    b[20 + e] = p->vc[3 * i + e];
    b[23 + e] = p->wc[3 * i + e];
    b[26 + e] = p->fh[3 * i + e];
    b[29 + e] = p->th[3 * i + e];
  }
  b[RECORD_NHIST] = p->nhist[i];
  for (PetscInt h = 0; h < p->nhist[i]; h++) {
    b[RECORD_FIXED + 4 * h] = (PetscReal)p->hkey[MC * i + h];
    for (int e = 0; e < 3; e++) b[RECORD_FIXED + 4 * h + 1 + e] = p->hs[3 * (MC * i + h) + e];
  }
}

PetscErrorCode ParticleRecordUnpack(Particles *p, const PetscReal *b)
{
  const PetscInt MC = PARTICLES_MAX_CONTACTS, i = p->nlocal;

  PetscFunctionBeginUser;
  PetscCheck(p->n == p->nlocal, PETSC_COMM_SELF, PETSC_ERR_PLIB, "a record unpacked while ghosts are stored");
  PetscCall(ParticlesReserve(p, i + 1));
  p->id[i]      = (PetscInt64)b[0];
  p->species[i] = (PetscInt)b[1];
  p->radius[i]  = b[2];
  p->mass[i]    = b[3];
  p->inertia[i]  = b[4];
  p->image_of[i] = -1;
  for (int e = 0; e < 3; e++) {
    p->x[3 * i + e]     = b[5 + e];
    p->xb[3 * i + e]    = b[5 + e];
    p->shift[3 * i + e] = 0;
    p->v[3 * i + e]  = b[8 + e];
    p->w[3 * i + e]  = b[11 + e];
    p->f[3 * i + e]  = b[14 + e];
    p->t[3 * i + e]  = b[17 + e];
    p->vc[3 * i + e] = b[20 + e];
    p->wc[3 * i + e] = b[23 + e];
    p->fh[3 * i + e] = b[26 + e];
    p->th[3 * i + e] = b[29 + e];
  }
  p->nhist[i] = (PetscInt)b[RECORD_NHIST];
  PetscCheck(p->nhist[i] >= 0 && p->nhist[i] <= MC, PETSC_COMM_SELF, PETSC_ERR_PLIB, "particle %" PetscInt64_FMT ": a record with %" PetscInt_FMT " contacts", p->id[i], p->nhist[i]);
  for (PetscInt h = 0; h < p->nhist[i]; h++) {
    p->hkey[MC * i + h] = (PetscInt64)b[RECORD_FIXED + 4 * h];
    for (int e = 0; e < 3; e++) p->hs[3 * (MC * i + h) + e] = b[RECORD_FIXED + 4 * h + 1 + e];
  }
  p->nlocal++;
  p->n++;
  PetscFunctionReturn(0);
}
