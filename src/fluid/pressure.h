/* GritPressure: incompressible Darcy pressure on the node-centred DMDA (model.md section 4,
 * K_T = infinity). Solves
 *
 *     A p = f,   A = -(discrete div c grad),  c = kappa/mu > 0 at the nodes,
 *
 * with no flux through the four edges. A is the conservative 5-point finite-volume
 * operator on the dual (control-volume) cells, harmonic-mean face coefficients;
 * symmetric positive semi-definite with the constants as its null space.
 * f = -(integral of div u over each control volume), a node Vec supplied by the caller.
 * Discretisation, scaling and solver choices: docs/pressure.md.
 *
 * Options (prefix -pressure_): -pressure_reuse_pc N, -pressure_warm_start, -pressure_scale,
 * and every KSP/PC option with the same prefix (-pressure_ksp_type, -pressure_pc_type gamg|mg|hypre, ...).
 */
#pragma once
#include <petscksp.h>
#include <petscdmda.h>
#include "../util/util.h"

extern const GritOptionTable GritPressureOptions;

typedef struct _n_GritPressure *GritPressure;

PetscErrorCode GritPressureCreate(DM da, PetscReal hx, PetscReal hy, GritPressure *P); /* reads -pressure_ options */
PetscErrorCode GritPressureSetCoefficient(GritPressure P, Vec c);                      /* global node Vec of kappa/mu; (re)assembles A */
/* A plus a caller's symmetric 9-point operator with zero row sums (the implicit coupling's grain
 * response), given as GRIT_PRESSURE_NCOUPLING values per node in the vector of GetCouplingVec:
 * the node's own coefficient, then those of its neighbours E, W, N, S, NE, NW, SE, SW (m^2/(Pa s),
 * as c; 0 where there is no neighbour). The matrix then has the 9-point pattern. */
#define GRIT_PRESSURE_NCOUPLING 9
PetscErrorCode GritPressureGetCouplingVec(GritPressure P, Vec *g); /* borrowed */
PetscErrorCode GritPressureSetCoupledCoefficient(GritPressure P, Vec c, Vec g);
PetscErrorCode GritPressureSolve(GritPressure P, Vec f, Vec p);                         /* p: initial guess in (warm start), solution out; zero-mean solution */
PetscErrorCode GritPressureGetStats(GritPressure P, PetscInt *its, PetscReal *rnorm, PetscInt *nsetups);
PetscErrorCode GritPressureView(GritPressure P, PetscViewer v);
PetscErrorCode GritPressureDestroy(GritPressure *P);

/* helpers for tests and the caller: */
PetscErrorCode GritPressureApplyOperator(GritPressure P, Vec p, Vec Ap); /* A p (unscaled, units of f) */
PetscErrorCode GritPressureControlArea(DM da, PetscReal hx, PetscReal hy, PetscInt i, PetscInt j, PetscReal *area);

/* extras */
PetscErrorCode GritPressureSetUp(GritPressure P);            /* build the preconditioner now if it is due (else done in Solve) */
PetscErrorCode GritPressureGetKSP(GritPressure P, KSP *ksp); /* the KSP (prefix pressure_), for tuning and tests */
PetscErrorCode GritPressureGetScale(GritPressure P, PetscReal *cscale); /* the row scale: matrix stored as A / cscale */
PetscErrorCode GritPressureSetReuse(GritPressure P, PetscInt n);       /* as -pressure_reuse_pc n (>= 1) */
/* checkpoint: the coefficient (and coupling, NULL if none) of the last preconditioner build (borrowed) and the updates since */
PetscErrorCode GritPressureGetHistory(GritPressure P, Vec *cbuild, Vec *gbuild, PetscInt *since_build, PetscBool *built);
PetscErrorCode GritPressureSetHistory(GritPressure P, Vec cbuild, Vec gbuild, PetscInt since_build, PetscBool built);
