/* Cell geometry, grain material and the contact law (-cell_, -grain_).
 *
 * The stiffness, unless set, holds the larger of two loads within the target overlap: the static
 * weight of a one-diameter column of the packing (times 4 for force chains) and a head-on impact
 * at -grain_impact_velocity. The dashpot follows from e (linear spring-dashpot: e =
 * exp(-pi zeta / sqrt(1 - zeta^2))), the contact time from the smallest pair. */
#include "dem.h"
#include <stddef.h>

#define P(m) offsetof(GritParams, m)
static const GritOption CellOpts[] = {
  {"-width", GRIT_OPT_REAL, P(W), 0, 0.05, NULL, 0, INFINITY, GRIT_OPT_LO_OPEN, "m", "Cell width W", NULL, NULL},
  {"-height", GRIT_OPT_REAL, P(H), 0, 0.08, NULL, 0, INFINITY, GRIT_OPT_LO_OPEN, "m", "Cell height H", NULL, NULL},
  {"-gap", GRIT_OPT_REAL, P(h), 0, 1e-3, NULL, 0, INFINITY, GRIT_OPT_LO_OPEN, "m", "Plate gap h", NULL, NULL},
  {"-floor_velocity", GRIT_OPT_REAL, P(floor_v), 0, 0, NULL, -INFINITY, 0, 0, "m/s", "Velocity of the floor, a piston moving down", NULL, NULL},
};
static const GritOption GrainOpts[] = {
  {"-count", GRIT_OPT_INT, P(N), 0, 5000, NULL, 1, INFINITY, 0, "-", "Number of grains", NULL, ">= 1 (must fit the initial lattice and the memory)"},
  {"-diameter", GRIT_OPT_REAL, P(d), 0, 140e-6, NULL, 0, INFINITY, GRIT_OPT_LO_OPEN, "m", "Mean grain diameter d", NULL, "> 0 m, smaller than the cell"},
  {"-spread", GRIT_OPT_REAL, P(spread), 0, 0.1, NULL, 0, 0.5, GRIT_OPT_HI_OPEN, "-", "Half-width of the uniform diameter distribution, fraction of d", NULL, NULL},
  {"-density", GRIT_OPT_REAL, P(rho_m), 0, 2500, NULL, 0, INFINITY, GRIT_OPT_LO_OPEN, "kg/m^3", "Grain material density rho_m", NULL, NULL},
  {"-restitution", GRIT_OPT_REAL, P(e), 0, 0.55, NULL, 0, 1, GRIT_OPT_LO_OPEN, "-", "Normal restitution coefficient e", NULL, NULL},
  {"-stiffness", GRIT_OPT_REAL, P(k_user), 0, 0, "0 (from -grain_max_overlap)", 0, INFINITY, 0, "N/m", "Normal contact stiffness k; 0: chosen from the target overlap", NULL, NULL},
  {"-max_overlap", GRIT_OPT_REAL, P(ov_target), 0, 0.01, NULL, 0, 1, GRIT_OPT_LO_OPEN | GRIT_OPT_HI_OPEN, "-", "Target maximum overlap, fraction of d, used to choose k", NULL, NULL},
  {"-impact_velocity", GRIT_OPT_REAL, P(v_impact), 0, 0, NULL, 0, INFINITY, 0, "m/s", "Impact speed the stiffness must hold within the target overlap", NULL, NULL},
  {"-pack_height", GRIT_OPT_REAL, P(H_pack), 0, -1, "-1 (from count and cell)", 0, 0, GRIT_OPT_NOCHECK, "m", "Packing height for the static load that sets k; < 0: from the count and the cell", NULL, "< 0 (derived) or (0, cell height] m"},
  {"-gravity", GRIT_OPT_REAL, P(g), 0, 9.81, NULL, 0, INFINITY, 0, "m/s^2", "Gravitational acceleration g", NULL, NULL},
  {"-mass_scale", GRIT_OPT_REAL, P(mscale), 0, 1, "1 (off)", 1, 1e8, 0, "-", "Inertia (mass) scaling of the run (not the settling): inertial mass S m, weight and buoyancy unchanged; the contact time and time step grow by sqrt(S), the drag relaxation time by S. Valid where the grains' Stokes number stays small (printed at the first solve; docs/model.md)", NULL, NULL},
  {"-mass_scale_st_max", GRIT_OPT_REAL, P(st_max), 0, 1e-5, NULL, 0, INFINITY, GRIT_OPT_LO_OPEN, "-", "Largest grain Stokes number S tau U / d (the scaled drag time over the time to fall one diameter) that -grain_mass_scale may reach in the packing; beyond it the run stops (1e-5: in water/glycerol S = 4, St = 2.5e-5, already moved the packing's fall over 1 s by 6 %, docs/performance.md)", NULL, NULL},
};
#undef P
const GritOptionTable GritCellOptions  = {"cell_", "Hele-Shaw cell", CellOpts, GRIT_NOPTS(CellOpts), NULL};
const GritOptionTable GritGrainOptions = {"grain_", "Grains and contacts", GrainOpts, GRIT_NOPTS(GrainOpts), NULL};

#define CHECK_RANGE(cond, opt, val, range) \
  PetscCheck((cond), comm, PETSC_ERR_ARG_OUTOFRANGE, "Option %s = %g is out of range: allowed %s", opt, (double)(val), range)

