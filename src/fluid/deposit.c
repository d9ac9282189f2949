/* Grid fields from the owned grains with the bilinear "halo" weights (thesis eq. 4.11), the
 * Carman-Kozeny permeability, and the right-hand side of the incompressible pressure.
 *
 * Node fields (GF_*), control area A (grid.h):
 *   phi2 = sum s S_p / A                   2-D solid fraction
 *   rs   = f3d phi2                        3-D solid fraction (f3d = 2/3)
 *   u    = sum s V_p v_p / sum s V_p       grain velocity (0 where no grain)
 *   kmu  = kappa/mu, kappa = a^2 (1-rs_c)^3 / (9 K rs_c^2), rs_c = clamp(rs, rs_min, rs_max)
 *   drs  = sum S_p v_p . grad s            rate of change of the deposited solid area */
#include "fluid_impl.h"

PetscErrorCode GritFluidDeposit(GritFluid fl, const GritDem *dem)
{
  const GritDomain *dom = fl->dom;
  const GritGrains *g   = &dem->gr;
  PetscScalar    ***a;
  PetscInt          gxs, gys, gxm, gym, xs, ys, xm, ym;
  const PetscReal   hx = dom->hx, hy = dom->hy, ihx = 1 / hx, ihy = 1 / hy, h = fl->h;
  const PetscReal  *x = g->re[GR_X], *y = g->re[GR_Y], *vx = g->re[GR_VPX], *vy = g->re[GR_VPY], *r = g->re[GR_R];
  PetscReal         tot[3] = {0, 0, 0};
  PetscFunctionBeginUser;
  PetscCall(PetscLogEventBegin(GritFluidLog.deposit, 0, 0, 0, 0));
  PetscCall(VecSet(fl->Gloc, 0));
  PetscCall(DMDAGetGhostCorners(fl->daf, &gxs, &gys, NULL, &gxm, &gym, NULL));
  PetscCall(DMDAVecGetArrayDOF(fl->daf, fl->Gloc, &a));
  for (PetscInt p = 0; p < g->nown; p++) {
    PetscInt        i, j;
    PetscReal       tx, ty;
    const PetscReal S = PETSC_PI * r[p] * r[p], V = S * h;
    GritGridCell(x[p], y[p], ihx, ihy, dom->Mx, dom->My, &i, &j, &tx, &ty);
    PetscCheck(i >= gxs && i + 1 < gxs + gxm && j >= gys && j + 1 < gys + gym, PETSC_COMM_SELF, PETSC_ERR_PLIB, "Grain %" PetscInt_FMT " at (%g, %g) m is outside the ghosted grid of its rank", g->in[GI_ID][p], (double)x[p], (double)y[p]);
    {
      const PetscReal w[4]  = {(1 - tx) * (1 - ty), tx * (1 - ty), (1 - tx) * ty, tx * ty};
      /* gradients of the weights: the rate of change of the deposited area is sum S v . grad s */
      const PetscReal wx[4] = {-(1 - ty) * ihx, (1 - ty) * ihx, -ty * ihx, ty * ihx}, wy[4] = {-(1 - tx) * ihy, -tx * ihy, (1 - tx) * ihy, tx * ihy};
      const PetscInt  ii[4] = {i, i + 1, i, i + 1}, jj[4] = {j, j, j + 1, j + 1};
      for (PetscInt k = 0; k < 4; k++) {
        PetscScalar *n = a[jj[k]][ii[k]];
        n[GF_RS] += w[k] * S;  /* solid area, converted below */
        n[GF_KMU] += w[k] * V; /* weight of the velocity average, converted below */
        n[GF_UX] += w[k] * V * vx[p];
        n[GF_UY] += w[k] * V * vy[p];
        n[GF_DRS] += S * (wx[k] * vx[p] + wy[k] * vy[p]);
      }
    }
    tot[0] += S;
    tot[1] += V * vx[p];
    tot[2] += V * vy[p];
    PetscCheck(!PetscIsInfOrNanReal(vx[p]) && !PetscIsInfOrNanReal(vy[p]), PETSC_COMM_SELF, PETSC_ERR_FP, "Grain %" PetscInt_FMT " has a NaN or Inf velocity (%g, %g) m/s", g->in[GI_ID][p], (double)vx[p], (double)vy[p]);
  }
  PetscCall(DMDAVecRestoreArrayDOF(fl->daf, fl->Gloc, &a));
  PetscCall(VecSet(fl->G, 0));
  PetscCall(DMLocalToGlobal(fl->daf, fl->Gloc, ADD_VALUES, fl->G));
  PetscCallMPI(MPIU_Allreduce(tot, fl->dep_grains, 3, MPIU_REAL, MPIU_SUM, dom->comm));
  /* sums -> fields on the owned nodes */
  PetscCall(DMDAGetCorners(fl->daf, &xs, &ys, NULL, &xm, &ym, NULL));
  PetscCall(DMDAVecGetArrayDOF(fl->daf, fl->G, &a));
  fl->dep_grid[0] = fl->dep_grid[1] = fl->dep_grid[2] = 0;
  fl->tau_min     = PETSC_MAX_REAL;
  {
    const PetscReal a2 = fl->a_perm * fl->a_perm / (9 * fl->K_cc * fl->mu);
    for (PetscInt j = ys; j < ys + ym; j++)
      for (PetscInt i = xs; i < xs + xm; i++) {
        PetscScalar    *n    = a[j][i];
        const PetscReal area = GritControlArea(hx, hy, i, j, dom->Mx, dom->My);
        const PetscReal phi2 = PetscRealPart(n[GF_RS]) / area, rs = fl->f3d * phi2;
        const PetscReal rsc  = PetscMin(PetscMax(rs, fl->rs_min), fl->rs_max);
        const PetscReal V    = PetscRealPart(n[GF_KMU]);
        fl->dep_grid[0] += PetscRealPart(n[GF_RS]);
        fl->dep_grid[1] += PetscRealPart(n[GF_UX]);
        fl->dep_grid[2] += PetscRealPart(n[GF_UY]);
        n[GF_PHI2] = phi2;
        n[GF_RS]   = rs;
        n[GF_UX]   = V > 0 ? n[GF_UX] / V : 0;
        n[GF_UY]   = V > 0 ? n[GF_UY] / V : 0;
        n[GF_KMU]  = a2 * PetscPowRealInt(1 - rsc, 3) / (rsc * rsc);
        /* drag relaxation time of a grain here, rho_m kappa rho_s / mu, where grains are */
        if (rs > fl->rs_min) fl->tau_min = PetscMin(fl->tau_min, fl->rho_m * PetscRealPart(n[GF_KMU]) * rsc);
      }
  }
  PetscCall(DMDAVecRestoreArrayDOF(fl->daf, fl->G, &a));
  PetscCallMPI(MPIU_Allreduce(MPI_IN_PLACE, fl->dep_grid, 3, MPIU_REAL, MPIU_SUM, dom->comm));
  PetscCallMPI(MPIU_Allreduce(MPI_IN_PLACE, &fl->tau_min, 1, MPIU_REAL, MPIU_MIN, dom->comm));
  PetscCall(PetscLogEventEnd(GritFluidLog.deposit, 0, 0, 0, 0));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* Right-hand side f = -integral over the control volume of div u, written as div(phi u) -
 * d rho_s/dt (the same in the continuum, by solid continuity): the flux of phi u through the
 * faces (face value = mean of the two nodes, zero through the edges) minus the exact rate of
 * change of the deposited solid fraction, f3d sum_p S_p v_p . grad s_i(x_p). A purely
 * node-based div u (face means of u) cannot see velocities alternating from node to node, so
 * grains arranged that way would fall without drag; the grain term sees them. Reads the
 * ghosted fields Gloc. */
PetscErrorCode GritFluidPoissonRHS(GritFluid fl)
{
  const GritDomain *dom = fl->dom;
  PetscScalar    ***a, **f;
  PetscInt          xs, ys, xm, ym;
  const PetscInt    Mx = dom->Mx, My = dom->My;
  PetscFunctionBeginUser;
  PetscCall(DMDAGetCorners(dom->da, &xs, &ys, NULL, &xm, &ym, NULL));
  PetscCall(DMDAVecGetArrayDOFRead(fl->daf, fl->Gloc, &a));
  PetscCall(DMDAVecGetArray(dom->da, fl->rhs, &f));
  for (PetscInt j = ys; j < ys + ym; j++)
    for (PetscInt i = xs; i < xs + xm; i++) {
      const PetscReal ly = dom->hy * GritEdgeFactor(j, My), lx = dom->hx * GritEdgeFactor(i, Mx);
      PetscReal       out = 0;
#define PHIU(jj, ii, c) ((1 - PetscRealPart(a[jj][ii][GF_RS])) * PetscRealPart(a[jj][ii][c]))
      if (i < Mx - 1) out += 0.5 * (PHIU(j, i, GF_UX) + PHIU(j, i + 1, GF_UX)) * ly;
      if (i > 0) out -= 0.5 * (PHIU(j, i, GF_UX) + PHIU(j, i - 1, GF_UX)) * ly;
      if (j < My - 1) out += 0.5 * (PHIU(j, i, GF_UY) + PHIU(j + 1, i, GF_UY)) * lx;
      if (j > 0) out -= 0.5 * (PHIU(j, i, GF_UY) + PHIU(j - 1, i, GF_UY)) * lx;
#undef PHIU
      f[j][i] = -(out - fl->f3d * PetscRealPart(a[j][i][GF_DRS]));
    }
  PetscCall(DMDAVecRestoreArray(dom->da, fl->rhs, &f));
  PetscCall(DMDAVecRestoreArrayDOFRead(fl->daf, fl->Gloc, &a));
  PetscFunctionReturn(PETSC_SUCCESS);
}
