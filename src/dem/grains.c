/* Structure-of-arrays grain storage; adding grains; the id-order scatter (owned grains <-> a
 * global Vec in id order, whatever the decomposition) that snapshots, checkpoints and tests use. */
#include "dem_impl.h"

const char *const GritGrainRealNames[GR_NREAL] = {"x", "y", "vx", "vy", "ax", "ay", "vpx", "vpy", "radius", "mass"};
const char *const GritGrainIntNames[GI_NINT]   = {"id", "layer", "tracer"};

/* the new room zeroed: a transient a run never sets (the friction cap without plate friction) is
   then 0 in a checkpoint, not whatever the memory held */
static PetscErrorCode GrowReal(PetscReal **a, PetscInt n, PetscInt cap)
{
  PetscReal *b;
  PetscFunctionBeginUser;
  PetscCall(PetscMalloc1(cap, &b));
  if (n) PetscCall(PetscArraycpy(b, *a, n));
  PetscCall(PetscArrayzero(b + n, cap - n));
  PetscCall(PetscFree(*a));
  *a = b;
  PetscFunctionReturn(PETSC_SUCCESS);
}

static PetscErrorCode GrowInt(PetscInt **a, PetscInt n, PetscInt cap)
{
  PetscInt *b;
  PetscFunctionBeginUser;
  PetscCall(PetscMalloc1(cap, &b));
  if (n) PetscCall(PetscArraycpy(b, *a, n));
  PetscCall(PetscFree(*a));
  *a = b;
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* Make room for n local grains (owned + ghosts); keeps the current contents. */
PetscErrorCode GritGrainsReserve(GritGrains *g, PetscInt n)
{
  const PetscInt keep = g->nown + g->nghost;
  PetscInt       cap;
  PetscFunctionBeginUser;
  if (n <= g->cap) PetscFunctionReturn(PETSC_SUCCESS);
  cap = PetscMax(n, (PetscInt)(1.5 * g->cap) + 16);
  for (PetscInt f = 0; f < GR_NREAL; f++) PetscCall(GrowReal(&g->re[f], keep, cap));
  for (PetscInt f = 0; f < GI_NINT; f++) PetscCall(GrowInt(&g->in[f], keep, cap));
  PetscCall(GrowReal(&g->fx, keep, cap));
  PetscCall(GrowReal(&g->fy, keep, cap));
  PetscCall(GrowReal(&g->x0, keep, cap));
  PetscCall(GrowReal(&g->minv, keep, cap));
  PetscCall(GrowReal(&g->fcap, keep, cap));
  PetscCall(GrowReal(&g->y0, keep, cap));
  PetscCall(GrowReal(&g->sge, keep, cap));
  PetscCall(GrowReal(&g->sgc, keep, cap));
  PetscCall(GrowReal(&g->sgux, keep, cap));
  PetscCall(GrowReal(&g->sguy, keep, cap));
  PetscCall(GrowReal(&g->sgax, keep, cap));
  PetscCall(GrowReal(&g->sgay, keep, cap));
  PetscCall(GrowReal(&g->ffx, keep, cap));
  PetscCall(GrowReal(&g->ffy, keep, cap));
  g->cap = cap;
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* Reorder the owned grains: new slot i takes old grain perm[i]. Ghosts are dropped. */
PetscErrorCode GritGrainsPermuteOwned(GritGrains *g, const PetscInt *perm)
{
  const PetscInt n = g->nown;
  PetscReal     *tr;
  PetscInt      *ti;
  PetscFunctionBeginUser;
  PetscCall(PetscMalloc1(g->cap, &tr));
  PetscCall(PetscMalloc1(g->cap, &ti));
  for (PetscInt f = 0; f < GR_NREAL; f++) {
    const PetscReal *a = g->re[f];
    for (PetscInt i = 0; i < n; i++) tr[i] = a[perm[i]];
    g->re[f] = tr;
    tr       = (PetscReal *)a;
  }
  for (PetscInt f = 0; f < GI_NINT; f++) {
    const PetscInt *a = g->in[f];
    for (PetscInt i = 0; i < n; i++) ti[i] = a[perm[i]];
    g->in[f] = ti;
    ti       = (PetscInt *)a;
  }
  PetscCall(PetscFree(tr));
  PetscCall(PetscFree(ti));
  g->nghost = 0;
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritGrainsDestroy(GritGrains *g)
{
  PetscFunctionBeginUser;
  for (PetscInt f = 0; f < GR_NREAL; f++) PetscCall(PetscFree(g->re[f]));
  for (PetscInt f = 0; f < GI_NINT; f++) PetscCall(PetscFree(g->in[f]));
  PetscCall(PetscFree(g->fx));
  PetscCall(PetscFree(g->fy));
  PetscCall(PetscFree(g->x0));
  PetscCall(PetscFree(g->minv));
  PetscCall(PetscFree(g->fcap));
  PetscCall(PetscFree(g->y0));
  PetscCall(PetscFree(g->sge));
  PetscCall(PetscFree(g->sgc));
  PetscCall(PetscFree(g->sgux));
  PetscCall(PetscFree(g->sguy));
  PetscCall(PetscFree(g->sgax));
  PetscCall(PetscFree(g->sgay));
  PetscCall(PetscFree(g->ffx));
  PetscCall(PetscFree(g->ffy));
  g->nown = g->nghost = g->cap = 0;
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* The scatter between the owned grains (bs values each, owned order) and a global Vec in id
 * order (row k holds grain k whatever the decomposition); loc is the owned-order sequential Vec. */
static PetscErrorCode IdScatter(GritDem *dem, PetscInt bs, Vec glob, Vec *loc, VecScatter *sc)
{
  GritGrains *g = &dem->gr;
  IS          is;
  PetscFunctionBeginUser;
  PetscCall(VecCreateSeq(PETSC_COMM_SELF, bs * g->nown, loc));
  PetscCall(ISCreateBlock(PETSC_COMM_SELF, bs, g->nown, g->in[GI_ID], PETSC_COPY_VALUES, &is));
  PetscCall(VecScatterCreate(*loc, NULL, glob, is, sc));
  PetscCall(ISDestroy(&is));
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritGrainsToIdOrder(GritDem *dem, PetscInt bs, const PetscReal *c0, const PetscReal *c1, Vec *glob)
{
  GritGrains  *g = &dem->gr;
  Vec          loc;
  VecScatter   sc;
  PetscScalar *a;
  PetscFunctionBeginUser;
  PetscCall(VecCreate(dem->comm, glob));
  PetscCall(VecSetSizes(*glob, PETSC_DECIDE, bs * dem->par.N));
  PetscCall(VecSetBlockSize(*glob, bs));
  PetscCall(VecSetType(*glob, VECMPI));
  PetscCall(IdScatter(dem, bs, *glob, &loc, &sc));
  PetscCall(VecGetArray(loc, &a));
  for (PetscInt i = 0; i < g->nown; i++) {
    a[bs * i] = c0[i];
    if (bs == 2) a[bs * i + 1] = c1[i];
  }
  PetscCall(VecRestoreArray(loc, &a));
  PetscCall(VecScatterBegin(sc, loc, *glob, INSERT_VALUES, SCATTER_FORWARD));
  PetscCall(VecScatterEnd(sc, loc, *glob, INSERT_VALUES, SCATTER_FORWARD));
  PetscCall(VecScatterDestroy(&sc));
  PetscCall(VecDestroy(&loc));
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritGrainsFromIdOrder(GritDem *dem, Vec glob, PetscInt bs, PetscReal *c0, PetscReal *c1)
{
  GritGrains        *g = &dem->gr;
  Vec                loc;
  VecScatter         sc;
  const PetscScalar *a;
  PetscInt           n;
  PetscFunctionBeginUser;
  PetscCall(VecGetSize(glob, &n));
  PetscCheck(n == bs * dem->par.N, dem->comm, PETSC_ERR_ARG_SIZ, "Id-ordered vector of size %" PetscInt_FMT ", expected %" PetscInt_FMT, n, bs * dem->par.N);
  PetscCall(IdScatter(dem, bs, glob, &loc, &sc));
  PetscCall(VecScatterBegin(sc, glob, loc, INSERT_VALUES, SCATTER_REVERSE));
  PetscCall(VecScatterEnd(sc, glob, loc, INSERT_VALUES, SCATTER_REVERSE));
  PetscCall(VecGetArrayRead(loc, &a));
  for (PetscInt i = 0; i < g->nown; i++) {
    c0[i] = PetscRealPart(a[bs * i]);
    if (bs == 2) c1[i] = PetscRealPart(a[bs * i + 1]);
  }
  PetscCall(VecRestoreArrayRead(loc, &a));
  PetscCall(VecScatterDestroy(&sc));
  PetscCall(VecDestroy(&loc));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* A per-grain real field (GR_*) in id order on every rank (tests, small N). */
PetscErrorCode GritDemGatherById(GritDem *dem, PetscInt field, PetscReal *all)
{
  const GritGrains *g = &dem->gr;
  PetscFunctionBeginUser;
  PetscCall(PetscArrayzero(all, dem->par.N));
  for (PetscInt i = 0; i < g->nown; i++) all[g->in[GI_ID][i]] = g->re[field][i];
  PetscCallMPI(MPIU_Allreduce(MPI_IN_PLACE, all, (PetscMPIInt)dem->par.N, MPIU_REAL, MPIU_SUM, dem->comm));
  PetscFunctionReturn(PETSC_SUCCESS);
}
