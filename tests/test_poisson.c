static const char help[] = "Verification of the incompressible Darcy pressure solver GritPressure (model.md sections 4, 7; docs/pressure.md):\n"
                           "  1. manufactured solution, coefficient varying 100x, 5 cm x 8 cm cell: 2nd order on 17^2 ... 129^2 nodes\n"
                           "  2. operator: A 1 = 0, symmetry, conservation, superposition and projection of solves\n"
                           "  3. the same solution on the world communicator (1 or 2 ranks) and on a single rank\n"
                           "  4. GAMG, geometric MG and hypre agree; MG refuses grids that do not coarsen; divergence is an error\n"
                           "  5. preconditioner reuse (-pressure_reuse_pc) and warm starts\n"
                           "Options: -poisson_px, -poisson_py: ranks in x and y of the parallel grids (default PETSC_DECIDE)\n";

/* Tolerances (derivations in docs/pressure.md, "Verification"):
 *  - Solver error. For zero-mean p and p*, A (p* - p) = r with r = f - A p, so
 *    ||p - p*||_2 <= ||r||_2 / lambda_2(A). With c_f >= c_min and face lengths >= h/2,
 *    A >= (c_min/2) [(hy/hx) L_x (x) I + (hx/hy) I (x) L_y] (L = path-graph Laplacian,
 *    eigenvalues 4 sin^2(k pi / 2n)), hence
 *       lambda_2 >= (c_min/2) min((hy/hx) 4 sin^2(pi/2Mx), (hx/hy) 4 sin^2(pi/2My)).
 *    Two solutions of the same system differ by at most (||r1|| + ||r2||)/lambda_2 plus
 *    round-off, which we bound by 100 eps (||A||_inf / lambda_2) ||p||_2.
 *  - Round-off of A 1: each row is a sum of <= 9 terms of size <= sum_j |A_ij|:
 *    |(A 1)_i| <= 10 eps ||A||_inf. Symmetry: |x'Ay - y'Ax| <= 2 (N + 5) eps ||x|| ||y|| ||A||_inf
 *    (standard dot-product/mat-vec bounds, ||A||_2 <= ||A||_inf for symmetric A).
 *  - Order: the error is C h^2 + O(h^3) (the O(h) truncation error is confined to the
 *    boundary rows, a layer of width h), so the observed order between h and h/2 is
 *    2 + O(h). The finest pair must lie in [1.8, 2.2] (the brief's 1.8 made symmetric, a
 *    generous window, not derived) and its deviation from 2 must not exceed that of the
 *    coarsest pair + 0.02 (the order converges to 2: the sharper check). The solver error bound
 *    must be below 1 % of the discretisation error on every grid, so it cannot pollute it. */
#include "fluid/pressure.h"
#include "check.h"

typedef struct {
  PetscReal W, H;        /* cell (m) */
  PetscReal P0;          /* pressure amplitude (Pa) */
  PetscReal c0, amp;     /* c = c0 (1 + amp b), b a Gaussian bump (m^2/(Pa s), -) */
  PetscReal xc, yc, s;   /* bump centre and radius (m) */
  PetscInt  px, py;      /* ranks in x, y for the parallel grids */
} Problem;

typedef struct {
  DM        da;
  PetscInt  Mx, My;
  PetscReal hx, hy;
} Grid;


/* exact pressure, g = div(c grad p), coefficient c at (x, y) */
static void Exact(const Problem *pb, PetscReal x, PetscReal y, PetscReal *p, PetscReal *g, PetscReal *c)
{
  const PetscReal kx = PETSC_PI / pb->W, ky = 2 * PETSC_PI / pb->H;
  const PetscReal cx = PetscCosReal(kx * x), sx = PetscSinReal(kx * x), cy = PetscCosReal(ky * y), sy = PetscSinReal(ky * y);
  const PetscReal dx = x - pb->xc, dy = y - pb->yc, s2 = pb->s * pb->s;
  const PetscReal b = PetscExpReal(-(dx * dx + dy * dy) / s2);
  const PetscReal cc = pb->c0 * (1 + pb->amp * b), ccx = pb->c0 * pb->amp * b * (-2 * dx / s2), ccy = pb->c0 * pb->amp * b * (-2 * dy / s2);
  const PetscReal px = -pb->P0 * kx * sx * cy, py = -pb->P0 * ky * cx * sy, lap = -pb->P0 * (kx * kx + ky * ky) * cx * cy;
  if (p) *p = pb->P0 * cx * cy;
  if (g) *g = cc * lap + ccx * px + ccy * py;
  if (c) *c = cc;
}

