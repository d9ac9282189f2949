/* The fluid forces on the owned grains, interpolated from the held fields with the bilinear
 * weights of the deposition, added to fx, fy (model.md section 2, thesis eq. 4.8):
 *   pressure force       -V_p grad p / rs_c
 *   fluid-plate drag     -12 mu v_f / h per unit plate area, v_f = u - (kappa/mu) grad p / phi
 *                        (u: the grain velocity field at the end of the solve interval, WX - AB grad p)
 *   added mass           m + rho_f phi V_p / rs_c (the inverse inertial mass minv)
 * PF/PD/AM are compile-time constants at each call: no option branch in the grain loop.
 * -fluid_hold_forces: the kernel also stores each grain's fluid force (ST), and until the next
 * solve or list rebuild the forces are that stored value (HeldKernel): the fields are held between
 * solves anyway, and what the held force leaves out is the grain's own displacement since. */
#include "fluid_impl.h"
#include <math.h>

PetscErrorCode GritFluidFieldsToLocal(GritFluid fl)
{
  const PetscScalar *a;
  PetscInt           nl;
  PetscReal         *q = fl->fpack;
  PetscFunctionBeginUser;
  PetscCall(DMGlobalToLocal(fl->daf, fl->G, INSERT_VALUES, fl->Gloc));
  PetscCall(VecGetLocalSize(fl->Gloc, &nl));
  PetscCall(VecGetArrayRead(fl->Gloc, &a));
  for (PetscInt k = 0; k < nl / GF_NF; k++) {
    const PetscScalar *n = a + GF_NF * k;
    PetscReal         *o = q + GF_FP * k;
    o[FP_RS]             = PetscRealPart(n[GF_RS]);
    o[FP_P]              = PetscRealPart(n[GF_P]);
    o[FP_KMU]            = PetscRealPart(n[GF_KMU]);
    o[FP_AB]             = PetscRealPart(n[GF_AB]);
    o[FP_WX]             = PetscRealPart(n[GF_WX]);
    o[FP_WY]             = PetscRealPart(n[GF_WY]);
  }
  PetscCall(VecRestoreArrayRead(fl->Gloc, &a));
  PetscFunctionReturn(PETSC_SUCCESS);
}

