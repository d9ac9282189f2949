/* Darcy coupling (-fluid_, -plate_): grid fields from grains with the bilinear
 * "halo" weights (thesis eq. 4.11), Carman-Kozeny permeability, the
 * incompressible pressure, and the fluid forces back on the grains with the
 * same weights.
 *
 * Node fields (GF_*), node-centred, control area A = hx hy (1/2 on an edge,
 * 1/4 in a corner):
 *   phi2 = sum s S_p / A                   2-D solid fraction
 *   rs   = f3d phi2                        3-D solid fraction (f3d = 2/3)
 *   u    = sum s V_p v_p / sum s V_p       grain velocity (0 where no grain)
 *   c    = kappa/mu, kappa = a^2 (1-rs_c)^3 / (9 K rs_c^2), rs_c = clamp(rs, rs_min, rs_max)
 * Pressure (p above hydrostatic): div(c grad p) = div u, no flux on the edges.
 * Compressible (finite bulk modulus K_T, -fluid_bulk_modulus): the full equation of
 * model.md section 4 with PETSc TS, src/compress.c.
 * Force on grain p: -V_p grad p / rs_c  (+ fluid-plate drag, added mass). */
#include "grit.h"
#include "pressure.h"
#include "compress.h"
#include <petscviewerhdf5.h>

