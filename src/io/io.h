/* io: what grit writes and reads.
 *
 *   snapshot.c    -out_          HDF5 snapshots (grains by id, the fluid's fields from its field
 *                                table), the XDMF index, reading grains back, the output schedule
 *   checkpoint.c  -checkpoint_   checkpoint files: a header, the scene fingerprint and the state
 *                                of every registered module (each saves and loads its own), the
 *                                newest kept, restart; SIGTERM/SIGINT
 *
 * Every file is written under a temporary name and renamed when complete. */
#pragma once
#include "../fluid/fluid.h"

/* ------------------------------------------------------------------ */
/* The identity of a run (owner.c): made once when it starts, kept by every restart of it, in
 * every snapshot and checkpoint and in the owner record of its output directory */
typedef struct {
  char     id[40];      /* 32 hex digits of randomness */
  char     started[40]; /* when the run first started */
  PetscInt seed;        /* -init_seed */
} GritRunStamp;

PetscErrorCode GritRunStampCreate(MPI_Comm, PetscInt seed, GritRunStamp *);
PetscErrorCode GritRunStampWrite(const GritRunStamp *, PetscViewer); /* attributes of "/" */
PetscErrorCode GritRunIdOfFile(const char *path, char *id, size_t len, PetscBool *readable); /* rank 0: "" if none */

/* ------------------------------------------------------------------ */
/* Snapshots                                                            */
typedef struct {
  char       dir[PETSC_MAX_PATH_LEN];
  PetscReal  interval; /* s of simulated time, 0: off */
  PetscInt   every;    /* steps, 0: off */
  PetscInt   count;    /* snapshots written */
  PetscReal  next_t;
  PetscReal *times;
  PetscInt   timescap;
  PetscBool  enabled;
  PetscBool  force; /* the next GritOutputMaybeWrite writes, due or not */
  PetscInt   test_fail_at; /* hidden test option: the write of snapshot number K fails */
  PetscBool  overwrite;    /* -out_overwrite: replace another run's output */
  GritRunStamp      stamp; /* the run the snapshots belong to */
  GritDirLockHandle lock;
} GritOutput;

extern const GritOptionTable GritOutputOptions;

PetscErrorCode GritOutputSetFromOptions(GritOutput *, MPI_Comm);
/* the interval at least a step; the directory writable with room for a snapshot (dry: created by nobody) */
PetscErrorCode GritOutputPrepare(GritOutput *, GritDem *, GritFluid, PetscReal t_final, PetscInt max_steps, PetscBool dry);
PetscErrorCode GritOutputMaybeWrite(GritOutput *, GritDem *, GritFluid);                                    /* a snapshot when due, and the XDMF index */
PetscErrorCode GritOutputWriteNow(GritOutput *, GritDem *, GritFluid);                                      /* a snapshot now, unless this step's is written */
PetscErrorCode GritOutputStateModule(GritOutput *, GritStateModule *);                                       /* checkpoint: counters and times */
PetscErrorCode GritOutputDestroy(GritOutput *);
/* one snapshot at path (through path.tmp); fl may be NULL (no fields); the run's stamp and a
   cache_key, if given, are stored */
PetscErrorCode GritSnapshotWrite(GritDem *, GritFluid, const char *path, const GritRunStamp *, const char *cache_key);
/* the output directory is this run's: refused if it holds another run's output (unless
   -out_overwrite, which removes it, or a restart of that run); the owner record written (dry:
   checked only) */
PetscErrorCode GritOutputClaim(GritOutput *, MPI_Comm, PetscBool restart, PetscBool dry);
/* the grains of a grit snapshot, each kept by the rank whose region holds it; with key, *match
   tells whether the file's cache_key equals key (nothing is added when it does not) */
PetscErrorCode GritSnapshotReadGrains(GritDem *, const char *path, PetscReal *t, PetscBool *match, const char *key);
/* before any compute: path (named by option) a readable grit snapshot of N grains, not a checkpoint */
PetscErrorCode GritSnapshotCheckFile(MPI_Comm, const char *path, const char *option, PetscInt N);

