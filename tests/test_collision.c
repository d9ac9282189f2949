static const char help[] = "Verification of the contact law and the integrator (model.md section 7):\n"
                           "  restitution and contact time of grain-grain and grain-wall collisions against\n"
                           "  e and t_c = pi/sqrt(k/m_eff - (gamma/2m_eff)^2), and the O(dt^2) energy error\n"
                           "  of velocity Verlet with undamped contacts.\n";

/* Tolerances (derived in docs/verification.md):
 *  - The dashpot force jumps by gamma*v_n when a contact opens and closes; a jump
 *    inside a step changes the impulse by at most gamma |v_n| dt, so the measured
 *    e is within (1+e) * 2 zeta omega0 dt of the exact one (first order).
 *  - Contact time is sampled on the step grid: |n dt - t_c| <= dt (+ O(dt^2)).
 *  - Energy error of velocity Verlet: bounded and O(dt^2); the order fitted over
 *    dt = t_c/10 ... t_c/320 must lie within 2 +- 0.3. */
#include "run/run.h"

typedef struct {
  PetscReal e, tc, dt, ebound, omega0;
} Result;

/* Two equal grains head-on (wall = 0), or one grain onto the bottom wall (wall = 1). */
static PetscErrorCode Collide(PetscInt wall, PetscReal steps_per_tc, Result *res)
{
  GritSim   sim;
  PetscReal v0 = 0.05, vbefore, vafter = 0, pos[2], vel[2];
  PetscInt  nover = 0, inside = 0, done = 0;
  char      opts[512];
  PetscFunctionBeginUser;
  PetscCall(PetscOptionsClear(NULL));
  PetscCall(PetscSNPrintf(opts, sizeof(opts), "-cell_width 0.02 -cell_height 0.02 -grain_count %d -grain_diameter 1e-3 -grain_spread 0 -grain_stiffness 1000 -grain_gravity 0 -init_type none -dem_steps_per_contact %g -dem_t_final 1", wall ? 1 : 2, (double)steps_per_tc));
  PetscCall(PetscOptionsInsertString(NULL, opts));
  PetscCall(GritSimCreate(PETSC_COMM_WORLD, &sim));
  PetscCall(GritSimSetFromOptions(sim));
  PetscCall(GritSimSetUpModules(sim));
  {
    const PetscReal a = 0.5e-3, gap = 0.3e-3; /* start a bit apart, off the step grid */
    if (wall) PetscCall(GritDemAddGrain(&sim->dem, 0, 0.01, a + gap, 0, -v0, a));
    else {
      PetscCall(GritDemAddGrain(&sim->dem, 0, 0.01 - a - 0.5 * gap, 0.01, v0, 0, a));
      PetscCall(GritDemAddGrain(&sim->dem, 1, 0.01 + a + 0.5 * gap, 0.01, -v0, 0, a));
    }
  }
  PetscCall(GritSimPrime(sim));
  vbefore = wall ? v0 : 2 * v0; /* approach speed */
  for (PetscInt s = 0; s < 100000 && !done; s++) {
    PetscCall(GritSimStep(sim));
    if (wall) {
      PetscCall(GritDemGatherById(&sim->dem, GR_Y, pos));
      PetscCall(GritDemGatherById(&sim->dem, GR_VY, vel));
      inside = pos[0] < 0.5e-3;
      if (!inside && nover) { vafter = vel[0]; done = 1; }
    } else {
      PetscReal x[2];
      PetscCall(GritDemGatherById(&sim->dem, GR_X, x));
      PetscCall(GritDemGatherById(&sim->dem, GR_VX, vel));
      inside = x[1] - x[0] < 1e-3;
      if (!inside && nover) { vafter = vel[1] - vel[0]; done = 1; }
    }
    nover += inside;
  }
  PetscCheck(done, PETSC_COMM_WORLD, PETSC_ERR_PLIB, "collision did not finish");
  {
    const PetscReal m    = sim->dem.par.rho_m * PETSC_PI * 0.25e-6 * sim->dem.par.h;
    const PetscReal meff = wall ? m : 0.5 * m;
    const PetscReal z = sim->dem.par.zeta, w0 = PetscSqrtReal(sim->dem.par.k / meff);
    res->omega0 = w0;
    res->tc     = PETSC_PI / (w0 * PetscSqrtReal(1 - z * z)) - nover * sim->dem.dt; /* error */
    res->e      = vafter / vbefore - sim->dem.par.e; /* error */
    res->dt     = sim->dem.dt;
    res->ebound = (1 + sim->dem.par.e) * 2 * z * w0 * sim->dem.dt;
  }
  PetscCall(GritSimDestroy(&sim));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* Undamped contacts: three grains of different sizes on a line between the side
 * walls (g = 0) collide with each other and the walls ~15 times; the largest
 * relative error of KE + elastic energy over the run. The collision sequence is
 * the same at every dt, so the error is a clean function of dt. */
static PetscErrorCode EnergyError(PetscReal steps_per_tc, PetscReal *err)
{
  GritSim   sim;
  PetscReal e0, e, emax = 0;
  char      opts[512];
  PetscFunctionBeginUser;
  PetscCall(PetscOptionsClear(NULL));
  PetscCall(PetscSNPrintf(opts, sizeof(opts), "-cell_width 0.008 -cell_height 0.004 -grain_count 3 -grain_diameter 1e-3 -grain_spread 0.2 -grain_stiffness 1000 -grain_restitution 1 -grain_gravity 0 -init_type none -dem_steps_per_contact %g", (double)steps_per_tc));
  PetscCall(PetscOptionsInsertString(NULL, opts));
  PetscCall(GritSimCreate(PETSC_COMM_WORLD, &sim));
  PetscCall(GritSimSetFromOptions(sim));
  PetscCall(GritSimSetUpModules(sim));
  PetscCall(GritDemAddGrain(&sim->dem, 0, 0.0010, 0.002, 0.10, 0, 0.40e-3));
  PetscCall(GritDemAddGrain(&sim->dem, 1, 0.0035, 0.002, -0.03, 0, 0.60e-3));
  PetscCall(GritDemAddGrain(&sim->dem, 2, 0.0060, 0.002, 0.05, 0, 0.50e-3));
  PetscCall(GritSimPrime(sim));
  PetscCall(GritDemEnergy(&sim->dem, &e0));
  while (sim->dem.t < 0.2) {
    PetscCall(GritSimStep(sim));
    PetscCall(GritDemEnergy(&sim->dem, &e));
    emax = PetscMax(emax, PetscAbsReal(e - e0) / e0);
  }
  *err = emax;
  PetscCall(GritSimDestroy(&sim));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* The elastic energy of a grain pressed into a moving floor: the wall law is the one the forces
 * use (overlap r - (y - floor_y)), so the energy is k delta^2 / 2 exactly, whatever the floor's
 * position (round-off: a few ulps of it). */
static PetscErrorCode FloorEnergy(PetscInt *fails)
{
  GritSim         sim;
  const PetscReal a = 0.5e-3, delta = 2e-6;
  PetscReal       e, k;
  PetscFunctionBeginUser;
  PetscCall(PetscOptionsClear(NULL));
  PetscCall(PetscOptionsInsertString(NULL, "-cell_width 0.02 -cell_height 0.02 -grain_count 1 -grain_diameter 1e-3 -grain_spread 0 -grain_stiffness 1000 -grain_gravity 0 -init_type none -cell_floor_velocity -0.01"));
  PetscCall(GritSimCreate(PETSC_COMM_WORLD, &sim));
  PetscCall(GritSimSetFromOptions(sim));
  PetscCall(GritSimSetUpModules(sim));
  sim->dem.t = 0.05; /* the floor has moved down by 0.5 mm */
  PetscCall(GritDemAddGrain(&sim->dem, 0, 0.01, -0.5e-3 + a - delta, 0, 0, a));
  PetscCall(GritSimPrime(sim));
  PetscCall(GritDemEnergy(&sim->dem, &e));
  k = sim->dem.par.k;
  PetscCall(PetscPrintf(PETSC_COMM_WORLD, "grain on a moving floor (floor at %g m, overlap %g m): elastic energy %.10e J, k delta^2/2 = %.10e J\n", (double)sim->dem.floor_y, (double)delta, (double)e, (double)(0.5 * k * delta * delta)));
  /* the overlap comes from coordinates of ~1e-3 m: a few ulps (1e-19 m) each, 1e-13 of delta; 1e-10 leaves room */
  if (!(PetscAbsReal(e - 0.5 * k * delta * delta) <= 1e-10 * 0.5 * k * delta * delta)) (*fails)++;
  PetscCall(GritSimDestroy(&sim));
  PetscFunctionReturn(PETSC_SUCCESS);
}

int main(int argc, char **argv)
{
  PetscInt fails = 0;
  PetscFunctionBeginUser;
  PetscCall(PetscInitialize(&argc, &argv, NULL, help));
  for (PetscInt wall = 0; wall < 2; wall++) {
    const PetscReal spt[] = {10, 15, 25, 50, 100}; /* 10 and 15: the time steps -dem_steps_per_contact 10, 15 that issue 12 measures on the thesis observables */
    Result          r[PETSC_STATIC_ARRAY_LENGTH(spt)];
    for (PetscInt k = 0; k < (PetscInt)PETSC_STATIC_ARRAY_LENGTH(spt); k++) {
      PetscCall(Collide(wall, spt[k], &r[k]));
      PetscCall(PetscPrintf(PETSC_COMM_WORLD, "%s dt = t_c/%3g: e error %+.3e (bound %.3e), contact time error %+.3e s (bound dt = %.3e s)\n", wall ? "grain-wall " : "grain-grain", (double)spt[k], (double)r[k].e, (double)r[k].ebound, (double)r[k].tc, (double)r[k].dt));
      if (PetscAbsReal(r[k].e) > r[k].ebound) fails++;
      if (PetscAbsReal(r[k].tc) > r[k].dt * (1 + 0.1)) fails++;
    }
  }
  {
    PetscReal err[6], spt[6] = {10, 20, 40, 80, 160, 320};
    for (PetscInt k = 0; k < 6; k++) PetscCall(EnergyError(spt[k], &err[k]));
    for (PetscInt k = 0; k < 6; k++) PetscCall(PetscPrintf(PETSC_COMM_WORLD, "undamped dt = t_c/%g: max relative energy error %.3e\n", (double)spt[k], (double)err[k]));
    { /* least-squares slope of log(err) against log(dt): the phase at which contacts open varies with dt, so single halvings are noisy */
      PetscReal sx = 0, sy = 0, sxx = 0, sxy = 0, order;
      for (PetscInt k = 0; k < 6; k++) {
        const PetscReal lx = PetscLogReal(1 / spt[k]), ly = PetscLogReal(err[k]);
        sx += lx; sy += ly; sxx += lx * lx; sxy += lx * ly;
      }
      order = (6 * sxy - sx * sy) / (6 * sxx - sx * sx);
      PetscCall(PetscPrintf(PETSC_COMM_WORLD, "observed order of the energy error %.3f (expected 2 +- 0.3)\n", (double)order));
      if (PetscAbsReal(order - 2) > 0.3) fails++;
    }
  }
  PetscCall(FloorEnergy(&fails));
  PetscCall(PetscPrintf(PETSC_COMM_WORLD, "%s\n", fails ? "FAILED" : "PASSED"));
  PetscCall(PetscFinalize());
  return fails ? 1 : 0;
}
