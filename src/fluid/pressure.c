/* Incompressible Darcy pressure: A p = f on the node-centred DMDA (see pressure.h and
 * docs/pressure.md).
 *
 * Node (i,j) owns the control volume [x_i - hx/2, x_i + hx/2] x [y_j - hy/2, y_j + hy/2]
 * clipped to the cell. The flux through the face between nodes a and b (a distance h
 * apart, face length L) is T (p_b - p_a) with T = c_f L / h and c_f the harmonic mean
 * of c_a and c_b; faces on the cell edges carry no flux. Row a of A holds
 *     A_aa = sum_b T_ab,  A_ab = -T_ab,
 * so A is symmetric (T_ab is computed by the same expression on both sides, bitwise)
 * and its rows sum to zero (constants are the null space).
 *
 * The matrix is stored divided by cscale (the mean of c, option -pressure_scale), so that
 * its entries are O(hy/hx) whatever the physical size of kappa/mu; the rhs is divided by
 * the same number, so p is unchanged and the KSP residual is in units of f / c = Pa.
 */
#include "pressure.h"
#include <petsc/private/petscimpl.h> /* PetscObjectStateGet */
#include "grid.h"
#include <stddef.h>

struct _n_GritPressure {
  MPI_Comm     comm;
  DM           da; /* internal STAR DMDA with the caller's layout (vectors are interchangeable) */
  DM           da9, dag; /* created on the first coupled operator: BOX DMDA (9-point matrix), 9-dof DMDA (the coupling rows) */
  Mat          A5, A9;   /* the 5-point operator and the coupled 9-point one; A is the one in use */
  Vec          g, gbuild; /* the coupling rows of the caller, and those of the last preconditioner build (NULL: none) */
  PetscBool    coupled_build; /* the last preconditioner build was of the coupled operator */
  PetscInt     Mx, My;
  PetscReal    hx, hy;
  Mat          A; /* A / cscale */
  MatNullSpace nsp;
  KSP          ksp;
  Vec          b, r, e; /* work: scaled rhs, residual, correction */
  PetscReal    cscale;
  PetscBool    scale, warm;
  PetscInt     reuse_n;     /* rebuild the PC every reuse_n coefficient updates */
  PetscInt     since_build; /* coefficient updates since the last PC build */
  PetscInt     ncoef, nsetups, nsolves, its;
  PetscBool    have_coef, built, needsetup;
  PetscReal    rnorm; /* ||f - A p||_2 of the last solve, units of f (computed on demand) */
  PetscBool    rnorm_ok;      /* rnorm is up to date */
  Vec          plast;         /* the solution of the last solve (a reference), for rnorm */
  PetscObjectState plast_state;
  PetscReal    bnorm;         /* ||b|| of the current solve (scaled rhs): the convergence reference */
  PetscReal    r0sum;         /* sum over the solves of ||b - A p_warm|| / ||b|| (warm-start quality) */
  Vec          cbuild;    /* the coefficient of the last preconditioner build: what a restart rebuilds it from */
  PetscInt     mg_levels; /* > 0 when the PC is geometric MG */
  PetscInt     mg_max_coarse;
  PetscInt     halvings; /* times (n-1) halves on this decomposition */
  PetscBool    direct;   /* assemble by writing into the AIJ value arrays through slot5/slot9 */
  PetscInt    *slot5, *slot9; /* per owned node and stencil slot, where A5's/A9's entry sits (SlotMapCreate) */
};

static PetscLogEvent GP_Assemble, GP_SetUp, GP_Solve;

#define O(m) offsetof(struct _n_GritPressure, m)
static const GritOption PressureOpts[] = {
  {"-reuse_pc", GRIT_OPT_INT, O(reuse_n), 0, 1, NULL, 1, INFINITY, 0, "-", "Rebuild the preconditioner only every N coefficient updates, reuse it in between", NULL, NULL},
  {"-warm_start", GRIT_OPT_BOOL, O(warm), 0, 1, NULL, 0, 0, 0, "-", "Use the previous pressure as the initial guess", NULL, NULL},
  {"-scale", GRIT_OPT_BOOL, O(scale), 0, 1, NULL, 0, 0, 0, "-", "Store A and f divided by the mean of c = kappa/mu, so matrix entries are O(hy/hx)", NULL, NULL},
  {"-direct_assembly", GRIT_OPT_BOOL, O(direct), 0, 1, NULL, 0, 0, 0, "-", "Write the operator's entries straight into its AIJ arrays through a map built once (false: MatSetValuesStencil per row; the same matrix bit for bit)", NULL, NULL},
  {"-mg_max_coarse", GRIT_OPT_INT, O(mg_max_coarse), 0, 2500, NULL, 4, INFINITY, 0, "nodes", "Geometric MG with automatic levels: largest coarse grid accepted", NULL, NULL},
};
#undef O
const GritOptionTable GritPressureOptions = {"pressure_", "Incompressible pressure solver", PressureOpts, GRIT_NOPTS(PressureOpts), "And every KSP/PC option under -pressure_ (-pressure_ksp_rtol, -pressure_pc_type mg|gamg|hypre, -pressure_ksp_converged_reason, ...): docs/pressure.md."};

