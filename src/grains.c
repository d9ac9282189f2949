/* Structure-of-arrays grain storage. */
#include "grit.h"

static PetscErrorCode GrowReal(PetscReal **a, PetscInt n, PetscInt cap)
{
  PetscReal *b;
  PetscFunctionBeginUser;
  PetscCall(PetscMalloc1(cap, &b));
  if (n) PetscCall(PetscArraycpy(b, *a, n));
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
  g->nown = g->nghost = g->cap = 0;
  PetscFunctionReturn(PETSC_SUCCESS);
}
