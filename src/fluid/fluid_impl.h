/* Private to fluid/: the module struct. */
#pragma once
#include "fluid.h"
#include "grid.h"
#include "pressure.h"
#include "compress.h"

typedef enum { GRIT_COUPLING_AUTO, GRIT_COUPLING_IMPLICIT, GRIT_COUPLING_EXPLICIT } GritCoupling;
typedef enum { GRIT_SUBGRID_AUTO, GRIT_SUBGRID_ON, GRIT_SUBGRID_OFF } GritSubgrid;

struct _n_GritFluid {
  MPI_Comm comm;
  /* -fluid_ */
  PetscInt  model;          /* 0 none, 1 darcy */
  PetscReal rho_f;          /* density (kg/m^3) */
  PetscReal mu;             /* viscosity (Pa s) */
  PetscReal K_cc;           /* Carman-Kozeny constant */
  PetscReal rs_min, rs_max; /* solid fraction clamps in kappa and n */
  PetscReal f3d;            /* 2-D -> 3-D solid fraction factor */
  PetscReal a_perm;         /* grain radius in Carman-Kozeny (m); 0: d/2 */
  PetscBool pressure_force, added_mass, plate_drag;
  PetscInt  solve_every;    /* largest number of grain steps between pressure solves */
  PetscReal tau_frac;       /* solve at least every tau_frac * tau_min / dt steps */
  PetscReal K_T;            /* bulk modulus (Pa); inf: incompressible */
  PetscInt  coupling;       /* GritCoupling */
  PetscReal solve_tol;      /* relative change of the pressure per interval the schedule allows; 0: fixed interval */
  PetscBool extrapolate;    /* the pressure between solves extrapolated linearly in time */
  PetscInt  subgrid;        /* GritSubgrid: the drag of a grain's velocity relative to the grid's grain velocity */
  PetscBool hold;           /* the fluid force on each grain held between pressure solves and list rebuilds */
  PetscBool on, implicit;   /* implicit: the coupling of the current (last) solve */
  PetscBool grain_flux;     /* the last deposition carries the flux of phi u in the grains' term (implicit without plate friction) */
  /* grid (borrowed from the engine) and fields */
  const GritDomain *dom;
  PetscReal         h, rho_m; /* plate gap, grain density: from the engine */
  PetscReal         mscale;   /* the engine's inertia scaling of the run (-grain_mass_scale): inertial densities mscale (rho_m + added) */
  DM                daf;      /* box-stencil DMDA, GF_NF dof, the ownership of the pressure DMDA */
  Vec               G, Gloc;  /* node fields (global, ghosted local) */
  DM                dasg;       /* -fluid_subgrid_drag: SG_NF dof (the weight sum V, V v, V a) on the ownership of daf */
  Vec               Gsg, Lsg;   /* its global and ghosted local fields */
  PetscReal        *fpack;    /* the ghosted local fields the forces read, GF_FP per node (GritFluidFieldsToLocal) */
  Vec               kmu, rhs, p; /* kappa/mu, the Poisson rhs, the pressure: on the pressure DMDA */
  GritPressure      poisson;  /* K_T = inf: incompressible (KSP) */
  GritCompress      compress; /* K_T finite: compressible (TS) */
  /* the solve schedule */
  PetscInt  next_solve, interval;
  PetscReal t_solve[2];  /* times of the last two solves (s) */
  Vec       pprev;       /* the pressure of the solve before the last, for the change estimate and extrapolation */
  PetscReal change;      /* relative change of the pressure per grain step between the last two solves */
  PetscReal tau_min; /* smallest drag relaxation time rho_m kappa rho_s / mu of the last fields (s) */
  /* statistics */
  PetscReal mass0; /* compressible: fluid mass at the first solve (m^2) */
  PetscInt  nsolves, nimplicit, kspits, nchecked;
  PetscReal dep_grains[3], dep_grid[3]; /* last deposition: solid area, momentum (V v) over grains and over nodes */
};

