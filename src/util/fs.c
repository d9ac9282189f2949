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
  PetscCallMPI(MPI_Bcast(&ok, 1, MPI_INT, 0, comm));
  PetscCallMPI(MPI_Bcast(&freeb, 1, MPI_DOUBLE, 0, comm));
  PetscCallMPI(MPI_Bcast(why, (PetscMPIInt)sizeof why, MPI_CHAR, 0, comm));
  PetscCheck(ok, comm, PETSC_ERR_FILE_OPEN, "Directory %s (%s) is not writable%s", dir, option, why);
  PetscCheck(freeb < 0 || freeb >= need, comm, PETSC_ERR_FILE_WRITE, "Directory %s (%s) has %.3g MB free, less than %s (%.3g MB): free some space or choose another %s", dir, option, freeb / 1e6, what, need / 1e6, option);
  if (freeb_out) *freeb_out = freeb;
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
