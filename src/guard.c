/* Guards (-guard_): a run never continues silently past numerical trouble.
 *
 * Causes: NaN/Inf in a grain (position, velocity) or in a fluid field (every Vec
 * of the fluid state list, so a future TS solution is covered too), a grain
 * outside the cell, an overlap beyond -guard_max_overlap d, a change of the
 * grain count in migration, a solver that diverged (the pressure KSP raises
 * PETSC_ERR_NOT_CONVERGED; an SNES/TS solver must raise the same on its
 * communicator - that is the hook), and any other error raised collectively
 * inside a step. Each goes through GritGuardFail: a message naming the cause,
 * step, time and grain id or node; a diagnostic snapshot diag_<step>.h5 in
 * -out_dir (the snapshot writer); a non-zero exit.
 *
 * Cost: the positions are checked every step inside the drift (the largest
 * displacement is reduced anyway; NaN is kept sticky there); GritGuardCheck
 * (a pass over the owned grains and one MPI_Allreduce, plus one VecNorm per
 * fluid state Vec after a solve) runs every -guard_every steps. Event GritGuard. */
#include "grit.h"
#include <math.h>

const char *const GritGuardCauses[] = {"NaN or Inf in a grain", "grain outside the cell", "overlap beyond -guard_max_overlap", "NaN or Inf in a fluid field", "grain count changed", "solver diverged", "error in a step"};

static PetscLogEvent GD_Check;