/* ------------------------------------------------------------------ */
/* Checkpoints                                                          */
#define GRIT_STATE_MODULES_MAX 8
typedef struct {
  PetscInt        every;       /* steps between checkpoints, 0: off */
  PetscReal       minutes;     /* wall-clock minutes between checkpoints, 0: off */
  PetscInt        keep;        /* newest checkpoints kept */
  PetscInt        check_every; /* steps between collective checks of signals and the wall clock */
  PetscBool       on_signal;   /* SIGTERM/SIGINT: write a checkpoint and stop */
  PetscBool       at_end;      /* also write one when the run ends */
  char            dir[PETSC_MAX_PATH_LEN];
  PetscLogDouble  wall_last;
  PetscInt        nwritten;
  PetscReal       test_sleep;  /* hidden test option: sleep (s) inside the write of checkpoint number test_sleep_at */
  PetscInt        test_sleep_at;
  MPI_Comm        comm;
  GritStateModule mod[GRIT_STATE_MODULES_MAX];
  PetscInt        nmod;
  PetscBool       exact;          /* a restart would continue this run exactly (else no checkpoint is written) */
  char            inexact[256];   /* why not */
  char            test_corrupt[32]; /* hidden test option: plant a fault (dup_id, nan_time) in checkpoint number test_sleep_at, checksums intact */
  GritRunStamp      stamp;        /* the run the checkpoints belong to */
  GritDirLockHandle lock;
} GritCheckpoint;

/* what the time loop is to do after a step */
typedef enum { GRIT_CKPT_NONE, GRIT_CKPT_DUE, GRIT_CKPT_SIGNAL } GritCheckpointAction;

extern const GritOptionTable GritCheckpointOptions;

PetscErrorCode GritCheckpointSetFromOptions(GritCheckpoint *, MPI_Comm, const char *out_dir);
PetscErrorCode GritCheckpointRegister(GritCheckpoint *, const GritStateModule *);
/* the registered state cannot be restored exactly (why): periodic checkpoints are refused, a
   signal stops the run without one */
PetscErrorCode GritCheckpointSetInexact(GritCheckpoint *, const char *why);
/* the directory writable with room for keep + 1 of that size; signal handlers (dry: neither made) */
PetscErrorCode GritCheckpointPrepare(GritCheckpoint *, PetscLogDouble bytes, PetscBool dry);
PetscErrorCode GritCheckpointPoll(GritCheckpoint *, PetscInt step, GritCheckpointAction *, int *signal, const char **reason);
PetscErrorCode GritCheckpointWrite(GritCheckpoint *, PetscReal t, PetscInt step, const char *reason);
/* the checkpoint to restart from: FILE, or the newest intact one in DIR; each candidate verified
   (checksums of every dataset and attribute, ids 0..N-1, finite values): a damaged one is named
   and, in a DIR, passed over for the next older (said so); the stamp of the run it belongs to */
PetscErrorCode GritCheckpointFind(GritCheckpoint *, const char *file_or_dir, char *path, size_t len, GritRunStamp *);
PetscErrorCode GritCheckpointCheckCompatible(GritCheckpoint *, const char *path); /* format, version, scene fingerprint */
PetscErrorCode GritCheckpointRestart(GritCheckpoint *, const char *path); /* every registered module loaded from that checkpoint */
/* the checkpoint directory is this run's: refused if it holds another run's checkpoints (unless
   overwrite, which removes them) */
PetscErrorCode GritCheckpointClaim(GritCheckpoint *, const GritRunStamp *, PetscBool overwrite, PetscBool dry);
const char    *GritSignalName(int);
PetscErrorCode GritCheckpointDestroy(GritCheckpoint *); /* the lock released */
/* from now on (the time loop) a SIGTERM/SIGINT is polled for and answered with a checkpoint;
   before, during set-up and settling, it stops the process at once (exit 128 + signal) */
void GritCheckpointArmSignals(void);
/* seal.c (rank 0, HDF5 directly): a written checkpoint's checksums and its completion mark (fault:
   a hidden test fault planted first, or NULL); a checkpoint verified - 0 and why when not usable */
int GritCheckpointSealFile(const char *path, const char *fault, char *why, size_t len);
int GritCheckpointVerifyFile(const char *path, char *why, size_t len);
