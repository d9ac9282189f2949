static const char help[] = "Stability stress test of the compressible pressure (docs/compressible.md, issue #4):\n"
                           "a +2 kPa Gaussian bump on the ambient pressure in a static, uniform, dilute packing\n"
                           "(rho_s = 0.15: D = K kappa/(mu phi) ~ 19 m^2/s for air), stepped with fluid steps of\n"
                           "10, 100, 1000 grain steps by each scheme; reports whether the pressure stays bounded\n"
                           "(max <= initial max) and monotone (min >= initial min, no ringing) and the error at\n"
                           "the final time against a fine BDF2 reference.\n"
                           "Options: -mx, -my (nodes), -grain_dt (s), -nsteps (fluid steps per run), -schemes (list)\n";
#include "fluid/grid.h"
#include "fluid/compress.h"

typedef struct {
  DM        daf;
  PetscInt  Mx, My;
  PetscReal W, H, hx, hy;
} Grid;

/* uniform dilute fields: rs, u = 0, c = kappa/mu (Carman-Kozeny at rs, air) */
static PetscErrorCode Fields(Grid *g, PetscReal rs, PetscReal c, Vec Floc)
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
      a[j][i][GF_RS] = rs;
      a[j][i][GF_KMU]  = c;
    }
  PetscCall(DMDAVecRestoreArrayDOF(g->daf, G, &a));
  PetscCall(DMGlobalToLocal(g->daf, G, INSERT_VALUES, Floc));
  PetscCall(DMRestoreGlobalVector(g->daf, &G));
  PetscFunctionReturn(PETSC_SUCCESS);
}

