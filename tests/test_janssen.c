static const char help[] = "Janssen: a column of grains sliding down along the plates saturates its vertical\n"
                           "stress with depth as 1 - exp(-z/l). For this model (docs/model.md) the slice\n"
                           "balance h d(s_yy)/dz = rho' g phi2 h - 2 gamma lambda P gives\n"
                           "  l = h / (gamma lambda (1 + K)),  K = s_xx / s_yy (measured),\n"
                           "when the friction is fully mobilised: the column rests on a floor moving down\n"
                           "slowly, so every grain slides and its friction is at its cap.\n";
/* The stress in horizontal slabs comes from the contacts: s_ab = sum l_a F_b /
 * (W dz h) over contacts whose contact point lies in the slab (l = branch
 * vector). The column is a settled polydisperse packing on a floor that moves
 * down at 2 mm/s (a grain moves ~0.9 d in the run: always sliding). l and s_inf
 * are fitted to s_yy(z) by least squares. (A column at rest is statically
 * indeterminate: friction anywhere below the cap, and no law to test.)
 * Tolerances from the sampling noise: a slab (4 d x 20 d) holds ~80 grains, so
 * its stress scatters by ~1/sqrt(80) = 11 %; the profile is averaged over 3
 * packings (seeds): 6.4 % per slab. s_inf averages ~15 saturated slabs (~2 %,
 * allowed 10 %); l rests on the ~3 slabs of the rise (6.4 %/sqrt(3) with a
 * leverage of ~2 is ~7 %: allowed 15 %, as one packing alone was seen 17 % off). */
#include "run/run.h"
#include "dem/dem_impl.h"

/* One packing (seed): settle, slide on the descending floor, add its slab stresses. */
static PetscErrorCode Column(PetscInt seed, PetscInt NS, PetscReal dz, PetscReal d, PetscReal W, PetscReal *sxx, PetscReal *syy, PetscReal *Hsum, PetscReal *phisum, GritParams *par, GritPlate *pl, int argc, char **argv)
{
  GritSim   sim;
  PetscReal ytop = 0, phiA = 0, lsxx[64], lsyy[64];
  char      opts[1024];
  PetscFunctionBeginUser;
  PetscCall(PetscOptionsClear(NULL));
  PetscCall(PetscSNPrintf(opts, sizeof(opts), "-cell_width %.17g -cell_height %.17g -grain_diameter %.17g -grain_count 1600 -grain_impact_velocity 0.05 -init_type settle -init_flip 0 -init_cache 0 -init_seed %d -plate_janssen 1 -cell_floor_velocity -2e-3 -dem_steps_per_contact 20", (double)W, (double)(160 * d), (double)d, (int)seed));
  PetscCall(PetscOptionsInsertString(NULL, opts));
  PetscCall(PetscOptionsSetValue(NULL, "-plate_friction", "0.5")); /* overridable on the command line */
  PetscCall(PetscOptionsInsert(NULL, &argc, &argv, NULL));
  PetscCall(GritSimCreate(PETSC_COMM_WORLD, &sim));
  PetscCall(GritSimSetFromOptions(sim));
  PetscCall(GritSimSetUp(sim));
  /* the floor moves down slowly: the whole column slides along the plates, so
     every grain's friction is at its cap (kinetic) - Janssen's assumption */
  while (sim->dem.t < 0.06) PetscCall(GritSimStep(sim));
  PetscCall(PetscPrintf(PETSC_COMM_WORLD, "seed %d: column sliding on a floor at %g m/s for %g s (%" PetscInt_FMT " steps)\n", (int)seed, (double)sim->dem.par.floor_v, (double)sim->dem.t, sim->dem.step));
  {
    const GritGrains  *g = &sim->dem.gr;
    const struct _n_GritContact *ct = sim->dem.ct;
    const PetscReal   *x = g->re[GR_X], *y = g->re[GR_Y], *r = g->re[GR_R];
    for (PetscInt i = 0; i < g->nown; i++) ytop = PetscMax(ytop, y[i] + r[i]);
    PetscCallMPI(MPIU_Allreduce(MPI_IN_PLACE, &ytop, 1, MPIU_REAL, MPIU_MAX, PETSC_COMM_WORLD));
    PetscCall(PetscArrayzero(lsxx, NS));
    PetscCall(PetscArrayzero(lsyy, NS));
    for (PetscInt p = 0; p < g->nown + g->nghost; p++) {
      const PetscInt i = ct->order[p];
      for (PetscInt q = ct->nstart[p]; q < ct->nstart[p + 1]; q++) {
        const PetscInt  j  = ct->nbr[q];
        const PetscReal lx = x[i] - x[j], ly = y[i] - y[j], rs = r[i] + r[j], l2 = lx * lx + ly * ly;
        if (l2 < rs * rs) {
          const PetscReal l = PetscSqrtReal(l2), f = sim->dem.par.k * (rs - l) / l; /* F = f (lx, ly) */
          const PetscReal yc = y[j] + ly * r[j] / rs, w = (i < g->nown && j < g->nown) ? 1 : 0.5;
          const PetscInt  b  = (PetscInt)((ytop - yc) / dz);
          if (b >= 0 && b < NS) {
            lsxx[b] += w * lx * f * lx;
            lsyy[b] += w * ly * f * ly;
          }
        }
      }
    }
    for (PetscInt i = 0; i < g->nown; i++) { /* side walls: branch a, force k ov, horizontal */
      PetscReal      o[4];
      const PetscInt b = (PetscInt)((ytop - y[i]) / dz);
      GritWallOverlaps(x[i], y[i], r[i], sim->dem.par.W, sim->dem.par.H, sim->dem.floor_y, o);
      if (b >= 0 && b < NS) {
        if (o[0] > 0) lsxx[b] += (r[i] - o[0]) * sim->dem.par.k * o[0];
        if (o[1] > 0) lsxx[b] += (r[i] - o[1]) * sim->dem.par.k * o[1];
      }
      phiA += PETSC_PI * r[i] * r[i];
    }
    PetscCallMPI(MPIU_Allreduce(MPI_IN_PLACE, lsxx, (PetscMPIInt)NS, MPIU_REAL, MPIU_SUM, PETSC_COMM_WORLD));
    PetscCallMPI(MPIU_Allreduce(MPI_IN_PLACE, lsyy, (PetscMPIInt)NS, MPIU_REAL, MPIU_SUM, PETSC_COMM_WORLD));
    PetscCallMPI(MPIU_Allreduce(MPI_IN_PLACE, &phiA, 1, MPIU_REAL, MPIU_SUM, PETSC_COMM_WORLD));
    for (PetscInt b = 0; b < NS; b++) {
      sxx[b] += lsxx[b] / (W * dz * sim->dem.par.h);
      syy[b] += lsyy[b] / (W * dz * sim->dem.par.h);
    }
    *Hsum += ytop;
    *phisum += phiA / (W * ytop);
    *par = sim->dem.par;
    *pl  = sim->dem.pl;
  }
  PetscCall(GritSimDestroy(&sim));
  PetscFunctionReturn(PETSC_SUCCESS);
}

