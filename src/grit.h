/* grit: grains falling through a fluid in a Hele-Shaw cell.
 *
 * Modules (one struct and one options prefix per physical concern):
 *   GritParams   -cell_ -grain_ -fluid_   geometry, material, contact law
 *   GritGrains   (storage)                structure-of-arrays grain storage
 *   GritDomain   -da_                     DMDA grid, rank regions, migration, ghosts
 *   GritContact  -dem_                    cell lists, Verlet skin, contact forces, integrator
 *   GritInit     -init_                   lattice, settle, flip, tags, packing cache
 *   GritOutput   -out_                    HDF5 snapshots + XDMF
 *   GritMonitor  -grit_monitor            progress lines
 *   GritCheckpoint -checkpoint_, -grit_restart  checkpoints, restart, SIGTERM/SIGINT
 *   GritGuard    -guard_                  blow-up guards, diagnostic snapshots
 * GritSim aggregates them; the time loop is GritSimStep().
 */
#pragma once
#include <petscdmda.h>
#include "compat.h"

#define GRIT_VERSION_STRING "0.1.0"

/* ------------------------------------------------------------------ */
/* Parameters: geometry, grains, fluid (buoyancy), contact law         */
typedef struct {
  /* cell (m) */
  PetscReal W, H, h;
  /* grains */
  PetscInt  N;       /* number of grains */
  PetscReal d;       /* mean diameter (m) */
  PetscReal spread;  /* relative half-width of the uniform diameter distribution */
  PetscReal rho_m;   /* grain material density (kg/m^3) */
  PetscReal e;       /* normal restitution coefficient */
  PetscReal k_user;  /* stiffness set by the user (N/m), 0: from max overlap */
  PetscReal ov_target; /* target maximum overlap / d */
  PetscReal v_impact;  /* impact speed the stiffness must hold (m/s) */
  PetscReal H_pack;    /* packing height used for the static load (m) */
  /* fluid (only buoyancy in the grain engine) */
  PetscReal rho_f;
  PetscReal g;
  /* the floor may move down at a constant speed (a piston: Janssen tests) */
  PetscReal floor_v;      /* floor velocity (m/s), <= 0 */
  PetscReal floor_y;      /* floor position at the current time (m) */
  /* derived */
  PetscReal a_min, a_max; /* radius range (m) */
  PetscReal k;            /* stiffness used (N/m) */
  PetscReal zeta;         /* damping ratio from e */
  PetscReal cdamp;        /* gamma_d = cdamp*sqrt(m_eff) = 2 zeta sqrt(k m_eff) */
  PetscReal tc;           /* shortest contact duration (smallest pair) (s) */
  PetscReal m_min;
} GritParams;

/* ------------------------------------------------------------------ */
/* Grain storage: structure of arrays. Owned grains in [0,nown), ghosts
 * in [nown, nown+nghost). Fields in re[]/in[] migrate with the grain.  */
/* VPX/VPY: velocity predicted at the end of the step, used by the dashpots */
enum { GR_X, GR_Y, GR_VX, GR_VY, GR_AX, GR_AY, GR_VPX, GR_VPY, GR_R, GR_M, GR_NREAL };
enum { GI_ID, GI_LAYER, GI_TRACER, GI_NINT };

typedef struct {
  PetscInt   nown, nghost, cap;
  PetscReal *re[GR_NREAL];
  PetscInt  *in[GI_NINT];
  /* transient, not migrated: forces, positions at last rebuild, inverse inertial
     mass (1/m, or 1/(m + added fluid mass)), plate-friction cap (N) */
  PetscReal *fx, *fy, *x0, *y0, *minv, *fcap;
} GritGrains;

PetscErrorCode GritGrainsReserve(GritGrains *, PetscInt);
PetscErrorCode GritGrainsPermuteOwned(GritGrains *, const PetscInt *perm);
PetscErrorCode GritGrainsDestroy(GritGrains *);

