/* dem: the grain engine - soft disks in a closed Hele-Shaw cell, velocity Verlet.
 *
 *   params.c   -cell_, -grain_   cell geometry, grain material, the contact law (k from a target
 *                                overlap, gamma_d from e, contact time t_c)
 *   grains.c                     structure-of-arrays storage, id-order scatter
 *   domain.c   -grid_            the DMDA over the cell, rank regions, migration, ghosts
 *   contact.c                    cell lists, the Verlet list, one spring-dashpot law for pairs
 *                                and walls, energies, overlaps
 *   engine.c   -dem_, -plate_    the engine: time step, the phases of a step (drift, forces,
 *                                kick), settling mode, plate friction after Janssen, checks,
 *                                its checkpoint state
 *
 * The engine knows nothing of fluids: a coupled step is drift, GritDemForces, the caller's
 * extra forces on the owned grains (fx, fy, minv), kick. */
#pragma once
#include <petscdmda.h>
#include "../util/util.h"

/* ------------------------------------------------------------------ */
/* Cell, material and contact law (-cell_, -grain_)                     */
typedef struct {
  /* cell (m) */
  PetscReal W, H, h;
  PetscReal floor_v; /* floor velocity (m/s), <= 0: a piston (Janssen tests) */
  /* grains */
  PetscInt  N;
  PetscReal d, spread, rho_m, e;
  PetscReal k_user, ov_target, v_impact, H_pack, g;
  /* given by the fluid module: buoyancy (rho_m - rho_f) g */
  PetscReal rho_f;
  /* derived */
  PetscReal a_min, a_max; /* radius range (m) */
  PetscReal k;            /* stiffness used (N/m) */
  PetscReal F_static;     /* the static load that sets k from -grain_max_overlap: 4 x the buoyant weight of a one-diameter column of the packing (N) */
  PetscReal zeta;         /* damping ratio from e */
  PetscReal cdamp;        /* gamma_d = cdamp sqrt(m_eff) = 2 zeta sqrt(k m_eff) */
  PetscReal tc;           /* shortest contact duration (smallest pair) (s), of the grains' own mass */
  PetscReal mscale;       /* inertia (mass) scaling of production runs: inertial mass mscale m (-grain_mass_scale) */
  PetscReal st_max;       /* largest grain Stokes number mass scaling is allowed to reach */
  PetscReal m_min;
} GritParams;

extern const GritOptionTable GritCellOptions, GritGrainOptions, GritDemOptions, GritPlateOptions, GritGridOptions;

/* ------------------------------------------------------------------ */
/* Grain storage: structure of arrays. Owned grains in [0,nown), ghosts in [nown, nown+nghost).
 * VPX/VPY: the velocity predicted at the end of the step, used by the dashpots.            */
enum { GR_X, GR_Y, GR_VX, GR_VY, GR_AX, GR_AY, GR_VPX, GR_VPY, GR_R, GR_M, GR_NREAL };
enum { GI_ID, GI_LAYER, GI_TRACER, GI_NINT };
extern const char *const GritGrainRealNames[GR_NREAL], *const GritGrainIntNames[GI_NINT];

typedef struct {
  PetscInt   nown, nghost, cap;
  PetscReal *re[GR_NREAL];
  PetscInt  *in[GI_NINT];
  /* transient, not migrated: forces, positions at the last rebuild, inverse inertial mass
     (1/m, or 1/(m + added fluid mass)), plate-friction cap (N); the sub-grid drag of the fluid
     over a half kick h (written by the fluid forces, read by the next half kicks): the factor
     E = exp(-h/tau) of the velocity, the weight c = (1 - E) tau (s) of the acceleration, and the
     grid's mean grain velocity u (m/s) and acceleration ab (m/s^2) at the grain; the velocity
     relative to the mean relaxes, the mean is kicked: v <- E v + c a + (1 - E) u + (h - c) ab;
     the fluid force held between refreshes (-fluid_hold_forces, N) */
  PetscReal *fx, *fy, *x0, *y0, *minv, *fcap;
  PetscReal *sge, *sgc, *sgux, *sguy, *sgax, *sgay;
  PetscReal *ffx, *ffy;
} GritGrains;

PetscErrorCode GritGrainsReserve(GritGrains *, PetscInt);
PetscErrorCode GritGrainsPermuteOwned(GritGrains *, const PetscInt *perm);
PetscErrorCode GritGrainsDestroy(GritGrains *);

/* ------------------------------------------------------------------ */
/* Domain: DMDA over the cell; the DMDA ownership defines the rank regions */
enum { GD_LEFT, GD_RIGHT, GD_DOWN, GD_UP };
typedef struct {
  MPI_Comm    comm;
  PetscMPIInt rank, size;
  DM          da;
  PetscInt    Mx, My;   /* nodes */
  PetscReal   hx, hy;   /* node spacing (m) */
  PetscReal   lfac;     /* lattice spacing in mean diameters (-grid_spacing) */
  PetscBool   mgf;      /* -grid_mg_friendly */
  PetscInt    px, py, ix, iy;
  PetscMPIInt nb[4];
  PetscReal  *xcut, *ycut; /* px+1 and py+1 region boundaries (+-inf at the cell edges) */
  PetscReal   xlo, xhi, ylo, yhi;
  PetscReal   minwidth; /* smallest subdomain extent (m) over all ranks */
  PetscReal   rc;       /* ghost cut-off (m) */
  /* ghost bookkeeping, kept between rebuilds for position refreshes */
  PetscInt    nsend[4], sendcap[4], *send[4];
  PetscInt    nrecv[4], recvoff[4];
  PetscReal  *sbuf[4], *rbuf[4];
  PetscInt    sbufcap[4], rbufcap[4];
} GritDomain;

