/* Initial state like the experiment (-init_): a jittered lattice settles as a
 * dry packing at the bottom, the cell is turned over (in-plane rotation by pi),
 * grains are tagged (horizontal layers, 10 % random tracers) and released.
 * The settled, flipped packing is cached in HDF5 and reused when the
 * parameters it depends on match exactly. Every random number is a hash of
 * (seed, stream, id), so the state does not depend on the rank count. */
#include "grit.h"
#include <petscviewerhdf5.h>

const char *const GritInitTypes[] = {"settle", "hex", "file", "none", "GritInitType", "GRIT_INIT_", NULL};

static inline uint64_t SplitMix64(uint64_t z)
{
  z += 0x9E3779B97F4A7C15ULL;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  return z ^ (z >> 31);
}

/* Uniform in [0,1) from (seed, stream, id): counter-based, rank-independent. */
PetscReal GritHashUniform(PetscInt seed, PetscInt stream, PetscInt id)
{
  const uint64_t h = SplitMix64(SplitMix64(SplitMix64((uint64_t)seed) ^ (uint64_t)stream) ^ (uint64_t)id);
  return (PetscReal)(h >> 11) * (1.0 / 9007199254740992.0);
}

PetscErrorCode GritInitSetFromOptions(GritInit *in, MPI_Comm comm)
{
  PetscInt type = GRIT_INIT_SETTLE;
  PetscFunctionBeginUser;
  in->seed        = 4928;
  in->nlayers     = 8;
  in->tracer_frac = 0.1;
  in->lattice_gap = 0.02;
  in->hex_spacing = 1.0;
  in->settle_tmax = 1.0;
  in->settle_ke   = 1e-3;
  in->settle_drag = -1;
  in->flip        = PETSC_TRUE;
  in->use_cache   = PETSC_TRUE;
  in->vjitter     = -1;
  PetscCall(PetscStrcpy(in->cache_dir, "cache"));
  in->file[0] = 0;
  PetscOptionsBegin(comm, "init_", "Initial state", "grit");
  PetscCall(PetscOptionsEList("-type", "Initial state: settle (lattice, settle, flip), hex (touching hex lattice on the floor), file (grains from a grit HDF5 snapshot), none", "", GritInitTypes, 4, GritInitTypes[GRIT_INIT_SETTLE], &type, NULL));
  in->type = (GritInitType)type;
  PetscCall(PetscOptionsInt("-seed", "Seed of the diameters, jitter and tracers (-)", "", in->seed, &in->seed, NULL));
  PetscCall(PetscOptionsInt("-layers", "Number of horizontal colour layers (-)", "", in->nlayers, &in->nlayers, NULL));
  PetscCall(PetscOptionsReal("-tracer_fraction", "Fraction of random tracer grains (-)", "", in->tracer_frac, &in->tracer_frac, NULL));
  PetscCall(PetscOptionsReal("-lattice_gap", "Initial lattice spacing over the largest diameter, minus 1 (-)", "", in->lattice_gap, &in->lattice_gap, NULL));
  PetscCall(PetscOptionsReal("-hex_spacing", "Hex lattice spacing in mean diameters, -init_type hex (-)", "", in->hex_spacing, &in->hex_spacing, NULL));
  PetscCall(PetscOptionsReal("-settle_time", "Longest settling time (s)", "", in->settle_tmax, &in->settle_tmax, NULL));
  PetscCall(PetscOptionsReal("-settle_ke", "Settled when kinetic energy / (N m g d) falls below this (-)", "", in->settle_ke, &in->settle_ke, NULL));
  PetscCall(PetscOptionsReal("-settle_drag", "Extra linear drag while settling (1/s); <0: 2 sqrt(g/H), H the packing height", "", in->settle_drag, &in->settle_drag, NULL));
  PetscCall(PetscOptionsReal("-jitter_velocity", "Random initial speed (m/s); <0: 0.01 sqrt(g d)", "", in->vjitter, &in->vjitter, NULL));
  PetscCall(PetscOptionsBool("-flip", "Turn the settled packing upside down (-)", "", in->flip, &in->flip, NULL));
  PetscCall(PetscOptionsBool("-cache", "Reuse/store the settled packing in -init_cache_dir (-)", "", in->use_cache, &in->use_cache, NULL));
  PetscCall(PetscOptionsString("-cache_dir", "Directory of cached packings", "", in->cache_dir, in->cache_dir, sizeof(in->cache_dir), NULL));
  PetscCall(PetscOptionsString("-file", "Grit HDF5 snapshot to start from, -init_type file", "", in->file, in->file, sizeof(in->file), NULL));
  PetscOptionsEnd();
  PetscCheck(in->nlayers >= 1, comm, PETSC_ERR_ARG_OUTOFRANGE, "Option -init_layers = %" PetscInt_FMT " is out of range: allowed >= 1", in->nlayers);
  PetscCheck(in->tracer_frac >= 0 && in->tracer_frac <= 1, comm, PETSC_ERR_ARG_OUTOFRANGE, "Option -init_tracer_fraction = %g is out of range: allowed [0, 1]", (double)in->tracer_frac);
  PetscCheck(in->lattice_gap >= 0 && in->lattice_gap < 1, comm, PETSC_ERR_ARG_OUTOFRANGE, "Option -init_lattice_gap = %g is out of range: allowed [0, 1)", (double)in->lattice_gap);
  PetscCheck(in->hex_spacing >= 0.5 && in->hex_spacing <= 4, comm, PETSC_ERR_ARG_OUTOFRANGE, "Option -init_hex_spacing = %g is out of range: allowed [0.5, 4]", (double)in->hex_spacing);
  PetscCheck(in->settle_tmax >= 0, comm, PETSC_ERR_ARG_OUTOFRANGE, "Option -init_settle_time = %g is out of range: allowed >= 0 s", (double)in->settle_tmax);
  PetscCheck(in->settle_ke > 0, comm, PETSC_ERR_ARG_OUTOFRANGE, "Option -init_settle_ke = %g is out of range: allowed > 0", (double)in->settle_ke);
  PetscCheck(in->type != GRIT_INIT_FILE || in->file[0], comm, PETSC_ERR_ARG_WRONG, "-init_type file needs -init_file FILE");
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* Rows of a triangular lattice of spacing s from the floor; grain id k at the k-th site. */
static PetscErrorCode PlaceLattice(GritSim sim, PetscReal s, PetscBool jitter)
{
  const GritParams *p  = &sim->par;
  const PetscReal   ay = s * PetscSqrtReal(3.0) / 2;
  const PetscReal   vj = sim->init.vjitter;
  PetscInt          id = 0, row = 0;
  PetscFunctionBeginUser;
  while (id < p->N) {
    const PetscReal y  = p->a_max + row * ay;
    const PetscReal x0 = p->a_max + (row % 2 ? 0.5 * s : 0);
    PetscCheck(y + p->a_max <= p->H, sim->comm, PETSC_ERR_ARG_OUTOFRANGE, "-grain_count %" PetscInt_FMT " does not fit in the cell: the initial lattice holds %" PetscInt_FMT " grains (reduce -grain_count, -init_lattice_gap or enlarge -cell_height)", p->N, id);
    for (PetscReal x = x0; x + p->a_max <= p->W * (1 + 1e-12) && id < p->N; x += s, id++) {
      const PetscReal a  = 0.5 * p->d * (1 + p->spread * (2 * GritHashUniform(sim->init.seed, 0, id) - 1));
      const PetscReal jx = jitter ? (GritHashUniform(sim->init.seed, 3, id) - 0.5) * 0.5 * (s - 2 * p->a_max) : 0;
      const PetscReal jy = jitter ? (GritHashUniform(sim->init.seed, 4, id) - 0.5) * 0.5 * (s - 2 * p->a_max) : 0;
      const PetscReal th = 2 * PETSC_PI * GritHashUniform(sim->init.seed, 5, id);
      PetscCall(GritSimAddGrain(sim, id, x + jx, y + jy, vj * PetscCosReal(th), vj * PetscSinReal(th), jitter ? a : 0.5 * p->d));
    }
    row++;
  }
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* Settle under gravity with an extra drag until the kinetic energy is small. */
static PetscErrorCode Settle(GritSim sim)
{
  const GritParams *p     = &sim->par;
  const PetscReal   mmean = p->rho_m * PETSC_PI * 0.25 * p->d * p->d * p->h;
  const PetscReal   ke0   = sim->init.settle_ke * p->N * mmean * PetscMax(p->g, PETSC_SMALL) * p->d;
  const PetscReal   tmin  = PetscSqrtReal(2 * p->H / PetscMax(p->g, PETSC_SMALL)) * 0.25;
  PetscReal         ke    = 0;
  PetscFunctionBeginUser;
  PetscCall(PetscLogStagePush(GritLog.settle));
  const PetscBool fluid = sim->fl.on, plate = sim->pl.on;
  const PetscReal fv    = sim->par.floor_v;
  sim->fl.on      = PETSC_FALSE; /* a dry packing on a fixed floor, as in the experiment */
  sim->pl.on      = PETSC_FALSE;
  sim->par.floor_v = 0;
  { /* default: the drag lets the top of the packing fall its compaction distance at a
       good fraction of free fall (terminal speed g/c = sqrt(g H)/2), yet quenches the
       motion within a few fall times; a drag set by the grain scale, sqrt(g/d), was
       60x too slow for a 7 cm packing */
    PetscReal ymax = 0;
    for (PetscInt i = 0; i < sim->gr.nown; i++) ymax = PetscMax(ymax, sim->gr.re[GR_Y][i]);
    PetscCallMPI(MPIU_Allreduce(MPI_IN_PLACE, &ymax, 1, MPIU_REAL, MPIU_MAX, sim->comm));
    sim->ct.drag = sim->init.settle_drag >= 0 ? sim->init.settle_drag : 2 * PetscSqrtReal(p->g / PetscMax(ymax, p->d));
  }
  PetscCall(GritSimPrime(sim));
  while (sim->t < sim->init.settle_tmax) {
    PetscCall(GritSimStep(sim));
    if (sim->step % 200 == 0) {
      PetscCall(GritSimKineticEnergy(sim, &ke));
      if (sim->t > tmin && ke < ke0) break;
      PetscCall(GritMonitorStep(sim, PETSC_FALSE));
    }
  }
  PetscCall(GritSimKineticEnergy(sim, &ke));
  PetscCall(PetscInfo(NULL, "Settled after %g s (%" PetscInt_FMT " steps), KE %g J\n", (double)sim->t, sim->step, (double)ke));
  PetscCall(PetscPrintf(sim->comm, "grit: settled %" PetscInt_FMT " grains in %g s of simulated time (%" PetscInt_FMT " steps), kinetic energy %g J (threshold %g J)\n", p->N, (double)sim->t, sim->step, (double)ke, (double)ke0));
  sim->ct.drag = 0;
  sim->fl.on      = fluid;
  sim->pl.on      = plate;
  sim->par.floor_v = fv;
  sim->par.floor_y = 0;
  PetscCall(PetscLogStagePop());
  PetscFunctionReturn(PETSC_SUCCESS);
}

static PetscErrorCode Flip(GritSim sim)
{
  GritGrains *g = &sim->gr;
  PetscFunctionBeginUser;
  for (PetscInt i = 0; i < g->nown; i++) {
    g->re[GR_X][i] = sim->par.W - g->re[GR_X][i];
    g->re[GR_Y][i] = sim->par.H - g->re[GR_Y][i];
  }
  PetscCall(GritDomainRedistribute(&sim->dom, g, sim->par.N));
  PetscFunctionReturn(PETSC_SUCCESS);
}

static PetscErrorCode Rest(GritSim sim)
{
  GritGrains *g = &sim->gr;
  PetscFunctionBeginUser;
  for (PetscInt i = 0; i < g->nown; i++) g->re[GR_VX][i] = g->re[GR_VY][i] = g->re[GR_AX][i] = g->re[GR_AY][i] = 0;
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* Horizontal layers of equal thickness over the packing (0 at its bottom) and random tracers. */
static PetscErrorCode Tag(GritSim sim)
{
  GritGrains *g = &sim->gr;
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
  const GritParams *p = &sim->par;
  const GritInit   *in = &sim->init;
  uint64_t          h = 1469598103934665603ULL;
  PetscFunctionBeginUser;
  PetscCall(PetscSNPrintf(key, len, "settle-v2 W=%.17g H=%.17g h=%.17g N=%" PetscInt_FMT " d=%.17g spread=%.17g rho_m=%.17g rho_f=%.17g e=%.17g k=%.17g g=%.17g dt=%.17g seed=%" PetscInt_FMT " gap=%.17g tmax=%.17g ke=%.17g drag=%.17g vj=%.17g flip=%d",
                          (double)p->W, (double)p->H, (double)p->h, p->N, (double)p->d, (double)p->spread, (double)p->rho_m, (double)p->rho_f, (double)p->e, (double)p->k, (double)p->g, (double)sim->ct.dt, in->seed, (double)in->lattice_gap, (double)in->settle_tmax,
                          (double)in->settle_ke, (double)in->settle_drag, (double)in->vjitter, (int)in->flip));
  for (const char *c = key; *c; c++) h = (h ^ (unsigned char)*c) * 1099511628211ULL;
  PetscCall(PetscSNPrintf(path, plen, "%s/packing-%016llx.h5", in->cache_dir, (unsigned long long)h));
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritInitApply(GritSim sim)
{
  GritInit *in = &sim->init;
  PetscFunctionBeginUser;
  if (in->vjitter < 0) in->vjitter = 0.01 * PetscSqrtReal(sim->par.g * sim->par.d);
  switch (in->type) {
  case GRIT_INIT_NONE:
    break;
  case GRIT_INIT_HEX:
    PetscCall(PlaceLattice(sim, in->hex_spacing * sim->par.d, PETSC_FALSE));
    PetscCall(Tag(sim));
    break;
  case GRIT_INIT_FILE: {
    PetscReal t;
    PetscCall(GritReadGrains(sim, in->file, &t, NULL, NULL)); /* keeps the file's tags */
  } break;
  case GRIT_INIT_SETTLE: {
    char      key[2048], path[PETSC_MAX_PATH_LEN];
    PetscBool match = PETSC_FALSE, exists = PETSC_FALSE;
    PetscCall(CacheKey(sim, key, sizeof(key), path, sizeof(path)));
    if (in->use_cache) PetscCall(PetscTestFile(path, 'r', &exists));
    if (exists) {
      PetscReal t;
      PetscCall(GritReadGrains(sim, path, &t, &match, key));
      if (match) PetscCall(PetscPrintf(sim->comm, "grit: reusing the settled packing %s\n", path));
      else {
        PetscCall(PetscPrintf(sim->comm, "grit: cached packing %s does not match the parameters: settling again\n", path));
        sim->gr.nown = sim->gr.nghost = 0;
      }
    }
    if (!match) {
      PetscCall(PlaceLattice(sim, 2 * sim->par.a_max * (1 + in->lattice_gap), PETSC_TRUE));
      PetscCall(Settle(sim));
      if (in->flip) PetscCall(Flip(sim));
      PetscCall(Rest(sim));
      sim->t = 0; sim->step = 0;
      if (in->use_cache) {
        if (!sim->dom.rank) PetscCall(GritMkdirP(in->cache_dir));
        PetscCallMPI(MPI_Barrier(sim->comm));
        PetscCall(GritOutputWriteSnapshot(sim, path, key));
        PetscCall(PetscPrintf(sim->comm, "grit: cached the settled packing in %s\n", path));
      }
    }
    PetscCall(Tag(sim));
  } break;
  }
  PetscFunctionReturn(PETSC_SUCCESS);
}
