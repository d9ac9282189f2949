/* The fluid forces on the owned grains, interpolated from the held fields with the bilinear
 * weights of the deposition, added to fx, fy (model.md section 2, thesis eq. 4.8):
 *   pressure force       -V_p grad p / rs_c
 *   fluid-plate drag     -12 mu v_f / h per unit plate area, v_f = u - (kappa/mu) grad p / phi
 *                        (u: the grain velocity field at the end of the solve interval, GF_WX - GF_AB grad p)
 *   added mass           m + rho_f phi V_p / rs_c (the inverse inertial mass minv)
 * PF/PD/AM are compile-time constants at each call: no option branch in the grain loop. */
#include "fluid_impl.h"

static inline __attribute__((always_inline)) PetscErrorCode ForcesKernel(GritFluid fl, GritGrains *g, const int PF, const int PD, const int AM)
{
  const GritDomain  *dom = fl->dom;
  const PetscScalar *a;
  PetscInt           gxs, gys, gxm;
  const PetscReal    ihx = 1 / dom->hx, ihy = 1 / dom->hy, h = fl->h, rf = fl->rho_f, cpd = 12 * fl->mu / h, rsmin = fl->rs_min, rsmax = fl->rs_max, ms = fl->mscale;
  const PetscReal   *x = g->re[GR_X], *y = g->re[GR_Y], *r = g->re[GR_R], *m = g->re[GR_M];
  PetscFunctionBeginUser;
  PetscCall(DMDAGetGhostCorners(fl->daf, &gxs, &gys, NULL, &gxm, NULL, NULL));
  PetscCall(VecGetArrayRead(fl->Gloc, &a));
  for (PetscInt p = 0; p < g->nown; p++) {
    PetscInt  i, j;
    PetscReal tx, ty;
    GritGridCell(x[p], y[p], ihx, ihy, dom->Mx, dom->My, &i, &j, &tx, &ty);
    {
      /* flat index of node (i, j) in the ghosted local array, GF_NF values per node */
      const PetscScalar *n00 = a + GF_NF * ((j - gys) * gxm + (i - gxs)), *n10 = n00 + GF_NF, *n01 = n00 + GF_NF * gxm, *n11 = n01 + GF_NF;
      const PetscReal    w00 = (1 - tx) * (1 - ty), w10 = tx * (1 - ty), w01 = (1 - tx) * ty, w11 = tx * ty;
      const PetscReal    rs  = w00 * n00[GF_RS] + w10 * n10[GF_RS] + w01 * n01[GF_RS] + w11 * n11[GF_RS];
      const PetscReal    irsc = 1 / PetscMax(rs, rsmin), phi = 1 - PetscMin(rs, rsmax);
      const PetscReal    gx  = ((n10[GF_P] - n00[GF_P]) * (1 - ty) + (n11[GF_P] - n01[GF_P]) * ty) * ihx;
      const PetscReal    gy  = ((n01[GF_P] - n00[GF_P]) * (1 - tx) + (n11[GF_P] - n10[GF_P]) * tx) * ihy;
      const PetscReal    S = PETSC_PI * r[p] * r[p], V = S * h;
      if (PF) {
        g->fx[p] -= V * gx * irsc;
        g->fy[p] -= V * gy * irsc;
      }
      if (PD) { /* fluid velocity from Darcy: v_f = u - (kappa/mu) grad p / phi, u the grain velocity
                   field: with the implicit coupling its value at the end of the interval, W - AB grad p */
        const PetscReal c  = w00 * n00[GF_KMU] + w10 * n10[GF_KMU] + w01 * n01[GF_KMU] + w11 * n11[GF_KMU];
        const PetscReal ab = w00 * n00[GF_AB] + w10 * n10[GF_AB] + w01 * n01[GF_AB] + w11 * n11[GF_AB];
        const PetscReal ux = w00 * n00[GF_WX] + w10 * n10[GF_WX] + w01 * n01[GF_WX] + w11 * n11[GF_WX] - ab * gx;
        const PetscReal uy = w00 * n00[GF_WY] + w10 * n10[GF_WY] + w01 * n01[GF_WY] + w11 * n11[GF_WY] - ab * gy;
        const PetscReal cp = c / phi, k = cpd * S * irsc;
        g->fx[p] -= k * (ux - cp * gx);
        g->fy[p] -= k * (uy - cp * gy);
      }
      if (AM) g->minv[p] = 1 / (ms * (m[p] + rf * phi * V * irsc));
    }
  }
  PetscCall(VecRestoreArrayRead(fl->Gloc, &a));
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
