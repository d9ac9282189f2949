/* The simulation: the modules wired together, the guarded step and the time loop.
 *
 * One coupled step (thesis eq. 4.12 with the Darcy forces of eq. 4.8):
 *   GritDemDrift    first half kick, drift, predicted velocity; lists rebuilt or ghosts refreshed
 *   GritDemForces   gravity with buoyancy, walls, contacts, plate-friction caps at t + dt
 *   GritFluidStep   the pressure deposited and solved when due; the fluid forces added
 *   GritDemKick     second half kick; the clock advances
 * Lower layers return a status or raise a collective error; this driver turns either into the
 * guards' report. Then, in the time loop: guards, snapshot, monitor, checkpoint or signal. */
#include "run.h"
#include "../fluid/grid.h"
#include <limits.h>
#include <stdlib.h>

PetscErrorCode GritSimCreate(MPI_Comm comm, GritSim *sim)
{
  PetscFunctionBeginUser;
  PetscCall(PetscNew(sim));
  (*sim)->comm                 = comm;
  (*sim)->options_check_solves = -1; /* set by GritSimSetUp */
  { /* once per process: a stage name registered twice is an error */
    static PetscLogStage settle = -1, run, io;
    if (settle < 0) {
      PetscCall(PetscLogStageRegister("Settle", &settle));
      PetscCall(PetscLogStageRegister("Run", &run));
      PetscCall(PetscLogStageRegister("Output", &io));
    }
    (*sim)->stage_settle = settle;
    (*sim)->stage_run    = run;
    (*sim)->stage_io     = io;
  }
  PetscCall(GritFluidCreate(comm, &(*sim)->fl));
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritSimSetFromOptions(GritSim sim)
{
  PetscFunctionBeginUser;
  PetscCall(GritFluidSetFromOptions(sim->fl)); /* first: the grain engine needs the fluid density */
  PetscCall(GritDemSetFromOptions(&sim->dem, sim->comm, GritFluidDensity(sim->fl)));
  PetscCall(GritInitSetFromOptions(&sim->init, sim->comm));
  PetscCall(GritOutputSetFromOptions(&sim->out, sim->comm));
  PetscCall(GritCheckpointSetFromOptions(&sim->ck, sim->comm, sim->out.dir));
  PetscCall(GritGuardSetFromOptions(&sim->guard, sim->comm));
  PetscCall(GritStopSetFromOptions(&sim->stop, sim->comm));
  PetscCall(GritRunSetFromOptions(&sim->run, sim->comm));
  PetscCall(GritRunCheckDeclared(sim->comm)); /* every table is read: a name under grit's prefixes they do not declare is a typo */
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritSimSetUpModules(GritSim sim)
{
  GritStateModule m;
  PetscFunctionBeginUser;
  PetscCall(GritDemSetUp(&sim->dem));
  PetscCall(GritFluidSetUp(sim->fl, &sim->dem));
  {
    GritStrictness st;
    PetscCall(GritOptionsGetStrictness(&st));
    if (st != GRIT_STRICT_OFF) PetscCall(GritFluidReadSolverOptions(sim->fl)); /* so that the check below sees the solvers' options read */
  }
  /* what a checkpoint holds, in the order a restart loads it */
  PetscCall(GritDemStateModule(&sim->dem, &m));
  PetscCall(GritCheckpointRegister(&sim->ck, &m));
  PetscCall(GritFluidStateModule(sim->fl, &m));
  PetscCall(GritCheckpointRegister(&sim->ck, &m));
  PetscCall(GritOutputStateModule(&sim->out, &m));
  PetscCall(GritCheckpointRegister(&sim->ck, &m));
  PetscCall(GritInitStateModule(&sim->init, &m));
  PetscCall(GritCheckpointRegister(&sim->ck, &m));
  PetscCall(GritStopStateModule(&sim->stop, &m));
  PetscCall(GritCheckpointRegister(&sim->ck, &m));
  {
    PetscBool exact;
    char      why[256];
    PetscCall(GritFluidCheckpointable(sim->fl, &exact, why, sizeof why));
    if (!exact) PetscCall(GritCheckpointSetInexact(&sim->ck, why));
  }
  PetscCall(GritSimCheckOptions(sim, PETSC_FALSE, PETSC_TRUE)); /* every module has read its options now */
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* Bytes of one checkpoint (an estimate for the free-space check). */
static PetscLogDouble CheckpointBytes(GritSim sim)
{
  PetscLogDouble b = 16384 + 8.0 * (GR_NREAL + GI_NINT + 4) * sim->dem.par.N;
  if (GritFluidOn(sim->fl)) b += 8.0 * (GF_NF + 2) * sim->dem.dom.Mx * sim->dem.dom.My;
  return b;
}

/* Before anything large is allocated (also -grit_check): the rules that need several modules
 * and the memory the run needs against what the hosts have. */
static PetscErrorCode Preflight(GritSim sim, PetscBool dry)
{
  PetscLogDouble need, part, avail;
  PetscInt       Mx, My;
  PetscMPIInt    size;
  char           dem[256], fl[128], what[512];
  PetscFunctionBeginUser;
  PetscCallMPI(MPI_Comm_size(sim->comm, &size));
  PetscCall(GritDemMemoryEstimate(&sim->dem, size, &need, &Mx, &My, dem, sizeof dem));
  PetscCall(GritFluidMemoryEstimate(sim->fl, Mx, My, size, &part, fl, sizeof fl));
  need += part + 100e6; /* + the libraries and buffers of a process */
  if (!sim->run.restart[0] && sim->init.type == GRIT_INIT_FILE) need += 48.0 * sim->dem.par.N; /* every rank reads the whole file */
  PetscCall(PetscSNPrintf(what, sizeof what, "%s%s%s, per rank %.3g GB", dem, fl[0] ? ", " : "", fl, need / 1e9));
  PetscCall(GritMemoryCheck(sim->comm, need, what, &avail));
  if (dry) PetscCall(PetscPrintf(sim->comm, "grit: memory: about %.3g GB per rank (%s); %.3g GB available on the fullest host\n", need / 1e9, what, avail / 1e9));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* Every path before any compute (also -grit_check, dry: nothing created): output, checkpoint,
 * the initial state's (lattice, cache, file). */
static PetscErrorCode Paths(GritSim sim, PetscBool dry)
{
  GritCheckpoint *ck       = &sim->ck;
  const PetscBool restart  = (PetscBool)(sim->run.restart[0] != 0);
  const PetscBool periodic = (PetscBool)(ck->every > 0 || ck->minutes > 0 || ck->at_end);
  GritRunStamp    stamp;
  PetscFunctionBeginUser;
  PetscCall(GritOutputPrepare(&sim->out, &sim->dem, sim->fl, sim->dem.t_final, sim->dem.max_steps, dry));
  PetscCall(GritCheckpointPrepare(ck, CheckpointBytes(sim), dry));
  /* the run: a new one, or the one of the checkpoint it continues (verified, compatible) */
  if (restart) {
    PetscCall(GritCheckpointFind(ck, sim->run.restart, sim->restart_path, sizeof sim->restart_path, &stamp));
    PetscCall(GritCheckpointCheckCompatible(ck, sim->restart_path));
  } else {
    PetscCall(GritInitCheck(sim, dry));
    PetscCall(GritRunStampCreate(sim->comm, sim->init.seed, &stamp));
  }
  sim->out.stamp = stamp;
  ck->stamp      = stamp;
  { /* the directories: no other live run in them (a lock), no other run's output in them */
    char      what[96], od[PETSC_MAX_PATH_LEN] = "", cd[PETSC_MAX_PATH_LEN] = "";
    PetscBool cdir, same;
    PetscCall(PetscSNPrintf(what, sizeof what, "run %s", stamp.id));
    if (!realpath(sim->out.dir, od)) PetscCall(PetscStrncpy(od, sim->out.dir, sizeof od));
    if (!realpath(ck->dir, cd)) PetscCall(PetscStrncpy(cd, ck->dir, sizeof cd));
    PetscCall(PetscStrcmp(od, cd, &same));
    PetscCall(PetscTestDirectory(ck->dir, 'r', &cdir));
    if (sim->out.enabled) {
      PetscCall(GritDirLock(sim->comm, sim->out.dir, "-out_dir", what, dry, &sim->out.lock));
      PetscCall(GritOutputClaim(&sim->out, sim->comm, restart, dry));
    }
    if (periodic && !(same && sim->out.enabled)) PetscCall(GritDirLock(sim->comm, ck->dir, "-checkpoint_dir", what, dry, &ck->lock));
    if (periodic || (ck->on_signal && cdir)) PetscCall(GritCheckpointClaim(ck, &stamp, sim->out.overwrite, dry));
  }
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritSimSetUp(GritSim sim)
{
  GritFluidStats st;
  PetscFunctionBeginUser;
  PetscCall(Preflight(sim, PETSC_FALSE));
  PetscCall(GritSimSetUpModules(sim));
  PetscCall(Paths(sim, PETSC_FALSE)); /* before any compute (settling is compute) */
  /* then the solvers' options: PETSc reads some (monitors, reasons) only in a solve, so the
     check waits for the next solve of a restarted run and for the first TS step (the second
     fluid solve) of a compressible one; GritSimStep does it when due */
  sim->options_check_solves = -1;
  if (sim->run.restart[0]) {
    PetscCall(GritCheckpointRestart(&sim->ck, sim->restart_path));
    sim->restarted = PETSC_TRUE;
    PetscCall(GritFluidGetStats(sim->fl, &st));
    sim->options_check_solves = GritFluidOn(sim->fl) ? st.nsolves + 1 : 0;
  } else {
    PetscCall(GritInitApply(sim));
    PetscCall(GritDemCheckGrains(&sim->dem, "the initial state"));
    PetscCall(GritSimPrime(sim));
    PetscCall(GritFluidGetStats(sim->fl, &st));
    if (GritFluidOn(sim->fl) && st.compressible) sim->options_check_solves = 2;
    else PetscCall(GritSimCheckOptions(sim, PETSC_TRUE, PETSC_FALSE));
  }
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* the forces at t0 */
static PetscErrorCode Prime(GritSim sim, GritStatus *st)
{
  PetscFunctionBeginUser;
  *st = GRIT_STATUS_OK;
  PetscCall(GritDemPrime(&sim->dem));
  PetscCall(GritDemForces(&sim->dem));
  PetscCall(GritFluidStep(sim->fl, &sim->dem));
  PetscCall(GritDemAccelerate(&sim->dem));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* the algorithm of one coupled step */
static PetscErrorCode Step(GritSim sim, GritStatus *st)
{
  PetscFunctionBeginUser;
  PetscCall(GritInjectFault(sim, PETSC_FALSE));
  PetscCall(GritDemDrift(&sim->dem, st));
  if (*st) PetscFunctionReturn(PETSC_SUCCESS);
  PetscCall(GritDemForces(&sim->dem));
  PetscCall(GritFluidStep(sim->fl, &sim->dem));
  PetscCall(GritDemKick(&sim->dem));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* Computation under the guards: an error raised inside (solver divergence, migration, ...) and a
 * bad status are reported by GritGuardReport. */
static PetscErrorCode Guarded(GritSim sim, PetscErrorCode (*body)(GritSim, GritStatus *))
{
  GritErrRecord  rec;
  GritStatus     st = GRIT_STATUS_OK;
  PetscErrorCode ierr;
  PetscFunctionBeginUser;
  PetscCall(GritErrRecordInit(&rec));
  PetscCall(PetscPushErrorHandler(GritRecordErrorHandler, &rec));
  ierr = body(sim, &st);
  PetscCall(PetscPopErrorHandler());
  if (ierr) {
    if (rec.self && sim->dem.dom.size > 1) {
      /* raised on one rank only: the others cannot join a collective diagnostic */
      PetscCall(PetscPrintf(PETSC_COMM_SELF, "grit: GUARD: error on rank %d at step %" PetscInt_FMT ", t = %.9g s: %s; no diagnostic snapshot (the error was not collective); aborting\n", (int)sim->dem.dom.rank, sim->dem.step, (double)sim->dem.t, rec.msg));
      PETSCABORT(PETSC_COMM_WORLD, ierr);
    }
    PetscCall(GritGuardReport(sim, ierr == PETSC_ERR_NOT_CONVERGED ? GRIT_GUARD_SOLVER : ierr == PETSC_ERR_FP ? GRIT_GUARD_NAN_GRAIN : GRIT_GUARD_ERROR, rec.msg));
  }
  if (st == GRIT_STATUS_NAN_GRAIN) PetscCall(GritGuardReport(sim, GRIT_GUARD_NAN_GRAIN, "non-finite position after the drift"));
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritSimPrime(GritSim sim)
{
  PetscFunctionBeginUser;
  PetscCall(Guarded(sim, Prime));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* One step under the guards, then the periodic checks and the deferred option check. */
PetscErrorCode GritSimStep(GritSim sim)
{
  GritGuardCause cause;
  PetscFunctionBeginUser;
  PetscCall(Guarded(sim, Step));
  PetscCall(GritInjectFault(sim, PETSC_TRUE));
  if (sim->dem.step % sim->guard.every == 0) {
    PetscCall(GritGuardCheck(sim, &cause));
    if (cause != GRIT_GUARD_NONE) PetscCall(GritGuardReport(sim, cause, NULL));
  }
  if (sim->options_check_solves >= 0) {
    GritFluidStats fs;
    PetscCall(GritFluidGetStats(sim->fl, &fs));
    if (!GritFluidOn(sim->fl) || fs.nsolves >= sim->options_check_solves) {
      PetscCall(GritSimCheckOptions(sim, PETSC_TRUE, PETSC_FALSE));
      sim->options_check_solves = -1;
    }
  }
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* a checkpoint due, or a signal: write it (and stop after a signal) */
static PetscErrorCode Checkpoints(GritSim sim, PetscBool *stop)
{
  GritCheckpointAction act;
  int                  sig;
  const char          *reason;
  PetscFunctionBeginUser;
  *stop = PETSC_FALSE;
  PetscCall(GritCheckpointPoll(&sim->ck, sim->dem.step, &act, &sig, &reason));
  if (act == GRIT_CKPT_SIGNAL && !sim->ck.exact) {
    PetscCall(PetscPrintf(sim->comm, "grit: caught %s at step %" PetscInt_FMT ", t = %.9g s: stopping without a checkpoint (%s)\n", reason, sim->dem.step, (double)sim->dem.t, sim->ck.inexact));
    sim->exit_code = 128 + sig;
    *stop          = PETSC_TRUE;
  } else if (act == GRIT_CKPT_SIGNAL) {
    PetscCall(PetscPrintf(sim->comm, "grit: caught %s at step %" PetscInt_FMT ", t = %.9g s: writing a checkpoint and stopping\n", reason, sim->dem.step, (double)sim->dem.t));
    PetscCall(GritCheckpointWrite(&sim->ck, sim->dem.t, sim->dem.step, reason));
    PetscCall(PetscPrintf(sim->comm, "grit: stopped by %s; continue with -grit_restart %s\n", reason, sim->ck.dir));
    sim->exit_code = 128 + sig;
    *stop          = PETSC_TRUE;
  } else if (act == GRIT_CKPT_DUE) PetscCall(GritCheckpointWrite(&sim->ck, sim->dem.t, sim->dem.step, reason));
  PetscFunctionReturn(PETSC_SUCCESS);
}

static PetscErrorCode Output(GritSim sim)
{
  PetscFunctionBeginUser;
  PetscCall(PetscLogStagePush(sim->stage_io));
  PetscCall(GritOutputMaybeWrite(&sim->out, &sim->dem, sim->fl));
  PetscCall(PetscLogStagePop());
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritSimRun(GritSim sim)
{
  GritDem  *dem = &sim->dem;
  PetscBool stop = PETSC_FALSE, done = PETSC_FALSE;
  PetscFunctionBeginUser;
  PetscCall(PetscLogStagePush(sim->stage_run));
  if (!sim->restarted) PetscCall(GritStopCheckStart(&sim->stop, dem));
  PetscCall(PetscTime(&sim->mon.wall0));
  sim->mon.step0 = dem->step;
  sim->mon.wlast = 0;
  sim->mon.rate  = 0;
  if (!sim->restarted) { /* a restarted run keeps its counters and wrote this snapshot already */
    PetscCall(GritDemResetOverlapRecord(dem));
    PetscCall(Output(sim));
  }
  PetscCall(GritMonitorStep(sim, PETSC_TRUE));
  sim->mon.wallw = sim->mon.wall0;
  GritCheckpointArmSignals(); /* a signal now gets a checkpoint */
  while (!stop && !done && dem->t < dem->t_final - 0.5 * dem->dt && (dem->max_steps < 0 || dem->step < dem->max_steps)) {
    if (dem->step - sim->mon.step0 == sim->run.timing_warmup && sim->run.timing_warmup > 0) {
      PetscCallMPI(MPI_Barrier(sim->comm));
      PetscCall(PetscTime(&sim->mon.wallw));
    }
    PetscCall(GritSimStep(sim));
    PetscCall(Output(sim));
    PetscCall(GritMonitorStep(sim, PETSC_FALSE));
    PetscCall(Checkpoints(sim, &stop));
    PetscCall(GritStopCheck(&sim->stop, dem, &done));
  }
  if (done) { /* a run that ends on a criterion ends with a snapshot of that state */
    PetscCall(PetscLogStagePush(sim->stage_io));
    PetscCall(GritOutputWriteNow(&sim->out, dem, sim->fl));
    PetscCall(PetscLogStagePop());
  }
  if (sim->ck.at_end && !sim->exit_code) PetscCall(GritCheckpointWrite(&sim->ck, dem->t, dem->step, "end of run"));
  if (dem->step != sim->mon.slast) PetscCall(GritMonitorStep(sim, PETSC_TRUE)); /* the last line, unless just printed */
  PetscCall(PetscLogStagePop());
  {
    PetscLogDouble now;
    const PetscInt timed = dem->step - sim->mon.step0 - sim->run.timing_warmup;
    PetscCallMPI(MPI_Barrier(sim->comm));
    PetscCall(PetscTime(&now));
    if (timed > 0)
      PetscCall(PetscPrintf(sim->comm, "grit: timing: %.4f s for %" PetscInt_FMT " steps after %" PetscInt_FMT " warm-up steps: %.4f us per grain-step on %d ranks\n", (double)(now - sim->mon.wallw), timed, sim->run.timing_warmup,
                            (double)(1e6 * (now - sim->mon.wallw) / ((PetscReal)timed * dem->par.N)), (int)dem->dom.size));
  }
  {
    PetscReal ov;
    PetscInt  nb;
    PetscCall(GritDemMaxOverlap(dem, &ov));
    PetscCall(GritDemListBuilds(dem, &nb));
    PetscCall(PetscPrintf(sim->comm, "grit: done: %" PetscInt_FMT " steps to t = %g s; maximum overlap reached %.4f %% of d (target %.4f %%); %" PetscInt_FMT " neighbour-list builds\n", dem->step, (double)dem->t, (double)(100 * ov / dem->par.d), (double)(100 * dem->par.ov_target), nb));
  }
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* -grit_check: everything a run checks before it computes - options, rules, memory, paths -
 * without creating anything; the scene shown, and no further */
PetscErrorCode GritSimCheckScene(GritSim sim)
{
  PetscFunctionBeginUser;
  PetscCall(Preflight(sim, PETSC_TRUE));
  PetscCall(GritSimSetUpModules(sim));
  PetscCall(Paths(sim, PETSC_TRUE));
  {
    GritStrictness st;
    PetscCall(GritOptionsGetStrictness(&st)); /* no solve follows: what a run would refuse after its first solve, now */
    if (st == GRIT_STRICT_ALL) PetscCall(GritSimCheckOptions(sim, PETSC_TRUE, PETSC_TRUE));
  }
  PetscCall(GritSimView(sim, PETSC_VIEWER_STDOUT_WORLD));
  PetscCall(PetscPrintf(sim->comm, "grit: -grit_check: the scene is valid\n"));
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritSimView(GritSim sim, PetscViewer v)
{
  PetscFunctionBeginUser;
  PetscCall(PetscViewerASCIIPrintf(v, "grit %s on %d ranks\n", GRIT_VERSION_STRING, (int)sim->dem.dom.size));
  PetscCall(GritDemView(&sim->dem, v));
  PetscCall(GritFluidView(sim->fl, v));
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritSimDestroy(GritSim *sim)
{
  PetscFunctionBeginUser;
  if (!*sim) PetscFunctionReturn(PETSC_SUCCESS);
  PetscCall(GritFluidDestroy(&(*sim)->fl));
  PetscCall(GritDemDestroy(&(*sim)->dem));
  PetscCall(GritOutputDestroy(&(*sim)->out));
  PetscCall(GritCheckpointDestroy(&(*sim)->ck));
  PetscCall(PetscFree(*sim));
  PetscCall(GritOptionsClearDefaults()); /* the solver defaults grit set are not the user's unused options */
  PetscFunctionReturn(PETSC_SUCCESS);
}
