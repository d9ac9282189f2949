/* run: the driver - the top layer, where control starts and every report is made.
 *
 *   sim.c      GritSim: the modules wired together, the guarded step (the algorithm of one
 *              coupled step), the time loop, checkpoints due and signals
 *   guard.c    -guard_   checks of grains and fields, and the one way a run stops on trouble
 *              (message, diag_<step>.h5, error); checks and reports, never steps
 *   inject.c             the guards' test fault injection (hidden -guard_test_* options)
 *   init.c     -init_    initial states: lattice, settling (the engine's settling mode), turning
 *                        over, tags, the packing cache
 *   monitor.c            progress lines (-grit_monitor)
 *   options.c  -grit_    the list of every options table (help, docs, the unused-option check),
 *                        -grit_check
 */
#pragma once
#include "../io/io.h"

/* ------------------------------------------------------------------ */
/* -grit_: the driver's own options */
typedef struct {
  PetscBool monitor;
  PetscInt  monitor_every, timing_warmup;
  char      restart[PETSC_MAX_PATH_LEN];
  PetscBool check;
  PetscBool options_doc; /* hidden: print docs/options.md and stop */
} GritRunOptions;

/* ------------------------------------------------------------------ */
/* Initial state (-init_) */
typedef enum { GRIT_INIT_SETTLE, GRIT_INIT_HEX, GRIT_INIT_FILE, GRIT_INIT_NONE } GritInitType;
typedef struct {
  PetscInt  type; /* GritInitType */
  PetscInt  seed;
  PetscInt  nlayers;
  PetscReal tracer_frac;
  PetscReal lattice_gap; /* lattice spacing / max diameter - 1 */
  PetscReal hex_spacing; /* lattice spacing / mean diameter (hex init) */
  PetscReal settle_tmax; /* s */
  PetscReal settle_ke;   /* KE / (N m g d) threshold */
  PetscReal settle_drag; /* 1/s */
  PetscBool flip, use_cache;
  char      cache_dir[PETSC_MAX_PATH_LEN];
  char      file[PETSC_MAX_PATH_LEN];
  PetscReal vjitter; /* initial random speed (m/s) */
  /* how the settled packing is made (-init_pack) and the parameters of relax */
  PetscInt  pack;          /* GritPackMethod */
  PetscReal pack_fraction; /* 2-D solid fraction of the compact start lattice */
  PetscReal pack_overlap;  /* overlap target of the soft contacts (fraction of d) */
  PetscReal pack_damping;  /* local damping coefficient */
  PetscReal pack_spc;      /* steps per contact time while relaxing */
  PetscReal pack_force;    /* settled: unbalanced force / weight below this */
  PetscInt  pack_max_steps, pack_check_steps;
} GritInit;
typedef enum { GRIT_PACK_SETTLE, GRIT_PACK_RELAX } GritPackMethod;

/* ------------------------------------------------------------------ */
typedef struct {
  PetscLogDouble wall0, wallw; /* at the start of the run, at the end of the warm-up */
  PetscInt       step0;
  PetscLogDouble wlast;        /* the last line: wall clock, step, smoothed rate (steps/s) */
  PetscInt       slast;
  PetscReal      rate;
  PetscLogDouble wconv; /* settling: wall clock and log(progress) of the last line, smoothed decay rate of log(progress) (1/s) */
  PetscReal      lconv, conv_rate;
} GritMonitor;

/* ------------------------------------------------------------------ */
/* Stop criteria (-stop_; stop.c) */
typedef struct {
  PetscReal floor_d;    /* mean diameters; < 0: off */
  PetscReal settled_ke; /* N m g d; 0: off */
  PetscInt  every;      /* steps */
  PetscBool armed;      /* the kinetic energy has been above 10 settled_ke (checkpointed) */
} GritStop;

/* ------------------------------------------------------------------ */
/* Guards (-guard_) */
typedef enum { GRIT_GUARD_NONE, GRIT_GUARD_NAN_GRAIN, GRIT_GUARD_OUTSIDE, GRIT_GUARD_OVERLAP, GRIT_GUARD_NAN_FIELD, GRIT_GUARD_COUNT, GRIT_GUARD_SOLVER, GRIT_GUARD_ERROR } GritGuardCause;
typedef struct {
  PetscReal max_overlap; /* abort above this overlap, fraction of d */
  PetscInt  every;       /* steps between the collective grain/field checks */
  PetscBool failed;      /* the report ran already */
  char      errmsg[1024];
  char      inject[32]; /* hidden test options: the fault injected before step inject_step */
  PetscInt  inject_step, inject_id;
} GritGuard;

