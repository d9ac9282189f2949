/* File-system helpers: mkdir -p, free space, the writability probe of an output directory,
 * fsync. Used by the snapshot writer, the checkpoints and the packing cache alike. */
#include "util.h"
#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/statvfs.h>
#include <unistd.h>
#include <time.h>

PetscErrorCode GritMkdirP(const char *dir)
{
  char buf[PETSC_MAX_PATH_LEN];
  PetscFunctionBeginUser;
  PetscCall(PetscStrncpy(buf, dir, sizeof(buf)));
  for (char *c = buf + 1; *c; c++) {
    if (*c != '/') continue;
    *c = 0;
    PetscCheck(!mkdir(buf, 0777) || errno == EEXIST, PETSC_COMM_SELF, PETSC_ERR_FILE_OPEN, "Cannot create directory %s: %s", buf, strerror(errno));
    *c = '/';
  }
  PetscCheck(!mkdir(buf, 0777) || errno == EEXIST, PETSC_COMM_SELF, PETSC_ERR_FILE_OPEN, "Cannot create directory %s: %s", buf, strerror(errno));
  {
    struct stat st;
    PetscCheck(!stat(buf, &st) && S_ISDIR(st.st_mode), PETSC_COMM_SELF, PETSC_ERR_FILE_OPEN, "%s exists and is not a directory", buf);
  }
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritFreeBytes(const char *dir, PetscLogDouble *bytes)
{
  struct statvfs s;
  PetscFunctionBeginUser;
  *bytes = statvfs(dir, &s) ? -1 : (PetscLogDouble)s.f_bavail * (PetscLogDouble)s.f_frsize;
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* rank 0's findings on a directory, on every rank: refused (not writable, too little room) naming the option */
static PetscErrorCode DirVerdict(MPI_Comm comm, const char *dir, const char *option, PetscLogDouble need, const char *what, int ok, PetscLogDouble freeb, char *why, size_t len, PetscLogDouble *freeb_out)
{
  PetscFunctionBeginUser;
  PetscCallMPI(MPI_Bcast(&ok, 1, MPI_INT, 0, comm));
  PetscCallMPI(MPI_Bcast(&freeb, 1, MPI_DOUBLE, 0, comm));
  PetscCallMPI(MPI_Bcast(why, (PetscMPIInt)len, MPI_CHAR, 0, comm));
  PetscCheck(ok, comm, PETSC_ERR_FILE_OPEN, "Directory %s (%s) is not writable%s", dir, option, why);
  PetscCheck(freeb < 0 || freeb >= need, comm, PETSC_ERR_FILE_WRITE, "Directory %s (%s) has %.3g MB free, less than %s (%.3g MB): free some space or choose another %s", dir, option, freeb / 1e6, what, need / 1e6, option);
  if (freeb_out) *freeb_out = freeb;
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritDirPrepare(MPI_Comm comm, const char *dir, const char *option, PetscLogDouble need, const char *what, PetscLogDouble *freeb_out)
{
  PetscMPIInt    rank;
  int            ok    = 1;
  PetscLogDouble freeb = -1;
  char           why[256] = "";
  PetscFunctionBeginUser;
  PetscCallMPI(MPI_Comm_rank(comm, &rank));
  if (!rank) {
    char           probe[PETSC_MAX_PATH_LEN];
    FILE          *f;
    GritErrRecord  rec;
    PetscErrorCode ierr;
    PetscCall(GritErrRecordInit(&rec));
    PetscCall(PetscPushErrorHandler(GritRecordErrorHandler, &rec));
    ierr = GritMkdirP(dir);
    PetscCall(PetscPopErrorHandler());
    if (ierr) {
      ok = 0;
      snprintf(why, sizeof why, ": %.200s", rec.msg);
      for (char *c = why; *c; c++)
        if (*c == '(') { *c = 0; break; } /* the message, not where it came from */
    }
    PetscCall(PetscSNPrintf(probe, sizeof(probe), "%s/.grit-write-probe", dir));
    f = ok ? fopen(probe, "w") : NULL;
    if (ok && !f) snprintf(why, sizeof why, ": %s", strerror(errno));
    if (!f || fputs("probe\n", f) < 0) ok = 0;
    if (f && fclose(f)) ok = 0;
    if (ok) remove(probe);
    if (ok) PetscCall(GritFreeBytes(dir, &freeb));
  }
  PetscCall(DirVerdict(comm, dir, option, need, what, ok, freeb, why, sizeof why, freeb_out));
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritDirCheck(MPI_Comm comm, const char *dir, const char *option, PetscLogDouble need, const char *what, PetscLogDouble *freeb_out)
{
  PetscMPIInt    rank;
  int            ok    = 1;
  PetscLogDouble freeb = -1;
  char           why[512] = "";
  PetscFunctionBeginUser;
  PetscCallMPI(MPI_Comm_rank(comm, &rank));
  if (!rank) {
    char        at[PETSC_MAX_PATH_LEN];
    struct stat st;
    PetscCall(PetscStrncpy(at, dir, sizeof at));
    /* the directory, or the nearest existing directory above it */
    while (stat(at, &st)) {
      char *slash = strrchr(at, '/');
      if (!slash) {
        PetscCall(PetscStrncpy(at, ".", sizeof at));
        break;
      }
      if (slash == at) slash[1] = 0;
      else *slash = 0;
    }
    if (stat(at, &st) || !S_ISDIR(st.st_mode)) {
      ok = 0;
      snprintf(why, sizeof why, ": %.400s exists and is not a directory", at);
    } else if (access(at, W_OK | X_OK)) {
      ok = 0;
      snprintf(why, sizeof why, ": %.400s: %.90s", at, strerror(errno));
    } else PetscCall(GritFreeBytes(at, &freeb));
  }
  PetscCall(DirVerdict(comm, dir, option, need, what, ok, freeb, why, sizeof why, freeb_out));
  PetscFunctionReturn(PETSC_SUCCESS);
}

void GritSyncPath(const char *path)
{
  const int fd = open(path, O_RDONLY);
  if (fd >= 0) {
    (void)fsync(fd);
    close(fd);
  }
}

/* ---- directory locks ----
 * A lock file <dir>/.grit-lock, locked with fcntl (an open-file-description lock where Linux has
 * it, so that no other descriptor of this process can drop it) by rank 0 for the life of the
 * process: the kernel releases it when the process ends, by exit or by a crash, SIGKILL
 * included. The file says who holds it (pid, host, start, what); a second run finds it locked
 * and refuses, naming the holder. A clean exit unlinks the file while it holds the lock; a run
 * that locked a file just unlinked sees a different inode under the name and tries again. */
#ifdef F_OFD_SETLK
  #define GRIT_SETLK F_OFD_SETLK
  #define GRIT_GETLK F_OFD_GETLK
#else
  #define GRIT_SETLK F_SETLK
  #define GRIT_GETLK F_GETLK
#endif

static int LockFd(int fd, short type, int cmd)
{
  struct flock fl;
  memset(&fl, 0, sizeof fl);
  fl.l_type   = type;
  fl.l_whence = SEEK_SET;
  return fcntl(fd, cmd, &fl);
}

static void Holder(int fd, char *who, size_t len)
{
  ssize_t n;
  who[0] = 0;
  if (lseek(fd, 0, SEEK_SET) < 0) return;
  n = read(fd, who, len - 1);
  who[n > 0 ? n : 0] = 0;
  for (char *c = who; *c; c++)
    if (*c == '\n') {
      *c = 0;
      break;
    }
}

PetscErrorCode GritDirLock(MPI_Comm comm, const char *dir, const char *option, const char *what, PetscBool test_only, GritDirLockHandle *lock)
{
  PetscMPIInt rank;
  char        msg[3 * PETSC_MAX_PATH_LEN] = "";
  PetscFunctionBeginUser;
  PetscCallMPI(MPI_Comm_rank(comm, &rank));
  lock->fd      = -1;
  lock->path[0] = 0;
  if (!rank) {
    char path[PETSC_MAX_PATH_LEN];
    snprintf(path, sizeof path, "%s/.grit-lock", dir);
    for (int tries = 0; tries < 100 && !msg[0]; tries++) {
      struct stat a, b;
      const int   fd = open(path, test_only ? O_RDONLY : O_RDWR | O_CREAT, 0644);
      if (fd < 0) {
        if (!(test_only && errno == ENOENT)) snprintf(msg, sizeof msg, "Cannot open the lock file %s (%s): %s", path, option, strerror(errno));
        break; /* test: no lock file, no holder */
      }
      if (test_only) { /* is a write lock held? (F_GETLK needs no write access) */
        struct flock fl;
        memset(&fl, 0, sizeof fl);
        fl.l_type   = F_WRLCK;
        fl.l_whence = SEEK_SET;
        if (!fcntl(fd, GRIT_GETLK, &fl) && fl.l_type != F_UNLCK) {
          char who[512];
          Holder(fd, who, sizeof who);
          snprintf(msg, sizeof msg, "Directory %s (%s) is in use by another grit run: %s (lock file %s)", dir, option, who[0] ? who : "the holder did not say who it is", path);
        }
        close(fd);
        break;
      }
      if (LockFd(fd, F_WRLCK, GRIT_SETLK)) {
        char who[512];
        Holder(fd, who, sizeof who);
        if (errno == EACCES || errno == EAGAIN) snprintf(msg, sizeof msg, "Directory %s (%s) is in use by another grit run: %s (lock file %s); choose another %s, or wait for that run to end", dir, option, who[0] ? who : "the holder did not say who it is", path, option);
        else snprintf(msg, sizeof msg, "Cannot lock %s (%s): %s", path, option, strerror(errno));
        close(fd);
        break;
      }
      if (fstat(fd, &a) || stat(path, &b) || a.st_ino != b.st_ino || a.st_dev != b.st_dev) { /* unlinked by its last holder meanwhile */
        close(fd);
        continue;
      }
      {
        char      host[256] = "?", when[64], line[1024];
        time_t    now       = time(NULL);
        struct tm tmv;
        gethostname(host, sizeof host - 1);
        strftime(when, sizeof when, "%Y-%m-%d %H:%M:%S %Z", localtime_r(&now, &tmv));
        snprintf(line, sizeof line, "pid %ld on host %s, started %s, %s\n", (long)getpid(), host, when, what);
        if (ftruncate(fd, 0) || write(fd, line, strlen(line)) < 0) { /* the lock holds regardless */
        }
        (void)fsync(fd);
      }
      lock->fd = fd;
      PetscCall(PetscStrncpy(lock->path, path, sizeof lock->path));
    }
  }
  PetscCallMPI(MPI_Bcast(msg, (PetscMPIInt)sizeof msg, MPI_CHAR, 0, comm));
  PetscCheck(!msg[0], comm, PETSC_ERR_FILE_OPEN, "%s", msg);
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritDirUnlock(GritDirLockHandle *lock)
{
  PetscFunctionBeginUser;
  if (lock->fd >= 0) {
    unlink(lock->path); /* while locked: a run that opened it meanwhile sees another inode and retries */
    close(lock->fd);
  }
  lock->fd      = -1;
  lock->path[0] = 0;
  PetscFunctionReturn(PETSC_SUCCESS);
}
