/* Checkpoints and restart (-checkpoint_).
 *
 * A checkpoint is the complete state of a run in one HDF5 file, <dir>/ckpt_<step>.h5: a header
 * (format, grit version, time, step, ranks), the scene fingerprint and, for every registered
 * module in order, the state it saves itself (GritStateModule: the grain engine, the fluid, the
 * output counters, ...); the options string for the record. It is written under a temporary
 * name, synced and renamed when complete; the newest -checkpoint_keep are kept. A restart
 * checks the header and the fingerprint, naming every difference, then has every module load
 * its state exactly as saved: a restarted run equals the uninterrupted one bit for bit on the
 * same number of ranks.
 *
 * Signals: SIGTERM/SIGINT set a flag (async-signal-safe); the time loop polls it collectively
 * every -checkpoint_check_every steps (GritCheckpointPoll), writes a checkpoint and stops with
 * exit status 128 + signal. A second signal ends the process at once. */
#include "io.h"
#include <petscviewerhdf5.h>
#include <dirent.h>
#include <string.h>
#include <errno.h>
#include <signal.h>
#include <stddef.h>
#include <stdio.h>
#include <unistd.h>

#define GRIT_CHECKPOINT_FORMAT 2

static PetscLogEvent         CK_Write, CK_Read;
static volatile sig_atomic_t GritSignal = 0;

static volatile sig_atomic_t GritSignalArmed = 0; /* the time loop polls the flag; before it, nothing to save */

static void OnSignal(int sig)
{
  if (!GritSignalArmed) { /* setting up or settling: no state worth a checkpoint yet, so no reason to wait */
    static const char msg[] = "grit: caught a signal before the run started (set-up or settling): stopping at once; there is nothing to checkpoint yet\n";
    if (write(2, msg, sizeof msg - 1) < 0) { /* nothing more to do */
    }
    _exit(128 + sig);
  }
  if (GritSignal) _exit(128 + sig); /* a second signal: stop now */
  GritSignal = sig;
}

void GritCheckpointArmSignals(void) { GritSignalArmed = 1; }

const char *GritSignalName(int sig) { return sig == SIGTERM ? "SIGTERM" : sig == SIGINT ? "SIGINT" : "a signal"; }

#define C(m) offsetof(GritCheckpoint, m)
static const GritOption CheckpointOpts[] = {
  {"-every", GRIT_OPT_INT, C(every), 0, 0, NULL, 0, INFINITY, 0, "steps", "Steps between checkpoints; 0: off", NULL, NULL},
  {"-minutes", GRIT_OPT_REAL, C(minutes), 0, 0, NULL, 0, INFINITY, 0, "min", "Wall-clock time between checkpoints; 0: off", NULL, NULL},
  {"-keep", GRIT_OPT_INT, C(keep), 0, 2, NULL, 1, INFINITY, 0, "-", "Number of newest checkpoints kept", NULL, NULL},
  {"-dir", GRIT_OPT_STRING, C(dir), PETSC_MAX_PATH_LEN, 0, "", 0, 0, 0, "-", "Checkpoint directory; empty: <-out_dir>/checkpoints", NULL, "a writable directory with room for keep + 1 checkpoints (checked before compute)"},
  {"-check_every", GRIT_OPT_INT, C(check_every), 0, 10, NULL, 1, INFINITY, 0, "steps", "Steps between the collective checks of signals and the wall clock", NULL, NULL},
  {"-on_signal", GRIT_OPT_BOOL, C(on_signal), 0, 1, NULL, 0, 0, 0, "-", "On SIGTERM/SIGINT write a checkpoint and stop (exit status 128 + signal)", NULL, NULL},
  {"-at_end", GRIT_OPT_BOOL, C(at_end), 0, 0, NULL, 0, 0, 0, "-", "Also write a checkpoint when the run ends", NULL, NULL},
  {"-test_sleep", GRIT_OPT_REAL, C(test_sleep), 0, 0, NULL, 0, 600, GRIT_OPT_HIDDEN, "s", "test: sleep inside the write of checkpoint number -checkpoint_test_sleep_at", NULL, NULL},
  {"-test_sleep_at", GRIT_OPT_INT, C(test_sleep_at), 0, 1, NULL, -INFINITY, INFINITY, GRIT_OPT_HIDDEN, "-", "test: which checkpoint write sleeps (or is corrupted)", NULL, NULL},
  {"-test_corrupt", GRIT_OPT_STRING, C(test_corrupt), 32, 0, "", 0, 0, GRIT_OPT_HIDDEN, "-", "test: plant a fault (dup_id, nan_time) in checkpoint number -checkpoint_test_sleep_at before its checksums are taken", NULL, NULL},
};
#undef C
const GritOptionTable GritCheckpointOptions = {"checkpoint_", "Checkpoints", CheckpointOpts, GRIT_NOPTS(CheckpointOpts), "Restart with -grit_restart FILE|DIR (section Run)."};

