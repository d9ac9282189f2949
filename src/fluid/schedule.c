/* When the pressure is solved, and the pressure between solves.
 *
 * The interval K is the user's upper bound -fluid_solve_every, capped at -fluid_solve_tau_fraction
 * of the smallest drag time tau_min of the fields (at least 1). Explicit coupling: the held
 * pressure lets the drag lag, and a lag above 2 tau is unstable (every 20 steps, 3.6 tau, blew
 * up in water/glycerol). Implicit coupling: stable at any interval, but a pressure held longer
 * than tau no longer follows the contacts it stiffens (docs/model.md, "Implicit drag": the
 * error grows with K, measured); so the same cap, and at tau_min < dt a solve every step.
 * With -fluid_solve_tol > 0, after each solve the relative change of the pressure per grain
 * step, c = max|p_k - p_(k-1)| / max|p_k| / (steps between), estimates how far a held pressure
 * drifts; the next interval is also at most the largest K with K c <= -fluid_solve_tol, growing
 * at most twofold per solve. */
#include "fluid_impl.h"

PetscBool GritFluidSolveDue(GritFluid fl, const GritDem *dem) { return (PetscBool)(dem->step >= fl->next_solve); }

PetscErrorCode GritFluidScheduleNext(GritFluid fl, const GritDem *dem)
{
  PetscInt K = fl->solve_every;
  PetscFunctionBeginUser;
  PetscCheck(fl->implicit || fl->tau_min >= dem->dt, fl->comm, PETSC_ERR_ARG_OUTOFRANGE,
             "The drag relaxation time rho_m kappa rho_s / mu = %g s is shorter than the grain time step dt = %g s (step %" PetscInt_FMT "): the explicit coupling of the %s pressure is unstable there. Lower -fluid_viscosity (%g Pa s) or the time step (-dem_steps_per_contact)%s",
             (double)fl->tau_min, (double)dem->dt, dem->step, fl->compress ? "compressible" : "incompressible", (double)fl->mu, fl->compress ? "" : ", or use -fluid_coupling auto or implicit");
  if (fl->tau_frac * fl->tau_min < K * dem->dt) K = PetscMax(1, (PetscInt)(fl->tau_frac * fl->tau_min / dem->dt));
  if (fl->solve_tol > 0) {
    const PetscInt grow = PetscMax(1, 2 * fl->interval);
    if (fl->nsolves < 2) K = 1; /* no estimate yet */
    else if (fl->change > 0) K = (PetscInt)PetscMin((PetscReal)K, PetscMin((PetscReal)grow, PetscFloorReal(fl->solve_tol / fl->change)));
    else K = PetscMin(K, grow);
  }
  fl->interval   = PetscMax(1, K);
  fl->next_solve = dem->step + fl->interval;
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritFluidScheduleUpdate(GritFluid fl, const GritDem *dem)
{
  PetscReal pmax, dmax;
  PetscFunctionBeginUser;
  if (fl->solve_tol <= 0 || fl->nsolves < 2) PetscFunctionReturn(PETSC_SUCCESS);
  PetscCall(VecNorm(fl->p, NORM_INFINITY, &pmax));
  PetscCall(VecAXPY(fl->pprev, -1.0, fl->p)); /* pprev - p, restored below */
  PetscCall(VecNorm(fl->pprev, NORM_INFINITY, &dmax));
  PetscCall(VecAXPY(fl->pprev, 1.0, fl->p));
  {
    const PetscReal steps = (fl->t_solve[1] - fl->t_solve[0]) / dem->dt;
    fl->change = pmax > 0 ? dmax / pmax / PetscMax(steps, 0.5) : 0;
  }
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* p(t) = p_k + w (t - t_k) (p_k - p_(k-1)) / (t_k - t_(k-1)) at the owned nodes, w = exp(-Delta/tau)
   of the node's drag time (stiff nodes hold: their pressure is slaved to the grains') */
PetscErrorCode GritFluidExtrapolate(GritFluid fl, const GritDem *dem)
{
  PetscScalar    ***a;
  const PetscScalar **p, **q;
  PetscInt          xs, ys, xm, ym;
  const PetscReal   span = fl->t_solve[1] - fl->t_solve[0], f = span > 0 ? (dem->t_forces - fl->t_solve[1]) / span : 0, Delta = fl->interval * dem->dt;
  PetscFunctionBeginUser;
  if (fl->nsolves < 2 || !(span > 0)) PetscFunctionReturn(PETSC_SUCCESS);
  PetscCall(DMDAGetCorners(fl->daf, &xs, &ys, NULL, &xm, &ym, NULL));
  PetscCall(DMDAVecGetArrayDOF(fl->daf, fl->G, &a));
  PetscCall(DMDAVecGetArrayRead(fl->dom->da, fl->p, &p));
  PetscCall(DMDAVecGetArrayRead(fl->dom->da, fl->pprev, &q));
  for (PetscInt j = ys; j < ys + ym; j++)
    for (PetscInt i = xs; i < xs + xm; i++) {
      PetscScalar    *n   = a[j][i];
      const PetscReal rs  = PetscRealPart(n[GF_RS]), rsc = PetscMin(PetscMax(rs, fl->rs_min), fl->rs_max);
      const PetscReal tau = fl->mscale * fl->rho_m * PetscRealPart(n[GF_KMU]) * rsc;
      n[GF_P]             = p[j][i] + PetscExpReal(-Delta / tau) * f * (p[j][i] - q[j][i]);
    }
  PetscCall(DMDAVecRestoreArrayRead(fl->dom->da, fl->pprev, &q));
  PetscCall(DMDAVecRestoreArrayRead(fl->dom->da, fl->p, &p));
  PetscCall(DMDAVecRestoreArrayDOF(fl->daf, fl->G, &a));
  PetscCall(GritFluidFieldsToLocal(fl));
  PetscFunctionReturn(PETSC_SUCCESS);
}