PetscErrorCode GritGuardSetFromOptions(GritGuard *gd, MPI_Comm comm)
{
  PetscFunctionBeginUser;
  if (!GD_Check) PetscCall(PetscLogEventRegister("GritGuard", DM_CLASSID, &GD_Check));
  gd->max_overlap = 0.5;
  gd->every       = 10;
  PetscOptionsBegin(comm, "guard_", "Guards against numerical trouble", "grit");
  PetscCall(PetscOptionsReal("-max_overlap", "Stop the run when an overlap exceeds this fraction of the mean diameter d (-)", "", gd->max_overlap, &gd->max_overlap, NULL));
  PetscCall(PetscOptionsInt("-every", "Steps between the checks of every grain and fluid field (steps)", "", gd->every, &gd->every, NULL));
  PetscOptionsEnd();
  PetscCheck(gd->max_overlap > 0 && gd->max_overlap <= 1, comm, PETSC_ERR_ARG_OUTOFRANGE, "Option -guard_max_overlap = %g is out of range: allowed (0, 1] (fraction of d)", (double)gd->max_overlap);
  PetscCheck(gd->every >= 1, comm, PETSC_ERR_ARG_OUTOFRANGE, "Option -guard_every = %" PetscInt_FMT " is out of range: allowed >= 1 steps", gd->every);
  /* hidden test options (docs/reliability.md): inject a fault at a step */
  gd->inject[0]   = 0;
  gd->inject_step = 1;
  gd->inject_id   = 0;
  PetscCall(PetscOptionsGetString(NULL, NULL, "-guard_test_inject", gd->inject, sizeof(gd->inject), NULL));
  PetscCall(PetscOptionsGetInt(NULL, NULL, "-guard_test_step", &gd->inject_step, NULL));
  PetscCall(PetscOptionsGetInt(NULL, NULL, "-guard_test_id", &gd->inject_id, NULL));
  gd->failed  = PETSC_FALSE;
  gd->nsolves = -1;
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* ---- recording error handler: keeps the first message of an error ---- */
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
    int  size = 1;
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

/* ---- locating the culprit (collective) ---- */
static PetscBool GrainBad(const GritSim sim, PetscInt i, GritGuardCause cause)
{
  const GritGrains *g = &sim->gr;
  const PetscReal   x = g->re[GR_X][i], y = g->re[GR_Y][i], vx = g->re[GR_VX][i], vy = g->re[GR_VY][i];
  if (cause == GRIT_GUARD_NAN_GRAIN) return (PetscBool)(PetscIsInfOrNanReal(x) || PetscIsInfOrNanReal(y) || PetscIsInfOrNanReal(vx) || PetscIsInfOrNanReal(vy));
  {
    const PetscReal e = sim->par.a_max; /* soft walls: outside means entirely beyond a wall */
    return (PetscBool)!(x > -e && x < sim->par.W + e && y > sim->par.floor_y - e && y < sim->par.H + e);
  }
}

static PetscErrorCode DescribeGrain(GritSim sim, GritGuardCause cause, char *s, size_t len)
{
  const GritGrains *g = &sim->gr;
  PetscInt          bad = PETSC_MAX_INT;
  PetscReal         info[6] = {0, 0, 0, 0, 0, 0};
  PetscFunctionBeginUser;
  for (PetscInt i = 0; i < g->nown; i++)
    if (GrainBad(sim, i, cause)) bad = PetscMin(bad, g->in[GI_ID][i]);
  PetscCallMPI(MPIU_Allreduce(MPI_IN_PLACE, &bad, 1, MPIU_INT, MPI_MIN, sim->comm));
  if (bad == PETSC_MAX_INT) {
    PetscCall(PetscSNPrintf(s, len, "no grain found (the fault was transient)"));
    PetscFunctionReturn(PETSC_SUCCESS);
  }
  for (PetscInt i = 0; i < g->nown; i++)
    if (g->in[GI_ID][i] == bad) {
      info[0] = g->re[GR_X][i]; info[1] = g->re[GR_Y][i]; info[2] = g->re[GR_VX][i];
      info[3] = g->re[GR_VY][i]; info[4] = g->re[GR_AX][i]; info[5] = g->re[GR_AY][i];
    }
  PetscCallMPI(MPIU_Allreduce(MPI_IN_PLACE, info, 6, MPIU_REAL, MPIU_SUM, sim->comm));
  PetscCall(PetscSNPrintf(s, len, "grain %" PetscInt_FMT ": position (%g, %g) m, cell [0, %g] x [%g, %g] m, velocity (%g, %g) m/s, acceleration (%g, %g) m/s^2", bad, (double)info[0], (double)info[1], (double)sim->par.W, (double)sim->par.floor_y, (double)sim->par.H, (double)info[2], (double)info[3],
                          (double)info[4], (double)info[5]));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* the largest overlap: grain pair or grain and wall */
static PetscErrorCode DescribeOverlap(GritSim sim, char *s, size_t len)
{
  const GritGrains  *g  = &sim->gr;
  const GritContact *ct = &sim->ct;
  const PetscReal   *x = g->re[GR_X], *y = g->re[GR_Y], *r = g->re[GR_R];
  struct {
    double v;
    int    rank;
  } loc = {-1, (int)sim->dom.rank}, glob;
  PetscInt ids[2] = {-1, -1}; /* second -1: a wall */
  PetscFunctionBeginUser;
  for (PetscInt i = 0; i < g->nown; i++) {
    const PetscReal o[4] = {r[i] - x[i], x[i] + r[i] - sim->par.W, r[i] - (y[i] - sim->par.floor_y), y[i] + r[i] - sim->par.H};
    for (int w = 0; w < 4; w++)
      if (o[w] > loc.v) { loc.v = o[w]; ids[0] = g->in[GI_ID][i]; ids[1] = -1 - w; }
  }
  for (PetscInt p = 0; p < g->nown + g->nghost && ct->nstart; p++) {
    const PetscInt i = ct->order[p];
    for (PetscInt q = ct->nstart[p]; q < ct->nstart[p + 1]; q++) {
      const PetscInt  j  = ct->nbr[q];
      const PetscReal ov = r[i] + r[j] - PetscSqrtReal(PetscSqr(x[i] - x[j]) + PetscSqr(y[i] - y[j]));
      if (ov > loc.v) { loc.v = ov; ids[0] = g->in[GI_ID][i]; ids[1] = g->in[GI_ID][j]; }
    }
  }
  PetscCallMPI(MPI_Allreduce(&loc, &glob, 1, MPI_DOUBLE_INT, MPI_MAXLOC, sim->comm));
  PetscCallMPI(MPI_Bcast(ids, 2, MPIU_INT, glob.rank, sim->comm));
  if (ids[1] >= 0) PetscCall(PetscSNPrintf(s, len, "grains %" PetscInt_FMT " and %" PetscInt_FMT " overlap by %.4g d now (largest this run %.4g d, limit %.4g d)", ids[0], ids[1], glob.v / sim->par.d, (double)(sim->ct.maxov / sim->par.d), (double)sim->guard.max_overlap));
  else {
    const char *walls[4] = {"left", "right", "bottom", "top"};
    PetscCall(PetscSNPrintf(s, len, "grain %" PetscInt_FMT " and the %s wall overlap by %.4g d now (largest this run %.4g d, limit %.4g d)", ids[0], walls[-1 - ids[1]], glob.v / sim->par.d, (double)(sim->ct.maxov / sim->par.d), (double)sim->guard.max_overlap));
  }
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* first non-finite entry of the fluid state: Vec name, node (i, j), component */
static PetscErrorCode DescribeField(GritSim sim, char *s, size_t len)
{
  GritStateList st;
  PetscFunctionBeginUser;
  PetscCall(PetscSNPrintf(s, len, "no non-finite entry found"));
  if (!sim->fl.on) PetscFunctionReturn(PETSC_SUCCESS);
  PetscCall(GritFluidGetState(&sim->fl, &st));
  for (PetscInt k = 0; k < st.nvec; k++) {
    DM                 da;
    PetscInt           xs, ys, xm, ym, dof, Mx, bad = PETSC_MAX_INT, n;
    const PetscScalar *a;
    PetscReal          val = 0;
    PetscCall(VecGetDM(st.vec[k], &da));
    if (!da) continue;
    PetscCall(DMDAGetInfo(da, NULL, &Mx, NULL, NULL, NULL, NULL, NULL, &dof, NULL, NULL, NULL, NULL, NULL));
    PetscCall(DMDAGetCorners(da, &xs, &ys, NULL, &xm, &ym, NULL));
    PetscCall(VecGetLocalSize(st.vec[k], &n));
    PetscCall(VecGetArrayRead(st.vec[k], &a));
    for (PetscInt l = 0; l < n; l++)
      if (PetscIsInfOrNanScalar(a[l])) {
        const PetscInt c = l % dof, node = l / dof, i = xs + node % xm, j = ys + node / xm;
        const PetscInt nat = (j * Mx + i) * dof + c;
        if (nat < bad) { bad = nat; val = PetscRealPart(a[l]); }
      }
    PetscCall(VecRestoreArrayRead(st.vec[k], &a));
    {
      PetscInt b = bad;
      PetscCallMPI(MPIU_Allreduce(MPI_IN_PLACE, &b, 1, MPIU_INT, MPI_MIN, sim->comm));
      if (b == PETSC_MAX_INT) continue;
      if (b != bad) val = 0;
      PetscCallMPI(MPIU_Allreduce(MPI_IN_PLACE, &val, 1, MPIU_REAL, MPIU_SUM, sim->comm));
      PetscCall(PetscSNPrintf(s, len, "field '%s' at node (i, j) = (%" PetscInt_FMT ", %" PetscInt_FMT "), i.e. (x, y) = (%g, %g) m, component %" PetscInt_FMT " of %" PetscInt_FMT ": %g", st.vname[k], (b / dof) % Mx, (b / dof) / Mx, (double)(((b / dof) % Mx) * sim->dom.hx),
                              (double)(((b / dof) / Mx) * sim->dom.hy), b % dof, dof, (double)val));
      PetscFunctionReturn(PETSC_SUCCESS);
    }
  }
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* grain census by id: the first lost or duplicated grain, or nothing */
static PetscErrorCode DescribeCount(GritSim sim, char *s, size_t len)
{
  const GritGrains *g = &sim->gr;
  PetscInt         *cnt, tot = g->nown, first = -1, c = 0, foreign = 0;
  PetscFunctionBeginUser;
  s[0] = 0;
  PetscCall(PetscCalloc1(sim->par.N, &cnt));
  for (PetscInt i = 0; i < g->nown; i++) {
    const PetscInt id = g->in[GI_ID][i];
    if (id >= 0 && id < sim->par.N) cnt[id]++;
    else foreign++;
  }
  PetscCallMPI(MPIU_Allreduce(MPI_IN_PLACE, cnt, (PetscMPIInt)sim->par.N, MPIU_INT, MPI_SUM, sim->comm));
  PetscCallMPI(MPIU_Allreduce(MPI_IN_PLACE, &tot, 1, MPIU_INT, MPI_SUM, sim->comm));
  PetscCallMPI(MPIU_Allreduce(MPI_IN_PLACE, &foreign, 1, MPIU_INT, MPI_SUM, sim->comm));
  for (PetscInt k = 0; k < sim->par.N && first < 0; k++)
    if (cnt[k] != 1) { first = k; c = cnt[k]; }
  if (first >= 0 || foreign) PetscCall(PetscSNPrintf(s, len, "%" PetscInt_FMT " grains instead of %" PetscInt_FMT "; grain %" PetscInt_FMT " is %s%s", tot, sim->par.N, first, c == 0 ? "lost" : "duplicated", foreign ? "; some grains carry ids outside [0, N)" : ""));
  PetscCall(PetscFree(cnt));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* The one way a guard stops a run (collective): message, diagnostic snapshot, error. */
PetscErrorCode GritGuardFail(GritSim sim, GritGuardCause cause, const char *detail)
{
  GritGuard *gd = &sim->guard;
  char       where[1024] = "", census[256], path[PETSC_MAX_PATH_LEN], diag[PETSC_MAX_PATH_LEN + 64];
  PetscFunctionBeginUser;
  gd->failed = PETSC_TRUE;
  switch (cause) {
  case GRIT_GUARD_NAN_GRAIN:
  case GRIT_GUARD_OUTSIDE:
    PetscCall(DescribeGrain(sim, cause, where, sizeof(where)));
    break;
  case GRIT_GUARD_OVERLAP:
    PetscCall(DescribeOverlap(sim, where, sizeof(where)));
    break;
  case GRIT_GUARD_NAN_FIELD:
    PetscCall(DescribeField(sim, where, sizeof(where)));
    break;
  default:
    break;
  }
  PetscCall(DescribeCount(sim, census, sizeof(census)));
  if (census[0] && cause != GRIT_GUARD_COUNT && (cause == GRIT_GUARD_ERROR || cause == GRIT_GUARD_SOLVER) && detail && strstr(detail, "Grain count")) cause = GRIT_GUARD_COUNT;
  /* the diagnostic snapshot, through the snapshot writer */
  PetscCall(PetscSNPrintf(path, sizeof(path), "%s/diag_%05" PetscInt_FMT ".h5", sim->out.dir, sim->step));
  {
    GritErrRecord  rec;
    PetscErrorCode ierr = 0;
    PetscCall(GritErrRecordInit(&rec));
    PetscCall(PetscPushErrorHandler(GritRecordErrorHandler, &rec));
    if (!sim->dom.rank) ierr = GritMkdirP(sim->out.dir);
    if (!ierr) ierr = GritOutputWriteSnapshot(sim, path, NULL);
    PetscCall(PetscPopErrorHandler());
    if (ierr) PetscCall(PetscSNPrintf(diag, sizeof(diag), "could not write the diagnostic snapshot %s: %s", path, rec.msg));
    else PetscCall(PetscSNPrintf(diag, sizeof(diag), "diagnostic snapshot %s", path));
  }
  PetscCall(PetscSNPrintf(gd->errmsg, sizeof(gd->errmsg), "grit: GUARD: %s at step %" PetscInt_FMT ", t = %.9g s%s%s%s%s%s%s; %s", GritGuardCauses[cause], sim->step, (double)sim->t, where[0] ? ": " : "", where, detail && detail[0] ? ": " : "", detail ? detail : "", census[0] ? "; census: " : "", census, diag));
  PetscCall(PetscPrintf(sim->comm, "%s\n", gd->errmsg));
  if (!sim->dom.rank) fflush(PETSC_STDOUT);
  SETERRQ(sim->comm, cause == GRIT_GUARD_SOLVER ? PETSC_ERR_NOT_CONVERGED : (cause == GRIT_GUARD_NAN_GRAIN || cause == GRIT_GUARD_NAN_FIELD) ? PETSC_ERR_FP : PETSC_ERR_PLIB, "Run stopped by a guard: %s", gd->errmsg + 13);
}

/* Every grain finite and inside the cell, overlaps below the limit, every fluid
 * state Vec finite after a solve (collective; every -guard_every steps). */
PetscErrorCode GritGuardCheck(GritSim sim)
{
  GritGuard        *gd = &sim->guard;
  const GritGrains *g  = &sim->gr;
  const PetscReal  *x = g->re[GR_X], *y = g->re[GR_Y], *vx = g->re[GR_VX], *vy = g->re[GR_VY];
  const PetscReal   e = sim->par.a_max, x0 = -e, W = sim->par.W + e, H = sim->par.H + e, y0 = sim->par.floor_y - e; /* entirely beyond a wall */
  PetscReal         v[3] = {0, 0, -sim->ct.maxov};
  PetscFunctionBeginUser;
  PetscCall(PetscLogEventBegin(GD_Check, 0, 0, 0, 0));
  for (PetscInt i = 0; i < g->nown; i++) {
    const PetscReal s = vx[i] + vy[i];
    v[0] += s - s;                                                  /* NaN/Inf anywhere makes this NaN */
    v[1] += (x[i] > x0 && x[i] < W && y[i] > y0 && y[i] < H) ? 0 : 1; /* false for NaN too */
  }
  v[0] = PetscIsInfOrNanReal(v[0]) ? -1 : 0;
  v[1] = -v[1];
  PetscCallMPI(MPIU_Allreduce(MPI_IN_PLACE, v, 3, MPIU_REAL, MPIU_MIN, sim->comm));
  PetscCall(PetscLogEventEnd(GD_Check, 0, 0, 0, 0));
  if (v[0] < 0) PetscCall(GritGuardFail(sim, GRIT_GUARD_NAN_GRAIN, NULL));
  if (v[1] < 0) {
    /* NaN positions also fail the inside test */
    PetscBool nan = PETSC_FALSE;
    for (PetscInt i = 0; i < g->nown; i++) nan = (PetscBool)(nan || PetscIsInfOrNanReal(x[i] + y[i]));
    PetscCallMPI(MPIU_Allreduce(MPI_IN_PLACE, &nan, 1, MPIU_BOOL, MPI_LOR, sim->comm));
    PetscCall(GritGuardFail(sim, nan ? GRIT_GUARD_NAN_GRAIN : GRIT_GUARD_OUTSIDE, NULL));
  }
  if (-v[2] > gd->max_overlap * sim->par.d) PetscCall(GritGuardFail(sim, GRIT_GUARD_OVERLAP, NULL));
  if (sim->fl.on && sim->fl.nsolves != gd->nsolves) {
    GritStateList st;
    PetscCall(PetscLogEventBegin(GD_Check, 0, 0, 0, 0));
    PetscCall(GritFluidGetState(&sim->fl, &st));
    for (PetscInt k = 0; k < st.nvec; k++) {
      PetscReal nrm;
      PetscCall(VecNorm(st.vec[k], NORM_1, &nrm)); /* NaN and Inf propagate through a sum */
      if (PetscIsInfOrNanReal(nrm)) {
        PetscCall(PetscLogEventEnd(GD_Check, 0, 0, 0, 0));
        PetscCall(GritGuardFail(sim, GRIT_GUARD_NAN_FIELD, NULL));
      }
    }
    gd->nsolves = sim->fl.nsolves;
    PetscCall(PetscLogEventEnd(GD_Check, 0, 0, 0, 0));
  }
  PetscFunctionReturn(PETSC_SUCCESS);
}

static PetscErrorCode InjectOwned(GritSim sim, PetscInt field, PetscReal val)
{
  GritGrains *g = &sim->gr;
  PetscFunctionBeginUser;
  for (PetscInt i = 0; i < g->nown; i++)
    if (g->in[GI_ID][i] == sim->guard.inject_id) g->re[field][i] = val;
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* The fault injections of the tests (hidden options -guard_test_*). */
static PetscErrorCode Inject(GritSim sim, PetscBool after)
{
  GritGuard *gd = &sim->guard;
  PetscBool  is;
  PetscFunctionBeginUser;
  if (!gd->inject[0] || sim->step != gd->inject_step - (after ? 0 : 1)) PetscFunctionReturn(PETSC_SUCCESS);
  if (!after) {
    PetscCall(PetscStrcmp(gd->inject, "nan_position", &is));
    if (is) PetscCall(InjectOwned(sim, GR_X, (PetscReal)NAN));
    PetscCall(PetscStrcmp(gd->inject, "drop_grain", &is));
    if (is) { /* rank 0 loses its last grain; the next rebuild's migration must notice */
      if (!sim->dom.rank && sim->gr.nown) sim->gr.nown--;
      sim->gr.nghost = 0;
      PetscCall(GritSimRebuild(sim));
    }
  } else {
    PetscCall(PetscStrcmp(gd->inject, "nan_velocity", &is));
    if (is) PetscCall(InjectOwned(sim, GR_VY, (PetscReal)INFINITY));
    PetscCall(PetscStrcmp(gd->inject, "outside", &is));
    if (is) PetscCall(InjectOwned(sim, GR_X, 1.5 * sim->par.W));
    PetscCall(PetscStrcmp(gd->inject, "nan_field", &is));
    if (is && sim->fl.on) {
      GritStateList st;
      PetscInt      lo, hi, n;
      PetscCall(GritFluidGetState(&sim->fl, &st));
      PetscCall(VecGetOwnershipRange(st.vec[0], &lo, &hi));
      PetscCall(VecGetSize(st.vec[0], &n));
      if (n / 2 >= lo && n / 2 < hi) PetscCall(VecSetValue(st.vec[0], n / 2, (PetscReal)NAN, INSERT_VALUES));
      PetscCall(VecAssemblyBegin(st.vec[0]));
      PetscCall(VecAssemblyEnd(st.vec[0]));
      gd->nsolves = -1;
    }
  }
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* One step under the guards: errors raised inside the step (solver divergence,
 * migration, ...) are caught and go through GritGuardFail; then the checks. */
PetscErrorCode GritGuardStep(GritSim sim)
{
  GritGuard     *gd = &sim->guard;
  GritErrRecord  rec;
  PetscErrorCode ierr;
  PetscFunctionBeginUser;
  PetscCall(GritErrRecordInit(&rec));
  PetscCall(PetscPushErrorHandler(GritRecordErrorHandler, &rec));
  ierr = Inject(sim, PETSC_FALSE);
  if (!ierr) ierr = GritSimStep(sim);
  PetscCall(PetscPopErrorHandler());
  if (ierr) {
    if (gd->failed) SETERRQ(sim->comm, ierr, "Run stopped by a guard: %s", gd->errmsg + 13); /* GritGuardFail ran inside the step */
    if (rec.self && sim->dom.size > 1) {
      /* raised on one rank only: the others cannot join a collective diagnostic */
      PetscCall(PetscPrintf(PETSC_COMM_SELF, "grit: GUARD: error on rank %d at step %" PetscInt_FMT ", t = %.9g s: %s; no diagnostic snapshot (the error was not collective); aborting\n", (int)sim->dom.rank, sim->step, (double)sim->t, rec.msg));
      PETSCABORT(PETSC_COMM_WORLD, ierr);
    }
    PetscCall(GritGuardFail(sim, ierr == PETSC_ERR_NOT_CONVERGED ? GRIT_GUARD_SOLVER : ierr == PETSC_ERR_FP ? GRIT_GUARD_NAN_GRAIN : GRIT_GUARD_ERROR, rec.msg));
  }
  PetscCall(Inject(sim, PETSC_TRUE));
  if (sim->step % gd->every == 0) PetscCall(GritGuardCheck(sim));
  PetscFunctionReturn(PETSC_SUCCESS);
}
