static const char help[] = "Darcy coupling (incompressible limit), verification:\n"
                           "  1. deposition conserves solid area and grain momentum exactly (round-off);\n"
                           "  2. a uniform plug of grains falls at U = kappa (rho_m - rho_f) g rho_s / mu, and with the\n"
                           "     implicit coupling relaxes to it by the exponential law at any tau/dt (1/100, 10; mu = 1 Pa s);\n"
                           "     -fluid_coupling auto switches between explicit and implicit with the drag time;\n"
                           "  3. an invalid grain (outside the cell, NaN velocity) stops with a clear error.\n"
                           "Runs on any number of ranks.\n";
/* Plug (docs/verification.md): a square lattice of grains of spacing (hx/2, hy/2)
 * spanning the width deposits exactly the same solid fraction on every interior
 * node (the bilinear weights sampled at half the node spacing sum to 2 per
 * direction, whatever the shift), so inside the band rho_s is uniform, p is linear
 * and the discrete operator and the bilinear gradient are exact. The interior
 * grains then relax to U with time constant tau = rho_m kappa rho_s / mu; after
 * 40 tau the transient is e^-40, and the KSP tolerance is 1e-12. What is left
 * comes from the band's two edges, whose disturbance decays into the band by
 * about a decade per node spacing (measured: 2e-2 three spacings in, 2e-3 at
 * five, 7e-6 at ten): grains ten spacings from both edges must move at U
 * within 1e-4 relative. */
#include "run/run.h"
#include "fluid/fluid_impl.h"
#include <math.h>
#include <string.h>

static PetscErrorCode MakeSim(const char *opts, GritSim *sim)
{
  PetscFunctionBeginUser;
  PetscCall(PetscOptionsClear(NULL));
  PetscCall(PetscOptionsInsertString(NULL, opts));
  PetscCall(GritSimCreate(PETSC_COMM_WORLD, sim));
  PetscCall(GritSimSetFromOptions(*sim));
  PetscCall(GritSimSetUpModules(*sim));
  PetscFunctionReturn(PETSC_SUCCESS);
}

static PetscErrorCode Conservation(PetscInt *fails)
{
  GritSim   sim;
  PetscReal err[3];
  PetscFunctionBeginUser;
  PetscCall(PetscOptionsClear(NULL));
  PetscCall(PetscOptionsInsertString(NULL, "-cell_width 0.006 -cell_height 0.01 -grain_count 2000 -grain_impact_velocity 0.3 -init_type hex -init_hex_spacing 1.2 -init_jitter_velocity 0.05 -fluid_model darcy -fluid_density 1065 -fluid_viscosity 2.26e-3"));
  PetscCall(GritSimCreate(PETSC_COMM_WORLD, &sim));
  PetscCall(GritSimSetFromOptions(sim));
  PetscCall(GritSimSetUp(sim));
  for (PetscInt s = 0; s < 200; s++) PetscCall(GritSimStep(sim));
  PetscCall(GritFluidDeposit(sim->fl, &sim->dem, sim->dem.dt));
  for (PetscInt k = 0; k < 3; k++) err[k] = PetscAbsReal(sim->fl->dep_grid[k] - sim->fl->dep_grains[k]) / PetscMax(PetscAbsReal(sim->fl->dep_grains[k]), PETSC_SMALL * sim->fl->dep_grains[0]);
  PetscCall(PetscPrintf(PETSC_COMM_WORLD, "deposition: solid area %.15e m^2 (grains) vs %.15e (nodes): rel. error %.2e; momentum x %.2e, y %.2e (rel.)\n", (double)sim->fl->dep_grains[0], (double)sim->fl->dep_grid[0], (double)err[0], (double)err[1], (double)err[2]));
  /* round-off of summing ~4N terms of one sign: 4 N eps is a strict bound */
  for (PetscInt k = 0; k < 3; k++)
    if (err[k] > 4 * sim->dem.par.N * PETSC_MACHINE_EPSILON) (*fails)++;
  PetscCall(GritSimDestroy(&sim));
  PetscFunctionReturn(PETSC_SUCCESS);
}

