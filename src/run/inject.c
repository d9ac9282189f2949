/* The guards' fault injection for the tests (hidden options -guard_test_inject KIND,
 * -guard_test_step N, -guard_test_id ID; docs/reliability.md): before step N a NaN position or a
 * lost grain, after step N an infinite velocity, a grain thrown out of the cell or a NaN in the
 * pressure. */
#include "run.h"

static PetscErrorCode SetOwned(GritSim sim, PetscInt field, PetscReal val)
{
  GritGrains *g = &sim->dem.gr;
  PetscFunctionBeginUser;
  for (PetscInt i = 0; i < g->nown; i++)
    if (g->in[GI_ID][i] == sim->guard.inject_id) g->re[field][i] = val;
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritInjectFault(GritSim sim, PetscBool after)
{
  GritGuard *gd  = &sim->guard;
  GritDem   *dem = &sim->dem;
  PetscBool  is;
  PetscFunctionBeginUser;
  if (!gd->inject[0] || dem->step != gd->inject_step - (after ? 0 : 1)) PetscFunctionReturn(PETSC_SUCCESS);
  if (!after) {
    PetscCall(PetscStrcmp(gd->inject, "nan_position", &is));
    if (is) PetscCall(SetOwned(sim, GR_X, (PetscReal)NAN));
    PetscCall(PetscStrcmp(gd->inject, "drop_grain", &is));
    if (is) { /* rank 0 loses its last grain; the next rebuild's migration must notice */
      if (!dem->dom.rank && dem->gr.nown) dem->gr.nown--;
      dem->gr.nghost = 0;
      PetscCall(GritDemRebuild(dem));
    }
  } else {
    PetscCall(PetscStrcmp(gd->inject, "nan_velocity", &is));
    if (is) PetscCall(SetOwned(sim, GR_VY, (PetscReal)INFINITY));
    PetscCall(PetscStrcmp(gd->inject, "outside", &is));
    if (is) PetscCall(SetOwned(sim, GR_X, 1.5 * dem->par.W));
    PetscCall(PetscStrcmp(gd->inject, "nan_field", &is));
    if (is) PetscCall(GritFluidTestInjectNaN(sim->fl));
  }
  PetscFunctionReturn(PETSC_SUCCESS);
}
