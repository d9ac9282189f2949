/* Grid fields from the owned grains with the bilinear "halo" weights (thesis eq. 4.11), the
 * Carman-Kozeny permeability, and the right-hand side of the incompressible pressure.
 *
 * Node fields (GF_*), control area A (grid.h):
 *   phi2 = sum s S_p / A                   2-D solid fraction
 *   rs   = f3d phi2                        3-D solid fraction (f3d = 2/3)
 *   u    = sum s V_p v_p / sum s V_p       grain velocity (0 where no grain)
 *   kmu  = kappa/mu, kappa = a^2 (1-rs_c)^3 / (9 K rs_c^2), rs_c = clamp(rs, rs_min, rs_max)
 *   drs  = sum S_p v_p . grad s            rate of change of the deposited solid area
 *   a, drsa                                the same for the accelerations of the non-fluid forces (implicit coupling) */
#include "fluid_impl.h"
#include <math.h>

/* theta of the fitted theta-method: with it, a uniform plug (drag rate 1/tau, constant other
 * forces) relaxes over an interval Delta = r tau by exactly exp(-r): theta = (r - 1 + e^-r) /
 * (r (1 - e^-r)); 1/2 + r/12 for small r (second order), 1 for large r (L-stable) */
static inline PetscReal FittedTheta(PetscReal r)
{
  if (r < 1e-3) return 0.5 + r / 12 - r * r * r / 720;
  if (r > 40) return (r - 1) / r;
  return (r + expm1(-r)) / (-r * expm1(-r));
}

/* The node fields the deposition needs of the last ones (rs, kappa/mu) at a grain, bilinearly */
typedef struct {
  const PetscScalar *a, *sg; /* sg: the grains' mean velocity and non-fluid acceleration on the nodes (SG) */
  PetscInt           gxs, gys, gxm;
} Held;

/* IMP, FR, SG (compile-time constants at each call): the implicit coupling deposits, besides the
 * velocity v (the half-step velocity, the output's grain velocity), the end-of-interval velocity
 * w = s (v + theta Delta a) of each grain, a = F/m the acceleration of the non-fluid forces, theta
 * fitted to the drag time at the grain and s the plate-drag factor (docs/model.md, "Implicit
 * drag"), and the weight theta Delta s of the pressure response; both per grain, so that the
 * rate of change of the deposited solid area sums to zero over the grid (a node-wise factor
 * would not, and the pressure equation would lose its compatibility). With plate friction (FR)
 * the prediction is that of the friction limiter over the interval, linearised about the end
 * velocity with the last pressure: a grain whose speed the cap theta Delta F_cap/m would stop
 * stays at rest under that pressure and responds to its change (v_end = r (grad p_last - grad p)),
 * a sliding one loses theta Delta F_cap/m along its motion. With the sub-grid drag (SG, without
 * friction) the prediction is the drag's own: the grains' mean velocity u and mean acceleration
 * ab (the non-fluid forces plus the pressure force of the last solve, deposited and interpolated
 * as the drag does) over the interval, the velocity relative to u relaxed by E = exp(-Delta/tau)
 * and the force relative to the mean by theta (1 - E) tau, linearised about the last pressure
 * (the grain's own response r to its change). Without friction the grain term also carries the
 * flux of phi u (weight gs = 1/rs at the grain: f = f3d sum S v . grad s / rs), the node flux of
 * phi W is not used, and the coefficient is kappa/mu alone (docs/model.md, "Implicit drag"). The
 * explicit coupling deposits the predicted velocities vp. held: the fields of the last solve,
 * for tau and the last pressure gradient at the grain. */
