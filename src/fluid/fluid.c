/* The Darcy coupling module (-fluid_): options, set-up, the coupled step (deposit and solve
 * when due, then the fluid forces), the fields of a snapshot, the guards' checks of the fields,
 * and the module's checkpoint state. The pressure is above its hydrostatic part; compressible
 * (finite -fluid_bulk_modulus) with PETSc TS (compress.c), else the Poisson problem (pressure.c). */
#include "fluid_impl.h"
#include <petscviewerhdf5.h>
#include <stddef.h>

static const char *const FluidModels[] = {"none", "darcy", NULL};
static const char *const Couplings[]   = {"auto", "implicit", "explicit", NULL};
static const char *const Subgrids[]    = {"auto", "on", "off", NULL};

#define F(m) offsetof(struct _n_GritFluid, m)
static const GritOption FluidOpts[] = {
  {"-model", GRIT_OPT_ENUM, F(model), 0, 0, NULL, 0, 0, 0, "-", "Fluid model: none (dry, buoyancy only) or darcy (Darcy pressure)", FluidModels, NULL},
  {"-density", GRIT_OPT_REAL, F(rho_f), 0, 0, NULL, 0, 0, GRIT_OPT_NOCHECK, "kg/m^3", "Fluid density rho_f; enters buoyancy (rho_m - rho_f) and the added mass", NULL, "[0, grain density) kg/m^3"},
  {"-viscosity", GRIT_OPT_REAL, F(mu), 0, 1.82e-5, NULL, 0, INFINITY, GRIT_OPT_LO_OPEN, "Pa s", "Dynamic viscosity mu", NULL, NULL},
  {"-carman_kozeny", GRIT_OPT_REAL, F(K_cc), 0, 5, NULL, 0, INFINITY, GRIT_OPT_LO_OPEN, "-", "Carman-Kozeny constant K", NULL, NULL},
  {"-solid_fraction_min", GRIT_OPT_REAL, F(rs_min), 0, 0.15, NULL, 0, 1, GRIT_OPT_NOCHECK, "-", "Lower cut-off of the 3-D solid fraction in kappa and in the drag per grain", NULL, "0 < min < max < 1"},
  {"-solid_fraction_max", GRIT_OPT_REAL, F(rs_max), 0, 0.9, NULL, 0, 1, GRIT_OPT_NOCHECK, "-", "Upper cut-off of the 3-D solid fraction in kappa", NULL, "0 < min < max < 1"},
  {"-factor_3d", GRIT_OPT_REAL, F(f3d), 0, 2.0 / 3.0, NULL, 0, 1, GRIT_OPT_LO_OPEN, "-", "2-D to 3-D solid fraction factor", NULL, NULL},
  {"-permeability_radius", GRIT_OPT_REAL, F(a_perm), 0, 0, "0 (d/2)", 0, INFINITY, 0, "m", "Grain radius a in Carman-Kozeny; 0: half the mean diameter", NULL, NULL},
  {"-pressure_force", GRIT_OPT_BOOL, F(pressure_force), 0, 1, NULL, 0, 0, 0, "-", "Pressure force -V grad p / rho_s on grains", NULL, NULL},
  {"-added_mass", GRIT_OPT_BOOL, F(added_mass), 0, 0, NULL, 0, 0, 0, "-", "Fluid-coated grain mass m + rho_f phi V / rho_s", NULL, "true or false (true needs -fluid_density > 0)"},
  {"-plate_drag", GRIT_OPT_BOOL, F(plate_drag), 0, 0, NULL, 0, 0, 0, "-", "Fluid-plate friction 12 mu v_f / h per unit plate area", NULL, NULL},
  {"-solve_every", GRIT_OPT_INT, F(solve_every), 0, 1, NULL, 1, INFINITY, 0, "steps", "Largest number of grain steps between pressure solves", NULL, NULL},
  {"-bulk_modulus", GRIT_OPT_REAL, F(K_T), 0, INFINITY, NULL, 0, INFINITY, GRIT_OPT_LO_OPEN | GRIT_OPT_INF, "Pa", "Fluid bulk modulus K_T = 1/beta_T: a number (ideal gas: the ambient pressure, 101325 for air) or inf (incompressible: Poisson solver, no TS)", NULL, NULL},
  {"-coupling", GRIT_OPT_ENUM, F(coupling), 0, 0, NULL, 0, 0, 0, "-", "Drag coupling: explicit (the pressure of the grain velocities at the solve, held; needs the interval below twice the drag time), implicit (the pressure of the grain velocities at the end of the solve interval; stable at any viscosity), auto (at each solve: explicit while the smallest drag time is at least dt, else implicit; explicit when compressible)", Couplings, "auto, implicit (incompressible only), explicit"},
  {"-solve_tol", GRIT_OPT_REAL, F(solve_tol), 0, 0, "0 (every -fluid_solve_every steps)", 0, 1, 0, "-", "Solve when the pressure is estimated to change by this fraction of its range since the last solve (from the change between the last two solves), within the other two limits; 0: every -fluid_solve_every steps, capped by the drag time", NULL, NULL},
  {"-extrapolate", GRIT_OPT_BOOL, F(extrapolate), 0, 0, NULL, 0, 0, 0, "-", "Between solves, extrapolate the pressure linearly in time from the last two solves (where the drag is not stiff) instead of holding it", NULL, NULL},
  {"-subgrid_drag", GRIT_OPT_ENUM, F(subgrid), 0, 0, NULL, 0, 0, 0, "-", "Drag of each grain's velocity relative to the grid's grain velocity at it, on the grain's drag time rho_m kappa rho_s / mu, integrated exactly over each half kick: the part of the Darcy drag the grid does not resolve (motions within a cell that leave the deposited fields unchanged); on, off, or auto (on with the implicit coupling, where the drag time is below dt)", Subgrids, "auto, on, off"},
  {"-hold_forces", GRIT_OPT_BOOL, F(hold), 0, 1, NULL, 0, 0, 0, "-", "Hold each grain's fluid force (pressure force, fluid-plate drag, added mass) between pressure solves and neighbour-list rebuilds instead of interpolating the held fields at every step: the grain's displacement between solves is what it neglects (docs/model.md, \"Held fluid forces\")", NULL, NULL},
  {"-solve_tau_fraction", GRIT_OPT_REAL, F(tau_frac), 0, 1, NULL, 0, 2, GRIT_OPT_LO_OPEN, "-", "Solve at least every this fraction of the smallest drag relaxation time rho_m kappa rho_s / mu (at least every step): the explicit coupling's stability limit is 2, the implicit coupling's accuracy needs it too (docs/model.md, \"Implicit drag\")", NULL, NULL},
};
#undef F
const GritOptionTable GritFluidOptions = {"fluid_", "Interstitial fluid (Darcy)", FluidOpts, GRIT_NOPTS(FluidOpts), NULL};

