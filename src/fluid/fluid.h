/* fluid: the Darcy coupling (thesis ch. 4, model.md sections 3-4).
 *
 *   grid.h      the node fields, control areas, bilinear weights (one copy of each rule)
 *   deposit.c   grid fields from the grains (thesis eq. 4.11), Carman-Kozeny, the pressure rhs
 *   schedule.c  when the pressure is solved (every -fluid_solve_every steps, capped by the drag time)
 *   pressure.c  the incompressible pressure: Poisson, KSP (-pressure_)
 *   compress.c  the compressible pressure: PETSc TS (-compress_)
 *   forces.c    the fluid forces on the grains and the added mass
 *   fluid.c     the module (-fluid_): options, set-up, the coupled step, output fields, checkpoint state
 *
 * Above dem: it reads the grains and adds to their forces; the engine knows nothing of it. */
#pragma once
#include "../dem/dem.h"

typedef struct _n_GritFluid *GritFluid;

extern const GritOptionTable GritFluidOptions;

typedef struct {
  PetscInt  interval;  /* grain steps between the last two solves */
  PetscReal tau_min;   /* smallest drag relaxation time of the last fields (s) */
  PetscInt  nsolves;   /* pressure solves (compressible: fluid steps) so far */
  PetscInt  nimplicit; /* of which with the implicit coupling */
  PetscInt  kspits;    /* Krylov iterations so far */
  PetscBool compressible;
  PetscReal mass_drift; /* compressible: relative change of the fluid mass since the first solve */
} GritFluidStats;

PetscErrorCode GritFluidCreate(MPI_Comm, GritFluid *);
PetscErrorCode GritFluidSetFromOptions(GritFluid);            /* before the grain engine's options: it needs rho_f */
PetscBool      GritFluidOn(GritFluid);                         /* -fluid_model darcy */
PetscReal      GritFluidDensity(GritFluid);                    /* rho_f (kg/m^3), for buoyancy even without a fluid model */
PetscErrorCode GritFluidSetUp(GritFluid, GritDem *);           /* grid, fields, pressure solver */
PetscErrorCode GritFluidStep(GritFluid, GritDem *);            /* at the time of the forces: deposit and solve when due, then the fluid forces on the grains */
PetscErrorCode GritFluidGetStats(GritFluid, GritFluidStats *);
PetscErrorCode GritFluidCheckFinite(GritFluid, PetscBool *finite); /* collective: every state Vec finite (after a new solve only) */
PetscErrorCode GritFluidDescribeNonFinite(GritFluid, char *, size_t);
PetscErrorCode GritFluidWriteFields(GritFluid, PetscViewer);   /* /fields of a snapshot (the GritFluidFields table) */
PetscErrorCode GritFluidGridSize(GritFluid, PetscInt *Mx, PetscInt *My, PetscReal *hx, PetscReal *hy);
PetscErrorCode GritFluidTestInjectNaN(GritFluid);               /* the guards' fault injection */
PetscErrorCode GritFluidStateModule(GritFluid, GritStateModule *);
PetscErrorCode GritFluidCheckpointable(GritFluid, PetscBool *exact, char *why, size_t len); /* can a checkpoint restore it exactly; why not */
PetscErrorCode GritFluidSolverPrefixes(GritFluid, const char *const **prefixes, PetscInt *n); /* the PETSc solver prefixes in use */
PetscErrorCode GritFluidView(GritFluid, PetscViewer);
PetscErrorCode GritFluidHelpSolvers(MPI_Comm); /* -help: PETSc lists the options of both pressure solvers */
PetscErrorCode GritFluidMemoryEstimate(GritFluid, PetscInt Mx, PetscInt My, PetscMPIInt size, PetscLogDouble *bytes, char *text, size_t len); /* one rank's bytes, before the grid is made */
PetscErrorCode GritFluidReadSolverOptions(GritFluid); /* before compute: PETSc reads the solver options it reads at a set-up (throw-away solvers) */
PetscErrorCode GritFluidDestroy(GritFluid *);