PetscErrorCode GritCheckpointSetFromOptions(GritCheckpoint *ck, MPI_Comm comm, const char *out_dir)
{
  PetscFunctionBeginUser;
  if (!CK_Write) {
    PetscCall(PetscLogEventRegister("GritCheckpoint", DM_CLASSID, &CK_Write));
    PetscCall(PetscLogEventRegister("GritRestart", DM_CLASSID, &CK_Read));
  }
  ck->comm = comm;
  PetscCall(GritOptionsRead(comm, &GritCheckpointOptions, ck));
  if (!ck->dir[0]) PetscCall(PetscSNPrintf(ck->dir, sizeof(ck->dir), "%s/checkpoints", out_dir));
  ck->nwritten   = 0;
  ck->nmod       = 0;
  ck->exact      = PETSC_TRUE;
  ck->inexact[0] = 0;
  ck->lock.fd    = -1;
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritCheckpointDestroy(GritCheckpoint *ck)
{
  PetscFunctionBeginUser;
  PetscCall(GritDirUnlock(&ck->lock));
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritCheckpointSetInexact(GritCheckpoint *ck, const char *why)
{
  PetscFunctionBeginUser;
  ck->exact = PETSC_FALSE;
  PetscCall(PetscStrncpy(ck->inexact, why, sizeof ck->inexact));
  PetscCheck(!(ck->every > 0 || ck->minutes > 0 || ck->at_end), ck->comm, PETSC_ERR_ARG_INCOMP, "Checkpoints (%s) are refused: %s, so a restart could not continue this run exactly; choose a time stepper a checkpoint restores or turn checkpoints off (-checkpoint_every 0, -checkpoint_minutes 0, -checkpoint_at_end 0)",
             ck->every > 0 ? "-checkpoint_every" : ck->minutes > 0 ? "-checkpoint_minutes" : "-checkpoint_at_end", why);
  if (ck->on_signal) PetscCall(PetscPrintf(ck->comm, "grit: note: %s: a SIGTERM/SIGINT will stop the run without a checkpoint\n", why));
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritCheckpointRegister(GritCheckpoint *ck, const GritStateModule *m)
{
  PetscFunctionBeginUser;
  PetscCheck(ck->nmod < GRIT_STATE_MODULES_MAX, ck->comm, PETSC_ERR_PLIB, "Too many checkpointed modules");
  ck->mod[ck->nmod++] = *m;
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritCheckpointPrepare(GritCheckpoint *ck, PetscLogDouble bytes, PetscBool dry)
{
  PetscFunctionBeginUser;
  PetscCall(PetscTime(&ck->wall_last));
  if (ck->on_signal && !dry) {
    struct sigaction sa;
    memset(&sa, 0, sizeof(sa));
    sa.sa_handler = OnSignal;
    sigemptyset(&sa.sa_mask);
    sa.sa_flags = SA_RESTART;
    PetscCheck(!sigaction(SIGTERM, &sa, NULL) && !sigaction(SIGINT, &sa, NULL), PETSC_COMM_SELF, PETSC_ERR_SYS, "Cannot install the SIGTERM/SIGINT handlers: %s", strerror(errno));
  }
  /* periodic checkpoints: prove the directory now; a signal checkpoint alone creates it when needed */
  if (!(ck->every > 0 || ck->minutes > 0 || ck->at_end)) PetscFunctionReturn(PETSC_SUCCESS);
  {
    char what[128];
    PetscCall(PetscSNPrintf(what, sizeof what, "the %" PetscInt_FMT " + 1 checkpoints of %.3g MB that -checkpoint_keep needs", ck->keep, bytes / 1e6));
    if (dry) PetscCall(GritDirCheck(ck->comm, ck->dir, "-checkpoint_dir", bytes * (ck->keep + 1), what, NULL));
    else PetscCall(GritDirPrepare(ck->comm, ck->dir, "-checkpoint_dir", bytes * (ck->keep + 1), what, NULL));
  }
  PetscFunctionReturn(PETSC_SUCCESS);
}

static PetscErrorCode Fingerprint(GritCheckpoint *ck, GritFingerprint *fp)
{
  PetscFunctionBeginUser;
  fp->n = 0;
  for (PetscInt k = 0; k < ck->nmod; k++)
    if (ck->mod[k].fingerprint) PetscCall(ck->mod[k].fingerprint(ck->mod[k].ctx, fp));
  PetscFunctionReturn(PETSC_SUCCESS);
}

static PetscErrorCode WriteFile(GritCheckpoint *ck, PetscReal t, PetscInt step, const char *tmp)
{
  PetscViewer     v;
  GritFingerprint fp;
  const PetscInt  fmt = GRIT_CHECKPOINT_FORMAT, one = 1;
  PetscMPIInt     size;
  PetscInt        nranks;
  char           *opts;
  PetscFunctionBeginUser;
  PetscCallMPI(MPI_Comm_size(ck->comm, &size));
  nranks = size;
  PetscCall(Fingerprint(ck, &fp));
  PetscCall(PetscViewerHDF5Open(ck->comm, tmp, FILE_MODE_WRITE, &v));
  PetscCall(PetscViewerHDF5WriteAttribute(v, "/", "grit_version", PETSC_STRING, GRIT_VERSION_STRING));
  PetscCall(PetscViewerHDF5WriteAttribute(v, "/", "checkpoint_format", PETSC_INT, &fmt));
  PetscCall(PetscViewerHDF5WriteAttribute(v, "/", "time", PETSC_REAL, &t));
  PetscCall(PetscViewerHDF5WriteAttribute(v, "/", "step", PETSC_INT, &step));
  PetscCall(PetscViewerHDF5WriteAttribute(v, "/", "nranks", PETSC_INT, &nranks));
  PetscCall(GritRunStampWrite(&ck->stamp, v));
  for (PetscInt k = 0; k < fp.n; k++) PetscCall(PetscViewerHDF5WriteAttribute(v, "/", fp.it[k].key, PETSC_REAL, &fp.it[k].v));
  PetscCall(PetscOptionsGetAll(NULL, &opts));
  PetscCall(PetscViewerHDF5WriteAttribute(v, "/", "options", PETSC_STRING, opts));
  PetscCall(PetscFree(opts));
  for (PetscInt k = 0; k < ck->nmod; k++) {
    if (ck->mod[k].save) PetscCall(ck->mod[k].save(ck->mod[k].ctx, v));
    if (k == 0 && ck->test_sleep > 0 && ck->nwritten + 1 == ck->test_sleep_at) {
      PetscCall(PetscPrintf(ck->comm, "grit: test: sleeping %g s inside the write of %s\n", (double)ck->test_sleep, tmp));
      PetscCall(PetscSleep(ck->test_sleep));
    }
  }
  PetscCall(PetscViewerDestroy(&v));
  { /* rank 0: the checksums of every dataset and attribute, then checkpoint_complete (seal.c) */
    PetscMPIInt rank;
    char        why[PETSC_MAX_PATH_LEN + 256] = "";
    PetscCallMPI(MPI_Comm_rank(ck->comm, &rank));
    if (!rank) GritCheckpointSealFile(tmp, ck->nwritten + 1 == ck->test_sleep_at ? ck->test_corrupt : NULL, why, sizeof why);
    PetscCallMPI(MPI_Bcast(why, (PetscMPIInt)sizeof why, MPI_CHAR, 0, ck->comm));
    PetscCheck(!why[0], ck->comm, PETSC_ERR_FILE_WRITE, "%s", why);
  }
  (void)one;
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* step number of a file name ckpt_<step>.h5, -1 if the name is not one */
static long CheckpointStep(const char *name)
{
  long step;
  int  len = 0;
  if (sscanf(name, "ckpt_%ld.h5%n", &step, &len) == 1 && len > 0 && name[len] == 0 && !strncmp(name + len - 3, ".h5", 3)) return step;
  return -1;
}

/* rank 0: steps of the complete checkpoints in dir, ascending */
static PetscErrorCode ListCheckpoints(const char *dir, PetscInt *n, long **steps)
{
  DIR           *d = opendir(dir);
  struct dirent *e;
  PetscInt       cap = 16;
  PetscFunctionBeginUser;
  *n = 0;
  PetscCall(PetscMalloc1(cap, steps));
  if (!d) PetscFunctionReturn(PETSC_SUCCESS);
  while ((e = readdir(d))) {
    const long s = CheckpointStep(e->d_name);
    if (s < 0) continue;
    if (*n == cap) {
      long *b;
      PetscCall(PetscMalloc1(2 * cap, &b));
      PetscCall(PetscArraycpy(b, *steps, cap));
      PetscCall(PetscFree(*steps));
      *steps = b;
      cap *= 2;
    }
    (*steps)[(*n)++] = s;
  }
  closedir(d);
  for (PetscInt a = 1; a < *n; a++) /* insertion sort */
    for (PetscInt b = a; b > 0 && (*steps)[b - 1] > (*steps)[b]; b--) {
      const long t = (*steps)[b];
      (*steps)[b]     = (*steps)[b - 1];
      (*steps)[b - 1] = t;
    }
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritCheckpointWrite(GritCheckpoint *ck, PetscReal t, PetscInt step, const char *reason)
{
  char           path[PETSC_MAX_PATH_LEN], tmp[PETSC_MAX_PATH_LEN + 8];
  PetscErrorCode ierr;
  PetscLogDouble t0, t1;
  GritErrRecord  rec;
  PetscMPIInt    rank;
  int            ok = 1;
  PetscFunctionBeginUser;
  PetscCallMPI(MPI_Comm_rank(ck->comm, &rank));
  PetscCall(PetscLogEventBegin(CK_Write, 0, 0, 0, 0));
  PetscCall(PetscTime(&t0));
  PetscCall(PetscSNPrintf(path, sizeof(path), "%s/ckpt_%09" PetscInt_FMT ".h5", ck->dir, step));
  PetscCall(PetscSNPrintf(tmp, sizeof(tmp), "%s.tmp", path));
  PetscCall(GritErrRecordInit(&rec));
  PetscCall(PetscPushErrorHandler(GritRecordErrorHandler, &rec));
  ierr = rank ? 0 : GritMkdirP(ck->dir);
  PetscCallMPI(MPI_Bcast(&ierr, 1, MPI_INT, 0, ck->comm));
  if (!ierr) ierr = WriteFile(ck, t, step, tmp);
  PetscCall(PetscPopErrorHandler());
  if (ierr) {
    PetscLogDouble freeb = -1;
    if (!rank) {
      remove(tmp);
      PetscCall(GritFreeBytes(ck->dir, &freeb));
    }
    SETERRQ(ck->comm, PETSC_ERR_FILE_WRITE, "Could not write checkpoint %s (%s; %.3g MB free in %s); the previous checkpoints are intact: %s", path, reason, freeb / 1e6, ck->dir, rec.msg[0] ? rec.msg : "(no message)");
  }
  if (!rank) {
    char d[PETSC_MAX_PATH_LEN];
    GritSyncPath(tmp);
    if (rename(tmp, path)) ok = 0;
    PetscCall(PetscSNPrintf(d, sizeof(d), "%s/.", ck->dir));
    GritSyncPath(d);
  }
  PetscCallMPI(MPI_Bcast(&ok, 1, MPI_INT, 0, ck->comm));
  PetscCheck(ok, ck->comm, PETSC_ERR_FILE_WRITE, "Could not rename %s to %s", tmp, path);
  ck->nwritten++;
  if (!rank) { /* keep the newest ck->keep */
    PetscInt n;
    long    *steps;
    PetscCall(ListCheckpoints(ck->dir, &n, &steps));
    while (n > 0 && steps[n - 1] > (long)step) n--; /* later ones: of the run's own future before a restart from an earlier one; this run writes them again */
    for (PetscInt k = 0; k + ck->keep < n; k++) {
      char old[PETSC_MAX_PATH_LEN];
      PetscCall(PetscSNPrintf(old, sizeof(old), "%s/ckpt_%09ld.h5", ck->dir, steps[k]));
      remove(old);
    }
    PetscCall(PetscFree(steps));
  }
  PetscCallMPI(MPI_Barrier(ck->comm));
  PetscCall(PetscTime(&t1));
  PetscCall(PetscLogEventEnd(CK_Write, 0, 0, 0, 0));
  PetscCall(PetscTime(&ck->wall_last));
  PetscCall(PetscPrintf(ck->comm, "grit: checkpoint %s (%s) at step %" PetscInt_FMT ", t = %.9g s, in %.3f s\n", path, reason, step, (double)t, (double)(t1 - t0)));
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritCheckpointPoll(GritCheckpoint *ck, PetscInt step, GritCheckpointAction *act, int *sig, const char **reason)
{
  int flags[2] = {0, 0};
  PetscFunctionBeginUser;
  *act    = GRIT_CKPT_NONE;
  *sig    = 0;
  *reason = NULL;
  if ((ck->on_signal || ck->minutes > 0) && step % ck->check_every == 0) {
    PetscLogDouble now;
    PetscCall(PetscTime(&now));
    flags[0] = ck->on_signal ? (int)GritSignal : 0;
    flags[1] = ck->minutes > 0 && now - ck->wall_last >= 60 * ck->minutes;
    PetscCallMPI(MPI_Allreduce(MPI_IN_PLACE, flags, 2, MPI_INT, MPI_MAX, ck->comm));
  }
  if (flags[0]) {
    *act    = GRIT_CKPT_SIGNAL;
    *sig    = flags[0];
    *reason = GritSignalName(flags[0]);
  } else if (ck->every > 0 && step % ck->every == 0) {
    *act    = GRIT_CKPT_DUE;
    *reason = "every";
  } else if (flags[1]) {
    *act    = GRIT_CKPT_DUE;
    *reason = "wall clock";
  }
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* ---- restart ---- */

/* rank 0: the stamp of the run a checkpoint belongs to */
static PetscErrorCode ReadStamp(const char *path, GritRunStamp *st)
{
  H5E_auto2_t fn;
  void       *data;
  hid_t       f;
  PetscFunctionBeginUser;
  PetscCall(PetscMemzero(st, sizeof *st));
  H5Eget_auto2(H5E_DEFAULT, &fn, &data);
  H5Eset_auto2(H5E_DEFAULT, NULL, NULL);
  f = H5Fopen(path, H5F_ACC_RDONLY, H5P_DEFAULT);
  if (f >= 0) {
    const char *names[2] = {"run_id", "run_started"};
    char       *dst[2]   = {st->id, st->started};
    for (int k = 0; k < 2; k++) {
      hid_t a = H5Aexists(f, names[k]) > 0 ? H5Aopen(f, names[k], H5P_DEFAULT) : -1, t = a >= 0 ? H5Aget_type(a) : -1;
      if (t >= 0 && H5Tget_class(t) == H5T_STRING && !H5Tis_variable_str(t) && H5Tget_size(t) < sizeof st->id) H5Aread(a, t, dst[k]);
      if (t >= 0) H5Tclose(t);
      if (a >= 0) H5Aclose(a);
    }
    if (H5Aexists(f, "init_seed") > 0) {
      hid_t     a = H5Aopen(f, "init_seed", H5P_DEFAULT);
      long long v = 0;
      if (a >= 0 && H5Aread(a, H5T_NATIVE_LLONG, &v) >= 0) st->seed = (PetscInt)v;
      if (a >= 0) H5Aclose(a);
    }
    H5Fclose(f);
  }
  H5Eset_auto2(H5E_DEFAULT, fn, data);
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritCheckpointFind(GritCheckpoint *ck, const char *what, char *path, size_t len, GritRunStamp *st)
{
  PetscBool   isdir;
  PetscMPIInt rank;
  char        msg[4 * PETSC_MAX_PATH_LEN] = "";
  PetscFunctionBeginUser;
  PetscCallMPI(MPI_Comm_rank(ck->comm, &rank));
  PetscCall(PetscTestDirectory(what, 'r', &isdir));
  path[0] = 0;
  if (!rank) {
    char why[PETSC_MAX_PATH_LEN + 512];
    if (!isdir) {
      if (access(what, R_OK)) snprintf(msg, sizeof msg, "Cannot read checkpoint %s (-grit_restart): %s", what, strerror(errno));
      else if (!GritCheckpointVerifyFile(what, why, sizeof why)) snprintf(msg, sizeof msg, "Checkpoint %s (-grit_restart) is damaged or not usable: %s; it is not used (a directory of checkpoints, -grit_restart DIR, restarts from the newest intact one)", what, why);
      else PetscCall(PetscStrncpy(path, what, len));
    } else {
      PetscInt n, skipped = 0;
      long    *steps;
      PetscCall(ListCheckpoints(what, &n, &steps));
      for (PetscInt k = n - 1; k >= 0 && !path[0]; k--) {
        char p[PETSC_MAX_PATH_LEN + 32];
        PetscCall(PetscSNPrintf(p, sizeof p, "%s/ckpt_%09ld.h5", what, steps[k]));
        if (GritCheckpointVerifyFile(p, why, sizeof why)) PetscCall(PetscStrncpy(path, p, len));
        else {
          PetscCall(PetscPrintf(PETSC_COMM_SELF, "grit: checkpoint %s is damaged (%s): not used\n", p, why));
          skipped++;
        }
      }
      if (!n) snprintf(msg, sizeof msg, "-grit_restart %s: the directory holds no complete checkpoint (ckpt_<step>.h5)", what);
      else if (!path[0]) snprintf(msg, sizeof msg, "-grit_restart %s: none of its %" PetscInt_FMT " checkpoints is intact (each is named above with what is wrong)", what, n);
      else if (skipped) PetscCall(PetscPrintf(PETSC_COMM_SELF, "grit: restarting from %s, the newest intact checkpoint in %s (%" PetscInt_FMT " newer one(s) damaged)\n", path, what, skipped));
      PetscCall(PetscFree(steps));
    }
    if (path[0]) PetscCall(ReadStamp(path, st));
  }
  PetscCallMPI(MPI_Bcast(msg, (PetscMPIInt)sizeof msg, MPI_CHAR, 0, ck->comm));
  PetscCheck(!msg[0], ck->comm, PETSC_ERR_FILE_UNEXPECTED, "%s", msg);
  PetscCallMPI(MPI_Bcast(path, (PetscMPIInt)len, MPI_CHAR, 0, ck->comm));
  PetscCallMPI(MPI_Bcast(st, (PetscMPIInt)sizeof *st, MPI_BYTE, 0, ck->comm));
  PetscCheck(st->id[0], ck->comm, PETSC_ERR_FILE_UNEXPECTED, "Checkpoint %s has no run_id: it was written by an older grit", path);
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* Refuse a checkpoint of another format, grit version or scene, naming every difference. */
static PetscErrorCode CheckCompatible(GritCheckpoint *ck, PetscViewer v, const char *path)
{
  GritFingerprint fp;
  PetscInt        fmt = -1, complete = 0;
  PetscBool       has;
  char           *ver = NULL, msg[4096] = "";
  size_t          len = 0;
  PetscFunctionBeginUser;
  PetscCall(Fingerprint(ck, &fp));
  PetscCall(PetscViewerHDF5HasAttribute(v, "/", "checkpoint_format", &has));
  PetscCheck(has, ck->comm, PETSC_ERR_FILE_UNEXPECTED, "%s is not a grit checkpoint (no checkpoint_format attribute; snapshots restart with -init_type file)", path);
  PetscCall(PetscViewerHDF5ReadAttribute(v, "/", "checkpoint_format", PETSC_INT, NULL, &fmt));
  PetscCall(PetscViewerHDF5HasAttribute(v, "/", "checkpoint_complete", &has));
  if (has) PetscCall(PetscViewerHDF5ReadAttribute(v, "/", "checkpoint_complete", PETSC_INT, NULL, &complete));
  PetscCheck(complete == 1, ck->comm, PETSC_ERR_FILE_UNEXPECTED, "Checkpoint %s is incomplete (written by a run that stopped during the write)", path);
  PetscCheck(fmt == GRIT_CHECKPOINT_FORMAT, ck->comm, PETSC_ERR_FILE_UNEXPECTED, "Checkpoint %s has format %" PetscInt_FMT ", this grit reads format %d", path, fmt, GRIT_CHECKPOINT_FORMAT);
  PetscCall(PetscViewerHDF5ReadAttribute(v, "/", "grit_version", PETSC_STRING, NULL, &ver));
  PetscCall(PetscStrcmp(ver, GRIT_VERSION_STRING, &has));
  if (!has) {
    PetscCall(PetscSNPrintf(msg, sizeof(msg), "\n  grit version: %s in the checkpoint, %s now", ver, GRIT_VERSION_STRING));
    PetscCall(PetscStrlen(msg, &len));
  }
  PetscCall(PetscFree(ver));
  for (PetscInt k = 0; k < fp.n; k++) {
    PetscReal val = PETSC_MAX_REAL;
    PetscCall(PetscViewerHDF5HasAttribute(v, "/", fp.it[k].key, &has));
    if (has) PetscCall(PetscViewerHDF5ReadAttribute(v, "/", fp.it[k].key, PETSC_REAL, NULL, &val));
    if (val != fp.it[k].v) {
      if (has) PetscCall(PetscSNPrintf(msg + len, sizeof(msg) - len, "\n  %s: %.17g in the checkpoint, %.17g now", fp.it[k].label, (double)val, (double)fp.it[k].v));
      else PetscCall(PetscSNPrintf(msg + len, sizeof(msg) - len, "\n  %s: absent from the checkpoint, %.17g now", fp.it[k].label, (double)fp.it[k].v));
      PetscCall(PetscStrlen(msg, &len));
    }
  }
  PetscCheck(!len, ck->comm, PETSC_ERR_ARG_INCOMP, "Checkpoint %s does not belong to this scene or grit version; it differs in:%s\n(a restart may change only the run length, output, monitor, checkpoint and solver options)", path, msg);
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritCheckpointCheckCompatible(GritCheckpoint *ck, const char *path)
{
  PetscViewer v;
  PetscFunctionBeginUser;
  PetscCall(PetscViewerHDF5Open(ck->comm, path, FILE_MODE_READ, &v));
  PetscCall(CheckCompatible(ck, v, path));
  PetscCall(PetscViewerDestroy(&v));
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritCheckpointRestart(GritCheckpoint *ck, const char *path)
{
  PetscViewer v;
  PetscInt    nranks = 0, step = 0;
  PetscReal   t      = 0;
  PetscMPIInt size;
  PetscFunctionBeginUser;
  PetscCall(PetscLogEventBegin(CK_Read, 0, 0, 0, 0));
  PetscCallMPI(MPI_Comm_size(ck->comm, &size));
  PetscCall(PetscViewerHDF5Open(ck->comm, path, FILE_MODE_READ, &v));
  PetscCall(CheckCompatible(ck, v, path));
  PetscCall(PetscViewerHDF5ReadAttribute(v, "/", "nranks", PETSC_INT, NULL, &nranks));
  PetscCall(PetscViewerHDF5ReadAttribute(v, "/", "time", PETSC_REAL, NULL, &t));
  PetscCall(PetscViewerHDF5ReadAttribute(v, "/", "step", PETSC_INT, NULL, &step));
  for (PetscInt k = 0; k < ck->nmod; k++)
    if (ck->mod[k].load) PetscCall(ck->mod[k].load(ck->mod[k].ctx, v));
  PetscCall(PetscViewerDestroy(&v));
  PetscCall(PetscLogEventEnd(CK_Read, 0, 0, 0, 0));
  PetscCall(PetscPrintf(ck->comm, "grit: restarted from %s at step %" PetscInt_FMT ", t = %.9g s (written on %" PetscInt_FMT " ranks, now %d; run %s)\n", path, step, (double)t, nranks, (int)size, ck->stamp.id));
  PetscFunctionReturn(PETSC_SUCCESS);
}