static inline __attribute__((always_inline)) PetscErrorCode DepositKernel(GritFluid fl, const GritDem *dem, PetscReal Delta, const Held *held, PetscReal tot[3], const int IMP, const int FR, const int SG)
{
  const GritDomain *dom = fl->dom;
  const GritGrains *g   = &dem->gr;
  PetscScalar      *a;
  PetscReal         nf = 0; /* (w - w) summed over the grains: 0 unless a predicted velocity is Inf or NaN */
  PetscInt          gxs, gys, gxm, gym;
  const PetscReal   ihx = 1 / dom->hx, ihy = 1 / dom->hy, h = fl->h, rsmin = fl->rs_min, rsmax = fl->rs_max;
  const PetscReal   cpd = fl->plate_drag ? 12 * fl->mu / (fl->h * fl->h) : 0, rhof = fl->added_mass ? fl->rho_f : 0;
  const PetscReal  *x = g->re[GR_X], *y = g->re[GR_Y], *r = g->re[GR_R];
  const PetscReal  *vx = IMP ? g->re[GR_VX] : g->re[GR_VPX], *vy = IMP ? g->re[GR_VY] : g->re[GR_VPY];
  const PetscReal  *fx = g->fx, *fy = g->fy, *minv = g->minv, *fcap = g->fcap;
  PetscFunctionBeginUser;
  PetscCall(VecSet(fl->Gloc, 0));
  PetscCall(DMDAGetGhostCorners(fl->daf, &gxs, &gys, NULL, &gxm, &gym, NULL));
  PetscCall(VecGetArray(fl->Gloc, &a)); /* node (i, j) at a + GF_NF ((j - gys) gxm + i - gxs) */
  for (PetscInt p = 0; p < g->nown; p++) {
    PetscInt        i, j;
    PetscReal       tx, ty, wvx = vx[p], wvy = vy[p], rp = 0, gs = 1; /* gs: the weight of the grain's rate of change of the deposited area (1/rs at the grain when implicit) */
    const PetscReal S = PETSC_PI * r[p] * r[p], V = S * h;
    GritGridCell(x[p], y[p], ihx, ihy, dom->Mx, dom->My, &i, &j, &tx, &ty);
    PetscCheck(i >= gxs && i + 1 < gxs + gxm && j >= gys && j + 1 < gys + gym, PETSC_COMM_SELF, PETSC_ERR_PLIB, "Grain %" PetscInt_FMT " at (%g, %g) m is outside the ghosted grid of its rank", g->in[GI_ID][p], (double)x[p], (double)y[p]);
    if (IMP) { /* the drag times at the grain from the last fields */
      const PetscScalar *n00 = held->a + GF_NF * ((j - held->gys) * held->gxm + (i - held->gxs)), *n10 = n00 + GF_NF, *n01 = n00 + GF_NF * held->gxm, *n11 = n01 + GF_NF;
      const PetscReal    w00 = (1 - tx) * (1 - ty), w10 = tx * (1 - ty), w01 = (1 - tx) * ty, w11 = tx * ty;
      const PetscReal    rs  = w00 * n00[GF_RS] + w10 * n10[GF_RS] + w01 * n01[GF_RS] + w11 * n11[GF_RS];
      const PetscReal    kmu = w00 * n00[GF_KMU] + w10 * n10[GF_KMU] + w01 * n01[GF_KMU] + w11 * n11[GF_KMU];
      /* as the forces (forces.c) see them: 1/max(rs, rs_min) in the pressure force, the plate drag and the added mass */
      const PetscReal    rsf = PetscMax(rs, rsmin), phi = 1 - PetscMin(rs, rsmax);
      const PetscReal    rhoe = fl->mscale * (fl->rho_m + rhof * phi / rsf);
      const PetscReal    itau = 1 / (rhoe * kmu * rsf), ipd = cpd / (rsf * rhoe);
      const PetscReal    th = FittedTheta(Delta * (itau + ipd)), ad = th * Delta;
      if (!FR) gs = 1 / PetscMax(rs, 1e-2);
      PetscReal gx = 0, gy = 0; /* the last pressure gradient at the grain */
      if (FR || SG) {
        gx = ((n10[GF_P] - n00[GF_P]) * (1 - ty) + (n11[GF_P] - n01[GF_P]) * ty) * ihx;
        gy = ((n01[GF_P] - n00[GF_P]) * (1 - tx) + (n11[GF_P] - n10[GF_P]) * tx) * ihy;
      }
      if (SG) { /* the sub-grid drag relaxes the velocity relative to the grains' mean (ab with the pressure force of the last solve) over the interval */
        PetscReal       ux, uy, abx, aby;
        const PetscReal E = PetscExpReal(-Delta * itau), cl = -(V * minv[p]) / rsf, alx = cl * gx, aly = cl * gy; /* (alx, aly): the last pressure force's acceleration */
        const PetscReal cr = -th * expm1(-Delta * itau) / itau; /* the factor of the grain's own force relative to the mean */
        GritFluidSubgridMeanAt(held->sg, (j - held->gys) * held->gxm + (i - held->gxs), held->gxm, w00, w10, w01, w11, &ux, &uy, &abx, &aby);
        wvx = ux + ad * abx + E * (vx[p] - ux) + cr * (fx[p] * minv[p] + alx - abx) - ad * alx;
        wvy = uy + ad * aby + E * (vy[p] - uy) + cr * (fy[p] * minv[p] + aly - aby) - ad * aly;
      } else {
        wvx = vx[p] + ad * fx[p] * minv[p];
        wvy = vy[p] + ad * fy[p] * minv[p];
      }
      PetscBool stuck = PETSC_FALSE;
      if (FR) {
        const PetscReal c  = ad / (rhoe * rsf); /* the last pressure force over the interval, per unit gradient */
        const PetscReal ex = wvx - c * gx, ey = wvy - c * gy, e = PetscSqrtReal(ex * ex + ey * ey), dv = ad * fcap[p] * minv[p];
        if (e <= dv) stuck = PETSC_TRUE;
        else {
          wvx -= dv * ex / e;
          wvy -= dv * ey / e;
        }
      }
      {
        const PetscReal s = 1 / (1 + ad * ipd);
        wvx *= s;
        wvy *= s;
        /* v_end = w - r grad p: the pressure force and the plate drag of the Darcy fluid velocity over the interval */
        rp = ad * s * (1 / (rhoe * rsf) - kmu * ipd / phi);
        if (stuck) { /* at rest with the last pressure: v_end = r (grad p_last - grad p) */
          wvx = rp * gx;
          wvy = rp * gy;
        }
      }
    }
    {
      const PetscReal w[4]  = {(1 - tx) * (1 - ty), tx * (1 - ty), (1 - tx) * ty, tx * ty};
      /* gradients of the weights: the rate of change of the deposited area is sum S v . grad s */
      const PetscReal wx[4] = {-(1 - ty) * ihx, (1 - ty) * ihx, -ty * ihx, ty * ihx}, wy[4] = {-(1 - tx) * ihy, -tx * ihy, (1 - tx) * ihy, tx * ihy};
      PetscScalar    *na = a + GF_NF * ((j - gys) * gxm + (i - gxs)), *nb = na + GF_NF, *nc = na + GF_NF * gxm, *nd = nc + GF_NF;
      PetscScalar    *nn[4] = {na, nb, nc, nd}; /* a = (i, j), b = (i+1, j), c = (i, j+1), d = (i+1, j+1) */
      for (PetscInt k = 0; k < 4; k++) {
        PetscScalar *n = nn[k];
        n[GF_RS] += w[k] * S;  /* solid area, converted below */
        n[GF_KMU] += w[k] * V; /* weight of the velocity average, converted below */
        n[GF_UX] += w[k] * V * vx[p];
        n[GF_UY] += w[k] * V * vy[p];
        n[GF_DRS] += gs * S * (wx[k] * wvx + wy[k] * wvy);
        if (IMP) {
          n[GF_WX] += w[k] * V * wvx;
          n[GF_WY] += w[k] * V * wvy;
          n[GF_AB] += w[k] * V * rp;
        }
      }
      if (IMP) { /* the grain's element of the response operator, into the rows of its four nodes */
        const PetscReal fs = fl->f3d * S * rp * gs;
        PetscReal       M[4][4];
        for (PetscInt k = 0; k < 4; k++)
          for (PetscInt l = k; l < 4; l++) M[k][l] = M[l][k] = fs * (wx[k] * wx[l] + wy[k] * wy[l]);
        na[GF_GC] += M[0][0], na[GF_GE] += M[0][1], na[GF_GN] += M[0][2], na[GF_GNE] += M[0][3];
        nb[GF_GC] += M[1][1], nb[GF_GW] += M[1][0], nb[GF_GNW] += M[1][2], nb[GF_GN] += M[1][3];
        nc[GF_GC] += M[2][2], nc[GF_GE] += M[2][3], nc[GF_GS] += M[2][0], nc[GF_GSE] += M[2][1];
        nd[GF_GC] += M[3][3], nd[GF_GW] += M[3][2], nd[GF_GS] += M[3][1], nd[GF_GSW] += M[3][0];
      }
    }
    tot[0] += S;
    tot[1] += V * vx[p];
    tot[2] += V * vy[p];
    nf += (wvx - wvx) + (wvy - wvy);
  }
  PetscCall(VecRestoreArray(fl->Gloc, &a));
  if (PetscUnlikely(nf != 0)) { /* NaN or Inf somewhere: name the first grain whose velocity is not finite */
    PetscInt bad = -1;
    for (PetscInt p = 0; p < g->nown && bad < 0; p++)
      if (PetscIsInfOrNanReal(vx[p]) || PetscIsInfOrNanReal(vy[p])) bad = p;
    PetscCheck(bad < 0, PETSC_COMM_SELF, PETSC_ERR_FP, "Grain %" PetscInt_FMT " has a NaN or Inf velocity (%g, %g) m/s", g->in[GI_ID][bad], (double)vx[bad], (double)vy[bad]);
    SETERRQ(PETSC_COMM_SELF, PETSC_ERR_FP, "The coupling's predicted velocity of a grain is NaN or Inf (its velocity and forces were finite at the deposition)");
  }
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* Grid fields from the grains. Delta: the interval the next pressure acts (implicit coupling);
 * 0: the fields alone (explicit coupling; before an implicit deposition without fields of a
 * last solve, those from which its drag times come). */
PetscErrorCode GritFluidDeposit(GritFluid fl, const GritDem *dem, PetscReal Delta)
{
  const GritDomain *dom = fl->dom;
  PetscScalar    ***a;
  PetscInt          xs, ys, xm, ym;
  const PetscReal   hx = dom->hx, hy = dom->hy;
  const PetscBool   imp = (PetscBool)(fl->implicit && Delta > 0);
  PetscReal         tot[3] = {0, 0, 0};
  PetscFunctionBeginUser;
  PetscCall(PetscLogEventBegin(GritFluidLog.deposit, 0, 0, 0, 0));
  if (imp) {
    Held held;
    Vec  last;
    PetscCall(DMGetLocalVector(fl->daf, &last)); /* the fields of the last solve (Gloc is the deposit's sum) */
    PetscCall(VecCopy(fl->Gloc, last));
    PetscCall(DMDAGetGhostCorners(fl->daf, &held.gxs, &held.gys, NULL, &held.gxm, NULL, NULL));
    PetscCall(VecGetArrayRead(last, &held.a));
    const PetscBool fr = (PetscBool)(dem->pl.on && dem->mode == GRIT_DEM_RUN), sg = (PetscBool)(GritFluidSubgridOn(fl) && dem->mode == GRIT_DEM_RUN && !fr);
    held.sg = NULL;
    if (sg) {
      PetscCall(GritFluidSubgridMeansPressure(fl, &dem->gr));
      PetscCall(VecGetArrayRead(fl->Lsg, &held.sg));
    }
    if (fr) PetscCall(DepositKernel(fl, dem, Delta, &held, tot, 1, 1, 0));
    else if (sg) PetscCall(DepositKernel(fl, dem, Delta, &held, tot, 1, 0, 1));
    else PetscCall(DepositKernel(fl, dem, Delta, &held, tot, 1, 0, 0));
    if (sg) PetscCall(VecRestoreArrayRead(fl->Lsg, &held.sg));
    fl->grain_flux = (PetscBool)!fr;
    PetscCall(VecRestoreArrayRead(last, &held.a));
    PetscCall(DMRestoreLocalVector(fl->daf, &last));
  } else {
    PetscCall(DepositKernel(fl, dem, Delta, NULL, tot, 0, 0, 0));
    fl->grain_flux = PETSC_FALSE;
  }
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
        if (imp) {
          n[GF_WX] = V > 0 ? n[GF_WX] / V : 0;
          n[GF_WY] = V > 0 ? n[GF_WY] / V : 0;
          n[GF_AB] = V > 0 ? n[GF_AB] / V : 0;
        } else {
          n[GF_WX] = n[GF_UX];
          n[GF_WY] = n[GF_UY];
          n[GF_AB] = 0;
        }
        /* drag relaxation time of a grain here, rho_m kappa rho_s / mu, where grains are */
        if (rs > fl->rs_min) fl->tau_min = PetscMin(fl->tau_min, fl->mscale * fl->rho_m * PetscRealPart(n[GF_KMU]) * rsc);
      }
  }
  PetscCall(DMDAVecRestoreArrayDOF(fl->daf, fl->G, &a));
  PetscCallMPI(MPIU_Allreduce(MPI_IN_PLACE, fl->dep_grid, 3, MPIU_REAL, MPIU_SUM, dom->comm));
  PetscCallMPI(MPIU_Allreduce(MPI_IN_PLACE, &fl->tau_min, 1, MPIU_REAL, MPIU_MIN, dom->comm));
  PetscCall(PetscLogEventEnd(GritFluidLog.deposit, 0, 0, 0, 0));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* The Poisson coefficient: kappa/mu; with the implicit coupling plus phi AB, the response of the
 * flux of phi v_end through the faces (v_end = W - AB grad p, the node part of the right-hand
 * side), the response of its grain part (the rate of change of the deposited area) being the
 * grain operator G the pressure adds (GF_GC...; docs/model.md, "Implicit drag"). */