static PetscErrorCode GritPressureRegisterEvents(void)
{
  static PetscBool done = PETSC_FALSE;
  PetscFunctionBeginUser;
  if (done) PetscFunctionReturn(PETSC_SUCCESS);
  PetscCall(PetscLogEventRegister("GritPresAssemble", KSP_CLASSID, &GP_Assemble));
  PetscCall(PetscLogEventRegister("GritPresSetUp", KSP_CLASSID, &GP_SetUp));
  PetscCall(PetscLogEventRegister("GritPresSolve", KSP_CLASSID, &GP_Solve));
  done = PETSC_TRUE;
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritPressureControlArea(DM da, PetscReal hx, PetscReal hy, PetscInt i, PetscInt j, PetscReal *area)
{
  PetscInt Mx, My;
  PetscFunctionBeginUser;
  PetscCall(DMDAGetInfo(da, NULL, &Mx, &My, NULL, NULL, NULL, NULL, NULL, NULL, NULL, NULL, NULL, NULL));
  PetscCheck(i >= 0 && i < Mx && j >= 0 && j < My, PetscObjectComm((PetscObject)da), PETSC_ERR_ARG_OUTOFRANGE, "Node (%" PetscInt_FMT ",%" PetscInt_FMT ") is outside the grid: allowed 0 <= i < %" PetscInt_FMT ", 0 <= j < %" PetscInt_FMT, i, j, Mx, My);
  *area = GritControlArea(hx, hy, i, j, Mx, My);
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* How many times (n-1) halves exactly for both directions, keeping >= 3 nodes and at
 * least 2 nodes per rank in each direction on the coarsest grid. */
static PetscInt MGHalvings(PetscInt Mx, PetscInt My, PetscInt px, PetscInt py)
{
  PetscInt m = 0, nx = Mx - 1, ny = My - 1;
  while (nx % 2 == 0 && ny % 2 == 0 && nx / 2 >= 2 && ny / 2 >= 2 && nx / 2 + 1 >= 2 * px && ny / 2 + 1 >= 2 * py) {
    nx /= 2;
    ny /= 2;
    m++;
  }
  return m;
}

/* nearest node count k 2^m + 1 (k >= 2) */
static PetscInt MGSuggest(PetscInt n, PetscInt m)
{
  const PetscInt q = (PetscInt)1 << m;
  PetscInt       k = (PetscInt)PetscFloorReal((PetscReal)(n - 1) / q + 0.5);
  return PetscMax(k, 2) * q + 1;
}

/* Number of halvings so that the coarse grid has ~8-16 intervals along the shorter side. */
static PetscInt MGGoodHalvings(PetscInt Mx, PetscInt My)
{
  PetscInt n = PetscMin(Mx, My) - 1, m = 0;
  while (n / 2 >= 8) {
    n /= 2;
    m++;
  }
  return PetscMax(m, 1);
}

/* Convergence test of every solve: ||b - A p|| <= max(rtol ||b||, atol) with b the full
 * (scaled) rhs, whatever the initial guess. Solve() hands the KSP the correction problem
 * A e = r0 with a zero guess, so PETSc's default test would measure against ||r0||, the
 * warm-start residual: that would demand the same reduction however good the warm start
 * is. Divergence: residual above dtol ||b||, or NaN; the iteration limit is PETSc's. */
static PetscErrorCode GritPressureConverged(KSP ksp, PetscInt it, PetscReal rnorm, KSPConvergedReason *reason, void *ctx)
{
  GritPressure P = (GritPressure)ctx;
  PetscReal    rtol, atol, dtol;
  PetscInt     maxits;
  PetscFunctionBeginUser;
  PetscCall(KSPGetTolerances(ksp, &rtol, &atol, &dtol, &maxits));
  *reason = KSP_CONVERGED_ITERATING;
  if (PetscIsInfOrNanReal(rnorm)) *reason = KSP_DIVERGED_NANORINF;
  else if (rnorm <= PetscMax(rtol * P->bnorm, atol)) *reason = rnorm <= atol ? KSP_CONVERGED_ATOL : KSP_CONVERGED_RTOL;
  else if (rnorm >= dtol * P->bnorm) *reason = KSP_DIVERGED_DTOL;
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* Default level smoothers of mg and gamg: one Richardson step of PCSOR (local symmetric
 * Gauss-Seidel, omega 1) before and after the coarse correction, instead of PETSc's two
 * Chebyshev steps (mg: with SOR, gamg: with Jacobi) and their eigenvalue estimates. In the
 * coupled run (docs/pressure.md, "Warm solves in the coupled run") this cuts a warm solve from 63 (mg) and
 * 58 (gamg) to about 26 and 39 MatMult work units. The cycle is symmetric, as CG needs. Set as
 * option defaults under the KSP's prefix, so that they reach GAMG's levels too (created only
 * at its set-up); a user who gives any -pressure_mg_levels_ksp_type/_pc_type gets PETSc's
 * smoothers plus his own options instead. */
static PetscErrorCode GritPressureDefaultSmoothers(GritPressure P)
{
  const char *prefix, *keys[3] = {"mg_levels_ksp_type", "mg_levels_pc_type", "mg_levels_ksp_max_it"}, *vals[3] = {"richardson", "sor", "1"};
  PetscBool   user = PETSC_FALSE;
  char        name[256];
  PetscFunctionBeginUser;
  PetscCall(KSPGetOptionsPrefix(P->ksp, &prefix));
  for (int k = 0; k < 2 && !user; k++) {
    PetscCall(PetscSNPrintf(name, sizeof(name), "-%s%s", prefix ? prefix : "", keys[k]));
    PetscCall(PetscOptionsHasName(NULL, NULL, name, &user));
  }
  if (user) PetscFunctionReturn(PETSC_SUCCESS);
  for (int k = 0; k < 3; k++) {
    PetscBool set;
    PetscCall(PetscSNPrintf(name, sizeof(name), "-%s%s", prefix ? prefix : "", keys[k]));
    PetscCall(PetscOptionsHasName(NULL, NULL, name, &set));
    if (!set) PetscCall(GritOptionsSetDefault(name, vals[k]));
  }
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* Geometric MG on the DMDA: check the grid coarsens, default to Galerkin coarse operators,
 * make the LU of the singular coarse operator safe. */
static PetscErrorCode GritPressureConfigureMG(GritPressure P, PC pc)
{
  const char *prefix;
  PetscBool   user_levels, user_galerkin;
  PetscInt    L, q, px, py;
  PetscFunctionBeginUser;
  PetscCall(KSPGetOptionsPrefix(P->ksp, &prefix));
  PetscCall(PetscOptionsHasName(NULL, prefix, "-pc_mg_levels", &user_levels));
  PetscCall(PetscOptionsHasName(NULL, prefix, "-pc_mg_galerkin", &user_galerkin));
  PetscCall(PCMGGetLevels(pc, &L));
  PetscCall(DMDAGetInfo(P->da, NULL, NULL, NULL, NULL, &px, &py, NULL, NULL, NULL, NULL, NULL, NULL, NULL));
  PetscCheck(L >= 1 && L <= 20, P->comm, PETSC_ERR_ARG_OUTOFRANGE, "Option -%spc_mg_levels = %" PetscInt_FMT " is out of range: allowed 1..20", prefix, L);
  q = (PetscInt)1 << (L - 1);
  if ((P->Mx - 1) % q || (P->My - 1) % q) {
    const PetscInt m = L - 1;
    SETERRQ(P->comm, PETSC_ERR_ARG_INCOMP,
            "Geometric MG (-%spc_type mg) with %" PetscInt_FMT " levels needs (Mx-1) and (My-1) divisible by 2^%" PetscInt_FMT " = %" PetscInt_FMT ", but the grid has %" PetscInt_FMT " x %" PetscInt_FMT " nodes. "
            "Choose e.g. -da_grid_x %" PetscInt_FMT " -da_grid_y %" PetscInt_FMT " (or -%spc_mg_levels %" PetscInt_FMT ", or -%spc_type gamg)",
            prefix, L, m, q, P->Mx, P->My, MGSuggest(P->Mx, m), MGSuggest(P->My, m), prefix, MGHalvings(P->Mx, P->My, px, py) + 1, prefix);
  }
  if (!user_levels) {
    const PetscInt cx = (P->Mx - 1) / q + 1, cy = (P->My - 1) / q + 1, m = MGGoodHalvings(P->Mx, P->My);
    PetscCheck(cx * cy <= P->mg_max_coarse, P->comm, PETSC_ERR_ARG_INCOMP,
               "Geometric MG (-%spc_type mg) on %" PetscInt_FMT " x %" PetscInt_FMT " nodes: (n-1) halves only %" PetscInt_FMT " times, leaving a %" PetscInt_FMT " x %" PetscInt_FMT " coarse grid (more than -%smg_max_coarse %" PetscInt_FMT " nodes). "
               "Choose a grid whose (n-1) halves, e.g. -da_grid_x %" PetscInt_FMT " -da_grid_y %" PetscInt_FMT ", or set -%spc_mg_levels explicitly, or use -%spc_type gamg",
               prefix, P->Mx, P->My, L - 1, cx, cy, prefix, P->mg_max_coarse, MGSuggest(P->Mx, m), MGSuggest(P->My, m), prefix, prefix);
  }
  { /* The coarse operator is singular (constants); its LU ends on a round-off pivot, which
       PETSc's default shift (INBLOCKS, zero pivot below 2.2e-14 of the row sum) does not
       always catch: a pivot of ~1e-13 then puts a huge constant into every coarse
       correction, and CG lost definiteness at relative residuals ~1e-12 (the plug test on
       2 ranks, rtol 1e-12). Treat pivots below 1e-8 of the row sum as zero and replace that
       pivot alone by 1 (INBLOCKS): LU then factors A_c + e_n e_n^T, SPD, whose inverse is the
       pseudo-inverse up to a constant, which the null-space projection removes (the matrix
       is O(1) after -pressure_scale; any positive value would do). Measured on the small
       glycerol scene, rtol 1e-10 every step: 7.0 CG its per solve against 9.5 with PETSc's
       defaults; shift type NONZERO shifts the whole diagonal instead: 18.5 its.
       Options under the coarse PC's prefix: redundant LU on several ranks, LU on one. */
    PetscMPIInt size;
    char        key[256];
    const char *ck[3] = {"pc_factor_shift_type", "pc_factor_zeropivot", "pc_factor_shift_amount"}, *cv[3] = {"inblocks", "1e-8", "1"};
    PetscCallMPI(MPI_Comm_size(P->comm, &size));
    for (int k = 0; k < 3; k++) {
      PetscBool set;
      PetscCall(PetscSNPrintf(key, sizeof(key), "-%smg_coarse_%s%s", prefix ? prefix : "", size > 1 ? "redundant_" : "", ck[k]));
      PetscCall(PetscOptionsHasName(NULL, NULL, key, &set));
      if (!set) PetscCall(GritOptionsSetDefault(key, cv[k]));
    }
  }
  if (!user_galerkin) PetscCall(PCMGSetGalerkin(pc, PC_MG_GALERKIN_BOTH));
  else {
    PCMGGalerkinType g;
    PetscCall(PCMGGetGalerkin(pc, &g));
    PetscCheck(g == PC_MG_GALERKIN_BOTH || g == PC_MG_GALERKIN_PMAT, P->comm, PETSC_ERR_ARG_INCOMP, "Option -%spc_mg_galerkin %s is not supported: the coarse operators must be Galerkin (allowed: both, pmat)", prefix, PCMGGalerkinTypes[g]);
  }
  P->mg_levels = L;
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* The KSP with grit's defaults, then the user's -pressure_ options. Made anew at every
 * preconditioner build, so that a build depends only on the coefficient it is built from (GAMG
 * draws its eigenvalue-estimate vectors from a generator whose state advances with every
 * set-up): a restart that rebuilds from the same coefficient has the same preconditioner. The
 * tolerances of the previous KSP are kept. */
static PetscErrorCode CreateKSP(GritPressure P)
{
  PC        pc;
  PetscBool ismg, isgamg, keep = (PetscBool)(P->ksp != NULL);
  PetscReal rtol = 1e-8, atol = PETSC_DEFAULT, dtol = PETSC_DEFAULT;
  PetscInt  maxits = PETSC_DEFAULT;
  PetscFunctionBeginUser;
  if (keep) {
    PetscCall(KSPGetTolerances(P->ksp, &rtol, &atol, &dtol, &maxits));
    PetscCall(KSPDestroy(&P->ksp));
  }
  PetscCall(KSPCreate(P->comm, &P->ksp));
  PetscCall(KSPSetOptionsPrefix(P->ksp, "pressure_"));
  PetscCall(KSPSetType(P->ksp, KSPCG));
  PetscCall(KSPGetPC(P->ksp, &pc));
  { /* default preconditioner: geometric MG when (n-1) halves down to a coarse grid of at most
       -pressure_mg_max_coarse nodes (grit's default grids do), else GAMG */
    const PetscInt m = P->halvings, q = (PetscInt)1 << m;
    PetscBool      mg_ok = (PetscBool)(m >= 1 && ((P->Mx - 1) / q + 1) * ((P->My - 1) / q + 1) <= P->mg_max_coarse);
    PetscCall(PCSetType(pc, mg_ok ? PCMG : PCGAMG));
  }
  PetscCall(KSPSetTolerances(P->ksp, rtol, atol, dtol, maxits));
  /* the same residual norm ||f - A p|| for every preconditioner, so iteration counts compare */
  PetscCall(KSPSetNormType(P->ksp, KSP_NORM_UNPRECONDITIONED));
  PetscCall(KSPSetInitialGuessNonzero(P->ksp, P->warm));
  PetscCall(KSPSetOperators(P->ksp, P->A, P->A));
  PetscCall(KSPSetDM(P->ksp, P->da));
  PetscCall(KSPSetDMActive(P->ksp, PETSC_FALSE)); /* our matrix and rhs; the DM only gives MG its hierarchy */
  PetscCall(KSPSetConvergenceTest(P->ksp, GritPressureConverged, P, NULL));
  PetscCall(KSPSetFromOptions(P->ksp));
  PetscCall(PetscObjectTypeCompare((PetscObject)pc, PCMG, &ismg));
  PetscCall(PetscObjectTypeCompare((PetscObject)pc, PCGAMG, &isgamg));
  if (ismg || isgamg) PetscCall(GritPressureDefaultSmoothers(P));
  if (ismg) PetscCall(GritPressureConfigureMG(P, pc));
  PetscFunctionReturn(PETSC_SUCCESS);
}

static PetscErrorCode CreateOperator(GritPressure P, DM da, Mat *A)
{
  PetscFunctionBeginUser;
  PetscCall(DMCreateMatrix(da, A));
  PetscCall(PetscObjectSetName((PetscObject)*A, "GritPressureOperator"));
  PetscCall(MatSetOption(*A, MAT_SYMMETRIC, PETSC_TRUE));
  PetscCall(MatSetOption(*A, MAT_SYMMETRY_ETERNAL, PETSC_TRUE));
  PetscCall(MatSetNullSpace(*A, P->nsp));
  PetscCall(MatSetTransposeNullSpace(*A, P->nsp));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* the coupled operator's DMDAs, matrix and vectors, on first use */
static PetscErrorCode CouplingSetUp(GritPressure P)
{
  const PetscInt *lx, *ly;
  PetscInt        px, py;
  PetscFunctionBeginUser;
  if (P->da9) PetscFunctionReturn(PETSC_SUCCESS);
  PetscCall(DMDAGetInfo(P->da, NULL, NULL, NULL, NULL, &px, &py, NULL, NULL, NULL, NULL, NULL, NULL, NULL));
  PetscCall(DMDAGetOwnershipRanges(P->da, &lx, &ly, NULL));
  PetscCall(DMDACreate2d(P->comm, DM_BOUNDARY_NONE, DM_BOUNDARY_NONE, DMDA_STENCIL_BOX, P->Mx, P->My, px, py, 1, 1, lx, ly, &P->da9));
  PetscCall(DMSetUp(P->da9));
  PetscCall(DMDACreate2d(P->comm, DM_BOUNDARY_NONE, DM_BOUNDARY_NONE, DMDA_STENCIL_STAR, P->Mx, P->My, px, py, GRIT_PRESSURE_NCOUPLING, 0, lx, ly, &P->dag));
  PetscCall(DMSetUp(P->dag));
  PetscCall(CreateOperator(P, P->da9, &P->A9));
  PetscCall(DMCreateGlobalVector(P->dag, &P->g));
  PetscCall(VecDuplicate(P->g, &P->gbuild));
  PetscCall(VecSet(P->gbuild, 0.0));
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritPressureGetCouplingVec(GritPressure P, Vec *g)
{
  PetscFunctionBeginUser;
  PetscCall(CouplingSetUp(P));
  *g = P->g;
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritPressureCreate(DM da, PetscReal hx, PetscReal hy, GritPressure *Pout)
{
  GritPressure     P;
  MPI_Comm         comm;
  PetscBool        isda;
  PetscInt         dim, Mx, My, px, py, dof, sw, m;
  DMBoundaryType   bx, by;
  DMDAStencilType  st;
  const PetscInt  *lx, *ly;
  PetscFunctionBeginUser;
  PetscCheck(da && Pout, PETSC_COMM_SELF, PETSC_ERR_ARG_NULL, "GritPressureCreate: null DM or output pointer");
  PetscCall(GritPressureRegisterEvents());
  PetscCall(PetscObjectGetComm((PetscObject)da, &comm));
  PetscCall(PetscObjectTypeCompare((PetscObject)da, DMDA, &isda));
  PetscCheck(isda, comm, PETSC_ERR_ARG_WRONG, "GritPressureCreate needs a DMDA");
  PetscCall(DMDAGetInfo(da, &dim, &Mx, &My, NULL, &px, &py, NULL, &dof, &sw, &bx, &by, NULL, &st));
  PetscCheck(dim == 2 && dof == 1 && sw >= 1, comm, PETSC_ERR_ARG_WRONG, "GritPressureCreate needs a 2-D DMDA with dof 1 and stencil width >= 1 (got dim %" PetscInt_FMT ", dof %" PetscInt_FMT ", width %" PetscInt_FMT ")", dim, dof, sw);
  PetscCheck(bx == DM_BOUNDARY_NONE && by == DM_BOUNDARY_NONE, comm, PETSC_ERR_ARG_WRONG, "GritPressureCreate needs DM_BOUNDARY_NONE in x and y (closed cell)");
  PetscCheck(Mx >= 2 && My >= 2, comm, PETSC_ERR_ARG_OUTOFRANGE, "Grid %" PetscInt_FMT " x %" PetscInt_FMT " is too small: allowed -da_grid_x/-da_grid_y >= 2", Mx, My);
  PetscCheck(hx > 0 && hy > 0, comm, PETSC_ERR_ARG_OUTOFRANGE, "Node spacing hx = %g m, hy = %g m: allowed > 0", (double)hx, (double)hy);

  PetscCall(PetscNew(&P));
  P->comm          = comm;
  P->Mx            = Mx;
  P->My            = My;
  P->hx            = hx;
  P->hy            = hy;
  P->cscale        = 1.0;

  PetscCall(GritOptionsRead(comm, &GritPressureOptions, P));

  /* Internal DMDA: same sizes and ownership as the caller's, STAR stencil (the 5-point
   * pattern exactly, whatever the caller's stencil), unaffected by -da_ options. */
  PetscCall(DMDAGetOwnershipRanges(da, &lx, &ly, NULL));
  PetscCall(DMDACreate2d(comm, DM_BOUNDARY_NONE, DM_BOUNDARY_NONE, DMDA_STENCIL_STAR, Mx, My, px, py, 1, 1, lx, ly, &P->da));
  PetscCall(DMSetUp(P->da));
  /* Geometric MG reads its default number of levels from the DM's refinement level */
  m = MGHalvings(Mx, My, px, py);
  P->halvings = m;
  PetscCall(DMSetRefineLevel(P->da, m));

  PetscCall(MatNullSpaceCreate(comm, PETSC_TRUE, 0, NULL, &P->nsp));
  PetscCall(CreateOperator(P, P->da, &P->A5));
  P->A = P->A5;
  PetscCall(DMCreateGlobalVector(P->da, &P->b));
  PetscCall(VecDuplicate(P->b, &P->r));
  PetscCall(VecDuplicate(P->b, &P->e));
  PetscCall(VecDuplicate(P->b, &P->cbuild));
  PetscCall(VecSet(P->cbuild, 0.0));

  PetscCall(CreateKSP(P));
  *Pout = P;
  PetscFunctionReturn(PETSC_SUCCESS);
}

#define NOSLOT PETSC_MIN_INT

/* Where each entry of A sits in its AIJ value arrays: for the owned node (i,j) (local row
 * r = (j - ys) xm + (i - xs)) and its stencil slot s = 3 (dj + 1) + (di + 1), slot[9 r + s] is
 * o >= 0 for the diagonal block's a[o], -(1 + o) for the off-diagonal block's, or NOSLOT where
 * A's pattern (DMCreateMatrix: the DMDA stencil inside the cell) has no entry. Built from A's
 * assembled row structure, so a direct write lands exactly where MatSetValuesStencil would.
 * NULL (the caller assembles with MatSetValuesStencil) for a matrix type other than AIJ. */
static PetscErrorCode SlotMapCreate(DM da, Mat A, PetscInt **slot)
{
  Mat                    Ad = A, Ao = NULL;
  const PetscInt        *garray = NULL, *ia, *ja, *ib = NULL, *jb = NULL;
  PetscInt               n, no, rstart, rend, cstart, cend, xs, ys, xm, ym, gxs, gys, gxm, gym, Mx, My, *sl;
  PetscBool              mpi, seq, done;
  ISLocalToGlobalMapping ltog;
  PetscFunctionBeginUser;
  *slot = NULL;
  PetscCall(PetscObjectTypeCompare((PetscObject)A, MATMPIAIJ, &mpi));
  PetscCall(PetscObjectTypeCompare((PetscObject)A, MATSEQAIJ, &seq));
  if (!mpi && !seq) PetscFunctionReturn(PETSC_SUCCESS);
  if (mpi) PetscCall(MatMPIAIJGetSeqAIJ(A, &Ad, &Ao, &garray));
  PetscCall(MatGetRowIJ(Ad, 0, PETSC_FALSE, PETSC_FALSE, &n, &ia, &ja, &done));
  PetscCheck(done, PETSC_COMM_SELF, PETSC_ERR_PLIB, "MatGetRowIJ of the pressure operator failed");
  if (Ao) {
    PetscCall(MatGetRowIJ(Ao, 0, PETSC_FALSE, PETSC_FALSE, &no, &ib, &jb, &done));
    PetscCheck(done && no == n, PETSC_COMM_SELF, PETSC_ERR_PLIB, "MatGetRowIJ of the pressure operator's off-diagonal block failed");
  }
  PetscCall(MatGetOwnershipRange(A, &rstart, &rend));
  PetscCall(MatGetOwnershipRangeColumn(A, &cstart, &cend));
  PetscCall(DMGetLocalToGlobalMapping(da, &ltog));
  PetscCall(DMDAGetInfo(da, NULL, &Mx, &My, NULL, NULL, NULL, NULL, NULL, NULL, NULL, NULL, NULL, NULL));
  PetscCall(DMDAGetCorners(da, &xs, &ys, NULL, &xm, &ym, NULL));
  PetscCall(DMDAGetGhostCorners(da, &gxs, &gys, NULL, &gxm, &gym, NULL));
  PetscCheck(n == xm * ym && rend - rstart == n, PETSC_COMM_SELF, PETSC_ERR_PLIB, "Pressure operator rows (%" PetscInt_FMT ") do not match the DMDA's owned nodes (%" PetscInt_FMT ")", n, xm * ym);
  PetscCall(PetscMalloc1(9 * n, &sl));
  for (PetscInt j = ys; j < ys + ym; j++) {
    for (PetscInt i = xs; i < xs + xm; i++) {
      const PetscInt r = (j - ys) * xm + (i - xs);
      for (PetscInt s = 0; s < 9; s++) {
        const PetscInt ii = i + s % 3 - 1, jj = j + s / 3 - 1;
        PetscInt       loc, gc, o = NOSLOT;
        sl[9 * r + s] = NOSLOT;
        if (ii < 0 || ii >= Mx || jj < 0 || jj >= My) continue;
        loc = (jj - gys) * gxm + (ii - gxs);
        PetscCall(ISLocalToGlobalMappingApply(ltog, 1, &loc, &gc));
        if (gc < 0) continue;
        if (gc >= cstart && gc < cend) {
          for (PetscInt k = ia[r]; k < ia[r + 1]; k++)
            if (ja[k] == gc - cstart) o = k;
        } else if (Ao) {
          for (PetscInt k = ib[r]; k < ib[r + 1]; k++)
            if (garray[jb[k]] == gc) o = -(1 + k);
        }
        sl[9 * r + s] = o;
      }
    }
  }
  PetscCall(MatRestoreRowIJ(Ad, 0, PETSC_FALSE, PETSC_FALSE, &n, &ia, &ja, &done));
  if (Ao) PetscCall(MatRestoreRowIJ(Ao, 0, PETSC_FALSE, PETSC_FALSE, &no, &ib, &jb, &done));
  *slot = sl;
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* A = the 5-point FV operator of c, plus with coupling the rows g (GRIT_PRESSURE_NCOUPLING values
 * per node: the node's own coefficient and those of its neighbours E, W, N, S, NE, NW, SE, SW;
 * rows that sum to zero and a symmetric matrix, as the caller's grain operator is). */
static PetscErrorCode Assemble(GritPressure P, Vec c, Vec g)
{
  Vec            cl;
  PetscScalar  **ca, ***ga = NULL;
  PetscReal      cmin, csum, ih;
  PetscInt       xs, ys, xm, ym, imin;
  const PetscInt Mx = P->Mx, My = P->My;
  Mat            A = g ? P->A9 : P->A5, Ad = NULL, Ao = NULL;
  PetscInt     **slotp = g ? &P->slot9 : &P->slot5;
  PetscScalar   *ad = NULL, *ao = NULL;
  PetscFunctionBeginUser;
  PetscCall(VecMin(c, &imin, &cmin));
  PetscCheck(cmin > 0 && !PetscIsInfOrNanReal(cmin), P->comm, PETSC_ERR_ARG_OUTOFRANGE, "Coefficient kappa/mu = %g m^2/(Pa s) at node %" PetscInt_FMT " (global index) is out of range: allowed > 0", (double)cmin, imin);
  PetscCall(VecSum(c, &csum));
  PetscCheck(!PetscIsInfOrNanReal(csum), P->comm, PETSC_ERR_FP, "Coefficient kappa/mu contains Inf or NaN");
  /* is a preconditioner build due with this update? (always when the operator changes kind) */
  if (!P->built || A != P->A) P->needsetup = PETSC_TRUE;
  else if (++P->since_build >= P->reuse_n) P->needsetup = PETSC_TRUE;
  P->A = A;
  /* the scale changes only with a rebuild, so a reused preconditioner (and its smoothers'
   * eigenvalue bounds) keeps matching the stored operator up to the physical change */
  if (P->needsetup || !P->have_coef) P->cscale = P->scale ? csum / (PetscReal)(Mx * My) : 1.0;
  if (P->needsetup) {
    PetscCall(VecCopy(c, P->cbuild));
    if (g) PetscCall(VecCopy(g, P->gbuild));
    P->coupled_build = (PetscBool)(g != NULL);
  }
  ih = 1.0 / P->cscale;

  PetscCall(PetscLogEventBegin(GP_Assemble, 0, 0, 0, 0));

  PetscCall(DMGetLocalVector(P->da, &cl));
  PetscCall(DMGlobalToLocal(P->da, c, INSERT_VALUES, cl));
  PetscCall(DMDAVecGetArray(P->da, cl, &ca));
  if (g) PetscCall(DMDAVecGetArrayDOFRead(P->dag, g, &ga));
  PetscCall(DMDAGetCorners(P->da, &xs, &ys, NULL, &xm, &ym, NULL));
  if (P->direct && !*slotp) {
    PetscCall(SlotMapCreate(g ? P->da9 : P->da, A, slotp));
    if (!*slotp) P->direct = PETSC_FALSE; /* not AIJ: MatSetValuesStencil from now on, without asking again */
  }
  if (P->direct && *slotp) {
    PetscBool mpi;
    PetscCall(PetscObjectTypeCompare((PetscObject)A, MATMPIAIJ, &mpi));
    if (mpi) PetscCall(MatMPIAIJGetSeqAIJ(A, &Ad, &Ao, NULL));
    else Ad = A;
    PetscCall(MatSeqAIJGetArray(Ad, &ad));
    if (Ao) PetscCall(MatSeqAIJGetArray(Ao, &ao));
  }
  for (PetscInt j = ys; j < ys + ym; j++) {
    const PetscReal wy = GritEdgeFactor(j, My);
    for (PetscInt i = xs; i < xs + xm; i++) {
      const PetscReal wx = GritEdgeFactor(i, Mx);
      const PetscReal tx = wy * P->hy / P->hx, ty = wx * P->hx / P->hy; /* face length / distance */
      const PetscReal c0 = PetscRealPart(ca[j][i]) * ih;
      MatStencil      row = {0}, col[9] = {{0}};
      PetscScalar     v[9];
      PetscReal       diag = 0, cn, T;
      PetscInt        n = 1;
      row.i = i;
      row.j = j;
      /* x-faces have length hy*wy(j) and are shared by nodes in the same row j, so the
       * neighbour computes the identical T: A is symmetric to the last bit */
      if (i > 0) {
        cn = PetscRealPart(ca[j][i - 1]) * ih;
        T  = 2 * c0 * cn / (c0 + cn) * tx;
        col[n].i = i - 1; col[n].j = j; v[n++] = -T; diag += T;
      }
      if (i < Mx - 1) {
        cn = PetscRealPart(ca[j][i + 1]) * ih;
        T  = 2 * c0 * cn / (c0 + cn) * tx;
        col[n].i = i + 1; col[n].j = j; v[n++] = -T; diag += T;
      }
      if (j > 0) {
        cn = PetscRealPart(ca[j - 1][i]) * ih;
        T  = 2 * c0 * cn / (c0 + cn) * ty;
        col[n].i = i; col[n].j = j - 1; v[n++] = -T; diag += T;
      }
      if (j < My - 1) {
        cn = PetscRealPart(ca[j + 1][i]) * ih;
        T  = 2 * c0 * cn / (c0 + cn) * ty;
        col[n].i = i; col[n].j = j + 1; v[n++] = -T; diag += T;
      }
      col[0] = row;
      v[0]   = diag;
      if (g) { /* the coupling rows: E, W, N, S add to the FV entries (in the order above), the corners are new */
        const PetscScalar *gr = ga[j][i];
        const PetscInt     di[8] = {1, -1, 0, 0, 1, -1, 1, -1}, dj[8] = {0, 0, 1, -1, 1, 1, -1, -1};
        v[0] += gr[0] * ih;
        for (PetscInt k = 0; k < 8; k++) {
          const PetscInt ii = i + di[k], jj = j + dj[k];
          PetscInt       m;
          if (ii < 0 || ii >= Mx || jj < 0 || jj >= My) continue;
          for (m = 1; m < n; m++)
            if (col[m].i == ii && col[m].j == jj) break;
          if (m == n) {
            col[n].i = ii; col[n].j = jj; v[n++] = 0;
          }
          v[m] += gr[1 + k] * ih;
        }
      }
      if (ad) { /* the entries MatSetValuesStencil would insert, written where they sit */
        const PetscInt *sr = *slotp + 9 * ((j - ys) * xm + (i - xs));
        for (PetscInt m = 0; m < n; m++) {
          const PetscInt o = sr[3 * (col[m].j - j + 1) + (col[m].i - i + 1)];
          PetscCheck(o != NOSLOT, PETSC_COMM_SELF, PETSC_ERR_PLIB, "Pressure operator: no entry for node (%" PetscInt_FMT ",%" PetscInt_FMT ") in row (%" PetscInt_FMT ",%" PetscInt_FMT ")", col[m].i, col[m].j, i, j);
          if (o >= 0) ad[o] = v[m];
          else ao[-1 - o] = v[m];
        }
      } else PetscCall(MatSetValuesStencil(A, 1, &row, n, col, v, INSERT_VALUES));
    }
  }
  if (ad) {
    PetscCall(MatSeqAIJRestoreArray(Ad, &ad));
    if (Ao) PetscCall(MatSeqAIJRestoreArray(Ao, &ao));
    PetscCall(PetscObjectStateIncrease((PetscObject)A)); /* as MatSetValues does: the operator changed */
  }
  if (g) PetscCall(DMDAVecRestoreArrayDOFRead(P->dag, g, &ga));
  PetscCall(DMDAVecRestoreArray(P->da, cl, &ca));
  PetscCall(DMRestoreLocalVector(P->da, &cl));
  PetscCall(MatAssemblyBegin(A, MAT_FINAL_ASSEMBLY));
  PetscCall(MatAssemblyEnd(A, MAT_FINAL_ASSEMBLY));
  PetscCall(PetscLogFlops((g ? 52.0 : 34.0) * xm * ym));
  PetscCall(PetscLogEventEnd(GP_Assemble, 0, 0, 0, 0));

  P->ncoef++;
  P->have_coef = PETSC_TRUE;
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritPressureSetCoefficient(GritPressure P, Vec c)
{
  PetscFunctionBeginUser;
  PetscCall(Assemble(P, c, NULL));
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritPressureSetCoupledCoefficient(GritPressure P, Vec c, Vec g)
{
  PetscFunctionBeginUser;
  PetscCheck(g && g == P->g, P->comm, PETSC_ERR_ARG_WRONG, "GritPressureSetCoupledCoefficient: g must be the vector of GritPressureGetCouplingVec()");
  PetscCall(Assemble(P, c, g));
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritPressureSetUp(GritPressure P)
{
  PC             pc;
  PCFailedReason reason;
  PetscFunctionBeginUser;
  PetscCheck(P->have_coef, P->comm, PETSC_ERR_ORDER, "Call GritPressureSetCoefficient() before GritPressureSetUp()/GritPressureSolve()");
  if (!P->needsetup) PetscFunctionReturn(PETSC_SUCCESS);
  PetscCall(PetscLogEventBegin(GP_SetUp, 0, 0, 0, 0));
  if (P->built) PetscCall(CreateKSP(P));
  PetscCall(KSPGetPC(P->ksp, &pc));
  PetscCall(KSPSetReusePreconditioner(P->ksp, PETSC_FALSE));
  /* A changed in place: KSPSetUp() skips PCSetUp() unless the operators are set again */
  PetscCall(KSPSetOperators(P->ksp, P->A, P->A));
  PetscCall(KSPSetUp(P->ksp));
  PetscCall(PCGetFailedReason(pc, &reason));
  PetscCheck(reason == PC_NOERROR, P->comm, PETSC_ERR_NOT_CONVERGED, "Pressure preconditioner set-up failed: %s (try another -pressure_pc_type)", PCFailedReasons[reason]);
  /* from now on only this function rebuilds the preconditioner */
  PetscCall(KSPSetReusePreconditioner(P->ksp, PETSC_TRUE));
  PetscCall(PetscLogEventEnd(GP_SetUp, 0, 0, 0, 0));
  P->nsetups++;
  P->built       = PETSC_TRUE;
  P->needsetup   = PETSC_FALSE;
  P->since_build = 0;
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritPressureSolve(GritPressure P, Vec f, Vec p)
{
  KSPConvergedReason reason;
  PetscReal          r0 = 0;
  PetscFunctionBeginUser;
  PetscCall(GritPressureSetUp(P));
  PetscCall(PetscLogEventBegin(GP_Solve, 0, 0, 0, 0));
  PetscCall(VecCopy(f, P->b));
  PetscCall(VecScale(P->b, 1.0 / P->cscale));
  PetscCall(MatNullSpaceRemove(P->nsp, P->b)); /* compatible rhs (f sums to zero up to round-off) */
  PetscCall(VecNorm(P->b, NORM_2, &P->bnorm));
  /* The KSP solves for the correction, A e = r0 = b - A p, from a zero guess: the one
     MatMult for r0 is the one CG would do with a nonzero guess, and it also decides whether
     the warm start is kept: only if it beats the zero guess (with a right-hand side that
     has (nearly) vanished - grains come to rest - the old pressure is far off). */
  if (P->warm) {
    PetscCall(MatMult(P->A, p, P->r));
    PetscCall(VecAYPX(P->r, -1.0, P->b));
    PetscCall(VecNorm(P->r, NORM_2, &r0));
  }
  if (!P->warm || r0 >= P->bnorm) {
    PetscCall(VecSet(p, 0.0));
    PetscCall(VecCopy(P->b, P->r));
    r0 = P->bnorm;
  }
  if (P->bnorm > 0) P->r0sum += r0 / P->bnorm;
  PetscCall(PetscInfo(P->ksp, "warm start: ||b - A p0|| / ||b|| = %g\n", (double)(P->bnorm > 0 ? r0 / P->bnorm : 0)));
  if (P->bnorm == 0.0) PetscCall(VecSet(p, 0.0)); /* p = constant; zero mean */
  /* KSPSolve runs even when r0 already meets the tolerance (it stops at once, 0 its) so that
     its monitors and -pressure_ksp_* view options behave as usual */
  PetscCall(VecSet(P->e, 0.0));
  PetscCall(KSPSolve(P->ksp, P->r, P->e));
  PetscCall(KSPGetConvergedReason(P->ksp, &reason));
  PetscCall(KSPGetIterationNumber(P->ksp, &P->its));
  if (reason < 0) {
    PetscReal rn;
    PetscCall(KSPGetResidualNorm(P->ksp, &rn));
    PetscCall(PetscLogEventEnd(GP_Solve, 0, 0, 0, 0));
    SETERRQ(P->comm, PETSC_ERR_NOT_CONVERGED, "Pressure solve did not converge: %s after %" PetscInt_FMT " iterations, residual norm %g (rhs norm %g, both in units of f/c = Pa; rtol from -pressure_ksp_rtol, limit -pressure_ksp_max_it)", KSPConvergedReasons[reason], P->its, (double)rn, (double)P->bnorm);
  }
  PetscCall(VecAXPY(p, 1.0, P->e));
  PetscCall(MatNullSpaceRemove(P->nsp, p)); /* zero (arithmetic) mean over the nodes */
  /* the true residual ||f - A p|| costs a MatMult: computed only if GetStats asks for it */
  PetscCall(PetscObjectReference((PetscObject)p));
  PetscCall(VecDestroy(&P->plast));
  P->plast = p;
  PetscCall(PetscObjectStateGet((PetscObject)p, &P->plast_state));
  P->rnorm_ok = PETSC_FALSE;
  P->nsolves++;
  PetscCall(PetscLogEventEnd(GP_Solve, 0, 0, 0, 0));
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritPressureApplyOperator(GritPressure P, Vec p, Vec Ap)
{
  PetscFunctionBeginUser;
  PetscCheck(P->have_coef, P->comm, PETSC_ERR_ORDER, "Call GritPressureSetCoefficient() before GritPressureApplyOperator()");
  PetscCall(MatMult(P->A, p, Ap));
  PetscCall(VecScale(Ap, P->cscale));
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritPressureGetStats(GritPressure P, PetscInt *its, PetscReal *rnorm, PetscInt *nsetups)
{
  PetscFunctionBeginUser;
  if (its) *its = P->its;
  if (rnorm) {
    if (!P->rnorm_ok && P->plast) { /* true residual of the last solve, in units of f */
      PetscObjectState st;
      PetscCall(PetscObjectStateGet((PetscObject)P->plast, &st));
      PetscCheck(st == P->plast_state, P->comm, PETSC_ERR_ORDER, "GritPressureGetStats: the residual norm is only available until the solution vector of the last solve is changed");
      PetscCall(MatMult(P->A, P->plast, P->r));
      PetscCall(VecAYPX(P->r, -1.0, P->b));
      PetscCall(VecNorm(P->r, NORM_2, &P->rnorm));
      P->rnorm *= P->cscale;
      P->rnorm_ok = PETSC_TRUE;
    }
    *rnorm = P->rnorm;
  }
  if (nsetups) *nsetups = P->nsetups;
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritPressureGetKSP(GritPressure P, KSP *ksp)
{
  PetscFunctionBeginUser;
  *ksp = P->ksp;
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritPressureGetScale(GritPressure P, PetscReal *cscale)
{
  PetscFunctionBeginUser;
  *cscale = P->cscale;
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritPressureSetReuse(GritPressure P, PetscInt n)
{
  PetscFunctionBeginUser;
  PetscCheck(n >= 1, P->comm, PETSC_ERR_ARG_OUTOFRANGE, "Preconditioner reuse interval %" PetscInt_FMT " (-pressure_reuse_pc) is out of range: allowed >= 1", n);
  P->reuse_n = n;
  if (P->built && P->since_build >= n) P->needsetup = PETSC_TRUE;
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritPressureView(GritPressure P, PetscViewer v)
{
  PetscBool iascii;
  PetscFunctionBeginUser;
  if (!v) PetscCall(PetscViewerASCIIGetStdout(P->comm, &v));
  PetscCall(PetscObjectTypeCompare((PetscObject)v, PETSCVIEWERASCII, &iascii));
  if (iascii) {
    PetscCall(PetscViewerASCIIPrintf(v, "GritPressure: Darcy pressure, %" PetscInt_FMT " x %" PetscInt_FMT " nodes, hx = %g m, hy = %g m, cell %g m x %g m\n", P->Mx, P->My, (double)P->hx, (double)P->hy, (double)((P->Mx - 1) * P->hx), (double)((P->My - 1) * P->hy)));
    PetscCall(PetscViewerASCIIPushTab(v));
    PetscCall(PetscViewerASCIIPrintf(v, "operator: FV 5-point, harmonic face coefficients, no-flux edges, constant null space; stored / %g m^2/(Pa s)%s\n", (double)P->cscale, P->scale ? " (mean of c)" : " (unscaled)"));
    PetscCall(PetscViewerASCIIPrintf(v, "preconditioner rebuilt every %" PetscInt_FMT " coefficient update(s); warm start %s\n", P->reuse_n, P->warm ? "on" : "off"));
    if (P->direct) PetscCall(PetscViewerASCIIPrintf(v, "assembly: direct into the AIJ arrays (5-point operator %s, coupled operator %s; MatSetValuesStencil for other matrix types)\n", P->slot5 ? "mapped" : "not assembled yet", P->slot9 ? "mapped" : P->A9 ? "not assembled yet" : "not used yet"));
    else PetscCall(PetscViewerASCIIPrintf(v, "assembly: MatSetValuesStencil\n"));
    if (P->mg_levels) PetscCall(PetscViewerASCIIPrintf(v, "geometric MG: %" PetscInt_FMT " levels, coarse grid %" PetscInt_FMT " x %" PetscInt_FMT "\n", P->mg_levels, (P->Mx - 1) / ((PetscInt)1 << (P->mg_levels - 1)) + 1, (P->My - 1) / ((PetscInt)1 << (P->mg_levels - 1)) + 1));
    PetscCall(PetscViewerASCIIPrintf(v, "coefficient updates %" PetscInt_FMT ", preconditioner builds %" PetscInt_FMT ", solves %" PetscInt_FMT "; last solve %" PetscInt_FMT " its; mean warm-start residual ||b - A p0||/||b|| %g\n", P->ncoef, P->nsetups, P->nsolves, P->its, (double)(P->nsolves ? P->r0sum / P->nsolves : 0)));
    PetscCall(KSPView(P->ksp, v));
    PetscCall(PetscViewerASCIIPopTab(v));
  }
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritPressureDestroy(GritPressure *P)
{
  PetscFunctionBeginUser;
  if (!*P) PetscFunctionReturn(PETSC_SUCCESS);
  PetscCall(KSPDestroy(&(*P)->ksp));
  PetscCall(MatNullSpaceDestroy(&(*P)->nsp));
  PetscCall(MatDestroy(&(*P)->A5));
  PetscCall(MatDestroy(&(*P)->A9));
  PetscCall(PetscFree((*P)->slot5));
  PetscCall(PetscFree((*P)->slot9));
  PetscCall(VecDestroy(&(*P)->g));
  PetscCall(VecDestroy(&(*P)->gbuild));
  PetscCall(DMDestroy(&(*P)->da9));
  PetscCall(DMDestroy(&(*P)->dag));
  PetscCall(VecDestroy(&(*P)->b));
  PetscCall(VecDestroy(&(*P)->r));
  PetscCall(VecDestroy(&(*P)->e));
  PetscCall(VecDestroy(&(*P)->plast));
  PetscCall(VecDestroy(&(*P)->cbuild));
  PetscCall(DMDestroy(&(*P)->da));
  PetscCall(PetscFree(*P));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* The history a restart needs: the coefficient of the last preconditioner build and the updates
 * since. GritPressureSetHistory rebuilds that preconditioner; the next GritPressureSetCoefficient
 * then decides about a rebuild exactly as the run that saved the history would have. */
PetscErrorCode GritPressureGetHistory(GritPressure P, Vec *cbuild, Vec *gbuild, PetscInt *since_build, PetscBool *built)
{
  PetscFunctionBeginUser;
  *cbuild      = P->cbuild;
  *gbuild      = P->coupled_build ? P->gbuild : NULL;
  *since_build = P->since_build;
  *built       = P->built;
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritPressureSetHistory(GritPressure P, Vec cbuild, Vec gbuild, PetscInt since_build, PetscBool built)
{
  PetscFunctionBeginUser;
  if (!built) PetscFunctionReturn(PETSC_SUCCESS);
  P->built = PETSC_FALSE;
  if (gbuild) {
    PetscCall(CouplingSetUp(P));
    if (gbuild != P->g) PetscCall(VecCopy(gbuild, P->g));
    PetscCall(Assemble(P, cbuild, P->g));
  } else PetscCall(Assemble(P, cbuild, NULL));
  PetscCall(GritPressureSetUp(P));
  P->since_build = since_build;
  P->ncoef--; /* the rebuild is not a coefficient update of the run */
  P->nsetups--;
  PetscFunctionReturn(PETSC_SUCCESS);
}