PetscErrorCode GritDomainGridSize(const GritDomain *, MPI_Comm, const GritParams *, PetscInt *Mx, PetscInt *My); /* before the DMDA (and -da_grid_x/y) */
PetscErrorCode GritDomainSetUp(GritDomain *, MPI_Comm, const GritParams *, PetscReal rc);
PetscErrorCode GritDomainOwnerOf(const GritDomain *, PetscReal x, PetscReal y, PetscMPIInt *rank);
PetscErrorCode GritDomainMigrate(GritDomain *, GritGrains *, PetscInt Nglobal);
PetscErrorCode GritDomainRedistribute(GritDomain *, GritGrains *, PetscInt Nglobal);
PetscErrorCode GritDomainGhostsBuild(GritDomain *, GritGrains *);
PetscErrorCode GritDomainGhostsRefresh(GritDomain *, GritGrains *);
PetscErrorCode GritDomainView(const GritDomain *, PetscViewer);
PetscErrorCode GritDomainDestroy(GritDomain *);

/* ------------------------------------------------------------------ */
/* Plate friction after Janssen (-plate_): cap 2 gamma lambda S_p P_par per grain */
typedef struct {
  PetscReal gamma;  /* Coulomb coefficient grain-glass */
  PetscReal lambda; /* Janssen ratio normal/in-plane stress */
  PetscBool on;
} GritPlate;

/* ------------------------------------------------------------------ */
/* The engine                                                          */
typedef struct _n_GritContact *GritContact; /* cell lists, Verlet list (dem/contact.c) */

typedef enum { GRIT_DEM_RUN, GRIT_DEM_SETTLE } GritDemMode;

/* what a phase of the step found wrong (collective): the caller reports it */
typedef enum { GRIT_STATUS_OK, GRIT_STATUS_NAN_GRAIN } GritStatus;

typedef struct {
  MPI_Comm    comm;
  GritParams  par;
  GritGrains  gr;
  GritDomain  dom;
  GritContact ct;
  GritPlate   pl;
  /* -dem_ */
  PetscReal steps_per_tc, dt_user, skin_d, t_final;
  PetscInt  max_steps;
  /* derived */
  PetscReal dt, skin, rc;
  PetscReal dt_settle, dt_run; /* the time step of each mode: mass scaling lengthens the run's by sqrt(mscale) */
  /* state */
  GritDemMode mode;
  PetscReal   drag;    /* settling: linear drag (1/s) */
  PetscReal   damp;    /* settling: local non-viscous damping coefficient (-), 0: off */
  PetscReal   fsum;    /* settling: sum of |gravity + contact force| over the owned grains at the last force evaluation (N) */
  PetscReal   floor_y; /* floor position now (m) */
  PetscReal   t;        /* simulated time (s) */
  PetscReal   t_forces; /* time of the positions the forces are evaluated at: t after GritDemPrime, t + dt after GritDemDrift */
  PetscInt    step;
  PetscBool   subgrid; /* the half kicks apply the sub-grid drag of gr.sge ... gr.sguy (set by the fluid forces of each step) */
  PetscBool   held;    /* gr.ffx, gr.ffy hold the fluid forces for the grains' current order and the fluid's current fields:
                          the fluid sets it when it fills them, a rebuild (grains migrated, reordered) and a new pressure clear it */
} GritDem;

/* result of a scan over the owned grains (collective): every -guard_every steps */
typedef struct {
  PetscBool nonfinite; /* a position or velocity is NaN/Inf */
  PetscBool outside;   /* a grain lies entirely beyond a wall */
  PetscReal maxov;     /* the largest overlap of the run so far (m) */
} GritDemScan;

PetscErrorCode GritDemSetFromOptions(GritDem *, MPI_Comm, PetscReal rho_f);
PetscErrorCode GritDemSetUp(GritDem *);              /* domain, cell lists: everything but the grains */
/* before GritDemSetUp: the memory one rank needs for the engine (grains, lists, cells), the grid
   size the fluid will have (with -da_grid_x/y); text: what it is made of */
PetscErrorCode GritDemMemoryEstimate(GritDem *, PetscMPIInt size, PetscLogDouble *bytes, PetscInt *Mx, PetscInt *My, char *text, size_t len);
PetscErrorCode GritDemAddGrain(GritDem *, PetscInt id, PetscReal x, PetscReal y, PetscReal vx, PetscReal vy, PetscReal r); /* kept by the rank whose region holds it */
/* every grain finite, its centre in the cell, its radius in the range the neighbour search and
   the time step are built for, the count right; source names where the grains came from */