PetscErrorCode GritFluidCoefficient(GritFluid fl)
{
  PetscFunctionBeginUser;
  PetscCall(VecStrideGather(fl->G, GF_KMU, fl->kmu, INSERT_VALUES));
  if (fl->implicit && !fl->grain_flux) {
    const PetscScalar *a;
    PetscScalar       *c;
    PetscInt           n;
    PetscCall(VecGetLocalSize(fl->kmu, &n));
    PetscCall(VecGetArrayRead(fl->G, &a));
    PetscCall(VecGetArray(fl->kmu, &c));
    for (PetscInt k = 0; k < n; k++) c[k] += (1 - PetscRealPart(a[GF_NF * k + GF_RS])) * a[GF_NF * k + GF_AB];
    PetscCall(VecRestoreArray(fl->kmu, &c));
    PetscCall(VecRestoreArrayRead(fl->G, &a));
  }
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* Right-hand side f = -integral over the control volume of div u, written as div(phi u) -
 * d rho_s/dt (the same in the continuum, by solid continuity): the flux of phi u through the
 * faces (face value = mean of the two nodes, zero through the edges) minus the exact rate of
 * change of the deposited solid fraction, f3d sum_p S_p v_p . grad s_i(x_p). A purely
 * node-based div u (face means of u) cannot see velocities alternating from node to node, so
 * grains arranged that way would fall without drag; the grain term sees them. The velocity is
 * the coupling's W (GF_WX/WY; the grain velocity with the explicit coupling). Reads the ghosted
 * fields Gloc. */
PetscErrorCode GritFluidPoissonRHS(GritFluid fl)
{
  const GritDomain *dom = fl->dom;
  PetscScalar    ***a, **f;
  PetscInt          xs, ys, xm, ym;
  const PetscInt    Mx = dom->Mx, My = dom->My;
  const PetscBool   imp = fl->grain_flux;
  PetscFunctionBeginUser;
  PetscCall(DMDAGetCorners(dom->da, &xs, &ys, NULL, &xm, &ym, NULL));
  PetscCall(DMDAVecGetArrayDOFRead(fl->daf, fl->Gloc, &a));
  PetscCall(DMDAVecGetArray(dom->da, fl->rhs, &f));
  for (PetscInt j = ys; j < ys + ym; j++)
    for (PetscInt i = xs; i < xs + xm; i++) {
      const PetscReal ly = dom->hy * GritEdgeFactor(j, My), lx = dom->hx * GritEdgeFactor(i, Mx);
      PetscReal       out = 0;
      if (imp) { /* the grains' own term carries the flux of phi u too (weights 1/rs) */
        f[j][i] = fl->f3d * PetscRealPart(a[j][i][GF_DRS]);
        continue;
      }
#define PHIU(jj, ii, c) ((1 - PetscRealPart(a[jj][ii][GF_RS])) * PetscRealPart(a[jj][ii][c]))
      if (i < Mx - 1) out += 0.5 * (PHIU(j, i, GF_WX) + PHIU(j, i + 1, GF_WX)) * ly;
      if (i > 0) out -= 0.5 * (PHIU(j, i, GF_WX) + PHIU(j, i - 1, GF_WX)) * ly;
      if (j < My - 1) out += 0.5 * (PHIU(j, i, GF_WY) + PHIU(j + 1, i, GF_WY)) * lx;
      if (j > 0) out -= 0.5 * (PHIU(j, i, GF_WY) + PHIU(j - 1, i, GF_WY)) * lx;
#undef PHIU
      f[j][i] = -(out - fl->f3d * PetscRealPart(a[j][i][GF_DRS]));
    }
  PetscCall(DMDAVecRestoreArray(dom->da, fl->rhs, &f));
  PetscCall(DMDAVecRestoreArrayDOFRead(fl->daf, fl->Gloc, &a));
  PetscFunctionReturn(PETSC_SUCCESS);
}
