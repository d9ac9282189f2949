/* Private to dem/: the cell lists and Verlet list, the event ids, the wall law. */
#pragma once
#include "dem.h"

struct _n_GritContact {
  PetscInt   ncx, ncy;           /* global cell grid */
  PetscReal  cw, ch;             /* cell size (m) >= rc */
  PetscInt   cx0, cy0, lcx, lcy; /* local window of cells */
  PetscInt  *cellstart, cellcap;
  PetscInt  *cellof, *perm, *order, *pos, sortcap;
  PetscInt  *nstart, *nbr;
  PetscReal *gam; /* dashpot coefficient per listed pair, 2 zeta sqrt(k m_eff) */
  size_t     nbrcap, nnbr;
  PetscInt   nbuilds;
  PetscReal  maxov; /* running maximum overlap (m) over owned-grain contacts */
};

typedef struct {
  PetscLogEvent migrate, ghost_build, ghost_refresh, force, list, integrate;
} GritDemEvents;
extern GritDemEvents GritDemLog;
PetscErrorCode GritDemRegisterEvents(void);

PetscErrorCode GritContactCreate(GritContact *);
PetscErrorCode GritContactSetUp(GritContact, const GritParams *, const GritDomain *, PetscReal rc);
PetscErrorCode GritContactSortOwned(GritContact, GritGrains *);
PetscErrorCode GritContactBuildList(GritContact, const GritParams *, GritGrains *, PetscReal skin);
/* PN: also the repulsive normal force per grain into fcap (for the plate friction) */
PetscErrorCode GritContactForces(GritContact, const GritParams *, PetscReal floor_y, PetscReal floor_v, PetscBool PN, GritGrains *);
PetscErrorCode GritContactLargestOverlap(GritContact, const GritParams *, PetscReal floor_y, const GritGrains *, PetscReal *ov, PetscInt *i, PetscInt *j); /* j < 0: wall -1-j */
typedef struct {
  PetscReal max;    /* the largest overlap, pairs and walls (m) */
  PetscReal sum;    /* the sum of the pair overlaps (m); a pair with a ghost counts 1/2 */
  PetscReal npairs; /* the number of overlapping pairs, counted alike */
  PetscReal energy; /* the elastic energy k ov^2/2 of pairs and walls (J) */
} GritOverlapSums;
PetscErrorCode GritContactOverlaps(GritContact, const GritParams *, PetscReal floor_y, const GritGrains *, GritOverlapSums *);
PetscErrorCode GritContactListBrute(GritContact, const GritGrains *, PetscReal margin, PetscInt *npairs, PetscInt *nmissing);
PetscErrorCode GritContactDestroy(GritContact *);

/* The four walls (left, right, floor, top): the overlap of a disk with each, > 0 where it
 * touches. Every use - forces, elastic energy, guards - goes through here. */
static inline void GritWallOverlaps(PetscReal x, PetscReal y, PetscReal r, PetscReal W, PetscReal H, PetscReal floor_y, PetscReal o[4])
{
  o[0] = r - x;
  o[1] = x + r - W;
  o[2] = r - (y - floor_y);
  o[3] = y + r - H;
}

PetscErrorCode GritParamsSetFromOptions(GritParams *, MPI_Comm, PetscReal rho_f);
PetscErrorCode GritParamsView(const GritParams *, PetscViewer);
