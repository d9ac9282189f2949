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
  PetscInt   test_fail_at; /* hidden test option: the write of snapshot number K fails */
} GritOutput;

extern const GritOptionTable GritOutputOptions;

PetscErrorCode GritOutputSetFromOptions(GritOutput *, MPI_Comm);
PetscErrorCode GritOutputPrepare(GritOutput *, GritDem *, GritFluid, PetscReal t_final, PetscInt max_steps); /* the directory writable, room for a snapshot */
PetscErrorCode GritOutputMaybeWrite(GritOutput *, GritDem *, GritFluid);                                    /* a snapshot when due, and the XDMF index */
PetscErrorCode GritOutputStateModule(GritOutput *, GritStateModule *);                                       /* checkpoint: counters and times */
PetscErrorCode GritOutputDestroy(GritOutput *);
/* one snapshot at path (through path.tmp); fl may be NULL (no fields); cache_key, if given, is stored */
PetscErrorCode GritSnapshotWrite(GritDem *, GritFluid, const char *path, const char *cache_key);
/* the grains of a grit snapshot, each kept by the rank whose region holds it; with key, *match
   tells whether the file's cache_key equals key (nothing is added when it does not) */
PetscErrorCode GritSnapshotReadGrains(GritDem *, const char *path, PetscReal *t, PetscBool *match, const char *key);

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
} GritCheckpoint;

/* what the time loop is to do after a step */
typedef enum { GRIT_CKPT_NONE, GRIT_CKPT_DUE, GRIT_CKPT_SIGNAL } GritCheckpointAction;

extern const GritOptionTable GritCheckpointOptions;

PetscErrorCode GritCheckpointSetFromOptions(GritCheckpoint *, MPI_Comm, const char *out_dir);
PetscErrorCode GritCheckpointRegister(GritCheckpoint *, const GritStateModule *);
PetscErrorCode GritCheckpointPrepare(GritCheckpoint *, PetscLogDouble bytes); /* the directory writable with room for keep + 1 of that size; signal handlers */
PetscErrorCode GritCheckpointPoll(GritCheckpoint *, PetscInt step, GritCheckpointAction *, int *signal, const char **reason);
PetscErrorCode GritCheckpointWrite(GritCheckpoint *, PetscReal t, PetscInt step, const char *reason);
PetscErrorCode GritCheckpointRestart(GritCheckpoint *, const char *file_or_dir); /* every registered module loaded from the checkpoint */
const char    *GritSignalName(int);
