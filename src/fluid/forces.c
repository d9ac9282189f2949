/* The fluid forces on the owned grains, interpolated from the held fields with the bilinear
 * weights of the deposition, added to fx, fy (model.md section 2, thesis eq. 4.8):
 *   pressure force       -V_p grad p / rs_c
 *   fluid-plate drag     -12 mu v_f / h per unit plate area, v_f = u - (kappa/mu) grad p / phi
 *                        (u: the grain velocity field at the end of the solve interval, WX - AB grad p)
 *   added mass           m + rho_f phi V_p / rs_c (the inverse inertial mass minv)
 * PF/PD/AM are compile-time constants at each call: no option branch in the grain loop. */
#include "fluid_impl.h"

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

static inline __attribute__((always_inline)) PetscErrorCode ForcesKernel(GritFluid fl, GritGrains *g, const int PF, const int PD, const int AM)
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
      const PetscReal    rs  = w00 * n00[FP_RS] + w10 * n10[FP_RS] + w01 * n01[FP_RS] + w11 * n11[FP_RS];
      const PetscReal    irsc = 1 / PetscMax(rs, rsmin), phi = 1 - PetscMin(rs, rsmax);
      const PetscReal    gx  = ((n10[FP_P] - n00[FP_P]) * (1 - ty) + (n11[FP_P] - n01[FP_P]) * ty) * ihx;
      const PetscReal    gy  = ((n01[FP_P] - n00[FP_P]) * (1 - tx) + (n11[FP_P] - n10[FP_P]) * tx) * ihy;
      const PetscReal    S = PETSC_PI * r[p] * r[p], V = S * h;
      if (PF) {
        g->fx[p] -= V * gx * irsc;
        g->fy[p] -= V * gy * irsc;
      }
      if (PD) { /* fluid velocity from Darcy: v_f = u - (kappa/mu) grad p / phi, u the grain velocity
                   field: with the implicit coupling its value at the end of the interval, W - AB grad p */
        const PetscReal c  = w00 * n00[FP_KMU] + w10 * n10[FP_KMU] + w01 * n01[FP_KMU] + w11 * n11[FP_KMU];
        const PetscReal ab = w00 * n00[FP_AB] + w10 * n10[FP_AB] + w01 * n01[FP_AB] + w11 * n11[FP_AB];
        const PetscReal ux = w00 * n00[FP_WX] + w10 * n10[FP_WX] + w01 * n01[FP_WX] + w11 * n11[FP_WX] - ab * gx;
        const PetscReal uy = w00 * n00[FP_WY] + w10 * n10[FP_WY] + w01 * n01[FP_WY] + w11 * n11[FP_WY] - ab * gy;
        const PetscReal cp = c / phi, k = cpd * S * irsc;
        g->fx[p] -= k * (ux - cp * gx);
        g->fy[p] -= k * (uy - cp * gy);
      }
      if (AM) g->minv[p] = 1 / (ms * (m[p] + rf * phi * V * irsc));
    }
  }
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritFluidForces(GritFluid fl, GritDem *dem)
{
  const int   pf = fl->pressure_force, pd = fl->plate_drag, am = fl->added_mass;
  GritGrains *g  = &dem->gr;
  PetscFunctionBeginUser;
  PetscCall(PetscLogEventBegin(GritFluidLog.force, 0, 0, 0, 0));
  if (pf && !pd && !am) PetscCall(ForcesKernel(fl, g, 1, 0, 0));
  else if (pf && pd && !am) PetscCall(ForcesKernel(fl, g, 1, 1, 0));
  else if (pf && pd && am) PetscCall(ForcesKernel(fl, g, 1, 1, 1));
  else if (pf && !pd && am) PetscCall(ForcesKernel(fl, g, 1, 0, 1));
  else if (!pf && pd && !am) PetscCall(ForcesKernel(fl, g, 0, 1, 0));
  else if (!pf && pd && am) PetscCall(ForcesKernel(fl, g, 0, 1, 1));
  else if (!pf && !pd && am) PetscCall(ForcesKernel(fl, g, 0, 0, 1));
  PetscCall(PetscLogEventEnd(GritFluidLog.force, 0, 0, 0, 0));
  PetscFunctionReturn(PETSC_SUCCESS);
}
