/* Initial state like the experiment (-init_): a jittered lattice settles as a
 * dry packing at the bottom (-init_pack settle: falling under a drag; relax: FIRE from a
 * compact lattice, soft contacts then the scene's, checked with settle's dynamics), the cell is turned over (in-plane rotation by pi),
 * grains are tagged (horizontal layers, 10 % random tracers) and released.
 * The settled, flipped packing is cached in HDF5 and reused when the
 * parameters it depends on match exactly. Every random number is a hash of
 * (seed, stream, id), so the state does not depend on the rank count. */
#include "run.h"
#include <stddef.h>

static const char *const InitTypes[] = {"settle", "hex", "file", "none", NULL};
static const char *const PackMethods[] = {"settle", "relax", NULL};

#define IN(m) offsetof(GritInit, m)
static const GritOption InitOpts[] = {
  {"-type", GRIT_OPT_ENUM, IN(type), 0, GRIT_INIT_SETTLE, NULL, 0, 0, 0, "-", "Initial state: settle (lattice, settle, flip), hex (touching hex lattice on the floor), file (grains from a grit HDF5 snapshot), none", InitTypes, NULL},
  {"-seed", GRIT_OPT_INT, IN(seed), 0, 4928, NULL, -INFINITY, INFINITY, 0, "-", "Seed of the diameters, jitter and tracers", NULL, "any integer"},
  {"-layers", GRIT_OPT_INT, IN(nlayers), 0, 8, NULL, 1, INFINITY, 0, "-", "Number of horizontal colour layers", NULL, NULL},
  {"-tracer_fraction", GRIT_OPT_REAL, IN(tracer_frac), 0, 0.1, NULL, 0, 1, 0, "-", "Fraction of random tracer grains", NULL, NULL},
  {"-lattice_gap", GRIT_OPT_REAL, IN(lattice_gap), 0, 0.02, NULL, 0, 1, GRIT_OPT_HI_OPEN, "-", "Initial lattice spacing over the largest diameter, minus 1", NULL, NULL},
  {"-hex_spacing", GRIT_OPT_REAL, IN(hex_spacing), 0, 1.0, NULL, 0.5, 4, 0, "-", "Hex lattice spacing in mean diameters, -init_type hex", NULL, NULL},
  {"-settle_time", GRIT_OPT_REAL, IN(settle_tmax), 0, 1.0, NULL, 0, INFINITY, 0, "s", "Longest settling time", NULL, NULL},
  {"-settle_ke", GRIT_OPT_REAL, IN(settle_ke), 0, 1e-3, NULL, 0, INFINITY, GRIT_OPT_LO_OPEN, "-", "Settled when kinetic energy / (N m g d) falls below this", NULL, NULL},
  {"-settle_drag", GRIT_OPT_REAL, IN(settle_drag), 0, -1, "-1 (2 sqrt(g/H), H the packing height)", -INFINITY, INFINITY, 0, "1/s", "Extra linear drag while settling; < 0: 2 sqrt(g/H), H the packing height", NULL, "any (< 0: derived)"},
  {"-jitter_velocity", GRIT_OPT_REAL, IN(vjitter), 0, -1, "-1 (0.01 sqrt(g d))", -INFINITY, INFINITY, 0, "m/s", "Random initial speed; < 0: 0.01 sqrt(g d)", NULL, "any (< 0: derived)"},
  {"-pack", GRIT_OPT_ENUM, IN(pack), 0, GRIT_PACK_SETTLE, NULL, 0, 0, 0, "-", "How -init_type settle makes the packing: settle (a loose lattice falls and settles under a linear drag with the scene's contacts), relax (a compact lattice relaxed to rest by FIRE with soft contacts, then with the scene's, then checked with the settle dynamics; docs/model.md)", PackMethods, NULL},
  {"-pack_fraction", GRIT_OPT_REAL, IN(pack_fraction), 0, 0.8, NULL, 0.5, 0.9, 0, "-", "relax: 2-D solid fraction of the compact start lattice (sets its spacing; the largest grains overlap there)", NULL, NULL},
  {"-pack_overlap", GRIT_OPT_REAL, IN(pack_overlap), 0, 0.08, NULL, 0, 0.2, GRIT_OPT_LO_OPEN, "-", "relax: target overlap of the soft contacts of the first phase, fraction of d (their k holds the static load within it; no soft phase where that k is not below the scene's)", NULL, NULL},
  {"-pack_damping", GRIT_OPT_REAL, IN(pack_damping), 0, 0, NULL, 0, 1, GRIT_OPT_HI_OPEN, "-", "relax: Cundall's local damping alpha added to FIRE: -alpha abs(F_c) sign(v_c) per component; 0: off", NULL, NULL},
  {"-pack_steps_per_contact", GRIT_OPT_REAL, IN(pack_spc), 0, 5, NULL, 5, INFINITY, 0, "-", "relax: contact duration over FIRE's largest time step, for the contacts of each phase (at 4 FIRE did not converge on the full-height strip)", NULL, NULL},
  {"-pack_force", GRIT_OPT_REAL, IN(pack_force), 0, 0.1, NULL, 0, 1, GRIT_OPT_LO_OPEN, "-", "relax: settled when also the unbalanced force, sum abs(F_i) / sum m_i g (gravity with buoyancy), is below this", NULL, NULL},
  {"-pack_max_steps", GRIT_OPT_INT, IN(pack_max_steps), 0, 200000, NULL, 1, INFINITY, 0, "steps", "relax: most steps of the relaxation phases (then it stops unsettled, and says so)", NULL, NULL},
  {"-pack_check_steps", GRIT_OPT_INT, IN(pack_check_steps), 0, 500, NULL, 0, INFINITY, 0, "steps", "relax: steps of the settle dynamics (scene's k and dt, drag -init_settle_drag) at the end; the kinetic energy must stay below -init_settle_ke", NULL, NULL},
  {"-flip", GRIT_OPT_BOOL, IN(flip), 0, 1, NULL, 0, 0, 0, "-", "Turn the settled packing upside down", NULL, NULL},
  {"-cache", GRIT_OPT_BOOL, IN(use_cache), 0, 1, NULL, 0, 0, 0, "-", "Reuse/store the settled packing in -init_cache_dir", NULL, NULL},
  {"-cache_dir", GRIT_OPT_STRING, IN(cache_dir), PETSC_MAX_PATH_LEN, 0, "cache", 0, 0, 0, "-", "Directory of cached packings", NULL, "a writable directory"},
  {"-file", GRIT_OPT_STRING, IN(file), PETSC_MAX_PATH_LEN, 0, "", 0, 0, 0, "-", "Grit HDF5 snapshot to start from, -init_type file", NULL, "a grit snapshot (with -init_type file)"},
};
#undef IN
const GritOptionTable GritInitOptions = {"init_", "Initial state", InitOpts, GRIT_NOPTS(InitOpts), NULL};

