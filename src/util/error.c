/* An error handler that keeps the first message of an error, so that a caller can catch a
 * collective failure (a guard, a failed write) and report it in its own words. */
#include "util.h"
#include <stdio.h>

PetscErrorCode GritErrRecordInit(GritErrRecord *rec)
{
  PetscFunctionBeginUser;
  rec->msg[0] = 0;
  rec->code   = 0;
  rec->self   = PETSC_FALSE;
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritRecordErrorHandler(MPI_Comm comm, int line, const char *fun, const char *file, PetscErrorCode n, PetscErrorType p, const char *mess, void *ctx)
{
  GritErrRecord *rec = (GritErrRecord *)ctx;
  if (p == PETSC_ERROR_INITIAL && !rec->code) {
    int size = 1;
    rec->code = n;
    if (comm == PETSC_COMM_SELF) rec->self = PETSC_TRUE;
    else if (MPI_Comm_size(comm, &size) == MPI_SUCCESS && size == 1) {
      int wsize = 1;
      MPI_Comm_size(PETSC_COMM_WORLD, &wsize);
      rec->self = (PetscBool)(wsize > 1);
    }
    snprintf(rec->msg, sizeof(rec->msg), "%s (in %s, %s:%d)", mess && mess[0] ? mess : "no message", fun ? fun : "?", file ? file : "?", line);
  }
  return n;
}