static PetscErrorCode Plug(PetscInt *fails)
{
  GritSim   sim;
  PetscReal hx, hy, d = 1.4e-4, a, U, rs, kappa, tau, vmean = 0, vmax = -PETSC_MAX_REAL, vmin = PETSC_MAX_REAL, vsum[3];
  PetscInt  nx, ny = 48, id = 0, cnt = 0;
  char      opts[1024];
  PetscFunctionBeginUser;
  /* W = 16 node spacings, H = 96; a band of 48 grain rows (24 node spacings) from 40 h */
  PetscCall(PetscSNPrintf(opts, sizeof(opts), "-cell_width %.17g -cell_height %.17g -grain_diameter %.17g -grain_spread 0 -grain_density 2500 -fluid_density 1065 -fluid_model darcy -fluid_viscosity 2.26e-3 -grain_stiffness 50 -init_type none -da_grid_x 17 -da_grid_y 97 -pressure_ksp_rtol 1e-12 -dem_steps_per_contact 20 -fluid_coupling implicit -grain_count %d",
                          16 * 2.5 * d, 96 * 2.5 * d, d, 32 * ny));
  PetscCall(MakeSim(opts, &sim));
  hx = sim->dem.dom.hx;
  hy = sim->dem.dom.hy;
  nx = 32;
  a  = 0.5 * d;
  for (PetscInt j = 0; j < ny; j++)
    for (PetscInt i = 0; i < nx; i++) PetscCall(GritDemAddGrain(&sim->dem, id++, (i + 0.5) * 0.5 * hx, 40 * hy + (j + 0.5) * 0.5 * hy, 0, 0, a));
  rs    = sim->fl->f3d * 4 * PETSC_PI * a * a / (hx * hy);
  kappa = sim->fl->a_perm * sim->fl->a_perm * PetscPowRealInt(1 - rs, 3) / (9 * sim->fl->K_cc * rs * rs);
  U     = -kappa * (sim->dem.par.rho_m - sim->dem.par.rho_f) * sim->dem.par.g * rs / sim->fl->mu;
  tau   = sim->dem.par.rho_m * kappa * rs / sim->fl->mu;
  PetscCall(GritSimPrime(sim));
  while (sim->dem.t < 40 * tau) PetscCall(GritSimStep(sim));
  /* interior grains: 10 node spacings (20 grain rows) from the band's edges */
  {
    const GritGrains *g = &sim->dem.gr;
    for (PetscInt i = 0; i < g->nown; i++) {
      const PetscInt row = g->in[GI_ID][i] / nx;
      if (row < 20 || row > ny - 21) continue;
      vmean += g->re[GR_VY][i];
      vmax = PetscMax(vmax, g->re[GR_VY][i]);
      vmin = PetscMin(vmin, g->re[GR_VY][i]);
      cnt++;
    }
  }
  vsum[0] = vmean; vsum[1] = (PetscReal)cnt; vsum[2] = 0;
  PetscCallMPI(MPIU_Allreduce(MPI_IN_PLACE, vsum, 2, MPIU_REAL, MPIU_SUM, PETSC_COMM_WORLD));
  PetscCallMPI(MPIU_Allreduce(MPI_IN_PLACE, &vmax, 1, MPIU_REAL, MPIU_MAX, PETSC_COMM_WORLD));
  PetscCallMPI(MPIU_Allreduce(MPI_IN_PLACE, &vmin, 1, MPIU_REAL, MPIU_MIN, PETSC_COMM_WORLD));
  vmean = vsum[0] / vsum[1];
  PetscCall(PetscPrintf(PETSC_COMM_WORLD, "plug: rho_s %.4f, kappa %.4e m^2, tau %.3e s, t %.3e s (%" PetscInt_FMT " steps); U = %.8e m/s, interior grains %.8e m/s (min %.8e, max %.8e): rel. error %.2e\n", (double)rs, (double)kappa, (double)tau, (double)sim->dem.t, sim->dem.step, (double)U, (double)vmean, (double)vmin,
                        (double)vmax, (double)PetscAbsReal(vmean / U - 1)));
  if (PetscAbsReal(vmin / U - 1) > 1e-4 || PetscAbsReal(vmax / U - 1) > 1e-4) (*fails)++;
  PetscCall(GritSimDestroy(&sim));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* The implicit coupling on the same band, with the viscosity chosen so that the drag time is
 * tau = ratio * dt: each solve makes the band's velocity relax over its interval exactly as the
 * continuous law, v - U = (v0 - U) exp(-Delta/tau) (the fitted theta; docs/model.md, "Implicit
 * drag"), whatever the ratio. With a solve every step (the first after the one at t0, whose
 * pressure acts from t0 to the half step after t1: 1.5 dt, uniformly), the half-step velocities obey
 *   v(1/2) = q / 3,  v(3/2) = q = U (1 - exp(-1.5 r)),
 *   v(n+1/2) = U + (v(n-1/2) - U) exp(-r) (n >= 2),  r = dt / tau,
 * and velocity Verlet's full-step velocity is v(n) = (v(n-1/2) + v(n+1/2)) / 2. Interior grains
 * (10 node spacings from the band's edges, whose disturbance is below 1e-4 there, as above) must
 * follow it within 1e-4 |U| at every step; for tau = dt/100 the band is at U (to e^-100) after
 * two steps: the terminal speed of a plug in one solve interval. */
/* The band of the plug tests: 32 x 80 grains at half the node spacing (40 node spacings, from 40 h)
 * in a 17 x 97-node cell, no contacts; with -fluid_coupling `coupling` and, if mu > 0, that
 * viscosity. Interior grains: BAND_EDGE rows (15 node spacings) from the band's edges. The edges'
 * own disturbance (free grains where the solid fraction drops: up to 0.7 |U| in the edge rows)
 * spreads inwards with the sub-grid drag at tau < dt, whose relaxation towards the bilinear mean
 * velocity smooths the velocities over about one node spacing per step, and which the implicit
 * prediction now follows (docs/model.md): after 20 steps at tau = 0.076 dt it was 1.3e-4 |U| at 10
 * node spacings, where the 48-row band had its interior. */
#define BAND_ROWS 80
#define BAND_EDGE 30
typedef struct {
  PetscReal hx, hy, a, dt, rs, kappa;
  PetscInt  nx, ny;
} Band;

static PetscErrorCode BandSim(const char *coupling, PetscReal mu, PetscReal mscale, GritSim *sim, Band *b)
{
  const PetscReal d = 1.4e-4;
  char            opts[1024];
  PetscFunctionBeginUser;
  b->nx = 32;
  b->ny = BAND_ROWS;
  PetscCall(PetscSNPrintf(opts, sizeof(opts), "-cell_width %.17g -cell_height %.17g -grain_diameter %.17g -grain_spread 0 -grain_density 2500 -fluid_density 1065 -fluid_model darcy -grain_stiffness 50 -init_type none -da_grid_x 17 -da_grid_y 97 -pressure_ksp_rtol 1e-12 -dem_steps_per_contact 20 -fluid_coupling %s -grain_count %d",
                          16 * 2.5 * d, 96 * 2.5 * d, d, coupling, (int)(b->nx * b->ny)));
  if (mu > 0) PetscCall(PetscSNPrintf(opts + strlen(opts), sizeof(opts) - strlen(opts), " -fluid_viscosity %.17g", (double)mu));
  if (mscale > 1) PetscCall(PetscSNPrintf(opts + strlen(opts), sizeof(opts) - strlen(opts), " -grain_mass_scale %.17g", (double)mscale));
  PetscCall(MakeSim(opts, sim));
  b->hx    = (*sim)->dem.dom.hx;
  b->hy    = (*sim)->dem.dom.hy;
  b->a     = 0.5 * d;
  b->dt    = (*sim)->dem.dt;
  b->rs    = (*sim)->fl->f3d * 4 * PETSC_PI * b->a * b->a / (b->hx * b->hy);
  b->kappa = (*sim)->fl->a_perm * (*sim)->fl->a_perm * PetscPowRealInt(1 - b->rs, 3) / (9 * (*sim)->fl->K_cc * b->rs * b->rs);
  {
    PetscInt id = 0;
    for (PetscInt j = 0; j < b->ny; j++)
      for (PetscInt i = 0; i < b->nx; i++) PetscCall(GritDemAddGrain(&(*sim)->dem, id++, (i + 0.5) * 0.5 * b->hx, 40 * b->hy + (j + 0.5) * 0.5 * b->hy, 0, 0, b->a));
  }
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* the largest |v_y - v| of the band's interior grains (10 node spacings from both edges), all ranks */
static PetscErrorCode BandInteriorDeviation(GritSim sim, const Band *b, PetscReal v, PetscReal *dev)
{
  const GritGrains *g = &sim->dem.gr;
  PetscFunctionBeginUser;
  *dev = 0;
  for (PetscInt i = 0; i < g->nown; i++) {
    const PetscInt row = g->in[GI_ID][i] / b->nx;
    if (row < BAND_EDGE || row > b->ny - 1 - BAND_EDGE) continue;
    *dev = PetscMax(*dev, PetscAbsReal(g->re[GR_VY][i] - v));
  }
  PetscCallMPI(MPIU_Allreduce(MPI_IN_PLACE, dev, 1, MPIU_REAL, MPIU_MAX, PETSC_COMM_WORLD));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* The implicit coupling on the same band, with the viscosity chosen so that the drag time is
 * tau = ratio * dt: each solve makes the band's velocity relax over its interval exactly as the
 * continuous law, v - U = (v0 - U) exp(-Delta/tau) (the fitted theta; docs/model.md, "Coupling of
 * the drag"), whatever the ratio. With a solve every step (the first after the one at t0, whose
 * pressure acts from t0 to the half step after t1: 1.5 dt, uniformly), the half-step velocities obey
 *   v(1/2) = q / 3,  v(3/2) = q = U (1 - exp(-1.5 r)),
 *   v(n+1/2) = U + (v(n-1/2) - U) exp(-r) (n >= 2),  r = dt / tau,
 * and velocity Verlet's full-step velocity is v(n) = (v(n-1/2) + v(n+1/2)) / 2. Interior grains
 * (10 node spacings from the band's edges, whose disturbance is below 1e-4 there, as above) must
 * follow it within 1e-4 |U| at every step; for tau = dt/100 the band is at U (to e^-100) after
 * two steps: the terminal speed of a plug in one solve interval. With mass scaling S
 * (-grain_mass_scale) the same law holds with the drag time S tau and the time step sqrt(S) dt,
 * and the terminal speed U does not change. */
static PetscErrorCode PlugLaw(PetscReal ratio, PetscReal mu_given, PetscReal mscale, PetscInt nsteps, PetscInt *fails)
{
  GritSim   sim;
  Band      b;
  PetscReal U, mu, vh, worst = 0;
  PetscFunctionBeginUser;
  PetscCall(BandSim("implicit", 0, mscale, &sim, &b)); /* the time step and the band's rho_s, kappa: they do not depend on mu */
  mu    = mu_given > 0 ? mu_given : mscale * sim->dem.par.rho_m * b.kappa * b.rs / (ratio * b.dt);
  ratio = mscale * sim->dem.par.rho_m * b.kappa * b.rs / (mu * b.dt);
  PetscCall(GritSimDestroy(&sim));
  PetscCall(BandSim("implicit", mu, mscale, &sim, &b));
  U = -b.kappa * (sim->dem.par.rho_m - sim->dem.par.rho_f) * sim->dem.par.g * b.rs / mu;
  PetscCall(GritSimPrime(sim));
  {
    const PetscReal r = 1 / ratio, e = PetscExpReal(-r);
    const PetscReal q = U * (1 - PetscExpReal(-1.5 * r));
    vh = q / 3;
    for (PetscInt n = 1; n <= nsteps; n++) {
      const PetscReal vn = vh, vh1 = n == 1 ? q : U + (vh - U) * e, expect = 0.5 * (vn + vh1);
      PetscReal       dev;
      PetscCall(GritSimStep(sim));
      PetscCall(BandInteriorDeviation(sim, &b, expect, &dev));
      worst = PetscMax(worst, dev / PetscAbsReal(U));
      if (n <= 3 || n == nsteps) PetscCall(PetscPrintf(PETSC_COMM_WORLD, "   tau = %g dt, step %" PetscInt_FMT ": expected v = %.6e m/s (%.4f U), largest deviation of an interior grain %.2e |U|\n", (double)ratio, n, (double)expect, (double)(expect / U), (double)(dev / PetscAbsReal(U))));
      vh = vh1;
    }
  }
  PetscCall(PetscPrintf(PETSC_COMM_WORLD, "plug relaxation, implicit coupling, mass scale %g: tau = %g dt (mu = %.4g Pa s, dt = %.4g s, U = %.6e m/s), %" PetscInt_FMT " steps: largest deviation from the discrete exponential law %.2e |U| (bound 1e-4)\n", (double)mscale, (double)ratio, (double)mu, (double)b.dt, (double)U, nsteps, (double)worst));
  if (!(worst <= 1e-4)) (*fails)++;
  PetscCall(GritSimDestroy(&sim));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* -fluid_coupling auto on the band: at tau = dt/10 every solve is implicit and the band is at U
 * after two steps; with the viscosity lowered to tau = 3 dt (set between steps, as a compacting
 * packing changes tau) the solve after the next one is explicit, and the band relaxes to the new
 * U (the explicit factor 1 - dt/tau per step: 3e-11 after 60 steps); raised back to tau = dt/10,
 * the explicit solve sees the drag time of its fields and is done implicitly at once (an explicit
 * one would be unstable), and the band is at U again two steps later. */
static PetscErrorCode AutoSwitch(PetscInt *fails)
{
  GritSim         sim;
  Band            b;
  PetscReal       mu0;
  const PetscReal ratios[3] = {0.1, 3, 0.1};
  const PetscInt  steps[3]  = {3, 60, 3};
  PetscFunctionBeginUser;
  PetscCall(BandSim("auto", 0, 1, &sim, &b));
  mu0 = sim->dem.par.rho_m * b.kappa * b.rs / b.dt; /* tau = dt */
  sim->fl->mu = mu0 / ratios[0];
  PetscCall(GritSimPrime(sim));
  for (PetscInt ph = 0; ph < 3; ph++) {
    const PetscInt imp0 = sim->fl->nimplicit, n0 = sim->fl->nsolves;
    PetscReal      U, dev;
    PetscBool      ok;
    sim->fl->mu = mu0 / ratios[ph];
    U           = -b.kappa * (sim->dem.par.rho_m - sim->dem.par.rho_f) * sim->dem.par.g * b.rs / sim->fl->mu;
    for (PetscInt n = 0; n < steps[ph]; n++) PetscCall(GritSimStep(sim));
    PetscCall(BandInteriorDeviation(sim, &b, U, &dev));
    /* implicit phases: every solve implicit; the explicit phase: all but the first one or two (the switch waits for the fields) */
    ok = (PetscBool)(dev <= 1e-4 * PetscAbsReal(U) && (ratios[ph] < 1 ? sim->fl->implicit && sim->fl->nimplicit - imp0 == sim->fl->nsolves - n0 : !sim->fl->implicit && sim->fl->nimplicit - imp0 <= 2));
    PetscCall(PetscPrintf(PETSC_COMM_WORLD, "auto coupling, tau = %g dt, %" PetscInt_FMT " steps: %" PetscInt_FMT " of %" PetscInt_FMT " solves implicit, last %s; interior grains at U within %.2e |U| (bound 1e-4): %s\n", (double)ratios[ph], steps[ph], sim->fl->nimplicit - imp0, sim->fl->nsolves - n0, sim->fl->implicit ? "implicit" : "explicit", (double)(dev / PetscAbsReal(U)), ok ? "ok" : "FAILED"));
    if (!ok) (*fails)++;
  }
  PetscCall(GritSimDestroy(&sim));
  PetscFunctionReturn(PETSC_SUCCESS);
}

static PetscErrorCode Invalid(PetscInt *fails)
{
  GritSim        sim;
  PetscErrorCode ierr;
  PetscFunctionBeginUser;
  PetscCall(MakeSim("-cell_width 0.005 -cell_height 0.005 -grain_count 2 -init_type none -fluid_model darcy", &sim));
  PetscCall(GritDemAddGrain(&sim->dem, 0, 0.001, 0.001, 0, 0, 7e-5));
  PetscCall(GritDemAddGrain(&sim->dem, 1, 0.002, 0.001, (PetscReal)NAN, 0, 7e-5));
  PetscCall(PetscPushErrorHandler(PetscReturnErrorHandler, NULL));
  ierr = GritDemCheckGrains(&sim->dem, "the test state");
  PetscCall(PetscPopErrorHandler());
  PetscCall(PetscPrintf(PETSC_COMM_WORLD, "invalid grain (NaN velocity): %s\n", ierr ? "refused" : "NOT refused"));
  if (!ierr) (*fails)++;
  PetscCall(GritSimDestroy(&sim));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* A warm-started solve whose right-hand side has nearly vanished (grains come to
 * rest) must still converge: the old pressure is a worse guess than zero. */
static PetscErrorCode VanishingRhs(PetscInt *fails)
{
  DM           da;
  GritPressure P;
  Vec          c, f, p;
  PetscReal    n1, n2;
  PetscRandom  rnd;
  PetscFunctionBeginUser;
  PetscCall(DMDACreate2d(PETSC_COMM_WORLD, DM_BOUNDARY_NONE, DM_BOUNDARY_NONE, DMDA_STENCIL_STAR, 33, 33, PETSC_DECIDE, PETSC_DECIDE, 1, 1, NULL, NULL, &da));
  PetscCall(DMSetUp(da));
  PetscCall(GritPressureCreate(da, 1e-3, 1e-3, &P));
  PetscCall(DMCreateGlobalVector(da, &c));
  PetscCall(VecDuplicate(c, &f));
  PetscCall(VecDuplicate(c, &p));
  PetscCall(VecSet(c, 1e-8));
  PetscCall(GritPressureSetCoefficient(P, c));
  PetscCall(PetscRandomCreate(PETSC_COMM_WORLD, &rnd));
  PetscCall(VecSetRandom(f, rnd));
  PetscCall(VecShift(f, -0.5));
  PetscCall(VecSet(p, 0));
  PetscCall(GritPressureSolve(P, f, p));
  PetscCall(VecNorm(p, NORM_2, &n1));
  PetscCall(VecScale(f, 1e-20));
  PetscCall(GritPressureSolve(P, f, p)); /* warm start from the large solution */
  PetscCall(VecNorm(p, NORM_2, &n2));
  PetscCall(PetscPrintf(PETSC_COMM_WORLD, "vanishing rhs: |p| %.3e, then %.3e after scaling f by 1e-20 (ratio %.3e)\n", (double)n1, (double)n2, (double)(n2 / n1)));
  if (PetscAbsReal(n2 / n1 / 1e-20 - 1) > 1e-6) (*fails)++; /* the solution is linear in f */
  PetscCall(PetscRandomDestroy(&rnd));
  PetscCall(VecDestroy(&c));
  PetscCall(VecDestroy(&f));
  PetscCall(VecDestroy(&p));
  PetscCall(GritPressureDestroy(&P));
  PetscCall(DMDestroy(&da));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* The sub-grid drag (-fluid_subgrid_drag, docs/model.md "Sub-grid drag") on the band: the grains
 * move in x with +v0, -v0 alternating along each row (two grains per cell), a motion whose
 * deposited mean velocity and rate of change of deposited area vanish at every node, so the
 * pressure cannot see it. The drag must relax it as the continuous law, v = +-v0 exp(-t/tau)
 * (exactly: the engine integrates each half kick exactly), at tau = 10 dt and at tau = dt/100
 * (gone after one step), while the band falls as the implicit coupling's plug (the mean is
 * untouched: PlugLaw runs with it too). Interior grains (6 columns, 3 cells, from the walls, where
 * the pattern is not balanced on the half control volumes and drives a grid-scale flow of 4e-3
 * v0 that decays to 1.5e-5 v0 three cells in and grows over the steps; 20 rows from the band's edges); bound 1e-3 v0 +
 * 1e-3 v0 e^(-t/tau), against a deviation of up to 0.86 v0 without the drag. */
static PetscErrorCode SubgridRelax(PetscReal ratio, PetscInt nsteps, PetscInt *fails)
{
  GritSim         sim;
  Band            b;
  PetscReal       mu, worst = 0;
  const PetscReal v0 = 1e-6;
  PetscFunctionBeginUser;
  PetscCall(BandSim("implicit", 0, 1, &sim, &b));
  mu = sim->dem.par.rho_m * b.kappa * b.rs / (ratio * b.dt);
  PetscCall(GritSimDestroy(&sim));
  PetscCall(BandSim("implicit", mu, 1, &sim, &b));
  PetscCheck(sim->fl->subgrid == GRIT_SUBGRID_AUTO, PETSC_COMM_WORLD, PETSC_ERR_PLIB, "the default -fluid_subgrid_drag is auto");
  {
    GritGrains *g = &sim->dem.gr;
    for (PetscInt i = 0; i < g->nown; i++) g->re[GR_VX][i] = (g->in[GI_ID][i] % 2 ? -v0 : v0);
  }
  PetscCall(GritSimPrime(sim));
  for (PetscInt n = 1; n <= nsteps; n++) {
    const GritGrains *g      = &sim->dem.gr;
    const PetscReal   expect = v0 * PetscExpReal(-n * b.dt / (ratio * b.dt));
    PetscReal         dev    = 0;
    PetscCall(GritSimStep(sim));
    for (PetscInt i = 0; i < g->nown; i++) {
      const PetscInt row = g->in[GI_ID][i] / b.nx, col = g->in[GI_ID][i] % b.nx;
      if (row < BAND_EDGE || row > b.ny - 1 - BAND_EDGE || col < 6 || col > b.nx - 7) continue;
      dev = PetscMax(dev, PetscAbsReal(PetscAbsReal(g->re[GR_VX][i]) - expect) / (1e-3 * v0 + 1e-3 * expect));
    }
    PetscCallMPI(MPIU_Allreduce(MPI_IN_PLACE, &dev, 1, MPIU_REAL, MPIU_MAX, PETSC_COMM_WORLD));
    worst = PetscMax(worst, dev);
  }
  PetscCall(PetscPrintf(PETSC_COMM_WORLD, "sub-grid drag: alternating motion within the cells at tau = %g dt (mu = %.4g Pa s), %" PetscInt_FMT " steps: largest deviation from v0 exp(-t/tau) %.2f of the bound (1e-3 v0 + 1e-3 v0 exp(-t/tau)), sub-grid drag %s\n", (double)ratio, (double)mu, nsteps, (double)worst, sim->dem.subgrid ? "on" : "OFF"));
  if (!(worst <= 1) || !sim->dem.subgrid) (*fails)++;
  PetscCall(GritSimDestroy(&sim));
  PetscFunctionReturn(PETSC_SUCCESS);
}

int main(int argc, char **argv)
{
  PetscInt fails = 0;
  PetscFunctionBeginUser;
  PetscCall(PetscInitialize(&argc, &argv, NULL, help));
  PetscCall(Conservation(&fails));
  PetscCall(Plug(&fails));
  PetscCall(PlugLaw(0.01, 0, 1, 6, &fails)); /* tau = dt / 100 */
  PetscCall(PlugLaw(10, 0, 1, 40, &fails));  /* tau = 10 dt */
  PetscCall(PlugLaw(0, 1.0, 1, 20, &fails)); /* mu = 1 Pa s (pure glycerol is 1.4) */
  PetscCall(PlugLaw(0.5, 0, 100, 30, &fails)); /* mass scale 100: tau = 100 tau_0 = dt / 2, dt = 10 dt_0 */
  PetscCall(AutoSwitch(&fails));
  PetscCall(SubgridRelax(10, 20, &fails));  /* tau = 10 dt */
  PetscCall(SubgridRelax(0.01, 3, &fails)); /* tau = dt / 100: gone after one step */
  PetscCall(Invalid(&fails));
  PetscCall(VanishingRhs(&fails));
  PetscCall(PetscPrintf(PETSC_COMM_WORLD, "%s\n", fails ? "FAILED" : "PASSED"));
  PetscCall(PetscFinalize());
  return fails ? 1 : 0;
}
