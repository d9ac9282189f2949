static const char help[] = "grit: grains falling through a fluid in a Hele-Shaw cell (granular Rayleigh-Taylor instability).\n"
                           "Usage: mpirun -n 2 ./grit -options_file runs/small.opts [-grit_monitor] [-log_view]\n"
                           "Every option, with its unit, is listed by -help; -grit_check validates a scene and stops.\n\n";

#include "grit.h"

int main(int argc, char **argv)
{
  GritSim   sim;
  int       code;
  PetscBool help_only, check_only = PETSC_FALSE;
  PetscFunctionBeginUser;
  PetscCall(PetscInitialize(&argc, &argv, NULL, help));
  PetscCall(PetscOptionsHasHelp(NULL, &help_only));
  PetscCall(GritSimCreate(PETSC_COMM_WORLD, &sim));
  PetscCall(GritSimSetFromOptions(sim));
  if (help_only) { /* list the grid (-da_, -grid_) and solver (-pressure_, with -fluid_model darcy) options too, then stop */
    PetscCall(GritSimSetUpModules(sim));
    PetscCall(GritSimDestroy(&sim));
    PetscCall(PetscFinalize());
    return 0;
  }
  PetscCall(PetscOptionsGetBool(NULL, NULL, "-grit_check", &check_only, NULL));
  if (check_only) { /* validate a scene (options, ranges, decomposition) and stop before the grains */
    PetscCall(GritSimSetUpModules(sim));
    PetscCall(GritSimView(sim, PETSC_VIEWER_STDOUT_WORLD));
    PetscCall(PetscPrintf(PETSC_COMM_WORLD, "grit: -grit_check: the scene is valid\n"));
    PetscCall(GritSimDestroy(&sim));
    PetscCall(PetscFinalize());
    return 0;
  }
  PetscCall(GritSimSetUp(sim));
  PetscCall(GritSimView(sim, PETSC_VIEWER_STDOUT_WORLD));
  PetscCall(GritSimRun(sim));
  code = (int)sim->ck.exit_code; /* 128 + signal after a SIGTERM/SIGINT checkpoint */
  PetscCall(GritSimDestroy(&sim));
  PetscCall(PetscFinalize());
  return code;
}