PetscErrorCode GritFluidDeposit(GritFluid, const GritDem *, PetscReal Delta);
PetscErrorCode GritFluidPoissonRHS(GritFluid);
PetscErrorCode GritFluidCoefficient(GritFluid);
PetscErrorCode GritFluidForces(GritFluid, GritDem *);
PetscBool      GritFluidSolveDue(GritFluid, const GritDem *);
PetscErrorCode GritFluidScheduleNext(GritFluid, const GritDem *);   /* at a solve, before it: the interval to the next one */
PetscErrorCode GritFluidScheduleUpdate(GritFluid, const GritDem *); /* after the solve: the change estimate */
PetscErrorCode GritFluidExtrapolate(GritFluid, const GritDem *);    /* between solves: p extrapolated to the time of the forces */
PetscErrorCode GritFluidRegisterEvents(void);
/* G -> Gloc (the ghosted fields), and the compact copy the force interpolation reads: of GF_NF
   values per node only the six it needs, in one cache line (GF_FP = 8: RS, P, KMU, AB, WX, WY) */
enum { SG_V, SG_UX, SG_UY, SG_AX, SG_AY, SG_NF };
enum { FP_RS, FP_P, FP_KMU, FP_AB, FP_WX, FP_WY, GF_FP = 8 };
PetscErrorCode GritFluidFieldsToLocal(GritFluid);
PetscBool      GritFluidSubgridOn(GritFluid); /* the sub-grid drag acts (for the coupling of the last solve) */
PetscErrorCode GritFluidSubgridMeansPressure(GritFluid, const GritGrains *); /* the grains' mean velocity and acceleration of the non-fluid forces plus the held pressure force on the nodes, ghosted into Lsg */

/* The held fields q (fpack, GF_FP per node, ghost corners gxs, gys, width gxm) at a grain in cell
   (i, j) at (tx, ty), bilinearly as the forces read them: the 3-D solid fraction rs and the pressure
   gradient (gx, gy) */
static inline void GritFluidHeldAt(const PetscReal *q, PetscInt gxs, PetscInt gys, PetscInt gxm, PetscInt i, PetscInt j, PetscReal tx, PetscReal ty, PetscReal ihx, PetscReal ihy, PetscReal *rs, PetscReal *gx, PetscReal *gy)
{
  const PetscReal *n00 = q + GF_FP * ((j - gys) * gxm + (i - gxs)), *n10 = n00 + GF_FP, *n01 = n00 + GF_FP * gxm, *n11 = n01 + GF_FP;
  *rs = (1 - tx) * (1 - ty) * n00[FP_RS] + tx * (1 - ty) * n10[FP_RS] + (1 - tx) * ty * n01[FP_RS] + tx * ty * n11[FP_RS];
  *gx = ((n10[FP_P] - n00[FP_P]) * (1 - ty) + (n11[FP_P] - n01[FP_P]) * ty) * ihx;
  *gy = ((n01[FP_P] - n00[FP_P]) * (1 - tx) + (n11[FP_P] - n10[FP_P]) * tx) * ihy;
}

/* The sub-grid drag's node means (Lsg, SG_NF per node, node (i, j) at offset o = (j - gys) gxm + (i - gxs))
   at a grain with the bilinear weights w: u = (ux, uy) and ab = (ax, ay) */
static inline void GritFluidSubgridMeanAt(const PetscScalar *sg, PetscInt o, PetscInt gxm, PetscReal w00, PetscReal w10, PetscReal w01, PetscReal w11, PetscReal *ux, PetscReal *uy, PetscReal *ax, PetscReal *ay)
{
  const PetscScalar *m00 = sg + SG_NF * o, *m10 = m00 + SG_NF, *m01 = m00 + SG_NF * gxm, *m11 = m01 + SG_NF;
  *ux = PetscRealPart(w00 * m00[SG_UX] + w10 * m10[SG_UX] + w01 * m01[SG_UX] + w11 * m11[SG_UX]);
  *uy = PetscRealPart(w00 * m00[SG_UY] + w10 * m10[SG_UY] + w01 * m01[SG_UY] + w11 * m11[SG_UY]);
  *ax = PetscRealPart(w00 * m00[SG_AX] + w10 * m10[SG_AX] + w01 * m01[SG_AX] + w11 * m11[SG_AX]);
  *ay = PetscRealPart(w00 * m00[SG_AY] + w10 * m10[SG_AY] + w01 * m01[SG_AY] + w11 * m11[SG_AY]);
}

typedef struct {
  PetscLogEvent deposit, pressure, force;
} GritFluidEvents;
extern GritFluidEvents GritFluidLog;
