/* Progress lines (-grit_monitor): simulated time, speed, ETA, kinetic energy, overlap, balance,
 * and the fluid's solve interval and iterations. The ETA is from the recent rate (an
 * exponential average over the last lines), not the average since the start. */
#include "run.h"

/* steps per second over the last interval, smoothed (weight 1/2 on the newest) */
static PetscReal Rate(GritMonitor *mon, PetscInt step)
{
  PetscLogDouble now;
  PetscTime(&now);
  if (mon->wlast > 0 && step > mon->slast && now > mon->wlast) {
    const PetscReal r = (step - mon->slast) / (now - mon->wlast);
    mon->rate         = mon->rate > 0 ? 0.5 * mon->rate + 0.5 * r : r;
  }
  mon->wlast = now;
  mon->slast = step;
  return mon->rate;
}

PetscErrorCode GritMonitorStep(GritSim sim, PetscBool force)
{
  GritDem       *dem = &sim->dem;
  PetscReal      ke, ov, sps;
  PetscInt       nmm[2], nb;
  GritFluidStats fs;
  char           fl[192] = "";
  PetscFunctionBeginUser;
  if (!sim->run.monitor || (!force && dem->step % sim->run.monitor_every)) PetscFunctionReturn(PETSC_SUCCESS);
  PetscCall(GritDemKineticEnergy(dem, &ke));
  PetscCall(GritDemMaxOverlap(dem, &ov));
  PetscCall(GritDemListBuilds(dem, &nb));
  nmm[0] = dem->gr.nown;
  nmm[1] = -dem->gr.nown;
  PetscCallMPI(MPIU_Allreduce(MPI_IN_PLACE, nmm, 2, MPIU_INT, MPI_MIN, sim->comm));
  PetscCall(GritFluidGetStats(sim->fl, &fs));
  if (GritFluidOn(sim->fl)) {
    size_t len;
    PetscCall(PetscSNPrintf(fl, sizeof(fl), "  pressure every %" PetscInt_FMT " steps (tau_min %.2e s), %" PetscInt_FMT " solves, %.1f its/solve, %" PetscInt_FMT " implicit", fs.interval, (double)fs.tau_min, fs.nsolves, (double)fs.kspits / PetscMax(1, fs.nsolves), fs.nimplicit));
    PetscCall(PetscStrlen(fl, &len));
    if (fs.compressible) PetscCall(PetscSNPrintf(fl + len, sizeof(fl) - len, ", fluid mass drift %.2e", (double)fs.mass_drift));
  }
  sps = Rate(&sim->mon, dem->step);
  {
    const PetscReal left = dem->max_steps > 0 ? PetscMin((dem->t_final - dem->t) / dem->dt, (PetscReal)(dem->max_steps - dem->step)) : (dem->t_final - dem->t) / dem->dt;
    PetscCall(PetscPrintf(sim->comm, "grit: step %8" PetscInt_FMT " t %.6e s  %7.1f steps/s  ETA %9.1f s  KE %.4e J  max overlap %.3f %% d  grains/rank %" PetscInt_FMT "-%" PetscInt_FMT "  lists %" PetscInt_FMT "%s\n", dem->step, (double)dem->t, (double)sps,
                          (double)(sps > 0 ? PetscMax(left, 0) / sps : 0), (double)ke, (double)(100 * ov / dem->par.d), nmm[0], -nmm[1], nb, fl));
  }
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* Settling and packing: lines labelled "settling", the settled measure r over its threshold
 * (the packing is settled at r < 1), steps/s, and an ETA from the recent rate at which log r
 * falls (smoothed over the last lines like the step rate, not averaged since the start): the
 * time to r = 1, at least the time to the minimum settling time (steps_min), at most the time
 * to the step budget (steps_max). Printed every -grit_monitor_every steps, or when 10 s of wall
 * clock have passed since the last line (and at the first call). */
PetscErrorCode GritMonitorSettle(GritSim sim, const char *what, PetscReal r, PetscReal steps_min, PetscReal steps_max, const char *detail)
{
  GritMonitor   *mon = &sim->mon;
  GritDem       *dem = &sim->dem;
  PetscLogDouble now;
  PetscReal      sps, lr, eta, cap;
  PetscBool      known;
  PetscFunctionBeginUser;
  if (!sim->run.monitor) PetscFunctionReturn(PETSC_SUCCESS);
  PetscCall(PetscTime(&now));
  { /* the same decision on every rank: rank 0's clock */
    PetscMPIInt due = (PetscMPIInt)(dem->step % sim->run.monitor_every == 0 || mon->wlast == 0 || now - mon->wlast >= 10);
    PetscCallMPI(MPI_Bcast(&due, 1, MPI_INT, 0, sim->comm));
    if (!due) PetscFunctionReturn(PETSC_SUCCESS);
  }
  sps = Rate(mon, dem->step);
  lr  = PetscLogReal(PetscMax(r, 1e-300));
  if (mon->wconv > 0 && now > mon->wconv) {
    const PetscReal c = (mon->lconv - lr) / (now - mon->wconv);
    mon->conv_rate    = mon->conv_rate != 0 ? 0.5 * mon->conv_rate + 0.5 * c : c;
  }
  mon->wconv = now;
  mon->lconv = lr;
  cap        = sps > 0 ? PetscMax(steps_max, 0) / sps : 0;
  known      = (PetscBool)(r <= 1 || mon->conv_rate > 0);
  eta        = r <= 1 ? 0 : (known ? lr / mon->conv_rate : cap);
  if (sps > 0) eta = PetscMax(eta, PetscMax(steps_min, 0) / sps);
  eta = PetscMin(eta, cap);
  if (known) PetscCall(PetscPrintf(sim->comm, "grit: settling: %s: step %8" PetscInt_FMT "  settled measure %.3e (settled < 1, log10 %+.2f)  %s  %7.1f steps/s  ETA %.1f s (at most %.1f s)\n", what, dem->step, (double)r, (double)PetscLog10Real(PetscMax(r, 1e-300)), detail, (double)sps, (double)eta, (double)cap));
  else PetscCall(PetscPrintf(sim->comm, "grit: settling: %s: step %8" PetscInt_FMT "  settled measure %.3e (settled < 1, log10 %+.2f)  %s  %7.1f steps/s  ETA unknown: the measure is not falling (at most %.1f s)\n", what, dem->step, (double)r, (double)PetscLog10Real(PetscMax(r, 1e-300)), detail, (double)sps, (double)cap));
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritMonitorReset(GritSim sim)
{
  PetscFunctionBeginUser;
  sim->mon.wlast     = 0;
  sim->mon.slast     = 0;
  sim->mon.rate      = 0;
  sim->mon.wconv     = 0;
  sim->mon.lconv     = 0;
  sim->mon.conv_rate = 0;
  PetscFunctionReturn(PETSC_SUCCESS);
}
