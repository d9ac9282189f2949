/* Guards (-guard_): a run never continues silently past numerical trouble.
 *
 * Causes: NaN/Inf in a grain (position, velocity) or in a fluid state field, a grain entirely
 * outside the cell, an overlap beyond -guard_max_overlap d, a change of the grain count, a
 * solver that diverged (PETSC_ERR_NOT_CONVERGED raised collectively by the pressure KSP or the
 * compressible TS), and any other error raised collectively inside a step. Each goes through
 * GritGuardReport: a message naming the cause, step, time and grain id or node; a diagnostic
 * snapshot diag_<step>.h5 in -out_dir; a non-zero exit. The guards only check and report: the
 * driver steps, the engine and the fluid describe what they hold.
 *
 * Cost: positions are checked every step inside the drift (the largest displacement is
 * reduced anyway); GritGuardCheck (a pass over the owned grains and one MPI_Allreduce, plus
 * one VecNorm per fluid state Vec after a new solve) runs every -guard_every steps. */
#include "run.h"
#include <stddef.h>

static const char *const Causes[] = {"none", "NaN or Inf in a grain", "grain outside the cell", "overlap beyond -guard_max_overlap", "NaN or Inf in a fluid field", "grain count changed", "solver diverged", "error in a step"};

static PetscLogEvent GD_Check;

#define G(m) offsetof(GritGuard, m)
static const GritOption GuardOpts[] = {
  {"-max_overlap", GRIT_OPT_REAL, G(max_overlap), 0, 0.5, NULL, 0, 1, GRIT_OPT_LO_OPEN, "-", "Stop the run when an overlap exceeds this fraction of the mean diameter d", NULL, NULL},
  {"-every", GRIT_OPT_INT, G(every), 0, 10, NULL, 1, INFINITY, 0, "steps", "Steps between the checks of every grain and fluid field", NULL, NULL},
  {"-test_inject", GRIT_OPT_STRING, G(inject), 32, 0, "", 0, 0, GRIT_OPT_HIDDEN, "-", "test: the fault to inject (nan_position, nan_velocity, outside, drop_grain, nan_field)", NULL, NULL},
  {"-test_step", GRIT_OPT_INT, G(inject_step), 0, 1, NULL, -INFINITY, INFINITY, GRIT_OPT_HIDDEN, "-", "test: the step of the fault", NULL, NULL},
  {"-test_id", GRIT_OPT_INT, G(inject_id), 0, 0, NULL, -INFINITY, INFINITY, GRIT_OPT_HIDDEN, "-", "test: the grain of the fault", NULL, NULL},
};
#undef G
const GritOptionTable GritGuardOptions = {"guard_", "Guards against numerical trouble", GuardOpts, GRIT_NOPTS(GuardOpts), NULL};

