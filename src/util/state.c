/* The scene fingerprint of a checkpoint: what a restart must not change, collected from every module;
 * and the description of a module's checkpoint state. */
#include "util.h"

PetscErrorCode GritFingerprintAdd(GritFingerprint *fp, const char *key, const char *label, PetscReal v)
{
  PetscFunctionBeginUser;
  PetscCheck(fp->n < GRIT_FINGERPRINT_MAX, PETSC_COMM_SELF, PETSC_ERR_PLIB, "Scene fingerprint full");
  fp->it[fp->n].key   = key;
  fp->it[fp->n].label = label;
  fp->it[fp->n].v     = v;
  fp->n++;
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritStateModuleSet(GritStateModule *m, const char *name, PetscErrorCode (*fingerprint)(void *, GritFingerprint *), PetscErrorCode (*save)(void *, PetscViewer), PetscErrorCode (*load)(void *, PetscViewer), void *ctx)
{
  PetscFunctionBeginUser;
  m->name        = name;
  m->fingerprint = fingerprint;
  m->save        = save;
  m->load        = load;
  m->ctx         = ctx;
  PetscFunctionReturn(PETSC_SUCCESS);
}
