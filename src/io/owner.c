/* Who owns an output directory.
 *
 * A run has an identity, made once when it starts (GritRunStampCreate: 128 random bits, the
 * seed, the start time) and kept by every restart of it (read from the checkpoint); it is written
 * into every snapshot and checkpoint, and into the owner record <-out_dir>/.grit-run. A run
 * refuses an output directory that holds another run's output (snapshots, snapshots.xmf,
 * diagnostic snapshots, an owner record of another run) and a checkpoint directory that holds
 * another run's checkpoints, unless -out_overwrite (which removes that run's files first) or it
 * is a restart of that same run. A lock (GritDirLock) refuses a second live run in the same
 * directory. */
#include "io.h"
#include <petscviewerhdf5.h>
#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <time.h>
#include <unistd.h>

#define RECORD ".grit-run"

PetscErrorCode GritRunStampCreate(MPI_Comm comm, PetscInt seed, GritRunStamp *st)
{
  PetscMPIInt rank;
  PetscFunctionBeginUser;
  PetscCallMPI(MPI_Comm_rank(comm, &rank));
  PetscCall(PetscMemzero(st, sizeof *st));
  if (!rank) {
    unsigned char b[16];
    int           fd = open("/dev/urandom", O_RDONLY), got = 0;
    time_t        now = time(NULL);
    struct tm     tmv;
    if (fd >= 0) {
      got = read(fd, b, sizeof b) == (ssize_t)sizeof b;
      close(fd);
    }
    if (!got) { /* time, pid and a counter, mixed */
      unsigned long long h = (unsigned long long)now * 6364136223846793005ULL ^ (unsigned long long)getpid() * 1442695040888963407ULL;
      for (int k = 0; k < 16; k++) {
        h ^= h >> 29;
        h *= 0xBF58476D1CE4E5B9ULL;
        b[k] = (unsigned char)(h >> 32);
      }
    }
    for (int k = 0; k < 16; k++) snprintf(st->id + 2 * k, 3, "%02x", b[k]);
    strftime(st->started, sizeof st->started, "%Y-%m-%d %H:%M:%S %Z", localtime_r(&now, &tmv));
  }
  PetscCallMPI(MPI_Bcast(st, (PetscMPIInt)sizeof *st, MPI_BYTE, 0, comm));
  st->seed = seed;
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritRunStampWrite(const GritRunStamp *st, PetscViewer v)
{
  PetscFunctionBeginUser;
  PetscCall(PetscViewerHDF5WriteAttribute(v, "/", "run_id", PETSC_STRING, st->id));
  PetscCall(PetscViewerHDF5WriteAttribute(v, "/", "run_started", PETSC_STRING, st->started));
  PetscCall(PetscViewerHDF5WriteAttribute(v, "/", "init_seed", PETSC_INT, &st->seed));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* a fixed-length string attribute of the file's root, "" if absent or unreadable (rank 0, raw HDF5) */
static void ReadRootString(hid_t f, const char *name, char *out, size_t len)
{
  hid_t a, t;
  out[0] = 0;
  if (H5Aexists(f, name) <= 0) return;
  a = H5Aopen(f, name, H5P_DEFAULT);
  if (a < 0) return;
  t = H5Aget_type(a);
  if (t >= 0 && H5Tget_class(t) == H5T_STRING && !H5Tis_variable_str(t)) {
    const size_t n = H5Tget_size(t);
    char        *buf;
    if (n < 4096 && (buf = (char *)calloc(n + 1, 1))) {
      if (H5Aread(a, t, buf) >= 0) snprintf(out, len, "%s", buf);
      free(buf);
    }
  }
  if (t >= 0) H5Tclose(t);
  H5Aclose(a);
}

/* rank 0: the run id stored in an HDF5 file ("" if none); *readable: HDF5 could open it */
PetscErrorCode GritRunIdOfFile(const char *path, char *id, size_t len, PetscBool *readable)
{
  H5E_auto2_t fn;
  void       *data;
  hid_t       f;
  PetscFunctionBeginUser;
  id[0] = 0;
  H5Eget_auto2(H5E_DEFAULT, &fn, &data);
  H5Eset_auto2(H5E_DEFAULT, NULL, NULL);
  f         = H5Fopen(path, H5F_ACC_RDONLY, H5P_DEFAULT);
  *readable = (PetscBool)(f >= 0);
  if (f >= 0) {
    ReadRootString(f, "run_id", id, len);
    H5Fclose(f);
  }
  H5Eset_auto2(H5E_DEFAULT, fn, data);
  PetscFunctionReturn(PETSC_SUCCESS);
}

static PetscBool Matches(const char *name, const char *pre, const char *post)
{
  const size_t n = strlen(name), a = strlen(pre), b = strlen(post);
  return (PetscBool)(n > a + b && !strncmp(name, pre, a) && !strcmp(name + n - b, post));
}

/* grit's files in an output directory: snapshots, the index, diagnostic snapshots */
static PetscBool OutputFile(const char *name) { return (PetscBool)(Matches(name, "snap_", ".h5") || Matches(name, "snap_", ".h5.tmp") || Matches(name, "diag_", ".h5") || !strcmp(name, "snapshots.xmf") || !strcmp(name, "snapshots.xmf.tmp")); }

PetscErrorCode GritOutputClaim(GritOutput *out, MPI_Comm comm, PetscBool restart, PetscBool dry)
{
  PetscMPIInt rank;
  char        msg[3 * PETSC_MAX_PATH_LEN] = "";
  PetscFunctionBeginUser;
  PetscCallMPI(MPI_Comm_rank(comm, &rank));
  if (!rank) {
    char           rec[PETSC_MAX_PATH_LEN + 16], owner[72] = "", seed[72] = "?", started[72] = "?";
    PetscInt       nsnap = 0, ndiag = 0, nxmf = 0;
    DIR           *d = opendir(out->dir);
    struct dirent *e;
    FILE          *f;
    PetscCall(PetscSNPrintf(rec, sizeof rec, "%s/" RECORD, out->dir));
    while (d && (e = readdir(d))) {
      if (!OutputFile(e->d_name)) continue;
      if (!strncmp(e->d_name, "snap_", 5)) nsnap++;
      else if (!strncmp(e->d_name, "diag_", 5)) ndiag++;
      else nxmf++;
    }
    if (d) closedir(d);
    if ((f = fopen(rec, "r"))) {
      char key[32], val[64];
      while (fscanf(f, "%31s %63[^\n]\n", key, val) == 2) {
        if (!strcmp(key, "run_id")) snprintf(owner, sizeof owner, "%s", val);
        else if (!strcmp(key, "seed")) snprintf(seed, sizeof seed, "%s", val);
        else if (!strcmp(key, "started")) snprintf(started, sizeof started, "%s", val);
      }
      fclose(f);
      if (!owner[0]) snprintf(owner, sizeof owner, "unknown");
    }
    if (nsnap + ndiag + nxmf + (owner[0] ? 1 : 0) > 0 && !(restart && !strcmp(owner, out->stamp.id))) {
      if (!out->overwrite) {
        char what[256];
        snprintf(what, sizeof what, "%" PetscInt_FMT " snapshot(s)%s%s", nsnap, nxmf ? ", snapshots.xmf" : "", ndiag ? ", diagnostic snapshots" : "");
        if (restart)
          snprintf(msg, sizeof msg, "Output directory %s (-out_dir) holds the output of %s%s (%s), not of run %s that the checkpoint belongs to: continue in another -out_dir, or replace that output with -out_overwrite", out->dir, owner[0] ? "run " : "a run that left no owner record", owner[0] ? owner : "", what,
                   out->stamp.id);
        else
          snprintf(msg, sizeof msg, "Output directory %s (-out_dir) holds the output of another run (%s%s, seed %s, started %s: %s): choose another -out_dir, replace it with -out_overwrite, or continue that run with -grit_restart %s/checkpoints", out->dir, owner[0] ? "run " : "no owner record", owner[0] ? owner : "", seed, started,
                   what, out->dir);
      } else if (!dry) { /* -out_overwrite: that run's files go, so that none is left beside this run's */
        d = opendir(out->dir);
        while (d && (e = readdir(d))) {
          char p[2 * PETSC_MAX_PATH_LEN];
          if (!OutputFile(e->d_name)) continue;
          snprintf(p, sizeof p, "%s/%s", out->dir, e->d_name);
          if (remove(p)) snprintf(msg, sizeof msg, "-out_overwrite: cannot remove %s: %s", p, strerror(errno));
        }
        if (d) closedir(d);
        if (!msg[0]) PetscCall(PetscPrintf(PETSC_COMM_SELF, "grit: -out_overwrite: removed the output of %s%s from %s\n", owner[0] ? "run " : "an earlier run", owner, out->dir));
      }
    }
    if (!msg[0] && !dry && !(restart && !strcmp(owner, out->stamp.id))) { /* the owner record of this run */
      char tmp[PETSC_MAX_PATH_LEN + 32];
      PetscCall(PetscSNPrintf(tmp, sizeof tmp, "%s.tmp", rec));
      f = fopen(tmp, "w");
      if (!f || fprintf(f, "run_id %s\nseed %" PetscInt_FMT "\nstarted %s\nversion %s\n", out->stamp.id, out->stamp.seed, out->stamp.started, GRIT_VERSION_STRING) < 0 || fclose(f) || rename(tmp, rec)) snprintf(msg, sizeof msg, "Cannot write the owner record %s (-out_dir): %s", rec, strerror(errno));
    }
  }
  PetscCallMPI(MPI_Bcast(msg, (PetscMPIInt)sizeof msg, MPI_CHAR, 0, comm));
  PetscCheck(!msg[0], comm, PETSC_ERR_FILE_UNEXPECTED, "%s", msg);
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritCheckpointClaim(GritCheckpoint *ck, const GritRunStamp *st, PetscBool overwrite, PetscBool dry)
{
  PetscMPIInt rank;
  char        msg[3 * PETSC_MAX_PATH_LEN] = "";
  PetscFunctionBeginUser;
  PetscCallMPI(MPI_Comm_rank(ck->comm, &rank));
  if (!rank) {
    DIR           *d = opendir(ck->dir);
    struct dirent *e;
    PetscInt       nforeign = 0;
    char           first[PETSC_MAX_PATH_LEN + 64] = "", fid[40] = "";
    while (d && (e = readdir(d))) {
      char      p[2 * PETSC_MAX_PATH_LEN], id[40];
      PetscBool readable;
      if (!Matches(e->d_name, "ckpt_", ".h5")) continue; /* not ckpt_<step>.h5.tmp: a write that never finished, no one's */
      snprintf(p, sizeof p, "%s/%s", ck->dir, e->d_name);
      PetscCall(GritRunIdOfFile(p, id, sizeof id, &readable));
      if (!readable || !strcmp(id, st->id)) continue; /* unreadable: damaged, no one's; a restart passes it over and this run replaces it */
      if (!nforeign++) {
        snprintf(first, sizeof first, "%s", e->d_name);
        snprintf(fid, sizeof fid, "%s", id[0] ? id : "unknown");
      }
      if (overwrite && !dry && remove(p)) snprintf(msg, sizeof msg, "-out_overwrite: cannot remove %s: %s", p, strerror(errno));
    }
    if (d) closedir(d);
    if (nforeign && !overwrite)
      snprintf(msg, sizeof msg, "Checkpoint directory %s (-checkpoint_dir) holds %" PetscInt_FMT " checkpoint(s) of another run (%s: run %s), not of this run (%s): choose another -checkpoint_dir or -out_dir, replace them with -out_overwrite, or continue that run with -grit_restart %s", ck->dir, nforeign, first, fid, st->id, ck->dir);
    else if (nforeign && !dry && !msg[0]) PetscCall(PetscPrintf(PETSC_COMM_SELF, "grit: -out_overwrite: removed %" PetscInt_FMT " checkpoint(s) of another run from %s\n", nforeign, ck->dir));
  }
  PetscCallMPI(MPI_Bcast(msg, (PetscMPIInt)sizeof msg, MPI_CHAR, 0, ck->comm));
  PetscCheck(!msg[0], ck->comm, PETSC_ERR_FILE_UNEXPECTED, "%s", msg);
  ck->stamp = *st;
  PetscFunctionReturn(PETSC_SUCCESS);
}