static inline __attribute__((always_inline)) PetscErrorCode ForcesKernel(GritFluid fl, GritGrains *g, const int PF, const int PD, const int AM, const int ST)
{
  const GritDomain  *dom = fl->dom;
  const PetscReal   *a = fl->fpack;
  PetscInt           gxs, gys, gxm;
  const PetscReal    ihx = 1 / dom->hx, ihy = 1 / dom->hy, h = fl->h, rf = fl->rho_f, cpd = 12 * fl->mu / h, rsmin = fl->rs_min, rsmax = fl->rs_max, ms = fl->mscale;
  const PetscReal   *x = g->re[GR_X], *y = g->re[GR_Y], *r = g->re[GR_R], *m = g->re[GR_M];
  PetscFunctionBeginUser;
  PetscCall(DMDAGetGhostCorners(fl->daf, &gxs, &gys, NULL, &gxm, NULL, NULL));
  for (PetscInt p = 0; p < g->nown; p++) {
    PetscInt  i, j;
    PetscReal tx, ty;
    GritGridCell(x[p], y[p], ihx, ihy, dom->Mx, dom->My, &i, &j, &tx, &ty);
    {
      /* flat index of node (i, j) in the ghosted local array, GF_FP values per node */
      const PetscReal   *n00 = a + GF_FP * ((j - gys) * gxm + (i - gxs)), *n10 = n00 + GF_FP, *n01 = n00 + GF_FP * gxm, *n11 = n01 + GF_FP;
      const PetscReal    w00 = (1 - tx) * (1 - ty), w10 = tx * (1 - ty), w01 = (1 - tx) * ty, w11 = tx * ty;
      PetscReal          rs, gx, gy;
      GritFluidHeldAt(a, gxs, gys, gxm, i, j, tx, ty, ihx, ihy, &rs, &gx, &gy);
      const PetscReal    irsc = 1 / PetscMax(rs, rsmin), phi = 1 - PetscMin(rs, rsmax);
      const PetscReal    S = PETSC_PI * r[p] * r[p], V = S * h;
      PetscReal          fpx = 0, fpy = 0;                              /* ST: the fluid force alone, stored, then added */
      PetscReal         *ox = ST ? &fpx : &g->fx[p], *oy = ST ? &fpy : &g->fy[p]; /* else straight into the force */
      if (PF) {
        *ox -= V * gx * irsc;
        *oy -= V * gy * irsc;
      }
      if (PD) { /* fluid velocity from Darcy: v_f = u - (kappa/mu) grad p / phi, u the grain velocity
                   field: with the implicit coupling its value at the end of the interval, W - AB grad p */
        const PetscReal c  = w00 * n00[FP_KMU] + w10 * n10[FP_KMU] + w01 * n01[FP_KMU] + w11 * n11[FP_KMU];
        const PetscReal ab = w00 * n00[FP_AB] + w10 * n10[FP_AB] + w01 * n01[FP_AB] + w11 * n11[FP_AB];
        const PetscReal ux = w00 * n00[FP_WX] + w10 * n10[FP_WX] + w01 * n01[FP_WX] + w11 * n11[FP_WX] - ab * gx;
        const PetscReal uy = w00 * n00[FP_WY] + w10 * n10[FP_WY] + w01 * n01[FP_WY] + w11 * n11[FP_WY] - ab * gy;
        const PetscReal cp = c / phi, k = cpd * S * irsc;
        *ox -= k * (ux - cp * gx);
        *oy -= k * (uy - cp * gy);
      }
      if (ST) {
        g->ffx[p] = fpx;
        g->ffy[p] = fpy;
        g->fx[p] += fpx;
        g->fy[p] += fpy;
      }
      if (AM) g->minv[p] = 1 / (ms * (m[p] + rf * phi * V * irsc));
    }
  }
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* The grains' volume-weighted mean velocity and acceleration on the nodes, ghosted into Lsg (the
 * sub-grid drag's u and ab before their interpolation). PL: the acceleration plus the pressure
 * force of the held fields (the implicit prediction, before the fluid forces of the step are
 * added). FR: with plate friction, each grain's acceleration less the friction a plain kick over
 * tf would apply (a half kick; with tf = dt, which keeps a grain the friction stops at rest over
 * both half kicks, the friction-held packing of runs/glycerol-small.opts rose at 1.7e-9 m/s at
 * 1000 Pa s against 6.7e-11 m/s with the half kick). */
static inline __attribute__((always_inline)) PetscErrorCode SubgridMeansKernel(GritFluid fl, const GritGrains *g, PetscReal tf, const int FR, const int PL)
{
  const GritDomain *dom = fl->dom;
  PetscScalar    ***q;
  PetscInt          xs, ys, xm, ym, gxs, gys, gxm;
  const PetscReal   ihx = 1 / dom->hx, ihy = 1 / dom->hy, h = fl->h, rsmin = fl->rs_min;
  const PetscReal  *x = g->re[GR_X], *y = g->re[GR_Y], *r = g->re[GR_R], *vx = g->re[GR_VX], *vy = g->re[GR_VY], *fx = g->fx, *fy = g->fy, *minv = g->minv;
  PetscFunctionBeginUser;
  PetscCall(DMDAGetGhostCorners(fl->daf, &gxs, &gys, NULL, &gxm, NULL, NULL));
  PetscCall(VecSet(fl->Lsg, 0));
  PetscCall(DMDAVecGetArrayDOF(fl->dasg, fl->Lsg, &q));
  for (PetscInt p = 0; p < g->nown; p++) {
    PetscInt        i, j;
    PetscReal       tx, ty;
    const PetscReal V = PETSC_PI * r[p] * r[p] * h;
    PetscReal       ax = fx[p] * minv[p], ay = fy[p] * minv[p];
    GritGridCell(x[p], y[p], ihx, ihy, dom->Mx, dom->My, &i, &j, &tx, &ty);
    if (PL) { /* plus the pressure force of the held fields, -V grad p / max(rs, rs_min) per inertial mass */
      PetscReal rs, gx, gy;
      GritFluidHeldAt(fl->fpack, gxs, gys, gxm, i, j, tx, ty, ihx, ihy, &rs, &gx, &gy);
      const PetscReal c = -(V * minv[p]) / (rs > rsmin ? rs : rsmin);
      ax += c * gx;
      ay += c * gy;
    }
    if (FR) { /* the plate friction a plain kick over tf would apply: the mean is kicked by what is left */
      const PetscReal zx = vx[p] + tf * ax, zy = vy[p] + tf * ay;
      const PetscReal f = 1 - GritPlateKeep(PetscSqrtReal(zx * zx + zy * zy), tf * g->fcap[p] * minv[p]);
      ax -= f * zx / tf;
      ay -= f * zy / tf;
    }
    {
      const PetscReal w[4]  = {(1 - tx) * (1 - ty), tx * (1 - ty), (1 - tx) * ty, tx * ty};
      const PetscInt  ii[4] = {i, i + 1, i, i + 1}, jj[4] = {j, j, j + 1, j + 1};
      for (PetscInt k = 0; k < 4; k++) {
        PetscScalar    *n  = q[jj[k]][ii[k]];
        const PetscReal wv = w[k] * V;
        n[SG_V] += wv;
        n[SG_UX] += wv * vx[p];
        n[SG_UY] += wv * vy[p];
        n[SG_AX] += wv * ax;
        n[SG_AY] += wv * ay;
      }
    }
  }
  PetscCall(DMDAVecRestoreArrayDOF(fl->dasg, fl->Lsg, &q));
  PetscCall(VecSet(fl->Gsg, 0));
  PetscCall(DMLocalToGlobal(fl->dasg, fl->Lsg, ADD_VALUES, fl->Gsg));
  PetscCall(DMDAGetCorners(fl->dasg, &xs, &ys, NULL, &xm, &ym, NULL));
  PetscCall(DMDAVecGetArrayDOF(fl->dasg, fl->Gsg, &q));
  for (PetscInt j = ys; j < ys + ym; j++)
    for (PetscInt i = xs; i < xs + xm; i++) {
      PetscScalar    *n  = q[j][i];
      const PetscReal iv = PetscRealPart(n[SG_V]) > 0 ? 1 / PetscRealPart(n[SG_V]) : 0;
      for (PetscInt k = SG_UX; k < SG_NF; k++) n[k] *= iv;
    }
  PetscCall(DMDAVecRestoreArrayDOF(fl->dasg, fl->Gsg, &q));
  PetscCall(DMGlobalToLocal(fl->dasg, fl->Gsg, INSERT_VALUES, fl->Lsg));
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritFluidSubgridMeansPressure(GritFluid fl, const GritGrains *g)
{
  PetscFunctionBeginUser;
  PetscCall(SubgridMeansKernel(fl, g, 0, 0, 1));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* The sub-grid drag (docs/model.md, "Sub-grid drag"): the Darcy drag on a grain is (m/tau)(v_f - v)
 * at the grain; the pressure force carries its part (m/tau)(v_f - u) at the grid's grain velocity
 * u, and motions within a cell that leave the deposited fields unchanged feel nothing. This is
 * the rest, (m/tau)(u - v), on the grain's drag time tau = S rho_e kappa rho_s,c / mu as the
 * deposition computes it. Each step, once the forces are complete, the grains' volume-weighted
 * mean velocity u (of the half-step velocities the final kick starts from) and mean acceleration
 * ab are deposited on the nodes and interpolated back (the bilinear weights of every other
 * field); the engine integrates the relative velocity exactly over each half kick and kicks the
 * mean with ab, so a uniform motion is untouched and only the motion within a cell relaxes.
 * ushift: the mean is stored as u - ushift ab, for the engine's first half kick, which assumes a
 * final kick since the deposit (h) and at t0 has none (so there ushift = h). */
static inline __attribute__((always_inline)) PetscErrorCode SubgridKernel(GritFluid fl, GritGrains *g, PetscReal hdt, PetscReal ushift, const int FR)
{
  const GritDomain  *dom = fl->dom;
  const PetscReal   *a = fl->fpack;
  const PetscScalar *ql;
  PetscInt           gxs, gys, gxm;
  const PetscReal    ihx = 1 / dom->hx, ihy = 1 / dom->hy, rf = fl->added_mass ? fl->rho_f : 0, rsmin = fl->rs_min, rsmax = fl->rs_max, ms = fl->mscale, rm = fl->rho_m;
  const PetscReal   *x = g->re[GR_X], *y = g->re[GR_Y];
  PetscFunctionBeginUser;
  PetscCall(DMDAGetGhostCorners(fl->daf, &gxs, &gys, NULL, &gxm, NULL, NULL));
  PetscCall(SubgridMeansKernel(fl, g, hdt, FR, 0));
  PetscCall(VecGetArrayRead(fl->Lsg, &ql));
  for (PetscInt p = 0; p < g->nown; p++) {
    PetscInt  i, j;
    PetscReal tx, ty;
    GritGridCell(x[p], y[p], ihx, ihy, dom->Mx, dom->My, &i, &j, &tx, &ty);
    {
      const PetscInt     o   = (j - gys) * gxm + (i - gxs);
      const PetscReal   *n00 = a + GF_FP * o, *n10 = n00 + GF_FP, *n01 = n00 + GF_FP * gxm, *n11 = n01 + GF_FP;
      const PetscReal    w00 = (1 - tx) * (1 - ty), w10 = tx * (1 - ty), w01 = (1 - tx) * ty, w11 = tx * ty;
      const PetscReal    rs  = w00 * n00[FP_RS] + w10 * n10[FP_RS] + w01 * n01[FP_RS] + w11 * n11[FP_RS];
      const PetscReal    kmu = w00 * n00[FP_KMU] + w10 * n10[FP_KMU] + w01 * n01[FP_KMU] + w11 * n11[FP_KMU];
      const PetscReal    rsf = PetscMax(rs, rsmin), phi = 1 - PetscMin(rs, rsmax);
      const PetscReal    tau = ms * (rm + rf * phi / rsf) * kmu * rsf, xi = hdt / tau;
      g->sge[p]  = PetscExpReal(-xi);
      g->sgc[p]  = xi > 1e-12 ? -expm1(-xi) * tau : hdt;
      PetscReal          ux, uy;
      GritFluidSubgridMeanAt(ql, o, gxm, w00, w10, w01, w11, &ux, &uy, &g->sgax[p], &g->sgay[p]);
      g->sgux[p] = ux - ushift * g->sgax[p];
      g->sguy[p] = uy - ushift * g->sgay[p];
    }
  }
  PetscCall(VecRestoreArrayRead(fl->Lsg, &ql));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* auto: with the implicit coupling. With plate friction the deposited mean acceleration is what a
   plain half kick would leave after the friction (SubgridKernel), and the engine's limiter takes
   off c F_cap/m, the friction over the relaxation (engine.c); without both the mean kick gave the
   grains of a friction-held packing their cell's unbalanced force, and it rose (10 Pa s, small
   glycerol scene: -7.3e-7 m/s against +2.2e-8 for the plug; docs/performance.md, stress test) */
PetscBool GritFluidSubgridOn(GritFluid fl) { return (PetscBool)(fl->on && (fl->subgrid == GRIT_SUBGRID_ON || (fl->subgrid == GRIT_SUBGRID_AUTO && fl->implicit))); }

/* the sub-grid drag of the grains for the next half kicks (each step; a restart reads them from the checkpoint) */
static PetscErrorCode SubgridPrime(GritFluid fl, GritDem *dem)
{
  PetscFunctionBeginUser;
  dem->subgrid = (PetscBool)(GritFluidSubgridOn(fl) && dem->mode == GRIT_DEM_RUN);
  if (dem->subgrid) {
    const PetscReal hdt = 0.5 * dem->dt, ushift = dem->t_forces == dem->t ? hdt : 0;
    if (dem->pl.on) PetscCall(SubgridKernel(fl, &dem->gr, hdt, ushift, 1)); /* dem->subgrid implies the run mode */
    else PetscCall(SubgridKernel(fl, &dem->gr, hdt, ushift, 0));
  }
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* the held fluid forces (the inverse inertial masses of the added mass stay as the kernel set them) */
static void HeldKernel(GritGrains *g)
{
  for (PetscInt p = 0; p < g->nown; p++) {
    g->fx[p] += g->ffx[p];
    g->fy[p] += g->ffy[p];
  }
}

#define GRIT_FORCES_CASE(pf, pd, am, st) \
  case (pf) << 3 | (pd) << 2 | (am) << 1 | (st): \
    PetscCall(ForcesKernel(fl, g, pf, pd, am, st)); \
    break
#define GRIT_FORCES_CASES(pf, pd, am) \
  GRIT_FORCES_CASE(pf, pd, am, 0); \
  GRIT_FORCES_CASE(pf, pd, am, 1)

PetscErrorCode GritFluidForces(GritFluid fl, GritDem *dem)
{
  const int   pf = fl->pressure_force, pd = fl->plate_drag, am = fl->added_mass, st = fl->hold;
  GritGrains *g  = &dem->gr;
  PetscFunctionBeginUser;
  PetscCall(PetscLogEventBegin(GritFluidLog.force, 0, 0, 0, 0));
  if (st && dem->held) HeldKernel(g);
  else {
    switch (pf << 3 | pd << 2 | am << 1 | st) {
      GRIT_FORCES_CASES(1, 0, 0);
      GRIT_FORCES_CASES(1, 1, 0);
      GRIT_FORCES_CASES(1, 1, 1);
      GRIT_FORCES_CASES(1, 0, 1);
      GRIT_FORCES_CASES(0, 1, 0);
      GRIT_FORCES_CASES(0, 1, 1);
      GRIT_FORCES_CASES(0, 0, 1);
    default:
      break; /* no fluid force at all */
    }
    dem->held = (PetscBool)(st && (pf || pd || am));
  }
  PetscCall(SubgridPrime(fl, dem));
  PetscCall(PetscLogEventEnd(GritFluidLog.force, 0, 0, 0, 0));
  PetscFunctionReturn(PETSC_SUCCESS);
}