static PetscErrorCode Bump(Grid *g, PetscReal amp, PetscReal r, Vec p)
{
  PetscScalar **a;
  PetscInt      xs, ys, xm, ym;
  DM            da;
  PetscFunctionBeginUser;
  PetscCall(VecGetDM(p, &da));
  PetscCall(DMDAGetCorners(da, &xs, &ys, NULL, &xm, &ym, NULL));
  PetscCall(DMDAVecGetArray(da, p, &a));
  for (PetscInt j = ys; j < ys + ym; j++)
    for (PetscInt i = xs; i < xs + xm; i++) {
      const PetscReal dx = i * g->hx - 0.5 * g->W, dy = j * g->hy - 0.5 * g->H;
      a[j][i] = amp * PetscExpReal(-(dx * dx + dy * dy) / (r * r));
    }
  PetscCall(DMDAVecRestoreArray(da, p, &a));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* one run: returns min and max of p over all steps, the final p (in pfinal), wall time, Newton/KSP its */
static PetscErrorCode Run(Grid *g, DM da, Vec F, PetscReal K, const char *scheme, PetscReal dt, PetscInt n, Vec p, PetscReal *pmin, PetscReal *pmax, PetscReal *wall, PetscInt *snes, PetscInt *ksp)
{
  GritCompress   C;
  char           type[64], theta[32] = "";
  PetscLogDouble t0, t1;
  PetscFunctionBeginUser;
  /* scheme names: cn, bdf2 (grit's), bdf (PETSc's), beuler, theta0.6 (theta method, endpoint), arkimex-<type> */
  if (!strncmp(scheme, "theta", 5)) {
    PetscCall(PetscStrncpy(type, "theta", sizeof(type)));
    PetscCall(PetscStrncpy(theta, scheme + 5, sizeof(theta)));
  } else if (!strncmp(scheme, "arkimex-", 8)) {
    PetscCall(PetscStrncpy(type, "arkimex", sizeof(type)));
    PetscCall(PetscOptionsSetValue(NULL, "-compress_ts_arkimex_type", scheme + 8));
  } else PetscCall(PetscStrncpy(type, scheme, sizeof(type)));
  PetscCall(PetscOptionsSetValue(NULL, "-compress_ts_type", type));
  if (theta[0]) {
    PetscCall(PetscOptionsSetValue(NULL, "-compress_ts_theta_theta", theta));
    PetscCall(PetscOptionsSetValue(NULL, "-compress_ts_theta_endpoint", "1"));
  }
  PetscCall(GritCompressCreate(g->daf, g->hx, g->hy, K, 0.9, &C));
  PetscCall(Bump(g, 2000, 2.5 * g->hx, p));
  PetscCall(VecMin(p, NULL, pmin));
  PetscCall(VecMax(p, NULL, pmax));
  PetscCall(GritCompressInitialize(C, F, 0, p));
  PetscCall(PetscTime(&t0));
  for (PetscInt k = 1; k <= n; k++) {
    PetscReal lo, hi;
    PetscCall(GritCompressStep(C, F, k * dt, p));
    PetscCall(VecMin(p, NULL, &lo));
    PetscCall(VecMax(p, NULL, &hi));
    *pmin = PetscMin(*pmin, lo);
    *pmax = PetscMax(*pmax, hi);
  }
  PetscCall(PetscTime(&t1));
  *wall = t1 - t0;
  PetscCall(GritCompressGetStats(C, NULL, snes, ksp));
  PetscCall(GritCompressDestroy(&C));
  PetscCall(PetscOptionsClearValue(NULL, "-compress_ts_theta_theta"));
  PetscCall(PetscOptionsClearValue(NULL, "-compress_ts_theta_endpoint"));
  PetscCall(PetscOptionsClearValue(NULL, "-compress_ts_arkimex_type"));
  (void)da;
  PetscFunctionReturn(PETSC_SUCCESS);
}

int main(int argc, char **argv)
{
  Grid      g;
  DM        da;
  Vec       F, p, pref;
  PetscInt  nsteps = 20, nsch = 16;
  char     *schemes[16];
  PetscReal K = 101325, mu = 1.82e-5, a = 70e-6, rs = 0.15, kcc = 5, gdt = 5.37e-7, kappa, c, D, mult[3] = {10, 100, 1000};
  PetscFunctionBeginUser;
  PetscCall(PetscInitialize(&argc, &argv, NULL, help));
  g.Mx = 29;
  g.My = 49;
  PetscCall(PetscOptionsGetInt(NULL, NULL, "-mx", &g.Mx, NULL));
  PetscCall(PetscOptionsGetInt(NULL, NULL, "-my", &g.My, NULL));
  PetscCall(PetscOptionsGetInt(NULL, NULL, "-nsteps", &nsteps, NULL));
  PetscCall(PetscOptionsGetReal(NULL, NULL, "-grain_dt", &gdt, NULL));
  PetscCall(PetscOptionsGetStringArray(NULL, NULL, "-schemes", schemes, &nsch, NULL));
  if (!nsch || nsch == 16) {
    const char *def[] = {"cn", "theta0.6", "beuler", "bdf2", "bdf", "arkimex-1bee", "arkimex-l2"}; /* arkimex-3 (explicit first stage) is refused: its first TSStep takes two steps */
    nsch = 7;
    for (int k = 0; k < nsch; k++) PetscCall(PetscStrallocpy(def[k], &schemes[k]));
  }
  g.hx = g.hy = 2.5 * 140e-6;
  g.W = (g.Mx - 1) * g.hx;
  g.H = (g.My - 1) * g.hy;
  PetscCall(DMDACreate2d(PETSC_COMM_WORLD, DM_BOUNDARY_NONE, DM_BOUNDARY_NONE, DMDA_STENCIL_BOX, g.Mx, g.My, PETSC_DECIDE, PETSC_DECIDE, GF_NF, 1, NULL, NULL, &g.daf));
  PetscCall(DMSetUp(g.daf));
  PetscCall(DMDACreateCompatibleDMDA(g.daf, 1, &da));
  PetscCall(DMCreateLocalVector(g.daf, &F));
  kappa = a * a * PetscPowRealInt(1 - rs, 3) / (9 * kcc * rs * rs);
  c     = kappa / mu;
  D     = K * c / (1 - rs);
  PetscCall(Fields(&g, rs, c, F));
  PetscCall(DMCreateGlobalVector(da, &p));
  PetscCall(VecDuplicate(p, &pref));
  PetscCall(PetscPrintf(PETSC_COMM_WORLD, "grid %" PetscInt_FMT " x %" PetscInt_FMT ", l = %g m, rho_s = %g, kappa = %.3g m^2, D = %.3g m^2/s, explicit limit l^2/(4D) = %.3g s, grain step %.3g s; +2 kPa bump of radius 2.5 l on K_T = %g Pa; %" PetscInt_FMT " fluid steps per run\n",
                        g.Mx, g.My, (double)g.hx, (double)rs, (double)kappa, (double)D, (double)(g.hx * g.hx / (4 * D)), (double)gdt, (double)K, nsteps));
  PetscCall(PetscPrintf(PETSC_COMM_WORLD, "| fluid step | dt (s) | D dt / l^2 | scheme | min p (Pa) | max p (Pa) | bounded | monotone | error at T vs reference (Pa) | Newton its | KSP its | s |\n|---|---|---|---|---|---|---|---|---|---|---|---|\n"));
  for (int m = 0; m < 3; m++) {
    const PetscReal dt = mult[m] * gdt, T = nsteps * dt;
    PetscReal       lo, hi, w, rmin, rmax;
    PetscInt        si, ki;
    /* reference: BDF2 with 1000 x finer steps in time (steps of dt/1000) */
    {
      const PetscInt nref = 1000 * nsteps;
      GritCompress   C;
      PetscCall(PetscOptionsSetValue(NULL, "-compress_ts_type", "bdf2"));
      PetscCall(GritCompressCreate(g.daf, g.hx, g.hy, K, 0.9, &C));
      PetscCall(Bump(&g, 2000, 2.5 * g.hx, pref));
      PetscCall(GritCompressInitialize(C, F, 0, pref));
      for (PetscInt k = 1; k <= nref; k++) PetscCall(GritCompressStep(C, F, T * k / nref, pref));
      PetscCall(GritCompressDestroy(&C));
      PetscCall(VecMin(pref, NULL, &rmin));
      PetscCall(VecMax(pref, NULL, &rmax));
    }
    for (int k = 0; k < nsch; k++) {
      PetscReal err;
      PetscCall(Run(&g, da, F, K, schemes[k], dt, nsteps, p, &lo, &hi, &w, &si, &ki));
      PetscCall(VecAXPY(p, -1, pref));
      PetscCall(VecNorm(p, NORM_INFINITY, &err));
      PetscCall(PetscPrintf(PETSC_COMM_WORLD, "| %gx | %.3g | %.3g | %s | %.2f | %.2f | %s | %s | %.3g | %.2f | %.1f | %.3f |\n", (double)mult[m], (double)dt, (double)(D * dt / (g.hx * g.hx)), schemes[k], (double)lo, (double)hi, hi <= 2000 * (1 + 1e-9) ? "yes" : "NO", lo >= -1e-6 * 2000 ? "yes" : "NO",
                            (double)err, (double)si / nsteps, (double)ki / nsteps, (double)w));
    }
    PetscCall(PetscPrintf(PETSC_COMM_WORLD, "| %gx | reference (BDF2, dt/1000) | | | %.3g | %.3g | | | | | | |\n", (double)mult[m], (double)rmin, (double)rmax));
  }
  for (int k = 0; k < nsch; k++) PetscCall(PetscFree(schemes[k]));
  PetscCall(VecDestroy(&p));
  PetscCall(VecDestroy(&pref));
  PetscCall(VecDestroy(&F));
  PetscCall(DMDestroy(&da));
  PetscCall(DMDestroy(&g.daf));
  PetscCall(PetscFinalize());
  return 0;
}