typedef struct _n_GritSim *GritSim;
struct _n_GritSim {
  MPI_Comm       comm;
  GritRunOptions run;
  GritDem        dem;
  GritFluid      fl;
  GritInit       init;
  GritOutput     out;
  GritMonitor    mon;
  GritCheckpoint ck;
  GritGuard      guard;
  GritStop       stop;
  PetscBool      restarted;
  char           restart_path[PETSC_MAX_PATH_LEN]; /* the checkpoint -grit_restart resolved to (verified) */
  PetscInt       exit_code;            /* 128 + signal number after a signal stop, else 0 */
  PetscInt       options_check_solves; /* the full unused-option check is due once this many fluid solves are done (-1: done) */
  PetscLogStage  stage_settle, stage_run, stage_io;
};

PetscErrorCode GritSimCreate(MPI_Comm, GritSim *);
PetscErrorCode GritSimSetFromOptions(GritSim);
PetscErrorCode GritSimSetUpModules(GritSim); /* grid, lists, solvers, checkpoint registry; grit's options checked */
PetscErrorCode GritSimSetUp(GritSim);        /* modules, output directories, then the initial state or the restart */
PetscErrorCode GritSimPrime(GritSim);        /* the forces at t0 */
PetscErrorCode GritSimStep(GritSim);         /* one guarded step */
PetscErrorCode GritSimRun(GritSim);
PetscErrorCode GritSimView(GritSim, PetscViewer);
PetscErrorCode GritSimDestroy(GritSim *);

PetscErrorCode GritRunSetFromOptions(GritRunOptions *, MPI_Comm);
PetscErrorCode GritOptionTables(const GritOptionTable *const **, PetscInt *);
size_t         GritHelpText(char *buf, size_t len);             /* plain C: before PetscInitialize */
PetscErrorCode GritRunCheckDeclared(MPI_Comm);                   /* options under grit's prefixes that no table declares */
/* unused options: the solvers' (all: every one, with -options_left); lazy_ok: not those PETSc reads at the end of a solve */
PetscErrorCode GritSimCheckOptions(GritSim, PetscBool all, PetscBool lazy_ok);
PetscErrorCode GritSimCheckScene(GritSim);                       /* -grit_check */

PetscErrorCode GritInitSetFromOptions(GritInit *, MPI_Comm);
PetscErrorCode GritInitCheck(GritSim, PetscBool dry); /* before compute: the lattice fits, settling can settle, cache dir, init file */
PetscErrorCode GritInitApply(GritSim);
PetscErrorCode GritInitStateModule(GritInit *, GritStateModule *); /* checkpoint: the initial state's parameters in the fingerprint */

PetscErrorCode GritStopSetFromOptions(GritStop *, MPI_Comm);
PetscErrorCode GritStopCheckStart(GritStop *, GritDem *);            /* a fresh run: no criterion met at the start */
PetscErrorCode GritStopCheck(GritStop *, GritDem *, PetscBool *stop); /* every -stop_every steps */
PetscErrorCode GritStopStateModule(GritStop *, GritStateModule *);

PetscErrorCode GritMonitorStep(GritSim, PetscBool force);
/* settling and packing: what (the method and phase), r (the settled measure over its threshold:
   settled at r < 1), the steps at least still to go (a minimum time) and at most (the budget), detail */
PetscErrorCode GritMonitorSettle(GritSim, const char *what, PetscReal r, PetscReal steps_min, PetscReal steps_max, const char *detail);
PetscErrorCode GritMonitorReset(GritSim);

PetscErrorCode GritGuardSetFromOptions(GritGuard *, MPI_Comm);
PetscErrorCode GritGuardCheck(GritSim, GritGuardCause *);                        /* collective checks of grains and fields */
PetscErrorCode GritGuardReport(GritSim, GritGuardCause, const char *detail);     /* message, diag_<step>.h5, error */
PetscErrorCode GritInjectFault(GritSim, PetscBool after_step);
