/* grit: grains falling through a fluid in a Hele-Shaw cell. The help string is grit's options
 * tables, built before PetscInitialize so that -help shows them first (-help grit: only them). */
#include "run/run.h"
#include <string.h>

static char help[1 << 16];

int main(int argc, char **argv)
{
  GritSim   sim;
  int       code;
  PetscBool help_only;
  PetscFunctionBeginUser;
  GritHelpText(help, sizeof help);
  for (int i = 1; i + 1 < argc; i++) /* -help grit: grit's options only (PETSc's -help intro prints the help string and stops) */
    if (!strcmp(argv[i], "-help") && !strcmp(argv[i + 1], "grit")) argv[i + 1] = (char *)"intro";
  PetscCall(PetscInitialize(&argc, &argv, NULL, help));
  PetscCall(GritOptionsWarnShadowed(PETSC_COMM_WORLD, argc, argv));
  PetscCall(GritOptionsCaptureStrictness()); /* grit checks unused options itself: */
  PetscCall(PetscPushErrorHandler(GritQuietErrorHandler, NULL)); /* no "Option left" list after an error */
  PetscCall(PetscOptionsHasHelp(NULL, &help_only));
  PetscCall(GritSimCreate(PETSC_COMM_WORLD, &sim));
  PetscCall(GritSimSetFromOptions(sim));
  if (sim->run.options_doc) { /* docs/options.md, from the tables (scripts/gen_options_doc.py) */
    const GritOptionTable *const *t;
    PetscInt                      n;
    PetscMPIInt                   rank;
    PetscCall(GritOptionTables(&t, &n));
    PetscCallMPI(MPI_Comm_rank(PETSC_COMM_WORLD, &rank));
    if (!rank) PetscCall(GritOptionsMarkdown(t, n, stdout));
  } else if (help_only) PetscCall(GritFluidHelpSolvers(PETSC_COMM_WORLD)); /* PETSc lists the solvers' options too */
  else if (sim->run.check) PetscCall(GritSimCheckScene(sim)); /* validate a scene and stop before the grains */
  else {
    PetscCall(GritSimSetUp(sim));
    PetscCall(GritSimView(sim, PETSC_VIEWER_STDOUT_WORLD));
    PetscCall(GritSimRun(sim));
  }
  code = (int)sim->exit_code; /* 128 + signal after a SIGTERM/SIGINT checkpoint */
  PetscCall(GritSimDestroy(&sim));
  PetscCall(PetscFinalize());
  return code;
}