/* ------------------------------------------------------------------ */
/* Domain: DMDA over the cell; the DMDA ownership defines rank regions */
enum { GD_LEFT, GD_RIGHT, GD_DOWN, GD_UP };
typedef struct {
  MPI_Comm    comm;
  PetscMPIInt rank, size;
  DM          da;
  PetscInt    Mx, My;   /* nodes */
  PetscReal   hx, hy;   /* node spacing (m) */
  PetscReal   lfac;     /* lattice spacing in mean diameters */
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
  PetscReal gamma;   /* Coulomb coefficient grain-glass */
  PetscReal lambda;  /* Janssen ratio normal/in-plane stress */
  PetscBool on;
} GritPlate;

/* ------------------------------------------------------------------ */
/* Contacts, neighbour lists and the velocity-Verlet integrator        */
typedef struct {
  PetscReal  dt, steps_per_tc, dt_user;
  PetscReal  skin;              /* Verlet skin (m) */
  PetscReal  rc;                /* list cut-off 2 a_max + skin (m) */
  PetscInt   ncx, ncy;          /* global cell grid */
  PetscReal  cw, ch;            /* cell size (m) >= rc */
  PetscInt   cx0, cy0, lcx, lcy;/* local window of cells */
  PetscInt  *cellstart, cellcap;
  PetscInt  *cellof, *perm, *order, *pos, sortcap;
  PetscInt  *nstart, *nbr;
  PetscReal *gam;               /* dashpot coefficient per listed pair, 2 zeta sqrt(k m_eff) */
  size_t     nbrcap, nnbr;
  PetscInt   nbuilds;
  PetscReal  maxov;             /* running maximum overlap (m) over owned-grain contacts */
  PetscReal  drag;              /* extra linear drag (1/s), only while settling */
} GritContact;

PetscErrorCode GritContactSetUp(GritContact *, const GritParams *, const GritDomain *);
PetscErrorCode GritContactSortOwned(GritContact *, const GritDomain *, GritGrains *);
PetscErrorCode GritContactBuildList(GritContact *, const GritParams *, const GritDomain *, GritGrains *);
PetscErrorCode GritContactForces(GritContact *, const GritParams *, const GritPlate *, GritGrains *);
PetscErrorCode GritContactDestroy(GritContact *);
PetscErrorCode GritContactElasticEnergy(const GritContact *, const GritParams *, const GritGrains *, PetscReal *);
PetscErrorCode GritContactListBrute(const GritContact *, const GritGrains *, PetscReal margin, PetscInt *npairs, PetscInt *nmissing);

/* ------------------------------------------------------------------ */
/* Darcy fluid (-fluid_): grid fields, pressure, fluid forces on grains */
enum { GF_RS, GF_C, GF_UX, GF_UY, GF_P, GF_PHI2, GF_DRS, GF_NF }; /* GF_DRS: d/dt of the deposited solid area (m^2/s) */
struct _n_GritPressure;
struct _n_GritCompress;
typedef struct {
  PetscBool  on;             /* -fluid_model darcy */
  PetscReal  mu;             /* viscosity (Pa s) */
  PetscReal  K_cc;           /* Carman-Kozeny constant */
  PetscReal  rs_min, rs_max; /* solid fraction clamps in kappa and n */
  PetscReal  f3d;            /* 2-D -> 3-D solid fraction factor */
  PetscReal  a_perm;         /* grain radius in Carman-Kozeny (m) */
  PetscBool  pressure_force, added_mass, plate_drag;
  PetscInt   solve_every;    /* largest number of grain steps between pressure solves */
  PetscReal  tau_frac;       /* solve at least every tau_frac * tau_min / dt steps */
  PetscReal  tau_min;        /* smallest drag relaxation time rho_m kappa rho_s / mu of the last fields (s) */
  PetscInt   next_solve, interval;
  DM         daf;            /* box-stencil DMDA, GF_NF dof, same ownership as the pressure DMDA */
  Vec        G, Gloc;        /* node fields (global, ghosted local) */
  Vec        c, rhs, p;      /* on the pressure DMDA */
  struct _n_GritPressure *P;  /* K_T = inf: incompressible Poisson solver (KSP) */
  PetscReal  K_T;             /* fluid bulk modulus (Pa), PETSC_INFINITY: incompressible */
  struct _n_GritCompress *C;  /* K_T finite: compressible pressure (TS); NULL otherwise */
  PetscReal  mass0;           /* fluid mass sum A phi (1 + p/K) at the first solve (m^2) */
  PetscInt   nsolves, kspits;
  PetscReal  dep_grains[3], dep_grid[3]; /* last deposition: solid area, momentum (V v) summed over grains and over nodes */
} GritFluid;

