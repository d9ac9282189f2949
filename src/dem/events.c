/* The grain engine's log events (-log_view), registered once per process. */
#include "dem_impl.h"

GritDemEvents GritDemLog;

PetscErrorCode GritDemRegisterEvents(void)
{
  static PetscBool done = PETSC_FALSE;
  PetscFunctionBeginUser;
  if (done) PetscFunctionReturn(PETSC_SUCCESS);
  done = PETSC_TRUE;
  PetscCall(PetscLogEventRegister("GritMigrate", DM_CLASSID, &GritDemLog.migrate));
  PetscCall(PetscLogEventRegister("GritGhostBuild", DM_CLASSID, &GritDemLog.ghost_build));
  PetscCall(PetscLogEventRegister("GritGhostRefresh", DM_CLASSID, &GritDemLog.ghost_refresh));
  PetscCall(PetscLogEventRegister("GritContacts", DM_CLASSID, &GritDemLog.force));
  PetscCall(PetscLogEventRegister("GritNeighList", DM_CLASSID, &GritDemLog.list));
  PetscCall(PetscLogEventRegister("GritIntegrate", DM_CLASSID, &GritDemLog.integrate));
  PetscFunctionReturn(PETSC_SUCCESS);
}
