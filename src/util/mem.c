/* The memory a run needs against what the machine has, before anything large is allocated.
 * Each host's ranks (MPI_COMM_TYPE_SHARED) share what that host has available: the kernel's
 * MemAvailable, or the cgroup's limit less its usage when that is lower. */
#include "util.h"
#include <stdio.h>
#include <string.h>
#include <unistd.h>

/* bytes this process may still allocate on its host (-1: unknown) */
static double Available(void)
{
  double avail = -1;
  FILE  *f     = fopen("/proc/meminfo", "r");
  if (f) {
    char   key[64];
    double kb;
    while (fscanf(f, "%63s %lf kB\n", key, &kb) == 2)
      if (!strcmp(key, "MemAvailable:")) {
        avail = kb * 1024;
        break;
      }
    fclose(f);
  }
  { /* cgroup v2, then v1 */
    const char *lim[2] = {"/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory/memory.limit_in_bytes"};
    const char *use[2] = {"/sys/fs/cgroup/memory.current", "/sys/fs/cgroup/memory/memory.usage_in_bytes"};
    for (int k = 0; k < 2; k++) {
      double l = -1, u = 0;
      FILE  *a = fopen(lim[k], "r"), *b;
      if (!a) continue;
      if (fscanf(a, "%lf", &l) != 1) l = -1; /* "max": no limit */
      fclose(a);
      b = fopen(use[k], "r");
      if (b) {
        if (fscanf(b, "%lf", &u) != 1) u = 0;
        fclose(b);
      }
      if (l > 0 && l < 1e18 && (avail < 0 || l - u < avail)) avail = l - u;
      break;
    }
  }
  return avail;
}

PetscErrorCode GritMemoryCheck(MPI_Comm comm, PetscLogDouble need, const char *what, PetscLogDouble *avail_out)
{
  MPI_Comm    node;
  PetscMPIInt nrank;
  double      host[2] = {0, -1}, worst[2]; /* need on the host, available on it */
  struct {
    double      v;
    PetscMPIInt r;
  } loc, glob;
  char name[256] = "?";
  PetscFunctionBeginUser;
  PetscCallMPI(MPI_Comm_split_type(comm, MPI_COMM_TYPE_SHARED, 0, MPI_INFO_NULL, &node));
  PetscCallMPI(MPI_Comm_rank(node, &nrank));
  host[0] = need;
  PetscCallMPI(MPI_Allreduce(MPI_IN_PLACE, &host[0], 1, MPI_DOUBLE, MPI_SUM, node));
  if (!nrank) host[1] = Available();
  PetscCallMPI(MPI_Bcast(&host[1], 1, MPI_DOUBLE, 0, node));
  PetscCallMPI(MPI_Comm_free(&node));
  /* the host with the least to spare names itself */
  loc.v = host[1] < 0 ? 1e300 : host[1] - host[0];
  PetscCallMPI(MPI_Comm_rank(comm, &loc.r));
  PetscCallMPI(MPI_Allreduce(&loc, &glob, 1, MPI_DOUBLE_INT, MPI_MINLOC, comm));
  worst[0] = host[0];
  worst[1] = host[1];
  if (loc.r == glob.r) gethostname(name, sizeof name - 1);
  PetscCallMPI(MPI_Bcast(worst, 2, MPI_DOUBLE, glob.r, comm));
  PetscCallMPI(MPI_Bcast(name, (PetscMPIInt)sizeof name, MPI_CHAR, glob.r, comm));
  if (avail_out) *avail_out = worst[1];
  PetscCheck(worst[1] < 0 || worst[0] <= worst[1], comm, PETSC_ERR_ARG_OUTOFRANGE, "This run needs about %.3g GB of memory on host %s (%s), more than the %.3g GB available there: reduce the problem, or use more hosts", worst[0] / 1e9, name, what, worst[1] / 1e9);
  PetscFunctionReturn(PETSC_SUCCESS);
}
