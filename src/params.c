/* Cell geometry, grain material and the contact law (-cell_, -grain_, -fluid_). */
#include "grit.h"

#define CHECK_RANGE(cond, opt, val, range) \
  PetscCheck((cond), comm, PETSC_ERR_ARG_OUTOFRANGE, "Option %s = %g is out of range: allowed %s", opt, (double)(val), range)

PetscErrorCode GritParamsSetFromOptions(GritParams *p, MPI_Comm comm)
{
  PetscFunctionBeginUser;
  p->W = 0.05; p->H = 0.08; p->h = 1.0e-3;
  PetscOptionsBegin(comm, "cell_", "Hele-Shaw cell", "grit");
  PetscCall(PetscOptionsReal("-width", "Cell width W (m)", "", p->W, &p->W, NULL));
  PetscCall(PetscOptionsReal("-height", "Cell height H (m)", "", p->H, &p->H, NULL));
  PetscCall(PetscOptionsReal("-gap", "Plate gap h (m)", "", p->h, &p->h, NULL));
  p->floor_v = 0;
  p->floor_y = 0;
  PetscCall(PetscOptionsReal("-floor_velocity", "Velocity of the floor, a piston moving down (m/s; <= 0)", "", p->floor_v, &p->floor_v, NULL));
  PetscOptionsEnd();
  CHECK_RANGE(p->W > 0, "-cell_width", p->W, "> 0 m");
  CHECK_RANGE(p->H > 0, "-cell_height", p->H, "> 0 m");
  CHECK_RANGE(p->h > 0, "-cell_gap", p->h, "> 0 m");
  CHECK_RANGE(p->floor_v <= 0, "-cell_floor_velocity", p->floor_v, "<= 0 m/s");

  p->N = 5000; p->d = 140e-6; p->spread = 0.1; p->rho_m = 2500.0; p->e = 0.55;
  p->k_user = 0; p->ov_target = 0.01; p->v_impact = 0; p->H_pack = -1; p->g = 9.81;
  PetscOptionsBegin(comm, "grain_", "Grains and contacts", "grit");
  PetscCall(PetscOptionsInt("-count", "Number of grains", "", p->N, &p->N, NULL));
  PetscCall(PetscOptionsReal("-diameter", "Mean grain diameter d (m)", "", p->d, &p->d, NULL));
  PetscCall(PetscOptionsReal("-spread", "Half-width of the uniform diameter distribution, fraction of d (-)", "", p->spread, &p->spread, NULL));
  PetscCall(PetscOptionsReal("-density", "Grain material density rho_m (kg/m^3)", "", p->rho_m, &p->rho_m, NULL));
  PetscCall(PetscOptionsReal("-restitution", "Normal restitution coefficient e (-)", "", p->e, &p->e, NULL));
  PetscCall(PetscOptionsReal("-stiffness", "Normal contact stiffness k (N/m); 0: chosen from -grain_max_overlap", "", p->k_user, &p->k_user, NULL));
  PetscCall(PetscOptionsReal("-max_overlap", "Target maximum overlap, fraction of d, used to choose k (-)", "", p->ov_target, &p->ov_target, NULL));
  PetscCall(PetscOptionsReal("-impact_velocity", "Impact speed the stiffness must hold within the target overlap (m/s)", "", p->v_impact, &p->v_impact, NULL));
  PetscCall(PetscOptionsReal("-pack_height", "Packing height for the static load that sets k (m); <0: from count and cell", "", p->H_pack, &p->H_pack, NULL));
  PetscCall(PetscOptionsReal("-gravity", "Gravitational acceleration g (m/s^2)", "", p->g, &p->g, NULL));
  PetscOptionsEnd();
  CHECK_RANGE(p->N >= 1, "-grain_count", p->N, ">= 1");
  CHECK_RANGE(p->d > 0, "-grain_diameter", p->d, "> 0 m");
  CHECK_RANGE(p->spread >= 0 && p->spread < 0.5, "-grain_spread", p->spread, "[0, 0.5)");
  CHECK_RANGE(p->rho_m > 0, "-grain_density", p->rho_m, "> 0 kg/m^3");
  CHECK_RANGE(p->e > 0 && p->e <= 1, "-grain_restitution", p->e, "(0, 1]");
  CHECK_RANGE(p->k_user >= 0, "-grain_stiffness", p->k_user, ">= 0 N/m");
  CHECK_RANGE(p->ov_target > 0 && p->ov_target < 1, "-grain_max_overlap", p->ov_target, "(0, 1)");
  CHECK_RANGE(p->v_impact >= 0, "-grain_impact_velocity", p->v_impact, ">= 0 m/s");
  CHECK_RANGE(p->g >= 0, "-grain_gravity", p->g, ">= 0 m/s^2");
  CHECK_RANGE(p->H_pack < 0 || (p->H_pack > 0 && p->H_pack <= p->H), "-grain_pack_height", p->H_pack, "< 0 (derived) or (0, cell height] m");
  CHECK_RANGE(p->d < p->W && p->d < p->H, "-grain_diameter", p->d, "smaller than the cell");

  p->rho_f = 0;
  PetscOptionsBegin(comm, "fluid_", "Interstitial fluid", "grit");
  PetscCall(PetscOptionsReal("-density", "Fluid density rho_f (kg/m^3); enters buoyancy (rho_m - rho_f)", "", p->rho_f, &p->rho_f, NULL));
  PetscOptionsEnd();
  CHECK_RANGE(p->rho_f >= 0 && p->rho_f < p->rho_m, "-fluid_density", p->rho_f, "[0, grain density)");

  /* derived quantities */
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
    const PetscReal Fst = 4 * (p->rho_m - p->rho_f) * p->g * p->h * p->d * 0.82 * Hp;
    const PetscReal kst = Fst / dmax;
    /* dynamic load: a grain pair (m_eff = m/2) meeting at v_impact: delta = v sqrt(m_eff/k) */
    const PetscReal kdyn = 0.5 * mmean * p->v_impact * p->v_impact / (dmax * dmax);
    p->k = p->k_user > 0 ? p->k_user : PetscMax(kst, kdyn);
    PetscCheck(p->k > 0, comm, PETSC_ERR_ARG_OUTOFRANGE, "Stiffness is zero: set -grain_stiffness > 0 or gravity/-grain_impact_velocity > 0");
  }
  {
    const PetscReal le = PetscLogReal(p->e);
    p->zeta  = -le / PetscSqrtReal(PETSC_PI * PETSC_PI + le * le);
    p->cdamp = 2 * p->zeta * PetscSqrtReal(p->k);
    const PetscReal meff = 0.5 * p->m_min;
    const PetscReal w0   = PetscSqrtReal(p->k / meff);
    p->tc = PETSC_PI / (w0 * PetscSqrtReal(1 - p->zeta * p->zeta));
  }
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritParamsView(const GritParams *p, PetscViewer v)
{
  PetscFunctionBeginUser;
  PetscCall(PetscViewerASCIIPrintf(v, "Cell: W %g m, H %g m, gap %g m\n", (double)p->W, (double)p->H, (double)p->h));
  PetscCall(PetscViewerASCIIPrintf(v, "Grains: N %" PetscInt_FMT ", d %g m +- %g %%, rho_m %g kg/m^3, rho_f %g kg/m^3, g %g m/s^2\n", p->N, (double)p->d, (double)(100 * p->spread), (double)p->rho_m, (double)p->rho_f, (double)p->g));
  PetscCall(PetscViewerASCIIPrintf(v, "Contacts: k %g N/m (%s), e %g, zeta %g, shortest contact time %g s\n", (double)p->k, p->k_user > 0 ? "set" : "from target overlap", (double)p->e, (double)p->zeta, (double)p->tc));
  PetscFunctionReturn(PETSC_SUCCESS);
}
