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

/* PETSc's traceback lists every option not yet used after the message of any error: before a
 * solve that is every solver option, so the list misleads (and grit names a misspelt option
 * itself). Marked as used, the options are not listed. */
PetscErrorCode GritQuietErrorHandler(MPI_Comm comm, int line, const char *fun, const char *file, PetscErrorCode n, PetscErrorType p, const char *mess, void *ctx)
{
  if (p == PETSC_ERROR_INITIAL) {
    PetscInt n_left = 0;
    char   **names = NULL, **values = NULL;
    if (!PetscOptionsLeftGet(NULL, &n_left, &names, &values)) {
      for (PetscInt i = 0; i < n_left; i++) {
        char      name[256];
        PetscBool set;
        snprintf(name, sizeof name, "-%s", names[i]);
        (void)PetscOptionsHasName(NULL, NULL, name, &set); /* a query marks it used */
      }
      (void)PetscOptionsLeftRestore(NULL, &n_left, &names, &values);
    }
  }
  return PetscTraceBackErrorHandler(comm, line, fun, file, n, p, mess, ctx);
}
