/* The fluid's log events (-log_view), registered once per process. */
#include "fluid_impl.h"

GritFluidEvents GritFluidLog;

PetscErrorCode GritFluidRegisterEvents(void)
{
  static PetscBool done = PETSC_FALSE;
  PetscFunctionBeginUser;
  if (done) PetscFunctionReturn(PETSC_SUCCESS);
  done = PETSC_TRUE;
  PetscCall(PetscLogEventRegister("GritDeposit", DM_CLASSID, &GritFluidLog.deposit));
  PetscCall(PetscLogEventRegister("GritPressure", DM_CLASSID, &GritFluidLog.pressure));
  PetscCall(PetscLogEventRegister("GritFluidForce", DM_CLASSID, &GritFluidLog.force));
  PetscFunctionReturn(PETSC_SUCCESS);
}