PetscErrorCode GritInitSetFromOptions(GritInit *in, MPI_Comm comm)
{
  PetscFunctionBeginUser;
  PetscCall(GritOptionsRead(comm, &GritInitOptions, in));
  PetscCheck(in->type != GRIT_INIT_FILE || in->file[0], comm, PETSC_ERR_ARG_WRONG, "-init_type file needs -init_file FILE");
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* Rows of a triangular lattice of spacing s from the floor; grain id k at the k-th site. With
 * place false only counted: *nsites, the sites up to -grain_count (the check before compute). */
static PetscErrorCode Lattice(GritSim sim, PetscReal s, PetscBool jitter, PetscBool place, PetscInt *nsites)
{
  const GritParams *p  = &sim->dem.par;
  const PetscReal   ay = s * PetscSqrtReal(3.0) / 2;
  const PetscReal   vj = sim->init.vjitter;
  PetscInt          id = 0, row = 0, empty = 0;
  PetscFunctionBeginUser;
  while (id < p->N) {
    const PetscReal y  = p->a_max + row * ay;
    const PetscReal x0 = p->a_max + (row % 2 ? 0.5 * s : 0);
    const PetscInt  id0 = id;
    if (y + p->a_max > p->H) break;
    for (PetscReal x = x0; x + p->a_max <= p->W * (1 + 1e-12) && id < p->N; x += s, id++) {
      if (!place) continue;
      {
        const PetscReal a  = 0.5 * p->d * (1 + p->spread * (2 * GritHashUniform(sim->init.seed, 0, id) - 1));
        const PetscReal jx = jitter ? (GritHashUniform(sim->init.seed, 3, id) - 0.5) * 0.5 * (s - 2 * p->a_max) : 0;
        const PetscReal jy = jitter ? (GritHashUniform(sim->init.seed, 4, id) - 0.5) * 0.5 * (s - 2 * p->a_max) : 0;
        const PetscReal th = 2 * PETSC_PI * GritHashUniform(sim->init.seed, 5, id);
        PetscCall(GritDemAddGrain(&sim->dem, id, x + jx, y + jy, vj * PetscCosReal(th), vj * PetscSinReal(th), jitter ? a : 0.5 * p->d));
      }
    }
    empty = id == id0 ? empty + 1 : 0;
    if (empty == 2) break; /* neither row parity holds a grain: the cell is narrower than a grain */
    row++;
  }
  *nsites = id;
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* A triangular lattice of spacing s holds the 2-D solid fraction (pi/(2 sqrt 3)) (d/s)^2 (1 +
 * spread^2/3) of grains with diameters uniform in d (1 +- spread): the spacing of fraction phi. */
static PetscReal CompactSpacing(const GritParams *p, PetscReal phi)
{
  return p->d * PetscSqrtReal(PETSC_PI / (2 * PetscSqrtReal(3.0)) * (1 + p->spread * p->spread / 3) / phi);
}

/* the lattice spacing of an initial state, 0 when it has none */
static PetscReal LatticeSpacing(GritSim sim)
{
  const GritInit *in = &sim->init;
  if (in->type == GRIT_INIT_SETTLE && in->pack == GRIT_PACK_RELAX) return CompactSpacing(&sim->dem.par, in->pack_fraction);
  if (in->type == GRIT_INIT_SETTLE) return 2 * sim->dem.par.a_max * (1 + in->lattice_gap);
  if (in->type == GRIT_INIT_HEX) return in->hex_spacing * sim->dem.par.d;
  return 0;
}

static PetscErrorCode PlaceLattice(GritSim sim, PetscReal s, PetscBool jitter)
{
  PetscInt n;
  PetscFunctionBeginUser;
  PetscCall(Lattice(sim, s, jitter, PETSC_TRUE, &n));
  PetscCheck(n == sim->dem.par.N, sim->comm, PETSC_ERR_PLIB, "The initial lattice holds %" PetscInt_FMT " of %" PetscInt_FMT " grains (GritInitCheck passed it)", n, sim->dem.par.N);
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* Before any compute (also -grit_check): what the initial state needs - the lattice holds the
 * grains, settling has gravity and a step count that fits, the cache directory is writable,
 * the file to start from is a grit snapshot of -grain_count grains. */
PetscErrorCode GritInitCheck(GritSim sim, PetscBool dry)
{
  GritInit         *in = &sim->init;
  const GritParams *p  = &sim->dem.par;
  const PetscReal   s  = LatticeSpacing(sim);
  PetscFunctionBeginUser;
  if (s > 0) {
    PetscInt n;
    PetscCall(Lattice(sim, s, PETSC_FALSE, PETSC_FALSE, &n));
    PetscCheck(n >= p->N, sim->comm, PETSC_ERR_ARG_OUTOFRANGE, "-grain_count %" PetscInt_FMT " does not fit in the cell: the initial %s lattice (spacing %g m) of the %g m x %g m cell holds %" PetscInt_FMT " grains (reduce -grain_count or %s, or enlarge -cell_width/-cell_height)", p->N,
               in->type == GRIT_INIT_HEX ? "hex" : "settling", (double)s, (double)p->W, (double)p->H, n, in->type == GRIT_INIT_HEX ? "-init_hex_spacing" : in->pack == GRIT_PACK_RELAX ? "raise -init_pack_fraction" : "-init_lattice_gap");
  }
  if (in->type == GRIT_INIT_SETTLE) {
    PetscCheck(in->pack != GRIT_PACK_RELAX || in->pack_max_steps + in->pack_check_steps < PETSC_MAX_INT - 1, sim->comm, PETSC_ERR_ARG_OUTOFRANGE, "Options -init_pack_max_steps %" PetscInt_FMT " + -init_pack_check_steps %" PetscInt_FMT " exceed the largest step count %lld (PetscInt)", in->pack_max_steps, in->pack_check_steps, (long long)PETSC_MAX_INT);
    PetscCheck(p->g > 0, sim->comm, PETSC_ERR_ARG_INCOMP, "Option -grain_gravity = %g with -init_type settle: without gravity the lattice does not settle (it would step for -init_settle_time %g s, %.3g steps, to no end); use -init_type hex or file, or -grain_gravity > 0", (double)p->g, (double)in->settle_tmax, (double)(in->settle_tmax / sim->dem.dt_settle));
    PetscCheck(in->settle_tmax / sim->dem.dt_settle < (PetscReal)PETSC_MAX_INT - 1, sim->comm, PETSC_ERR_ARG_OUTOFRANGE, "Option -init_settle_time = %g s is %.3g time steps of dt = %g s: more than the largest step count %lld (PetscInt)", (double)in->settle_tmax, (double)(in->settle_tmax / sim->dem.dt_settle), (double)sim->dem.dt_settle, (long long)PETSC_MAX_INT);
    if (in->use_cache) {
      const PetscLogDouble one = 16384 + p->N * (5.0 * sizeof(PetscReal) + 3.0 * sizeof(PetscInt));
      if (dry) PetscCall(GritDirCheck(sim->comm, in->cache_dir, "-init_cache_dir", one, "one cached packing", NULL));
      else PetscCall(GritDirPrepare(sim->comm, in->cache_dir, "-init_cache_dir", one, "one cached packing", NULL));
    }
  }
  if (in->type == GRIT_INIT_FILE) PetscCall(GritSnapshotCheckFile(sim->comm, in->file, "-init_file", p->N));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* the settled kinetic-energy threshold, -init_settle_ke N m g d (m of the mean grain) */
static PetscReal SettledKE(GritSim sim)
{
  const GritParams *p     = &sim->dem.par;
  const PetscReal   mmean = p->rho_m * PETSC_PI * 0.25 * p->d * p->d * p->h;
  return sim->init.settle_ke * p->N * mmean * PetscMax(p->g, PETSC_SMALL) * p->d;
}

/* -init_settle_drag, or the default: the drag lets the top of the packing fall its compaction
   distance at a good fraction of free fall (terminal speed g/c = sqrt(g H)/2), yet quenches the
   motion within a few fall times; a drag set by the grain scale, sqrt(g/d), was 60x too slow
   for a 7 cm packing */
static PetscErrorCode SettleDrag(GritSim sim, PetscReal *drag)
{
  GritDem         *dem  = &sim->dem;
  const GritParams *p   = &dem->par;
  PetscReal         ymax = 0;
  PetscFunctionBeginUser;
  for (PetscInt i = 0; i < dem->gr.nown; i++) ymax = PetscMax(ymax, dem->gr.re[GR_Y][i]);
  PetscCallMPI(MPIU_Allreduce(MPI_IN_PLACE, &ymax, 1, MPIU_REAL, MPIU_MAX, sim->comm));
  *drag = sim->init.settle_drag >= 0 ? sim->init.settle_drag : 2 * PetscSqrtReal(p->g / PetscMax(ymax, p->d));
  PetscFunctionReturn(PETSC_SUCCESS);
}

static PetscErrorCode StepOrFail(GritSim sim, const char *what)
{
  GritDem   *dem = &sim->dem;
  GritStatus st;
  PetscFunctionBeginUser;
  PetscCall(GritDemStep(dem, &st));
  PetscCheck(st == GRIT_STATUS_OK, sim->comm, PETSC_ERR_FP, "A grain position became NaN or Inf while %s at step %" PetscInt_FMT ", t = %g s: the contact law is not resolved (check -grain_stiffness, -dem_steps_per_contact, -init_pack_steps_per_contact)", what, dem->step, (double)dem->t);
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* what the packing reached, printed by both methods in the same form (docs/performance.md) */
static PetscErrorCode PrintSettled(GritSim sim, const char *method, PetscLogDouble wall, PetscReal ke, PetscReal ke0, PetscReal fr)
{
  GritDem  *dem = &sim->dem;
  PetscReal ovmax, ovmean;
  PetscFunctionBeginUser;
  PetscCall(GritDemOverlapStats(dem, &ovmax, &ovmean));
  PetscCall(PetscInfo(NULL, "Settled after %g s (%" PetscInt_FMT " steps), KE %g J\n", (double)dem->t, dem->step, (double)ke));
  PetscCall(PetscPrintf(sim->comm, "grit: settled %" PetscInt_FMT " grains (%s) in %g s of simulated time (%" PetscInt_FMT " steps, %.1f s wall), kinetic energy %g J (threshold %g J, ratio %.3g), unbalanced force / weight %.3g, overlap max %.3f %% d, mean %.4f %% d\n", dem->par.N, method, (double)dem->t, dem->step, (double)wall, (double)ke,
                        (double)ke0, (double)(ke / ke0), (double)fr, (double)(100 * ovmax / dem->par.d), (double)(100 * ovmean / dem->par.d)));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* Settle under gravity with an extra drag until the kinetic energy is small: the engine in
 * its settling mode (dry, fixed floor, no plate friction), as the experiment fills the cell. */
static PetscErrorCode Settle(GritSim sim)
{
  GritDem          *dem  = &sim->dem;
  const GritParams *p    = &dem->par;
  const PetscReal   ke0  = SettledKE(sim);
  const PetscReal   tmin = PetscSqrtReal(2 * p->H / PetscMax(p->g, PETSC_SMALL)) * 0.25;
  PetscReal         ke   = 0, drag, fr;
  PetscLogDouble    w0, w1;
  PetscFunctionBeginUser;
  PetscCall(PetscTime(&w0));
  PetscCall(PetscLogStagePush(sim->stage_settle));
  PetscCall(SettleDrag(sim, &drag));
  PetscCall(GritDemSetMode(dem, GRIT_DEM_SETTLE, drag));
  PetscCall(GritDemPrime(dem));
  PetscCall(GritDemForces(dem));
  PetscCall(GritDemAccelerate(dem));
  while (dem->t < sim->init.settle_tmax) {
    PetscCall(StepOrFail(sim, "settling"));
    if (dem->step % 200 == 0) {
      char detail[64];
      PetscCall(GritDemKineticEnergy(dem, &ke));
      if (dem->t > tmin && ke < ke0) break;
      PetscCall(PetscSNPrintf(detail, sizeof detail, "t %.4e s (at least %.3g s, at most %.3g s)", (double)dem->t, (double)tmin, (double)sim->init.settle_tmax));
      PetscCall(GritMonitorSettle(sim, "settle, KE/threshold", ke / ke0, (tmin - dem->t) / dem->dt, (sim->init.settle_tmax - dem->t) / dem->dt, detail));
    }
  }
  PetscCall(GritDemKineticEnergy(dem, &ke));
  PetscCall(GritDemUnbalancedForce(dem, &fr));
  PetscCall(PetscTime(&w1));
  PetscCall(PrintSettled(sim, "settle", w1 - w0, ke, ke0, fr));
  PetscCall(GritDemSetMode(dem, GRIT_DEM_RUN, 0));
  PetscCall(PetscLogStagePop());
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* Relax (-init_pack relax): the grains start on a compact lattice at about the final packing
 * fraction, so none falls far; the packing is brought to rest by local damping (which damps the
 * slow modes of the tall packing as fast as the contact vibrations, per cycle), first with soft
 * contacts (a larger overlap, hence a longer contact time and time step), then with the scene's
 * stiffness; each phase ends when both the kinetic energy and the unbalanced force are below
 * their thresholds. Finally -init_pack_check_steps steps of the settle dynamics (the scene's
 * contact law and time step, the settle drag, no damping) check that it stays settled: the
 * kinetic energy at the end is the one compared with the threshold, as for settle. */
static PetscErrorCode Relax(GritSim sim)
{
  static PetscLogEvent ev[3] = {-1, -1, -1};
  GritDem             *dem   = &sim->dem;
  GritInit            *in    = &sim->init;
  const GritParams     scene = dem->par;
  const PetscReal      dt0 = dem->dt, ke0 = SettledKE(sim);
  const PetscReal      ksoft = PetscMin(scene.k, scene.F_static / (in->pack_overlap * scene.d));
  const char *const    names[3] = {"relax, soft contacts", "relax, scene contacts", "relax, check with the settle dynamics"};
  PetscReal            ke = 0, fr = 0, kemax = 0, drag;
  PetscInt             left = in->pack_max_steps;
  PetscLogDouble       w0, w1;
  PetscBool            settled = PETSC_TRUE;
  PetscFunctionBeginUser;
  if (ev[0] < 0) {
    PetscCall(PetscLogEventRegister("GritPackSoft", DM_CLASSID, &ev[0]));
    PetscCall(PetscLogEventRegister("GritPackStiff", DM_CLASSID, &ev[1]));
    PetscCall(PetscLogEventRegister("GritPackCheck", DM_CLASSID, &ev[2]));
  }
  PetscCall(PetscTime(&w0));
  PetscCall(PetscLogStagePush(sim->stage_settle));
  PetscCall(SettleDrag(sim, &drag));
  PetscCall(PetscPrintf(sim->comm, "grit: packing (relax): compact lattice at 2-D solid fraction %g; soft contacts k = %g N/m (%s), then the scene's k = %g N/m, %g steps per contact, local damping %g; settled at kinetic energy < %g J and unbalanced force / weight < %g\n", (double)in->pack_fraction, (double)ksoft,
                        ksoft < scene.k ? "overlap target -init_pack_overlap" : "no soft phase: the scene's", (double)scene.k, (double)in->pack_spc, (double)in->pack_damping, (double)ke0, (double)in->pack_force));
  for (PetscInt ph = ksoft < scene.k ? 0 : 1; ph < 2; ph++) {
    const PetscReal k  = ph == 0 ? ksoft : scene.k;
    const PetscReal tc = scene.tc * PetscSqrtReal(scene.k / k);
    PetscInt        n  = 0;
    PetscCall(PetscLogEventBegin(ev[ph], 0, 0, 0, 0));
    PetscCall(GritMonitorReset(sim)); /* each phase its own rate and ETA: the measure jumps at the change of stiffness */
    dem->par = scene; /* k from the scene's values, not from a previous phase's */
    PetscCall(GritDemSetMode(dem, GRIT_DEM_SETTLE, 0)); /* first: it sets the settling's own time step, which the phase's replaces */
    PetscCall(GritDemSetContactLaw(dem, k, tc / in->pack_spc));
    PetscCall(GritDemSetDamping(dem, in->pack_damping));
    PetscCall(GritDemPrime(dem));
    PetscCall(GritDemForces(dem));
    PetscCall(GritDemAccelerate(dem));
    /* FIRE with its usual parameters: N_min 5, f_inc 1.1, f_dec 0.5, alpha_start 0.1, f_alpha
       0.99; dt from dt_max/5 up to dt_max = t_c / -init_pack_steps_per_contact */
    PetscReal dtmax = dem->dt, a = 0.1, P;
    PetscInt  npos  = 0;
    dem->dt         = 0.2 * dtmax;
    for (settled = PETSC_FALSE; !settled && left > 0; n++, left--) {
      PetscCall(StepOrFail(sim, "packing"));
      PetscCall(GritDemFirePower(dem, &P));
      if (P > 0) {
        PetscCall(GritDemFireMix(dem, a, PETSC_FALSE));
        if (++npos > 5) {
          dem->dt = PetscMin(1.1 * dem->dt, dtmax);
          a *= 0.99;
        }
      } else {
        PetscCall(GritDemFireMix(dem, a, PETSC_TRUE));
        npos    = 0;
        dem->dt = PetscMax(0.5 * dem->dt, 0.02 * dtmax);
        a       = 0.1;
      }
      if (dem->step % 100 == 0) {
        char detail[96];
        PetscCall(GritDemKineticEnergy(dem, &ke));
        PetscCall(GritDemUnbalancedForce(dem, &fr));
        settled = (PetscBool)(ke < ke0 && fr < in->pack_force);
        PetscCall(PetscSNPrintf(detail, sizeof detail, "KE/threshold %.3e  force/threshold %.3e", (double)(ke / ke0), (double)(fr / in->pack_force)));
        PetscCall(GritMonitorSettle(sim, names[ph], PetscMax(ke / ke0, fr / in->pack_force), 0, left, detail));
      }
    }
    PetscCall(PetscLogEventEnd(ev[ph], 0, 0, 0, 0));
    PetscCall(PetscPrintf(sim->comm, "grit: packing (%s): %s after %" PetscInt_FMT " steps of dt %g s, kinetic energy / threshold %.3g, unbalanced force / weight %.3g\n", names[ph], settled ? "at rest" : "NOT at rest (-init_pack_max_steps reached)", n, (double)dem->dt, (double)(ke / ke0), (double)fr));
  }
  dem->par = scene; /* bit for bit the scene's contact law and time step */
  dem->dt  = dt0;
  PetscCall(PetscLogEventBegin(ev[2], 0, 0, 0, 0));
  PetscCall(GritMonitorReset(sim));
  PetscCall(GritDemSetMode(dem, GRIT_DEM_SETTLE, drag));
  PetscCall(GritDemPrime(dem));
  PetscCall(GritDemForces(dem));
  PetscCall(GritDemAccelerate(dem));
  for (PetscInt n = 1; n <= in->pack_check_steps; n++) {
    PetscCall(StepOrFail(sim, "checking the packing"));
    if (n % 100 == 0 || n == in->pack_check_steps) {
      PetscCall(GritDemKineticEnergy(dem, &ke));
      kemax = PetscMax(kemax, ke);
      PetscCall(GritMonitorSettle(sim, names[2], ke / ke0, 0, in->pack_check_steps - n, ""));
    }
  }
  PetscCall(PetscLogEventEnd(ev[2], 0, 0, 0, 0));
  PetscCall(GritDemKineticEnergy(dem, &ke));
  PetscCall(GritDemUnbalancedForce(dem, &fr));
  PetscCall(PetscTime(&w1));
  if (in->pack_check_steps > 0) PetscCall(PetscPrintf(sim->comm, "grit: packing (%s): %" PetscInt_FMT " steps, largest kinetic energy / threshold %.3g%s\n", names[2], in->pack_check_steps, (double)(kemax / ke0), kemax < ke0 ? "" : " (NOT settled)"));
  PetscCall(PrintSettled(sim, "relax", w1 - w0, ke, ke0, fr));
  PetscCall(GritDemSetMode(dem, GRIT_DEM_RUN, 0));
  PetscCall(PetscLogStagePop());
  PetscFunctionReturn(PETSC_SUCCESS);
}

static PetscErrorCode Flip(GritSim sim)
{
  GritDem    *dem = &sim->dem;
  GritGrains *g   = &dem->gr;
  PetscFunctionBeginUser;
  for (PetscInt i = 0; i < g->nown; i++) {
    g->re[GR_X][i] = dem->par.W - g->re[GR_X][i];
    g->re[GR_Y][i] = dem->par.H - g->re[GR_Y][i];
  }
  PetscCall(GritDomainRedistribute(&dem->dom, g, dem->par.N));
  PetscFunctionReturn(PETSC_SUCCESS);
}

static PetscErrorCode Rest(GritSim sim)
{
  GritGrains *g = &sim->dem.gr;
  PetscFunctionBeginUser;
  for (PetscInt i = 0; i < g->nown; i++) g->re[GR_VX][i] = g->re[GR_VY][i] = g->re[GR_AX][i] = g->re[GR_AY][i] = 0;
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* Horizontal layers of equal thickness over the packing (0 at its bottom) and random tracers. */
static PetscErrorCode Tag(GritSim sim)
{
  GritGrains *g = &sim->dem.gr;
  PetscReal   lim[2] = {PETSC_MAX_REAL, PETSC_MAX_REAL}; /* min y, -max y */
  PetscFunctionBeginUser;
  for (PetscInt i = 0; i < g->nown; i++) {
    lim[0] = PetscMin(lim[0], g->re[GR_Y][i]);
    lim[1] = PetscMin(lim[1], -g->re[GR_Y][i]);
  }
  PetscCallMPI(MPIU_Allreduce(MPI_IN_PLACE, lim, 2, MPIU_REAL, MPIU_MIN, sim->comm));
  {
    const PetscReal y0 = lim[0], span = PetscMax(-lim[1] - lim[0], PETSC_SMALL);
    for (PetscInt i = 0; i < g->nown; i++) {
      PetscInt l = (PetscInt)PetscFloorReal((g->re[GR_Y][i] - y0) / span * sim->init.nlayers);
      g->in[GI_LAYER][i]  = PetscMin(PetscMax(l, 0), sim->init.nlayers - 1);
      g->in[GI_TRACER][i] = GritHashUniform(sim->init.seed, 2, g->in[GI_ID][i]) < sim->init.tracer_frac;
    }
  }
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* Everything the settled packing depends on, as text; its hash names the cache file. */
static PetscErrorCode CacheKey(GritSim sim, char *key, size_t len, char *path, size_t plen)
{
  const GritParams *p  = &sim->dem.par;
  const GritInit   *in = &sim->init;
  uint64_t          h  = 1469598103934665603ULL;
  PetscFunctionBeginUser;
  PetscCall(PetscSNPrintf(key, len, "settle-v2 W=%.17g H=%.17g h=%.17g N=%" PetscInt_FMT " d=%.17g spread=%.17g rho_m=%.17g rho_f=%.17g e=%.17g k=%.17g g=%.17g dt=%.17g seed=%" PetscInt_FMT " gap=%.17g tmax=%.17g ke=%.17g drag=%.17g vj=%.17g flip=%d",
                          (double)p->W, (double)p->H, (double)p->h, p->N, (double)p->d, (double)p->spread, (double)p->rho_m, (double)p->rho_f, (double)p->e, (double)p->k, (double)p->g, (double)sim->dem.dt_settle, in->seed, (double)in->lattice_gap, (double)in->settle_tmax,
                          (double)in->settle_ke, (double)in->settle_drag, (double)in->vjitter, (int)in->flip));
  if (in->pack == GRIT_PACK_RELAX) { /* the method and its parameters; settle keeps its key of before (its caches stay valid) */
    size_t n;
    PetscCall(PetscStrlen(key, &n));
    PetscCall(PetscSNPrintf(key + n, len - n, " pack=relax-v1 fraction=%.17g overlap=%.17g damping=%.17g spc=%.17g force=%.17g max_steps=%" PetscInt_FMT " check_steps=%" PetscInt_FMT, (double)in->pack_fraction, (double)in->pack_overlap, (double)in->pack_damping, (double)in->pack_spc, (double)in->pack_force, in->pack_max_steps,
                            in->pack_check_steps));
  }
  for (const char *c = key; *c; c++) h = (h ^ (unsigned char)*c) * 1099511628211ULL;
  PetscCall(PetscSNPrintf(path, plen, "%s/packing-%016llx.h5", in->cache_dir, (unsigned long long)h));
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritInitApply(GritSim sim)
{
  GritInit *in  = &sim->init;
  GritDem  *dem = &sim->dem;
  PetscFunctionBeginUser;
  if (in->vjitter < 0) in->vjitter = 0.01 * PetscSqrtReal(dem->par.g * dem->par.d);
  switch ((GritInitType)in->type) {
  case GRIT_INIT_NONE:
    break;
  case GRIT_INIT_HEX:
    PetscCall(PlaceLattice(sim, LatticeSpacing(sim), PETSC_FALSE));
    PetscCall(Tag(sim));
    break;
  case GRIT_INIT_FILE: {
    PetscReal t;
    char      src[PETSC_MAX_PATH_LEN + 32];
    PetscCall(GritSnapshotReadGrains(dem, in->file, &t, NULL, NULL)); /* keeps the file's tags */
    PetscCall(PetscSNPrintf(src, sizeof src, "%s (-init_file)", in->file));
    PetscCall(GritDemCheckGrains(dem, src)); /* the radii against the neighbour search, before any force */
  } break;
  case GRIT_INIT_SETTLE: {
    char      key[2048], path[PETSC_MAX_PATH_LEN];
    PetscBool match = PETSC_FALSE, exists = PETSC_FALSE;
    PetscCall(CacheKey(sim, key, sizeof(key), path, sizeof(path)));
    if (in->use_cache) PetscCall(PetscTestFile(path, 'r', &exists));
    if (exists) {
      PetscReal t;
      PetscCall(GritSnapshotReadGrains(dem, path, &t, &match, key));
      if (match) PetscCall(PetscPrintf(sim->comm, "grit: reusing the settled packing %s\n", path));
      else {
        PetscCall(PetscPrintf(sim->comm, "grit: cached packing %s does not match the parameters: settling again\n", path));
        dem->gr.nown = dem->gr.nghost = 0;
      }
    }
    if (!match) {
      PetscCall(PlaceLattice(sim, LatticeSpacing(sim), PETSC_TRUE));
      if (in->pack == GRIT_PACK_RELAX) PetscCall(Relax(sim));
      else PetscCall(Settle(sim));
      PetscCall(GritMonitorReset(sim));
      if (in->flip) PetscCall(Flip(sim));
      PetscCall(Rest(sim));
      dem->t    = 0;
      dem->step = 0;
      if (in->use_cache) { /* the directory was proven writable before settling (GritInitCheck) */
        PetscCall(GritSnapshotWrite(dem, NULL, path, NULL, key));
        PetscCall(PetscPrintf(sim->comm, "grit: cached the settled packing in %s\n", path));
      }
    }
    PetscCall(Tag(sim));
  } break;
  }
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* ---- checkpoint: nothing to save (the state is the grains'), but a restart must continue the
   run that this initial state began: its parameters are part of the scene fingerprint ---- */
static PetscErrorCode InitFingerprint(void *ctx, GritFingerprint *fp)
{
  GritInit *in = (GritInit *)ctx;
  PetscFunctionBeginUser;
  PetscCall(GritFingerprintAdd(fp, "scene_init_type", "-init_type (0 settle, 1 hex, 2 file, 3 none)", in->type));
  PetscCall(GritFingerprintAdd(fp, "scene_init_seed", "-init_seed", in->seed));
  PetscCall(GritFingerprintAdd(fp, "scene_init_layers", "-init_layers", in->nlayers));
  PetscCall(GritFingerprintAdd(fp, "scene_init_tracer_fraction", "-init_tracer_fraction", in->tracer_frac));
  if (in->type == GRIT_INIT_SETTLE) {
    PetscCall(GritFingerprintAdd(fp, "scene_init_lattice_gap", "-init_lattice_gap", in->lattice_gap));
    PetscCall(GritFingerprintAdd(fp, "scene_init_settle_time", "-init_settle_time (s)", in->settle_tmax));
    PetscCall(GritFingerprintAdd(fp, "scene_init_settle_ke", "-init_settle_ke", in->settle_ke));
    PetscCall(GritFingerprintAdd(fp, "scene_init_settle_drag", "-init_settle_drag (1/s)", in->settle_drag));
    PetscCall(GritFingerprintAdd(fp, "scene_init_flip", "-init_flip", in->flip));
    if (in->pack == GRIT_PACK_RELAX) { /* absent for settle: its checkpoints of before still restart */
      PetscCall(GritFingerprintAdd(fp, "scene_init_pack", "-init_pack (1 relax)", in->pack));
      PetscCall(GritFingerprintAdd(fp, "scene_init_pack_fraction", "-init_pack_fraction", in->pack_fraction));
      PetscCall(GritFingerprintAdd(fp, "scene_init_pack_overlap", "-init_pack_overlap", in->pack_overlap));
      PetscCall(GritFingerprintAdd(fp, "scene_init_pack_damping", "-init_pack_damping", in->pack_damping));
      PetscCall(GritFingerprintAdd(fp, "scene_init_pack_steps_per_contact", "-init_pack_steps_per_contact", in->pack_spc));
      PetscCall(GritFingerprintAdd(fp, "scene_init_pack_force", "-init_pack_force", in->pack_force));
      PetscCall(GritFingerprintAdd(fp, "scene_init_pack_max_steps", "-init_pack_max_steps", in->pack_max_steps));
      PetscCall(GritFingerprintAdd(fp, "scene_init_pack_check_steps", "-init_pack_check_steps", in->pack_check_steps));
    }
  }
  if (in->type == GRIT_INIT_HEX) PetscCall(GritFingerprintAdd(fp, "scene_init_hex_spacing", "-init_hex_spacing", in->hex_spacing));
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritInitStateModule(GritInit *in, GritStateModule *m)
{
  PetscFunctionBeginUser;
  PetscCall(GritStateModuleSet(m, "init", InitFingerprint, NULL, NULL, in));
  PetscFunctionReturn(PETSC_SUCCESS);
}
