/* The grain engine (-dem_, -plate_): the phases of one velocity-Verlet step (thesis eq. 4.12),
 *
 *   drift:  v(t+dt/2) = v(t) + dt/2 a(t);  x(t+dt) = x(t) + dt v(t+dt/2)
 *           vp = v(t+dt/2) + dt/2 a(t)     the velocity predicted at t+dt, for the dashpots
 *           rebuild the lists if a grain moved more than skin/2, else refresh the ghosts
 *   forces: F(x(t+dt), vp): gravity with buoyancy, walls, contacts, plate-friction caps
 *           (+ the caller's fluid forces)
 *   kick:   a(t+dt) = F / m_inertial;  v(t+dt) = v(t+dt/2) + dt/2 a(t+dt)
 *
 * with the Janssen plate friction as a limiter in velocity space in both half kicks; the
 * settling mode (a dry packing on a fixed floor under an extra drag, as in the experiment, or
 * local damping), the pieces of a FIRE relaxation (exact power sum, velocity mixing) and a
 * changeable contact law for packing with soft contacts, the checks the guards ask for, and
 * the engine's checkpoint state. */
#include "dem_impl.h"
#include <petscviewerhdf5.h>
#include <math.h>
#include <stddef.h>
#include <stdint.h>

/* the inertia factor of the current mode: mass scaling acts in the run, not while settling */
static inline PetscReal Inertia(const GritDem *dem) { return dem->mode == GRIT_DEM_SETTLE ? 1 : dem->par.mscale; }

static const GritOption DemOpts[] = {
  {"-steps_per_contact", GRIT_OPT_REAL, offsetof(GritDem, steps_per_tc), 0, 25, NULL, 5, INFINITY, 0, "-", "Time steps per shortest contact duration t_c", NULL, ">= 5 (velocity Verlet needs a resolved contact)"},
  {"-dt", GRIT_OPT_REAL, offsetof(GritDem, dt_user), 0, 0, "0 (t_c / -dem_steps_per_contact)", 0, 0, GRIT_OPT_NOCHECK, "s", "Time step; 0: t_c / -dem_steps_per_contact", NULL, "[0, t_c/5] s"},
  {"-skin", GRIT_OPT_REAL, offsetof(GritDem, skin_d), 0, 0.25, NULL, 0, 1, GRIT_OPT_LO_OPEN, "-", "Verlet skin, in mean diameters", NULL, NULL},
  {"-t_final", GRIT_OPT_REAL, offsetof(GritDem, t_final), 0, 0.1, NULL, 0, INFINITY, 0, "s", "Simulated time to run", NULL, NULL},
  {"-max_steps", GRIT_OPT_INT, offsetof(GritDem, max_steps), 0, -1, NULL, -INFINITY, INFINITY, 0, "steps", "Largest number of steps; < 0: no limit", NULL, "any (< 0: no limit)"},
};
const GritOptionTable GritDemOptions = {"dem_", "Grain dynamics", DemOpts, GRIT_NOPTS(DemOpts), NULL};

static const GritOption PlateOpts[] = {
  {"-friction", GRIT_OPT_REAL, offsetof(GritPlate, gamma), 0, 0, NULL, 0, 2, 0, "-", "Coulomb friction coefficient grain-glass gamma; 0: off", NULL, NULL},
  {"-janssen", GRIT_OPT_REAL, offsetof(GritPlate, lambda), 0, 0.5, NULL, 0, 2, GRIT_OPT_LO_OPEN, "-", "Janssen ratio lambda of plate-normal to in-plane granular stress", NULL, NULL},
};
const GritOptionTable GritPlateOptions = {"plate_", "Grain-plate friction (Janssen)", PlateOpts, GRIT_NOPTS(PlateOpts), NULL};

