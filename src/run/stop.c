/* Stop criteria (-stop_): a run ends when the physics it is for is done, not at a guessed
 * -dem_t_final (which stays the upper bound).
 *
 *   -stop_floor_distance D  the bottom of the lowest grain is within D mean diameters of the
 *                           floor (the thesis' pair separation stops when the first grain is
 *                           10 d from the floor; fig. 6.5)
 *   -stop_settled E         the grains have fallen and come to rest: the kinetic energy below
 *                           E N m g d, once it has been above 10 E N m g d (the fall began)
 *
 * Each is a reduction every -stop_every steps; a criterion that is off costs nothing. The
 * state (whether the fall has begun) is part of a checkpoint, so a restarted run stops where
 * the uninterrupted one would. */
#include "run.h"
#include <stddef.h>
#include <petscviewerhdf5.h>

static PetscLogEvent ST_Check;

#define S(m) offsetof(GritStop, m)
static const GritOption StopOpts[] = {
  {"-floor_distance", GRIT_OPT_REAL, S(floor_d), 0, -1, "-1 (off)", -INFINITY, INFINITY, 0, "d", "Stop when the bottom of the lowest grain is within this many mean grain diameters of the floor (the thesis' fig. 6.5: 10); < 0: off", NULL, "any (< 0: off)"},
  {"-settled", GRIT_OPT_REAL, S(settled_ke), 0, 0, "0 (off)", 0, INFINITY, 0, "-", "Stop when the grains have fallen and come to rest: kinetic energy below this multiple of N m g d (m the mean grain mass), after it was above 10 times that; 0: off", NULL, NULL},
  {"-every", GRIT_OPT_INT, S(every), 0, 100, NULL, 1, INFINITY, 0, "steps", "Steps between the checks of the stop criteria", NULL, NULL},
};
#undef S
const GritOptionTable GritStopOptions = {"stop_", "Stop criteria (the run ends at the first one met, or at -dem_t_final)", StopOpts, GRIT_NOPTS(StopOpts), NULL};

PetscErrorCode GritStopSetFromOptions(GritStop *st, MPI_Comm comm)
{
  PetscFunctionBeginUser;
  if (!ST_Check) PetscCall(PetscLogEventRegister("GritStop", DM_CLASSID, &ST_Check));
  PetscCall(GritOptionsRead(comm, &GritStopOptions, st));
  st->armed = PETSC_FALSE;
  PetscFunctionReturn(PETSC_SUCCESS);
}

static PetscReal KeUnit(const GritDem *dem)
{
  const GritParams *p = &dem->par;
  return p->N * p->rho_m * PETSC_PI * 0.25 * p->d * p->d * p->h * p->g * p->d;
}

static PetscErrorCode LowestBottom(GritDem *dem, PetscReal *ymin)
{
  const GritGrains *g = &dem->gr;
  PetscReal         y = PETSC_MAX_REAL;
  PetscFunctionBeginUser;
  for (PetscInt i = 0; i < g->nown; i++) y = PetscMin(y, g->re[GR_Y][i] - g->re[GR_R][i]);
  PetscCallMPI(MPIU_Allreduce(&y, ymin, 1, MPIU_REAL, MPIU_MIN, dem->comm));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* before the run (not on a restart): a criterion met at the start would end the run at once */
PetscErrorCode GritStopCheckStart(GritStop *st, GritDem *dem)
{
  PetscFunctionBeginUser;
  if (st->settled_ke > 0) PetscCheck(dem->par.g > 0, dem->comm, PETSC_ERR_ARG_INCOMP, "Option -stop_settled = %g needs gravity (-grain_gravity = %g): without it the grains do not fall and come to rest", (double)st->settled_ke, (double)dem->par.g);
  if (st->floor_d >= 0) {
    PetscReal y;
    PetscCall(LowestBottom(dem, &y));
    PetscCheck(y > st->floor_d * dem->par.d, dem->comm, PETSC_ERR_ARG_OUTOFRANGE, "Option -stop_floor_distance = %g d: the lowest grain is already %.3g d above the floor at the start, so the run would stop at once (use a smaller distance, a flipped packing -init_flip, or -1 for off)", (double)st->floor_d,
               (double)(y / dem->par.d));
  }
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritStopCheck(GritStop *st, GritDem *dem, PetscBool *stop)
{
  PetscFunctionBeginUser;
  *stop = PETSC_FALSE;
  if ((st->floor_d < 0 && st->settled_ke <= 0) || dem->step % st->every) PetscFunctionReturn(PETSC_SUCCESS);
  PetscCall(PetscLogEventBegin(ST_Check, 0, 0, 0, 0));
  if (st->floor_d >= 0) {
    PetscReal y;
    PetscCall(LowestBottom(dem, &y));
    if (y <= st->floor_d * dem->par.d) {
      *stop = PETSC_TRUE;
      PetscCall(PetscPrintf(dem->comm, "grit: stop: the lowest grain is %.3g d above the floor (-stop_floor_distance %g) at step %" PetscInt_FMT ", t = %g s\n", (double)(y / dem->par.d), (double)st->floor_d, dem->step, (double)dem->t));
    }
  }
  if (st->settled_ke > 0 && !*stop) {
    PetscReal ke, e;
    PetscCall(GritDemKineticEnergy(dem, &ke));
    e = ke / KeUnit(dem);
    if (e > 10 * st->settled_ke) st->armed = PETSC_TRUE;
    if (st->armed && e < st->settled_ke) {
      *stop = PETSC_TRUE;
      PetscCall(PetscPrintf(dem->comm, "grit: stop: the grains have come to rest, kinetic energy %.3g N m g d (-stop_settled %g) at step %" PetscInt_FMT ", t = %g s\n", (double)e, (double)st->settled_ke, dem->step, (double)dem->t));
    }
  }
  PetscCall(PetscLogEventEnd(ST_Check, 0, 0, 0, 0));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* checkpoint: whether the fall has begun (the criteria are not part of the scene: a restart
   may change them) */
static PetscErrorCode StopSave(void *ctx, PetscViewer v)
{
  GritStop *st = (GritStop *)ctx;
  PetscBool a  = st->armed;
  PetscFunctionBeginUser;
  PetscCall(PetscViewerHDF5WriteAttribute(v, "/", "stop_armed", PETSC_BOOL, &a));
  PetscFunctionReturn(PETSC_SUCCESS);
}

static PetscErrorCode StopLoad(void *ctx, PetscViewer v)
{
  GritStop *st = (GritStop *)ctx;
  PetscFunctionBeginUser;
  PetscCall(PetscViewerHDF5ReadAttribute(v, "/", "stop_armed", PETSC_BOOL, NULL, &st->armed));
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritStopStateModule(GritStop *st, GritStateModule *m)
{
  PetscFunctionBeginUser;
  PetscCall(GritStateModuleSet(m, "stop", NULL, StopSave, StopLoad, st));
  PetscFunctionReturn(PETSC_SUCCESS);
}
