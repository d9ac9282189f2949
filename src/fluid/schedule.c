/* When the pressure is solved. Between solves the fields and the pressure are held, so the
 * drag lags; the lag must stay below the drag relaxation time (work-precision study: solving
 * every 20 steps, 2.4 tau, went unstable in water/glycerol). The interval is the user's upper
 * bound -fluid_solve_every, capped at -fluid_solve_tau_fraction of the smallest drag time of
 * the last fields. */
#include "fluid_impl.h"

PetscBool GritFluidSolveDue(GritFluid fl, const GritDem *dem) { return (PetscBool)(dem->step >= fl->next_solve); }

PetscErrorCode GritFluidScheduleNext(GritFluid fl, const GritDem *dem)
{
  PetscFunctionBeginUser;
  fl->interval   = PetscMax(1, PetscMin(fl->solve_every, (PetscInt)(fl->tau_frac * fl->tau_min / dem->dt)));
  fl->next_solve = dem->step + fl->interval;
  PetscFunctionReturn(PETSC_SUCCESS);
}