PetscErrorCode GritDemSetFromOptions(GritDem *dem, MPI_Comm comm, PetscReal rho_f)
{
  GritParams *par = &dem->par;
  PetscFunctionBeginUser;
  PetscCall(GritDemRegisterEvents());
  dem->comm = comm;
  PetscCall(GritParamsSetFromOptions(par, comm, rho_f));
  PetscCall(GritOptionsRead(comm, &GritDemOptions, dem));
  PetscCall(GritOptionsRead(comm, &GritPlateOptions, &dem->pl));
  PetscCall(GritOptionsRead(comm, &GritGridOptions, &dem->dom));
  dem->pl.on = (PetscBool)(dem->pl.gamma > 0);
  PetscCheck(dem->dt_user >= 0 && dem->dt_user <= PetscSqrtReal(par->mscale) * par->tc / 5, comm, PETSC_ERR_ARG_OUTOFRANGE, "Option -dem_dt = %g s is out of range: allowed [0, t_c/5 = %g s] (t_c of the inertial mass, -grain_mass_scale %g)", (double)dem->dt_user, (double)(PetscSqrtReal(par->mscale) * par->tc / 5), (double)par->mscale);
  dem->dt_run    = dem->dt_user > 0 ? dem->dt_user : PetscSqrtReal(par->mscale) * par->tc / dem->steps_per_tc;
  dem->dt_settle = par->mscale > 1 ? par->tc / dem->steps_per_tc : dem->dt_run; /* settling keeps the grains' own inertia */
  dem->dt        = dem->dt_run;
  dem->skin = dem->skin_d * par->d;
  dem->rc   = 2 * par->a_max + dem->skin;
  PetscCheck(dem->dt > 0 && !PetscIsInfOrNanReal(dem->dt), comm, PETSC_ERR_ARG_OUTOFRANGE, "The time step dt = %g s (t_c = %g s, -dem_steps_per_contact %g, -dem_dt %g) is not a positive finite number", (double)dem->dt, (double)par->tc, (double)dem->steps_per_tc, (double)dem->dt_user);
  { /* counts that must fit a PetscInt: steps, per-grain values of a snapshot, cells */
    const PetscReal steps = dem->max_steps >= 0 ? PetscMin((PetscReal)dem->max_steps, dem->t_final / dem->dt) : dem->t_final / dem->dt;
    const PetscReal cells = PetscFloorReal(par->W / dem->rc) * PetscFloorReal(par->H / dem->rc);
    PetscCheck(steps < (PetscReal)PETSC_MAX_INT - 1, comm, PETSC_ERR_ARG_OUTOFRANGE, "Option -dem_t_final = %g s is %.3g time steps of dt = %g s: more than the largest step count %lld (PetscInt); shorten -dem_t_final or set -dem_max_steps", (double)dem->t_final, (double)(dem->t_final / dem->dt), (double)dem->dt, (long long)PETSC_MAX_INT);
    PetscCheck(2 * (PetscReal)par->N < (PetscReal)PETSC_MAX_INT, comm, PETSC_ERR_ARG_OUTOFRANGE, "Option -grain_count = %" PetscInt_FMT ": the 2 values per grain of a snapshot's positions would exceed the largest PetscInt (%lld); at most %lld grains", par->N, (long long)PETSC_MAX_INT, (long long)(PETSC_MAX_INT / 2));
    PetscCheck(cells < (PetscReal)PETSC_MAX_INT, comm, PETSC_ERR_ARG_OUTOFRANGE, "The cell (-cell_width %g m x -cell_height %g m) holds %.3g neighbour-search cells of the contact range %g m (-grain_diameter, -grain_spread, -dem_skin): more than the largest PetscInt (%lld)", (double)par->W, (double)par->H, (double)cells, (double)dem->rc, (long long)PETSC_MAX_INT);
  }
  dem->mode      = GRIT_DEM_RUN;
  dem->floor_y   = 0;
  dem->par.cdamp = 2 * dem->par.zeta * PetscSqrtReal(dem->par.k * Inertia(dem));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* Bytes per owned grain (storage with its growth margin and ghosts, neighbour list and sort
 * keys, the id-order scatter of an output) and per neighbour-search cell: the peak resident size
 * of a 200 000-grain hex packing was 265 B per grain, 345 B with snapshots (docs/reliability.md);
 * rounded up. */
#define GRIT_BYTES_PER_GRAIN 400.0
#define GRIT_BYTES_PER_CELL  8.0

PetscErrorCode GritDemMemoryEstimate(GritDem *dem, PetscMPIInt size, PetscLogDouble *bytes, PetscInt *Mx, PetscInt *My, char *text, size_t len)
{
  const GritParams *p     = &dem->par;
  const PetscReal   cells = PetscFloorReal(p->W / dem->rc) * PetscFloorReal(p->H / dem->rc);
  PetscBool         set;
  PetscFunctionBeginUser;
  PetscCall(GritDomainGridSize(&dem->dom, dem->comm, p, Mx, My));
  PetscCall(PetscOptionsGetInt(NULL, NULL, "-da_grid_x", Mx, &set));
  PetscCall(PetscOptionsGetInt(NULL, NULL, "-da_grid_y", My, &set));
  *bytes = (GRIT_BYTES_PER_GRAIN * p->N + GRIT_BYTES_PER_CELL * cells) / size;
  PetscCall(PetscSNPrintf(text, len, "%" PetscInt_FMT " grains: %.3g GB, %.3g neighbour-search cells: %.3g GB", p->N, GRIT_BYTES_PER_GRAIN * p->N / 1e9, cells, GRIT_BYTES_PER_CELL * cells / 1e9));
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritDemSetUp(GritDem *dem)
{
  PetscFunctionBeginUser;
  PetscCall(GritDomainSetUp(&dem->dom, dem->comm, &dem->par, dem->rc));
  PetscCall(GritContactCreate(&dem->ct));
  PetscCall(GritContactSetUp(dem->ct, &dem->par, &dem->dom, dem->rc));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* Add grain id to this rank if its position lies in this rank's region. */
PetscErrorCode GritDemAddGrain(GritDem *dem, PetscInt id, PetscReal x, PetscReal y, PetscReal vx, PetscReal vy, PetscReal r)
{
  GritGrains *g = &dem->gr;
  PetscMPIInt owner;
  PetscInt    i;
  PetscFunctionBeginUser;
  PetscCall(GritDomainOwnerOf(&dem->dom, x, y, &owner));
  if (owner != dem->dom.rank) PetscFunctionReturn(PETSC_SUCCESS);
  PetscCheck(g->nghost == 0, PETSC_COMM_SELF, PETSC_ERR_ORDER, "Grains can only be added while there are no ghosts");
  PetscCall(GritGrainsReserve(g, g->nown + 1));
  i = g->nown++;
  g->re[GR_X][i] = x;
  g->re[GR_Y][i] = y;
  g->re[GR_VX][i] = g->re[GR_VPX][i] = vx;
  g->re[GR_VY][i] = g->re[GR_VPY][i] = vy;
  g->re[GR_AX][i] = g->re[GR_AY][i] = 0;
  g->re[GR_R][i] = r;
  g->re[GR_M][i] = dem->par.rho_m * PETSC_PI * r * r * dem->par.h;
  g->in[GI_ID][i] = id;
  g->in[GI_LAYER][i] = 0;
  g->in[GI_TRACER][i] = 0;
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* Every grain finite, its centre inside the cell and of positive size, and the count right;
 * collective: the first bad grain (by id) is named on every rank. */
/* the radii the cells, the Verlet skin, the ghost width (from a_max) and the time step (from
   a_min) are built for, with a margin for the round-off of a stored radius */
static inline PetscBool RadiusFits(const GritParams *p, PetscReal r) { return (PetscBool)(r >= p->a_min * (1 - 1e-12) && r <= p->a_max * (1 + 1e-12)); }

PetscErrorCode GritDemCheckGrains(GritDem *dem, const char *source)
{
  const GritGrains *g = &dem->gr;
  const GritParams *p = &dem->par;
  PetscInt          bad = PETSC_MAX_INT, bad_r = PETSC_MAX_INT, n = g->nown;
  PetscReal         info[5] = {0, 0, 0, 0, 0}, rr[2] = {PETSC_MAX_REAL, PETSC_MAX_REAL}; /* smallest, -largest radius */
  PetscFunctionBeginUser;
  for (PetscInt i = 0; i < g->nown; i++) {
    const PetscReal x = g->re[GR_X][i], y = g->re[GR_Y][i], vx = g->re[GR_VX][i], vy = g->re[GR_VY][i], r = g->re[GR_R][i];
    if (PetscIsInfOrNanReal(x + y + vx + vy + r) || !GritDemInside(dem, x, y, 0) || !(r > 0)) bad = PetscMin(bad, g->in[GI_ID][i]);
    else if (!RadiusFits(p, r)) bad_r = PetscMin(bad_r, g->in[GI_ID][i]);
    rr[0] = PetscMin(rr[0], r);
    rr[1] = PetscMin(rr[1], -r);
  }
  PetscCallMPI(MPIU_Allreduce(MPI_IN_PLACE, &bad, 1, MPIU_INT, MPI_MIN, dem->comm));
  PetscCallMPI(MPIU_Allreduce(MPI_IN_PLACE, &bad_r, 1, MPIU_INT, MPI_MIN, dem->comm));
  if (bad == PETSC_MAX_INT && bad_r < PETSC_MAX_INT) bad = bad_r;
  if (bad < PETSC_MAX_INT) {
    for (PetscInt i = 0; i < g->nown; i++)
      if (g->in[GI_ID][i] == bad) {
        info[0] = g->re[GR_X][i]; info[1] = g->re[GR_Y][i]; info[2] = g->re[GR_VX][i]; info[3] = g->re[GR_VY][i]; info[4] = g->re[GR_R][i];
      }
    PetscCallMPI(MPIU_Allreduce(MPI_IN_PLACE, info, 5, MPIU_REAL, MPIU_SUM, dem->comm));
    PetscCallMPI(MPIU_Allreduce(MPI_IN_PLACE, rr, 2, MPIU_REAL, MPIU_MIN, dem->comm));
    if (bad == bad_r)
      SETERRQ(dem->comm, PETSC_ERR_ARG_OUTOFRANGE,
              "Grain %" PetscInt_FMT " of %s has radius %.6g m, outside [%.6g, %.6g] m, the radii of -grain_diameter %g m and -grain_spread %g that the neighbour search (cells, Verlet skin, ghosts) and the time step are built for (the grains' radii span [%.6g, %.6g] m): set -grain_diameter and -grain_spread to cover them",
              bad, source, (double)info[4], (double)p->a_min, (double)p->a_max, (double)p->d, (double)p->spread, (double)rr[0], (double)-rr[1]);
    SETERRQ(dem->comm, PETSC_ERR_ARG_OUTOFRANGE, "Grain %" PetscInt_FMT " of %s is invalid: position (%g, %g) m (cell [0, %g] x [0, %g]), velocity (%g, %g) m/s, radius %g m", bad, source, (double)info[0], (double)info[1], (double)p->W, (double)p->H, (double)info[2], (double)info[3], (double)info[4]);
  }
  PetscCallMPI(MPIU_Allreduce(MPI_IN_PLACE, &n, 1, MPIU_INT, MPI_SUM, dem->comm));
  PetscCheck(n == p->N, dem->comm, PETSC_ERR_ARG_INCOMP, "%s holds %" PetscInt_FMT " grains, -grain_count is %" PetscInt_FMT, source, n, p->N);
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* Migrate, sort, ghosts, neighbour list; positions of this build remembered for the skin check. */
PetscErrorCode GritDemRebuild(GritDem *dem)
{
  GritGrains *g = &dem->gr;
  PetscFunctionBeginUser;
  PetscCall(GritDomainMigrate(&dem->dom, g, dem->par.N));
  PetscCall(GritContactSortOwned(dem->ct, g));
  PetscCall(GritDomainGhostsBuild(&dem->dom, g));
  PetscCall(GritContactBuildList(dem->ct, &dem->par, g, dem->skin));
  PetscCall(PetscArraycpy(g->x0, g->re[GR_X], g->nown));
  PetscCall(PetscArraycpy(g->y0, g->re[GR_Y], g->nown));
  dem->held = PETSC_FALSE; /* the held fluid forces belong to the old order */
  {
    const PetscReal s = Inertia(dem);
    for (PetscInt i = 0; i < g->nown; i++) g->minv[i] = 1 / (s * g->re[GR_M][i]); /* added mass overwrites it every step */
  }
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* plate friction and the moving floor act only in production runs, not while settling */
static inline PetscBool PlateOn(const GritDem *dem) { return (PetscBool)(dem->pl.on && dem->mode == GRIT_DEM_RUN); }
static inline PetscReal FloorVelocity(const GritDem *dem) { return dem->mode == GRIT_DEM_RUN ? dem->par.floor_v : 0; }

/* Plate friction in each half kick, as a limiter in velocity space: the speed falls by at most
 * dt/2 * F_cap/m and never reverses, so a grain whose driving force is below the cap stays at
 * rest (static) and a sliding grain is decelerated by the full Coulomb force (kinetic). With the
 * sub-grid drag (SG) the friction is a force inside the relaxation over the half kick, so it takes
 * off c F_cap/m (c = (1 - E) tau, dt/2 for tau >> dt/2): a grain at rest stays so while its force
 * relative to its cell's mean is below the cap; the mean's friction is in the deposited mean
 * acceleration (forces.c). */
static inline __attribute__((always_inline)) void Limit(PetscReal *vx, PetscReal *vy, PetscReal dv)
{
  const PetscReal f = GritPlateKeep(PetscSqrtReal(*vx * *vx + *vy * *vy), dv);
  *vx *= f;
  *vy *= f;
}

/* One half kick h of velocity v by acceleration a: v + h a; with the sub-grid drag (SG) the velocity
 * relative to the grid's mean grain velocity u relaxes on the drag time tau while the mean is
 * kicked by the mean acceleration ab: the exact solution over h of dv'/dt = a - ab - v'/tau,
 * v' = v - u, du/dt = ab, with a and ab held, v <- E v + c a + (1 - E) u + (h - c) ab (E, c, u, ab of
 * the grain from the fluid forces; du is the mean's change since the deposit, 0 at the final kick):
 * the plain kick for tau >> h or v = u, the mean plus tau a' for tau << h (overdamped). */
static inline __attribute__((always_inline)) void HalfKick(const GritGrains *g, PetscInt i, PetscReal hdt, PetscReal ax, PetscReal ay, PetscReal du, PetscReal *vx, PetscReal *vy, const int SG)
{
  if (SG) {
    const PetscReal E = g->sge[i], c = g->sgc[i], abx = g->sgax[i], aby = g->sgay[i];
    *vx = E * *vx + c * ax + (1 - E) * (g->sgux[i] + du * abx) + (hdt - c) * abx;
    *vy = E * *vy + c * ay + (1 - E) * (g->sguy[i] + du * aby) + (hdt - c) * aby;
  } else {
    *vx += hdt * ax;
    *vy += hdt * ay;
  }
}

static inline __attribute__((always_inline)) void FinalKickKernel(GritGrains *g, PetscReal hdt, const int FR, const int SG)
{
  const PetscReal *minv = g->minv, *fx = g->fx, *fy = g->fy, *fc = g->fcap;
  PetscReal       *vx = g->re[GR_VX], *vy = g->re[GR_VY], *ax = g->re[GR_AX], *ay = g->re[GR_AY];
  for (PetscInt i = 0; i < g->nown; i++) {
    ax[i] = fx[i] * minv[i];
    ay[i] = fy[i] * minv[i];
    HalfKick(g, i, hdt, ax[i], ay[i], 0, &vx[i], &vy[i], SG);
    if (FR) Limit(&vx[i], &vy[i], (SG ? g->sgc[i] : hdt) * fc[i] * minv[i]);
  }
}

/* First half kick, drift, predicted velocity; returns the largest squared displacement since the last rebuild. */
static inline __attribute__((always_inline)) PetscReal KickDriftKernel(GritGrains *g, PetscReal dt, const int FR, const int SG)
{
  const PetscReal  hdt = 0.5 * dt;
  PetscReal       *x = g->re[GR_X], *y = g->re[GR_Y], *vx = g->re[GR_VX], *vy = g->re[GR_VY], *vpx = g->re[GR_VPX], *vpy = g->re[GR_VPY];
  const PetscReal *ax = g->re[GR_AX], *ay = g->re[GR_AY], *x0 = g->x0, *y0 = g->y0, *fc = g->fcap, *minv = g->minv;
  PetscReal        maxd2 = 0;
  for (PetscInt i = 0; i < g->nown; i++) {
    HalfKick(g, i, hdt, ax[i], ay[i], hdt, &vx[i], &vy[i], SG); /* the mean was kicked once since the deposit */
    if (FR) Limit(&vx[i], &vy[i], (SG ? g->sgc[i] : hdt) * fc[i] * minv[i]);
    x[i] += dt * vx[i];
    y[i] += dt * vy[i];
    vpx[i] = vx[i];
    vpy[i] = vy[i];
    HalfKick(g, i, hdt, ax[i], ay[i], dt, &vpx[i], &vpy[i], SG); /* twice */
    if (FR) Limit(&vpx[i], &vpy[i], (SG ? g->sgc[i] : hdt) * fc[i] * minv[i]);
    {
      const PetscReal dx = x[i] - x0[i], dy = y[i] - y0[i], d2 = dx * dx + dy * dy;
      maxd2 = (d2 > maxd2 || d2 != d2) ? d2 : maxd2; /* a NaN stays: the caller sees it */
    }
  }
  return maxd2;
}

PetscErrorCode GritDemPrime(GritDem *dem)
{
  GritGrains *g = &dem->gr;
  PetscFunctionBeginUser;
  for (PetscInt i = 0; i < g->nown; i++) {
    g->re[GR_VPX][i] = g->re[GR_VX][i];
    g->re[GR_VPY][i] = g->re[GR_VY][i];
  }
  dem->t_forces = dem->t;
  dem->floor_y  = FloorVelocity(dem) * dem->t;
  PetscCall(GritDemRebuild(dem));
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritDemAccelerate(GritDem *dem)
{
  GritGrains *g = &dem->gr;
  PetscFunctionBeginUser;
  for (PetscInt i = 0; i < g->nown; i++) {
    g->re[GR_AX][i] = g->fx[i] * g->minv[i];
    g->re[GR_AY][i] = g->fy[i] * g->minv[i];
  }
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritDemDrift(GritDem *dem, GritStatus *st)
{
  GritGrains *g = &dem->gr;
  PetscReal   maxd2;
  PetscFunctionBeginUser;
  *st = GRIT_STATUS_OK;
  PetscCall(PetscLogEventBegin(GritDemLog.integrate, 0, 0, 0, 0));
  if (dem->subgrid) maxd2 = PlateOn(dem) ? KickDriftKernel(g, dem->dt, 1, 1) : KickDriftKernel(g, dem->dt, 0, 1);
  else maxd2 = PlateOn(dem) ? KickDriftKernel(g, dem->dt, 1, 0) : KickDriftKernel(g, dem->dt, 0, 0);
  PetscCall(PetscLogEventEnd(GritDemLog.integrate, 0, 0, 0, 0));
  if (maxd2 != maxd2) maxd2 = (PetscReal)INFINITY; /* MPI_MAX of a NaN may differ between ranks; of Inf it does not */
  PetscCallMPI(MPIU_Allreduce(MPI_IN_PLACE, &maxd2, 1, MPIU_REAL, MPIU_MAX, dem->comm));
  if (PetscIsInfOrNanReal(maxd2)) {
    *st = GRIT_STATUS_NAN_GRAIN;
    PetscFunctionReturn(PETSC_SUCCESS);
  }
  if (maxd2 > 0.25 * dem->skin * dem->skin) PetscCall(GritDemRebuild(dem));
  else PetscCall(GritDomainGhostsRefresh(&dem->dom, g));
  dem->t_forces = dem->t + dem->dt; /* the forces are those at t + dt */
  dem->floor_y  = FloorVelocity(dem) * dem->t_forces;
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* Settling: the linear drag -c m v_p and the local non-viscous damping -alpha |F_c| sign(v_p,c)
 * of each component c (Cundall's damping: a fixed fraction of the unbalanced force opposes the
 * motion, so every mode loses the same fraction of its energy per cycle, the slow modes of a
 * tall packing as much as the contact vibrations); with c = alpha = 0 the force is unchanged bit
 * for bit. Returns the sum of |F| before drag and damping (the unbalanced force). */
static inline PetscReal SettleKernel(GritGrains *g, PetscReal c, PetscReal alpha)
{
  const PetscReal *m = g->re[GR_M], *vx = g->re[GR_VPX], *vy = g->re[GR_VPY];
  PetscReal       *fx = g->fx, *fy = g->fy, s = 0;
  for (PetscInt i = 0; i < g->nown; i++) {
    const PetscReal fxi = fx[i], fyi = fy[i];
    const PetscReal sx = (PetscReal)((vx[i] > 0) - (vx[i] < 0)), sy = (PetscReal)((vy[i] > 0) - (vy[i] < 0));
    s += PetscSqrtReal(fxi * fxi + fyi * fyi);
    fx[i] = fxi - c * m[i] * vx[i] - alpha * PetscAbsReal(fxi) * sx;
    fy[i] = fyi - c * m[i] * vy[i] - alpha * PetscAbsReal(fyi) * sy;
  }
  return s;
}

/* Gravity, walls, contacts; with plate friction fcap[i] = 2 gamma lambda S_i P_par,i where
 * P_par,i = the sum of the repulsive normal forces / (2 pi a_i h) (thesis eq. 4.9); while
 * settling, an extra linear drag and the local damping. */
PetscErrorCode GritDemForces(GritDem *dem)
{
  GritGrains *g  = &dem->gr;
  PetscBool   fr = PlateOn(dem);
  PetscFunctionBeginUser;
  PetscCall(GritContactForces(dem->ct, &dem->par, dem->floor_y, FloorVelocity(dem), fr, g));
  if (fr) {
    const PetscReal c = dem->pl.gamma * dem->pl.lambda / dem->par.h; /* 2 gamma lambda pi a^2 / (2 pi a h) = gamma lambda a / h */
    for (PetscInt i = 0; i < g->nown; i++) g->fcap[i] *= c * g->re[GR_R][i];
  }
  if (dem->mode == GRIT_DEM_SETTLE) {
    PetscCall(PetscLogEventBegin(GritDemLog.integrate, 0, 0, 0, 0));
    dem->fsum = SettleKernel(g, dem->drag, dem->damp);
    PetscCall(PetscLogEventEnd(GritDemLog.integrate, 0, 0, 0, 0));
  }
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritDemKick(GritDem *dem)
{
  PetscFunctionBeginUser;
  PetscCall(PetscLogEventBegin(GritDemLog.integrate, 0, 0, 0, 0));
  if (dem->subgrid && PlateOn(dem)) FinalKickKernel(&dem->gr, 0.5 * dem->dt, 1, 1);
  else if (dem->subgrid) FinalKickKernel(&dem->gr, 0.5 * dem->dt, 0, 1);
  else if (PlateOn(dem)) FinalKickKernel(&dem->gr, 0.5 * dem->dt, 1, 0);
  else FinalKickKernel(&dem->gr, 0.5 * dem->dt, 0, 0);
  PetscCall(PetscLogEventEnd(GritDemLog.integrate, 0, 0, 0, 0));
  dem->t += dem->dt;
  dem->step++;
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritDemStep(GritDem *dem, GritStatus *st)
{
  PetscFunctionBeginUser;
  PetscCall(GritDemDrift(dem, st));
  if (*st) PetscFunctionReturn(PETSC_SUCCESS);
  PetscCall(GritDemForces(dem));
  PetscCall(GritDemKick(dem));
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritDemSetMode(GritDem *dem, GritDemMode mode, PetscReal drag)
{
  PetscFunctionBeginUser;
  dem->mode    = mode;
  dem->drag    = mode == GRIT_DEM_SETTLE ? drag : 0;
  dem->damp    = 0;
  dem->floor_y = FloorVelocity(dem) * dem->t;
  /* mass scaling acts in the run only: the settling keeps the grains' inertia and time step (the
     next GritDemPrime rebuilds the inverse masses and the pair damping) */
  dem->dt        = mode == GRIT_DEM_SETTLE ? dem->dt_settle : dem->dt_run;
  dem->par.cdamp = 2 * dem->par.zeta * PetscSqrtReal(dem->par.k * Inertia(dem));
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritDemSetDamping(GritDem *dem, PetscReal alpha)
{
  PetscFunctionBeginUser;
  PetscCheck(alpha >= 0 && alpha < 1, dem->comm, PETSC_ERR_ARG_OUTOFRANGE, "Local damping %g is out of range [0, 1)", (double)alpha);
  dem->damp = dem->mode == GRIT_DEM_SETTLE ? alpha : 0;
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritDemSetContactLaw(GritDem *dem, PetscReal k, PetscReal dt)
{
  GritParams *p = &dem->par;
  PetscFunctionBeginUser;
  PetscCheck(k > 0 && dt > 0, dem->comm, PETSC_ERR_ARG_OUTOFRANGE, "Contact law k = %g N/m, dt = %g s: both must be positive", (double)k, (double)dt);
  p->tc    = p->tc * PetscSqrtReal(p->k / k); /* t_c scales as 1/sqrt(k) at fixed zeta */
  p->k     = k;
  p->cdamp = 2 * p->zeta * PetscSqrtReal(k * Inertia(dem));
  dem->dt  = dt; /* the caller primes next (GritDemPrime rebuilds the lists: the cached dashpot coefficients) */
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* Each term in units of 2^-40 of the largest |F_i . v_i| (an exact global maximum): the int64
 * sum is exact, hence independent of the order of summation, for up to 2^23 grains. */
PetscErrorCode GritDemFirePower(GritDem *dem, PetscReal *P)
{
  const GritGrains *g  = &dem->gr;
  const PetscReal  *fx = g->fx, *fy = g->fy, *vx = g->re[GR_VX], *vy = g->re[GR_VY];
  const PetscReal   one = 1099511627776.0; /* 2^40 */
  PetscReal         M = 0;
  int64_t           q = 0;
  PetscFunctionBeginUser;
  PetscCheck(dem->par.N < 8388608, dem->comm, PETSC_ERR_SUP, "FIRE's exact power sum holds at most 2^23 grains");
  for (PetscInt i = 0; i < g->nown; i++) M = PetscMax(M, PetscAbsReal(fx[i] * vx[i] + fy[i] * vy[i]));
  PetscCallMPI(MPIU_Allreduce(MPI_IN_PLACE, &M, 1, MPIU_REAL, MPIU_MAX, dem->comm));
  if (!(M > 0)) {
    *P = 0;
    PetscFunctionReturn(PETSC_SUCCESS);
  }
  for (PetscInt i = 0; i < g->nown; i++) q += (int64_t)llround((fx[i] * vx[i] + fy[i] * vy[i]) / M * one);
  PetscCallMPI(MPIU_Allreduce(MPI_IN_PLACE, &q, 1, MPI_INT64_T, MPI_SUM, dem->comm));
  *P = (PetscReal)q * M / one;
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritDemFireMix(GritDem *dem, PetscReal a, PetscBool stop)
{
  GritGrains      *g  = &dem->gr;
  const PetscReal *fx = g->fx, *fy = g->fy, b = stop ? 0 : 1 - a, c = stop ? 0 : a;
  PetscReal       *vx = g->re[GR_VX], *vy = g->re[GR_VY];
  PetscFunctionBeginUser;
  PetscCall(PetscLogEventBegin(GritDemLog.integrate, 0, 0, 0, 0));
  for (PetscInt i = 0; i < g->nown; i++) {
    const PetscReal v2 = vx[i] * vx[i] + vy[i] * vy[i], f2 = fx[i] * fx[i] + fy[i] * fy[i];
    const PetscReal s = f2 > 0 ? c * PetscSqrtReal(v2 / f2) : 0;
    vx[i] = b * vx[i] + s * fx[i];
    vy[i] = b * vy[i] + s * fy[i];
  }
  PetscCall(PetscLogEventEnd(GritDemLog.integrate, 0, 0, 0, 0));
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritDemUnbalancedForce(GritDem *dem, PetscReal *ratio)
{
  const GritGrains *g    = &dem->gr;
  const PetscReal   gfac = dem->par.g * (1 - dem->par.rho_f / dem->par.rho_m);
  PetscReal         s[2] = {dem->fsum, 0};
  PetscFunctionBeginUser;
  for (PetscInt i = 0; i < g->nown; i++) s[1] += g->re[GR_M][i] * gfac;
  PetscCallMPI(MPIU_Allreduce(MPI_IN_PLACE, s, 2, MPIU_REAL, MPIU_SUM, dem->comm));
  *ratio = s[1] > 0 ? s[0] / s[1] : 0;
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritDemOverlapStats(GritDem *dem, PetscReal *max, PetscReal *mean)
{
  GritOverlapSums os;
  PetscReal       sum[2];
  PetscFunctionBeginUser;
  PetscCall(GritContactOverlaps(dem->ct, &dem->par, dem->floor_y, &dem->gr, &os));
  sum[0] = os.sum;
  sum[1] = os.npairs;
  PetscCallMPI(MPIU_Allreduce(&os.max, max, 1, MPIU_REAL, MPIU_MAX, dem->comm));
  PetscCallMPI(MPIU_Allreduce(MPI_IN_PLACE, sum, 2, MPIU_REAL, MPIU_SUM, dem->comm));
  *mean = sum[1] > 0 ? sum[0] / sum[1] : 0;
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritDemKineticEnergy(GritDem *dem, PetscReal *ke)
{
  const GritGrains *g = &dem->gr;
  PetscReal         s = 0;
  PetscFunctionBeginUser;
  for (PetscInt i = 0; i < g->nown; i++) s += 0.5 * g->re[GR_M][i] * (PetscSqr(g->re[GR_VX][i]) + PetscSqr(g->re[GR_VY][i]));
  PetscCallMPI(MPIU_Allreduce(&s, ke, 1, MPIU_REAL, MPIU_SUM, dem->comm));
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritDemEnergy(GritDem *dem, PetscReal *en)
{
  const GritGrains *g    = &dem->gr;
  const PetscReal   gfac = dem->par.g * (1 - dem->par.rho_f / dem->par.rho_m);
  PetscReal         s = 0;
  GritOverlapSums   os;
  PetscFunctionBeginUser;
  for (PetscInt i = 0; i < g->nown; i++) s += 0.5 * g->re[GR_M][i] * (PetscSqr(g->re[GR_VX][i]) + PetscSqr(g->re[GR_VY][i])) + g->re[GR_M][i] * gfac * g->re[GR_Y][i];
  PetscCall(GritContactOverlaps(dem->ct, &dem->par, dem->floor_y, g, &os));
  s += os.energy;
  PetscCallMPI(MPIU_Allreduce(&s, en, 1, MPIU_REAL, MPIU_SUM, dem->comm));
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritDemMaxOverlap(GritDem *dem, PetscReal *ov)
{
  PetscFunctionBeginUser;
  PetscCallMPI(MPIU_Allreduce(&dem->ct->maxov, ov, 1, MPIU_REAL, MPIU_MAX, dem->comm));
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritDemListBuilds(GritDem *dem, PetscInt *n)
{
  PetscFunctionBeginUser;
  *n = dem->ct->nbuilds;
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritDemResetOverlapRecord(GritDem *dem)
{
  PetscFunctionBeginUser;
  dem->ct->maxov = 0;
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* ---- checks for the guards (collective) ---- */

/* soft walls: "outside" means entirely beyond a wall */
static inline PetscBool GrainBad(const GritDem *dem, PetscInt i, PetscBool nonfinite)
{
  const GritGrains *g = &dem->gr;
  const PetscReal   x = g->re[GR_X][i], y = g->re[GR_Y][i], vx = g->re[GR_VX][i], vy = g->re[GR_VY][i];
  if (nonfinite) return (PetscBool)(PetscIsInfOrNanReal(x) || PetscIsInfOrNanReal(y) || PetscIsInfOrNanReal(vx) || PetscIsInfOrNanReal(vy));
  return (PetscBool)!GritDemInside(dem, x, y, dem->par.a_max);
}

PetscErrorCode GritDemScanGrains(GritDem *dem, GritDemScan *sc)
{
  const GritGrains *g = &dem->gr;
  const PetscReal  *x = g->re[GR_X], *y = g->re[GR_Y], *vx = g->re[GR_VX], *vy = g->re[GR_VY];
  PetscReal         v[3] = {0, 0, -dem->ct->maxov};
  PetscFunctionBeginUser;
  for (PetscInt i = 0; i < g->nown; i++) {
    const PetscReal s = vx[i] + vy[i] + x[i] + y[i];
    v[0] += s - s;                                             /* NaN/Inf anywhere makes this NaN */
    v[1] += GritDemInside(dem, x[i], y[i], dem->par.a_max) ? 0 : 1; /* false for NaN too */
  }
  v[0] = PetscIsInfOrNanReal(v[0]) ? -1 : 0;
  v[1] = -v[1];
  PetscCallMPI(MPIU_Allreduce(MPI_IN_PLACE, v, 3, MPIU_REAL, MPIU_MIN, dem->comm));
  sc->nonfinite = (PetscBool)(v[0] < 0);
  sc->outside   = (PetscBool)(v[1] < 0);
  sc->maxov     = -v[2];
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritDemDescribeGrain(GritDem *dem, PetscBool nonfinite, char *s, size_t len)
{
  const GritGrains *g = &dem->gr;
  PetscInt          bad = PETSC_MAX_INT;
  PetscReal         info[6] = {0, 0, 0, 0, 0, 0};
  PetscFunctionBeginUser;
  for (PetscInt i = 0; i < g->nown; i++)
    if (GrainBad(dem, i, nonfinite)) bad = PetscMin(bad, g->in[GI_ID][i]);
  PetscCallMPI(MPIU_Allreduce(MPI_IN_PLACE, &bad, 1, MPIU_INT, MPI_MIN, dem->comm));
  if (bad == PETSC_MAX_INT) {
    PetscCall(PetscSNPrintf(s, len, "no grain found (the fault was transient)"));
    PetscFunctionReturn(PETSC_SUCCESS);
  }
  for (PetscInt i = 0; i < g->nown; i++)
    if (g->in[GI_ID][i] == bad) {
      info[0] = g->re[GR_X][i]; info[1] = g->re[GR_Y][i]; info[2] = g->re[GR_VX][i];
      info[3] = g->re[GR_VY][i]; info[4] = g->re[GR_AX][i]; info[5] = g->re[GR_AY][i];
    }
  PetscCallMPI(MPIU_Allreduce(MPI_IN_PLACE, info, 6, MPIU_REAL, MPIU_SUM, dem->comm));
  PetscCall(PetscSNPrintf(s, len, "grain %" PetscInt_FMT ": position (%g, %g) m, cell [0, %g] x [%g, %g] m, velocity (%g, %g) m/s, acceleration (%g, %g) m/s^2", bad, (double)info[0], (double)info[1], (double)dem->par.W, (double)dem->floor_y, (double)dem->par.H, (double)info[2], (double)info[3],
                          (double)info[4], (double)info[5]));
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritDemDescribeOverlap(GritDem *dem, char *s, size_t len)
{
  const GritGrains *g = &dem->gr;
  struct {
    double v;
    int    rank;
  } loc = {-1, (int)dem->dom.rank}, glob;
  PetscInt  ids[2] = {-1, -1}, i, j; /* second < 0: a wall */
  PetscReal ov, maxov;
  PetscFunctionBeginUser;
  PetscCall(GritContactLargestOverlap(dem->ct, &dem->par, dem->floor_y, g, &ov, &i, &j));
  loc.v = ov;
  if (i >= 0) {
    ids[0] = g->in[GI_ID][i];
    ids[1] = j >= 0 ? g->in[GI_ID][j] : j;
  }
  PetscCallMPI(MPI_Allreduce(&loc, &glob, 1, MPI_DOUBLE_INT, MPI_MAXLOC, dem->comm));
  PetscCallMPI(MPI_Bcast(ids, 2, MPIU_INT, glob.rank, dem->comm));
  PetscCall(GritDemMaxOverlap(dem, &maxov));
  if (ids[1] >= 0) PetscCall(PetscSNPrintf(s, len, "grains %" PetscInt_FMT " and %" PetscInt_FMT " overlap by %.4g d now (largest this run %.4g d)", ids[0], ids[1], glob.v / dem->par.d, (double)(maxov / dem->par.d)));
  else {
    const char *walls[4] = {"left", "right", "bottom", "top"};
    PetscCall(PetscSNPrintf(s, len, "grain %" PetscInt_FMT " and the %s wall overlap by %.4g d now (largest this run %.4g d)", ids[0], walls[PetscMax(0, -1 - ids[1])], glob.v / dem->par.d, (double)(maxov / dem->par.d)));
  }
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritDemCensus(GritDem *dem, char *s, size_t len)
{
  const GritGrains *g = &dem->gr;
  const PetscInt    N = dem->par.N;
  PetscInt         *cnt, tot = g->nown, first = -1, c = 0, foreign = 0;
  PetscFunctionBeginUser;
  s[0] = 0;
  PetscCall(PetscCalloc1(N, &cnt));
  for (PetscInt i = 0; i < g->nown; i++) {
    const PetscInt id = g->in[GI_ID][i];
    if (id >= 0 && id < N) cnt[id]++;
    else foreign++;
  }
  PetscCallMPI(MPIU_Allreduce(MPI_IN_PLACE, cnt, (PetscMPIInt)N, MPIU_INT, MPI_SUM, dem->comm));
  PetscCallMPI(MPIU_Allreduce(MPI_IN_PLACE, &tot, 1, MPIU_INT, MPI_SUM, dem->comm));
  PetscCallMPI(MPIU_Allreduce(MPI_IN_PLACE, &foreign, 1, MPIU_INT, MPI_SUM, dem->comm));
  for (PetscInt k = 0; k < N && first < 0; k++)
    if (cnt[k] != 1) { first = k; c = cnt[k]; }
  if (first >= 0 || foreign) PetscCall(PetscSNPrintf(s, len, "%" PetscInt_FMT " grains instead of %" PetscInt_FMT "; grain %" PetscInt_FMT " is %s%s", tot, N, first, c == 0 ? "lost" : "duplicated", foreign ? "; some grains carry ids outside [0, N)" : ""));
  PetscCall(PetscFree(cnt));
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritDemView(GritDem *dem, PetscViewer v)
{
  PetscFunctionBeginUser;
  PetscCall(GritParamsView(&dem->par, v));
  if (dem->pl.on) PetscCall(PetscViewerASCIIPrintf(v, "Plate friction: gamma %g, Janssen lambda %g\n", (double)dem->pl.gamma, (double)dem->pl.lambda));
  PetscCall(PetscViewerASCIIPrintf(v, "Time step %g s (t_c/%g), skin %g m, %" PetscInt_FMT " x %" PetscInt_FMT " cells of %g x %g m\n", (double)dem->dt, (double)(dem->par.tc / dem->dt), (double)dem->skin, dem->ct->ncx, dem->ct->ncy, (double)dem->ct->cw, (double)dem->ct->ch));
  PetscCall(GritDomainView(&dem->dom, v));
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritDemDestroy(GritDem *dem)
{
  PetscFunctionBeginUser;
  PetscCall(GritContactDestroy(&dem->ct));
  PetscCall(GritDomainDestroy(&dem->dom));
  PetscCall(GritGrainsDestroy(&dem->gr));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* ---- checkpoint state ----
 * The grains in id order: every migrated field, the transient fields the next half kick reads
 * (inverse inertial mass, plate-friction cap) and the positions at the last list rebuild. A
 * restart rebuilds the lists from those positions, then puts the grains where they are now:
 * the owned order, the ghosts and the Verlet list - hence the order in which contact forces
 * are summed - are those of the writing run, which goes on untouched. */
static PetscErrorCode DemFingerprint(void *ctx, GritFingerprint *fp)
{
  GritDem          *dem = (GritDem *)ctx;
  const GritParams *p   = &dem->par;
  PetscFunctionBeginUser;
  PetscCall(GritFingerprintAdd(fp, "scene_grain_count", "-grain_count", p->N));
  PetscCall(GritFingerprintAdd(fp, "scene_cell_width", "-cell_width (m)", p->W));
  PetscCall(GritFingerprintAdd(fp, "scene_cell_height", "-cell_height (m)", p->H));
  PetscCall(GritFingerprintAdd(fp, "scene_cell_gap", "-cell_gap (m)", p->h));
  PetscCall(GritFingerprintAdd(fp, "scene_floor_velocity", "-cell_floor_velocity (m/s)", p->floor_v));
  PetscCall(GritFingerprintAdd(fp, "scene_grain_diameter", "-grain_diameter (m)", p->d));
  PetscCall(GritFingerprintAdd(fp, "scene_grain_spread", "-grain_spread", p->spread));
  PetscCall(GritFingerprintAdd(fp, "scene_grain_density", "-grain_density (kg/m^3)", p->rho_m));
  PetscCall(GritFingerprintAdd(fp, "scene_restitution", "-grain_restitution", p->e));
  PetscCall(GritFingerprintAdd(fp, "scene_stiffness", "contact stiffness k (N/m; -grain_stiffness, -grain_max_overlap, -grain_impact_velocity)", p->k));
  PetscCall(GritFingerprintAdd(fp, "scene_gravity", "-grain_gravity (m/s^2)", p->g));
  PetscCall(GritFingerprintAdd(fp, "scene_time_step", "time step (s; -dem_dt, -dem_steps_per_contact, -grain_mass_scale)", dem->dt_run));
  PetscCall(GritFingerprintAdd(fp, "scene_mass_scale", "-grain_mass_scale", p->mscale));
  PetscCall(GritFingerprintAdd(fp, "scene_skin", "Verlet skin (m; -dem_skin)", dem->skin));
  PetscCall(GritFingerprintAdd(fp, "scene_grid_x", "grid nodes in x (-grid_spacing, -da_grid_x)", dem->dom.Mx));
  PetscCall(GritFingerprintAdd(fp, "scene_grid_y", "grid nodes in y (-grid_spacing, -da_grid_y)", dem->dom.My));
  PetscCall(GritFingerprintAdd(fp, "scene_plate_friction", "-plate_friction", dem->pl.gamma));
  PetscCall(GritFingerprintAdd(fp, "scene_plate_janssen", "-plate_janssen", dem->pl.lambda));
  PetscFunctionReturn(PETSC_SUCCESS);
}

#define NSAVED 4
#define NSUBGRID 6
#define NHELD 2
static const char *const SavedNames[NSAVED]     = {"inverse_inertial_mass", "friction_cap", "x_rebuild", "y_rebuild"};
static const char *const SubgridNames[NSUBGRID] = {"subgrid_factor", "subgrid_weight", "subgrid_mean_vx", "subgrid_mean_vy", "subgrid_mean_ax", "subgrid_mean_ay"};
static const char *const HeldNames[NHELD]       = {"held_fluid_force_x", "held_fluid_force_y"};
static PetscReal        *Saved(GritGrains *g, PetscInt k) { return k == 0 ? g->minv : k == 1 ? g->fcap : k == 2 ? g->x0 : g->y0; }
static PetscReal        *Subgrid(GritGrains *g, PetscInt k) { return k == 0 ? g->sge : k == 1 ? g->sgc : k == 2 ? g->sgux : k == 3 ? g->sguy : k == 4 ? g->sgax : g->sgay; }
static PetscReal        *Held(GritGrains *g, PetscInt k) { return k == 0 ? g->ffx : g->ffy; }

static PetscErrorCode WriteIdVec(GritDem *dem, PetscViewer v, const char *name, const PetscReal *c)
{
  Vec glob;
  PetscFunctionBeginUser;
  PetscCall(GritGrainsToIdOrder(dem, 1, c, NULL, &glob));
  PetscCall(PetscObjectSetName((PetscObject)glob, name));
  PetscCall(VecView(glob, v));
  PetscCall(VecDestroy(&glob));
  PetscFunctionReturn(PETSC_SUCCESS);
}

static PetscErrorCode DemSave(void *ctx, PetscViewer v)
{
  GritDem    *dem = (GritDem *)ctx;
  GritGrains *g   = &dem->gr;
  PetscReal   maxov;
  PetscFunctionBeginUser;
  PetscCall(GritDemMaxOverlap(dem, &maxov)); /* a per-rank running maximum: store the global one */
  PetscCall(PetscViewerHDF5PushGroup(v, "/grains"));
  for (PetscInt f = 0; f < GR_NREAL; f++) PetscCall(WriteIdVec(dem, v, GritGrainRealNames[f], g->re[f]));
  {
    PetscReal *r;
    PetscCall(PetscMalloc1(g->nown + 1, &r));
    for (PetscInt f = 0; f < GI_NINT; f++) {
      for (PetscInt i = 0; i < g->nown; i++) r[i] = (PetscReal)g->in[f][i];
      PetscCall(WriteIdVec(dem, v, GritGrainIntNames[f], r));
    }
    PetscCall(PetscFree(r));
  }
  for (PetscInt k = 0; k < NSAVED; k++) PetscCall(WriteIdVec(dem, v, SavedNames[k], Saved(g, k)));
  if (dem->subgrid)
    for (PetscInt k = 0; k < NSUBGRID; k++) PetscCall(WriteIdVec(dem, v, SubgridNames[k], Subgrid(g, k)));
  if (dem->held)
    for (PetscInt k = 0; k < NHELD; k++) PetscCall(WriteIdVec(dem, v, HeldNames[k], Held(g, k)));
  PetscCall(PetscViewerHDF5PopGroup(v));
  {
    const PetscInt sg = dem->subgrid, held = dem->held;
    PetscCall(PetscViewerHDF5WriteAttribute(v, "/grains", "subgrid", PETSC_INT, &sg));
    PetscCall(PetscViewerHDF5WriteAttribute(v, "/grains", "held_fluid_forces", PETSC_INT, &held));
  }
  PetscCall(PetscViewerHDF5WriteAttribute(v, "/grains", "time", PETSC_REAL, &dem->t));
  PetscCall(PetscViewerHDF5WriteAttribute(v, "/grains", "step", PETSC_INT, &dem->step));
  PetscCall(PetscViewerHDF5WriteAttribute(v, "/grains", "floor_y", PETSC_REAL, &dem->floor_y));
  PetscCall(PetscViewerHDF5WriteAttribute(v, "/grains", "max_overlap", PETSC_REAL, &maxov));
  PetscCall(PetscViewerHDF5WriteAttribute(v, "/grains", "list_builds", PETSC_INT, &dem->ct->nbuilds));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* n values per grain in id order, this rank's contiguous share of the ids */
static PetscErrorCode LoadShare(GritDem *dem, PetscViewer v, const char *name, PetscInt nloc, Vec *x)
{
  PetscFunctionBeginUser;
  PetscCall(VecCreate(dem->comm, x));
  PetscCall(VecSetSizes(*x, nloc, dem->par.N));
  PetscCall(VecSetType(*x, VECMPI));
  PetscCall(PetscObjectSetName((PetscObject)*x, name));
  PetscCall(VecLoad(*x, v));
  PetscFunctionReturn(PETSC_SUCCESS);
}

static PetscErrorCode CopyShare(Vec x, PetscInt n, PetscReal *dst)
{
  const PetscScalar *a;
  PetscFunctionBeginUser;
  PetscCall(VecGetArrayRead(x, &a));
  for (PetscInt i = 0; i < n; i++) dst[i] = PetscRealPart(a[i]);
  PetscCall(VecRestoreArrayRead(x, &a));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* per-grain values a checkpoint holds when its /grains attribute flag is set (older files: absent, 0) */
static PetscErrorCode LoadOptional(GritDem *dem, PetscViewer v, const char *flag, PetscInt n, const char *const names[], PetscInt nloc, Vec x[], PetscInt *on)
{
  PetscBool has;
  PetscFunctionBeginUser;
  *on = 0;
  PetscCall(PetscViewerHDF5HasAttribute(v, "/grains", flag, &has));
  if (has) PetscCall(PetscViewerHDF5ReadAttribute(v, "/grains", flag, PETSC_INT, NULL, on));
  if (*on) {
    PetscCall(PetscViewerHDF5PushGroup(v, "/grains"));
    for (PetscInt k = 0; k < n; k++) PetscCall(LoadShare(dem, v, names[k], nloc, &x[k]));
    PetscCall(PetscViewerHDF5PopGroup(v));
  }
  PetscFunctionReturn(PETSC_SUCCESS);
}

static PetscErrorCode DemLoad(void *ctx, PetscViewer v)
{
  GritDem       *dem = (GritDem *)ctx;
  GritGrains    *g   = &dem->gr;
  const PetscInt N = dem->par.N, size = dem->dom.size, rank = dem->dom.rank;
  const PetscInt nloc = N / size + (rank < N % size ? 1 : 0);
  Vec            cur[2], saved[NSAVED], sub[NSUBGRID], held[NHELD], x;
  PetscInt       nbuilds, sg = 0, hf = 0;
  PetscReal      maxov;
  PetscFunctionBeginUser;
  PetscCheck(g->nown == 0, dem->comm, PETSC_ERR_ORDER, "A checkpoint is loaded into an empty grain store");
  PetscCall(GritGrainsReserve(g, nloc + 1));
  PetscCall(PetscViewerHDF5PushGroup(v, "/grains"));
  for (PetscInt f = 0; f < GR_NREAL + GI_NINT; f++) {
    PetscCall(LoadShare(dem, v, f < GR_NREAL ? GritGrainRealNames[f] : GritGrainIntNames[f - GR_NREAL], nloc, &x));
    if (f < GR_NREAL) PetscCall(CopyShare(x, nloc, g->re[f]));
    else {
      const PetscScalar *a;
      PetscCall(VecGetArrayRead(x, &a));
      for (PetscInt i = 0; i < nloc; i++) g->in[f - GR_NREAL][i] = (PetscInt)PetscRealPart(a[i]);
      PetscCall(VecRestoreArrayRead(x, &a));
    }
    if (f == GR_X || f == GR_Y) cur[f - GR_X] = x;
    else PetscCall(VecDestroy(&x));
  }
  for (PetscInt k = 0; k < NSAVED; k++) PetscCall(LoadShare(dem, v, SavedNames[k], nloc, &saved[k]));
  PetscCall(PetscViewerHDF5PopGroup(v));
  PetscCall(LoadOptional(dem, v, "subgrid", NSUBGRID, SubgridNames, nloc, sub, &sg));
  PetscCall(LoadOptional(dem, v, "held_fluid_forces", NHELD, HeldNames, nloc, held, &hf));
  PetscCall(PetscViewerHDF5ReadAttribute(v, "/grains", "time", PETSC_REAL, NULL, &dem->t));
  PetscCall(PetscViewerHDF5ReadAttribute(v, "/grains", "step", PETSC_INT, NULL, &dem->step));
  PetscCall(PetscViewerHDF5ReadAttribute(v, "/grains", "floor_y", PETSC_REAL, NULL, &dem->floor_y));
  PetscCall(PetscViewerHDF5ReadAttribute(v, "/grains", "max_overlap", PETSC_REAL, NULL, &maxov));
  PetscCall(PetscViewerHDF5ReadAttribute(v, "/grains", "list_builds", PETSC_INT, NULL, &nbuilds));
  g->nown   = nloc;
  g->nghost = 0;
  PetscCall(GritDemCheckGrains(dem, "the checkpoint"));
  /* the lists as the writing run built them: from the positions at its last rebuild */
  PetscCall(CopyShare(saved[2], nloc, g->re[GR_X]));
  PetscCall(CopyShare(saved[3], nloc, g->re[GR_Y]));
  PetscCall(GritDomainRedistribute(&dem->dom, g, N));
  PetscCall(GritDemRebuild(dem));
  /* then the grains where they are now, and what the next half kick reads */
  PetscCall(GritGrainsFromIdOrder(dem, cur[0], 1, g->re[GR_X], NULL));
  PetscCall(GritGrainsFromIdOrder(dem, cur[1], 1, g->re[GR_Y], NULL));
  PetscCall(GritGrainsFromIdOrder(dem, saved[0], 1, g->minv, NULL));
  PetscCall(GritGrainsFromIdOrder(dem, saved[1], 1, g->fcap, NULL));
  dem->subgrid = (PetscBool)(sg != 0); /* the sub-grid drag the next half kick reads (the fluid forces wrote it) */
  for (PetscInt k = 0; k < (sg ? NSUBGRID : 0); k++) {
    PetscCall(GritGrainsFromIdOrder(dem, sub[k], 1, Subgrid(g, k), NULL));
    PetscCall(VecDestroy(&sub[k]));
  }
  dem->held = (PetscBool)(hf != 0); /* the fluid forces the writing run held (after the rebuild above, which clears it) */
  for (PetscInt k = 0; k < (hf ? NHELD : 0); k++) {
    PetscCall(GritGrainsFromIdOrder(dem, held[k], 1, Held(g, k), NULL));
    PetscCall(VecDestroy(&held[k]));
  }
  PetscCall(GritDomainGhostsRefresh(&dem->dom, g));
  dem->ct->nbuilds = nbuilds;
  dem->ct->maxov   = maxov;
  for (PetscInt k = 0; k < 2; k++) PetscCall(VecDestroy(&cur[k]));
  for (PetscInt k = 0; k < NSAVED; k++) PetscCall(VecDestroy(&saved[k]));
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritDemStateModule(GritDem *dem, GritStateModule *m)
{
  PetscFunctionBeginUser;
  PetscCall(GritStateModuleSet(m, "grains", DemFingerprint, DemSave, DemLoad, dem));
  PetscFunctionReturn(PETSC_SUCCESS);
}
