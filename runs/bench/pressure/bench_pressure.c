static const char help[] = "Benchmark of the Darcy pressure solve (GritPressure) on a Carman-Kozeny coefficient\n"
                           "with granular Rayleigh-Taylor fingers (c varies ~150x), in the form of\n"
                           "shared/bench/baselines.md: set-up, cold solve, warm solve after a 1 % change with the\n"
                           "preconditioner reused and rebuilt; times in s and in work units (WU = one MatMult on\n"
                           "the same grid, measured in the same run). Driven by run.sh.\n"
                           "Options: -bench_mx, -bench_my (nodes), -bench_width, -bench_height (m), -bench_reps,\n"
                           "-bench_change (-), and every -pressure_ option.\n";

#include "fluid/pressure.h"

typedef struct {
  PetscReal W, H;    /* cell (m) */
  PetscReal a, K;    /* grain radius (m), Carman-Kozeny constant (-) */
  PetscReal mu;      /* viscosity (Pa s) */
  PetscReal rs_lo, rs_hi; /* solid fraction in the dilute and the dense zones (-) */
  PetscReal U;       /* grain speed in the dense zone (m/s) */
} Scene;

/* 3-D solid fraction: a dense layer above a fingered interface, dilute below */
static PetscReal SolidFraction(const Scene *sc, PetscReal x, PetscReal y)
{
  const PetscReal X = x / sc->W, yi = sc->H * (0.45 + 0.10 * PetscSinReal(2 * PETSC_PI * 3 * X) + 0.04 * PetscSinReal(2 * PETSC_PI * 7 * X + 1.0));
  const PetscReal dense = 0.5 * (1 + PetscTanhReal((y - yi) / 1.0e-3));
  const PetscReal grain = 1 + 0.05 * PetscSinReal(2 * PETSC_PI * 23 * X) * PetscSinReal(2 * PETSC_PI * 37 * y / sc->H); /* packing texture */
  return PetscMin(sc->rs_hi, PetscMax(sc->rs_lo, (sc->rs_lo + (sc->rs_hi - sc->rs_lo) * dense) * grain));
}

/* c = kappa/mu (Carman-Kozeny, model.md section 3) and the grain velocity at the nodes,
 * f = -(net outflow of u through the control volume faces), u at faces = mean of the nodes.
 * eps, phase: a smooth relative change of c and u (the "1 % change" of a warm solve). */