/* ------------------------------------------------------------------ */
/* Initial state */
typedef enum { GRIT_INIT_SETTLE, GRIT_INIT_HEX, GRIT_INIT_FILE, GRIT_INIT_NONE } GritInitType;
extern const char *const GritInitTypes[];
typedef struct {
  GritInitType type;
  PetscInt     seed;
  PetscInt     nlayers;
  PetscReal    tracer_frac;
  PetscReal    lattice_gap;   /* lattice spacing / max diameter - 1 */
  PetscReal    hex_spacing;   /* lattice spacing / mean diameter (hex init) */
  PetscReal    settle_tmax;   /* s */
  PetscReal    settle_ke;     /* KE / (N m g d) threshold */
  PetscReal    settle_drag;   /* 1/s */
  PetscBool    flip, use_cache;
  char         cache_dir[PETSC_MAX_PATH_LEN];
  char         file[PETSC_MAX_PATH_LEN];
  PetscReal    vjitter;       /* initial random speed (m/s) */
} GritInit;

/* ------------------------------------------------------------------ */
/* Output */
typedef struct {
  char       dir[PETSC_MAX_PATH_LEN];
  PetscReal  interval;    /* s of simulated time, 0: off */
  PetscInt   every;       /* steps, 0: off */
  PetscInt   count;       /* snapshots written */
  PetscReal  next_t;
  PetscReal *times;
  PetscInt   timescap;
  PetscBool  enabled;
} GritOutput;

/* ------------------------------------------------------------------ */
typedef struct {
  PetscBool     on;
  PetscInt      every;
  PetscLogDouble wall0;
  PetscInt      step0;
  PetscInt      warmup;    /* steps excluded from the timing line */
  PetscLogDouble wallw;    /* wall time at the end of the warm-up */
} GritMonitor;

/* Log stages and events, registered once per process (GritLogRegister). */
typedef struct {
  PetscLogStage settle, run, io;
  PetscLogEvent migrate, ghost_build, ghost_refresh, force, list, integrate, write, deposit, pressure, fluidforce;
} GritLogIds;
extern GritLogIds GritLog;
PetscErrorCode    GritLogRegister(void);

/* ------------------------------------------------------------------ */
/* Checkpoints and restart (-checkpoint_, -grit_restart; src/checkpoint.c) */
typedef struct {
  PetscInt       every;       /* steps between checkpoints, 0: off */
  PetscReal      minutes;     /* wall-clock minutes between checkpoints, 0: off */
  PetscInt       keep;        /* newest checkpoints kept */
  PetscInt       check_every; /* steps between collective checks of signals and the wall clock */
  PetscBool      on_signal;   /* SIGTERM/SIGINT: write a checkpoint and stop */
  PetscBool      at_end;      /* also write one when the run ends */
  char           dir[PETSC_MAX_PATH_LEN];
  char           restart[PETSC_MAX_PATH_LEN]; /* -grit_restart FILE or DIR ('' : none) */
  PetscBool      restarted;
  PetscLogDouble wall_last;
  PetscInt       nwritten;
  PetscInt       exit_code;   /* 128 + signal number after a signal stop, else 0 */
  PetscReal      test_sleep;  /* hidden test option: sleep (s) inside the write of checkpoint number test_sleep_at */
  PetscInt       test_sleep_at;
} GritCheckpoint;

