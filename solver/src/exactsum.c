#include "exactsum.h"
#include "log.h"

static void ExactSumOp(void *in, void *inout, int *len, MPI_Datatype *type)
{
  const ExactInt *a = (const ExactInt *)in;
  ExactInt       *b = (ExactInt *)inout;

  (void)type;
  for (int i = 0; i < *len; i++) b[i] += a[i];
}

PetscErrorCode ExactAllreduce(MPI_Comm comm, ExactInt v[], PetscMPIInt n)
{
  MPI_Datatype type;
  MPI_Op       op;

  PetscFunctionBeginUser;
  PetscCallMPI(MPI_Type_contiguous(sizeof(ExactInt), MPI_BYTE, &type));
  PetscCallMPI(MPI_Type_commit(&type));
  PetscCallMPI(MPI_Op_create(ExactSumOp, 1, &op));
  LogTraffic(TRAFFIC_REDUCTIONS, (size_t)n * sizeof(ExactInt));
  PetscCallMPI(MPI_Allreduce(MPI_IN_PLACE, v, n, type, op, comm));
  PetscCallMPI(MPI_Op_free(&op));
  PetscCallMPI(MPI_Type_free(&type));
  PetscFunctionReturn(0);
}
