/* grit's BDF2 as a PETSc TS type ("bdf2", registered with TSRegister): the variable-step
 * two-step backward differentiation formula whose step history belongs to grit, so that a
 * checkpoint can save it and a restart put it back (PETSc's TSBDF keeps its history in a
 * private struct). Written for the implicit form F(t, x, xdot) = 0 of GritCompress.
 *
 * A step from t_n to t_n + h solves F(t_{n+1}, x, xdot) = 0 with xdot the derivative at
 * t_{n+1} of the Lagrange polynomial through (t_{n+1}, x) and the history (t_n, x_n),
 * (t_{n-1}, x_{n-1}), i.e. xdot = shift x + v0 with shift = 1/(t_{n+1} - t_n) + 1/(t_{n+1} -
 * t_{n-1}) and v0 the history's share; steps may differ in length. After a restart (no history:
 * the first step, or TSRestartStep) the step starts with a backward-Euler half step to
 * t_n + h/2 and finishes with BDF2 through (t_n, x_n) and that half-step point (second order
 * from the first step on, L-stable throughout). The Newton initial guess is the polynomial
 * through the last three solutions (fewer after a restart), evaluated at t_{n+1}.
 *
 * The history a checkpoint holds: the solutions before the current one (GritTSBDF2GetHistory,
 * at most two) and their times; the current solution is the TS's own. Restored with
 * GritTSBDF2SetHistory, the next step is the one the uninterrupted run takes, bit for bit. */
#include <petsc/private/tsimpl.h>
#include "compress.h"

#define NHIST 3 /* the current solution and the two before it */

typedef struct {
  PetscInt  n;           /* entries of x[] in use: x[0] is the current solution (at t[0]) */
  Vec       x[NHIST];
  PetscReal t[NHIST];
  Vec       v0, xdot, y; /* xdot = shift * X + v0; y: the half-step point of a restart */
  PetscReal shift, stage_time;
} TS_GritBDF2;

/* d/dt at tau[0] of the Lagrange basis through tau[0..m-1]: c[j] */
static void LagrangeDerivative(PetscInt m, const PetscReal tau[], PetscReal c[])
{
  for (PetscInt j = 0; j < m; j++) {
    PetscReal v = 0;
    if (j == 0)
      for (PetscInt k = 1; k < m; k++) v += 1 / (tau[0] - tau[k]);
    else {
      v = 1 / (tau[j] - tau[0]);
      for (PetscInt k = 1; k < m; k++)
        if (k != j) v *= (tau[0] - tau[k]) / (tau[j] - tau[k]);
    }
    c[j] = v;
  }
}