static PetscErrorCode Fields(DM da, const Scene *sc, PetscReal hx, PetscReal hy, PetscReal eps, Vec c, Vec f)
{
  Vec           ul, vl, ug, vg;
  PetscScalar **ca, **fa, **ua, **va;
  PetscInt      xs, ys, xm, ym, Mx, My;
  PetscFunctionBeginUser;
  PetscCall(DMDAGetInfo(da, NULL, &Mx, &My, NULL, NULL, NULL, NULL, NULL, NULL, NULL, NULL, NULL, NULL));
  PetscCall(DMDAGetCorners(da, &xs, &ys, NULL, &xm, &ym, NULL));
  PetscCall(DMGetGlobalVector(da, &ug));
  PetscCall(DMGetGlobalVector(da, &vg));
  PetscCall(DMDAVecGetArray(da, c, &ca));
  PetscCall(DMDAVecGetArray(da, ug, &ua));
  PetscCall(DMDAVecGetArray(da, vg, &va));
  for (PetscInt j = ys; j < ys + ym; j++)
    for (PetscInt i = xs; i < xs + xm; i++) {
      const PetscReal x = i * hx, y = j * hy, X = x / sc->W, Y = y / sc->H;
      const PetscReal rs = SolidFraction(sc, x, y), kappa = sc->a * sc->a * PetscPowReal(1 - rs, 3) / (9 * sc->K * rs * rs);
      const PetscReal dense = (rs - sc->rs_lo) / (sc->rs_hi - sc->rs_lo);
      ca[j][i] = kappa / sc->mu * (1 + eps * PetscSinReal(2 * PETSC_PI * (2 * X + 3 * Y)));
      ua[j][i] = 0.3 * sc->U * dense * PetscSinReal(2 * PETSC_PI * 3 * X) * (1 + eps * PetscCosReal(2 * PETSC_PI * (X - 2 * Y)));
      va[j][i] = -sc->U * dense * (1 + eps * PetscCosReal(2 * PETSC_PI * (3 * X + Y)));
    }
  PetscCall(DMDAVecRestoreArray(da, c, &ca));
  PetscCall(DMDAVecRestoreArray(da, ug, &ua));
  PetscCall(DMDAVecRestoreArray(da, vg, &va));
  PetscCall(DMGetLocalVector(da, &ul));
  PetscCall(DMGetLocalVector(da, &vl));
  PetscCall(DMGlobalToLocal(da, ug, INSERT_VALUES, ul));
  PetscCall(DMGlobalToLocal(da, vg, INSERT_VALUES, vl));
  PetscCall(DMDAVecGetArrayRead(da, ul, &ua));
  PetscCall(DMDAVecGetArrayRead(da, vl, &va));
  PetscCall(DMDAVecGetArray(da, f, &fa));
  for (PetscInt j = ys; j < ys + ym; j++)
    for (PetscInt i = xs; i < xs + xm; i++) {
      const PetscReal ly = hy * ((j == 0 || j == My - 1) ? 0.5 : 1.0), lx = hx * ((i == 0 || i == Mx - 1) ? 0.5 : 1.0);
      PetscReal       out = 0;
      if (i < Mx - 1) out += 0.5 * PetscRealPart(ua[j][i] + ua[j][i + 1]) * ly;
      if (i > 0) out -= 0.5 * PetscRealPart(ua[j][i] + ua[j][i - 1]) * ly;
      if (j < My - 1) out += 0.5 * PetscRealPart(va[j][i] + va[j + 1][i]) * lx;
      if (j > 0) out -= 0.5 * PetscRealPart(va[j][i] + va[j - 1][i]) * lx;
      fa[j][i] = -out;
    }
  PetscCall(DMDAVecRestoreArray(da, f, &fa));
  PetscCall(DMDAVecRestoreArrayRead(da, ul, &ua));
  PetscCall(DMDAVecRestoreArrayRead(da, vl, &va));
  PetscCall(DMRestoreLocalVector(da, &ul));
  PetscCall(DMRestoreLocalVector(da, &vl));
  PetscCall(DMRestoreGlobalVector(da, &ug));
  PetscCall(DMRestoreGlobalVector(da, &vg));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* wall-clock time of the slowest rank since t0 */
static PetscErrorCode Elapsed(MPI_Comm comm, PetscLogDouble t0, PetscReal *dt)
{
  PetscLogDouble t1;
  PetscReal      loc;
  PetscFunctionBeginUser;
  PetscCall(PetscTime(&t1));
  loc = (PetscReal)(t1 - t0);
  PetscCallMPI(MPI_Allreduce(&loc, dt, 1, MPIU_REAL, MPIU_MAX, comm));
  PetscFunctionReturn(PETSC_SUCCESS);
}

static PetscErrorCode Start(MPI_Comm comm, PetscLogDouble *t0)
{
  PetscFunctionBeginUser;
  PetscCallMPI(MPI_Barrier(comm));
  PetscCall(PetscTime(t0));
  PetscFunctionReturn(PETSC_SUCCESS);
}

static int CmpReal(const void *a, const void *b)
{
  const PetscReal x = *(const PetscReal *)a, y = *(const PetscReal *)b;
  return (x > y) - (x < y);
}

static PetscReal Median(PetscReal *v, PetscInt n)
{
  qsort(v, (size_t)n, sizeof(PetscReal), CmpReal);
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

int main(int argc, char **argv)
{
  MPI_Comm     comm;
  PetscMPIInt  size;
  Scene        sc = {0.05, 0.08, 70e-6, 5, 1.82e-5, 0.15, 0.60, 0.1};
  PetscInt     Mx = 145, My = 225, reps = 5, nmult = 0, its_cold = 0, its_wr = 0, its_wb = 0, px, py;
  PetscReal    change = 0.01, hx, hy, cmin, cmax, t;
  PetscReal   *tsetup, *tresetup, *tcold, *twr, *twb, *tasm, *twu;
  PetscReal    rcold = 0, rwr = 0, rwb = 0, fnorm, f1norm;
  char         pcname[64] = "gamg";
  DM           da;
  Vec          c0, f0, c1, f1, p0, p;
  GritPressure P0, P1, P2;
  KSP          ksp;
  PC           pc;
  Mat          A;

  PetscFunctionBeginUser;
  PetscCall(PetscInitialize(&argc, &argv, NULL, help));
  comm = PETSC_COMM_WORLD;
  PetscCallMPI(MPI_Comm_size(comm, &size));
  PetscOptionsBegin(comm, "bench_", "Pressure benchmark", "");
  PetscCall(PetscOptionsInt("-mx", "Nodes in x (nodes)", "", Mx, &Mx, NULL));
  PetscCall(PetscOptionsInt("-my", "Nodes in y (nodes)", "", My, &My, NULL));
  PetscCall(PetscOptionsReal("-width", "Cell width (m)", "", sc.W, &sc.W, NULL));
  PetscCall(PetscOptionsReal("-height", "Cell height (m)", "", sc.H, &sc.H, NULL));
  PetscCall(PetscOptionsInt("-reps", "Repetitions of every measurement, the median is reported (-)", "", reps, &reps, NULL));
  PetscCall(PetscOptionsReal("-change", "Relative change of c and u for the warm solve (-)", "", change, &change, NULL));
  PetscOptionsEnd();
  PetscCheck(Mx >= 3 && My >= 3, comm, PETSC_ERR_ARG_OUTOFRANGE, "Options -bench_mx %" PetscInt_FMT " -bench_my %" PetscInt_FMT ": allowed >= 3", Mx, My);
  PetscCheck(reps >= 1 && reps <= 100, comm, PETSC_ERR_ARG_OUTOFRANGE, "Option -bench_reps %" PetscInt_FMT ": allowed 1..100", reps);
  PetscCheck(change >= 0 && change < 0.5, comm, PETSC_ERR_ARG_OUTOFRANGE, "Option -bench_change %g: allowed [0, 0.5)", (double)change);
  PetscCall(DMDACreate2d(comm, DM_BOUNDARY_NONE, DM_BOUNDARY_NONE, DMDA_STENCIL_STAR, Mx, My, PETSC_DECIDE, PETSC_DECIDE, 1, 1, NULL, NULL, &da));
  PetscCall(DMSetFromOptions(da)); /* -da_processors_x/y; the sizes come from -bench_mx/my */
  PetscCall(DMSetUp(da));
  PetscCall(DMDAGetInfo(da, NULL, &Mx, &My, NULL, &px, &py, NULL, NULL, NULL, NULL, NULL, NULL, NULL));
  hx = sc.W / (Mx - 1);
  hy = sc.H / (My - 1);
  PetscCall(DMCreateGlobalVector(da, &c0));
  PetscCall(VecDuplicate(c0, &f0));
  PetscCall(VecDuplicate(c0, &c1));
  PetscCall(VecDuplicate(c0, &f1));
  PetscCall(VecDuplicate(c0, &p0));
  PetscCall(VecDuplicate(c0, &p));
  PetscCall(Fields(da, &sc, hx, hy, 0, c0, f0));
  PetscCall(Fields(da, &sc, hx, hy, change, c1, f1));
  PetscCall(VecMin(c0, NULL, &cmin));
  PetscCall(VecMax(c0, NULL, &cmax));
  PetscCall(VecNorm(f0, NORM_2, &fnorm));
  PetscCall(VecNorm(f1, NORM_2, &f1norm));
  PetscCall(PetscMalloc5(reps, &tsetup, reps, &tresetup, reps, &tcold, reps, &twr, reps, &twb));
  PetscCall(PetscMalloc2(reps, &tasm, reps, &twu));

  /* P0: operator and preconditioner for c0 (cold solves, work unit); P1: preconditioner
   * built for c0, operator changed to c1 (warm, reused); P2: rebuilt for c1 (warm, rebuilt) */
  PetscCall(GritPressureCreate(da, hx, hy, &P0));
  PetscCall(GritPressureSetCoefficient(P0, c0));
  PetscCall(GritPressureSetUp(P0));
  PetscCall(GritPressureCreate(da, hx, hy, &P1));
  PetscCall(GritPressureSetReuse(P1, PETSC_MAX_INT));
  PetscCall(GritPressureSetCoefficient(P1, c0));
  PetscCall(GritPressureSetUp(P1));
  PetscCall(GritPressureCreate(da, hx, hy, &P2));
  PetscCall(GritPressureSetCoefficient(P2, c0));
  PetscCall(GritPressureSetUp(P2));
  PetscCall(GritPressureGetKSP(P0, &ksp));
  PetscCall(KSPGetPC(ksp, &pc));
  {
    PCType type;
    PetscCall(PCGetType(pc, &type));
    PetscCall(PetscStrncpy(pcname, type, sizeof(pcname)));
  }
  PetscCall(KSPGetOperators(ksp, &A, NULL));
  {
    PetscLogDouble t0;
    PetscCall(Start(comm, &t0));
    PetscCall(MatMult(A, c0, p));
    PetscCall(Elapsed(comm, t0, &t));
    nmult = (PetscInt)PetscMax(10, PetscMin(2000, 0.02 / PetscMax(t, 1e-7))); /* batches of ~0.02 s */
  }
  PetscCall(VecSet(p0, 0));
  PetscCall(GritPressureSolve(P0, f0, p0)); /* the solution before the change */

  /* the measurements interleaved, so that a burst of load on the machine hits all alike */
  for (PetscInt r = 0; r < reps; r++) {
    PetscLogDouble t0;
    GritPressure   Q;
    /* work unit: one MatMult */
    PetscCall(Start(comm, &t0));
    for (PetscInt k = 0; k < nmult; k++) PetscCall(MatMult(A, c0, p));
    PetscCall(Elapsed(comm, t0, &t));
    twu[r] = t / nmult;
    /* set-up from scratch: assembly, then the preconditioner */
    PetscCall(GritPressureCreate(da, hx, hy, &Q));
    PetscCall(Start(comm, &t0));
    PetscCall(GritPressureSetCoefficient(Q, c0));
    PetscCall(Elapsed(comm, t0, &tasm[r]));
    PetscCall(Start(comm, &t0));
    PetscCall(GritPressureSetUp(Q));
    PetscCall(Elapsed(comm, t0, &tsetup[r]));
    PetscCall(GritPressureDestroy(&Q));
    /* cold solve: zero initial guess */
    PetscCall(VecSet(p, 0));
    PetscCall(Start(comm, &t0));
    PetscCall(GritPressureSolve(P0, f0, p));
    PetscCall(Elapsed(comm, t0, &tcold[r]));
    PetscCall(GritPressureGetStats(P0, &its_cold, &rcold, NULL));
    /* warm solve after the change, preconditioner of c0 reused */
    PetscCall(GritPressureSetCoefficient(P1, c1));
    PetscCall(VecCopy(p0, p));
    PetscCall(Start(comm, &t0));
    PetscCall(GritPressureSolve(P1, f1, p));
    PetscCall(Elapsed(comm, t0, &twr[r]));
    PetscCall(GritPressureGetStats(P1, &its_wr, &rwr, NULL));
    /* warm solve after the change, preconditioner rebuilt for c1 (re-set-up timed apart) */
    PetscCall(GritPressureSetCoefficient(P2, c1));
    PetscCall(Start(comm, &t0));
    PetscCall(GritPressureSetUp(P2));
    PetscCall(Elapsed(comm, t0, &tresetup[r]));
    PetscCall(VecCopy(p0, p));
    PetscCall(Start(comm, &t0));
    PetscCall(GritPressureSolve(P2, f1, p));
    PetscCall(Elapsed(comm, t0, &twb[r]));
    PetscCall(GritPressureGetStats(P2, &its_wb, &rwb, NULL));
  }
  {
    const PetscReal wu = Median(twu, reps), ts = Median(tsetup, reps), trs = Median(tresetup, reps), tc = Median(tcold, reps), tr = Median(twr, reps), tb = Median(twb, reps), ta = Median(tasm, reps);
    PetscInt        L = 0;
    PetscBool       ismg;
    PetscCall(PetscObjectTypeCompare((PetscObject)pc, PCMG, &ismg));
    if (ismg) PetscCall(PCMGGetLevels(pc, &L));
    PetscCall(PetscPrintf(comm, "# grid %" PetscInt_FMT " x %" PetscInt_FMT " (hx %.0f um, hy %.0f um), ranks %d (%" PetscInt_FMT " x %" PetscInt_FMT "), c = %.3g .. %.3g m^2/(Pa s) (ratio %.0f), ||f|| %.3e -> %.3e m^2/s, change %g, reps %" PetscInt_FMT " (median), MatMult batch %" PetscInt_FMT "\n", Mx, My, (double)(1e6 * hx), (double)(1e6 * hy), size, px, py, (double)cmin, (double)cmax, (double)(cmax / cmin), (double)fnorm, (double)f1norm, (double)change, reps, nmult));
    PetscCall(PetscPrintf(comm, "# final residuals ||f - A p|| / ||f||: cold %.2e, warm reused %.2e, warm rebuilt %.2e\n", (double)(rcold / fnorm), (double)(rwr / f1norm), (double)(rwb / f1norm)));
    PetscCall(PetscPrintf(comm, "RESULT grid=%" PetscInt_FMT "x%" PetscInt_FMT " ranks=%d pc=%s levels=%" PetscInt_FMT " wu=%.4e assemble=%.4e setup=%.4e resetup=%.4e cold_its=%" PetscInt_FMT " cold=%.4e warmreuse_its=%" PetscInt_FMT " warmreuse=%.4e warmrebuild_its=%" PetscInt_FMT " warmrebuild=%.4e\n", Mx, My, size, pcname, L, (double)wu, (double)ta, (double)ts, (double)trs, its_cold, (double)tc, its_wr, (double)tr, its_wb, (double)tb));
  }
  PetscCall(GritPressureDestroy(&P0));
  PetscCall(GritPressureDestroy(&P1));
  PetscCall(GritPressureDestroy(&P2));
  PetscCall(PetscFree5(tsetup, tresetup, tcold, twr, twb));
  PetscCall(PetscFree2(tasm, twu));
  PetscCall(VecDestroy(&c0));
  PetscCall(VecDestroy(&f0));
  PetscCall(VecDestroy(&c1));
  PetscCall(VecDestroy(&f1));
  PetscCall(VecDestroy(&p0));
  PetscCall(VecDestroy(&p));
  PetscCall(DMDestroy(&da));
  PetscCall(PetscFinalize());
  return 0;
}
