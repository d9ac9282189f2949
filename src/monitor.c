/* Progress lines (-grit_monitor): simulated time, speed, ETA, energy, overlap, balance. */
#include "grit.h"

PetscErrorCode GritMonitorSetFromOptions(GritMonitor *mon, MPI_Comm comm)
{
  PetscFunctionBeginUser;
  mon->on    = PETSC_FALSE;
  mon->every = 1000;
  PetscOptionsBegin(comm, "grit_", "Monitoring", "grit");
  PetscCall(PetscOptionsBool("-monitor", "Print progress: time, steps/s, ETA, kinetic energy, max overlap, grains per rank", "", mon->on, &mon->on, NULL));
  PetscCall(PetscOptionsInt("-monitor_every", "Steps between progress lines (-)", "", mon->every, &mon->every, NULL));
  mon->warmup = 0;
  PetscCall(PetscOptionsInt("-timing_warmup", "Steps of the run excluded from the final timing line (-)", "", mon->warmup, &mon->warmup, NULL));
  PetscOptionsEnd();
  PetscCheck(mon->warmup >= 0, comm, PETSC_ERR_ARG_OUTOFRANGE, "Option -grit_timing_warmup = %" PetscInt_FMT " is out of range: allowed >= 0 steps", mon->warmup);
  PetscCheck(mon->every >= 1, comm, PETSC_ERR_ARG_OUTOFRANGE, "Option -grit_monitor_every = %" PetscInt_FMT " is out of range: allowed >= 1", mon->every);
  PetscCall(PetscTime(&mon->wall0));
  mon->step0 = 0;
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritMonitorStep(GritSim sim, PetscBool force)
{
  GritMonitor   *mon = &sim->mon;
  PetscReal      ke, ov;
  PetscInt       nmm[2];
  PetscLogDouble now;
  PetscFunctionBeginUser;
  if (!mon->on || (!force && sim->step % mon->every)) PetscFunctionReturn(PETSC_SUCCESS);
  PetscCall(GritSimKineticEnergy(sim, &ke));
  PetscCall(GritSimMaxOverlap(sim, &ov));
  nmm[0] = sim->gr.nown;
  nmm[1] = -sim->gr.nown;
  PetscCallMPI(MPIU_Allreduce(MPI_IN_PLACE, nmm, 2, MPIU_INT, MPI_MIN, sim->comm));
  PetscCall(PetscTime(&now));
  {
    char fl[192] = "";
    if (sim->fl.on) PetscCall(PetscSNPrintf(fl, sizeof(fl), "  pressure every %" PetscInt_FMT " steps (tau_min %.2e s), %" PetscInt_FMT " solves, %.1f its/solve", sim->fl.interval, (double)sim->fl.tau_min, sim->fl.nsolves, (double)sim->fl.kspits / PetscMax(1, sim->fl.nsolves)));
    if (sim->fl.on && sim->fl.C) {
      PetscReal drift;
      size_t    len;
      PetscCall(GritFluidMassDrift(&sim->fl, &drift));
      PetscCall(PetscStrlen(fl, &len));
      PetscCall(PetscSNPrintf(fl + len, sizeof(fl) - len, ", fluid mass drift %.2e", (double)drift));
    }
    const PetscReal sps = (sim->step - mon->step0) / PetscMax(now - mon->wall0, 1e-9);
    const PetscReal left = sim->max_steps > 0 ? PetscMin((sim->t_final - sim->t) / sim->ct.dt, (PetscReal)(sim->max_steps - sim->step)) : (sim->t_final - sim->t) / sim->ct.dt;
    PetscCall(PetscPrintf(sim->comm, "grit: step %8" PetscInt_FMT " t %.6e s  %7.1f steps/s  ETA %9.1f s  KE %.4e J  max overlap %.3f %% d  grains/rank %" PetscInt_FMT "-%" PetscInt_FMT "  lists %" PetscInt_FMT "%s\n", sim->step, (double)sim->t, (double)sps,
                          (double)(sps > 0 ? PetscMax(left, 0) / sps : 0), (double)ke, (double)(100 * ov / sim->par.d), nmm[0], -nmm[1], sim->ct.nbuilds, fl));
  }
  PetscFunctionReturn(PETSC_SUCCESS);
}