PetscErrorCode GritGuardSetFromOptions(GritGuard *gd, MPI_Comm comm)
{
  PetscFunctionBeginUser;
  if (!GD_Check) PetscCall(PetscLogEventRegister("GritGuard", DM_CLASSID, &GD_Check));
  PetscCall(GritOptionsRead(comm, &GritGuardOptions, gd));
  gd->failed = PETSC_FALSE;
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritGuardCheck(GritSim sim, GritGuardCause *cause)
{
  GritDemScan sc;
  PetscBool   finite;
  PetscFunctionBeginUser;
  *cause = GRIT_GUARD_NONE;
  PetscCall(PetscLogEventBegin(GD_Check, 0, 0, 0, 0));
  PetscCall(GritDemScanGrains(&sim->dem, &sc));
  PetscCall(GritFluidCheckFinite(sim->fl, &finite));
  PetscCall(PetscLogEventEnd(GD_Check, 0, 0, 0, 0));
  if (sc.nonfinite) *cause = GRIT_GUARD_NAN_GRAIN;
  else if (sc.outside) *cause = GRIT_GUARD_OUTSIDE;
  else if (sc.maxov > sim->guard.max_overlap * sim->dem.par.d) *cause = GRIT_GUARD_OVERLAP;
  else if (!finite) *cause = GRIT_GUARD_NAN_FIELD;
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* The one way a guard stops a run (collective): message, diagnostic snapshot, error. */
PetscErrorCode GritGuardReport(GritSim sim, GritGuardCause cause, const char *detail)
{
  GritGuard *gd  = &sim->guard;
  GritDem   *dem = &sim->dem;
  char       where[1024] = "", census[256], path[PETSC_MAX_PATH_LEN], diag[PETSC_MAX_PATH_LEN + 64], limit[64] = "";
  PetscFunctionBeginUser;
  PetscCheck(!gd->failed, sim->comm, PETSC_ERR_PLIB, "Run stopped by a guard: %s", gd->errmsg + 13);
  gd->failed = PETSC_TRUE;
  switch (cause) {
  case GRIT_GUARD_NAN_GRAIN:
  case GRIT_GUARD_OUTSIDE:
    PetscCall(GritDemDescribeGrain(dem, (PetscBool)(cause == GRIT_GUARD_NAN_GRAIN), where, sizeof(where)));
    break;
  case GRIT_GUARD_OVERLAP:
    PetscCall(GritDemDescribeOverlap(dem, where, sizeof(where)));
    PetscCall(PetscSNPrintf(limit, sizeof limit, "limit %.4g d", (double)gd->max_overlap));
    detail = limit;
    break;
  case GRIT_GUARD_NAN_FIELD:
    PetscCall(GritFluidDescribeNonFinite(sim->fl, where, sizeof(where)));
    break;
  default:
    break;
  }
  PetscCall(GritDemCensus(dem, census, sizeof(census)));
  if (census[0] && (cause == GRIT_GUARD_ERROR || cause == GRIT_GUARD_SOLVER) && detail && strstr(detail, "Grain count")) cause = GRIT_GUARD_COUNT;
  /* the diagnostic snapshot, through the snapshot writer */
  PetscCall(PetscSNPrintf(path, sizeof(path), "%s/diag_%05" PetscInt_FMT ".h5", sim->out.dir, dem->step));
  {
    GritErrRecord  rec;
    PetscErrorCode ierr = 0;
    PetscCall(GritErrRecordInit(&rec));
    PetscCall(PetscPushErrorHandler(GritRecordErrorHandler, &rec));
    if (!dem->dom.rank) ierr = GritMkdirP(sim->out.dir);
    if (!ierr) ierr = GritSnapshotWrite(dem, sim->fl, path, &sim->out.stamp, NULL);
    PetscCall(PetscPopErrorHandler());
    if (ierr) PetscCall(PetscSNPrintf(diag, sizeof(diag), "could not write the diagnostic snapshot %s: %s", path, rec.msg));
    else PetscCall(PetscSNPrintf(diag, sizeof(diag), "diagnostic snapshot %s", path));
  }
  PetscCall(PetscSNPrintf(gd->errmsg, sizeof(gd->errmsg), "grit: GUARD: %s at step %" PetscInt_FMT ", t = %.9g s%s%s%s%s%s%s; %s", Causes[cause], dem->step, (double)dem->t, where[0] ? ": " : "", where, detail && detail[0] ? ": " : "", detail ? detail : "", census[0] ? "; census: " : "", census, diag));
  PetscCall(PetscPrintf(sim->comm, "%s\n", gd->errmsg));
  if (!dem->dom.rank) fflush(PETSC_STDOUT);
  SETERRQ(sim->comm, cause == GRIT_GUARD_SOLVER ? PETSC_ERR_NOT_CONVERGED : (cause == GRIT_GUARD_NAN_GRAIN || cause == GRIT_GUARD_NAN_FIELD) ? PETSC_ERR_FP : PETSC_ERR_PLIB, "Run stopped by a guard: %s", gd->errmsg + 13);
}
