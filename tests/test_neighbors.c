static const char help[] = "Cell lists and the Verlet list against brute force, on any rank count.\n"
                           "A falling, colliding gas of grains; after every rebuild every pair within\n"
                           "r_i + r_j + skin, and after every step every pair in contact, must be listed\n"
                           "exactly once (no tolerance: a missing pair is a wrong force).\n";
#include "run/run.h"
#include "dem/dem_impl.h"

int main(int argc, char **argv)
{
  GritSim  sim;
  PetscInt fails = 0, checks = 0, built = -1, npairs_total = 0;
  PetscFunctionBeginUser;
  PetscCall(PetscInitialize(&argc, &argv, NULL, help));
  PetscCall(PetscOptionsInsertString(NULL, "-cell_width 0.01 -cell_height 0.01 -grain_count 2500 -grain_diameter 1.4e-4 -grain_spread 0.2 -grain_impact_velocity 0.5 -init_type hex -init_hex_spacing 1.25 -init_jitter_velocity 0.2 -dem_steps_per_contact 20"));
  PetscCall(GritSimCreate(PETSC_COMM_WORLD, &sim));
  PetscCall(GritSimSetFromOptions(sim));
  PetscCall(GritSimSetUp(sim));
  for (PetscInt s = 0; s < 2000; s++) {
    PetscInt np, nm, v[3];
    const PetscBool rebuilt = (PetscBool)(sim->dem.ct->nbuilds != built);
    built = sim->dem.ct->nbuilds;
    if (!rebuilt && s % 10) { PetscCall(GritSimStep(sim)); continue; }
    PetscCall(GritContactListBrute(sim->dem.ct, &sim->dem.gr, rebuilt ? sim->dem.skin : 0, &np, &nm));
    v[0] = np; v[1] = nm; v[2] = 1;
    PetscCallMPI(MPIU_Allreduce(MPI_IN_PLACE, v, 3, MPIU_INT, MPI_SUM, PETSC_COMM_WORLD));
    npairs_total += v[0];
    checks++;
    if (v[1]) {
      fails++;
      PetscCall(PetscPrintf(PETSC_COMM_WORLD, "step %" PetscInt_FMT ": %" PetscInt_FMT " of %" PetscInt_FMT " pairs missing or repeated (%s)\n", s, v[1], v[0], rebuilt ? "after rebuild" : "contacts"));
    }
    PetscCall(GritSimStep(sim));
  }
  PetscCall(PetscPrintf(PETSC_COMM_WORLD, "%" PetscInt_FMT " checks, %" PetscInt_FMT " pair checks, %" PetscInt_FMT " rebuilds, %d ranks: %s\n", checks, npairs_total, sim->dem.ct->nbuilds, (int)sim->dem.dom.size, fails ? "FAILED" : "PASSED"));
  PetscCall(GritSimDestroy(&sim));
  PetscCall(PetscFinalize());
  return fails ? 1 : 0;
}
