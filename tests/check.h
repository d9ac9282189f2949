/* One line per verification check, "[ ok ]" or "[FAIL]" with the measured value and its bound;
 * failures are counted in check_nfail (the test's exit status). Shared by the solver tests. */
#pragma once
#include <petscsys.h>

static PetscInt check_nfail = 0;

static PetscErrorCode Check(PetscBool ok, const char *what, PetscReal val, PetscReal bound)
{
  PetscFunctionBeginUser;
  PetscCall(PetscPrintf(PETSC_COMM_WORLD, "  [%s] %s: %.4e (bound %.4e)\n", ok ? " ok " : "FAIL", what, (double)val, (double)bound));
  if (!ok) check_nfail++;
  PetscFunctionReturn(PETSC_SUCCESS);
}
