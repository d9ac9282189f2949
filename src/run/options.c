/* The driver's options (-grit_), the list of every options table - from which -help, the docs
 * (docs/options.md) and grit's prefixes for the unused-option check all come - and -grit_check. */
#include "run.h"
#include <stddef.h>
#include <string.h>

extern const GritOptionTable GritInitOptions, GritGuardOptions, GritPressureOptions, GritCompressOptions;

#define R(m) offsetof(GritRunOptions, m)
static const GritOption RunOpts[] = {
  {"-monitor", GRIT_OPT_BOOL, R(monitor), 0, 0, NULL, 0, 0, 0, "-", "Print progress: time, steps/s, ETA, kinetic energy, max overlap, grains per rank, pressure solves", NULL, NULL},
  {"-monitor_every", GRIT_OPT_INT, R(monitor_every), 0, 1000, NULL, 1, INFINITY, 0, "steps", "Steps between progress lines", NULL, NULL},
  {"-timing_warmup", GRIT_OPT_INT, R(timing_warmup), 0, 0, NULL, 0, INFINITY, 0, "steps", "Steps of the run excluded from the final timing line", NULL, NULL},
  {"-restart", GRIT_OPT_STRING, R(restart), PETSC_MAX_PATH_LEN, 0, "", 0, 0, 0, "-", "Continue from a checkpoint FILE, or the newest checkpoint in a DIR", NULL, "a complete checkpoint of the same scene and grit version, or a directory of them"},
  {"-check", GRIT_OPT_BOOL, R(check), 0, 0, NULL, 0, 0, 0, "-", "Validate the scene (options, ranges, decomposition, paths) and stop before computing", NULL, NULL},
  {"-options_doc", GRIT_OPT_BOOL, R(options_doc), 0, 0, NULL, 0, 0, GRIT_OPT_HIDDEN, "-", "print docs/options.md", NULL, NULL},
};
#undef R
const GritOptionTable GritRunOptionTable = {"grit_", "Run", RunOpts, GRIT_NOPTS(RunOpts), NULL};

/* every table, in the order of -help and docs/options.md */
static const GritOptionTable *const Tables[] = {&GritCellOptions, &GritGrainOptions, &GritFluidOptions, &GritDemOptions, &GritPlateOptions, &GritGridOptions, &GritPressureOptions, &GritCompressOptions,
                                                &GritInitOptions, &GritOutputOptions, &GritCheckpointOptions, &GritGuardOptions, &GritRunOptionTable};
#define NTABLES ((PetscInt)(sizeof(Tables) / sizeof(Tables[0])))

/* solver prefixes: PETSc reads their KSP/SNES/TS options lazily (some only in a solve) */
static const char *const SolverPrefixes[] = {"pressure_", "compress_"};

PetscErrorCode GritOptionTables(const GritOptionTable *const **t, PetscInt *n)
{
  PetscFunctionBeginUser;
  *t = Tables;
  *n = NTABLES;
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritRunSetFromOptions(GritRunOptions *run, MPI_Comm comm)
{
  PetscFunctionBeginUser;
  PetscCall(GritOptionsRead(comm, &GritRunOptionTable, run));
  PetscFunctionReturn(PETSC_SUCCESS);
}

size_t GritHelpText(char *buf, size_t len)
{
  size_t k = (size_t)snprintf(buf, len,
                              "grit %s: grains falling through a fluid in a Hele-Shaw cell (granular Rayleigh-Taylor instability).\n"
                              "Usage: mpirun -n 2 grit -options_file runs/small.opts [-grit_monitor] [-log_view]\n"
                              "       grit -help grit     these options only;  grit -options_file SCENE -grit_check   validate a scene\n"
                              "grit's options (unit; default; allowed values), then PETSc's (the solvers: -pressure_ksp_*, -pressure_pc_*, -compress_ts_*, -compress_snes_*, ...):\n",
                              GRIT_VERSION_STRING);
  if (k < len) k += GritOptionsHelpText(Tables, NTABLES, buf + k, len - k);
  return k;
}

/* With -options_left: an option nobody read is a typo. Before computing: grit's own prefixes
 * (not the solvers': PETSc reads some of theirs only in a solve); all = every option, once the
 * solvers have run. Solver options of a physics the run switched off are only a note. */
PetscErrorCode GritSimCheckOptions(GritSim sim, PetscBool all)
{
  const char *ours[NTABLES], *quiet[2];
  PetscInt    nours = 0, nquiet = 0;
  PetscBool   on = GritFluidOn(sim->fl);
  PetscFunctionBeginUser;
  for (PetscInt k = 0; k < NTABLES; k++) {
    PetscBool solver = PETSC_FALSE;
    for (size_t s = 0; s < sizeof SolverPrefixes / sizeof SolverPrefixes[0]; s++) solver = (PetscBool)(solver || !strcmp(Tables[k]->prefix, SolverPrefixes[s]));
    if (!solver) ours[nours++] = Tables[k]->prefix;
  }
  {
    GritFluidStats st;
    PetscCall(GritFluidGetStats(sim->fl, &st));
    if (!on || st.compressible) quiet[nquiet++] = "pressure_";
    if (!on || !st.compressible) quiet[nquiet++] = "compress_";
  }
  PetscCall(GritOptionsCheckUnused(sim->comm, all ? NULL : ours, all ? 0 : nours, quiet, nquiet, on ? "the other pressure model" : "-fluid_model none"));
  PetscFunctionReturn(PETSC_SUCCESS);
}
