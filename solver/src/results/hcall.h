/* hcall.h: HCALL, the check of an HDF5 call, as PetscCall is of PETSc's. */

#ifndef LBDEM_HCALL_H
#define LBDEM_HCALL_H

#include <hdf5.h>
#include <petscsys.h>

/* An HDF5 call whose negative return (herr_t or hid_t) is an error, raised as PETSc raises
   one (as PetscCall does for PETSc's own). */
#define HCALL(call) PetscCheck((call) >= 0, PETSC_COMM_SELF, PETSC_ERR_LIB, "HDF5 call failed: %s", #call)

#endif