const GritField GritFluidFields[] = {
  {"solid_fraction", GF_RS, 1, "-"},       {"solid_fraction_2d", GF_PHI2, 1, "-"}, {"pressure", GF_P, 1, "Pa"},        {"permeability_over_mu", GF_KMU, 1, "m^2/(Pa s)"},
  {"grain_velocity_x", GF_UX, 1, "m/s"}, {"grain_velocity_y", GF_UY, 1, "m/s"}, {"grain_velocity", GF_UX, 2, "m/s"},
};
const PetscInt GritFluidNFields = (PetscInt)(sizeof(GritFluidFields) / sizeof(GritFluidFields[0]));

PetscErrorCode GritFluidCreate(MPI_Comm comm, GritFluid *fl)
{
  PetscFunctionBeginUser;
  PetscCall(GritFluidRegisterEvents());
  PetscCall(PetscNew(fl));
  (*fl)->comm = comm;
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritFluidSetFromOptions(GritFluid fl)
{
  MPI_Comm comm = fl->comm;
  PetscFunctionBeginUser;
  PetscCall(GritOptionsRead(comm, &GritFluidOptions, fl));
  fl->on = (PetscBool)(fl->model == 1);
  PetscCheck(fl->rs_min > 0 && fl->rs_min < fl->rs_max && fl->rs_max < 1, comm, PETSC_ERR_ARG_OUTOFRANGE, "Options -fluid_solid_fraction_min/max = %g/%g are out of range: allowed 0 < min < max < 1", (double)fl->rs_min, (double)fl->rs_max);
  PetscCheck(fl->rho_f >= 0, comm, PETSC_ERR_ARG_OUTOFRANGE, "Option -fluid_density = %g is out of range: allowed [0, grain density) kg/m^3", (double)fl->rho_f);
  PetscCheck(!fl->added_mass || fl->rho_f > 0, comm, PETSC_ERR_ARG_INCOMP, "-fluid_added_mass needs -fluid_density > 0");
  if (fl->K_T >= 1e300) fl->K_T = PETSC_INFINITY;
  PetscCheck(!(fl->coupling == GRIT_COUPLING_IMPLICIT && fl->K_T < PETSC_INFINITY), comm, PETSC_ERR_ARG_INCOMP, "Option -fluid_coupling implicit needs the incompressible pressure (-fluid_bulk_modulus inf); the compressible pressure couples explicitly (allowed: auto, explicit)");
  if (fl->K_T < PETSC_INFINITY && fl->coupling == GRIT_COUPLING_AUTO) fl->coupling = GRIT_COUPLING_EXPLICIT;
  fl->implicit = (PetscBool)(fl->coupling == GRIT_COUPLING_IMPLICIT);
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscBool GritFluidOn(GritFluid fl) { return fl->on; }
PetscReal GritFluidDensity(GritFluid fl) { return fl->rho_f; }

PetscErrorCode GritFluidSetUp(GritFluid fl, GritDem *dem)
{
  const GritDomain *dom = &dem->dom;
  const PetscInt   *lx, *ly;
  PetscFunctionBeginUser;
  fl->dom   = dom;
  fl->h     = dem->par.h;
  fl->rho_m  = dem->par.rho_m;
  fl->mscale = dem->par.mscale;
  if (fl->a_perm == 0) fl->a_perm = 0.5 * dem->par.d;
  PetscCheck(fl->on || dem->par.mscale == 1, dem->comm, PETSC_ERR_ARG_INCOMP, "Option -grain_mass_scale = %g needs a fluid whose drag makes the grains overdamped (-fluid_model darcy): without one it only slows their fall by that factor", (double)dem->par.mscale);
  if (!fl->on) PetscFunctionReturn(PETSC_SUCCESS);
  PetscCall(DMDAGetOwnershipRanges(dom->da, &lx, &ly, NULL));
  PetscCall(DMDACreate2d(dom->comm, DM_BOUNDARY_NONE, DM_BOUNDARY_NONE, DMDA_STENCIL_BOX, dom->Mx, dom->My, dom->px, dom->py, GF_NF, 1, lx, ly, &fl->daf));
  PetscCall(DMSetUp(fl->daf));
  PetscCall(DMCreateGlobalVector(fl->daf, &fl->G));
  PetscCall(DMCreateLocalVector(fl->daf, &fl->Gloc));
  {
    PetscInt nl;
    PetscCall(VecGetLocalSize(fl->Gloc, &nl));
    PetscCall(PetscCalloc1((nl / GF_NF) * GF_FP, &fl->fpack));
  }
  if (fl->subgrid != GRIT_SUBGRID_OFF) { /* the sub-grid drag's grain velocity and acceleration fields, deposited every step */
    PetscCall(DMDACreateCompatibleDMDA(fl->daf, SG_NF, &fl->dasg));
    PetscCall(DMCreateGlobalVector(fl->dasg, &fl->Gsg));
    PetscCall(DMCreateLocalVector(fl->dasg, &fl->Lsg));
  }
  PetscCall(DMCreateGlobalVector(dom->da, &fl->kmu));
  PetscCall(VecDuplicate(fl->kmu, &fl->rhs));
  PetscCall(VecDuplicate(fl->kmu, &fl->p));
  PetscCall(VecSet(fl->p, 0));
  PetscCall(VecDuplicate(fl->kmu, &fl->pprev));
  PetscCall(VecSet(fl->pprev, 0));
  PetscCall(PetscObjectSetName((PetscObject)fl->p, "pressure"));
  if (fl->K_T < PETSC_INFINITY) PetscCall(GritCompressCreate(fl->daf, dom->hx, dom->hy, fl->K_T, fl->rs_max, &fl->compress));
  else PetscCall(GritPressureCreate(dom->da, dom->hx, dom->hy, &fl->poisson));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* the pressure at time t from the deposited fields G; then the ghosted fields for the forces */
static PetscErrorCode Solve(GritFluid fl, PetscReal t)
{
  PetscFunctionBeginUser;
  PetscCall(VecCopy(fl->p, fl->pprev));
  PetscCall(GritFluidCoefficient(fl));
  PetscCall(DMGlobalToLocal(fl->daf, fl->G, INSERT_VALUES, fl->Gloc)); /* the deposited fields the solvers read (the forces' copy follows the solve) */
  if (fl->compress) { /* compressible: advance the TS from the last solve to t */
    PetscCall(PetscLogEventBegin(GritFluidLog.pressure, 0, 0, 0, 0));
    if (!fl->nsolves) {
      PetscCall(GritCompressInitialize(fl->compress, fl->Gloc, t, fl->p));
      PetscCall(GritCompressFluidMass(fl->compress, &fl->mass0));
    } else PetscCall(GritCompressStep(fl->compress, fl->Gloc, t, fl->p));
    PetscCall(PetscLogEventEnd(GritFluidLog.pressure, 0, 0, 0, 0));
    PetscCall(GritCompressGetStats(fl->compress, NULL, NULL, &fl->kspits));
  } else {
    PetscInt its;
    PetscCall(GritFluidPoissonRHS(fl));
    PetscCall(PetscLogEventBegin(GritFluidLog.pressure, 0, 0, 0, 0));
    if (fl->implicit) { /* the grains' response operator, rows GF_GC ... GF_GSW */
      static const PetscInt from[GF_NG] = {GF_GC, GF_GE, GF_GW, GF_GN, GF_GS, GF_GNE, GF_GNW, GF_GSE, GF_GSW}, to[GF_NG] = {0, 1, 2, 3, 4, 5, 6, 7, 8};
      Vec                   g;
      PetscCall(GritPressureGetCouplingVec(fl->poisson, &g));
      PetscCall(VecStrideSubSetGather(fl->G, GF_NG, from, to, g, INSERT_VALUES));
      PetscCall(GritPressureSetCoupledCoefficient(fl->poisson, fl->kmu, g));
    } else PetscCall(GritPressureSetCoefficient(fl->poisson, fl->kmu));
    PetscCall(GritPressureSolve(fl->poisson, fl->rhs, fl->p));
    PetscCall(PetscLogEventEnd(GritFluidLog.pressure, 0, 0, 0, 0));
    PetscCall(GritPressureGetStats(fl->poisson, &its, NULL, NULL));
    fl->kspits += its;
  }
  fl->nsolves++;
  fl->t_solve[0] = fl->t_solve[1];
  fl->t_solve[1] = t;
  PetscCall(VecStrideScatter(fl->p, GF_P, fl->G, INSERT_VALUES));
  PetscCall(GritFluidFieldsToLocal(fl));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* The deposition and the interval of a solve. The pressure of a solve acts on the velocities from
 * the second half kick of this step to the first half kick of the step of the next solve: K dt
 * (at t0, K dt + dt/2). Explicit: the fields, then the interval from their drag times. Implicit:
 * the interval first (from the drag times of the last fields), then the deposition over it. Auto
 * chooses at each solve: explicit while the smallest drag time tau_min is at least dt (then it is
 * the more accurate of the two: docs/model.md), implicit below; an implicit run returns to
 * explicit once tau_min >= 2 dt, so that a tau_min near dt does not switch at every solve. */
/* Mass scaling is valid while the grains stay overdamped: their Stokes number, the scaled drag
 * time S tau over the time d / U to fall one diameter at the terminal speed U = tau g' (tau the
 * unscaled drag time, g' = g (1 - rho_f / rho_m)), St = (S tau)^2 g' / (S d), at the smallest
 * drag time of the packing; printed at the first solve, and the run refused beyond
 * -grain_mass_scale_st_max. Dispersed grains (in bubbles, fingers) have larger drag times and
 * Stokes numbers: the measured errors are in docs/performance.md. */
static PetscErrorCode MassScaleCheck(GritFluid fl, GritDem *dem)
{
  const GritParams *p  = &dem->par;
  const PetscReal   gp = p->g * (1 - p->rho_f / p->rho_m);
  const PetscReal   st = fl->tau_min * fl->tau_min * gp / (fl->mscale * p->d);
  PetscFunctionBeginUser;
  PetscCall(PetscPrintf(fl->comm, "grit: mass scaling %g: drag time of the packing S tau_min = %g s (unscaled %g s), time step %g s; grain Stokes number S tau U / d = %.3g (at most %g, -grain_mass_scale_st_max)\n", (double)fl->mscale, (double)fl->tau_min, (double)(fl->tau_min / fl->mscale), (double)dem->dt, (double)st, (double)p->st_max));
  PetscCheck(st <= p->st_max, fl->comm, PETSC_ERR_ARG_OUTOFRANGE, "Option -grain_mass_scale = %g gives the packing's grains a Stokes number S tau U / d = %.3g > %g (-grain_mass_scale_st_max): their inertia is no longer negligible (drag time %g s of the grains' own mass; terminal speed %g m/s). Use -grain_mass_scale <= %.3g", (double)fl->mscale, (double)st, (double)p->st_max, (double)(fl->tau_min / fl->mscale),
             (double)(fl->tau_min / fl->mscale * gp), (double)(fl->mscale * p->st_max / st));
  PetscFunctionReturn(PETSC_SUCCESS);
}

static PetscErrorCode DepositForSolve(GritFluid fl, GritDem *dem)
{
  const PetscBool prime = (PetscBool)(dem->t_forces == dem->t);
  PetscFunctionBeginUser;
  if (fl->coupling == GRIT_COUPLING_AUTO && fl->implicit && fl->tau_min >= 2 * dem->dt) fl->implicit = PETSC_FALSE;
  if (!fl->implicit || !fl->nsolves) { /* the fields (an implicit run's first ones give the drag times at the grains) */
    PetscCall(GritFluidDeposit(fl, dem, 0));
    if (!fl->nsolves && fl->mscale > 1) PetscCall(MassScaleCheck(fl, dem));
    if (fl->coupling == GRIT_COUPLING_AUTO) fl->implicit = (PetscBool)(fl->tau_min < dem->dt);
    if (!fl->implicit) {
      PetscCall(GritFluidScheduleNext(fl, dem));
      PetscFunctionReturn(PETSC_SUCCESS);
    }
    PetscCall(VecStrideScatter(fl->p, GF_P, fl->G, INSERT_VALUES)); /* the fields the implicit deposition reads */
    PetscCall(DMGlobalToLocal(fl->daf, fl->G, INSERT_VALUES, fl->Gloc));
  }
  PetscCall(GritFluidScheduleNext(fl, dem));
  PetscCall(GritFluidDeposit(fl, dem, (fl->interval + (prime ? 0.5 : 0)) * dem->dt));
  fl->nimplicit++;
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritFluidStep(GritFluid fl, GritDem *dem)
{
  PetscFunctionBeginUser;
  if (!fl->on) PetscFunctionReturn(PETSC_SUCCESS);
  if (GritFluidSolveDue(fl, dem)) {
    PetscCall(DepositForSolve(fl, dem));
    PetscCall(Solve(fl, dem->t_forces));
    PetscCall(GritFluidScheduleUpdate(fl, dem));
    dem->held = PETSC_FALSE; /* a new pressure: the held forces are stale */
  } else if (fl->extrapolate) {
    PetscCall(GritFluidExtrapolate(fl, dem));
    dem->held = PETSC_FALSE;
  }
  PetscCall(GritFluidForces(fl, dem));
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritFluidGetStats(GritFluid fl, GritFluidStats *s)
{
  PetscFunctionBeginUser;
  PetscCall(PetscMemzero(s, sizeof(*s)));
  s->interval     = fl->interval;
  s->tau_min      = fl->tau_min;
  s->nsolves      = fl->nsolves;
  s->nimplicit    = fl->nimplicit;
  s->kspits       = fl->kspits;
  s->compressible = (PetscBool)(fl->compress != NULL);
  if (fl->compress && fl->nsolves) {
    PetscReal M;
    PetscCall(GritCompressFluidMass(fl->compress, &M));
    s->mass_drift = (M - fl->mass0) / fl->mass0;
  }
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* the state Vecs (the guards check them, the checkpoint saves them): name and Vec */
static PetscInt StateVecs(GritFluid fl, Vec v[5], const char *name[5])
{
  PetscInt n = 0;
  if (!fl->on) return 0;
  v[n] = fl->p, name[n++] = "pressure";
  v[n] = fl->pprev, name[n++] = "pressure_previous";
  v[n] = fl->G, name[n++] = "node_fields";
  if (fl->compress) {
    Vec w, ref;
    GritCompressGetState(fl->compress, &w, &ref, NULL, NULL);
    v[n] = w, name[n++] = "compress_state";
    v[n] = ref, name[n++] = "compress_porosity_reference";
  }
  return n;
}

PetscErrorCode GritFluidCheckFinite(GritFluid fl, PetscBool *finite)
{
  Vec         v[5];
  const char *name[5];
  PetscInt    n = StateVecs(fl, v, name);
  PetscFunctionBeginUser;
  *finite = PETSC_TRUE;
  if (!fl->on || fl->nsolves == fl->nchecked) PetscFunctionReturn(PETSC_SUCCESS);
  for (PetscInt k = 0; k < n; k++) {
    PetscReal nrm;
    PetscCall(VecNorm(v[k], NORM_1, &nrm)); /* NaN and Inf propagate through a sum */
    if (PetscIsInfOrNanReal(nrm)) *finite = PETSC_FALSE;
  }
  fl->nchecked = fl->nsolves;
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* first non-finite entry of the fluid state: Vec name, node (i, j), component (collective) */
PetscErrorCode GritFluidDescribeNonFinite(GritFluid fl, char *s, size_t len)
{
  Vec         v[5];
  const char *name[5];
  PetscInt    n = StateVecs(fl, v, name);
  PetscFunctionBeginUser;
  PetscCall(PetscSNPrintf(s, len, "no non-finite entry found"));
  for (PetscInt k = 0; k < n; k++) {
    DM                 da;
    PetscInt           xs, ys, xm, ym, dof, Mx, bad = PETSC_MAX_INT, nl;
    const PetscScalar *a;
    PetscReal          val = 0;
    PetscCall(VecGetDM(v[k], &da));
    if (!da) continue;
    PetscCall(DMDAGetInfo(da, NULL, &Mx, NULL, NULL, NULL, NULL, NULL, &dof, NULL, NULL, NULL, NULL, NULL));
    PetscCall(DMDAGetCorners(da, &xs, &ys, NULL, &xm, &ym, NULL));
    PetscCall(VecGetLocalSize(v[k], &nl));
    PetscCall(VecGetArrayRead(v[k], &a));
    for (PetscInt l = 0; l < nl; l++)
      if (PetscIsInfOrNanScalar(a[l])) {
        const PetscInt c = l % dof, node = l / dof, i = xs + node % xm, j = ys + node / xm;
        const PetscInt nat = (j * Mx + i) * dof + c;
        if (nat < bad) { bad = nat; val = PetscRealPart(a[l]); }
      }
    PetscCall(VecRestoreArrayRead(v[k], &a));
    {
      PetscInt b = bad;
      PetscCallMPI(MPIU_Allreduce(MPI_IN_PLACE, &b, 1, MPIU_INT, MPI_MIN, fl->comm));
      if (b == PETSC_MAX_INT) continue;
      if (b != bad) val = 0;
      PetscCallMPI(MPIU_Allreduce(MPI_IN_PLACE, &val, 1, MPIU_REAL, MPIU_SUM, fl->comm));
      PetscCall(PetscSNPrintf(s, len, "field '%s' at node (i, j) = (%" PetscInt_FMT ", %" PetscInt_FMT "), i.e. (x, y) = (%g, %g) m, component %" PetscInt_FMT " of %" PetscInt_FMT ": %g", name[k], (b / dof) % Mx, (b / dof) / Mx, (double)(((b / dof) % Mx) * fl->dom->hx),
                              (double)(((b / dof) / Mx) * fl->dom->hy), b % dof, dof, (double)val));
      PetscFunctionReturn(PETSC_SUCCESS);
    }
  }
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritFluidTestInjectNaN(GritFluid fl)
{
  PetscInt lo, hi, n;
  PetscFunctionBeginUser;
  if (!fl->on) PetscFunctionReturn(PETSC_SUCCESS);
  PetscCall(VecGetOwnershipRange(fl->p, &lo, &hi));
  PetscCall(VecGetSize(fl->p, &n));
  if (n / 2 >= lo && n / 2 < hi) PetscCall(VecSetValue(fl->p, n / 2, (PetscReal)NAN, INSERT_VALUES));
  PetscCall(VecAssemblyBegin(fl->p));
  PetscCall(VecAssemblyEnd(fl->p));
  fl->nchecked = -1;
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritFluidGridSize(GritFluid fl, PetscInt *Mx, PetscInt *My, PetscReal *hx, PetscReal *hy)
{
  PetscFunctionBeginUser;
  *Mx = fl->dom->Mx;
  *My = fl->dom->My;
  *hx = fl->dom->hx;
  *hy = fl->dom->hy;
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* /fields/<name> for every entry of GritFluidFields, the grid's spacing and origin, and the
 * list of names (field_names) that readers take instead of a copy of the table */
PetscErrorCode GritFluidWriteFields(GritFluid fl, PetscViewer v)
{
  const GritDomain *dom = fl->dom;
  Vec               s, u;
  DM                da2;
  const double      sp[2] = {(double)dom->hx, (double)dom->hy}, org[2] = {0, 0};
  char              names[512] = "";
  PetscFunctionBeginUser;
  if (!fl->on) PetscFunctionReturn(PETSC_SUCCESS);
  PetscCall(PetscViewerHDF5PushGroup(v, "/fields"));
  PetscCall(DMGetGlobalVector(dom->da, &s));
  PetscCall(DMDACreateCompatibleDMDA(dom->da, 2, &da2));
  PetscCall(DMGetGlobalVector(da2, &u));
  for (PetscInt k = 0; k < GritFluidNFields; k++) {
    const GritField *f = &GritFluidFields[k];
    if (f->ncomp == 1) {
      PetscCall(VecStrideGather(fl->G, f->comp, s, INSERT_VALUES));
      PetscCall(PetscObjectSetName((PetscObject)s, f->name));
      PetscCall(VecView(s, v));
    } else {
      for (PetscInt c = 0; c < 2; c++) {
        PetscCall(VecStrideGather(fl->G, f->comp + c, s, INSERT_VALUES));
        PetscCall(VecStrideScatter(s, c, u, INSERT_VALUES));
      }
      PetscCall(PetscObjectSetName((PetscObject)u, f->name));
      PetscCall(VecView(u, v));
    }
    PetscCall(PetscStrlcat(names, k ? "," : "", sizeof names));
    PetscCall(PetscStrlcat(names, f->name, sizeof names));
  }
  PetscCall(DMRestoreGlobalVector(da2, &u));
  PetscCall(DMDestroy(&da2));
  PetscCall(DMRestoreGlobalVector(dom->da, &s));
  PetscCall(PetscViewerHDF5PopGroup(v));
  PetscCall(PetscViewerHDF5WriteAttribute(v, "/fields", "field_names", PETSC_STRING, names));
  { /* 2-vector attributes (PETSc writes only scalar ones): collective HDF5 calls */
    hid_t         fid, grp, spc, att;
    const hsize_t two      = 2;
    const char   *an[2]    = {"spacing", "origin"};
    const double *vals[2]  = {sp, org};
    PetscCall(PetscViewerHDF5GetFileId(v, &fid));
    grp = H5Gopen2(fid, "/fields", H5P_DEFAULT);
    spc = H5Screate_simple(1, &two, NULL);
    PetscCheck(grp >= 0 && spc >= 0, PETSC_COMM_SELF, PETSC_ERR_LIB, "HDF5 could not open /fields");
    for (int k = 0; k < 2; k++) {
      att = H5Acreate2(grp, an[k], H5T_NATIVE_DOUBLE, spc, H5P_DEFAULT, H5P_DEFAULT);
      PetscCheck(att >= 0 && H5Awrite(att, H5T_NATIVE_DOUBLE, vals[k]) >= 0 && H5Aclose(att) >= 0, PETSC_COMM_SELF, PETSC_ERR_LIB, "HDF5 could not write the attribute /fields/%s", an[k]);
    }
    PetscCheck(H5Sclose(spc) >= 0 && H5Gclose(grp) >= 0, PETSC_COMM_SELF, PETSC_ERR_LIB, "HDF5 error");
  }
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritFluidSolverPrefixes(GritFluid fl, const char *const **prefixes, PetscInt *n)
{
  static const char *const poisson[] = {"pressure_"}, *const compress[] = {"compress_"};
  PetscFunctionBeginUser;
  *n        = fl->on ? 1 : 0;
  *prefixes = fl->compress ? compress : poisson;
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritFluidView(GritFluid fl, PetscViewer v)
{
  PetscFunctionBeginUser;
  if (!fl->on) {
    PetscCall(PetscViewerASCIIPrintf(v, "Fluid: none (buoyancy only)\n"));
    PetscFunctionReturn(PETSC_SUCCESS);
  }
  PetscCall(PetscViewerASCIIPrintf(v, "Fluid: %s Darcy, mu %g Pa s, Carman-Kozeny K %g, a %g m, rho_s clamped to [%g, %g], 3-D factor %g; pressure force %s, fluid-plate drag %s, added mass %s; %s coupling, solve at most every %" PetscInt_FMT " steps", fl->compress ? "compressible" : "incompressible", (double)fl->mu,
                                   (double)fl->K_cc, (double)fl->a_perm, (double)fl->rs_min, (double)fl->rs_max, (double)fl->f3d, fl->pressure_force ? "on" : "off", fl->plate_drag ? "on" : "off", fl->added_mass ? "on" : "off", Couplings[fl->coupling], fl->solve_every));
  PetscCall(PetscViewerASCIIPrintf(v, " and every %g of the drag relaxation time", (double)fl->tau_frac));
  if (fl->coupling == GRIT_COUPLING_AUTO) PetscCall(PetscViewerASCIIPrintf(v, " (auto: explicit while the drag time is at least dt, else implicit)"));
  if (fl->solve_tol > 0) PetscCall(PetscViewerASCIIPrintf(v, ", when the pressure changes by %g of its range", (double)fl->solve_tol));
  PetscCall(PetscViewerASCIIPrintf(v, "%s; sub-grid drag %s; fluid forces %s\n", fl->extrapolate ? "; extrapolated between solves" : "", Subgrids[fl->subgrid], fl->hold ? "held between solves and rebuilds" : "interpolated every step"));
  if (fl->compress) PetscCall(GritCompressView(fl->compress, v));
  else PetscCall(GritPressureView(fl->poisson, v));
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritFluidDestroy(GritFluid *fl)
{
  PetscFunctionBeginUser;
  if (!*fl) PetscFunctionReturn(PETSC_SUCCESS);
  PetscCall(GritPressureDestroy(&(*fl)->poisson));
  PetscCall(GritCompressDestroy(&(*fl)->compress));
  PetscCall(VecDestroy(&(*fl)->kmu));
  PetscCall(VecDestroy(&(*fl)->rhs));
  PetscCall(VecDestroy(&(*fl)->p));
  PetscCall(VecDestroy(&(*fl)->pprev));
  PetscCall(VecDestroy(&(*fl)->G));
  PetscCall(VecDestroy(&(*fl)->Gloc));
  PetscCall(PetscFree((*fl)->fpack));
  PetscCall(DMDestroy(&(*fl)->daf));
  PetscCall(VecDestroy(&(*fl)->Gsg));
  PetscCall(VecDestroy(&(*fl)->Lsg));
  PetscCall(DMDestroy(&(*fl)->dasg));
  PetscCall(PetscFree(*fl));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* ---- checkpoint state ----
 * The pressure (also the warm start of the next solve), the node fields the forces are
 * interpolated from between solves, the schedule and monitor counters, and each solver's
 * history: Poisson, the coefficient of the last preconditioner build (GritPressureSetHistory
 * rebuilds that preconditioner); compressible, the TS state, its reference porosity and time,
 * the mass at the first solve, and the time stepper's history with the preconditioner in use
 * (GritCompressSave/Load). Neither the writing run nor the restarted one resets anything. */
static PetscErrorCode FluidFingerprint(void *ctx, GritFingerprint *fp)
{
  GritFluid fl = (GritFluid)ctx;
  PetscFunctionBeginUser;
  PetscCall(GritFingerprintAdd(fp, "scene_fluid_density", "-fluid_density (kg/m^3)", fl->rho_f));
  PetscCall(GritFingerprintAdd(fp, "scene_fluid_model", "-fluid_model (0 none, 1 darcy)", fl->on));
  if (!fl->on) PetscFunctionReturn(PETSC_SUCCESS);
  PetscCall(GritFingerprintAdd(fp, "scene_fluid_viscosity", "-fluid_viscosity (Pa s)", fl->mu));
  PetscCall(GritFingerprintAdd(fp, "scene_fluid_carman_kozeny", "-fluid_carman_kozeny", fl->K_cc));
  PetscCall(GritFingerprintAdd(fp, "scene_fluid_rs_min", "-fluid_solid_fraction_min", fl->rs_min));
  PetscCall(GritFingerprintAdd(fp, "scene_fluid_rs_max", "-fluid_solid_fraction_max", fl->rs_max));
  PetscCall(GritFingerprintAdd(fp, "scene_fluid_f3d", "-fluid_factor_3d", fl->f3d));
  PetscCall(GritFingerprintAdd(fp, "scene_fluid_a_perm", "-fluid_permeability_radius (m)", fl->a_perm));
  PetscCall(GritFingerprintAdd(fp, "scene_fluid_pressure_force", "-fluid_pressure_force", fl->pressure_force));
  PetscCall(GritFingerprintAdd(fp, "scene_fluid_added_mass", "-fluid_added_mass", fl->added_mass));
  PetscCall(GritFingerprintAdd(fp, "scene_fluid_plate_drag", "-fluid_plate_drag", fl->plate_drag));
  PetscCall(GritFingerprintAdd(fp, "scene_fluid_solve_every", "-fluid_solve_every", fl->solve_every));
  PetscCall(GritFingerprintAdd(fp, "scene_fluid_tau_fraction", "-fluid_solve_tau_fraction", fl->tau_frac));
  PetscCall(GritFingerprintAdd(fp, "scene_fluid_coupling", "-fluid_coupling (auto 0, implicit 1, explicit 2)", fl->coupling));
  PetscCall(GritFingerprintAdd(fp, "scene_fluid_solve_tol", "-fluid_solve_tol", fl->solve_tol));
  PetscCall(GritFingerprintAdd(fp, "scene_fluid_extrapolate", "-fluid_extrapolate", fl->extrapolate));
  PetscCall(GritFingerprintAdd(fp, "scene_fluid_subgrid_drag", "-fluid_subgrid_drag (auto 0, on 1, off 2)", fl->subgrid));
  PetscCall(GritFingerprintAdd(fp, "scene_fluid_hold_forces", "-fluid_hold_forces", fl->hold));
  PetscCall(GritFingerprintAdd(fp, "scene_fluid_bulk_modulus", "-fluid_bulk_modulus (Pa; inf: incompressible)", fl->K_T < PETSC_INFINITY ? fl->K_T : -1));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* the Vec under a given dataset name, its own name kept */
static PetscErrorCode ViewNamed(Vec x, const char *name, PetscViewer v, PetscBool load)
{
  const char *cur;
  char        keep[256];
  PetscFunctionBeginUser;
  PetscCall(PetscObjectGetName((PetscObject)x, &cur));
  PetscCall(PetscStrncpy(keep, cur, sizeof(keep)));
  PetscCall(PetscObjectSetName((PetscObject)x, name));
  if (load) PetscCall(VecLoad(x, v));
  else PetscCall(VecView(x, v));
  PetscCall(PetscObjectSetName((PetscObject)x, keep));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* the counters of the module and its solvers, in one list for save and load */
typedef struct {
  PetscInt    nint, nreal;
  PetscInt   *ival[12];
  const char *iname[12];
  PetscReal  *rval[12];
  const char *rname[12];
} Counters;

static void CountersOf(GritFluid fl, PetscInt *implicit, PetscInt *pc_since, PetscInt *pc_built, Counters *c)
{
  c->nint = c->nreal = 0;
  c->ival[c->nint] = &fl->next_solve, c->iname[c->nint++] = "next_solve";
  c->ival[c->nint] = &fl->interval, c->iname[c->nint++] = "interval";
  c->ival[c->nint] = &fl->nsolves, c->iname[c->nint++] = "nsolves";
  c->ival[c->nint] = &fl->kspits, c->iname[c->nint++] = "kspits";
  c->ival[c->nint] = &fl->nimplicit, c->iname[c->nint++] = "implicit_solves";
  c->ival[c->nint] = implicit, c->iname[c->nint++] = "implicit";
  c->rval[c->nreal] = &fl->tau_min, c->rname[c->nreal++] = "tau_min";
  c->rval[c->nreal] = &fl->change, c->rname[c->nreal++] = "pressure_change";
  c->rval[c->nreal] = &fl->t_solve[0], c->rname[c->nreal++] = "solve_time_previous";
  c->rval[c->nreal] = &fl->t_solve[1], c->rname[c->nreal++] = "solve_time";
  if (fl->poisson) {
    c->ival[c->nint] = pc_since, c->iname[c->nint++] = "pressure_pc_updates_since_build";
    c->ival[c->nint] = pc_built, c->iname[c->nint++] = "pressure_pc_built";
  }
  if (fl->compress) {
    PetscReal *t, *mref;
    GritCompressGetState(fl->compress, NULL, NULL, &t, &mref);
    c->rval[c->nreal] = t, c->rname[c->nreal++] = "compress_time";
    c->rval[c->nreal] = mref, c->rname[c->nreal++] = "compress_mass_reference";
    c->rval[c->nreal] = &fl->mass0, c->rname[c->nreal++] = "fluid_mass0";
  }
}

static PetscErrorCode FluidSave(void *ctx, PetscViewer v)
{
  GritFluid   fl = (GritFluid)ctx;
  Vec         vec[5], cbuild = NULL, gbuild = NULL;
  const char *name[5];
  PetscInt    n = StateVecs(fl, vec, name), since = 0, built = 0, imp, coupled;
  PetscBool   b = PETSC_FALSE;
  Counters    c;
  PetscFunctionBeginUser;
  if (!fl->on) PetscFunctionReturn(PETSC_SUCCESS);
  if (fl->poisson) PetscCall(GritPressureGetHistory(fl->poisson, &cbuild, &gbuild, &since, &b));
  built   = b;
  coupled = gbuild != NULL;
  imp   = fl->implicit;
  CountersOf(fl, &imp, &since, &built, &c);
  PetscCall(PetscViewerHDF5PushGroup(v, "/fluid"));
  for (PetscInt k = 0; k < n; k++) PetscCall(ViewNamed(vec[k], name[k], v, PETSC_FALSE));
  if (cbuild) PetscCall(ViewNamed(cbuild, "pressure_pc_coefficient", v, PETSC_FALSE));
  if (gbuild) PetscCall(ViewNamed(gbuild, "pressure_pc_coupling", v, PETSC_FALSE));
  PetscCall(PetscViewerHDF5PopGroup(v));
  PetscCall(PetscViewerHDF5WriteAttribute(v, "/fluid", "pressure_pc_coupled", PETSC_INT, &coupled));
  for (PetscInt k = 0; k < c.nint; k++) PetscCall(PetscViewerHDF5WriteAttribute(v, "/fluid", c.iname[k], PETSC_INT, c.ival[k]));
  for (PetscInt k = 0; k < c.nreal; k++) PetscCall(PetscViewerHDF5WriteAttribute(v, "/fluid", c.rname[k], PETSC_REAL, c.rval[k]));
  if (fl->compress) PetscCall(GritCompressSave(fl->compress, v));
  PetscFunctionReturn(PETSC_SUCCESS);
}

static PetscErrorCode FluidLoad(void *ctx, PetscViewer v)
{
  GritFluid   fl = (GritFluid)ctx;
  Vec         vec[5], cbuild = NULL, gbuild = NULL;
  const char *name[5];
  PetscInt    n = StateVecs(fl, vec, name), since = 0, built = 0, imp = 0, coupled = 0;
  PetscBool   b;
  Counters    c;
  PetscFunctionBeginUser;
  if (!fl->on) PetscFunctionReturn(PETSC_SUCCESS);
  if (fl->poisson) {
    PetscCall(GritPressureGetHistory(fl->poisson, &cbuild, &gbuild, &since, &b));
    PetscCall(PetscViewerHDF5ReadAttribute(v, "/fluid", "pressure_pc_coupled", PETSC_INT, NULL, &coupled));
    if (coupled) PetscCall(GritPressureGetCouplingVec(fl->poisson, &gbuild));
  }
  CountersOf(fl, &imp, &since, &built, &c);
  PetscCall(PetscViewerHDF5PushGroup(v, "/fluid"));
  for (PetscInt k = 0; k < n; k++) PetscCall(ViewNamed(vec[k], name[k], v, PETSC_TRUE));
  if (cbuild) PetscCall(ViewNamed(cbuild, "pressure_pc_coefficient", v, PETSC_TRUE));
  if (coupled) PetscCall(ViewNamed(gbuild, "pressure_pc_coupling", v, PETSC_TRUE));
  else gbuild = NULL;
  PetscCall(PetscViewerHDF5PopGroup(v));
  for (PetscInt k = 0; k < c.nint; k++) PetscCall(PetscViewerHDF5ReadAttribute(v, "/fluid", c.iname[k], PETSC_INT, NULL, c.ival[k]));
  for (PetscInt k = 0; k < c.nreal; k++) PetscCall(PetscViewerHDF5ReadAttribute(v, "/fluid", c.rname[k], PETSC_REAL, NULL, c.rval[k]));
  fl->implicit = (PetscBool)imp;
  PetscCall(GritFluidFieldsToLocal(fl));
  if (fl->poisson) PetscCall(GritPressureSetHistory(fl->poisson, cbuild, gbuild, since, (PetscBool)built));
  if (fl->compress && fl->nsolves > 0) PetscCall(GritCompressLoad(fl->compress, v, fl->Gloc));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* can a checkpoint restore the fluid exactly (so that the restarted run equals the uninterrupted
   one)? The Poisson solver always; the compressible one for the time steppers whose state grit saves */
PetscErrorCode GritFluidCheckpointable(GritFluid fl, PetscBool *exact, char *why, size_t len)
{
  PetscFunctionBeginUser;
  *exact = PETSC_TRUE;
  if (why && len) why[0] = 0;
  if (fl->on && fl->compress) PetscCall(GritCompressCheckpointable(fl->compress, exact, why, len));
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritFluidStateModule(GritFluid fl, GritStateModule *m)
{
  PetscFunctionBeginUser;
  PetscCall(GritStateModuleSet(m, "fluid", FluidFingerprint, FluidSave, FluidLoad, fl));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* Bytes per grid node of the fluid (fields, solver matrices and multigrid hierarchy, Krylov
 * vectors, time-stepper history), measured with -memory_view on the test scenes and rounded up
 * (docs/reliability.md); before the grid is made */
PetscErrorCode GritFluidMemoryEstimate(GritFluid fl, PetscInt Mx, PetscInt My, PetscMPIInt size, PetscLogDouble *bytes, char *text, size_t len)
{
  const PetscReal per = fl->K_T < PETSC_INFINITY ? 1700.0 : 1500.0, nodes = (PetscReal)Mx * (PetscReal)My; /* measured: 1480 and 1330 (with the implicit coupling's 9-point matrix; 820 explicit only) */
  PetscFunctionBeginUser;
  *bytes = fl->model == 1 ? per * nodes / size : 0;
  if (text && len) {
    if (fl->model == 1) PetscCall(PetscSNPrintf(text, len, "fluid grid %" PetscInt_FMT " x %" PetscInt_FMT " nodes: %.3g GB", Mx, My, per * nodes / 1e9));
    else text[0] = 0;
  }
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* Before any compute: the solver options PETSc reads only when a preconditioner is set up
 * (multigrid levels, ...), read on throw-away solvers of this grid, so that the unused-option
 * check can tell a misspelt one before settling */
PetscErrorCode GritFluidReadSolverOptions(GritFluid fl)
{
  PetscFunctionBeginUser;
  if (!fl->on) PetscFunctionReturn(PETSC_SUCCESS);
  if (fl->compress) PetscCall(GritCompressReadSolverOptions(fl->compress));
  else {
    GritPressure P;
    Vec          c;
    PetscCall(GritPressureCreate(fl->dom->da, fl->dom->hx, fl->dom->hy, &P));
    PetscCall(VecDuplicate(fl->kmu, &c));
    PetscCall(VecSet(c, 1));
    PetscCall(GritPressureSetCoefficient(P, c));
    PetscCall(GritPressureSetUp(P));
    PetscCall(VecDestroy(&c));
    PetscCall(GritPressureDestroy(&P));
  }
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* -help: let PETSc list the options of both pressure solvers (their KSP/PC and TS/SNES), whatever
   the scene, on a small grid made for the purpose */
PetscErrorCode GritFluidHelpSolvers(MPI_Comm comm)
{
  DM           da, daf;
  GritPressure P;
  GritCompress C;
  PetscFunctionBeginUser;
  PetscCall(DMDACreate2d(comm, DM_BOUNDARY_NONE, DM_BOUNDARY_NONE, DMDA_STENCIL_STAR, 9, 9, PETSC_DECIDE, PETSC_DECIDE, 1, 1, NULL, NULL, &da));
  PetscCall(DMSetUp(da));
  PetscCall(DMDACreate2d(comm, DM_BOUNDARY_NONE, DM_BOUNDARY_NONE, DMDA_STENCIL_BOX, 9, 9, PETSC_DECIDE, PETSC_DECIDE, GF_NF, 1, NULL, NULL, &daf));
  PetscCall(DMSetUp(daf));
  PetscCall(GritPressureCreate(da, 1, 1, &P));
  PetscCall(GritCompressCreate(daf, 1, 1, 1e5, 0.9, &C));
  PetscCall(GritPressureDestroy(&P));
  PetscCall(GritCompressDestroy(&C));
  PetscCall(DMDestroy(&da));
  PetscCall(DMDestroy(&daf));
  PetscFunctionReturn(PETSC_SUCCESS);
}
