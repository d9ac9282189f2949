static const char help[] = "Verification of the compressible Darcy pressure GritCompress (model.md sections 4, 7; docs/compressible.md):\n"
                           "  1. analytic IJacobian against finite-difference colouring (nonuniform fields, moving grains, p ~ K/10)\n"
                           "  2. linear pressure diffusion in a uniform static packing against its Fourier series: order 2 in time\n"
                           "     (CN, BDF2; backward Euler order 1 as a control) and order 2 in space\n"
                           "  3. K_T -> inf: the compressible steady state tends to the incompressible pressure at rate 1/K_T\n"
                           "  4. fluid mass conserved to the solver tolerance while the fields change (BDF2, CN)\n"
                           "  5. the same solution on the world communicator (1 or 2 ranks) and on one rank\n"
                           "  6. a failing Newton solve stops with an error naming the step\n"
                           "  7. restart: a fresh solver loaded from a checkpoint continues the running one bit for bit (bdf2, cn, theta, beuler,\n"
                           "     arkimex l2/1bee); the time steppers whose state PETSc keeps private are refused for checkpoints\n";

/* Tolerances (derivations here and in docs/compressible.md):
 *  - Jacobian: FD colouring perturbs s by h = sqrt(eps) max(|s|, 0.1) ~ 1.5e-8; the entries
 *    are smooth in s (quadratic), so the FD error per entry is h |d2F/ds2| + eps |F| / h,
 *    relative ~ 1e-7 of the entries: the Frobenius-norm mismatch must be < 1e-5 of ||J||;
 *    a missing term (e.g. the advection, 1e-2 of ||J|| here) is far above that.
 *  - Orders: errors behave as C dt^q (1 + O(dt)); between dt and dt/2 the observed order
 *    lies within 0.2 of q on the finer pairs (the same window as the Poisson test).
 *    The amplitude eps_p = 1e-7 K keeps the nonlinear term (p/K relative) and round-off
 *    (eps K / eps_p ~ 1e-9 relative) below 1e-2 of the smallest error measured.
 *  - K -> inf: p_K = p_inf + p_1/K + O(1/K^2); between K and 10 K the error ratio is
 *    10 (1 + O(1/K)): the observed rate log10(e_K / e_10K) must lie in [0.9, 1.1].
 *  - Mass: for BDF2 sum_i F_i = sum_i A_i sdot_i exactly (fluxes telescope), so each step
 *    changes the mass by at most dt sqrt(N) ||F|| (with the BDF weights 3/2, -2, 1/2 the
 *    defect recursion sums to that), CN by theta dt sqrt(N) ||F||; plus round-off of the
 *    sum, 10 N eps M per step.
 *  - Ranks: both runs solve the same discrete system with Newton to ||F|| <= 1e-12 ||F0||
 *    and GMRES to 1e-12; the difference is bounded by those residuals times the condition
 *    of the step matrix, below 1e-8 of the solution. */
#include "fluid/grid.h"
#include "fluid/compress.h"
#include "fluid/pressure.h"
#include "check.h"
#include <petscviewerhdf5.h>


typedef struct {
  DM        daf, da;
  PetscInt  Mx, My;
  PetscReal W, H, hx, hy;
} Grid;

static PetscErrorCode GridCreate(MPI_Comm comm, PetscInt Mx, PetscInt My, PetscReal W, PetscReal H, Grid *g)
{
  const PetscInt *lx, *ly;
  PetscInt        px, py;
  PetscFunctionBeginUser;
  g->Mx = Mx;
  g->My = My;
  g->W  = W;
  g->H  = H;
  g->hx = W / (Mx - 1);
  g->hy = H / (My - 1);
  PetscCall(DMDACreate2d(comm, DM_BOUNDARY_NONE, DM_BOUNDARY_NONE, DMDA_STENCIL_BOX, Mx, My, PETSC_DECIDE, PETSC_DECIDE, GF_NF, 1, NULL, NULL, &g->daf));
  PetscCall(DMSetUp(g->daf));
  PetscCall(DMDAGetInfo(g->daf, NULL, NULL, NULL, NULL, &px, &py, NULL, NULL, NULL, NULL, NULL, NULL, NULL));
  PetscCall(DMDAGetOwnershipRanges(g->daf, &lx, &ly, NULL));
  PetscCall(DMDACreate2d(comm, DM_BOUNDARY_NONE, DM_BOUNDARY_NONE, DMDA_STENCIL_STAR, Mx, My, px, py, 1, 1, lx, ly, &g->da));
  PetscCall(DMSetUp(g->da));
  PetscFunctionReturn(PETSC_SUCCESS);
}

