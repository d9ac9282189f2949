/* Compressible Darcy pressure with PETSc TS: see compress.h for the equations and the
 * discretisation, docs/compressible.md for the verification and the choice of defaults. */
#include "compress.h"
#include "grid.h"
#include <petscviewerhdf5.h>
#include <stddef.h>
#include <string.h>

struct _n_GritCompress {
  MPI_Comm  comm;
  DM        da;  /* STAR, 1 dof, the layout of daf: the TS/SNES DM */
  DM        daf; /* fields DMDA (borrowed) */
  PetscInt  Mx, My;
  PetscReal hx, hy;
  PetscReal K;      /* bulk modulus (Pa) */
  PetscReal rs_max; /* phi = 1 - min(rs, rs_max) */
  TS        ts;
  Vec       s;          /* state w = phi (1 + p/K) - phi_ref: the fluid mass less a fixed reference */
  Vec       ref;        /* ghosted local phi_ref, the porosity at initialisation (fixed in time) */
  Vec       refg;       /* the same, global (checkpointed) */
  Vec       area;       /* control areas A_i (m^2) */
  Vec       Fold, Fnew; /* ghosted fields at t_old, t_new (local Vecs of daf) */
  PetscReal t_old, t_new;
  PetscBool initialized;
  PetscInt  nsteps;
  PetscReal mass_ref;  /* sum_i A_i phi_ref,i (m^2) */
  PetscReal mass_rtol; /* Newton stops once a step's mass error is below this fraction of the mass */
  PetscBool user_atol; /* -compress_snes_atol given: it wins */
  /* the preconditioner lag, counted here (not inside SNES) so that a checkpoint can save it, and
     the Jacobian rows of the first and of the last preconditioner build: GAMG keeps the
     interpolation of its first build and recomputes the coarse operators at each later one, so a
     restart that sets up a preconditioner from those two has the one in use */
  Mat       J;              /* the Jacobian, also the preconditioning matrix */
  DM        da5;            /* 5 dof per node: a Jacobian row (centre, +x, -x, +y, -y neighbour) */
  Vec       jfirst, jlast;  /* the Jacobian rows of the first and the last preconditioner build */
  PetscInt  lag;            /* rebuild every lag Newton iterations (-compress_snes_lag_preconditioner); -1: never again, -2: once more */
  PetscBool lag_persist;    /* the count runs on across solves (-compress_snes_lag_preconditioner_persists) */
  PetscInt  njac;           /* Newton iterations so far (the count of a persisting lag) */
  PetscInt  nbuilds;        /* preconditioner builds so far */
  PetscBool build_now;      /* this Newton iteration builds the preconditioner: IJacobianLocal records its rows */
  PetscInt  its0[2];     /* Newton and Krylov iterations before this TS (a restarted run's) */
};

static PetscLogEvent GC_Step;

static const GritOption CompressOpts[] = {
  {"-mass_rtol", GRIT_OPT_REAL, offsetof(struct _n_GritCompress, mass_rtol), 0, 1e-11, NULL, 0, 1, GRIT_OPT_LO_OPEN | GRIT_OPT_HI_OPEN, "-", "Newton stops when a step's fluid-mass error bound dt sqrt(N) |F|_2 is below this fraction of the fluid mass", NULL, NULL},
};
const GritOptionTable GritCompressOptions = {"compress_", "Compressible pressure solver (TS)", CompressOpts, GRIT_NOPTS(CompressOpts), "And every TS/SNES/KSP/PC option under -compress_ (-compress_ts_type bdf2|cn|theta|beuler|arkimex, -compress_ts_monitor, -compress_snes_converged_reason, ...): docs/compressible.md."};

/* fields at one node, interpolated in time with weight al of the new ones */
typedef struct {
  PetscReal phi, ux, uy, c;
} Node;

static inline Node NodeAt(const PetscScalar *o, const PetscScalar *n, PetscReal al, PetscReal rsmax)
{
  Node            f;
  const PetscReal rs = (1 - al) * PetscRealPart(o[GF_RS]) + al * PetscRealPart(n[GF_RS]);
  f.phi = 1 - PetscMin(rs, rsmax);
  f.ux  = (1 - al) * PetscRealPart(o[GF_UX]) + al * PetscRealPart(n[GF_UX]);
  f.uy  = (1 - al) * PetscRealPart(o[GF_UY]) + al * PetscRealPart(n[GF_UY]);
  f.c   = (1 - al) * PetscRealPart(o[GF_KMU]) + al * PetscRealPart(n[GF_KMU]);
  return f;
}

static inline PetscReal Weight(const GritCompress C, PetscReal t)
{
  const PetscReal span = C->t_new - C->t_old;
  PetscReal       al;
  if (!(span > 0)) return 1;
  al = (t - C->t_old) / span;
  return al < 0 ? 0 : (al > 1 ? 1 : al);
}

/* outward flux from node a to node b through a face of length l, nodes h apart, and its
 * derivatives: una, unb are the grain velocities along the outward normal */
static inline void Flux(PetscReal wa, PetscReal wb, PetscReal ra, PetscReal rb, const Node *a, const Node *b, PetscReal una, PetscReal unb, PetscReal K, PetscReal l, PetscReal h, PetscReal *F, PetscReal *dFa, PetscReal *dFb)
{
  /* s = w + phi_ref, q = v - 1 = p/K = (w + phi_ref - phi)/phi: no cancellation where phi = phi_ref */
  const PetscReal cf = 2 * a->c * b->c / (a->c + b->c), T = K * cf * l / h;
  const PetscReal qa = (wa + (ra - a->phi)) / a->phi, qb = (wb + (rb - b->phi)) / b->phi;
  *F   = 0.5 * l * ((wa + ra) * una + (wb + rb) * unb) - 0.5 * T * (qb - qa) * (2 + qa + qb);
  *dFa = 0.5 * l * una + T * (1 + qa) / a->phi;
  *dFb = 0.5 * l * unb - T * (1 + qb) / b->phi;
}

/* arrays and constants of one residual/Jacobian evaluation */
typedef struct {
  const PetscScalar **x, **rf, ***o, ***n;
  PetscReal           al, hx, hy, K, rsm;
  PetscInt            Mx, My;
} Eval;

