/* The driver's options (-grit_), the list of every options table - from which -help, the docs
 * (docs/options.md) and grit's prefixes for the unused-option check all come - and -grit_check. */
#include "run.h"
#include <stddef.h>
#include <string.h>

extern const GritOptionTable GritInitOptions, GritGuardOptions, GritStopOptions, GritPressureOptions, GritCompressOptions;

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
                                                &GritInitOptions, &GritOutputOptions, &GritCheckpointOptions, &GritGuardOptions, &GritStopOptions, &GritRunOptionTable};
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

/* Typos. Always: an option under one of grit's own prefixes that no table declares (checked as soon
 * as the tables are read). Unless -options_left no: an option under a solver prefix that the
 * solvers did not read - before computing, once they are created and have read their options
 * (also those PETSc reads only at a preconditioner set-up, on throw-away objects), except those
 * PETSc reads only at the end of a solve, which wait for the first solve (all). With
 * -options_left: every option, once the solvers have run. Options of the solver of a physics
 * the run switched off are only a note. */
PetscErrorCode GritRunCheckDeclared(MPI_Comm comm)
{
  PetscFunctionBeginUser;
  PetscCall(GritOptionsCheckDeclared(comm, Tables, NTABLES, SolverPrefixes, (PetscInt)(sizeof SolverPrefixes / sizeof SolverPrefixes[0])));
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritSimCheckOptions(GritSim sim, PetscBool all, PetscBool lazy_ok)
{
  const char    *quiet[2];
  PetscInt       nquiet = 0;
  PetscBool      on     = GritFluidOn(sim->fl);
  GritStrictness st;
  PetscFunctionBeginUser;
  PetscCall(GritOptionsGetStrictness(&st));
  if (st == GRIT_STRICT_OFF) PetscFunctionReturn(PETSC_SUCCESS);
  {
    GritFluidStats fs;
    PetscCall(GritFluidGetStats(sim->fl, &fs));
    if (!on || fs.compressible) quiet[nquiet++] = "pressure_";
    if (!on || !fs.compressible) quiet[nquiet++] = "compress_";
  }
  PetscCall(GritOptionsCheckUnused(sim->comm, all && st == GRIT_STRICT_ALL ? NULL : SolverPrefixes, all && st == GRIT_STRICT_ALL ? 0 : (PetscInt)(sizeof SolverPrefixes / sizeof SolverPrefixes[0]), quiet, nquiet, on ? "the other pressure model" : "-fluid_model none", lazy_ok));
  PetscFunctionReturn(PETSC_SUCCESS);
}