static PetscErrorCode GridDestroy(Grid *g)
{
  PetscFunctionBeginUser;
  PetscCall(DMDestroy(&g->daf));
  PetscCall(DMDestroy(&g->da));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* fields on the nodes: rs(x,y,t), u(x,y,t), c(x,y) from a callback, into a ghosted local Vec */
typedef void (*FieldFn)(PetscReal x, PetscReal y, PetscReal t, PetscReal *rs, PetscReal *ux, PetscReal *uy, PetscReal *c);

static PetscErrorCode FillFields(Grid *g, FieldFn fn, PetscReal t, Vec Floc)
{
  Vec           G;
  PetscScalar ***a;
  PetscInt      xs, ys, xm, ym;
  PetscFunctionBeginUser;
  PetscCall(DMGetGlobalVector(g->daf, &G));
  PetscCall(VecSet(G, 0));
  PetscCall(DMDAGetCorners(g->daf, &xs, &ys, NULL, &xm, &ym, NULL));
  PetscCall(DMDAVecGetArrayDOF(g->daf, G, &a));
  for (PetscInt j = ys; j < ys + ym; j++)
    for (PetscInt i = xs; i < xs + xm; i++) {
      PetscReal rs, ux, uy, c;
      fn(i * g->hx, j * g->hy, t, &rs, &ux, &uy, &c);
      a[j][i][GF_RS] = rs;
      a[j][i][GF_UX] = ux;
      a[j][i][GF_UY] = uy;
      a[j][i][GF_KMU]  = c;
    }
  PetscCall(DMDAVecRestoreArrayDOF(g->daf, G, &a));
  PetscCall(DMGlobalToLocal(g->daf, G, INSERT_VALUES, Floc));
  PetscCall(DMRestoreGlobalVector(g->daf, &G));
  PetscFunctionReturn(PETSC_SUCCESS);
}

typedef PetscReal (*ScalarFn)(PetscReal x, PetscReal y, PetscReal t, void *ctx);

static PetscErrorCode FillScalar(Grid *g, ScalarFn fn, PetscReal t, void *ctx, Vec v)
{
  PetscScalar **a;
  PetscInt      xs, ys, xm, ym;
  PetscFunctionBeginUser;
  PetscCall(DMDAGetCorners(g->da, &xs, &ys, NULL, &xm, &ym, NULL));
  PetscCall(DMDAVecGetArray(g->da, v, &a));
  for (PetscInt j = ys; j < ys + ym; j++)
    for (PetscInt i = xs; i < xs + xm; i++) a[j][i] = fn(i * g->hx, j * g->hy, t, ctx);
  PetscCall(DMDAVecRestoreArray(g->da, v, &a));
  PetscFunctionReturn(PETSC_SUCCESS);
}

static PetscErrorCode SetOpt(const char *name, const char *value)
{
  PetscFunctionBeginUser;
  PetscCall(PetscOptionsSetValue(NULL, name, value));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* tight solver tolerances for the convergence studies */
static PetscErrorCode TightSolvers(void)
{
  PetscFunctionBeginUser;
  PetscCall(SetOpt("-compress_snes_rtol", "1e-12"));
  PetscCall(SetOpt("-compress_mass_rtol", "1e-14"));
  PetscCall(SetOpt("-compress_snes_stol", "1e-14"));
  PetscCall(SetOpt("-compress_ksp_rtol", "1e-12"));
  PetscCall(SetOpt("-compress_ksp_atol", "1e-30"));
  PetscCall(SetOpt("-compress_ksp_gmres_restart", "100"));
  PetscCall(SetOpt("-compress_ksp_max_it", "1000"));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* ---------------------------------------------------------------- 1. Jacobian */
static void FieldsMoving(PetscReal x, PetscReal y, PetscReal t, PetscReal *rs, PetscReal *ux, PetscReal *uy, PetscReal *c)
{
  const PetscReal W = 0.01, H = 0.016;
  *rs = 0.3 + 0.25 * PetscSinReal(2 * PETSC_PI * x / W + 40 * t) * PetscCosReal(PETSC_PI * y / H);
  *ux = 0.05 * PetscCosReal(3 * x / W + y / H + t);
  *uy = -0.1 + 0.04 * PetscSinReal(2 * y / H - x / W);
  *c  = 1e-6 * (1 + 99 * PetscExpReal(-20 * ((x / W - 0.4) * (x / W - 0.4) + (y / H - 0.6) * (y / H - 0.6)))); /* 100x */
}

static PetscReal PBump(PetscReal x, PetscReal y, PetscReal t, void *ctx)
{
  const PetscReal K = *(PetscReal *)ctx, W = 0.01, H = 0.016;
  return 0.1 * K * PetscCosReal(PETSC_PI * x / W) * PetscCosReal(2 * PETSC_PI * y / H) + 0.02 * K * (x / W);
}

typedef struct {
  TS        ts;
  PetscReal t, shift;
  Vec       s0, sdot0, work;
} FDCtx;

static PetscErrorCode ShiftedIFunction(void *unused, Vec x, Vec y, void *vctx)
{
  FDCtx *c = (FDCtx *)vctx;
  PetscFunctionBeginUser;
  PetscCall(VecWAXPY(c->work, -1, c->s0, x));
  PetscCall(VecAYPX(c->work, c->shift, c->sdot0));
  PetscCall(TSComputeIFunction(c->ts, c->t, x, c->work, y, PETSC_FALSE));
  PetscFunctionReturn(PETSC_SUCCESS);
}

static PetscErrorCode TestJacobian(void)
{
  Grid         g;
  GritCompress C;
  TS           ts;
  Vec          F0, F1, p, s, sdot;
  Mat          Ja, Jf;
  PetscReal    K = 1e5, nd, na, shift = 1e3;
  PetscFunctionBeginUser;
  PetscCall(PetscPrintf(PETSC_COMM_WORLD, "1. analytic IJacobian vs finite-difference colouring\n"));
  PetscCall(GridCreate(PETSC_COMM_WORLD, 17, 25, 0.01, 0.016, &g));
  PetscCall(DMCreateLocalVector(g.daf, &F0));
  PetscCall(VecDuplicate(F0, &F1));
  PetscCall(FillFields(&g, FieldsMoving, 0, F0));
  PetscCall(FillFields(&g, FieldsMoving, 0.01, F1));
  PetscCall(GritCompressCreate(g.daf, g.hx, g.hy, K, 0.9, &C));
  PetscCall(DMCreateGlobalVector(g.da, &p));
  PetscCall(FillScalar(&g, PBump, 0, &K, p));
  PetscCall(GritCompressInitialize(C, F0, 0, p));
  PetscCall(GritCompressSetFields(C, F0, 0, F1, 0.01)); /* evaluate between two different field sets */
  PetscCall(GritCompressGetTS(C, &ts));
  PetscCall(GritCompressGetState(C, &s, NULL, NULL, NULL));
  PetscCall(VecDuplicate(s, &sdot));
  PetscCall(VecSetRandom(sdot, NULL));
  PetscCall(DMCreateMatrix(g.da, &Ja));
  PetscCall(MatDuplicate(Ja, MAT_DO_NOT_COPY_VALUES, &Jf));
  PetscCall(TSComputeIJacobian(ts, 0.0037, s, sdot, shift, Ja, Ja, PETSC_FALSE));
  { /* FD colouring of G(x) = F(t, x, sdot + shift (x - s)), whose Jacobian at x = s is the IJacobian */
    ISColoring    isc;
    MatFDColoring fdc;
    FDCtx         ctx = {ts, 0.0037, shift, s, sdot, NULL};
    PetscCall(VecDuplicate(s, &ctx.work));
    PetscCall(DMCreateColoring(g.da, IS_COLORING_GLOBAL, &isc));
    PetscCall(MatFDColoringCreate(Jf, isc, &fdc));
    PetscCall(MatFDColoringSetFunction(fdc, (PetscErrorCode(*)(void))ShiftedIFunction, &ctx));
    PetscCall(MatFDColoringSetUp(Jf, isc, fdc));
    PetscCall(MatFDColoringApply(Jf, fdc, s, NULL));
    PetscCall(MatFDColoringDestroy(&fdc));
    PetscCall(ISColoringDestroy(&isc));
    PetscCall(VecDestroy(&ctx.work));
  }
  PetscCall(MatNorm(Ja, NORM_FROBENIUS, &na));
  PetscCall(MatAXPY(Jf, -1, Ja, SAME_NONZERO_PATTERN));
  PetscCall(MatNorm(Jf, NORM_FROBENIUS, &nd));
  PetscCall(Check((PetscBool)(nd <= 1e-5 * na), "||J_analytic - J_fdcolor||_F / ||J||_F", nd / na, 1e-5));
  PetscCall(MatDestroy(&Ja));
  PetscCall(MatDestroy(&Jf));
  PetscCall(VecDestroy(&sdot));
  PetscCall(VecDestroy(&p));
  PetscCall(VecDestroy(&F0));
  PetscCall(VecDestroy(&F1));
  PetscCall(GritCompressDestroy(&C));
  PetscCall(GridDestroy(&g));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* ---------------------------------------------------------------- 2. diffusion */
#define PHI0 0.6
#define C0 1e-6
static void FieldsStatic(PetscReal x, PetscReal y, PetscReal t, PetscReal *rs, PetscReal *ux, PetscReal *uy, PetscReal *c)
{
  *rs = 1 - PHI0;
  *ux = *uy = 0;
  *c        = C0;
}

typedef struct {
  PetscReal K, amp, W, H, D;
  PetscInt  Mx, My;    /* > 0: the grid's discrete eigenvalues (semi-discrete solution), 0: continuum */
} Fourier;

/* p = amp K [cos(pi x/W) + 0.5 cos(2 pi y/H) + 0.25 cos(pi x/W) cos(pi y/H)] e^{-D lambda t} per mode */
static PetscReal Lambda(PetscReal k, PetscReal h, PetscBool discrete) { return discrete ? 2 * (1 - PetscCosReal(k * h)) / (h * h) : k * k; }

static PetscReal PFourier(PetscReal x, PetscReal y, PetscReal t, void *ctx)
{
  const Fourier  *f = (const Fourier *)ctx;
  const PetscBool dis = (PetscBool)(f->Mx > 0);
  const PetscReal hx = dis ? f->W / (f->Mx - 1) : 0, hy = dis ? f->H / (f->My - 1) : 0;
  const PetscReal kx = PETSC_PI / f->W, ky = PETSC_PI / f->H;
  const PetscReal l1 = Lambda(kx, hx, dis), l2 = Lambda(2 * ky, hy, dis), l3 = Lambda(kx, hx, dis) + Lambda(ky, hy, dis);
  return f->amp * f->K *
         (PetscCosReal(kx * x) * PetscExpReal(-f->D * l1 * t) + 0.5 * PetscCosReal(2 * ky * y) * PetscExpReal(-f->D * l2 * t) + 0.25 * PetscCosReal(kx * x) * PetscCosReal(ky * y) * PetscExpReal(-f->D * l3 * t));
}

/* relative max error at T of the run with nsteps fluid steps on Mx x My, against the
 * semi-discrete (discrete=1) or continuum (0) Fourier solution */
static PetscErrorCode DiffusionError(MPI_Comm comm, const char *tstype, PetscInt Mx, PetscInt My, PetscInt nsteps, PetscBool discrete, PetscReal *err, Vec *pout)
{
  Grid         g;
  GritCompress C;
  Vec          F, p, pe;
  Fourier      f;
  PetscReal    T, emax, pmax;
  PetscFunctionBeginUser;
  PetscCall(SetOpt("-compress_ts_type", tstype));
  PetscCall(GridCreate(comm, Mx, My, 0.01, 0.016, &g));
  PetscCall(DMCreateLocalVector(g.daf, &F));
  PetscCall(FillFields(&g, FieldsStatic, 0, F));
  f.K   = 1e5;
  f.amp = 1e-7;
  f.W   = g.W;
  f.H   = g.H;
  f.D   = f.K * C0 / PHI0;
  T     = 1 / (f.D * PetscSqr(PETSC_PI / f.W)); /* one e-fold of the slowest mode */
  PetscCall(GritCompressCreate(g.daf, g.hx, g.hy, f.K, 0.9, &C));
  PetscCall(DMCreateGlobalVector(g.da, &p));
  PetscCall(VecDuplicate(p, &pe));
  f.Mx = f.My = 0;
  PetscCall(FillScalar(&g, PFourier, 0, &f, p));
  PetscCall(GritCompressInitialize(C, F, 0, p));
  for (PetscInt n = 1; n <= nsteps; n++) PetscCall(GritCompressStep(C, F, T * n / nsteps, p));
  f.Mx = discrete ? Mx : 0;
  f.My = discrete ? My : 0;
  PetscCall(FillScalar(&g, PFourier, T, &f, pe));
  PetscCall(VecNorm(pe, NORM_INFINITY, &pmax));
  PetscCall(VecAXPY(pe, -1, p));
  PetscCall(VecNorm(pe, NORM_INFINITY, &emax));
  *err = emax / pmax;
  if (pout) {
    PetscCall(VecDuplicate(p, pout));
    PetscCall(VecCopy(p, *pout));
  }
  PetscCall(VecDestroy(&p));
  PetscCall(VecDestroy(&pe));
  PetscCall(VecDestroy(&F));
  PetscCall(GritCompressDestroy(&C));
  PetscCall(GridDestroy(&g));
  PetscFunctionReturn(PETSC_SUCCESS);
}

static PetscErrorCode TestDiffusion(void)
{
  const char *types[] = {"cn", "bdf2", "bdf", "beuler"}; /* bdf: PETSc's BDF2, for comparison with grit's */
  const PetscReal order[] = {2, 2, 2, 1};
  PetscFunctionBeginUser;
  PetscCall(PetscPrintf(PETSC_COMM_WORLD, "2. linear pressure diffusion, uniform static packing, Fourier series (D = K c / phi)\n"));
  for (int k = 0; k < 4; k++) {
    PetscReal e[4], q[3];
    const PetscInt ns[4] = {4, 8, 16, 32};
    for (int m = 0; m < 4; m++) PetscCall(DiffusionError(PETSC_COMM_WORLD, types[k], 33, 49, ns[m], PETSC_TRUE, &e[m], NULL));
    for (int m = 0; m < 3; m++) q[m] = PetscLog2Real(e[m] / e[m + 1]);
    PetscCall(PetscPrintf(PETSC_COMM_WORLD, "  %-6s time: fluid steps 4, 8, 16, 32 over T: errors %.3e %.3e %.3e %.3e, orders %.3f %.3f %.3f\n", types[k], (double)e[0], (double)e[1], (double)e[2], (double)e[3], (double)q[0], (double)q[1], (double)q[2]));
    {
      char what[64];
      PetscCall(PetscSNPrintf(what, sizeof(what), "%s: |observed order - %g| in time (finest pair)", types[k], (double)order[k]));
      PetscCall(Check((PetscBool)(PetscAbsReal(q[2] - order[k]) <= 0.2), what, PetscAbsReal(q[2] - order[k]), 0.2));
    }
  }
  { /* space: against the continuum solution, with a time error made negligible (CN, fine steps) */
    const PetscInt M[3][2] = {{9, 13}, {17, 25}, {33, 49}};
    PetscReal      e[3], q[2];
    for (int m = 0; m < 3; m++) PetscCall(DiffusionError(PETSC_COMM_WORLD, "cn", M[m][0], M[m][1], 256, PETSC_FALSE, &e[m], NULL));
    for (int m = 0; m < 2; m++) q[m] = PetscLog2Real(e[m] / e[m + 1]);
    PetscCall(PetscPrintf(PETSC_COMM_WORLD, "  space (CN, 256 steps): 9x13, 17x25, 33x49 nodes: errors %.3e %.3e %.3e, orders %.3f %.3f\n", (double)e[0], (double)e[1], (double)e[2], (double)q[0], (double)q[1]));
    PetscCall(Check((PetscBool)(PetscAbsReal(q[1] - 2) <= 0.2), "|observed order - 2| in space (finest pair)", PetscAbsReal(q[1] - 2), 0.2));
  }
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* ---------------------------------------------------------------- 3. K -> inf */
static void FieldsFrozen(PetscReal x, PetscReal y, PetscReal t, PetscReal *rs, PetscReal *ux, PetscReal *uy, PetscReal *c)
{
  const PetscReal W = 0.01, H = 0.016;
  const PetscReal b = PetscExpReal(-30 * ((x / W - 0.5) * (x / W - 0.5) + (y / H - 0.7) * (y / H - 0.7)));
  *rs = 0.15 + 0.45 * b;                    /* a blob of grains */
  *ux = 0.01 * PetscSinReal(PETSC_PI * x / W) * b;
  *uy = -0.05 * b;                          /* falling */
  *c  = 1e-6 * (1.2 - b);                   /* denser: less permeable */
}

static PetscErrorCode TestIncompressibleLimit(void)
{
  Grid         g;
  Vec          F, p, pinf, f, cvec, d;
  GritPressure P;
  PetscReal    e[3], Ks[3] = {1e4, 1e5, 1e6}, nrm;
  PetscFunctionBeginUser;
  PetscCall(PetscPrintf(PETSC_COMM_WORLD, "3. K_T -> inf, frozen configuration (fields held): compressible steady state vs Poisson\n"));
  PetscCall(GridCreate(PETSC_COMM_WORLD, 33, 49, 0.01, 0.016, &g));
  PetscCall(DMCreateLocalVector(g.daf, &F));
  PetscCall(FillFields(&g, FieldsFrozen, 0, F));
  PetscCall(DMCreateGlobalVector(g.da, &p));
  PetscCall(VecDuplicate(p, &pinf));
  PetscCall(VecDuplicate(p, &f));
  PetscCall(VecDuplicate(p, &cvec));
  PetscCall(VecDuplicate(p, &d));
  { /* incompressible: div(c grad p) = div(phi u) with the same face means (phi frozen) */
    const PetscScalar ***a;
    PetscScalar       **fa, **ca;
    PetscInt            xs, ys, xm, ym;
    PetscCall(DMDAGetCorners(g.da, &xs, &ys, NULL, &xm, &ym, NULL));
    PetscCall(DMDAVecGetArrayDOFRead(g.daf, F, &a));
    PetscCall(DMDAVecGetArray(g.da, f, &fa));
    PetscCall(DMDAVecGetArray(g.da, cvec, &ca));
    for (PetscInt j = ys; j < ys + ym; j++)
      for (PetscInt i = xs; i < xs + xm; i++) {
        const PetscReal ly = g.hy * ((j == 0 || j == g.My - 1) ? 0.5 : 1), lx = g.hx * ((i == 0 || i == g.Mx - 1) ? 0.5 : 1);
        PetscReal       out = 0;
#define PU(jj, ii, cc) ((1 - PetscRealPart(a[jj][ii][GF_RS])) * PetscRealPart(a[jj][ii][cc]))
        if (i < g.Mx - 1) out += 0.5 * (PU(j, i, GF_UX) + PU(j, i + 1, GF_UX)) * ly;
        if (i > 0) out -= 0.5 * (PU(j, i, GF_UX) + PU(j, i - 1, GF_UX)) * ly;
        if (j < g.My - 1) out += 0.5 * (PU(j, i, GF_UY) + PU(j + 1, i, GF_UY)) * lx;
        if (j > 0) out -= 0.5 * (PU(j, i, GF_UY) + PU(j - 1, i, GF_UY)) * lx;
#undef PU
        fa[j][i] = -out;
        ca[j][i] = a[j][i][GF_KMU];
      }
    PetscCall(DMDAVecRestoreArray(g.da, cvec, &ca));
    PetscCall(DMDAVecRestoreArray(g.da, f, &fa));
    PetscCall(DMDAVecRestoreArrayDOFRead(g.daf, F, &a));
    PetscCall(SetOpt("-pressure_ksp_rtol", "1e-13"));
    PetscCall(GritPressureCreate(g.da, g.hx, g.hy, &P));
    PetscCall(GritPressureSetCoefficient(P, cvec));
    PetscCall(VecSet(pinf, 0));
    PetscCall(GritPressureSolve(P, f, pinf));
    PetscCall(GritPressureDestroy(&P));
    PetscCall(VecNorm(pinf, NORM_INFINITY, &nrm));
  }
  PetscCall(SetOpt("-compress_ts_type", "bdf2"));
  for (int k = 0; k < 3; k++) {
    GritCompress C;
    PetscScalar  mean;
    PetscReal    Dmin = Ks[k] * 0.2e-6 / 1.0, T = 1 / (Dmin * PetscSqr(PETSC_PI / g.H)), chg = 1; /* slowest relaxation time */
    PetscInt     n = 0;
    PetscCall(GritCompressCreate(g.daf, g.hx, g.hy, Ks[k], 0.9, &C));
    PetscCall(VecSet(p, 0));
    PetscCall(GritCompressInitialize(C, F, 0, p));
    /* L-stable BDF2 with steps of the slowest relaxation time damps every mode by >= 2 per step */
    while (chg > 1e-13 * nrm && n < 80) {
      PetscCall(VecCopy(p, d));
      PetscCall(GritCompressStep(C, F, T * (n + 1), p));
      PetscCall(VecAXPY(d, -1, p));
      PetscCall(VecNorm(d, NORM_INFINITY, &chg));
      n++;
    }
    PetscCall(VecSum(p, &mean));
    PetscCall(VecShift(p, -mean / (g.Mx * g.My)));
    PetscCall(VecWAXPY(d, -1, pinf, p));
    PetscCall(VecNorm(d, NORM_INFINITY, &e[k]));
    e[k] /= nrm;
    PetscCall(PetscPrintf(PETSC_COMM_WORLD, "  K_T = %.0e Pa: steady after %" PetscInt_FMT " steps (last change %.1e of |p|), max |p_K - p_inf| / max |p_inf| = %.4e (|p_inf| = %.3g Pa)\n", (double)Ks[k], n, (double)(chg / nrm), (double)e[k], (double)nrm));
    PetscCall(GritCompressDestroy(&C));
  }
  for (int k = 0; k < 2; k++) {
    const PetscReal rate = PetscLog10Real(e[k] / e[k + 1]);
    char            what[80];
    PetscCall(PetscSNPrintf(what, sizeof(what), "rate in 1/K_T between K = %.0e and %.0e", (double)Ks[k], (double)Ks[k + 1]));
    PetscCall(Check((PetscBool)(rate >= 0.9 && rate <= 1.1), what, rate, 1.1));
  }
  PetscCall(VecDestroy(&p));
  PetscCall(VecDestroy(&pinf));
  PetscCall(VecDestroy(&f));
  PetscCall(VecDestroy(&cvec));
  PetscCall(VecDestroy(&d));
  PetscCall(VecDestroy(&F));
  PetscCall(GridDestroy(&g));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* ---------------------------------------------------------------- 4. mass */
static PetscErrorCode TestMass(const char *tstype, PetscReal weight)
{
  Grid         g;
  GritCompress C;
  TS           ts;
  SNES         snes;
  Vec          F, p;
  PetscReal    K = 1e5, M0, M, bound = 0, dt = 2e-4, fnorm;
  PetscInt     N;
  PetscFunctionBeginUser;
  PetscCall(SetOpt("-compress_ts_type", tstype));
  PetscCall(GridCreate(PETSC_COMM_WORLD, 33, 49, 0.01, 0.016, &g));
  N = g.Mx * g.My;
  PetscCall(DMCreateLocalVector(g.daf, &F));
  PetscCall(FillFields(&g, FieldsMoving, 0, F));
  PetscCall(GritCompressCreate(g.daf, g.hx, g.hy, K, 0.9, &C));
  PetscCall(GritCompressGetTS(C, &ts));
  PetscCall(TSGetSNES(ts, &snes));
  PetscCall(DMCreateGlobalVector(g.da, &p));
  PetscCall(FillScalar(&g, PBump, 0, &K, p));
  PetscCall(GritCompressInitialize(C, F, 0, p));
  PetscCall(GritCompressFluidMass(C, &M0));
  for (PetscInt n = 1; n <= 40; n++) { /* the grains move: phi, u change every step */
    PetscCall(FillFields(&g, FieldsMoving, n * dt, F));
    PetscCall(GritCompressStep(C, F, n * dt, p));
    PetscCall(SNESGetFunctionNorm(snes, &fnorm));
    bound += weight * dt * PetscSqrtReal((PetscReal)N) * fnorm + 10 * N * PETSC_MACHINE_EPSILON * M0;
  }
  PetscCall(GritCompressFluidMass(C, &M));
  {
    char what[96];
    PetscCall(PetscSNPrintf(what, sizeof(what), "%s: |M(40 steps) - M(0)| / M(0), phi and u changing every step", tstype));
    PetscCall(Check((PetscBool)(PetscAbsReal(M - M0) <= bound), what, PetscAbsReal(M - M0) / M0, bound / M0));
  }
  PetscCall(VecDestroy(&p));
  PetscCall(VecDestroy(&F));
  PetscCall(GritCompressDestroy(&C));
  PetscCall(GridDestroy(&g));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* ---------------------------------------------------------------- 5. ranks */
static PetscErrorCode TestRanks(void)
{
  PetscMPIInt size, rank;
  Vec         pw, ps;
  PetscReal   ew, es;
  PetscFunctionBeginUser;
  PetscCallMPI(MPI_Comm_size(PETSC_COMM_WORLD, &size));
  PetscCallMPI(MPI_Comm_rank(PETSC_COMM_WORLD, &rank));
  PetscCall(PetscPrintf(PETSC_COMM_WORLD, "5. %d rank(s) vs 1 rank (BDF2, 33 x 49 nodes, 8 steps)\n", (int)size));
  PetscCall(DiffusionError(PETSC_COMM_WORLD, "bdf2", 33, 49, 8, PETSC_TRUE, &ew, &pw));
  if (rank == 0) PetscCall(DiffusionError(PETSC_COMM_SELF, "bdf2", 33, 49, 8, PETSC_TRUE, &es, &ps));
  { /* gather the world solution to rank 0 in natural order and compare */
    Vec        nat, seq;
    VecScatter sc;
    PetscReal  dmax = 0, pmax = 0;
    { /* the same layout as the world run: a grid made the same way */
      Grid g;
      PetscCall(GridCreate(PETSC_COMM_WORLD, 33, 49, 0.01, 0.016, &g));
      PetscCall(DMDACreateNaturalVector(g.da, &nat));
      PetscCall(DMDAGlobalToNaturalBegin(g.da, pw, INSERT_VALUES, nat));
      PetscCall(DMDAGlobalToNaturalEnd(g.da, pw, INSERT_VALUES, nat));
      PetscCall(GridDestroy(&g));
    }
    PetscCall(VecScatterCreateToZero(nat, &sc, &seq));
    PetscCall(VecScatterBegin(sc, nat, seq, INSERT_VALUES, SCATTER_FORWARD));
    PetscCall(VecScatterEnd(sc, nat, seq, INSERT_VALUES, SCATTER_FORWARD));
    if (rank == 0) {
      const PetscScalar *a, *b;
      PetscInt           n;
      PetscCall(VecGetSize(ps, &n));
      PetscCall(VecGetArrayRead(seq, &a));
      PetscCall(VecGetArrayRead(ps, &b));
      for (PetscInt i = 0; i < n; i++) {
        dmax = PetscMax(dmax, PetscAbsScalar(a[i] - b[i]));
        pmax = PetscMax(pmax, PetscAbsScalar(b[i]));
      }
      PetscCall(VecRestoreArrayRead(seq, &a));
      PetscCall(VecRestoreArrayRead(ps, &b));
      PetscCall(VecDestroy(&ps));
    }
    PetscCallMPI(MPI_Bcast(&dmax, 1, MPIU_REAL, 0, PETSC_COMM_WORLD));
    PetscCallMPI(MPI_Bcast(&pmax, 1, MPIU_REAL, 0, PETSC_COMM_WORLD));
    PetscCall(Check((PetscBool)(dmax <= 1e-8 * pmax), "max |p_world - p_1rank| / max |p|", dmax / pmax, 1e-8));
    PetscCall(VecScatterDestroy(&sc));
    PetscCall(VecDestroy(&seq));
    PetscCall(VecDestroy(&nat));
  }
  PetscCall(VecDestroy(&pw));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* ---------------------------------------------------------------- 6. failure */
static PetscErrorCode TestFailure(void)
{
  Grid           g;
  GritCompress   C = NULL;
  Vec            F, p;
  PetscReal      K = 1e5;
  PetscErrorCode ierr;
  PetscFunctionBeginUser;
  PetscCall(PetscPrintf(PETSC_COMM_WORLD, "6. a Newton solve that cannot converge (-compress_snes_max_it 1, rtol 1e-14) is an error\n"));
  PetscCall(SetOpt("-compress_ts_type", "bdf2"));
  PetscCall(SetOpt("-compress_snes_max_it", "1"));
  PetscCall(SetOpt("-compress_snes_rtol", "1e-14"));
  PetscCall(GridCreate(PETSC_COMM_WORLD, 17, 25, 0.01, 0.016, &g));
  PetscCall(DMCreateLocalVector(g.daf, &F));
  PetscCall(FillFields(&g, FieldsMoving, 0, F));
  PetscCall(GritCompressCreate(g.daf, g.hx, g.hy, K, 0.9, &C));
  PetscCall(DMCreateGlobalVector(g.da, &p));
  PetscCall(FillScalar(&g, PBump, 0, &K, p));
  PetscCall(GritCompressInitialize(C, F, 0, p));
  PetscCall(PetscPushErrorHandler(PetscReturnErrorHandler, NULL));
  ierr = GritCompressStep(C, F, 1e-3, p);
  PetscCall(PetscPopErrorHandler());
  PetscCall(Check((PetscBool)(ierr == PETSC_ERR_NOT_CONVERGED), "GritCompressStep returns PETSC_ERR_NOT_CONVERGED (error code)", (PetscReal)ierr, (PetscReal)PETSC_ERR_NOT_CONVERGED));
  PetscCall(PetscOptionsClearValue(NULL, "-compress_snes_max_it"));
  PetscCall(VecDestroy(&p));
  PetscCall(VecDestroy(&F));
  PetscCall(GritCompressDestroy(&C));
  PetscCall(GridDestroy(&g));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* ---------------------------------------------------------------- 7. restart */
/* the solver's checkpoint state as the fluid module writes it: the state Vecs, the time and the
   reference mass, then GritCompressSave */
static PetscErrorCode SaveState(GritCompress C, const char *path)
{
  PetscViewer v;
  Vec         w, ref;
  PetscReal  *t, *m;
  PetscFunctionBeginUser;
  PetscCall(GritCompressGetState(C, &w, &ref, &t, &m));
  PetscCall(PetscViewerHDF5Open(PETSC_COMM_WORLD, path, FILE_MODE_WRITE, &v));
  PetscCall(PetscViewerHDF5PushGroup(v, "/fluid"));
  PetscCall(VecView(w, v));
  PetscCall(VecView(ref, v));
  PetscCall(PetscViewerHDF5PopGroup(v));
  PetscCall(PetscViewerHDF5WriteAttribute(v, "/fluid", "compress_time", PETSC_REAL, t));
  PetscCall(PetscViewerHDF5WriteAttribute(v, "/fluid", "compress_mass_reference", PETSC_REAL, m));
  PetscCall(GritCompressSave(C, v));
  PetscCall(PetscViewerDestroy(&v));
  PetscFunctionReturn(PETSC_SUCCESS);
}

static PetscErrorCode LoadState(GritCompress C, const char *path, Vec F)
{
  PetscViewer v;
  Vec         w, ref;
  PetscReal  *t, *m;
  PetscFunctionBeginUser;
  PetscCall(GritCompressGetState(C, &w, &ref, &t, &m));
  PetscCall(PetscViewerHDF5Open(PETSC_COMM_WORLD, path, FILE_MODE_READ, &v));
  PetscCall(PetscViewerHDF5PushGroup(v, "/fluid"));
  PetscCall(VecLoad(w, v));
  PetscCall(VecLoad(ref, v));
  PetscCall(PetscViewerHDF5PopGroup(v));
  PetscCall(PetscViewerHDF5ReadAttribute(v, "/fluid", "compress_time", PETSC_REAL, NULL, t));
  PetscCall(PetscViewerHDF5ReadAttribute(v, "/fluid", "compress_mass_reference", PETSC_REAL, NULL, m));
  PetscCall(GritCompressLoad(C, v, F));
  PetscCall(PetscViewerDestroy(&v));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* A checkpoint after 6 steps of unequal length (moving fields; the preconditioner lagged 5
 * Newton iterations, so mid-way between two builds), a fresh solver loaded from it, 7 more
 * steps of both: the states must agree bit for bit, for every time stepper a checkpoint
 * restores; the others are refused. */
static PetscErrorCode TestRestart(void)
{
  static const char *const types[][3] = {{"bdf2", NULL, NULL}, {"cn", NULL, NULL}, {"theta", "-compress_ts_theta_theta", "0.6"}, {"beuler", NULL, NULL}, {"arkimex", "-compress_ts_arkimex_type", "l2"}, {"arkimex", "-compress_ts_arkimex_type", "1bee"}};
  static const char *const refused[][3] = {{"bdf", NULL, NULL}, {"bdf2", "-compress_snes_ksp_ew", "1"}, {"cn", "-compress_ts_theta_initial_guess_extrapolate", "1"}};
  const char              *path         = "test_compress_restart.h5";
  Grid                     g;
  Vec                      F, pa, pb;
  PetscReal                K = 1e5;
  PetscFunctionBeginUser;
  PetscCall(PetscPrintf(PETSC_COMM_WORLD, "7. restart from a checkpoint after 12 steps, 7 more steps (moving fields, unequal steps, PC lag 5)\n"));
  PetscCall(GridCreate(PETSC_COMM_WORLD, 17, 25, 0.01, 0.016, &g));
  PetscCall(DMCreateLocalVector(g.daf, &F));
  PetscCall(DMCreateGlobalVector(g.da, &pa));
  PetscCall(VecDuplicate(pa, &pb));
  for (size_t k = 0; k < sizeof types / sizeof types[0]; k++) {
    GritCompress A, B;
    PetscReal    t = 0, diff;
    PetscBool    exact;
    char         what[160];
    PetscCall(SetOpt("-compress_ts_type", types[k][0]));
    if (types[k][1]) PetscCall(SetOpt(types[k][1], types[k][2]));
    PetscCall(FillFields(&g, FieldsMoving, 0, F));
    PetscCall(FillScalar(&g, PBump, 0, &K, pa));
    PetscCall(GritCompressCreate(g.daf, g.hx, g.hy, K, 0.9, &A));
    PetscCall(GritCompressCheckpointable(A, &exact, NULL, 0));
    PetscCall(GritCompressInitialize(A, F, 0, pa));
    for (PetscInt n = 1; n <= 19; n++) {
      t += 2e-4 * (1 + 0.1 * (n % 3));
      if (n == 13) { /* the checkpoint is of the state after step 12 (three or more builds); B starts from it */
        PetscCall(SaveState(A, path));
        PetscCall(GritCompressCreate(g.daf, g.hx, g.hy, K, 0.9, &B));
        PetscCall(LoadState(B, path, F));
      }
      PetscCall(FillFields(&g, FieldsMoving, t, F));
      PetscCall(GritCompressStep(A, F, t, pa));
      if (n >= 13) PetscCall(GritCompressStep(B, F, t, pb));
    }
    PetscCall(VecAXPY(pb, -1, pa));
    PetscCall(VecNorm(pb, NORM_INFINITY, &diff));
    PetscCall(PetscSNPrintf(what, sizeof what, "%s%s%s: checkpointable, max |p_restarted - p_running| (Pa), must be 0", types[k][0], types[k][1] ? " " : "", types[k][2] ? types[k][2] : ""));
    PetscCall(Check((PetscBool)(exact && diff == 0), what, diff, 0));
    PetscCall(GritCompressDestroy(&A));
    PetscCall(GritCompressDestroy(&B));
    if (types[k][1]) PetscCall(PetscOptionsClearValue(NULL, types[k][1]));
  }
  for (size_t k = 0; k < sizeof refused / sizeof refused[0]; k++) {
    GritCompress A;
    PetscBool    exact;
    char         why[256], what[400];
    PetscCall(SetOpt("-compress_ts_type", refused[k][0]));
    if (refused[k][1]) PetscCall(SetOpt(refused[k][1], refused[k][2]));
    PetscCall(GritCompressCreate(g.daf, g.hx, g.hy, K, 0.9, &A));
    PetscCall(GritCompressCheckpointable(A, &exact, why, sizeof why));
    PetscCall(PetscSNPrintf(what, sizeof what, "%s %s %s refused for checkpoints (%s)", refused[k][0], refused[k][1] ? refused[k][1] : "", refused[k][2] ? refused[k][2] : "", why));
    PetscCall(Check((PetscBool)!exact, what, (PetscReal)exact, 0));
    PetscCall(GritCompressDestroy(&A));
    if (refused[k][1]) PetscCall(PetscOptionsClearValue(NULL, refused[k][1]));
  }
  PetscCall(VecDestroy(&pa));
  PetscCall(VecDestroy(&pb));
  PetscCall(VecDestroy(&F));
  PetscCall(GridDestroy(&g));
  PetscFunctionReturn(PETSC_SUCCESS);
}

int main(int argc, char **argv)
{
  PetscFunctionBeginUser;
  PetscCall(PetscInitialize(&argc, &argv, NULL, help));
  PetscCall(TightSolvers());
  PetscCall(TestJacobian());
  PetscCall(TestDiffusion());
  PetscCall(TestIncompressibleLimit());
  PetscCall(PetscPrintf(PETSC_COMM_WORLD, "4. fluid mass conservation while the fields change (K_T = 1e5 Pa, p ~ 0.1 K_T, 40 steps)\n"));
  PetscCall(TestMass("bdf2", 1.0));
  PetscCall(TestMass("cn", 0.5));
  PetscCall(TestRanks());
  PetscCall(TestRestart());
  PetscCall(TestFailure());
  PetscCall(PetscPrintf(PETSC_COMM_WORLD, "%s: %" PetscInt_FMT " check(s) failed\n", check_nfail ? "FAIL" : "PASS", check_nfail));
  PetscCall(PetscFinalize());
  return check_nfail ? 1 : 0;
}