PetscErrorCode GritPlateSetFromOptions(GritPlate *pl, MPI_Comm comm)
{
  PetscFunctionBeginUser;
  pl->gamma  = 0;
  pl->lambda = 0.5;
  PetscOptionsBegin(comm, "plate_", "Grain-plate friction (Janssen)", "grit");
  PetscCall(PetscOptionsReal("-friction", "Coulomb friction coefficient grain-glass gamma (-); 0: off", "", pl->gamma, &pl->gamma, NULL));
  PetscCall(PetscOptionsReal("-janssen", "Janssen ratio lambda of plate-normal to in-plane granular stress (-)", "", pl->lambda, &pl->lambda, NULL));
  PetscOptionsEnd();
  PetscCheck(pl->gamma >= 0 && pl->gamma <= 2, comm, PETSC_ERR_ARG_OUTOFRANGE, "Option -plate_friction = %g is out of range: allowed [0, 2]", (double)pl->gamma);
  PetscCheck(pl->lambda > 0 && pl->lambda <= 2, comm, PETSC_ERR_ARG_OUTOFRANGE, "Option -plate_janssen = %g is out of range: allowed (0, 2]", (double)pl->lambda);
  pl->on = (PetscBool)(pl->gamma > 0);
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritFluidSetFromOptions(GritFluid *fl, const GritParams *par, MPI_Comm comm)
{
  const char *models[] = {"none", "darcy", "GritFluidModel", "GRIT_FLUID_", NULL};
  PetscInt    model    = 0;
  PetscFunctionBeginUser;
  fl->mu             = 1.82e-5;
  fl->K_cc           = 5;
  fl->rs_min         = 0.15;
  fl->rs_max         = 0.9;
  fl->f3d            = 2.0 / 3.0;
  fl->a_perm         = 0.5 * par->d;
  fl->pressure_force = PETSC_TRUE;
  fl->added_mass     = PETSC_FALSE;
  fl->plate_drag     = PETSC_FALSE;
  fl->solve_every    = 1;
  fl->tau_frac       = 1.0;
  fl->K_T            = PETSC_INFINITY;
  PetscOptionsBegin(comm, "fluid_", "Fluid model (Darcy)", "grit");
  PetscCall(PetscOptionsEList("-model", "Fluid model: none (dry, buoyancy only) or darcy (incompressible Darcy pressure)", "", models, 2, models[0], &model, NULL));
  PetscCall(PetscOptionsReal("-viscosity", "Dynamic viscosity mu (Pa s)", "", fl->mu, &fl->mu, NULL));
  PetscCall(PetscOptionsReal("-carman_kozeny", "Carman-Kozeny constant K (-)", "", fl->K_cc, &fl->K_cc, NULL));
  PetscCall(PetscOptionsReal("-solid_fraction_min", "Lower cut-off of the 3-D solid fraction in kappa and in the drag per grain (-)", "", fl->rs_min, &fl->rs_min, NULL));
  PetscCall(PetscOptionsReal("-solid_fraction_max", "Upper cut-off of the 3-D solid fraction in kappa (-)", "", fl->rs_max, &fl->rs_max, NULL));
  PetscCall(PetscOptionsReal("-factor_3d", "2-D to 3-D solid fraction factor (-)", "", fl->f3d, &fl->f3d, NULL));
  PetscCall(PetscOptionsReal("-permeability_radius", "Grain radius a in Carman-Kozeny (m)", "", fl->a_perm, &fl->a_perm, NULL));
  PetscCall(PetscOptionsBool("-pressure_force", "Pressure force -V grad p / rho_s on grains (-)", "", fl->pressure_force, &fl->pressure_force, NULL));
  PetscCall(PetscOptionsBool("-added_mass", "Fluid-coated grain mass m + rho_f phi V / rho_s (-)", "", fl->added_mass, &fl->added_mass, NULL));
  PetscCall(PetscOptionsBool("-plate_drag", "Fluid-plate friction 12 mu v_f / h per unit plate area (-)", "", fl->plate_drag, &fl->plate_drag, NULL));
  PetscCall(PetscOptionsInt("-solve_every", "Largest number of grain steps between pressure solves (-)", "", fl->solve_every, &fl->solve_every, NULL));
  {
    char      kbuf[64] = "inf";
    PetscBool set, isinf;
    PetscCall(PetscOptionsString("-bulk_modulus", "Fluid bulk modulus K_T = 1/beta_T (Pa): a number (ideal gas: the ambient pressure, 101325 for air) or inf (incompressible: Poisson solver, no TS)", "", kbuf, kbuf, sizeof(kbuf), &set));
    PetscCall(PetscStrcasecmp(kbuf, "inf", &isinf));
    if (!isinf) PetscCall(PetscStrcasecmp(kbuf, "infinity", &isinf));
    if (isinf) fl->K_T = PETSC_INFINITY;
    else {
      char *end;
      fl->K_T = strtod(kbuf, &end);
      PetscCheck(end != kbuf && *end == 0, comm, PETSC_ERR_ARG_WRONG, "Option -fluid_bulk_modulus = %s is not a number: allowed a value > 0 in Pa or inf", kbuf);
    }
  }
  PetscCall(PetscOptionsReal("-solve_tau_fraction", "Solve at least every this fraction of the smallest drag relaxation time rho_m kappa rho_s / mu (-)", "", fl->tau_frac, &fl->tau_frac, NULL));
  PetscOptionsEnd();
  fl->on = (PetscBool)(model == 1);
  PetscCheck(fl->mu > 0, comm, PETSC_ERR_ARG_OUTOFRANGE, "Option -fluid_viscosity = %g is out of range: allowed > 0 Pa s", (double)fl->mu);
  PetscCheck(fl->K_cc > 0, comm, PETSC_ERR_ARG_OUTOFRANGE, "Option -fluid_carman_kozeny = %g is out of range: allowed > 0", (double)fl->K_cc);
  PetscCheck(fl->rs_min > 0 && fl->rs_min < fl->rs_max && fl->rs_max < 1, comm, PETSC_ERR_ARG_OUTOFRANGE, "Options -fluid_solid_fraction_min/max = %g/%g are out of range: allowed 0 < min < max < 1", (double)fl->rs_min, (double)fl->rs_max);
  PetscCheck(fl->f3d > 0 && fl->f3d <= 1, comm, PETSC_ERR_ARG_OUTOFRANGE, "Option -fluid_factor_3d = %g is out of range: allowed (0, 1]", (double)fl->f3d);
  PetscCheck(fl->a_perm > 0, comm, PETSC_ERR_ARG_OUTOFRANGE, "Option -fluid_permeability_radius = %g is out of range: allowed > 0 m", (double)fl->a_perm);
  PetscCheck(fl->solve_every >= 1, comm, PETSC_ERR_ARG_OUTOFRANGE, "Option -fluid_solve_every = %" PetscInt_FMT " is out of range: allowed >= 1", fl->solve_every);
  PetscCheck(fl->tau_frac > 0 && fl->tau_frac <= 2, comm, PETSC_ERR_ARG_OUTOFRANGE, "Option -fluid_solve_tau_fraction = %g is out of range: allowed (0, 2]", (double)fl->tau_frac);
  PetscCheck(fl->K_T > 0 && !PetscIsNanReal(fl->K_T), comm, PETSC_ERR_ARG_OUTOFRANGE, "Option -fluid_bulk_modulus = %g is out of range: allowed > 0 Pa or inf", (double)fl->K_T);
  if (fl->K_T >= 1e300) fl->K_T = PETSC_INFINITY;
  PetscCheck(!fl->added_mass || par->rho_f > 0, comm, PETSC_ERR_ARG_INCOMP, "-fluid_added_mass needs -fluid_density > 0");
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritFluidSetUp(GritFluid *fl, const GritDomain *dom)
{
  const PetscInt *lx, *ly;
  PetscFunctionBeginUser;
  if (!fl->on) PetscFunctionReturn(PETSC_SUCCESS);
  PetscCall(DMDAGetOwnershipRanges(dom->da, &lx, &ly, NULL));
  PetscCall(DMDACreate2d(dom->comm, DM_BOUNDARY_NONE, DM_BOUNDARY_NONE, DMDA_STENCIL_BOX, dom->Mx, dom->My, dom->px, dom->py, GF_NF, 1, lx, ly, &fl->daf));
  PetscCall(DMSetUp(fl->daf));
  PetscCall(DMCreateGlobalVector(fl->daf, &fl->G));
  PetscCall(DMCreateLocalVector(fl->daf, &fl->Gloc));
  PetscCall(DMCreateGlobalVector(dom->da, &fl->c));
  PetscCall(VecDuplicate(fl->c, &fl->rhs));
  PetscCall(VecDuplicate(fl->c, &fl->p));
  PetscCall(VecSet(fl->p, 0));
  PetscCall(PetscObjectSetName((PetscObject)fl->p, "pressure"));
  if (fl->K_T < PETSC_INFINITY) PetscCall(GritCompressCreate(fl->daf, dom->hx, dom->hy, fl->K_T, fl->rs_max, &fl->C));
  else PetscCall(GritPressureCreate(dom->da, dom->hx, dom->hy, &fl->P));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* Bilinear cell and weights of a point, clamped to the grid (ihx, ihy: inverse
 * spacings). A cast, not floor(): without SSE4.1 floor() is a library call. */
static inline void Cell(PetscReal x, PetscReal y, PetscReal ihx, PetscReal ihy, PetscInt Mx, PetscInt My, PetscInt *i, PetscInt *j, PetscReal *tx, PetscReal *ty)
{
  PetscReal fx = x * ihx, fy = y * ihy;
  PetscInt  a, b;
  fx  = fx < 0 ? 0 : fx;
  fy  = fy < 0 ? 0 : fy;
  a   = (PetscInt)fx;
  b   = (PetscInt)fy;
  a   = a > Mx - 2 ? Mx - 2 : a;
  b   = b > My - 2 ? My - 2 : b;
  fx -= a;
  fy -= b;
  *tx = fx > 1 ? 1 : fx;
  *ty = fy > 1 ? 1 : fy;
  *i  = a;
  *j  = b;
}

/* Grid fields from the owned grains (positions x, velocities vp). */
PetscErrorCode GritFluidDeposit(GritFluid *fl, const GritDomain *dom, const GritParams *par, const GritGrains *g)
{
  PetscScalar   ***a;
  PetscInt         gxs, gys, gxm, gym, xs, ys, xm, ym;
  const PetscReal  hx = dom->hx, hy = dom->hy, ihx = 1 / hx, ihy = 1 / hy, h = par->h;
  const PetscReal *x = g->re[GR_X], *y = g->re[GR_Y], *vx = g->re[GR_VPX], *vy = g->re[GR_VPY], *r = g->re[GR_R];
  PetscReal        tot[3] = {0, 0, 0};
  PetscFunctionBeginUser;
  PetscCall(PetscLogEventBegin(GritLog.deposit, 0, 0, 0, 0));
  PetscCall(VecSet(fl->Gloc, 0));
  PetscCall(DMDAGetGhostCorners(fl->daf, &gxs, &gys, NULL, &gxm, &gym, NULL));
  PetscCall(DMDAVecGetArrayDOF(fl->daf, fl->Gloc, &a));
  for (PetscInt p = 0; p < g->nown; p++) {
    PetscInt        i, j;
    PetscReal       tx, ty;
    const PetscReal S = PETSC_PI * r[p] * r[p], V = S * h;
    Cell(x[p], y[p], ihx, ihy, dom->Mx, dom->My, &i, &j, &tx, &ty);
    PetscCheck(i >= gxs && i + 1 < gxs + gxm && j >= gys && j + 1 < gys + gym, PETSC_COMM_SELF, PETSC_ERR_PLIB, "Grain %" PetscInt_FMT " at (%g, %g) m is outside the ghosted grid of its rank", g->in[GI_ID][p], (double)x[p], (double)y[p]);
    {
      const PetscReal w[4]  = {(1 - tx) * (1 - ty), tx * (1 - ty), (1 - tx) * ty, tx * ty};
      /* gradients of the weights: the rate of change of the deposited area is sum S v . grad s */
      const PetscReal wx[4] = {-(1 - ty) * ihx, (1 - ty) * ihx, -ty * ihx, ty * ihx}, wy[4] = {-(1 - tx) * ihy, -tx * ihy, (1 - tx) * ihy, tx * ihy};
      const PetscInt  ii[4] = {i, i + 1, i, i + 1}, jj[4] = {j, j, j + 1, j + 1};
      for (PetscInt k = 0; k < 4; k++) {
        PetscScalar *n = a[jj[k]][ii[k]];
        n[GF_RS] += w[k] * S; /* solid area, converted below */
        n[GF_C] += w[k] * V;  /* weight of the velocity average */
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
        const PetscReal area = hx * hy * ((i == 0 || i == dom->Mx - 1) ? 0.5 : 1) * ((j == 0 || j == dom->My - 1) ? 0.5 : 1);
        const PetscReal phi2 = PetscRealPart(n[GF_RS]) / area, rs = fl->f3d * phi2;
        const PetscReal rsc  = PetscMin(PetscMax(rs, fl->rs_min), fl->rs_max);
        const PetscReal V    = PetscRealPart(n[GF_C]);
        fl->dep_grid[0] += PetscRealPart(n[GF_RS]);
        fl->dep_grid[1] += PetscRealPart(n[GF_UX]);
        fl->dep_grid[2] += PetscRealPart(n[GF_UY]);
        n[GF_PHI2] = phi2;
        n[GF_RS]   = rs;
        n[GF_UX]   = V > 0 ? n[GF_UX] / V : 0;
        n[GF_UY]   = V > 0 ? n[GF_UY] / V : 0;
        n[GF_C]    = a2 * PetscPowRealInt(1 - rsc, 3) / (rsc * rsc);
        /* drag relaxation time of a grain here, rho_m kappa rho_s / mu, where grains are */
        if (rs > fl->rs_min) fl->tau_min = PetscMin(fl->tau_min, par->rho_m * PetscRealPart(n[GF_C]) * rsc);
      }
  }
  PetscCall(DMDAVecRestoreArrayDOF(fl->daf, fl->G, &a));
  PetscCallMPI(MPIU_Allreduce(MPI_IN_PLACE, fl->dep_grid, 3, MPIU_REAL, MPIU_SUM, dom->comm));
  PetscCallMPI(MPIU_Allreduce(MPI_IN_PLACE, &fl->tau_min, 1, MPIU_REAL, MPIU_MIN, dom->comm));
  PetscCall(PetscLogEventEnd(GritLog.deposit, 0, 0, 0, 0));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* Right-hand side f = -integral over the control volume of div u, written as
 * div(phi u) - d rho_s/dt (the same in the continuum, by solid continuity):
 * the flux of phi u through the faces (face value = mean of the two nodes, zero
 * through the edges) minus the exact rate of change of the deposited solid
 * fraction, f3d sum_p S_p v_p . grad s_i(x_p). A purely node-based div u (face
 * means of u) cannot see velocities alternating from node to node, so grains
 * arranged that way would fall without drag; the grain term sees them.
 * Then the pressure solve, and ghosted fields for the interpolation. */
PetscErrorCode GritFluidSolve(GritFluid *fl, const GritDomain *dom, PetscReal t)
{
  PetscScalar ***a, **f;
  PetscInt       xs, ys, xm, ym;
  const PetscInt Mx = dom->Mx, My = dom->My;
  PetscFunctionBeginUser;
  PetscCall(DMGlobalToLocal(fl->daf, fl->G, INSERT_VALUES, fl->Gloc));
  if (fl->C) { /* compressible: advance the TS from the last solve to t */
    PetscCall(PetscLogEventBegin(GritLog.pressure, 0, 0, 0, 0));
    if (!fl->nsolves) {
      PetscCall(GritCompressInitialize(fl->C, fl->Gloc, t, fl->p));
      PetscCall(GritCompressFluidMass(fl->C, &fl->mass0));
    } else PetscCall(GritCompressStep(fl->C, fl->Gloc, t, fl->p));
    PetscCall(PetscLogEventEnd(GritLog.pressure, 0, 0, 0, 0));
    PetscCall(GritCompressGetStats(fl->C, NULL, NULL, &fl->kspits));
    fl->nsolves++;
    PetscCall(VecStrideScatter(fl->p, GF_P, fl->G, INSERT_VALUES));
    PetscCall(DMGlobalToLocal(fl->daf, fl->G, INSERT_VALUES, fl->Gloc));
    PetscFunctionReturn(PETSC_SUCCESS);
  }
  PetscCall(VecStrideGather(fl->G, GF_C, fl->c, INSERT_VALUES));
  PetscCall(DMDAGetCorners(dom->da, &xs, &ys, NULL, &xm, &ym, NULL));
  PetscCall(DMDAVecGetArrayDOFRead(fl->daf, fl->Gloc, &a));
  PetscCall(DMDAVecGetArray(dom->da, fl->rhs, &f));
  for (PetscInt j = ys; j < ys + ym; j++)
    for (PetscInt i = xs; i < xs + xm; i++) {
      const PetscReal ly = dom->hy * ((j == 0 || j == My - 1) ? 0.5 : 1), lx = dom->hx * ((i == 0 || i == Mx - 1) ? 0.5 : 1);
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
  PetscCall(PetscLogEventBegin(GritLog.pressure, 0, 0, 0, 0));
  PetscCall(GritPressureSetCoefficient(fl->P, fl->c));
  PetscCall(GritPressureSolve(fl->P, fl->rhs, fl->p));
  PetscCall(PetscLogEventEnd(GritLog.pressure, 0, 0, 0, 0));
  {
    PetscInt its;
    PetscCall(GritPressureGetStats(fl->P, &its, NULL, NULL));
    fl->kspits += its;
  }
  fl->nsolves++;
  PetscCall(VecStrideScatter(fl->p, GF_P, fl->G, INSERT_VALUES));
  PetscCall(DMGlobalToLocal(fl->daf, fl->G, INSERT_VALUES, fl->Gloc));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* Fluid forces on the owned grains from the held fields, added to fx, fy; and
 * the inverse inertial mass. PF/PD/AM are compile-time constants at each call. */
static inline __attribute__((always_inline)) PetscErrorCode ForcesKernel(GritFluid *fl, const GritDomain *dom, const GritParams *par, GritGrains *g, const int PF, const int PD, const int AM)
{
  const PetscScalar *a;
  PetscInt           gxs, gys, gxm;
  const PetscReal    ihx = 1 / dom->hx, ihy = 1 / dom->hy, h = par->h, rf = par->rho_f, cpd = 12 * fl->mu / h, rsmin = fl->rs_min, rsmax = fl->rs_max;
  const PetscReal   *x = g->re[GR_X], *y = g->re[GR_Y], *r = g->re[GR_R], *m = g->re[GR_M];
  PetscFunctionBeginUser;
  PetscCall(DMDAGetGhostCorners(fl->daf, &gxs, &gys, NULL, &gxm, NULL, NULL));
  PetscCall(VecGetArrayRead(fl->Gloc, &a));
  for (PetscInt p = 0; p < g->nown; p++) {
    PetscInt  i, j;
    PetscReal tx, ty;
    Cell(x[p], y[p], ihx, ihy, dom->Mx, dom->My, &i, &j, &tx, &ty);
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
      if (PD) { /* fluid velocity from Darcy: v_f = u - (kappa/mu) grad p / phi */
        const PetscReal c  = w00 * n00[GF_C] + w10 * n10[GF_C] + w01 * n01[GF_C] + w11 * n11[GF_C];
        const PetscReal ux = w00 * n00[GF_UX] + w10 * n10[GF_UX] + w01 * n01[GF_UX] + w11 * n11[GF_UX];
        const PetscReal uy = w00 * n00[GF_UY] + w10 * n10[GF_UY] + w01 * n01[GF_UY] + w11 * n11[GF_UY];
        const PetscReal cp = c / phi, k = cpd * S * irsc;
        g->fx[p] -= k * (ux - cp * gx);
        g->fy[p] -= k * (uy - cp * gy);
      }
      if (AM) g->minv[p] = 1 / (m[p] + rf * phi * V * irsc);
    }
  }
  PetscCall(VecRestoreArrayRead(fl->Gloc, &a));
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritFluidForces(GritFluid *fl, const GritDomain *dom, const GritParams *par, GritGrains *g)
{
  const int pf = fl->pressure_force, pd = fl->plate_drag, am = fl->added_mass;
  PetscFunctionBeginUser;
  PetscCall(PetscLogEventBegin(GritLog.fluidforce, 0, 0, 0, 0));
  if (pf && !pd && !am) PetscCall(ForcesKernel(fl, dom, par, g, 1, 0, 0));
  else if (pf && pd && !am) PetscCall(ForcesKernel(fl, dom, par, g, 1, 1, 0));
  else if (pf && pd && am) PetscCall(ForcesKernel(fl, dom, par, g, 1, 1, 1));
  else if (pf && !pd && am) PetscCall(ForcesKernel(fl, dom, par, g, 1, 0, 1));
  else if (!pf && pd && !am) PetscCall(ForcesKernel(fl, dom, par, g, 0, 1, 0));
  else if (!pf && pd && am) PetscCall(ForcesKernel(fl, dom, par, g, 0, 1, 1));
  else if (!pf && !pd && am) PetscCall(ForcesKernel(fl, dom, par, g, 0, 0, 1));
  PetscCall(PetscLogEventEnd(GritLog.fluidforce, 0, 0, 0, 0));
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritFluidMassDrift(GritFluid *fl, PetscReal *rel)
{
  PetscReal M;
  PetscFunctionBeginUser;
  *rel = 0;
  if (!fl->on || !fl->C || !fl->nsolves) PetscFunctionReturn(PETSC_SUCCESS);
  PetscCall(GritCompressFluidMass(fl->C, &M));
  *rel = (M - fl->mass0) / fl->mass0;
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritFluidView(const GritFluid *fl, PetscViewer v)
{
  PetscFunctionBeginUser;
  if (!fl->on) {
    PetscCall(PetscViewerASCIIPrintf(v, "Fluid: none (buoyancy only)\n"));
    PetscFunctionReturn(PETSC_SUCCESS);
  }
  PetscCall(PetscViewerASCIIPrintf(v, "Fluid: %s Darcy, mu %g Pa s, Carman-Kozeny K %g, a %g m, rho_s clamped to [%g, %g], 3-D factor %g; pressure force %s, fluid-plate drag %s, added mass %s; solve at most every %" PetscInt_FMT " steps and every %g of the drag relaxation time\n", fl->C ? "compressible" : "incompressible", (double)fl->mu, (double)fl->K_cc,
                                   (double)fl->a_perm, (double)fl->rs_min, (double)fl->rs_max, (double)fl->f3d, fl->pressure_force ? "on" : "off", fl->plate_drag ? "on" : "off", fl->added_mass ? "on" : "off", fl->solve_every, (double)fl->tau_frac));
  if (fl->C) PetscCall(GritCompressView(fl->C, v));
  else PetscCall(GritPressureView(fl->P, v));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* Grid fields into an open snapshot: /fields/{solid_fraction, solid_fraction_2d, pressure, permeability_over_mu, grain_velocity} */
PetscErrorCode GritFluidWrite(GritFluid *fl, const GritDomain *dom, PetscViewer v)
{
  Vec       s, u;
  DM        da2;
  const double sp[2] = {(double)dom->hx, (double)dom->hy}, org[2] = {0, 0};
  const struct {
    const char *name;
    PetscInt    comp;
  } sc[] = {{"solid_fraction", GF_RS}, {"solid_fraction_2d", GF_PHI2}, {"pressure", GF_P}, {"permeability_over_mu", GF_C}, {"grain_velocity_x", GF_UX}, {"grain_velocity_y", GF_UY}};
  PetscFunctionBeginUser;
  if (!fl->on) PetscFunctionReturn(PETSC_SUCCESS);
  PetscCall(PetscViewerHDF5PushGroup(v, "/fields"));
  PetscCall(DMGetGlobalVector(dom->da, &s));
  for (size_t k = 0; k < sizeof(sc) / sizeof(sc[0]); k++) {
    PetscCall(VecStrideGather(fl->G, sc[k].comp, s, INSERT_VALUES));
    PetscCall(PetscObjectSetName((PetscObject)s, sc[k].name));
    PetscCall(VecView(s, v));
  }
  PetscCall(DMDACreateCompatibleDMDA(dom->da, 2, &da2));
  PetscCall(DMGetGlobalVector(da2, &u));
  PetscCall(VecStrideGather(fl->G, GF_UX, s, INSERT_VALUES));
  PetscCall(VecStrideScatter(s, 0, u, INSERT_VALUES));
  PetscCall(VecStrideGather(fl->G, GF_UY, s, INSERT_VALUES));
  PetscCall(VecStrideScatter(s, 1, u, INSERT_VALUES));
  PetscCall(PetscObjectSetName((PetscObject)u, "grain_velocity"));
  PetscCall(VecView(u, v));
  PetscCall(DMRestoreGlobalVector(da2, &u));
  PetscCall(DMDestroy(&da2));
  PetscCall(DMRestoreGlobalVector(dom->da, &s));
  { /* 2-vector attributes (PETSc writes only scalar ones): collective HDF5 calls */
    hid_t         fid, grp, spc, att;
    const hsize_t two = 2;
    const char   *names[2] = {"spacing", "origin"};
    const double *vals[2]  = {sp, org};
    PetscCall(PetscViewerHDF5GetFileId(v, &fid));
    grp = H5Gopen2(fid, "/fields", H5P_DEFAULT);
    spc = H5Screate_simple(1, &two, NULL);
    PetscCheck(grp >= 0 && spc >= 0, PETSC_COMM_SELF, PETSC_ERR_LIB, "HDF5 could not open /fields");
    for (int k = 0; k < 2; k++) {
      att = H5Acreate2(grp, names[k], H5T_NATIVE_DOUBLE, spc, H5P_DEFAULT, H5P_DEFAULT);
      PetscCheck(att >= 0 && H5Awrite(att, H5T_NATIVE_DOUBLE, vals[k]) >= 0 && H5Aclose(att) >= 0, PETSC_COMM_SELF, PETSC_ERR_LIB, "HDF5 could not write the attribute /fields/%s", names[k]);
    }
    PetscCheck(H5Sclose(spc) >= 0 && H5Gclose(grp) >= 0, PETSC_COMM_SELF, PETSC_ERR_LIB, "HDF5 error");
  }
  PetscCall(PetscViewerHDF5PopGroup(v));
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritFluidDestroy(GritFluid *fl)
{
  PetscFunctionBeginUser;
  if (!fl->on) PetscFunctionReturn(PETSC_SUCCESS);
  if (fl->P) PetscCall(GritPressureDestroy(&fl->P));
  PetscCall(GritCompressDestroy(&fl->C));
  PetscCall(VecDestroy(&fl->c));
  PetscCall(VecDestroy(&fl->rhs));
  PetscCall(VecDestroy(&fl->p));
  PetscCall(VecDestroy(&fl->G));
  PetscCall(VecDestroy(&fl->Gloc));
  PetscCall(DMDestroy(&fl->daf));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* The fluid state a checkpoint saves and a restart restores: the pressure (also
 * the warm start of the next solve), the node fields the forces are interpolated
 * from between solves, and the solve-interval and monitor counters. A new fluid
 * solver (e.g. the compressible TS) appends its Vecs and counters here; the
 * checkpoint and the NaN guard loop over this list. */
PetscErrorCode GritFluidGetState(GritFluid *fl, GritStateList *st)
{
  PetscFunctionBeginUser;
  PetscCall(PetscMemzero(st, sizeof(*st)));
  if (!fl->on) PetscFunctionReturn(PETSC_SUCCESS);
  st->vec[st->nvec] = fl->p; st->vname[st->nvec++] = "pressure";
  st->vec[st->nvec] = fl->G; st->vname[st->nvec++] = "node_fields";
  st->ival[st->nint] = &fl->next_solve; st->iname[st->nint++] = "next_solve";
  st->ival[st->nint] = &fl->interval; st->iname[st->nint++] = "interval";
  st->ival[st->nint] = &fl->nsolves; st->iname[st->nint++] = "nsolves";
  st->ival[st->nint] = &fl->kspits; st->iname[st->nint++] = "kspits";
  st->rval[st->nreal] = &fl->tau_min; st->rname[st->nreal++] = "tau_min";
  if (fl->C) { /* compressible: the TS state, its reference porosity and time, the mass at the start */
    Vec        w, ref;
    PetscReal *t, *mref;
    PetscCall(GritCompressGetState(fl->C, &w, &ref, &t, &mref));
    st->vec[st->nvec] = w; st->vname[st->nvec++] = "compress_state";
    st->vec[st->nvec] = ref; st->vname[st->nvec++] = "compress_porosity_reference";
    st->rval[st->nreal] = t; st->rname[st->nreal++] = "compress_time";
    st->rval[st->nreal] = mref; st->rname[st->nreal++] = "compress_mass_reference";
    st->rval[st->nreal] = &fl->mass0; st->rname[st->nreal++] = "fluid_mass0";
  }
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* Drop the solvers' history, so that the next solve behaves as the first one of a
 * run restarted here: a fresh pressure KSP (preconditioner built anew; the warm
 * start p is state and kept), ghosted fields refreshed from the global ones. A
 * time-stepping solver drops its history (e.g. BDF steps) here too. */
PetscErrorCode GritFluidResetHistory(GritFluid *fl)
{
  PetscFunctionBeginUser;
  if (!fl->on) PetscFunctionReturn(PETSC_SUCCESS);
  PetscCall(DMGlobalToLocal(fl->daf, fl->G, INSERT_VALUES, fl->Gloc));
  if (fl->P) PetscCall(GritPressureResetHistory(fl->P));
  /* compressible: a fresh TS from the state, with the fields of the last fluid step (G) */
  if (fl->C && fl->nsolves > 0) PetscCall(GritCompressResetHistory(fl->C, fl->Gloc));
  PetscFunctionReturn(PETSC_SUCCESS);
}