/* the Lagrange polynomial through (t[k], x[k]), k < m, evaluated at s */
static PetscErrorCode Extrapolate(PetscInt m, const PetscReal t[], Vec const x[], PetscReal s, Vec out)
{
  PetscScalar w[NHIST];
  PetscFunctionBegin;
  for (PetscInt j = 0; j < m; j++) {
    PetscReal v = 1;
    for (PetscInt k = 0; k < m; k++)
      if (k != j) v *= (s - t[k]) / (t[j] - t[k]);
    w[j] = v;
  }
  PetscCall(VecZeroEntries(out));
  PetscCall(VecMAXPY(out, m, w, (Vec *)x));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* solve F(s, X, shift X + v0) = 0 for X, the backward difference through (s, X) and the m
 * points (t[k], x[k]); X holds the initial guess. *ok: the nonlinear solve converged. */
static PetscErrorCode SolveAt(TS ts, PetscReal s, PetscInt m, const PetscReal t[], Vec const x[], Vec X, PetscBool *ok)
{
  TS_GritBDF2 *bdf = (TS_GritBDF2 *)ts->data;
  PetscReal    tau[NHIST + 1], c[NHIST + 1];
  PetscScalar  w[NHIST];
  PetscInt     its, lits;
  PetscFunctionBegin;
  tau[0] = s;
  for (PetscInt k = 0; k < m; k++) tau[k + 1] = t[k];
  LagrangeDerivative(m + 1, tau, c);
  for (PetscInt k = 0; k < m; k++) w[k] = c[k + 1];
  PetscCall(VecZeroEntries(bdf->v0));
  PetscCall(VecMAXPY(bdf->v0, m, w, (Vec *)x));
  bdf->shift      = c[0];
  bdf->stage_time = s;
  PetscCall(TSPreStage(ts, s));
  PetscCall(SNESSolve(ts->snes, NULL, X));
  PetscCall(SNESGetIterationNumber(ts->snes, &its));
  PetscCall(SNESGetLinearSolveIterations(ts->snes, &lits));
  ts->snes_its += its;
  ts->ksp_its += lits;
  PetscCall(TSPostStage(ts, s, 0, &X));
  PetscCall(TSAdaptCheckStage(ts->adapt, ts, s, X, ok)); /* counts a failed solve, sets ts->reason */
  PetscFunctionReturn(PETSC_SUCCESS);
}

static PetscErrorCode TSStep_GritBDF2(TS ts)
{
  TS_GritBDF2    *bdf = (TS_GritBDF2 *)ts->data;
  const PetscReal t0 = ts->ptime, h = ts->time_step, t1 = t0 + h;
  Vec             oldest = bdf->x[NHIST - 1];
  PetscBool       ok     = PETSC_FALSE;
  PetscFunctionBegin;
  PetscCheck(h > 0, PetscObjectComm((PetscObject)ts), PETSC_ERR_ARG_OUTOFRANGE, "TS bdf2: the time step %g is not positive", (double)h);
  if (ts->steprestart) bdf->n = 0;
  /* the current solution becomes x[0]; the older ones move down (the oldest, no longer needed, is reused) */
  for (PetscInt k = NHIST - 1; k > 0; k--) {
    bdf->x[k] = bdf->x[k - 1];
    bdf->t[k] = bdf->t[k - 1];
  }
  bdf->x[0] = oldest;
  bdf->t[0] = t0;
  PetscCall(VecCopy(ts->vec_sol, bdf->x[0]));
  bdf->n = PetscMin(bdf->n + 1, NHIST);
  if (bdf->n == 1) { /* restart: a backward-Euler half step, then BDF2 through it */
    const PetscReal th[2] = {t0 + 0.5 * h, t0};
    Vec             xh[2] = {bdf->y, bdf->x[0]};
    PetscCall(VecCopy(bdf->x[0], bdf->y));
    PetscCall(SolveAt(ts, th[0], 1, bdf->t, bdf->x, bdf->y, &ok));
    if (ok) {
      PetscCall(Extrapolate(2, th, xh, t1, bdf->xdot)); /* the guess (xdot is free here) */
      PetscCall(VecCopy(bdf->xdot, ts->vec_sol));
      PetscCall(SolveAt(ts, t1, 2, th, xh, ts->vec_sol, &ok));
    }
  } else {
    PetscCall(Extrapolate(bdf->n, bdf->t, bdf->x, t1, bdf->xdot)); /* through all held points */
    PetscCall(VecCopy(bdf->xdot, ts->vec_sol));
    PetscCall(SolveAt(ts, t1, 2, bdf->t, bdf->x, ts->vec_sol, &ok));
  }
  if (!ok) { /* the step failed: the solution and the history as before it */
    PetscCall(VecCopy(bdf->x[0], ts->vec_sol));
    for (PetscInt k = 0; k + 1 < NHIST; k++) {
      Vec tmp       = bdf->x[k];
      bdf->x[k]     = bdf->x[k + 1];
      bdf->t[k]     = bdf->t[k + 1];
      bdf->x[k + 1] = tmp;
    }
    bdf->n--;
    if (!ts->reason) ts->reason = TS_DIVERGED_NONLINEAR_SOLVE; /* no retry with a shorter step: the coupling sets the step */
    PetscFunctionReturn(PETSC_SUCCESS);
  }
  ts->ptime += h;
  PetscFunctionReturn(PETSC_SUCCESS);
}

static PetscErrorCode SNESTSFormFunction_GritBDF2(SNES snes, Vec X, Vec F, TS ts)
{
  TS_GritBDF2 *bdf = (TS_GritBDF2 *)ts->data;
  PetscFunctionBegin;
  PetscCall(VecWAXPY(bdf->xdot, bdf->shift, X, bdf->v0));
  PetscCall(TSComputeIFunction(ts, bdf->stage_time, X, bdf->xdot, F, PETSC_FALSE));
  PetscFunctionReturn(PETSC_SUCCESS);
}

static PetscErrorCode SNESTSFormJacobian_GritBDF2(SNES snes, Vec X, Mat J, Mat P, TS ts)
{
  TS_GritBDF2 *bdf = (TS_GritBDF2 *)ts->data;
  PetscFunctionBegin;
  PetscCall(VecWAXPY(bdf->xdot, bdf->shift, X, bdf->v0));
  PetscCall(TSComputeIJacobian(ts, bdf->stage_time, X, bdf->xdot, bdf->shift, J, P, PETSC_FALSE));
  PetscFunctionReturn(PETSC_SUCCESS);
}

static PetscErrorCode TSSetUp_GritBDF2(TS ts)
{
  TS_GritBDF2 *bdf = (TS_GritBDF2 *)ts->data;
  PetscFunctionBegin;
  for (PetscInt k = 0; k < NHIST; k++) PetscCall(VecDuplicate(ts->vec_sol, &bdf->x[k]));
  PetscCall(VecDuplicate(ts->vec_sol, &bdf->v0));
  PetscCall(VecDuplicate(ts->vec_sol, &bdf->xdot));
  PetscCall(VecDuplicate(ts->vec_sol, &bdf->y));
  bdf->n = 0;
  PetscCall(TSGetAdapt(ts, &ts->adapt));
  PetscCall(TSGetSNES(ts, &ts->snes));
  PetscFunctionReturn(PETSC_SUCCESS);
}

static PetscErrorCode TSReset_GritBDF2(TS ts)
{
  TS_GritBDF2 *bdf = (TS_GritBDF2 *)ts->data;
  PetscFunctionBegin;
  for (PetscInt k = 0; k < NHIST; k++) PetscCall(VecDestroy(&bdf->x[k]));
  PetscCall(VecDestroy(&bdf->v0));
  PetscCall(VecDestroy(&bdf->xdot));
  PetscCall(VecDestroy(&bdf->y));
  bdf->n = 0;
  PetscFunctionReturn(PETSC_SUCCESS);
}

static PetscErrorCode TSDestroy_GritBDF2(TS ts)
{
  PetscFunctionBegin;
  PetscCall(TSReset_GritBDF2(ts));
  PetscCall(PetscFree(ts->data));
  PetscFunctionReturn(PETSC_SUCCESS);
}

static PetscErrorCode TSView_GritBDF2(TS ts, PetscViewer v)
{
  PetscBool ascii;
  PetscFunctionBegin;
  PetscCall(PetscObjectTypeCompare((PetscObject)v, PETSCVIEWERASCII, &ascii));
  if (ascii) PetscCall(PetscViewerASCIIPrintf(v, "  grit's variable-step BDF2 (history restorable from a checkpoint)\n"));
  PetscFunctionReturn(PETSC_SUCCESS);
}

static PetscErrorCode TSCreate_GritBDF2(TS ts)
{
  TS_GritBDF2 *bdf;
  PetscFunctionBegin;
  ts->ops->reset        = TSReset_GritBDF2;
  ts->ops->destroy      = TSDestroy_GritBDF2;
  ts->ops->view         = TSView_GritBDF2;
  ts->ops->setup        = TSSetUp_GritBDF2;
  ts->ops->step         = TSStep_GritBDF2;
  ts->ops->snesfunction = SNESTSFormFunction_GritBDF2;
  ts->ops->snesjacobian = SNESTSFormJacobian_GritBDF2;
  ts->default_adapt_type = TSADAPTNONE;
  ts->usessnes           = PETSC_TRUE;
  PetscCall(PetscNew(&bdf));
  ts->data = (void *)bdf;
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritTSBDF2Register(void)
{
  static PetscBool done = PETSC_FALSE;
  PetscFunctionBeginUser;
  if (done) PetscFunctionReturn(PETSC_SUCCESS);
  PetscCall(TSRegister(GRIT_TSBDF2, TSCreate_GritBDF2));
  done = PETSC_TRUE;
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* the history of a bdf2 TS after a step: n (0..2) solutions before the current one, newest
   first, with their times (borrowed) */
PetscErrorCode GritTSBDF2GetHistory(TS ts, PetscInt *n, Vec x[], PetscReal t[])
{
  TS_GritBDF2 *bdf = (TS_GritBDF2 *)ts->data;
  PetscBool    is;
  PetscFunctionBeginUser;
  PetscCall(PetscObjectTypeCompare((PetscObject)ts, GRIT_TSBDF2, &is));
  PetscCheck(is, PetscObjectComm((PetscObject)ts), PETSC_ERR_ARG_WRONG, "GritTSBDF2GetHistory needs a TS of type %s", GRIT_TSBDF2);
  *n = ts->steprestart || !ts->setupcalled ? 0 : PetscMin(bdf->n, NHIST - 1);
  for (PetscInt k = 0; k < *n; k++) {
    x[k] = bdf->x[k];
    t[k] = bdf->t[k];
  }
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* put a saved history back (after TSSetSolution and TSSetTime): the next step continues it */
PetscErrorCode GritTSBDF2SetHistory(TS ts, PetscInt n, Vec const x[], const PetscReal t[])
{
  TS_GritBDF2 *bdf;
  PetscBool    is;
  PetscFunctionBeginUser;
  PetscCall(PetscObjectTypeCompare((PetscObject)ts, GRIT_TSBDF2, &is));
  PetscCheck(is, PetscObjectComm((PetscObject)ts), PETSC_ERR_ARG_WRONG, "GritTSBDF2SetHistory needs a TS of type %s", GRIT_TSBDF2);
  PetscCheck(n >= 0 && n < NHIST, PetscObjectComm((PetscObject)ts), PETSC_ERR_ARG_OUTOFRANGE, "A bdf2 history holds 0 to %d solutions, not %" PetscInt_FMT, NHIST - 1, n);
  PetscCall(TSSetUp(ts));
  bdf = (TS_GritBDF2 *)ts->data;
  for (PetscInt k = 0; k < n; k++) {
    PetscCall(VecCopy(x[k], bdf->x[k]));
    bdf->t[k] = t[k];
  }
  bdf->n          = n;
  ts->steprestart = (PetscBool)(n == 0);
  PetscFunctionReturn(PETSC_SUCCESS);
}