PetscErrorCode GritDemCheckGrains(GritDem *, const char *source);
PetscErrorCode GritDemRebuild(GritDem *);            /* migrate, sort, ghosts, list */
PetscErrorCode GritDemPrime(GritDem *);              /* before forces at t0: predicted velocities, lists */
PetscErrorCode GritDemDrift(GritDem *, GritStatus *); /* first half kick, drift, predictor; rebuild or ghost refresh */
PetscErrorCode GritDemForces(GritDem *);             /* gravity with buoyancy, walls, contacts, plate-friction caps, settling drag at the new time */
PetscErrorCode GritDemAccelerate(GritDem *);         /* a = f / m_inertial (after the forces of GritDemPrime) */
PetscErrorCode GritDemKick(GritDem *);               /* second half kick; the clock advances */
PetscErrorCode GritDemStep(GritDem *, GritStatus *); /* a dry step: drift, forces, kick */
PetscErrorCode GritDemSetMode(GritDem *, GritDemMode, PetscReal drag); /* settling: dry, fixed floor, no plate friction, drag */
PetscErrorCode GritDemSetDamping(GritDem *, PetscReal alpha);           /* settling: local damping -alpha |F_c| sign(v_c) per component (0: off) */
/* the contact law and time step (packing with soft contacts, and back): k, the dashpots from e,
   t_c and dt; GritDemPrime next (its rebuild caches the dashpot coefficients of the new k) */
PetscErrorCode GritDemSetContactLaw(GritDem *, PetscReal k, PetscReal dt);
/* FIRE (Bitzek et al. 2006): the power P = sum F_i . v_i of the forces of the last evaluation,
   summed exactly in fixed point (so that its sign, which FIRE acts on, is the same on any rank
   count); the mixing v_i <- (1 - a) v_i + a |v_i| F_i / |F_i| per grain, or v = 0 (stop) */
PetscErrorCode GritDemFirePower(GritDem *, PetscReal *P);
PetscErrorCode GritDemFireMix(GritDem *, PetscReal a, PetscBool stop);
PetscErrorCode GritDemUnbalancedForce(GritDem *, PetscReal *);          /* settling: sum |F_i| / sum m_i g' (gravity with buoyancy; drag and damping excluded) */
PetscErrorCode GritDemOverlapStats(GritDem *, PetscReal *max, PetscReal *mean); /* now: the largest overlap (pairs and walls) and the mean over grain pairs in contact (m) */
PetscErrorCode GritDemKineticEnergy(GritDem *, PetscReal *);
PetscErrorCode GritDemEnergy(GritDem *, PetscReal *); /* kinetic + elastic + gravitational (with buoyancy, above the floor) */
PetscErrorCode GritDemMaxOverlap(GritDem *, PetscReal *);
PetscErrorCode GritDemGatherById(GritDem *, PetscInt field, PetscReal *all); /* all[N] on every rank (tests, small N) */
PetscErrorCode GritDemScanGrains(GritDem *, GritDemScan *);
PetscErrorCode GritDemDescribeGrain(GritDem *, PetscBool nonfinite, char *, size_t); /* the first bad grain by id (collective) */
PetscErrorCode GritDemDescribeOverlap(GritDem *, char *, size_t);
PetscErrorCode GritDemCensus(GritDem *, char *, size_t); /* the first lost or duplicated grain, "" if none */
PetscErrorCode GritDemListBuilds(GritDem *, PetscInt *);
PetscErrorCode GritDemResetOverlapRecord(GritDem *); /* the largest overlap is recorded afresh (the run after settling) */
PetscErrorCode GritDemView(GritDem *, PetscViewer);
PetscErrorCode GritDemDestroy(GritDem *);
PetscErrorCode GritDemStateModule(GritDem *, GritStateModule *); /* checkpoint: fingerprint, save, load */

/* id-order scatter of per-grain data: owned order <-> a global Vec whose row k is grain k */
PetscErrorCode GritGrainsToIdOrder(GritDem *, PetscInt bs, const PetscReal *c0, const PetscReal *c1, Vec *glob);
PetscErrorCode GritGrainsFromIdOrder(GritDem *, Vec glob, PetscInt bs, PetscReal *c0, PetscReal *c1);

/* The plate-friction limiter (engine.c): the fraction of a speed s that a decrement dv of the
 * speed keeps (never reversing); the sub-grid drag's mean acceleration uses it too (forces.c). */
static inline PetscReal GritPlateKeep(PetscReal s, PetscReal dv) { return s > dv ? 1 - dv / s : 0; }

/* "inside the cell": the centre within the walls widened by margin (0: strictly inside; a_max:
   not entirely beyond a wall, as soft walls let a centre pass a wall a little) */
static inline PetscBool GritDemInside(const GritDem *dem, PetscReal x, PetscReal y, PetscReal margin)
{
  return (PetscBool)(x > -margin && x < dem->par.W + margin && y > dem->floor_y - margin && y < dem->par.H + margin); /* false for NaN */
}