/* ------------------------------------------------------------------ */
/* Guards (-guard_; src/guard.c): every cause stops the run through GritGuardFail */
typedef enum { GRIT_GUARD_NAN_GRAIN, GRIT_GUARD_OUTSIDE, GRIT_GUARD_OVERLAP, GRIT_GUARD_NAN_FIELD, GRIT_GUARD_COUNT, GRIT_GUARD_SOLVER, GRIT_GUARD_ERROR } GritGuardCause;
extern const char *const GritGuardCauses[];
typedef struct {
  PetscReal max_overlap; /* abort above this overlap, fraction of d */
  PetscInt  every;       /* steps between the collective grain/field checks */
  PetscInt  nsolves;     /* fluid solves at the last field check */
  PetscBool failed;      /* the diagnostic path ran already */
  char      errmsg[1024];/* the message of the failure */
  char      inject[32];  /* hidden test options: fault injected before step inject_step */
  PetscInt  inject_step, inject_id;
} GritGuard;

/* Fluid state for checkpoints: the Vecs and counters a restart must restore
 * (GritFluidGetState); a solver adds its own there, checkpoint.c loops over them. */
#define GRIT_STATE_MAX 16
typedef struct {
  PetscInt    nvec, nint, nreal;
  Vec         vec[GRIT_STATE_MAX];
  const char *vname[GRIT_STATE_MAX];
  PetscInt   *ival[GRIT_STATE_MAX];
  const char *iname[GRIT_STATE_MAX];
  PetscReal  *rval[GRIT_STATE_MAX];
  const char *rname[GRIT_STATE_MAX];
} GritStateList;

typedef struct _n_GritSim *GritSim;
struct _n_GritSim {
  MPI_Comm    comm;
  GritParams  par;
  GritDomain  dom;
  GritGrains  gr;
  GritContact ct;
  GritInit    init;
  GritFluid   fl;
  GritPlate   pl;
  GritOutput  out;
  GritMonitor mon;
  PetscReal   t, t_final;
  PetscInt    step, max_steps;
  PetscInt    options_check_solves; /* the full unused-option check is due once this many fluid solves are done (-1: done) */
  GritCheckpoint ck;
  GritGuard      guard;
};

PetscErrorCode GritParamsSetFromOptions(GritParams *, MPI_Comm);
PetscErrorCode GritParamsView(const GritParams *, PetscViewer);

PetscErrorCode GritSimCreate(MPI_Comm, GritSim *);
PetscErrorCode GritSimSetFromOptions(GritSim);
PetscErrorCode GritCheckUnusedOptions(MPI_Comm, PetscBool ours_only); /* with -options_left: unused options are errors */
PetscErrorCode GritSimSetUpModules(GritSim);   /* domain, lists, solvers; checks grit's options */
PetscErrorCode GritSimSetUp(GritSim);
PetscErrorCode GritSimCheckGrains(GritSim); /* every grain finite and inside the cell */            /* domain, contact, initial state */
PetscErrorCode GritSimRebuild(GritSim);          /* migrate, sort, ghosts, lists */
PetscErrorCode GritSimPrime(GritSim);            /* forces at t0 */
PetscErrorCode GritSimStep(GritSim);
PetscErrorCode GritSimRun(GritSim);
PetscErrorCode GritSimView(GritSim, PetscViewer);
PetscErrorCode GritSimDestroy(GritSim *);
PetscErrorCode GritSimAddGrain(GritSim, PetscInt id, PetscReal x, PetscReal y, PetscReal vx, PetscReal vy, PetscReal r);
PetscErrorCode GritSimKineticEnergy(GritSim, PetscReal *);
PetscErrorCode GritSimEnergy(GritSim, PetscReal *); /* kinetic + elastic + gravitational */
PetscErrorCode GritSimGatherById(GritSim, PetscInt field, PetscReal *all); /* all[N] on every rank */
PetscErrorCode GritSimMaxOverlap(GritSim, PetscReal *);