int main(int argc, char **argv)
{
  const PetscInt NS = 60, NSEED = 3;
  PetscInt       fails = 0;
  PetscReal      sxx[60], syy[60], dz, d = 1.4e-4, W = 20 * d, Hsum = 0, phisum = 0;
  GritParams     par;
  GritPlate      pl;
  PetscFunctionBeginUser;
  PetscCall(PetscInitialize(&argc, &argv, NULL, help));
  dz = 4 * d;
  PetscCall(PetscArrayzero(sxx, NS));
  PetscCall(PetscArrayzero(syy, NS));
  for (PetscInt seed = 1; seed <= NSEED; seed++) PetscCall(Column(seed, NS, dz, d, W, sxx, syy, &Hsum, &phisum, &par, &pl, argc, argv));
  for (PetscInt b = 0; b < NS; b++) {
    sxx[b] /= NSEED;
    syy[b] /= NSEED;
  }
  {
    const PetscReal H    = Hsum / NSEED;           /* column height */
    const PetscInt  nb   = (PetscInt)(H / dz) - 1; /* full slabs above the floor layer */
    const PetscReal phi2 = phisum / NSEED;
    const PetscReal rhog = (par.rho_m - par.rho_f) * par.g;
    PetscReal       K = 0, best = PETSC_MAX_REAL, lfit = 0, sinf = 0, lpred, kx = 0, ky = 0;
    /* K over the lower half of the column (saturated) */
    for (PetscInt b = nb / 2; b < nb; b++) { kx += sxx[b]; ky += syy[b]; }
    K     = kx / ky;
    lpred = par.h / (pl.gamma * pl.lambda * (1 + K));
    /* least squares: s_yy(z) = s_inf (1 - exp(-z/l)), z at slab centres; s_inf for each l in closed form */
    for (PetscReal l = 0.2 * lpred; l < 5 * lpred; l *= 1.002) {
      PetscReal sf = 0, ff = 0, res = 0;
      for (PetscInt b = 0; b < nb; b++) {
        const PetscReal z = (b + 0.5) * dz, f = 1 - PetscExpReal(-z / l);
        sf += syy[b] * f;
        ff += f * f;
      }
      for (PetscInt b = 0; b < nb; b++) {
        const PetscReal z = (b + 0.5) * dz, f = 1 - PetscExpReal(-z / l);
        res += PetscSqr(syy[b] - sf / ff * f);
      }
      if (res < best) { best = res; lfit = l; sinf = sf / ff; }
    }
    PetscCall(PetscPrintf(PETSC_COMM_WORLD, "column (mean of %d packings): height %.3e m (%.1f d), phi2 %.3f, K = s_xx/s_yy %.3f\n", (int)NSEED, (double)H, (double)(H / d), (double)phi2, (double)K));
    for (PetscInt b = 0; b < nb; b += 2) PetscCall(PetscPrintf(PETSC_COMM_WORLD, "  z %.3e m  s_yy %.4e Pa  s_xx %.4e Pa  fit %.4e\n", (double)((b + 0.5) * dz), (double)syy[b], (double)sxx[b], (double)(sinf * (1 - PetscExpReal(-(b + 0.5) * dz / lfit)))));
    PetscCall(PetscPrintf(PETSC_COMM_WORLD, "Janssen length: fitted %.4e m, predicted h/(gamma lambda (1+K)) %.4e m, ratio %.3f; s_inf fitted %.4e Pa, predicted rho' g phi2 l %.4e Pa\n", (double)lfit, (double)lpred, (double)(lfit / lpred), (double)sinf, (double)(rhog * phi2 * lpred)));
    if (PetscAbsReal(lfit / lpred - 1) > 0.15 || PetscAbsReal(sinf / (rhog * phi2 * lpred) - 1) > 0.10) fails++;
  }
  PetscCall(PetscPrintf(PETSC_COMM_WORLD, "%s\n", fails ? "FAILED" : "PASSED"));
  PetscCall(PetscFinalize());
  return fails ? 1 : 0;
}
