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

/* Settling: its own progress measure, the kinetic energy over the settled threshold, and an
 * ETA bounded by -init_settle_time (settling stops at the threshold or at that time). */
PetscErrorCode GritMonitorSettle(GritSim sim, PetscReal ke, PetscReal ke0, PetscReal tmin)
{
  GritDem  *dem = &sim->dem;
  PetscReal sps;
  PetscFunctionBeginUser;
  if (!sim->run.monitor || dem->step % sim->run.monitor_every) PetscFunctionReturn(PETSC_SUCCESS);
  sps = Rate(&sim->mon, dem->step);
  {
    const PetscReal left = (sim->init.settle_tmax - dem->t) / dem->dt;
    PetscCall(PetscPrintf(sim->comm, "grit: settling: step %8" PetscInt_FMT " t %.4e s (at least %.3g s, at most %.3g s)  KE/threshold %.3e  %7.1f steps/s  ETA at most %9.1f s\n", dem->step, (double)dem->t, (double)tmin, (double)sim->init.settle_tmax, (double)(ke / ke0), (double)sps,
                          (double)(sps > 0 ? PetscMax(left, 0) / sps : 0)));
  }
  PetscFunctionReturn(PETSC_SUCCESS);
}