PetscErrorCode GritFluidSetFromOptions(GritFluid *, const GritParams *, MPI_Comm);
PetscErrorCode GritFluidSetUp(GritFluid *, const GritDomain *);
PetscErrorCode GritFluidDeposit(GritFluid *, const GritDomain *, const GritParams *, const GritGrains *);
PetscErrorCode GritFluidSolve(GritFluid *, const GritDomain *, PetscReal t); /* pressure at time t */
PetscErrorCode GritFluidMassDrift(GritFluid *, PetscReal *rel); /* compressible: relative change of the fluid mass since the first solve, 0 otherwise */
PetscErrorCode GritFluidForces(GritFluid *, const GritDomain *, const GritParams *, GritGrains *);
PetscErrorCode GritFluidView(const GritFluid *, PetscViewer);
PetscErrorCode GritFluidWrite(GritFluid *, const GritDomain *, PetscViewer);
PetscErrorCode GritFluidDestroy(GritFluid *);
PetscErrorCode GritPlateSetFromOptions(GritPlate *, MPI_Comm);

PetscErrorCode GritInitSetFromOptions(GritInit *, MPI_Comm);
PetscErrorCode GritInitApply(GritSim);
PetscReal      GritHashUniform(PetscInt seed, PetscInt stream, PetscInt id);

PetscErrorCode GritOutputSetFromOptions(GritOutput *, MPI_Comm);
PetscErrorCode GritOutputPrepare(GritSim);       /* check output dir is writable */
PetscErrorCode GritOutputMaybeWrite(GritSim);
PetscErrorCode GritOutputWriteSnapshot(GritSim, const char *path, const char *cache_key);
PetscErrorCode GritReadGrains(GritSim, const char *path, PetscReal *t, PetscBool *found_attr_match, const char *key);
PetscErrorCode GritOutputDestroy(GritOutput *);
PetscErrorCode GritMkdirP(const char *dir);

PetscErrorCode GritMonitorSetFromOptions(GritMonitor *, MPI_Comm);
PetscErrorCode GritMonitorStep(GritSim, PetscBool force);

/* an error handler that keeps the first message of an error (guards, failed writes) */
typedef struct {
  char           msg[1024];
  PetscErrorCode code;
  PetscBool      self; /* raised on one rank only */
} GritErrRecord;
PetscErrorCode GritErrRecordInit(GritErrRecord *);
PetscErrorCode GritRecordErrorHandler(MPI_Comm, int, const char *, const char *, PetscErrorCode, PetscErrorType, const char *, void *);
PetscErrorCode GritFreeBytes(const char *dir, PetscLogDouble *bytes); /* free space of the file system of dir, -1 if unknown */

/* id-order scatter of per-grain data (io.c): owned order <-> a global Vec whose row k is grain k */
PetscErrorCode GritGrainsToIdOrder(GritSim, PetscInt bs, const PetscReal *c0, const PetscReal *c1, Vec *glob);
PetscErrorCode GritGrainsFromIdOrder(GritSim, Vec glob, PetscInt bs, PetscReal *c0, PetscReal *c1);

PetscErrorCode GritCheckpointSetFromOptions(GritCheckpoint *, const GritOutput *, MPI_Comm);
PetscErrorCode GritCheckpointPrepare(GritSim);                 /* checkpoint directory writable, signal handlers */
PetscErrorCode GritCheckpointRestart(GritSim);                 /* the state of -grit_restart FILE|DIR */
PetscErrorCode GritCheckpointWrite(GritSim, const char *reason);
PetscErrorCode GritCheckpointStep(GritSim, PetscBool *stop);   /* in the time loop: due checkpoints, signals */
PetscErrorCode GritCheckpointEnd(GritSim);                     /* at the end of the run */

PetscErrorCode GritGuardSetFromOptions(GritGuard *, MPI_Comm);
PetscErrorCode GritGuardStep(GritSim);                         /* one step under the guards */
PetscErrorCode GritGuardCheck(GritSim);                        /* collective checks of grains and fields */
PetscErrorCode GritGuardFail(GritSim, GritGuardCause, const char *detail); /* message, diag_<step>.h5, error */

PetscErrorCode GritFluidGetState(GritFluid *, GritStateList *);
PetscErrorCode GritFluidResetHistory(GritFluid *);
