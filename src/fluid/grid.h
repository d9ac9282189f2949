/* The node-centred grid of the fluid: the layout of the node fields, the control areas and the
 * bilinear ("halo", thesis eq. 4.11) weights. Shared by the deposition, the pressure operators
 * (Poisson and TS) and the fluid forces, so that each rule is written once. */
#pragma once
#include <petscsys.h>

/* node fields on the box-stencil field DMDA:
   GF_RS, GF_PHI2  3-D and 2-D solid fraction        GF_KMU  kappa/mu (m^2/(Pa s))
   GF_UX, GF_UY    grain velocity (m/s)               GF_P    pressure (Pa)
   GF_WX, GF_WY    the grain velocity the pressure equation sees: with the implicit coupling the
                   velocity at the end of the solve interval before the new pressure acts
                   (w = s (v + theta Delta a) per grain), with the explicit coupling u (m/s)
   GF_DRS          d/dt of the deposited solid area by those velocities (m^2/s)
   GF_AB           implicit coupling: the response r of the end velocity to -grad p, averaged like u
                   (m^2/(Pa s)); 0 explicit
   GF_GC ... GF_GSW implicit coupling: the row of the grains' response operator at the node, the
                   coefficients of the node itself and its eight neighbours (E, W, N, S, NE, NW,
                   SE, SW): G_kl = f3d sum_p S_p r_p grad s_k(x_p) . grad s_l(x_p) (m^2/(Pa s)) */
enum { GF_RS, GF_KMU, GF_UX, GF_UY, GF_P, GF_PHI2, GF_DRS, GF_WX, GF_WY, GF_AB, GF_GC, GF_GE, GF_GW, GF_GN, GF_GS, GF_GNE, GF_GNW, GF_GSE, GF_GSW, GF_NF };
#define GF_NG 9 /* GF_GC ... GF_GSW */

/* the fields a snapshot holds (/fields/<name>): one table for the writer, the XDMF index and,
   through the file's field_names attribute, gritpy */
typedef struct {
  const char *name;
  PetscInt    comp;  /* first GF_* component */
  PetscInt    ncomp; /* 1, or 2 for a vector (written as one dataset; XDMF lists its components instead) */
  const char *unit;
} GritField;
extern const GritField GritFluidFields[];
extern const PetscInt  GritFluidNFields;

/* a node on an edge of the cell owns half a control volume in that direction */
static inline PetscReal GritEdgeFactor(PetscInt i, PetscInt M) { return (i == 0 || i == M - 1) ? 0.5 : 1.0; }

/* control area of node (i, j): hx hy inside, half on an edge, a quarter in a corner */
static inline PetscReal GritControlArea(PetscReal hx, PetscReal hy, PetscInt i, PetscInt j, PetscInt Mx, PetscInt My) { return hx * hy * GritEdgeFactor(i, Mx) * GritEdgeFactor(j, My); }

/* Bilinear cell and weights of a point, clamped to the grid (ihx, ihy: inverse spacings). A
 * cast, not floor(): without SSE4.1 floor() is a library call. */
static inline void GritGridCell(PetscReal x, PetscReal y, PetscReal ihx, PetscReal ihy, PetscInt Mx, PetscInt My, PetscInt *i, PetscInt *j, PetscReal *tx, PetscReal *ty)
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