static PetscErrorCode EvalBegin(GritCompress C, DMDALocalInfo *info, PetscReal t, void *xx, Eval *e)
{
  PetscFunctionBeginUser;
  e->x   = (const PetscScalar **)xx;
  e->al  = Weight(C, t);
  e->hx  = C->hx;
  e->hy  = C->hy;
  e->K   = C->K;
  e->rsm = C->rs_max;
  e->Mx  = info->mx;
  e->My  = info->my;
  PetscCall(DMDAVecGetArrayRead(C->da, C->ref, &e->rf));
  PetscCall(DMDAVecGetArrayDOFRead(C->daf, C->Fold, &e->o));
  PetscCall(DMDAVecGetArrayDOFRead(C->daf, C->Fnew, &e->n));
  PetscFunctionReturn(PETSC_SUCCESS);
}

static PetscErrorCode EvalEnd(GritCompress C, Eval *e)
{
  PetscFunctionBeginUser;
  PetscCall(DMDAVecRestoreArrayDOFRead(C->daf, C->Fold, &e->o));
  PetscCall(DMDAVecRestoreArrayDOFRead(C->daf, C->Fnew, &e->n));
  PetscCall(DMDAVecRestoreArrayRead(C->da, C->ref, &e->rf));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* The neighbours of node (i, j) in a Jacobian row, in the order of Row() and of the 5 dof of
 * da5: +x, -x, +y, -y; *n of them inside the cell. */
static inline PetscInt Neighbours(PetscInt i, PetscInt j, PetscInt Mx, PetscInt My, MatStencil col[4], PetscInt slot[4])
{
  const PetscInt  ni[4] = {i + 1, i - 1, i, i}, nj[4] = {j, j, j + 1, j - 1};
  const PetscBool in[4] = {(PetscBool)(i < Mx - 1), (PetscBool)(i > 0), (PetscBool)(j < My - 1), (PetscBool)(j > 0)};
  PetscInt        n     = 0;
  for (int k = 0; k < 4; k++)
    if (in[k]) {
      col[n].i = ni[k];
      col[n].j = nj[k];
      col[n].k = col[n].c = 0;
      slot[n++] = 1 + k;
    }
  return n;
}

/* the flux part of row (i, j): residual r (without the A dw/dt term), its derivative
 * with respect to w_ij (diag) and to the nc neighbours col[] (v[]) */
static inline void Row(const Eval *e, PetscInt i, PetscInt j, PetscReal *r, PetscReal *diag, MatStencil col[4], PetscScalar v[4], PetscInt *nc)
{
  const Node      a  = NodeAt(e->o[j][i], e->n[j][i], e->al, e->rsm);
  const PetscReal lx = e->hy * GritEdgeFactor(j, e->My), ly = e->hx * GritEdgeFactor(i, e->Mx); /* lengths of the x- and y-faces */
  const PetscReal wa = PetscRealPart(e->x[j][i]), ra = PetscRealPart(e->rf[j][i]);
  PetscInt        slot[4];
  *r = *diag = 0;
  *nc        = Neighbours(i, j, e->Mx, e->My, col, slot);
  for (PetscInt n = 0; n < *nc; n++) {
    const int       k  = (int)slot[n] - 1; /* 0 +x, 1 -x, 2 +y, 3 -y */
    const PetscInt  ii = col[n].i, jj = col[n].j;
    const Node      b  = NodeAt(e->o[jj][ii], e->n[jj][ii], e->al, e->rsm);
    const PetscReal sg = (k == 0 || k == 2) ? 1 : -1; /* outward normal along +x/+y or -x/-y */
    const PetscReal una = sg * (k < 2 ? a.ux : a.uy), unb = sg * (k < 2 ? b.ux : b.uy);
    PetscReal       F, d1, d2;
    Flux(wa, PetscRealPart(e->x[jj][ii]), ra, PetscRealPart(e->rf[jj][ii]), &a, &b, una, unb, e->K, k < 2 ? lx : ly, k < 2 ? e->hx : e->hy, &F, &d1, &d2);
    *r += F;
    *diag += d1;
    v[n] = d2;
  }
}

static PetscErrorCode IFunctionLocal(DMDALocalInfo *info, PetscReal t, void *xx, void *xxdot, void *ff, void *ctx)
{
  GritCompress  C    = (GritCompress)ctx;
  PetscScalar **xdot = (PetscScalar **)xxdot, **f = (PetscScalar **)ff;
  Eval          e;
  PetscFunctionBeginUser;
  PetscCall(EvalBegin(C, info, t, xx, &e));
  for (PetscInt j = info->ys; j < info->ys + info->ym; j++)
    for (PetscInt i = info->xs; i < info->xs + info->xm; i++) {
      MatStencil  col[4];
      PetscScalar v[4];
      PetscReal   r, diag;
      PetscInt    nc;
      Row(&e, i, j, &r, &diag, col, v, &nc);
      f[j][i] = r + e.hx * e.hy * GritEdgeFactor(i, e.Mx) * GritEdgeFactor(j, e.My) * PetscRealPart(xdot[j][i]);
    }
  PetscCall(EvalEnd(C, &e));
  PetscCall(PetscLogFlops(60.0 * info->xm * info->ym));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* Jp from the rows held in the 5-dof Vec rows (a preconditioner build saved by a checkpoint):
 * the entries, and so the nonzero pattern, that IJacobianLocal inserts */
static PetscErrorCode SetRows(GritCompress C, Vec rows, Mat Jp)
{
  const PetscScalar ***a;
  PetscInt             xs, ys, xm, ym;
  PetscFunctionBeginUser;
  PetscCall(DMDAGetCorners(C->da, &xs, &ys, NULL, &xm, &ym, NULL));
  PetscCall(DMDAVecGetArrayDOFRead(C->da5, rows, &a));
  for (PetscInt j = ys; j < ys + ym; j++)
    for (PetscInt i = xs; i < xs + xm; i++) {
      MatStencil  row = {0}, col[5] = {{0}};
      PetscScalar v[5];
      PetscInt    slot[4], nc = Neighbours(i, j, C->Mx, C->My, col + 1, slot);
      row.i = col[0].i = i;
      row.j = col[0].j = j;
      v[0]             = a[j][i][0];
      for (PetscInt k = 0; k < nc; k++) v[k + 1] = a[j][i][slot[k]];
      PetscCall(MatSetValuesStencil(Jp, 1, &row, nc + 1, col, v, INSERT_VALUES));
    }
  PetscCall(DMDAVecRestoreArrayDOFRead(C->da5, rows, &a));
  PetscCall(MatAssemblyBegin(Jp, MAT_FINAL_ASSEMBLY));
  PetscCall(MatAssemblyEnd(Jp, MAT_FINAL_ASSEMBLY));
  PetscFunctionReturn(PETSC_SUCCESS);
}

static PetscErrorCode IJacobianLocal(DMDALocalInfo *info, PetscReal t, void *xx, void *xxdot, PetscReal shift, Mat J, Mat Jp, void *ctx)
{
  GritCompress   C = (GritCompress)ctx;
  Eval           e;
  PetscScalar ***rec = NULL;
  PetscFunctionBeginUser;
  (void)xxdot;
  PetscCall(EvalBegin(C, info, t, xx, &e));
  if (C->build_now) PetscCall(DMDAVecGetArrayDOF(C->da5, C->jlast, &rec)); /* the rows of this build, for a checkpoint */
  for (PetscInt j = info->ys; j < info->ys + info->ym; j++)
    for (PetscInt i = info->xs; i < info->xs + info->xm; i++) {
      MatStencil  row = {0}, col[5] = {{0}};
      PetscScalar v[5];
      PetscReal   r, diag;
      PetscInt    nc, slot[4];
      Row(&e, i, j, &r, &diag, col + 1, v + 1, &nc);
      row.i = col[0].i = i;
      row.j = col[0].j = j;
      v[0]             = diag + shift * e.hx * e.hy * GritEdgeFactor(i, e.Mx) * GritEdgeFactor(j, e.My);
      PetscCall(MatSetValuesStencil(Jp, 1, &row, nc + 1, col, v, INSERT_VALUES));
      if (rec) {
        MatStencil c4[4];
        PetscInt   n4 = Neighbours(i, j, e.Mx, e.My, c4, slot);
        for (PetscInt k = 0; k < 5; k++) rec[j][i][k] = 0;
        rec[j][i][0] = v[0];
        for (PetscInt k = 0; k < n4; k++) rec[j][i][slot[k]] = v[k + 1];
      }
    }
  if (rec) {
    PetscCall(DMDAVecRestoreArrayDOF(C->da5, C->jlast, &rec));
    if (C->nbuilds == 1) PetscCall(VecCopy(C->jlast, C->jfirst));
    C->build_now = PETSC_FALSE;
  }
  PetscCall(EvalEnd(C, &e));
  PetscCall(MatAssemblyBegin(Jp, MAT_FINAL_ASSEMBLY));
  PetscCall(MatAssemblyEnd(Jp, MAT_FINAL_ASSEMBLY));
  if (J != Jp) {
    PetscCall(MatAssemblyBegin(J, MAT_FINAL_ASSEMBLY));
    PetscCall(MatAssemblyEnd(J, MAT_FINAL_ASSEMBLY));
  }
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* a preconditioner as CreateTS makes the Newton iterations' one: grit's default type, then the
   user's -compress_pc_ options */
static PetscErrorCode MakePC(GritCompress C, PC *pc)
{
  PetscFunctionBeginUser;
  PetscCall(PCCreate(C->comm, pc));
  PetscCall(PCSetOptionsPrefix(*pc, "compress_"));
  PetscCall(PCSetType(*pc, PCGAMG));
  PetscCall(PCSetFromOptions(*pc));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* At the start of every Newton iteration (before its Jacobian): the rule of
 * SNESSetLagPreconditioner() with the count kept here, where a checkpoint can save it; when a
 * build is due, SNES rebuilds once (lag -2: "rebuild at the next Jacobian, then never"). */
static PetscErrorCode NewtonUpdate(SNES snes, PetscInt it)
{
  GritCompress   C;
  PetscContainer box;
  PetscInt       count;
  PetscBool      due;
  PetscFunctionBeginUser;
  PetscCall(PetscObjectQuery((PetscObject)snes, "GritCompress", (PetscObject *)&box));
  PetscCheck(box, PetscObjectComm((PetscObject)snes), PETSC_ERR_PLIB, "The compressible solver's SNES lost its context");
  PetscCall(PetscContainerGetPointer(box, (void **)&C));
  count = C->lag_persist ? C->njac : it;
  if (!C->nbuilds || C->lag == -2) due = PETSC_TRUE;
  else if (C->lag == -1) due = PETSC_FALSE;
  else due = (PetscBool)(count % C->lag == 0);
  if (due) {
    PetscCall(SNESSetLagPreconditioner(snes, -2));
    C->nbuilds++;
    C->build_now = PETSC_TRUE; /* IJacobianLocal records the rows of this build */
    if (C->lag == -2) C->lag = -1;
  }
  C->njac++;
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* the TS, SNES, KSP and PC (with the defaults of docs/compressible.md), then the user's options */
static PetscErrorCode CreateTS(GritCompress C)
{
  TSAdapt   adapt;
  SNES      snes;
  KSP       ksp;
  PC        pc;
  PetscBool isark, set;
  PetscFunctionBeginUser;
  PetscCall(GritTSBDF2Register());
  PetscCall(TSCreate(C->comm, &C->ts));
  PetscCall(TSSetOptionsPrefix(C->ts, "compress_"));
  PetscCall(TSSetDM(C->ts, C->da));
  PetscCall(TSSetProblemType(C->ts, TS_NONLINEAR));
  PetscCall(TSSetEquationType(C->ts, TS_EQ_IMPLICIT));
  PetscCall(TSSetType(C->ts, GRIT_TSBDF2)); /* L-stable (docs/compressible.md, stability study), its history checkpointed */
  PetscCall(DMDATSSetIFunctionLocal(C->da, INSERT_VALUES, IFunctionLocal, C));
  PetscCall(DMDATSSetIJacobianLocal(C->da, IJacobianLocal, C));
  PetscCall(TSSetIJacobian(C->ts, C->J, C->J, NULL, NULL)); /* our matrix: a restart refills it */
  PetscCall(TSSetExactFinalTime(C->ts, TS_EXACTFINALTIME_MATCHSTEP));
  PetscCall(TSSetMaxTime(C->ts, 1e30)); /* stepped by the coupling, one TSStep per fluid step (TSStep wants a finite bound) */
  PetscCall(TSSetMaxSNESFailures(C->ts, 1));
  PetscCall(TSSetErrorIfStepFails(C->ts, PETSC_FALSE)); /* we diagnose it ourselves */
  PetscCall(TSGetAdapt(C->ts, &adapt));
  PetscCall(TSAdaptSetType(adapt, TSADAPTNONE)); /* the fluid step is set by the coupling */
  PetscCall(TSGetSNES(C->ts, &snes));
  PetscCall(SNESGetKSP(snes, &ksp));
  PetscCall(KSPSetType(ksp, KSPGMRES));
  PetscCall(KSPGetPC(ksp, &pc));
  PetscCall(PCSetType(pc, PCGAMG));
  /* Newton to a 1e-4 residual reduction (one iteration after the BDF predictor, typically),
     the preconditioner rebuilt every 5 Newton iterations across time steps: docs/compressible.md */
  PetscCall(SNESSetTolerances(snes, PETSC_DEFAULT, 1e-4, PETSC_DEFAULT, 20, PETSC_DEFAULT));
  PetscCall(SNESSetLagPreconditioner(snes, 5));
  { /* the problem is mildly nonlinear (p/K_T): full Newton steps, no line search */
    SNESLineSearch ls;
    PetscCall(SNESGetLineSearch(snes, &ls));
    PetscCall(SNESLineSearchSetType(ls, SNESLINESEARCHBASIC));
  }
  PetscCall(TSSetFromOptions(C->ts));
  PetscCall(PetscObjectTypeCompare((PetscObject)C->ts, TSARKIMEX, &isark));
  if (isark) { /* no explicit part */
    TSARKIMEXType at;
    PetscBool     b1, b2;
    PetscCall(TSARKIMEXSetFullyImplicit(C->ts, PETSC_TRUE));
    PetscCall(TSARKIMEXGetType(C->ts, &at));
    PetscCall(PetscStrcmp(at, TSARKIMEX1BEE, &b1));
    PetscCall(PetscStrcmp(at, TSARKIMEXL2, &b2));
    /* a scheme whose implicit part has an explicit first stage starts with a step of its own
       (PETSc's TSStep then advances two steps), which the one-step-per-fluid-step coupling cannot take */
    PetscCheck(b1 || b2, C->comm, PETSC_ERR_ARG_WRONG, "Option -compress_ts_arkimex_type %s is not allowed: its implicit part has an explicit first stage, so PETSc's first step takes two steps; allowed 1bee, l2 (or -compress_ts_type bdf2, beuler, cn, theta)", at);
  }
  /* the preconditioner lag the user asked for, applied by NewtonUpdate: SNES itself never rebuilds */
  PetscCall(SNESGetLagPreconditioner(snes, &C->lag));
  C->lag_persist = PETSC_TRUE;
  PetscCall(PetscOptionsGetBool(NULL, "compress_", "-snes_lag_preconditioner_persists", &C->lag_persist, &set));
  PetscCall(SNESSetLagPreconditioner(snes, -1));
  PetscCall(SNESSetLagPreconditionerPersists(snes, PETSC_FALSE));
  {
    PetscContainer box;
    PetscCall(PetscContainerCreate(C->comm, &box));
    PetscCall(PetscContainerSetPointer(box, C));
    PetscCall(PetscObjectCompose((PetscObject)snes, "GritCompress", (PetscObject)box));
    PetscCall(PetscContainerDestroy(&box));
  }
  PetscCall(SNESSetUpdate(snes, NewtonUpdate));
  C->njac      = 0;
  C->nbuilds   = 0;
  C->build_now = PETSC_FALSE;
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritCompressCreate(DM daf, PetscReal hx, PetscReal hy, PetscReal K, PetscReal rs_max, GritCompress *Cout)
{
  GritCompress    C;
  const PetscInt *lx, *ly;
  PetscInt        px, py, dof, sw;
  DMDAStencilType st;
  static PetscBool registered = PETSC_FALSE;
  PetscFunctionBeginUser;
  if (!registered) {
    PetscClassId id;
    PetscCall(PetscClassIdRegister("GritCompress", &id));
    PetscCall(PetscLogEventRegister("GritCStep", id, &GC_Step));
    registered = PETSC_TRUE;
  }
  PetscCall(PetscNew(&C));
  PetscCall(PetscObjectGetComm((PetscObject)daf, &C->comm));
  PetscCheck(K > 0 && K < PETSC_INFINITY, C->comm, PETSC_ERR_ARG_OUTOFRANGE, "Bulk modulus K_T = %g Pa (-fluid_bulk_modulus) is out of range for the compressible solver: allowed (0, inf)", (double)K);
  PetscCheck(rs_max > 0 && rs_max < 1, C->comm, PETSC_ERR_ARG_OUTOFRANGE, "Solid fraction cap %g is out of range: allowed (0, 1)", (double)rs_max);
  C->daf    = daf;
  C->hx     = hx;
  C->hy     = hy;
  C->K      = K;
  C->rs_max = rs_max;
  PetscCall(DMDAGetInfo(daf, NULL, &C->Mx, &C->My, NULL, &px, &py, NULL, &dof, &sw, NULL, NULL, NULL, &st));
  PetscCheck(dof == GF_NF && sw >= 1 && st == DMDA_STENCIL_BOX, C->comm, PETSC_ERR_ARG_WRONG, "GritCompress needs the fluid fields DMDA (%d dof, box stencil of width >= 1)", (int)GF_NF);
  PetscCall(DMDAGetOwnershipRanges(daf, &lx, &ly, NULL));
  PetscCall(DMDACreate2d(C->comm, DM_BOUNDARY_NONE, DM_BOUNDARY_NONE, DMDA_STENCIL_STAR, C->Mx, C->My, px, py, 1, 1, lx, ly, &C->da));
  PetscCall(DMSetUp(C->da));
  PetscCall(DMCreateGlobalVector(C->da, &C->s));
  PetscCall(PetscObjectSetName((PetscObject)C->s, "fluid_mass_density"));
  PetscCall(VecDuplicate(C->s, &C->area));
  {
    PetscScalar **A;
    PetscInt      xs, ys, xm, ym;
    PetscCall(DMDAGetCorners(C->da, &xs, &ys, NULL, &xm, &ym, NULL));
    PetscCall(DMDAVecGetArray(C->da, C->area, &A));
    for (PetscInt j = ys; j < ys + ym; j++)
      for (PetscInt i = xs; i < xs + xm; i++) A[j][i] = GritControlArea(hx, hy, i, j, C->Mx, C->My);
    PetscCall(DMDAVecRestoreArray(C->da, C->area, &A));
  }
  PetscCall(DMCreateLocalVector(C->da, &C->ref));
  PetscCall(VecDuplicate(C->s, &C->refg));
  PetscCall(PetscObjectSetName((PetscObject)C->refg, "porosity_reference"));
  PetscCall(DMCreateLocalVector(daf, &C->Fold));
  PetscCall(VecDuplicate(C->Fold, &C->Fnew));

  PetscCall(DMDACreate2d(C->comm, DM_BOUNDARY_NONE, DM_BOUNDARY_NONE, DMDA_STENCIL_STAR, C->Mx, C->My, px, py, 5, 0, lx, ly, &C->da5));
  PetscCall(DMSetUp(C->da5));
  PetscCall(DMCreateGlobalVector(C->da5, &C->jfirst));
  PetscCall(VecDuplicate(C->jfirst, &C->jlast));
  PetscCall(DMCreateMatrix(C->da, &C->J));

  PetscCall(GritOptionsRead(C->comm, &GritCompressOptions, C));
  PetscCall(PetscOptionsHasName(NULL, "compress_", "-snes_atol", &C->user_atol));
  PetscCall(CreateTS(C));
  *Cout = C;
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* p = K (s/phi - 1) with the fields at t_new */
static PetscErrorCode StateToPressure(GritCompress C, Vec p)
{
  const PetscScalar ***F, **s, **rf;
  PetscScalar       **pa;
  PetscInt            xs, ys, xm, ym;
  PetscFunctionBeginUser;
  PetscCall(DMDAGetCorners(C->da, &xs, &ys, NULL, &xm, &ym, NULL));
  PetscCall(DMDAVecGetArrayDOFRead(C->daf, C->Fnew, &F));
  PetscCall(DMDAVecGetArrayRead(C->da, C->s, &s));
  PetscCall(DMDAVecGetArrayRead(C->da, C->ref, &rf));
  PetscCall(DMDAVecGetArray(C->da, p, &pa));
  for (PetscInt j = ys; j < ys + ym; j++)
    for (PetscInt i = xs; i < xs + xm; i++) {
      const PetscReal phi = 1 - PetscMin(PetscRealPart(F[j][i][GF_RS]), C->rs_max);
      pa[j][i]            = C->K * (PetscRealPart(s[j][i]) + (PetscRealPart(rf[j][i]) - phi)) / phi;
      PetscCheck(PetscRealPart(pa[j][i]) > -C->K && !PetscIsInfOrNanScalar(pa[j][i]), PETSC_COMM_SELF, PETSC_ERR_FP, "Compressible pressure p = %g Pa at node (%" PetscInt_FMT ", %" PetscInt_FMT ") at t = %.9g s: the absolute pressure p + K_T must stay > 0 (K_T = %g Pa); shorten the fluid step (-fluid_solve_every)", (double)PetscRealPart(pa[j][i]), i, j, (double)C->t_new, (double)C->K);
    }
  PetscCall(DMDAVecRestoreArray(C->da, p, &pa));
  PetscCall(DMDAVecRestoreArrayRead(C->da, C->ref, &rf));
  PetscCall(DMDAVecRestoreArrayRead(C->da, C->s, &s));
  PetscCall(DMDAVecRestoreArrayDOFRead(C->daf, C->Fnew, &F));
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritCompressInitialize(GritCompress C, Vec Floc, PetscReal t, Vec p)
{
  const PetscScalar ***F, **pa;
  PetscScalar       **s, **r, mref;
  PetscInt            xs, ys, xm, ym;
  Vec                 g;
  PetscFunctionBeginUser;
  PetscCall(DMGetGlobalVector(C->da, &g));
  PetscCall(VecCopy(Floc, C->Fnew));
  PetscCall(VecCopy(Floc, C->Fold));
  C->t_old = C->t_new = t;
  PetscCall(DMDAGetCorners(C->da, &xs, &ys, NULL, &xm, &ym, NULL));
  PetscCall(DMDAVecGetArrayDOFRead(C->daf, C->Fnew, &F));
  PetscCall(DMDAVecGetArrayRead(C->da, p, &pa));
  PetscCall(DMDAVecGetArray(C->da, C->s, &s));
  PetscCall(DMDAVecGetArray(C->da, g, &r));
  for (PetscInt j = ys; j < ys + ym; j++)
    for (PetscInt i = xs; i < xs + xm; i++) {
      const PetscReal phi = 1 - PetscMin(PetscRealPart(F[j][i][GF_RS]), C->rs_max);
      PetscCheck(PetscRealPart(pa[j][i]) > -C->K, PETSC_COMM_SELF, PETSC_ERR_ARG_OUTOFRANGE, "Initial pressure %g Pa at node (%" PetscInt_FMT ", %" PetscInt_FMT ") is out of range: allowed > -K_T = %g Pa (absolute pressure > 0)", (double)PetscRealPart(pa[j][i]), i, j, (double)-C->K);
      r[j][i] = phi;
      s[j][i] = phi * PetscRealPart(pa[j][i]) / C->K;
    }
  PetscCall(DMDAVecRestoreArray(C->da, g, &r));
  PetscCall(DMDAVecRestoreArray(C->da, C->s, &s));
  PetscCall(VecDot(g, C->area, &mref));
  C->mass_ref = PetscRealPart(mref);
  PetscCall(VecCopy(g, C->refg));
  PetscCall(DMGlobalToLocal(C->da, g, INSERT_VALUES, C->ref));
  PetscCall(DMRestoreGlobalVector(C->da, &g));
  PetscCall(DMDAVecRestoreArrayRead(C->da, p, &pa));
  PetscCall(DMDAVecRestoreArrayDOFRead(C->daf, C->Fnew, &F));
  PetscCall(TSSetTime(C->ts, t));
  PetscCall(TSSetStepNumber(C->ts, 0));
  PetscCall(TSSetSolution(C->ts, C->s));
  PetscCall(TSRestartStep(C->ts));
  C->initialized = PETSC_TRUE;
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritCompressStep(GritCompress C, Vec Floc, PetscReal t, Vec p)
{
  Vec             tmp;
  PetscReal       dt;
  TSConvergedReason reason;
  PetscFunctionBeginUser;
  PetscCheck(C->initialized, C->comm, PETSC_ERR_ORDER, "GritCompressInitialize() must come before GritCompressStep()");
  tmp     = C->Fold;
  C->Fold = C->Fnew;
  C->Fnew = tmp;
  PetscCall(VecCopy(Floc, C->Fnew));
  C->t_old = C->t_new;
  C->t_new = t;
  dt       = t - C->t_old;
  if (dt > 0) {
    PetscCall(PetscLogEventBegin(GC_Step, 0, 0, 0, 0));
    if (!C->user_atol) { /* an absolute Newton tolerance in terms of fluid mass: a relative one alone
                            can ask for less than round-off when the step changes little */
      SNES      snes;
      PetscReal M = 0;
      PetscInt  N;
      PetscCall(TSGetSNES(C->ts, &snes));
      PetscCall(GritCompressFluidMass(C, &M));
      PetscCall(VecGetSize(C->s, &N));
      PetscCall(SNESSetTolerances(snes, C->mass_rtol * M / (dt * PetscSqrtReal((PetscReal)N)), PETSC_DEFAULT, PETSC_DEFAULT, PETSC_DEFAULT, PETSC_DEFAULT));
    }
    PetscCall(TSSetTime(C->ts, C->t_old));
    PetscCall(TSSetTimeStep(C->ts, dt));
    PetscCall(TSStep(C->ts));
    PetscCall(PetscLogEventEnd(GC_Step, 0, 0, 0, 0));
    PetscCall(TSGetConvergedReason(C->ts, &reason));
    if (reason >= 0) { /* a step the TS cut short (an adaptive controller) is not the coupling's step */
      PetscReal tnow;
      PetscCall(TSGetTime(C->ts, &tnow));
      PetscCheck(PetscAbsReal(tnow - t) <= 1e-9 * dt, C->comm, PETSC_ERR_NOT_CONVERGED, "Compressible pressure step from t = %.9g s to %.9g s ended at t = %.9g s: the time stepper changed the step (-compress_ts_adapt_type must be none)", (double)C->t_old, (double)t, (double)tnow);
    }
    if (reason < 0) {
      SNES                snes;
      KSP                 ksp;
      SNESConvergedReason sr;
      KSPConvergedReason  kr;
      PetscInt            its;
      PetscReal           fnorm;
      PetscCall(TSGetSNES(C->ts, &snes));
      PetscCall(SNESGetKSP(snes, &ksp));
      PetscCall(SNESGetConvergedReason(snes, &sr));
      PetscCall(SNESGetIterationNumber(snes, &its));
      PetscCall(SNESGetFunctionNorm(snes, &fnorm));
      PetscCall(KSPGetConvergedReason(ksp, &kr));
      SETERRQ(C->comm, PETSC_ERR_NOT_CONVERGED,
              "Compressible pressure step from t = %.9g s to %.9g s (fluid step %g s) failed: TS %s, SNES %s after %" PetscInt_FMT " Newton iterations (|F| = %g), last KSP %s. Try a shorter fluid step (-fluid_solve_every), an L-stable scheme (-compress_ts_type bdf), or a stronger linear solver (-compress_ksp_max_it, -compress_pc_type)",
              (double)C->t_old, (double)t, (double)dt, TSConvergedReasons[reason], SNESConvergedReasons[sr], its, (double)fnorm, KSPConvergedReasons[kr]);
    }
    PetscCall(TSSetTime(C->ts, t)); /* exactly the grains' time */
    C->nsteps++;
  }
  PetscCall(StateToPressure(C, p));
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritCompressSetFields(GritCompress C, Vec Fold, PetscReal t_old, Vec Fnew, PetscReal t_new)
{
  PetscFunctionBeginUser;
  PetscCall(VecCopy(Fold, C->Fold));
  PetscCall(VecCopy(Fnew, C->Fnew));
  C->t_old = t_old;
  C->t_new = t_new;
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritCompressFluidMass(GritCompress C, PetscReal *M)
{
  PetscScalar m;
  PetscFunctionBeginUser;
  PetscCall(VecDot(C->s, C->area, &m));
  *M = PetscRealPart(m) + C->mass_ref;
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritCompressGetStats(GritCompress C, PetscInt *steps, PetscInt *snes_its, PetscInt *ksp_its)
{
  PetscFunctionBeginUser;
  if (steps) *steps = C->nsteps;
  if (snes_its) {
    PetscCall(TSGetSNESIterations(C->ts, snes_its));
    *snes_its += C->its0[0];
  }
  if (ksp_its) {
    PetscCall(TSGetKSPIterations(C->ts, ksp_its));
    *ksp_its += C->its0[1];
  }
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritCompressGetTS(GritCompress C, TS *ts)
{
  PetscFunctionBeginUser;
  *ts = C->ts;
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritCompressGetState(GritCompress C, Vec *w, Vec *ref, PetscReal **t, PetscReal **mass_ref)
{
  PetscFunctionBeginUser;
  if (w) *w = C->s;
  if (ref) *ref = C->refg;
  if (t) *t = &C->t_new;
  if (mass_ref) *mass_ref = &C->mass_ref;
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* ---- checkpoint state ----
 * Besides the state w, phi_ref, the time and the reference mass (GritCompressGetState, saved by
 * the fluid module with its other Vecs): the time stepper's history (bdf2: the solutions before
 * the current one and their times), its step count, the Newton iteration count of the
 * preconditioner lag and the Jacobian rows of the last preconditioner build, from which the
 * restart rebuilds the preconditioner in use; the iteration totals for the monitor. With these
 * a restarted run takes the steps of the uninterrupted one, bit for bit, for the time steppers
 * GritCompressCheckpointable() accepts. */
#define GROUP "/fluid"

/* can a checkpoint restore this solver exactly? why not, if not */
PetscErrorCode GritCompressCheckpointable(GritCompress C, PetscBool *ok, char *why, size_t len)
{
  TSType    type;
  PetscBool is, set;
  /* options whose state lives inside PETSc objects (Newton's Eisenstat-Walker tolerances, a
     persisting Jacobian lag, initial guesses extrapolated from earlier steps or solves) */
  static const char *const hidden[] = {"-snes_ksp_ew", "-snes_lag_jacobian_persists", "-ts_theta_initial_guess_extrapolate", "-ts_arkimex_initial_guess_extrapolate", "-ksp_guess_type"};
  PetscFunctionBeginUser;
  *ok = PETSC_TRUE;
  if (why && len) why[0] = 0;
  for (size_t k = 0; k < sizeof hidden / sizeof hidden[0]; k++) {
    PetscBool on = PETSC_FALSE;
    PetscCall(PetscOptionsHasName(NULL, "compress_", hidden[k], &set));
    if (set && strcmp(hidden[k], "-ksp_guess_type")) PetscCall(PetscOptionsGetBool(NULL, "compress_", hidden[k], &on, NULL));
    else on = set;
    if (on) {
      *ok = PETSC_FALSE;
      if (why) PetscCall(PetscSNPrintf(why, len, "-compress_%s keeps state inside PETSc that a checkpoint cannot restore", hidden[k] + 1));
      PetscFunctionReturn(PETSC_SUCCESS);
    }
  }
  PetscCall(TSGetType(C->ts, &type));
  PetscCall(PetscObjectTypeCompareAny((PetscObject)C->ts, &is, GRIT_TSBDF2, TSTHETA, TSCN, TSBEULER, ""));
  if (is) PetscFunctionReturn(PETSC_SUCCESS); /* bdf2: its history saved; theta family: one-step, no history */
  PetscCall(PetscObjectTypeCompare((PetscObject)C->ts, TSARKIMEX, &is));
  if (is) PetscFunctionReturn(PETSC_SUCCESS); /* one-step: only 1bee and l2 are allowed (CreateTS), neither carries a slope into the next step */
  *ok = PETSC_FALSE;
  if (why) PetscCall(PetscSNPrintf(why, len, "-compress_ts_type %s keeps %s inside PETSc; a checkpoint restores bdf2 (the default), beuler, cn, theta and arkimex (1bee, l2)", type, strcmp(type, TSBDF) ? "state" : "its step history"));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* a Vec of the checkpoint under its dataset name (its own name kept): written, or read (load) */
static PetscErrorCode CheckpointVec(PetscViewer v, Vec x, const char *name, PetscBool load)
{
  const char *cur;
  char        keep[256];
  PetscFunctionBeginUser;
  PetscCall(PetscObjectGetName((PetscObject)x, &cur));
  PetscCall(PetscStrncpy(keep, cur, sizeof keep));
  PetscCall(PetscObjectSetName((PetscObject)x, name));
  PetscCall(PetscViewerHDF5PushGroup(v, GROUP));
  if (load) PetscCall(VecLoad(x, v));
  else PetscCall(VecView(x, v));
  PetscCall(PetscViewerHDF5PopGroup(v));
  PetscCall(PetscObjectSetName((PetscObject)x, keep));
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritCompressSave(GritCompress C, PetscViewer v)
{
  TSType    type;
  PetscInt  steps, n = 0, its[2];
  Vec       hx[2];
  PetscReal ht[2];
  PetscBool isbdf2;
  PetscFunctionBeginUser;
  PetscCall(TSGetType(C->ts, &type));
  PetscCall(TSGetStepNumber(C->ts, &steps));
  PetscCall(GritCompressGetStats(C, NULL, &its[0], &its[1]));
  PetscCall(PetscObjectTypeCompare((PetscObject)C->ts, GRIT_TSBDF2, &isbdf2));
  if (isbdf2) PetscCall(GritTSBDF2GetHistory(C->ts, &n, hx, ht));
  for (PetscInt k = 0; k < n; k++) {
    char name[64], tn[64];
    PetscCall(PetscSNPrintf(name, sizeof name, "compress_history_%" PetscInt_FMT, k));
    PetscCall(PetscSNPrintf(tn, sizeof tn, "compress_history_time_%" PetscInt_FMT, k));
    PetscCall(CheckpointVec(v, hx[k], name, PETSC_FALSE));
    PetscCall(PetscViewerHDF5WriteAttribute(v, GROUP, tn, PETSC_REAL, &ht[k]));
  }
  if (C->nbuilds >= 1) PetscCall(CheckpointVec(v, C->jfirst, "compress_pc_rows_first", PETSC_FALSE));
  if (C->nbuilds >= 2) PetscCall(CheckpointVec(v, C->jlast, "compress_pc_rows_last", PETSC_FALSE));
  PetscCall(PetscViewerHDF5WriteAttribute(v, GROUP, "compress_ts_type", PETSC_STRING, type));
  PetscCall(PetscViewerHDF5WriteAttribute(v, GROUP, "compress_ts_steps", PETSC_INT, &steps));
  PetscCall(PetscViewerHDF5WriteAttribute(v, GROUP, "compress_history_count", PETSC_INT, &n));
  PetscCall(PetscViewerHDF5WriteAttribute(v, GROUP, "compress_steps", PETSC_INT, &C->nsteps));
  PetscCall(PetscViewerHDF5WriteAttribute(v, GROUP, "compress_newton_iterations", PETSC_INT, &its[0]));
  PetscCall(PetscViewerHDF5WriteAttribute(v, GROUP, "compress_krylov_iterations", PETSC_INT, &its[1]));
  PetscCall(PetscViewerHDF5WriteAttribute(v, GROUP, "compress_lag_count", PETSC_INT, &C->njac));
  PetscCall(PetscViewerHDF5WriteAttribute(v, GROUP, "compress_pc_builds", PETSC_INT, &C->nbuilds));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* after the state Vecs (GritCompressGetState) and the time are read: the fields Floc of the
 * state's time, the TS at that time with its history, the preconditioner in use */
PetscErrorCode GritCompressLoad(GritCompress C, PetscViewer v, Vec Floc)
{
  char     *type = NULL;
  TSType    now;
  PetscInt  steps, n, its[2];
  PetscBool same;
  PetscFunctionBeginUser;
  PetscCall(DMGlobalToLocal(C->da, C->refg, INSERT_VALUES, C->ref));
  PetscCall(VecCopy(Floc, C->Fnew));
  PetscCall(VecCopy(Floc, C->Fold));
  C->t_old = C->t_new;
  PetscCall(PetscViewerHDF5ReadAttribute(v, GROUP, "compress_ts_type", PETSC_STRING, NULL, &type));
  PetscCall(PetscViewerHDF5ReadAttribute(v, GROUP, "compress_ts_steps", PETSC_INT, NULL, &steps));
  PetscCall(PetscViewerHDF5ReadAttribute(v, GROUP, "compress_history_count", PETSC_INT, NULL, &n));
  PetscCall(PetscViewerHDF5ReadAttribute(v, GROUP, "compress_steps", PETSC_INT, NULL, &C->nsteps));
  PetscCall(PetscViewerHDF5ReadAttribute(v, GROUP, "compress_newton_iterations", PETSC_INT, NULL, &its[0]));
  PetscCall(PetscViewerHDF5ReadAttribute(v, GROUP, "compress_krylov_iterations", PETSC_INT, NULL, &its[1]));
  PetscCall(PetscViewerHDF5ReadAttribute(v, GROUP, "compress_lag_count", PETSC_INT, NULL, &C->njac));
  PetscCall(PetscViewerHDF5ReadAttribute(v, GROUP, "compress_pc_builds", PETSC_INT, NULL, &C->nbuilds));
  PetscCheck(steps >= 0 && n >= 0 && n <= 2 && C->nsteps >= 0 && its[0] >= 0 && its[1] >= 0 && C->njac >= 0 && C->nbuilds >= 0, C->comm, PETSC_ERR_FILE_UNEXPECTED, "The compressible solver's counters in the checkpoint are out of range");
  C->its0[0] = its[0];
  C->its0[1] = its[1];
  PetscCall(TSSetTime(C->ts, C->t_new));
  PetscCall(TSSetStepNumber(C->ts, steps));
  PetscCall(TSSetSolution(C->ts, C->s));
  PetscCall(TSGetType(C->ts, &now));
  PetscCall(PetscStrcmp(type, now, &same));
  {
    PetscBool isbdf2;
    PetscCall(PetscObjectTypeCompare((PetscObject)C->ts, GRIT_TSBDF2, &isbdf2));
    if (isbdf2 && same) {
      Vec       hx[2];
      PetscReal ht[2];
      for (PetscInt k = 0; k < n; k++) {
        char name[64], tn[64];
        PetscCall(VecDuplicate(C->s, &hx[k]));
        PetscCall(PetscSNPrintf(name, sizeof name, "compress_history_%" PetscInt_FMT, k));
        PetscCall(PetscSNPrintf(tn, sizeof tn, "compress_history_time_%" PetscInt_FMT, k));
        PetscCall(CheckpointVec(v, hx[k], name, PETSC_TRUE));
        PetscCall(PetscViewerHDF5ReadAttribute(v, GROUP, tn, PETSC_REAL, NULL, &ht[k]));
      }
      PetscCall(GritTSBDF2SetHistory(C->ts, n, hx, ht));
      for (PetscInt k = 0; k < n; k++) PetscCall(VecDestroy(&hx[k]));
    } else if (!same) {
      PetscCall(PetscPrintf(C->comm, "grit: note: the checkpoint's compressible solver stepped with -compress_ts_type %s, this run with %s: its step history starts anew\n", type, now));
      PetscCall(TSRestartStep(C->ts));
    }
  }
  PetscCall(PetscFree(type));
  /* the preconditioner in use: set up from the rows of the first build, then (the same nonzero
     pattern: GAMG keeps that interpolation) from those of the last, in our Jacobian matrix (to
     which the Krylov solver and the finest-level smoother refer, as in the writing run) */
  if (C->nbuilds >= 1) {
    SNES snes;
    KSP  ksp;
    PetscCall(TSGetSNES(C->ts, &snes));
    PetscCall(SNESGetKSP(snes, &ksp));
    PetscCall(CheckpointVec(v, C->jfirst, "compress_pc_rows_first", PETSC_TRUE));
    PetscCall(SetRows(C, C->jfirst, C->J));
    PetscCall(KSPSetOperators(ksp, C->J, C->J));
    PetscCall(KSPSetUp(ksp));
    if (C->nbuilds >= 2) {
      PetscCall(CheckpointVec(v, C->jlast, "compress_pc_rows_last", PETSC_TRUE));
      PetscCall(SetRows(C, C->jlast, C->J));
      PetscCall(KSPSetOperators(ksp, C->J, C->J));
      PetscCall(KSPSetUp(ksp));
    } else PetscCall(VecCopy(C->jfirst, C->jlast));
  }
  C->initialized = PETSC_TRUE;
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* Before any compute: let PETSc read every option of the Krylov solver and preconditioner that
 * it reads only when a preconditioner is set up (multigrid levels, ...), on a throw-away
 * preconditioner of the 5-point Laplacian of this grid, so that a misspelt solver option is
 * found before settling. The TS and SNES options were read when the solver was created. */
PetscErrorCode GritCompressReadSolverOptions(GritCompress C)
{
  PC  pc;
  Mat L;
  Vec rows;
  PetscFunctionBeginUser;
  PetscCall(DMCreateMatrix(C->da, &L));
  PetscCall(DMGetGlobalVector(C->da5, &rows));
  {
    PetscScalar ***a;
    PetscInt       xs, ys, xm, ym;
    PetscCall(DMDAGetCorners(C->da5, &xs, &ys, NULL, &xm, &ym, NULL));
    PetscCall(DMDAVecGetArrayDOF(C->da5, rows, &a));
    for (PetscInt j = ys; j < ys + ym; j++)
      for (PetscInt i = xs; i < xs + xm; i++) {
        a[j][i][0] = 4.001;
        for (PetscInt k = 1; k < 5; k++) a[j][i][k] = -1;
      }
    PetscCall(DMDAVecRestoreArrayDOF(C->da5, rows, &a));
  }
  PetscCall(SetRows(C, rows, L));
  PetscCall(DMRestoreGlobalVector(C->da5, &rows));
  PetscCall(MakePC(C, &pc));
  PetscCall(PCSetOperators(pc, L, L));
  PetscCall(PCSetUp(pc));
  PetscCall(PCDestroy(&pc));
  PetscCall(MatDestroy(&L));
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritCompressView(GritCompress C, PetscViewer v)
{
  TSType    type;
  SNES      snes;
  SNESType  stype;
  KSP       ksp;
  KSPType   ktype;
  PC        pc;
  PCType    ptype;
  PetscReal theta = 0;
  PetscBool isth;
  PetscFunctionBeginUser;
  PetscCall(TSGetType(C->ts, &type));
  PetscCall(TSGetSNES(C->ts, &snes));
  PetscCall(SNESGetType(snes, &stype));
  PetscCall(SNESGetKSP(snes, &ksp));
  PetscCall(KSPGetType(ksp, &ktype));
  PetscCall(KSPGetPC(ksp, &pc));
  PetscCall(PCGetType(pc, &ptype));
  PetscCall(PetscObjectTypeCompareAny((PetscObject)C->ts, &isth, TSTHETA, TSCN, TSBEULER, ""));
  if (isth) PetscCall(TSThetaGetTheta(C->ts, &theta));
  PetscCall(PetscViewerASCIIPrintf(v, "compressible pressure: K_T = %g Pa, TS %s", (double)C->K, type));
  if (isth) PetscCall(PetscViewerASCIIPrintf(v, " (theta %g)", (double)theta));
  PetscCall(PetscViewerASCIIPrintf(v, ", SNES %s, KSP %s + PC %s (prefix -compress_); state phi (1 + p/K_T) - phi_ref, conservative FV, harmonic face c\n", stype, ktype, ptype));
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritCompressDestroy(GritCompress *C)
{
  PetscFunctionBeginUser;
  if (!*C) PetscFunctionReturn(PETSC_SUCCESS);
  PetscCall(TSDestroy(&(*C)->ts));
  PetscCall(VecDestroy(&(*C)->s));
  PetscCall(VecDestroy(&(*C)->area));
  PetscCall(VecDestroy(&(*C)->ref));
  PetscCall(VecDestroy(&(*C)->refg));
  PetscCall(VecDestroy(&(*C)->Fold));
  PetscCall(VecDestroy(&(*C)->Fnew));
  PetscCall(VecDestroy(&(*C)->jfirst));
  PetscCall(VecDestroy(&(*C)->jlast));
  PetscCall(MatDestroy(&(*C)->J));
  PetscCall(DMDestroy(&(*C)->da5));
  PetscCall(DMDestroy(&(*C)->da));
  PetscCall(PetscFree(*C));
  PetscFunctionReturn(PETSC_SUCCESS);
}
