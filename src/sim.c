/* The simulation: modules wired together, and the time step (-dem_).
 *
 * One step of velocity Verlet (thesis eq. 4.12):
 *   v(t+dt/2) = v(t) + dt/2 a(t);  x(t+dt) = x(t) + dt v(t+dt/2)
 *   vp        = v(t+dt/2) + dt/2 a(t)         predicted v(t+dt) for the dashpots
 *   rebuild lists if a grain moved more than skin/2, else refresh ghosts
 *   a(t+dt)   = F(x(t+dt), vp) / m
 *   v(t+dt)   = v(t+dt/2) + dt/2 a(t+dt)
 */
#include "grit.h"

GritLogIds GritLog;

PetscErrorCode GritLogRegister(void)
{
  static PetscBool done = PETSC_FALSE;
  PetscFunctionBeginUser;
  if (done) PetscFunctionReturn(PETSC_SUCCESS);
  done = PETSC_TRUE;
  PetscCall(PetscLogStageRegister("Settle", &GritLog.settle));
  PetscCall(PetscLogStageRegister("Run", &GritLog.run));
  PetscCall(PetscLogStageRegister("Output", &GritLog.io));
  PetscCall(PetscLogEventRegister("GritMigrate", DM_CLASSID, &GritLog.migrate));
  PetscCall(PetscLogEventRegister("GritGhostBuild", DM_CLASSID, &GritLog.ghost_build));
  PetscCall(PetscLogEventRegister("GritGhostRefresh", DM_CLASSID, &GritLog.ghost_refresh));
  PetscCall(PetscLogEventRegister("GritContacts", DM_CLASSID, &GritLog.force));
  PetscCall(PetscLogEventRegister("GritNeighList", DM_CLASSID, &GritLog.list));
  PetscCall(PetscLogEventRegister("GritIntegrate", DM_CLASSID, &GritLog.integrate));
  PetscCall(PetscLogEventRegister("GritWrite", DM_CLASSID, &GritLog.write));
  PetscCall(PetscLogEventRegister("GritDeposit", DM_CLASSID, &GritLog.deposit));
  PetscCall(PetscLogEventRegister("GritPressure", DM_CLASSID, &GritLog.pressure));
  PetscCall(PetscLogEventRegister("GritFluidForce", DM_CLASSID, &GritLog.fluidforce));
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritSimCreate(MPI_Comm comm, GritSim *sim)
{
  PetscFunctionBeginUser;
  PetscCall(GritLogRegister());
  PetscCall(PetscNew(sim));
  (*sim)->comm                 = comm;
  (*sim)->options_check_solves = -1; /* set by GritSimSetUp */
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritSimSetFromOptions(GritSim sim)
{
  GritContact *ct = &sim->ct;
  PetscReal    skin = 0.25;
  PetscFunctionBeginUser;
  PetscCall(GritParamsSetFromOptions(&sim->par, sim->comm));
  ct->steps_per_tc = 25;
  ct->dt_user      = 0;
  sim->t_final     = 0.1;
  sim->max_steps   = -1;
  PetscOptionsBegin(sim->comm, "dem_", "Grain dynamics", "grit");
  PetscCall(PetscOptionsReal("-steps_per_contact", "Time steps per shortest contact duration t_c (-)", "", ct->steps_per_tc, &ct->steps_per_tc, NULL));
  PetscCall(PetscOptionsReal("-dt", "Time step (s); 0: t_c / -dem_steps_per_contact", "", ct->dt_user, &ct->dt_user, NULL));
  PetscCall(PetscOptionsReal("-skin", "Verlet skin, in mean diameters (-)", "", skin, &skin, NULL));
  PetscCall(PetscOptionsReal("-t_final", "Simulated time to run (s)", "", sim->t_final, &sim->t_final, NULL));
  PetscCall(PetscOptionsInt("-max_steps", "Largest number of steps; <0: no limit (-)", "", sim->max_steps, &sim->max_steps, NULL));
  PetscOptionsEnd();
  PetscCheck(ct->steps_per_tc >= 5, sim->comm, PETSC_ERR_ARG_OUTOFRANGE, "Option -dem_steps_per_contact = %g is out of range: allowed >= 5 (velocity Verlet needs a resolved contact)", (double)ct->steps_per_tc);
  PetscCheck(ct->dt_user >= 0 && ct->dt_user <= sim->par.tc / 5, sim->comm, PETSC_ERR_ARG_OUTOFRANGE, "Option -dem_dt = %g s is out of range: allowed [0, t_c/5 = %g s]", (double)ct->dt_user, (double)(sim->par.tc / 5));
  PetscCheck(skin > 0 && skin <= 1, sim->comm, PETSC_ERR_ARG_OUTOFRANGE, "Option -dem_skin = %g is out of range: allowed (0, 1] mean diameters", (double)skin);
  PetscCheck(sim->t_final >= 0, sim->comm, PETSC_ERR_ARG_OUTOFRANGE, "Option -dem_t_final = %g is out of range: allowed >= 0 s", (double)sim->t_final);
  ct->dt   = ct->dt_user > 0 ? ct->dt_user : sim->par.tc / ct->steps_per_tc;
  ct->skin = skin * sim->par.d;
  ct->rc   = 2 * sim->par.a_max + ct->skin;
  PetscCall(GritFluidSetFromOptions(&sim->fl, &sim->par, sim->comm));
  PetscCall(GritPlateSetFromOptions(&sim->pl, sim->comm));
  PetscCall(GritInitSetFromOptions(&sim->init, sim->comm));
  PetscCall(GritOutputSetFromOptions(&sim->out, sim->comm));
  PetscCall(GritMonitorSetFromOptions(&sim->mon, sim->comm));
  PetscCall(GritCheckpointSetFromOptions(&sim->ck, &sim->out, sim->comm));
  PetscCall(GritGuardSetFromOptions(&sim->guard, sim->comm));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* Add grain id to this rank if its position lies in this rank's region. */
PetscErrorCode GritSimAddGrain(GritSim sim, PetscInt id, PetscReal x, PetscReal y, PetscReal vx, PetscReal vy, PetscReal r)
{
  GritGrains *g = &sim->gr;
  PetscMPIInt owner;
  PetscInt    i;
  PetscFunctionBeginUser;
  PetscCall(GritDomainOwnerOf(&sim->dom, x, y, &owner));
  if (owner != sim->dom.rank) PetscFunctionReturn(PETSC_SUCCESS);
  PetscCheck(g->nghost == 0, PETSC_COMM_SELF, PETSC_ERR_ORDER, "Grains can only be added while there are no ghosts");
  PetscCall(GritGrainsReserve(g, g->nown + 1));
  i = g->nown++;
  g->re[GR_X][i] = x;
  g->re[GR_Y][i] = y;
  g->re[GR_VX][i] = g->re[GR_VPX][i] = vx;
  g->re[GR_VY][i] = g->re[GR_VPY][i] = vy;
  g->re[GR_AX][i] = g->re[GR_AY][i] = 0;
  g->re[GR_R][i] = r;
  g->re[GR_M][i] = sim->par.rho_m * PETSC_PI * r * r * sim->par.h;
  g->in[GI_ID][i] = id;
  g->in[GI_LAYER][i] = 0;
  g->in[GI_TRACER][i] = 0;
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* With -options_left, an option nobody used after set-up is a typo: fail before computing. */
PetscErrorCode GritCheckUnusedOptions(MPI_Comm comm, PetscBool ours_only)
{
  /* grit's own prefixes: checked before any work; solver options (-pressure_ksp_*,
     monitors) are read lazily by PETSc and checked after the first step */
  const char *ours[] = {"cell_", "grain_", "fluid_", "dem_", "init_", "out_", "grit_", "plate_", "grid_", "checkpoint_", "guard_", NULL};
  PetscBool strict = PETSC_FALSE;
  PetscInt  n;
  char    **names, **values;
  PetscFunctionBeginUser;
  PetscCall(PetscOptionsHasName(NULL, NULL, "-options_left", &strict));
  if (!strict) PetscFunctionReturn(PETSC_SUCCESS);
  PetscCall(PetscOptionsLeftGet(NULL, &n, &names, &values));
  for (PetscInt i = 0; i < n; i++) {
    PetscBool later = PETSC_FALSE;
    /* read by PETSc itself at finalize */
    const char *lateopts[] = {"log_view", "options_left", "malloc_dump", "malloc_debug", "memory_view", "log_view_memory", NULL};
    for (const char **o = lateopts; *o; o++) {
      PetscBool eq;
      PetscCall(PetscStrcmp(names[i], *o, &eq));
      later = (PetscBool)(later || eq);
    }
    if (ours_only) {
      PetscBool mine = PETSC_FALSE;
      for (const char **o = ours; *o; o++) {
        PetscBool pre;
        PetscCall(PetscStrbeginswith(names[i], *o, &pre));
        mine = (PetscBool)(mine || pre);
      }
      later = (PetscBool)(later || !mine);
    }
    if (!later) {
      char msg[512];
      PetscCall(PetscSNPrintf(msg, sizeof(msg), "Unknown or unused option -%s%s%s (check its spelling; -help lists every option)", names[i], values[i] ? " " : "", values[i] ? values[i] : ""));
      PetscCall(PetscOptionsLeftRestore(NULL, &n, &names, &values));
      SETERRQ(comm, PETSC_ERR_ARG_WRONG, "%s", msg);
    }
  }
  PetscCall(PetscOptionsLeftRestore(NULL, &n, &names, &values));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* Every grain finite, inside the cell (its centre within the walls) and of positive
 * size; collective: the first bad grain (by id) is named on every rank. */
PetscErrorCode GritSimCheckGrains(GritSim sim)
{
  const GritGrains *g = &sim->gr;
  PetscInt          bad = PETSC_MAX_INT, n = g->nown;
  PetscReal         info[5] = {0, 0, 0, 0, 0};
  PetscFunctionBeginUser;
  for (PetscInt i = 0; i < g->nown; i++) {
    const PetscReal x = g->re[GR_X][i], y = g->re[GR_Y][i], vx = g->re[GR_VX][i], vy = g->re[GR_VY][i], r = g->re[GR_R][i];
    if (PetscIsInfOrNanReal(x + y + vx + vy + r) || !(x > 0 && x < sim->par.W && y > 0 && y < sim->par.H && r > 0)) bad = PetscMin(bad, g->in[GI_ID][i]);
  }
  PetscCallMPI(MPIU_Allreduce(MPI_IN_PLACE, &bad, 1, MPIU_INT, MPI_MIN, sim->comm));
  if (bad < PETSC_MAX_INT) {
    for (PetscInt i = 0; i < g->nown; i++)
      if (g->in[GI_ID][i] == bad) {
        info[0] = g->re[GR_X][i]; info[1] = g->re[GR_Y][i]; info[2] = g->re[GR_VX][i]; info[3] = g->re[GR_VY][i]; info[4] = g->re[GR_R][i];
      }
    PetscCallMPI(MPIU_Allreduce(MPI_IN_PLACE, info, 5, MPIU_REAL, MPIU_SUM, sim->comm));
    SETERRQ(sim->comm, PETSC_ERR_ARG_OUTOFRANGE, "Grain %" PetscInt_FMT " is invalid: position (%g, %g) m (cell [0, %g] x [0, %g]), velocity (%g, %g) m/s, radius %g m", bad, (double)info[0], (double)info[1], (double)sim->par.W, (double)sim->par.H, (double)info[2], (double)info[3], (double)info[4]);
  }
  PetscCallMPI(MPIU_Allreduce(MPI_IN_PLACE, &n, 1, MPIU_INT, MPI_SUM, sim->comm));
  PetscCheck(n == sim->par.N, sim->comm, PETSC_ERR_ARG_INCOMP, "The initial state holds %" PetscInt_FMT " grains, -grain_count is %" PetscInt_FMT, n, sim->par.N);
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* Domain, cell lists and solvers: everything but the grains. */
PetscErrorCode GritSimSetUpModules(GritSim sim)
{
  PetscFunctionBeginUser;
  PetscCall(GritDomainSetUp(&sim->dom, sim->comm, &sim->par, sim->ct.rc));
  PetscCall(GritContactSetUp(&sim->ct, &sim->par, &sim->dom));
  PetscCall(GritFluidSetUp(&sim->fl, &sim->dom));
  PetscCall(GritCheckUnusedOptions(sim->comm, PETSC_TRUE)); /* every module has read its options now */
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritSimSetUp(GritSim sim)
{
  PetscFunctionBeginUser;
  PetscCall(GritSimSetUpModules(sim));
  PetscCall(GritOutputPrepare(sim)); /* before any compute (settling is compute) */
  PetscCall(GritCheckpointPrepare(sim));
  /* then the solvers' options: PETSc reads some (monitors, reasons) only in a solve, so the
     check waits for the next solve of a restarted run and for the first TS step (the second
     fluid solve) of a compressible one; GritSimStep does it when due */
  sim->options_check_solves = -1;
  if (sim->ck.restart[0]) {
    PetscCall(GritCheckpointRestart(sim));
    sim->options_check_solves = sim->fl.on ? sim->fl.nsolves + 1 : 0;
  } else {
    PetscCall(GritInitApply(sim));
    PetscCall(GritSimCheckGrains(sim));
    PetscCall(GritSimPrime(sim));
    if (sim->fl.on && sim->fl.C) sim->options_check_solves = 2;
    else PetscCall(GritCheckUnusedOptions(sim->comm, PETSC_FALSE));
  }
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* Migrate, sort, ghosts, neighbour list; positions of this build remembered for the skin check. */
PetscErrorCode GritSimRebuild(GritSim sim)
{
  GritGrains *g = &sim->gr;
  PetscFunctionBeginUser;
  PetscCall(GritDomainMigrate(&sim->dom, g, sim->par.N));
  PetscCall(GritContactSortOwned(&sim->ct, &sim->dom, g));
  PetscCall(GritDomainGhostsBuild(&sim->dom, g));
  PetscCall(GritContactBuildList(&sim->ct, &sim->par, &sim->dom, g));
  PetscCall(PetscArraycpy(g->x0, g->re[GR_X], g->nown));
  PetscCall(PetscArraycpy(g->y0, g->re[GR_Y], g->nown));
  for (PetscInt i = 0; i < g->nown; i++) g->minv[i] = 1 / g->re[GR_M][i]; /* added mass overwrites it every step */
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* All forces at the current positions and predicted velocities. */
static PetscErrorCode ApplyDrag(GritSim);
static PetscErrorCode Forces(GritSim sim, PetscReal t)
{
  GritGrains *g = &sim->gr;
  PetscFunctionBeginUser;
  if (sim->fl.on && sim->step >= sim->fl.next_solve) {
    /* the pressure is held between solves, so the drag lags: the lag must stay below
       the drag relaxation time (work-precision study: solving every 20 steps, 2.4 tau,
       went unstable in water/glycerol) */
    GritFluid *fl = &sim->fl;
    PetscCall(GritFluidDeposit(fl, &sim->dom, &sim->par, g));
    PetscCall(GritFluidSolve(fl, &sim->dom, t));
    fl->interval   = PetscMax(1, PetscMin(fl->solve_every, (PetscInt)(fl->tau_frac * fl->tau_min / sim->ct.dt)));
    fl->next_solve = sim->step + fl->interval;
  }
  PetscCall(GritContactForces(&sim->ct, &sim->par, &sim->pl, g));
  if (sim->fl.on) PetscCall(GritFluidForces(&sim->fl, &sim->dom, &sim->par, g));
  if (sim->ct.drag > 0) PetscCall(ApplyDrag(sim));
  PetscFunctionReturn(PETSC_SUCCESS);
}

static PetscErrorCode ApplyDrag(GritSim sim)
{
  GritGrains      *g = &sim->gr;
  const PetscReal  c = sim->ct.drag;
  const PetscReal *m = g->re[GR_M], *vx = g->re[GR_VPX], *vy = g->re[GR_VPY];
  PetscFunctionBeginUser;
  for (PetscInt i = 0; i < g->nown; i++) {
    g->fx[i] -= c * m[i] * vx[i];
    g->fy[i] -= c * m[i] * vy[i];
  }
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* Plate friction in each half kick, as a limiter in velocity space: the speed
 * falls by at most dt/2 * F_cap/m and never reverses, so a grain whose
 * driving force is below the cap stays at rest (static) and a sliding grain is
 * decelerated by the full Coulomb force (kinetic). */
static inline __attribute__((always_inline)) void Limit(PetscReal *vx, PetscReal *vy, PetscReal dv)
{
  const PetscReal s = PetscSqrtReal(*vx * *vx + *vy * *vy);
  const PetscReal f = s > dv ? 1 - dv / s : 0;
  *vx *= f;
  *vy *= f;
}

static inline __attribute__((always_inline)) void FinalKickKernel(GritGrains *g, PetscReal hdt, const int FR)
{
  const PetscReal *minv = g->minv, *fx = g->fx, *fy = g->fy, *fc = g->fcap;
  PetscReal       *vx = g->re[GR_VX], *vy = g->re[GR_VY], *ax = g->re[GR_AX], *ay = g->re[GR_AY];
  for (PetscInt i = 0; i < g->nown; i++) {
    ax[i] = fx[i] * minv[i];
    ay[i] = fy[i] * minv[i];
    vx[i] += hdt * ax[i];
    vy[i] += hdt * ay[i];
    if (FR) Limit(&vx[i], &vy[i], hdt * fc[i] * minv[i]);
  }
}

static PetscErrorCode FinalKick(GritSim sim)
{
  PetscFunctionBeginUser;
  if (sim->pl.on) FinalKickKernel(&sim->gr, 0.5 * sim->ct.dt, 1);
  else FinalKickKernel(&sim->gr, 0.5 * sim->ct.dt, 0);
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* First half kick, drift, predicted velocity; returns the largest squared displacement since the last rebuild. */
static inline __attribute__((always_inline)) PetscReal KickDriftKernel(GritGrains *g, PetscReal dt, const int FR)
{
  const PetscReal  hdt = 0.5 * dt;
  PetscReal       *x = g->re[GR_X], *y = g->re[GR_Y], *vx = g->re[GR_VX], *vy = g->re[GR_VY], *vpx = g->re[GR_VPX], *vpy = g->re[GR_VPY];
  const PetscReal *ax = g->re[GR_AX], *ay = g->re[GR_AY], *x0 = g->x0, *y0 = g->y0, *fc = g->fcap, *minv = g->minv;
  PetscReal        maxd2 = 0;
  for (PetscInt i = 0; i < g->nown; i++) {
    vx[i] += hdt * ax[i];
    vy[i] += hdt * ay[i];
    if (FR) Limit(&vx[i], &vy[i], hdt * fc[i] * minv[i]);
    x[i] += dt * vx[i];
    y[i] += dt * vy[i];
    vpx[i] = vx[i] + hdt * ax[i];
    vpy[i] = vy[i] + hdt * ay[i];
    if (FR) Limit(&vpx[i], &vpy[i], hdt * fc[i] * minv[i]);
    {
      const PetscReal dx = x[i] - x0[i], dy = y[i] - y0[i], d2 = dx * dx + dy * dy;
      maxd2 = (d2 > maxd2 || d2 != d2) ? d2 : maxd2; /* a NaN stays: the guard sees it */
    }
  }
  return maxd2;
}

/* Forces and accelerations at the current state (before the first step). */
PetscErrorCode GritSimPrime(GritSim sim)
{
  GritGrains *g = &sim->gr;
  PetscFunctionBeginUser;
  for (PetscInt i = 0; i < g->nown; i++) {
    g->re[GR_VPX][i] = g->re[GR_VX][i];
    g->re[GR_VPY][i] = g->re[GR_VY][i];
  }
  PetscCall(GritSimRebuild(sim));
  PetscCall(Forces(sim, sim->t));
  for (PetscInt i = 0; i < g->nown; i++) {
    g->re[GR_AX][i] = g->fx[i] * g->minv[i];
    g->re[GR_AY][i] = g->fy[i] * g->minv[i];
  }
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritSimStep(GritSim sim)
{
  GritGrains     *g = &sim->gr;
  GritContact    *ct = &sim->ct;
  const PetscReal dt = ct->dt;
  PetscReal       maxd2;
  PetscFunctionBeginUser;
  PetscCall(PetscLogEventBegin(GritLog.integrate, 0, 0, 0, 0));
  maxd2 = sim->pl.on ? KickDriftKernel(g, dt, 1) : KickDriftKernel(g, dt, 0);
  PetscCall(PetscLogEventEnd(GritLog.integrate, 0, 0, 0, 0));

  if (maxd2 != maxd2) maxd2 = (PetscReal)INFINITY; /* MPI_MAX of a NaN may differ between ranks; of Inf it does not */
  PetscCallMPI(MPIU_Allreduce(MPI_IN_PLACE, &maxd2, 1, MPIU_REAL, MPIU_MAX, sim->comm));
  if (PetscIsInfOrNanReal(maxd2)) PetscCall(GritGuardFail(sim, GRIT_GUARD_NAN_GRAIN, "non-finite position after the drift"));
  if (maxd2 > 0.25 * ct->skin * ct->skin) PetscCall(GritSimRebuild(sim));
  else PetscCall(GritDomainGhostsRefresh(&sim->dom, g));
  sim->par.floor_y = sim->par.floor_v * (sim->t + dt); /* forces at t + dt */
  PetscCall(Forces(sim, sim->t + dt));
  if (sim->options_check_solves >= 0 && (!sim->fl.on || sim->fl.nsolves >= sim->options_check_solves)) {
    PetscCall(GritCheckUnusedOptions(sim->comm, PETSC_FALSE));
    sim->options_check_solves = -1;
  }
  PetscCall(PetscLogEventBegin(GritLog.integrate, 0, 0, 0, 0));
  PetscCall(FinalKick(sim));
  PetscCall(PetscLogEventEnd(GritLog.integrate, 0, 0, 0, 0));
  sim->t += dt;
  sim->step++;
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritSimRun(GritSim sim)
{
  PetscFunctionBeginUser;
  PetscCall(PetscLogStagePush(GritLog.run));
  PetscCall(PetscTime(&sim->mon.wall0));
  sim->mon.step0 = sim->step;
  if (!sim->ck.restarted) { /* a restarted run keeps its counters and wrote this snapshot already */
    sim->ct.maxov = 0;
    PetscCall(GritOutputMaybeWrite(sim));
  }
  PetscCall(GritMonitorStep(sim, PETSC_TRUE));
  sim->mon.wallw = sim->mon.wall0;
  while (sim->t < sim->t_final - 0.5 * sim->ct.dt && (sim->max_steps < 0 || sim->step < sim->max_steps)) {
    if (sim->step - sim->mon.step0 == sim->mon.warmup && sim->mon.warmup > 0) {
      PetscCallMPI(MPI_Barrier(sim->comm));
      PetscCall(PetscTime(&sim->mon.wallw));
    }
    PetscBool stop;
    PetscCall(GritGuardStep(sim)); /* GritSimStep, then the guards (guard.c) */
    PetscCall(GritOutputMaybeWrite(sim));
    PetscCall(GritMonitorStep(sim, PETSC_FALSE));
    PetscCall(GritCheckpointStep(sim, &stop)); /* checkpoints due, SIGTERM/SIGINT (checkpoint.c) */
    if (stop) break;
  }
  PetscCall(GritCheckpointEnd(sim));
  PetscCall(GritMonitorStep(sim, PETSC_TRUE));
  PetscCall(PetscLogStagePop());
  {
    PetscLogDouble now;
    const PetscInt timed = sim->step - sim->mon.step0 - sim->mon.warmup;
    PetscCallMPI(MPI_Barrier(sim->comm));
    PetscCall(PetscTime(&now));
    if (timed > 0)
      PetscCall(PetscPrintf(sim->comm, "grit: timing: %.4f s for %" PetscInt_FMT " steps after %" PetscInt_FMT " warm-up steps: %.4f us per grain-step on %d ranks\n", (double)(now - sim->mon.wallw), timed, sim->mon.warmup,
                            (double)(1e6 * (now - sim->mon.wallw) / ((PetscReal)timed * sim->par.N)), (int)sim->dom.size));
  }
  {
    PetscReal ov;
    PetscCall(GritSimMaxOverlap(sim, &ov));
    PetscCall(PetscPrintf(sim->comm, "grit: done: %" PetscInt_FMT " steps to t = %g s; maximum overlap reached %.4f %% of d (target %.4f %%); %" PetscInt_FMT " neighbour-list builds\n", sim->step, (double)sim->t, (double)(100 * ov / sim->par.d),
                          (double)(100 * sim->par.ov_target), sim->ct.nbuilds));
  }
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritSimKineticEnergy(GritSim sim, PetscReal *ke)
{
  const GritGrains *g = &sim->gr;
  PetscReal         s = 0;
  PetscFunctionBeginUser;
  for (PetscInt i = 0; i < g->nown; i++) s += 0.5 * g->re[GR_M][i] * (PetscSqr(g->re[GR_VX][i]) + PetscSqr(g->re[GR_VY][i]));
  PetscCallMPI(MPIU_Allreduce(&s, ke, 1, MPIU_REAL, MPIU_SUM, sim->comm));
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritSimEnergy(GritSim sim, PetscReal *en)
{
  const GritGrains *g = &sim->gr;
  const PetscReal   gfac = sim->par.g * (1 - sim->par.rho_f / sim->par.rho_m);
  PetscReal         s = 0, pe;
  PetscFunctionBeginUser;
  for (PetscInt i = 0; i < g->nown; i++) s += 0.5 * g->re[GR_M][i] * (PetscSqr(g->re[GR_VX][i]) + PetscSqr(g->re[GR_VY][i])) + g->re[GR_M][i] * gfac * g->re[GR_Y][i];
  PetscCall(GritContactElasticEnergy(&sim->ct, &sim->par, g, &pe));
  s += pe;
  PetscCallMPI(MPIU_Allreduce(&s, en, 1, MPIU_REAL, MPIU_SUM, sim->comm));
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritSimMaxOverlap(GritSim sim, PetscReal *ov)
{
  PetscFunctionBeginUser;
  PetscCallMPI(MPIU_Allreduce(&sim->ct.maxov, ov, 1, MPIU_REAL, MPIU_MAX, sim->comm));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* A per-grain real field (GR_*) in id order on every rank (tests, small N). */
PetscErrorCode GritSimGatherById(GritSim sim, PetscInt field, PetscReal *all)
{
  const GritGrains *g = &sim->gr;
  PetscFunctionBeginUser;
  PetscCall(PetscArrayzero(all, sim->par.N));
  for (PetscInt i = 0; i < g->nown; i++) all[g->in[GI_ID][i]] = g->re[field][i];
  PetscCallMPI(MPIU_Allreduce(MPI_IN_PLACE, all, (PetscMPIInt)sim->par.N, MPIU_REAL, MPIU_SUM, sim->comm));
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritSimView(GritSim sim, PetscViewer v)
{
  PetscFunctionBeginUser;
  PetscCall(PetscViewerASCIIPrintf(v, "grit %s on %d ranks\n", GRIT_VERSION_STRING, (int)sim->dom.size));
  PetscCall(GritParamsView(&sim->par, v));
  PetscCall(GritFluidView(&sim->fl, v));
  if (sim->pl.on) PetscCall(PetscViewerASCIIPrintf(v, "Plate friction: gamma %g, Janssen lambda %g\n", (double)sim->pl.gamma, (double)sim->pl.lambda));
  PetscCall(PetscViewerASCIIPrintf(v, "Time step %g s (t_c/%g), skin %g m, %" PetscInt_FMT " x %" PetscInt_FMT " cells of %g x %g m\n", (double)sim->ct.dt, (double)(sim->par.tc / sim->ct.dt), (double)sim->ct.skin, sim->ct.ncx, sim->ct.ncy, (double)sim->ct.cw, (double)sim->ct.ch));
  PetscCall(GritDomainView(&sim->dom, v));
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritSimDestroy(GritSim *sim)
{
  PetscFunctionBeginUser;
  if (!*sim) PetscFunctionReturn(PETSC_SUCCESS);
  PetscCall(GritContactDestroy(&(*sim)->ct));
  PetscCall(GritFluidDestroy(&(*sim)->fl));
  PetscCall(GritDomainDestroy(&(*sim)->dom));
  PetscCall(GritGrainsDestroy(&(*sim)->gr));
  PetscCall(GritOutputDestroy(&(*sim)->out));
  PetscCall(PetscFree(*sim));
  PetscFunctionReturn(PETSC_SUCCESS);
}