static PetscErrorCode GridCreate(MPI_Comm comm, const Problem *pb, PetscInt Mx, PetscInt My, DMDAStencilType st, Grid *g)
{
  PetscMPIInt size;
  PetscFunctionBeginUser;
  PetscCallMPI(MPI_Comm_size(comm, &size));
  g->Mx = Mx;
  g->My = My;
  g->hx = pb->W / (Mx - 1);
  g->hy = pb->H / (My - 1);
  PetscCall(DMDACreate2d(comm, DM_BOUNDARY_NONE, DM_BOUNDARY_NONE, st, Mx, My, size > 1 ? pb->px : PETSC_DECIDE, size > 1 ? pb->py : PETSC_DECIDE, 1, 1, NULL, NULL, &g->da));
  PetscCall(DMSetUp(g->da));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* c, exact p and f = -int_CV div(c grad p) (3x3 Gauss on the clipped control volume when
 * quad, else the node value times the control area). Any argument may be NULL. */
static PetscErrorCode GridFill(const Grid *g, const Problem *pb, PetscBool quad, Vec c, Vec f, Vec pe)
{
  PetscScalar   **ca = NULL, **fa = NULL, **pa = NULL;
  PetscInt        xs, ys, xm, ym;
  const PetscReal gx[3] = {-0.7745966692414834, 0, 0.7745966692414834}, gw[3] = {5.0 / 9, 8.0 / 9, 5.0 / 9};
  PetscFunctionBeginUser;
  PetscCall(DMDAGetCorners(g->da, &xs, &ys, NULL, &xm, &ym, NULL));
  if (c) PetscCall(DMDAVecGetArray(g->da, c, &ca));
  if (f) PetscCall(DMDAVecGetArray(g->da, f, &fa));
  if (pe) PetscCall(DMDAVecGetArray(g->da, pe, &pa));
  for (PetscInt j = ys; j < ys + ym; j++) {
    for (PetscInt i = xs; i < xs + xm; i++) {
      const PetscReal x = i * g->hx, y = j * g->hy;
      PetscReal       pv, gv, cv;
      Exact(pb, x, y, &pv, &gv, &cv);
      if (ca) ca[j][i] = cv;
      if (pa) pa[j][i] = pv;
      if (fa) {
        if (quad) {
          const PetscReal x0 = PetscMax(0, x - g->hx / 2), x1 = PetscMin(pb->W, x + g->hx / 2);
          const PetscReal y0 = PetscMax(0, y - g->hy / 2), y1 = PetscMin(pb->H, y + g->hy / 2);
          PetscReal       sum = 0;
          for (PetscInt a = 0; a < 3; a++)
            for (PetscInt b = 0; b < 3; b++) {
              PetscReal gq;
              Exact(pb, 0.5 * (x0 + x1) + 0.5 * (x1 - x0) * gx[a], 0.5 * (y0 + y1) + 0.5 * (y1 - y0) * gx[b], NULL, &gq, NULL);
              sum += gw[a] * gw[b] * gq;
            }
          fa[j][i] = -0.25 * (x1 - x0) * (y1 - y0) * sum;
        } else {
          PetscReal area;
          PetscCall(GritPressureControlArea(g->da, g->hx, g->hy, i, j, &area));
          fa[j][i] = -gv * area;
        }
      }
    }
  }
  if (c) PetscCall(DMDAVecRestoreArray(g->da, c, &ca));
  if (f) PetscCall(DMDAVecRestoreArray(g->da, f, &fa));
  if (pe) PetscCall(DMDAVecRestoreArray(g->da, pe, &pa));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* max and area-weighted L2 norm of p - pe after removing the area-weighted mean of the difference */
static PetscErrorCode ErrorNorms(const Grid *g, Vec p, Vec pe, PetscReal *emax, PetscReal *el2)
{
  Vec                e;
  const PetscScalar *ea;
  PetscInt           xs, ys, xm, ym, k;
  PetscReal          loc[2] = {0, 0}, glob[2], mean, mx = 0, l2 = 0, area;
  PetscFunctionBeginUser;
  PetscCall(VecDuplicate(p, &e));
  PetscCall(VecWAXPY(e, -1.0, pe, p));
  PetscCall(DMDAGetCorners(g->da, &xs, &ys, NULL, &xm, &ym, NULL));
  PetscCall(VecGetArrayRead(e, &ea));
  k = 0;
  for (PetscInt j = ys; j < ys + ym; j++)
    for (PetscInt i = xs; i < xs + xm; i++, k++) {
      PetscCall(GritPressureControlArea(g->da, g->hx, g->hy, i, j, &area));
      loc[0] += PetscRealPart(ea[k]) * area;
      loc[1] += area;
    }
  PetscCallMPI(MPI_Allreduce(loc, glob, 2, MPIU_REAL, MPIU_SUM, PetscObjectComm((PetscObject)g->da)));
  mean = glob[0] / glob[1];
  k    = 0;
  for (PetscInt j = ys; j < ys + ym; j++)
    for (PetscInt i = xs; i < xs + xm; i++, k++) {
      const PetscReal d = PetscRealPart(ea[k]) - mean;
      PetscCall(GritPressureControlArea(g->da, g->hx, g->hy, i, j, &area));
      mx = PetscMax(mx, PetscAbsReal(d));
      l2 += d * d * area;
    }
  PetscCall(VecRestoreArrayRead(e, &ea));
  PetscCallMPI(MPI_Allreduce(&mx, emax, 1, MPIU_REAL, MPIU_MAX, PetscObjectComm((PetscObject)g->da)));
  PetscCallMPI(MPI_Allreduce(&l2, el2, 1, MPIU_REAL, MPIU_SUM, PetscObjectComm((PetscObject)g->da)));
  *el2 = PetscSqrtReal(*el2 / glob[1]); /* RMS over the cell */
  PetscCall(VecDestroy(&e));
  PetscFunctionReturn(PETSC_SUCCESS);
}

static PetscReal Lambda2Bound(const Grid *g, PetscReal cmin)
{
  const PetscReal sx = PetscSinReal(PETSC_PI / (2.0 * g->Mx)), sy = PetscSinReal(PETSC_PI / (2.0 * g->My));
  return 0.5 * cmin * PetscMin(g->hy / g->hx * 4 * sx * sx, g->hx / g->hy * 4 * sy * sy);
}

/* a full solve of the manufactured problem on grid g: returns p (created), residual, bound data */
typedef struct {
  Vec       p, c, f, pe;
  PetscReal rnorm, lambda2, anorm, fnorm;
  PetscInt  its;
} Solution;

static PetscErrorCode SolutionDestroy(Solution *s)
{
  PetscFunctionBeginUser;
  PetscCall(VecDestroy(&s->p));
  PetscCall(VecDestroy(&s->c));
  PetscCall(VecDestroy(&s->f));
  PetscCall(VecDestroy(&s->pe));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* ||A||_inf of the unscaled operator */
static PetscErrorCode OperatorNorm(GritPressure P, PetscReal *anorm)
{
  KSP       ksp;
  Mat       A;
  PetscReal s;
  PetscFunctionBeginUser;
  PetscCall(GritPressureGetKSP(P, &ksp));
  PetscCall(KSPGetOperators(ksp, &A, NULL));
  PetscCall(MatNorm(A, NORM_INFINITY, anorm));
  PetscCall(GritPressureGetScale(P, &s));
  *anorm *= s;
  PetscFunctionReturn(PETSC_SUCCESS);
}

static PetscErrorCode SolveMMS(const Grid *g, const Problem *pb, PetscBool quad, PetscReal rtol, Solution *s)
{
  GritPressure P;
  PetscReal    cmin;
  PetscFunctionBeginUser;
  PetscCall(DMCreateGlobalVector(g->da, &s->p));
  PetscCall(VecDuplicate(s->p, &s->c));
  PetscCall(VecDuplicate(s->p, &s->f));
  PetscCall(VecDuplicate(s->p, &s->pe));
  PetscCall(GridFill(g, pb, quad, s->c, s->f, s->pe));
  PetscCall(GritPressureCreate(g->da, g->hx, g->hy, &P));
  if (rtol > 0) {
    KSP ksp;
    PetscCall(GritPressureGetKSP(P, &ksp));
    PetscCall(KSPSetTolerances(ksp, rtol, PETSC_DEFAULT, PETSC_DEFAULT, PETSC_DEFAULT));
  }
  PetscCall(GritPressureSetCoefficient(P, s->c));
  PetscCall(VecSet(s->p, 0.0));
  PetscCall(GritPressureSolve(P, s->f, s->p));
  PetscCall(GritPressureGetStats(P, &s->its, &s->rnorm, NULL));
  PetscCall(VecMin(s->c, NULL, &cmin));
  s->lambda2 = Lambda2Bound(g, cmin);
  PetscCall(OperatorNorm(P, &s->anorm));
  PetscCall(VecNorm(s->f, NORM_2, &s->fnorm));
  PetscCall(GritPressureDestroy(&P));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* bound on ||p1 - p2||_2 for two zero-mean solutions of the same system */
static PetscReal PairBound(const Solution *a, const Solution *b, PetscReal pnorm)
{
  return (a->rnorm + b->rnorm) / a->lambda2 + 100 * PETSC_MACHINE_EPSILON * (a->anorm / a->lambda2) * pnorm;
}

/* ------------------------------------------------------------------------------------ */
static PetscErrorCode TestMMS(const Problem *pb)
{
  const PetscInt n[4] = {17, 33, 65, 129};
  PetscReal      err[4][4], bnd[4]; /* [grid][quad max, quad L2, nodal max, nodal L2] */
  PetscInt       its[4];
  PetscFunctionBeginUser;
  PetscCall(PetscPrintf(PETSC_COMM_WORLD, "1. Manufactured solution p = %g cos(pi x/W) cos(2 pi y/H) Pa, c = %g (1 + %g exp(-r^2/s^2)) m^2/(Pa s), W x H = %g x %g m\n", (double)pb->P0, (double)pb->c0, (double)pb->amp, (double)pb->W, (double)pb->H));
  for (PetscInt k = 0; k < 4; k++) {
    Grid     g;
    Solution sq = {0}, sn = {0};
    PetscCall(GridCreate(PETSC_COMM_WORLD, pb, n[k], n[k], DMDA_STENCIL_STAR, &g));
    PetscCall(SolveMMS(&g, pb, PETSC_TRUE, 1e-10, &sq));
    PetscCall(SolveMMS(&g, pb, PETSC_FALSE, 1e-10, &sn));
    PetscCall(ErrorNorms(&g, sq.p, sq.pe, &err[k][0], &err[k][1]));
    PetscCall(ErrorNorms(&g, sn.p, sn.pe, &err[k][2], &err[k][3]));
    bnd[k] = PetscMax(sq.rnorm, sn.rnorm) / sq.lambda2;
    its[k] = sq.its;
    PetscCall(SolutionDestroy(&sq));
    PetscCall(SolutionDestroy(&sn));
    PetscCall(DMDestroy(&g.da));
  }
  PetscCall(PetscPrintf(PETSC_COMM_WORLD, "   f = -(3x3 Gauss integral over the control volume)  |  f = -(node value x control area)\n"));
  PetscCall(PetscPrintf(PETSC_COMM_WORLD, "   nodes    its   max err (Pa) order   L2 err (Pa) order |  max err (Pa) order   L2 err (Pa) order | solver err bound (Pa)\n"));
  for (PetscInt k = 0; k < 4; k++) {
    PetscReal o[4] = {0, 0, 0, 0};
    if (k) for (PetscInt q = 0; q < 4; q++) o[q] = PetscLog2Real(err[k - 1][q] / err[k][q]);
    PetscCall(PetscPrintf(PETSC_COMM_WORLD, "   %3" PetscInt_FMT "^2  %5" PetscInt_FMT "   %11.4e %5.3f   %11.4e %5.3f |  %11.4e %5.3f   %11.4e %5.3f | %.2e\n", n[k], its[k], (double)err[k][0], (double)o[0], (double)err[k][1], (double)o[1], (double)err[k][2], (double)o[2], (double)err[k][3], (double)o[3], (double)bnd[k]));
  }
  for (PetscInt q = 0; q < 4; q++) {
    const char     *name[4] = {"max, Gauss f", "L2, Gauss f", "max, nodal f", "L2, nodal f"};
    const PetscReal ofine = PetscLog2Real(err[2][q] / err[3][q]), ocoarse = PetscLog2Real(err[0][q] / err[1][q]);
    char            what[128];
    PetscCall(PetscSNPrintf(what, sizeof(what), "order %s, 65->129, |order - 2|", name[q]));
    PetscCall(Check((PetscBool)(PetscAbsReal(ofine - 2) <= 0.2), what, PetscAbsReal(ofine - 2), 0.2));
    PetscCall(PetscSNPrintf(what, sizeof(what), "order %s converges: |order-2| 65->129 vs 17->33", name[q]));
    PetscCall(Check((PetscBool)(PetscAbsReal(ofine - 2) <= PetscAbsReal(ocoarse - 2) + 0.02), what, PetscAbsReal(ofine - 2), PetscAbsReal(ocoarse - 2) + 0.02));
  }
  for (PetscInt k = 0; k < 4; k++) PetscCall(Check((PetscBool)(bnd[k] <= 0.01 * PetscMin(err[k][0], err[k][2])), "solver error bound / 1% of the max error", bnd[k], 0.01 * PetscMin(err[k][0], err[k][2])));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* ------------------------------------------------------------------------------------ */
/* Two layers, c = c1 left of x = W/2 and c2 right of it (the interface halfway between
 * nodes 19 and 20 of 40), fed by a source at x = 0 and a sink at x = W, q per unit length
 * of edge (f = +-q x face length). The exact continuous p is piecewise linear in x with
 * -c dp/dx = q; across the interface face it drops by q hx / harm(c1, c2). The discrete
 * solution equals it at the nodes (up to a constant) exactly when the face coefficient is
 * the harmonic mean: any other average fails by a factor (c1+c2)^2/(4 c1 c2) = 25.5 there. */
static PetscErrorCode TestLayered(const Problem *pb)
{
  Grid           g;
  GritPressure   P;
  Vec            c, f, p, pe;
  PetscScalar  **ca, **fa, **pa;
  PetscInt       xs, ys, xm, ym;
  const PetscInt Mx = 40, My = 31;
  PetscReal      c1 = pb->c0, c2 = 100 * pb->c0, q = 1e-7, r, lam, d, pn, anorm, s;
  PetscFunctionBeginUser;
  PetscCall(GridCreate(PETSC_COMM_WORLD, pb, Mx, My, DMDA_STENCIL_STAR, &g));
  PetscCall(DMCreateGlobalVector(g.da, &c));
  PetscCall(VecDuplicate(c, &f));
  PetscCall(VecDuplicate(c, &p));
  PetscCall(VecDuplicate(c, &pe));
  PetscCall(DMDAGetCorners(g.da, &xs, &ys, NULL, &xm, &ym, NULL));
  PetscCall(DMDAVecGetArray(g.da, c, &ca));
  PetscCall(DMDAVecGetArray(g.da, f, &fa));
  PetscCall(DMDAVecGetArray(g.da, pe, &pa));
  for (PetscInt j = ys; j < ys + ym; j++)
    for (PetscInt i = xs; i < xs + xm; i++) {
      const PetscReal x = i * g.hx, xi = 0.5 * pb->W, len = g.hy * ((j == 0 || j == My - 1) ? 0.5 : 1.0);
      ca[j][i] = i < Mx / 2 ? c1 : c2;
      fa[j][i] = i == 0 ? q * len : (i == Mx - 1 ? -q * len : 0);
      pa[j][i] = x < xi ? -q * x / c1 : -q * xi / c1 - q * (x - xi) / c2;
    }
  PetscCall(DMDAVecRestoreArray(g.da, c, &ca));
  PetscCall(DMDAVecRestoreArray(g.da, f, &fa));
  PetscCall(DMDAVecRestoreArray(g.da, pe, &pa));
  PetscCall(VecSum(pe, &s));
  PetscCall(VecShift(pe, -s / (Mx * My)));
  PetscCall(GritPressureCreate(g.da, g.hx, g.hy, &P));
  PetscCall(GritPressureSetCoefficient(P, c));
  PetscCall(VecSet(p, 0));
  PetscCall(GritPressureSolve(P, f, p));
  PetscCall(GritPressureGetStats(P, NULL, &r, NULL));
  PetscCall(OperatorNorm(P, &anorm));
  lam = Lambda2Bound(&g, c1);
  PetscCall(VecNorm(pe, NORM_2, &pn));
  PetscCall(VecAXPY(p, -1.0, pe));
  PetscCall(VecNorm(p, NORM_2, &d));
  PetscCall(PetscPrintf(PETSC_COMM_WORLD, "   layered medium c2/c1 = 100: ||p - p_exact||_2 / ||p_exact||_2 = %.2e\n", (double)(d / pn)));
  PetscCall(Check((PetscBool)(d <= r / lam + 100 * PETSC_MACHINE_EPSILON * anorm / lam * pn), "layered medium: ||p - p_exact||_2 at the nodes (Pa)", d, r / lam + 100 * PETSC_MACHINE_EPSILON * anorm / lam * pn));
  PetscCall(GritPressureDestroy(&P));
  PetscCall(VecDestroy(&c));
  PetscCall(VecDestroy(&f));
  PetscCall(VecDestroy(&p));
  PetscCall(VecDestroy(&pe));
  PetscCall(DMDestroy(&g.da));
  PetscFunctionReturn(PETSC_SUCCESS);
}

static PetscErrorCode TestOperator(const Problem *pb)
{
  Grid         g;
  GritPressure P;
  Vec          c, one, Ap, x, y, Ax, Ay, f1, f2, f12, p1, p2, p12, t;
  PetscRandom  rnd;
  KSP          ksp;
  Mat          A;
  PetscBool    sym;
  PetscReal    anorm, nrm, xAy, yAx, xn, yn, lam, cmin, r1, r2, r12, s, pn;
  PetscInt     N;
  PetscFunctionBeginUser;
  PetscCall(PetscPrintf(PETSC_COMM_WORLD, "2. Operator properties (41 x 57 nodes, BOX-stencil DM from the caller)\n"));
  PetscCall(GridCreate(PETSC_COMM_WORLD, pb, 41, 57, DMDA_STENCIL_BOX, &g));
  PetscCall(DMCreateGlobalVector(g.da, &c));
  PetscCall(VecGetSize(c, &N));
  PetscCall(GridFill(&g, pb, PETSC_TRUE, c, NULL, NULL));
  PetscCall(GritPressureCreate(g.da, g.hx, g.hy, &P));
  PetscCall(GritPressureSetCoefficient(P, c));
  PetscCall(OperatorNorm(P, &anorm));
  PetscCall(VecMin(c, NULL, &cmin));
  lam = Lambda2Bound(&g, cmin);
  PetscCall(VecDuplicate(c, &one));
  PetscCall(VecDuplicate(c, &Ap));
  PetscCall(VecSet(one, 1.0));
  PetscCall(GritPressureApplyOperator(P, one, Ap));
  PetscCall(VecNorm(Ap, NORM_INFINITY, &nrm));
  PetscCall(Check((PetscBool)(nrm <= 10 * PETSC_MACHINE_EPSILON * anorm), "||A 1||_inf (m^2/s)", nrm, 10 * PETSC_MACHINE_EPSILON * anorm));

  PetscCall(GritPressureGetKSP(P, &ksp));
  PetscCall(KSPGetOperators(ksp, &A, NULL));
  PetscCall(MatIsSymmetric(A, 0.0, &sym));
  PetscCall(Check(sym, "MatIsSymmetric(A, tol 0): 1 = bitwise symmetric", (PetscReal)sym, 1));

  PetscCall(PetscRandomCreate(PETSC_COMM_WORLD, &rnd));
  PetscCall(PetscRandomSetInterval(rnd, -1.0, 1.0));
  PetscCall(PetscRandomSetFromOptions(rnd));
  PetscCall(VecDuplicate(c, &x));
  PetscCall(VecDuplicate(c, &y));
  PetscCall(VecDuplicate(c, &Ax));
  PetscCall(VecDuplicate(c, &Ay));
  PetscCall(VecSetRandom(x, rnd));
  PetscCall(VecSetRandom(y, rnd));
  PetscCall(GritPressureApplyOperator(P, x, Ax));
  PetscCall(GritPressureApplyOperator(P, y, Ay));
  PetscCall(VecDot(x, Ay, &xAy));
  PetscCall(VecDot(y, Ax, &yAx));
  PetscCall(VecNorm(x, NORM_2, &xn));
  PetscCall(VecNorm(y, NORM_2, &yn));
  PetscCall(Check((PetscBool)(PetscAbsReal(xAy - yAx) <= 2 * (N + 5) * PETSC_MACHINE_EPSILON * xn * yn * anorm), "|x'Ay - y'Ax| random x, y", PetscAbsReal(xAy - yAx), 2 * (N + 5) * PETSC_MACHINE_EPSILON * xn * yn * anorm));
  /* conservation: the fluxes cancel in the sum over the cell, sum_i (A x)_i = 0 */
  PetscCall(VecSum(Ax, &s));
  PetscCall(VecNorm(x, NORM_INFINITY, &xn));
  PetscCall(Check((PetscBool)(PetscAbsReal(s) <= (N + 10) * PETSC_MACHINE_EPSILON * N * anorm * xn), "|sum_i (A x)_i| (conservation)", PetscAbsReal(s), (N + 10) * PETSC_MACHINE_EPSILON * N * anorm * xn));

  /* superposition of compatible solves: p(f1) + p(f2) = p(f1 + f2) */
  PetscCall(VecDuplicate(c, &f1));
  PetscCall(VecDuplicate(c, &f2));
  PetscCall(VecDuplicate(c, &f12));
  PetscCall(VecDuplicate(c, &p1));
  PetscCall(VecDuplicate(c, &p2));
  PetscCall(VecDuplicate(c, &p12));
  PetscCall(VecDuplicate(c, &t));
  PetscCall(GridFill(&g, pb, PETSC_TRUE, NULL, f1, NULL));
  PetscCall(VecSetRandom(f2, rnd));
  PetscCall(VecScale(f2, 0.3 * pb->c0 * pb->P0)); /* rough rhs of the size of f1 */
  PetscCall(VecSum(f2, &s));
  PetscCall(VecShift(f2, -s / N)); /* compatible */
  PetscCall(VecWAXPY(f12, 1.0, f1, f2));
  PetscCall(VecSet(p1, 0));
  PetscCall(VecSet(p2, 0));
  PetscCall(VecSet(p12, 1000.0)); /* warm start with a constant offset: the result must still have zero mean */
  PetscCall(GritPressureSolve(P, f1, p1));
  PetscCall(GritPressureGetStats(P, NULL, &r1, NULL));
  PetscCall(GritPressureSolve(P, f2, p2));
  PetscCall(GritPressureGetStats(P, NULL, &r2, NULL));
  PetscCall(GritPressureSolve(P, f12, p12));
  PetscCall(GritPressureGetStats(P, NULL, &r12, NULL));
  PetscCall(VecWAXPY(t, 1.0, p1, p2));
  PetscCall(VecAXPY(t, -1.0, p12));
  PetscCall(VecNorm(t, NORM_2, &nrm));
  PetscCall(VecNorm(p12, NORM_2, &pn));
  PetscCall(Check((PetscBool)(nrm <= (r1 + r2 + r12) / lam + 300 * PETSC_MACHINE_EPSILON * anorm / lam * pn), "||p(f1)+p(f2)-p(f1+f2)||_2 (Pa)", nrm, (r1 + r2 + r12) / lam + 300 * PETSC_MACHINE_EPSILON * anorm / lam * pn));
  /* zero mean of the solution */
  PetscCall(VecSum(p12, &s));
  PetscCall(VecNorm(p12, NORM_INFINITY, &xn));
  PetscCall(Check((PetscBool)(PetscAbsReal(s / N) <= (N + 2) * PETSC_MACHINE_EPSILON * xn), "|mean p| after a start with mean 1000 Pa (Pa)", PetscAbsReal(s / N), (N + 2) * PETSC_MACHINE_EPSILON * xn));
  /* an incompatible rhs (f1 + constant) is projected: same solution as for f1 */
  PetscCall(VecCopy(f1, f12));
  PetscCall(VecNorm(f1, NORM_INFINITY, &s));
  PetscCall(VecShift(f12, 0.05 * s));
  PetscCall(VecSet(p12, 0));
  PetscCall(GritPressureSolve(P, f12, p12));
  PetscCall(GritPressureGetStats(P, NULL, &r12, NULL));
  PetscCall(VecWAXPY(t, -1.0, p1, p12));
  PetscCall(VecNorm(t, NORM_2, &nrm));
  PetscCall(Check((PetscBool)(nrm <= (r1 + r12) / lam + 200 * PETSC_MACHINE_EPSILON * anorm / lam * pn), "||p(f1 + const) - p(f1)||_2 (Pa)", nrm, (r1 + r12) / lam + 200 * PETSC_MACHINE_EPSILON * anorm / lam * pn));

  PetscCall(PetscRandomDestroy(&rnd));
  PetscCall(TestLayered(pb));
  PetscCall(VecDestroy(&c));
  PetscCall(VecDestroy(&one));
  PetscCall(VecDestroy(&Ap));
  PetscCall(VecDestroy(&x));
  PetscCall(VecDestroy(&y));
  PetscCall(VecDestroy(&Ax));
  PetscCall(VecDestroy(&Ay));
  PetscCall(VecDestroy(&f1));
  PetscCall(VecDestroy(&f2));
  PetscCall(VecDestroy(&f12));
  PetscCall(VecDestroy(&p1));
  PetscCall(VecDestroy(&p2));
  PetscCall(VecDestroy(&p12));
  PetscCall(VecDestroy(&t));
  PetscCall(GritPressureDestroy(&P));
  PetscCall(DMDestroy(&g.da));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* ------------------------------------------------------------------------------------ */
/* all values of p in natural ordering, on every rank */
static PetscErrorCode GatherNatural(DM da, Vec p, Vec *all)
{
  Vec        nat;
  VecScatter sc;
  PetscFunctionBeginUser;
  PetscCall(DMDACreateNaturalVector(da, &nat));
  PetscCall(DMDAGlobalToNaturalBegin(da, p, INSERT_VALUES, nat));
  PetscCall(DMDAGlobalToNaturalEnd(da, p, INSERT_VALUES, nat));
  PetscCall(VecScatterCreateToAll(nat, &sc, all));
  PetscCall(VecScatterBegin(sc, nat, *all, INSERT_VALUES, SCATTER_FORWARD));
  PetscCall(VecScatterEnd(sc, nat, *all, INSERT_VALUES, SCATTER_FORWARD));
  PetscCall(VecScatterDestroy(&sc));
  PetscCall(VecDestroy(&nat));
  PetscFunctionReturn(PETSC_SUCCESS);
}

static PetscErrorCode TestRanks(const Problem *pb)
{
  Grid        gw, gs;
  Solution    sw = {0}, ss = {0};
  Vec         all;
  PetscMPIInt size;
  PetscReal   d, pn, bound, dmax;
  PetscFunctionBeginUser;
  PetscCallMPI(MPI_Comm_size(PETSC_COMM_WORLD, &size));
  PetscCall(PetscPrintf(PETSC_COMM_WORLD, "3. Same solution on %d rank(s) and on 1 rank (65 x 97 nodes, manufactured problem)\n", size));
  PetscCall(GridCreate(PETSC_COMM_WORLD, pb, 65, 97, DMDA_STENCIL_STAR, &gw));
  PetscCall(GridCreate(PETSC_COMM_SELF, pb, 65, 97, DMDA_STENCIL_STAR, &gs));
  PetscCall(SolveMMS(&gw, pb, PETSC_TRUE, 0, &sw));
  PetscCall(SolveMMS(&gs, pb, PETSC_TRUE, 0, &ss));
  PetscCall(GatherNatural(gw.da, sw.p, &all));
  PetscCall(VecNorm(ss.p, NORM_2, &pn));
  PetscCall(VecAXPY(all, -1.0, ss.p));
  PetscCall(VecNorm(all, NORM_2, &d));
  bound = PairBound(&sw, &ss, pn);
  /* every rank compared its own copy: take the worst */
  PetscCallMPI(MPI_Allreduce(&d, &dmax, 1, MPIU_REAL, MPIU_MAX, PETSC_COMM_WORLD));
  PetscCall(PetscPrintf(PETSC_COMM_WORLD, "   world: %" PetscInt_FMT " its, ||r|| %.3e; self: %" PetscInt_FMT " its, ||r|| %.3e; ||p||_2 %.4e Pa\n", sw.its, (double)sw.rnorm, ss.its, (double)ss.rnorm, (double)pn));
  PetscCall(Check((PetscBool)(dmax <= bound), "||p_world - p_self||_2 (Pa)", dmax, bound));
  PetscCall(Check((PetscBool)(bound <= 1e-4 * pn), "the bound is meaningful: bound / ||p||", bound / pn, 1e-4));
  PetscCall(VecDestroy(&all));
  PetscCall(SolutionDestroy(&sw));
  PetscCall(SolutionDestroy(&ss));
  PetscCall(DMDestroy(&gw.da));
  PetscCall(DMDestroy(&gs.da));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* ------------------------------------------------------------------------------------ */
/* run fn with the options string set, then remove those options */
static PetscErrorCode SetOpts(const char *opts)
{
  PetscFunctionBeginUser;
  PetscCall(PetscOptionsInsertString(NULL, opts));
  PetscFunctionReturn(PETSC_SUCCESS);
}
static PetscErrorCode ClearOpts(void)
{
  const char *names[] = {"-pressure_pc_type", "-pressure_pc_mg_levels", "-pressure_pc_mg_galerkin", "-pressure_ksp_max_it", "-pressure_reuse_pc", "-pressure_warm_start"};
  PetscFunctionBeginUser;
  for (size_t k = 0; k < sizeof(names) / sizeof(names[0]); k++) PetscCall(PetscOptionsClearValue(NULL, names[k]));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* expect GritPressureCreate (or, if solve, the first solve) to fail with code want */
static PetscErrorCode ExpectError(const Problem *pb, PetscInt Mx, PetscInt My, const char *opts, PetscBool solve, PetscErrorCode want, const char *what)
{
  Grid           g;
  GritPressure   P = NULL;
  Vec            c = NULL, f = NULL, p = NULL;
  PetscErrorCode ierr;
  PetscFunctionBeginUser;
  PetscCall(GridCreate(PETSC_COMM_WORLD, pb, Mx, My, DMDA_STENCIL_STAR, &g));
  PetscCall(SetOpts(opts));
  if (solve) {
    PetscCall(DMCreateGlobalVector(g.da, &c));
    PetscCall(VecDuplicate(c, &f));
    PetscCall(VecDuplicate(c, &p));
    PetscCall(GridFill(&g, pb, PETSC_TRUE, c, f, NULL));
    PetscCall(VecSet(p, 0));
    PetscCall(GritPressureCreate(g.da, g.hx, g.hy, &P));
    PetscCall(GritPressureSetCoefficient(P, c));
  }
  PetscCall(PetscPushErrorHandler(PetscReturnErrorHandler, NULL));
  if (solve) ierr = GritPressureSolve(P, f, p);
  else ierr = GritPressureCreate(g.da, g.hx, g.hy, &P);
  PetscCall(PetscPopErrorHandler());
  PetscCall(ClearOpts());
  PetscCall(Check((PetscBool)(ierr == want), what, (PetscReal)ierr, (PetscReal)want));
  if (solve || !ierr) PetscCall(GritPressureDestroy(&P)); /* objects of a failed create are leaked */
  PetscCall(VecDestroy(&c));
  PetscCall(VecDestroy(&f));
  PetscCall(VecDestroy(&p));
  PetscCall(DMDestroy(&g.da));
  PetscFunctionReturn(PETSC_SUCCESS);
}

static PetscErrorCode TestPreconditioners(const Problem *pb)
{
  const char *pcs[3] = {"gamg", "mg", "hypre"};
  Grid        g;
  Solution    s[3] = {{0}};
  PetscReal   pn;
  PetscFunctionBeginUser;
  PetscCall(PetscPrintf(PETSC_COMM_WORLD, "4. GAMG, geometric MG and hypre on 65 x 97 nodes (2^k + 1 nodes, so geometric MG coarsens)\n"));
  PetscCall(GridCreate(PETSC_COMM_WORLD, pb, 65, 97, DMDA_STENCIL_STAR, &g));
  for (PetscInt k = 0; k < 3; k++) {
    char opts[64];
    PetscCall(PetscSNPrintf(opts, sizeof(opts), "-pressure_pc_type %s", pcs[k]));
    PetscCall(SetOpts(opts));
    PetscCall(SolveMMS(&g, pb, PETSC_TRUE, 0, &s[k]));
    PetscCall(ClearOpts());
    PetscCall(PetscPrintf(PETSC_COMM_WORLD, "   %-6s %3" PetscInt_FMT " its, ||f - A p|| = %.3e m^2/s (||f|| = %.3e)\n", pcs[k], s[k].its, (double)s[k].rnorm, (double)s[k].fnorm));
    {
      char what[96];
      /* rtol 1e-8 on the recursive residual; the true one may drift by O(its eps ||A|| ||p||) */
      PetscCall(VecNorm(s[k].p, NORM_2, &pn));
      PetscCall(PetscSNPrintf(what, sizeof(what), "%s: true residual ||f - A p|| (m^2/s)", pcs[k]));
      PetscCall(Check((PetscBool)(s[k].rnorm <= 1e-8 * s[k].fnorm + 10 * (s[k].its + 1) * PETSC_MACHINE_EPSILON * s[k].anorm * pn), what, s[k].rnorm, 1e-8 * s[k].fnorm + 10 * (s[k].its + 1) * PETSC_MACHINE_EPSILON * s[k].anorm * pn));
    }
  }
  for (PetscInt k = 1; k < 3; k++) {
    Vec       t;
    PetscReal d, bound;
    char      what[64];
    PetscCall(VecDuplicate(s[0].p, &t));
    PetscCall(VecWAXPY(t, -1.0, s[0].p, s[k].p));
    PetscCall(VecNorm(t, NORM_2, &d));
    PetscCall(VecNorm(s[0].p, NORM_2, &pn));
    bound = PairBound(&s[0], &s[k], pn);
    PetscCall(PetscSNPrintf(what, sizeof(what), "||p_%s - p_gamg||_2 (Pa)", pcs[k]));
    PetscCall(Check((PetscBool)(d <= bound), what, d, bound));
    PetscCall(VecDestroy(&t));
  }
  for (PetscInt k = 0; k < 3; k++) PetscCall(SolutionDestroy(&s[k]));
  PetscCall(DMDestroy(&g.da));

  /* automatic MG levels: 145 x 225 halves 4 times -> 5 levels, coarse 10 x 15 */
  {
    GritPressure P;
    KSP          ksp;
    PC           pc;
    PetscInt     L;
    PetscCall(GridCreate(PETSC_COMM_WORLD, pb, 145, 225, DMDA_STENCIL_STAR, &g));
    PetscCall(SetOpts("-pressure_pc_type mg"));
    PetscCall(GritPressureCreate(g.da, g.hx, g.hy, &P));
    PetscCall(ClearOpts());
    PetscCall(GritPressureGetKSP(P, &ksp));
    PetscCall(KSPGetPC(ksp, &pc));
    PetscCall(PCMGGetLevels(pc, &L));
    PetscCall(Check((PetscBool)(L == 5), "automatic MG levels on 145 x 225", (PetscReal)L, 5));
    PetscCall(GritPressureDestroy(&P));
    PetscCall(DMDestroy(&g.da));
  }
  PetscCall(ExpectError(pb, 66, 66, "-pressure_pc_type mg -pressure_pc_mg_levels 3", PETSC_FALSE, PETSC_ERR_ARG_INCOMP, "MG with 3 levels on 66 x 66 refused (error code)"));
  PetscCall(ExpectError(pb, 143, 229, "-pressure_pc_type mg", PETSC_FALSE, PETSC_ERR_ARG_INCOMP, "MG, automatic levels on 143 x 229 refused (error code)"));
  PetscCall(ExpectError(pb, 65, 65, "-pressure_pc_type mg -pressure_pc_mg_galerkin none", PETSC_FALSE, PETSC_ERR_ARG_INCOMP, "MG without Galerkin coarse operators refused"));
  PetscCall(ExpectError(pb, 33, 33, "-pressure_ksp_max_it 2", PETSC_TRUE, PETSC_ERR_NOT_CONVERGED, "solve stopped after 2 its is an error"));
  PetscCall(ExpectError(pb, 33, 33, "-pressure_reuse_pc 0", PETSC_FALSE, PETSC_ERR_ARG_OUTOFRANGE, "-pressure_reuse_pc 0 refused"));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* ------------------------------------------------------------------------------------ */
/* c and f changed by ~1 % (smooth, non-uniform) at update k */
static PetscErrorCode Perturb(const Grid *g, PetscReal eps, Vec c0, Vec f0, Vec c, Vec f)
{
  PetscScalar **ca, **fa;
  PetscInt      xs, ys, xm, ym;
  PetscReal     s;
  PetscInt      N;
  PetscFunctionBeginUser;
  PetscCall(VecCopy(c0, c));
  PetscCall(VecCopy(f0, f));
  PetscCall(DMDAGetCorners(g->da, &xs, &ys, NULL, &xm, &ym, NULL));
  PetscCall(DMDAVecGetArray(g->da, c, &ca));
  PetscCall(DMDAVecGetArray(g->da, f, &fa));
  for (PetscInt j = ys; j < ys + ym; j++)
    for (PetscInt i = xs; i < xs + xm; i++) {
      const PetscReal x = (PetscReal)i / (g->Mx - 1), y = (PetscReal)j / (g->My - 1);
      ca[j][i] *= 1 + eps * PetscSinReal(3 * x + 5 * y);
      fa[j][i] *= 1 + eps * PetscCosReal(4 * x - 2 * y);
    }
  PetscCall(DMDAVecRestoreArray(g->da, c, &ca));
  PetscCall(DMDAVecRestoreArray(g->da, f, &fa));
  PetscCall(VecSum(f, &s));
  PetscCall(VecGetSize(f, &N));
  PetscCall(VecShift(f, -s / N));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* identity of the coarsest-level operator of the multigrid hierarchy (geometric MG by default, GAMG on grids that do not coarsen): changes iff the PC is rebuilt */
typedef struct {
  PetscObjectId id;
  PetscReal     norm; /* Frobenius norm: bitwise equal iff the operator was not recomputed */
} Stamp;

static PetscErrorCode CoarseOperatorStamp(GritPressure P, Stamp *st)
{
  KSP      ksp, kc;
  PC       pc;
  Mat      Ac;
  PetscFunctionBeginUser;
  PetscCall(GritPressureGetKSP(P, &ksp));
  PetscCall(KSPGetPC(ksp, &pc));
  PetscCall(PCMGGetSmoother(pc, 0, &kc));
  PetscCall(KSPGetOperators(kc, &Ac, NULL));
  PetscCall(PetscObjectGetId((PetscObject)Ac, &st->id));
  PetscCall(MatNorm(Ac, NORM_FROBENIUS, &st->norm));
  PetscFunctionReturn(PETSC_SUCCESS);
}

static PetscErrorCode TestReuse(const Problem *pb)
{
  Grid         g;
  GritPressure P, Q;
  Vec          c0, f0, c, f, p, q;
  PetscInt     ns[6], its_warm, its_cold, its, want[6] = {1, 1, 1, 2, 2, 2};
  PetscReal    r, rq, cmin, lam, d, pn, anorm;
  PetscBool    ok = PETSC_TRUE, rebuilt[6] = {PETSC_FALSE};
  Stamp        stamp[6];
  PetscFunctionBeginUser;
  PetscCall(PetscPrintf(PETSC_COMM_WORLD, "5. Preconditioner reuse (-pressure_reuse_pc 3) and warm start (65 x 97 nodes, 1 %% changes)\n"));
  PetscCall(GridCreate(PETSC_COMM_WORLD, pb, 65, 97, DMDA_STENCIL_STAR, &g));
  PetscCall(DMCreateGlobalVector(g.da, &c0));
  PetscCall(VecDuplicate(c0, &f0));
  PetscCall(VecDuplicate(c0, &c));
  PetscCall(VecDuplicate(c0, &f));
  PetscCall(VecDuplicate(c0, &p));
  PetscCall(VecDuplicate(c0, &q));
  PetscCall(GridFill(&g, pb, PETSC_TRUE, c0, f0, NULL));
  PetscCall(SetOpts("-pressure_reuse_pc 3"));
  PetscCall(GritPressureCreate(g.da, g.hx, g.hy, &P));
  PetscCall(ClearOpts());
  PetscCall(VecSet(p, 0));
  PetscCall(GritPressureSetCoefficient(P, c0));
  PetscCall(GritPressureSolve(P, f0, p));
  PetscCall(GritPressureGetStats(P, &its_cold, NULL, &ns[0]));
  PetscCall(CoarseOperatorStamp(P, &stamp[0]));
  for (PetscInt k = 1; k < 6; k++) {
    PetscCall(Perturb(&g, 0.01 * k, c0, f0, c, f));
    PetscCall(GritPressureSetCoefficient(P, c));
    PetscCall(GritPressureSolve(P, f, p));
    PetscCall(GritPressureGetStats(P, &its, &r, &ns[k]));
    PetscCall(CoarseOperatorStamp(P, &stamp[k]));
    rebuilt[k] = (PetscBool)(stamp[k].id != stamp[k - 1].id || stamp[k].norm != stamp[k - 1].norm);
    PetscCall(PetscPrintf(PETSC_COMM_WORLD, "   update %" PetscInt_FMT ": %" PetscInt_FMT " its (warm), preconditioner builds %" PetscInt_FMT ", coarsest multigrid operator %s\n", k, its, ns[k], rebuilt[k] ? "rebuilt" : "unchanged"));
  }
  for (PetscInt k = 0; k < 6; k++) ok = (PetscBool)(ok && ns[k] == want[k]);
  PetscCall(Check(ok, "builds after updates 0..5 are 1 1 1 2 2 2: last count", (PetscReal)ns[5], (PetscReal)want[5]));
  /* independent of our counter: the coarsest operator of the hierarchy changes only at update 3 */
  ok = PETSC_TRUE;
  for (PetscInt k = 1; k < 6; k++) ok = (PetscBool)(ok && rebuilt[k] == (PetscBool)(k == 3));
  PetscCall(Check(ok, "coarse operator rebuilt exactly at update 3 (1 = yes)", (PetscReal)ok, 1));
  /* the reused-PC solution of the last update equals a fresh cold solve */
  PetscCall(SetOpts("-pressure_warm_start 0"));
  PetscCall(GritPressureCreate(g.da, g.hx, g.hy, &Q));
  PetscCall(ClearOpts());
  PetscCall(GritPressureSetCoefficient(Q, c));
  PetscCall(VecSet(q, 1e6)); /* garbage that must be ignored */
  PetscCall(GritPressureSolve(Q, f, q));
  PetscCall(GritPressureGetStats(Q, &its_cold, &rq, NULL));
  PetscCall(VecMin(c, NULL, &cmin));
  lam = Lambda2Bound(&g, cmin);
  PetscCall(OperatorNorm(P, &anorm));
  PetscCall(VecNorm(q, NORM_2, &pn));
  PetscCall(VecAXPY(q, -1.0, p));
  PetscCall(VecNorm(q, NORM_2, &d));
  PetscCall(Check((PetscBool)(d <= (r + rq) / lam + 100 * PETSC_MACHINE_EPSILON * anorm / lam * pn), "||p(reused PC, warm) - p(fresh, cold)||_2 (Pa)", d, (r + rq) / lam + 100 * PETSC_MACHINE_EPSILON * anorm / lam * pn));
  /* warm start from the previous solution after a 1 % change vs cold start, same PC */
  PetscCall(Perturb(&g, 0.01, c, f, c0, f0)); /* c0, f0 := a further 1 % change */
  PetscCall(GritPressureSetCoefficient(Q, c0));
  PetscCall(VecSet(q, 0));
  PetscCall(GritPressureSolve(Q, f0, q));
  PetscCall(GritPressureGetStats(Q, &its_cold, NULL, NULL));
  PetscCall(GritPressureSetCoefficient(P, c0));
  PetscCall(GritPressureSolve(P, f0, p)); /* p holds the solution before the change */
  PetscCall(GritPressureGetStats(P, &its_warm, NULL, NULL));
  PetscCall(PetscPrintf(PETSC_COMM_WORLD, "   after a further 1 %% change: warm start %" PetscInt_FMT " its, cold start %" PetscInt_FMT " its\n", its_warm, its_cold));
  PetscCall(Check((PetscBool)(its_warm < its_cold), "warm-start iterations < cold-start iterations", (PetscReal)its_warm, (PetscReal)its_cold));
  PetscCall(GritPressureDestroy(&P));
  PetscCall(GritPressureDestroy(&Q));
  PetscCall(VecDestroy(&c0));
  PetscCall(VecDestroy(&f0));
  PetscCall(VecDestroy(&c));
  PetscCall(VecDestroy(&f));
  PetscCall(VecDestroy(&p));
  PetscCall(VecDestroy(&q));
  PetscCall(DMDestroy(&g.da));
  PetscFunctionReturn(PETSC_SUCCESS);
}

int main(int argc, char **argv)
{
  Problem pb;
  PetscFunctionBeginUser;
  PetscCall(PetscInitialize(&argc, &argv, NULL, help));
  pb.W   = 0.05;
  pb.H   = 0.08;
  pb.P0  = 100;
  pb.c0  = 1e-9;
  pb.amp = 99;
  pb.xc  = 0.6 * pb.W;
  pb.yc  = 0.4 * pb.H;
  pb.s   = 0.012;
  pb.px  = PETSC_DECIDE;
  pb.py  = PETSC_DECIDE;
  PetscOptionsBegin(PETSC_COMM_WORLD, "poisson_", "test_poisson options", "");
  PetscCall(PetscOptionsInt("-px", "Ranks in x of the parallel grids (ranks)", "", pb.px, &pb.px, NULL));
  PetscCall(PetscOptionsInt("-py", "Ranks in y of the parallel grids (ranks)", "", pb.py, &pb.py, NULL));
  PetscOptionsEnd();
  PetscCall(TestMMS(&pb));
  PetscCall(TestOperator(&pb));
  PetscCall(TestRanks(&pb));
  PetscCall(TestPreconditioners(&pb));
  PetscCall(TestReuse(&pb));
  PetscCall(PetscPrintf(PETSC_COMM_WORLD, "test_poisson: %" PetscInt_FMT " failure(s)\n", check_nfail));
  PetscCheck(check_nfail == 0, PETSC_COMM_WORLD, PETSC_ERR_PLIB, "test_poisson: %" PetscInt_FMT " check(s) failed", check_nfail);
  PetscCall(PetscFinalize());
  return 0;
}