/* the options, then what follows from them (rho_f: the fluid density, for buoyancy) */
PetscErrorCode GritParamsSetFromOptions(GritParams *p, MPI_Comm comm, PetscReal rho_f)
{
  PetscFunctionBeginUser;
  PetscCall(GritOptionsRead(comm, &GritCellOptions, p));
  PetscCall(GritOptionsRead(comm, &GritGrainOptions, p));
  p->rho_f = rho_f;
  CHECK_RANGE(p->H_pack < 0 || (p->H_pack > 0 && p->H_pack <= p->H), "-grain_pack_height", p->H_pack, "< 0 (derived) or (0, cell height] m");
  CHECK_RANGE(p->d < p->W && p->d < p->H, "-grain_diameter", p->d, "smaller than the cell");
  CHECK_RANGE(p->rho_f >= 0 && p->rho_f < p->rho_m, "-fluid_density", p->rho_f, "[0, grain density)");

  p->a_min = 0.5 * p->d * (1 - p->spread);
  p->a_max = 0.5 * p->d * (1 + p->spread);
  p->m_min = p->rho_m * PETSC_PI * p->a_min * p->a_min * p->h;
  {
    const PetscReal mmean = p->rho_m * PETSC_PI * 0.25 * p->d * p->d * p->h;
    const PetscReal dmax  = p->ov_target * p->d;
    PetscReal       Hp    = p->H_pack;
    if (Hp < 0) { /* packing height of N grains at 2-D packing fraction 0.82 */
      Hp = p->N * PETSC_PI * 0.25 * p->d * p->d / (0.82 * p->W);
      Hp = PetscMin(Hp, p->H);
    }
    /* static load: weight (with buoyancy) of a one-diameter-wide column of height Hp,
       times 4 for force chains (the largest contact forces of a packing are several
       times the mean; 4 brings the measured maximum overlap to the target) */
    const PetscReal Fst  = 4 * (p->rho_m - p->rho_f) * p->g * p->h * p->d * 0.82 * Hp;
    const PetscReal kst  = Fst / dmax;
    p->F_static = Fst;
    /* dynamic load: a grain pair (m_eff = m/2) meeting at v_impact: delta = v sqrt(m_eff/k) */
    const PetscReal kdyn = 0.5 * mmean * p->v_impact * p->v_impact / (dmax * dmax);
    p->k = p->k_user > 0 ? p->k_user : PetscMax(kst, kdyn);
    PetscCheck(p->k > 0, comm, PETSC_ERR_ARG_OUTOFRANGE, "Stiffness is zero: set -grain_stiffness > 0 or gravity/-grain_impact_velocity > 0");
    PetscCheck(!PetscIsInfOrNanReal(p->k), comm, PETSC_ERR_ARG_OUTOFRANGE, "The contact stiffness k = %g N/m derived from -grain_max_overlap, -grain_impact_velocity, -grain_gravity and -grain_density is not finite", (double)p->k);
  }
  {
    const PetscReal le = PetscLogReal(p->e);
    p->zeta  = -le / PetscSqrtReal(PETSC_PI * PETSC_PI + le * le);
    p->cdamp = 2 * p->zeta * PetscSqrtReal(p->k); /* of the grains' own mass; times sqrt(mscale) in a mass-scaled run */
    const PetscReal meff = 0.5 * p->m_min;
    const PetscReal w0   = PetscSqrtReal(p->k / meff);
    p->tc = PETSC_PI / (w0 * PetscSqrtReal(1 - p->zeta * p->zeta));
    PetscCheck(p->tc > 0 && !PetscIsInfOrNanReal(p->tc), comm, PETSC_ERR_ARG_OUTOFRANGE, "The contact time t_c = %g s derived from -grain_stiffness (k = %g N/m), -grain_density, -grain_diameter and -cell_gap is not a positive finite number", (double)p->tc, (double)p->k);
  }
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritParamsView(const GritParams *p, PetscViewer v)
{
  PetscFunctionBeginUser;
  PetscCall(PetscViewerASCIIPrintf(v, "Cell: W %g m, H %g m, gap %g m\n", (double)p->W, (double)p->H, (double)p->h));
  PetscCall(PetscViewerASCIIPrintf(v, "Grains: N %" PetscInt_FMT ", d %g m +- %g %%, rho_m %g kg/m^3, rho_f %g kg/m^3, g %g m/s^2\n", p->N, (double)p->d, (double)(100 * p->spread), (double)p->rho_m, (double)p->rho_f, (double)p->g));
  PetscCall(PetscViewerASCIIPrintf(v, "Contacts: k %g N/m (%s), e %g, zeta %g, shortest contact time %g s\n", (double)p->k, p->k_user > 0 ? "set" : "from target overlap", (double)p->e, (double)p->zeta, (double)p->tc));
  if (p->mscale > 1) PetscCall(PetscViewerASCIIPrintf(v, "Mass scaling (-grain_mass_scale): inertial mass %g m in the run (weight unchanged): contact time %g s, drag relaxation times x %g; the grain Stokes number is checked at the first pressure solve (at most %g)\n", (double)p->mscale, (double)(p->tc * PetscSqrtReal(p->mscale)), (double)p->mscale, (double)p->st_max));
  PetscFunctionReturn(PETSC_SUCCESS);
}
