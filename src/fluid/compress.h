/* GritCompress: compressible Darcy pressure with PETSc TS (model.md section 4, finite K_T).
 *
 * Fluid mass conservation, phi rho_f (dt + ...) with rho_f proportional to p + K_T,
 *
 *     d/dt [phi (p + K_T)] + div[ (p + K_T) phi u - (p + K_T) (kappa/mu) grad p ] = 0,
 *
 * which expands to the form of model.md (phi (dp/dt + u.grad p) = div((p+K) c grad p) - (p+K) div u,
 * using d phi/dt + div(phi u) = div u from the solid continuity). The TS state is the
 * conserved variable s = phi (1 + p/K_T) (fluid mass per unit volume relative to the fluid at
 * rest at ambient pressure), stored as w = s - phi_ref with phi_ref the porosity at
 * initialisation (fixed, so dw/dt = ds/dt; p/K_T is then resolved to round-off relative to p,
 * not to K_T, where the grains have not moved), so every linear time integrator (theta, BDF, ARKIMEX) conserves
 * sum_i A_i s_i exactly up to the nonlinear-solver tolerance. Node-centred finite volumes on the
 * DMDA: control area A_i (halved on edges), face length l; per face the outward flux
 *
 *     l [ (s_a u_a + s_b u_b)/2 . n  -  K c_f (v_b^2 - v_a^2) / (2 h) ],   v = s/phi = 1 + p/K,
 *
 * with c_f the harmonic mean of c = kappa/mu (as in the incompressible operator) and the
 * diffusive term the exact discrete form of (p+K) c grad p = (K/2) c grad v^2 with arithmetic
 * face means of v. No flux through the edges.
 *
 * The grain fields (phi, u, c) are taken from the box-stencil field DMDA of GritFluid (GF_NF dof,
 * GF_RS, GF_UX, GF_UY, GF_KMU) at the ends of each fluid step and interpolated linearly in time
 * in between (so d phi/dt over a fluid step is the secant of the deposited solid fraction).
 *
 * Options (prefix -compress_): every TS/SNES/KSP/PC option (-compress_ts_type bdf2|cn|theta|beuler|arkimex,
 * -compress_ts_theta_theta, -compress_snes_type, -compress_snes_lag_preconditioner, -compress_pc_type ...).
 * Defaults and their measurement: docs/compressible.md.
 */
#pragma once
#include <petscts.h>
#include <petscdmda.h>
#include "../util/util.h"

extern const GritOptionTable GritCompressOptions;

typedef struct _n_GritCompress *GritCompress;

/* daf: the fields DMDA (GF_NF dof, box stencil, width >= 1); K: bulk modulus (Pa); rs_max: phi >= 1 - rs_max */
PetscErrorCode GritCompressCreate(DM daf, PetscReal hx, PetscReal hy, PetscReal K, PetscReal rs_max, GritCompress *C);
/* fields (ghosted local Vec of daf) at time t and the pressure p (global Vec with the node layout of daf, Pa) */
PetscErrorCode GritCompressInitialize(GritCompress C, Vec Floc, PetscReal t, Vec p);
/* advance from the held time to t with the fields interpolated between the held ones and Floc; p out (Pa) */
PetscErrorCode GritCompressStep(GritCompress C, Vec Floc, PetscReal t, Vec p);
/* sum_i A_i s_i (m^2): the fluid mass in units of (rho_f at rest) x (gap) */
PetscErrorCode GritCompressFluidMass(GritCompress C, PetscReal *M);
/* for tests: hold the fields Fold at t_old and Fnew at t_new (the TS time is not changed) */
PetscErrorCode GritCompressSetFields(GritCompress C, Vec Fold, PetscReal t_old, Vec Fnew, PetscReal t_new);
PetscErrorCode GritCompressGetStats(GritCompress C, PetscInt *steps, PetscInt *snes_its, PetscInt *ksp_its);
PetscErrorCode GritCompressGetTS(GritCompress C, TS *ts);
/* the state to checkpoint (borrowed): TS state w, global phi_ref, time of the state, sum A phi_ref */
PetscErrorCode GritCompressGetState(GritCompress C, Vec *w, Vec *ref, PetscReal **t, PetscReal **mass_ref);
/* the rest of the solver's checkpoint state, in the group /fluid: the time stepper's history and
   step count, the preconditioner lag count and the rows of the last preconditioner build */
PetscErrorCode GritCompressSave(GritCompress C, PetscViewer v);
/* after the GetState Vecs and the time are restored: Floc the fields of that time; the next step
   is the uninterrupted run's, bit for bit, when GritCompressCheckpointable() says so */
PetscErrorCode GritCompressLoad(GritCompress C, PetscViewer v, Vec Floc);
PetscErrorCode GritCompressCheckpointable(GritCompress C, PetscBool *exact, char *why, size_t len);
/* let PETSc read the solver options it reads only at a preconditioner set-up (throw-away objects) */
PetscErrorCode GritCompressReadSolverOptions(GritCompress C);

/* grit's BDF2 time stepper (bdf2.c), TS type "bdf2": variable step, L-stable, its history
   (the solutions before the current one, at most 2) readable and restorable */
#define GRIT_TSBDF2 "bdf2"
PetscErrorCode GritTSBDF2Register(void);
PetscErrorCode GritTSBDF2GetHistory(TS, PetscInt *n, Vec x[], PetscReal t[]);
PetscErrorCode GritTSBDF2SetHistory(TS, PetscInt n, Vec const x[], const PetscReal t[]);
PetscErrorCode GritCompressView(GritCompress C, PetscViewer v);
PetscErrorCode GritCompressDestroy(GritCompress *C);
