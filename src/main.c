static const char help[] = "grit: grains falling through a fluid in a Hele-Shaw cell (granular Rayleigh-Taylor instability).\n"
                           "Usage: mpirun -n 2 ./grit -options_file runs/small.opts [-grit_monitor] [-log_view]\n"
                           "Every option, with its unit, is listed by -help.\n\n";

#include "grit.h"

/* With -options_left, an option nobody used after set-up is a typo: fail before computing. */
static PetscErrorCode CheckUnusedOptions(MPI_Comm comm)
{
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
    if (!later) {
      PetscCall(PetscPrintf(comm, "grit: error: unknown or unused option -%s%s%s (check its spelling; -help lists every option)\n", names[i], values[i] ? " " : "", values[i] ? values[i] : ""));
      PetscCall(PetscOptionsLeftRestore(NULL, &n, &names, &values));
      SETERRQ(comm, PETSC_ERR_ARG_WRONG, "Unknown option -%s", names[i]);
    }
  }
  PetscCall(PetscOptionsLeftRestore(NULL, &n, &names, &values));
  PetscFunctionReturn(PETSC_SUCCESS);
}

int main(int argc, char **argv)
{
  GritSim   sim;
  PetscBool help_only;
  PetscFunctionBeginUser;
  PetscCall(PetscInitialize(&argc, &argv, NULL, help));
  PetscCall(PetscOptionsHasHelp(NULL, &help_only));
  PetscCall(GritSimCreate(PETSC_COMM_WORLD, &sim));
  PetscCall(GritSimSetFromOptions(sim));
  if (help_only) {
    PetscCall(GritSimDestroy(&sim));
    PetscCall(PetscFinalize());
    return 0;
  }
  PetscCall(CheckUnusedOptions(PETSC_COMM_WORLD));
  PetscCall(GritSimSetUp(sim));
  PetscCall(GritSimView(sim, PETSC_VIEWER_STDOUT_WORLD));
  PetscCall(GritSimRun(sim));
  PetscCall(GritSimDestroy(&sim));
  PetscCall(PetscFinalize());
  return 0;
}
