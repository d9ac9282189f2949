/* The DMDA over the cell, rank regions, grain migration and ghost grains.
 *
 * The node-centred DMDA (spacing ~ -grid_spacing mean diameters) defines the
 * decomposition: the rank that owns nodes [xs, xs+xm) x [ys, ys+ym) owns the
 * grains in [(xs-1/2) hx, (xs+xm-1/2) hx) x [...), unbounded at the cell edges.
 * GritDomainRegions() is the one place where that rule lives.
 *
 * Exchanges go in two stages, x then y (the y stage forwards x-ghosts, which
 * covers the diagonal neighbours), each with the left/right (down/up) rank only.
 */
#include "dem_impl.h"
#include <stddef.h>

static const GritOption GridOpts[] = {
  {"-spacing", GRIT_OPT_REAL, offsetof(GritDomain, lfac), 0, 2.5, NULL, 0, INFINITY, GRIT_OPT_LO_OPEN, "-", "Node spacing of the DMDA, in mean grain diameters", NULL, "> 0 (each subdomain must be >= 2 a_max + skin wide)"},
  {"-mg_friendly", GRIT_OPT_BOOL, offsetof(GritDomain, mgf), 0, 1, NULL, 0, 0, 0, "-", "Round the number of intervals (within 5 %) to one with the largest power of 2, so geometric multigrid can coarsen", NULL, NULL},
};
const GritOptionTable GritGridOptions = {"grid_", "Fluid grid and decomposition", GridOpts, GRIT_NOPTS(GridOpts), "PETSc's -da_grid_x, -da_grid_y (nodes) and -da_processors_x, -da_processors_y (ranks) override the grid and the decomposition."};

/* Region boundaries along one direction: n ranks owning l[] nodes of spacing h
 * (M nodes); cut[0] = -inf, cut[n] = +inf. Returns the smallest physical width. */
static PetscReal Cuts(PetscInt n, const PetscInt *l, PetscReal h, PetscInt M, PetscReal *cut)
{
  PetscInt  s = 0;
  PetscReal w = PETSC_MAX_REAL;
  cut[0]      = PETSC_MIN_REAL;
  for (PetscInt i = 0; i < n; i++) {
    s += l[i];
    cut[i + 1] = (s - 0.5) * h;
  }
  cut[n] = PETSC_MAX_REAL;
  for (PetscInt i = 0; i < n; i++) w = PetscMin(w, PetscMin(cut[i + 1], (M - 1) * h) - PetscMax(cut[i], 0));
  return w;
}

/* The owner-of-a-point rule: region boundaries from the DMDA ownership ranges. */
static PetscErrorCode GritDomainRegions(GritDomain *dom)
{
  const PetscInt *lx, *ly;
  PetscFunctionBeginUser;
  PetscCall(DMDAGetOwnershipRanges(dom->da, &lx, &ly, NULL));
  PetscCall(PetscMalloc1(dom->px + 1, &dom->xcut));
  PetscCall(PetscMalloc1(dom->py + 1, &dom->ycut));
  dom->minwidth = PetscMin(Cuts(dom->px, lx, dom->hx, dom->Mx, dom->xcut), Cuts(dom->py, ly, dom->hy, dom->My, dom->ycut));
  dom->xlo      = dom->xcut[dom->ix];
  dom->xhi      = dom->xcut[dom->ix + 1];
  dom->ylo      = dom->ycut[dom->iy];
  dom->yhi      = dom->ycut[dom->iy + 1];
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritDomainOwnerOf(const GritDomain *dom, PetscReal x, PetscReal y, PetscMPIInt *rank)
{
  PetscInt i = 0, j = 0;
  PetscFunctionBeginUser;
  while (i < dom->px - 1 && x >= dom->xcut[i + 1]) i++;
  while (j < dom->py - 1 && y >= dom->ycut[j + 1]) j++;
  *rank = (PetscMPIInt)(i + dom->px * j);
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* Number of grid intervals near x (> 0): with mgf, the one within 5 % of x whose
 * largest power-of-2 factor is largest (ties: the nearest), so that geometric
 * multigrid can halve it several times; otherwise the nearest integer. */
static PetscInt MGFriendly(PetscReal x, PetscBool mgf)
{
  const PetscInt n0 = PetscMax(1, (PetscInt)PetscFloorReal(x + 0.5));
  PetscInt       best = n0, bestp = 0;
  if (!mgf) return n0;
  for (PetscInt n = PetscMax(1, (PetscInt)PetscCeilReal(0.95 * x)); n <= (PetscInt)PetscFloorReal(1.05 * x); n++) {
    PetscInt p = 0, m = n;
    while (m % 2 == 0) { m /= 2; p++; }
    if (p > bestp || (p == bestp && PetscAbsReal(n - x) < PetscAbsReal(best - x))) { best = n; bestp = p; }
  }
  return best;
}

/* nodes of the grid before PETSc's -da_grid_x/y; the count refused (naming the options) when the
   grid fields (GF_NF values per node, in PetscInt indices) could not be addressed */
PetscErrorCode GritDomainGridSize(const GritDomain *dom, MPI_Comm comm, const GritParams *par, PetscInt *Mx, PetscInt *My)
{
  const PetscReal nx = par->W / (dom->lfac * par->d) + 1, ny = par->H / (dom->lfac * par->d) + 1;
  PetscFunctionBeginUser;
  PetscCheck(nx * ny * 8 < (PetscReal)PETSC_MAX_INT, comm, PETSC_ERR_ARG_OUTOFRANGE,
             "The fluid grid of the cell (-cell_width %g m x -cell_height %g m at -grid_spacing %g x -grain_diameter %g m) has %.3g nodes: with 8 values per node more than the largest PetscInt (%lld); enlarge -grid_spacing or shrink the cell", (double)par->W, (double)par->H, (double)dom->lfac, (double)par->d, (double)(nx * ny), (long long)PETSC_MAX_INT);
  *Mx = MGFriendly(par->W / (dom->lfac * par->d), dom->mgf) + 1;
  *My = MGFriendly(par->H / (dom->lfac * par->d), dom->mgf) + 1;
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritDomainSetUp(GritDomain *dom, MPI_Comm comm, const GritParams *par, PetscReal rc)
{
  PetscInt Mx, My;
  PetscFunctionBeginUser;
  dom->comm = comm;
  PetscCallMPI(MPI_Comm_rank(comm, &dom->rank));
  PetscCallMPI(MPI_Comm_size(comm, &dom->size));
  PetscCall(GritDomainGridSize(dom, comm, par, &Mx, &My));
  {
    /* Grains fall, so they are stratified in y: by default split the ranks along x
     * (as many columns as fit subdomains at least 4 r_c wide), the rest along y.
     * -da_processors_x/y override this. */
    PetscInt px = dom->size, py = 1;
    while (px > 1 && (par->W / px < 4 * rc || dom->size % px)) px--;
    py = dom->size / px;
    PetscCall(DMDACreate2d(comm, DM_BOUNDARY_NONE, DM_BOUNDARY_NONE, DMDA_STENCIL_STAR, Mx, My, px, py, 1, 1, NULL, NULL, &dom->da));
  }
  PetscCall(DMSetFromOptions(dom->da));
  PetscCall(DMSetUp(dom->da));
  PetscCall(DMDAGetInfo(dom->da, NULL, &dom->Mx, &dom->My, NULL, &dom->px, &dom->py, NULL, NULL, NULL, NULL, NULL, NULL, NULL));
  PetscCall(DMDASetUniformCoordinates(dom->da, 0, par->W, 0, par->H, 0, 0));
  dom->hx = par->W / (dom->Mx - 1);
  dom->hy = par->H / (dom->My - 1);
  dom->ix = dom->rank % dom->px;
  dom->iy = dom->rank / dom->px;
  dom->nb[GD_LEFT]  = dom->ix > 0 ? dom->rank - 1 : MPI_PROC_NULL;
  dom->nb[GD_RIGHT] = dom->ix < dom->px - 1 ? dom->rank + 1 : MPI_PROC_NULL;
  dom->nb[GD_DOWN]  = dom->iy > 0 ? dom->rank - (PetscMPIInt)dom->px : MPI_PROC_NULL;
  dom->nb[GD_UP]    = dom->iy < dom->py - 1 ? dom->rank + (PetscMPIInt)dom->px : MPI_PROC_NULL;
  dom->rc           = rc;
  PetscCall(GritDomainRegions(dom));
  PetscCheck(dom->minwidth >= rc, comm, PETSC_ERR_ARG_OUTOFRANGE,
             "A subdomain is %g m wide, less than the contact range %g m (2 a_max + skin): use fewer ranks along one direction (-da_processors_x/y) or a smaller -dem_skin", (double)dom->minwidth, (double)rc);
  PetscFunctionReturn(PETSC_SUCCESS);
}

static PetscErrorCode EnsureBuf(PetscReal **b, PetscInt *cap, PetscInt n)
{
  PetscFunctionBeginUser;
  if (n > *cap) {
    PetscCall(PetscFree(*b));
    *cap = PetscMax(n, 2 * (*cap));
    PetscCall(PetscMalloc1(*cap, b));
  }
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* One stage of an exchange with the 'lo' and 'hi' neighbours. sbuf[lo|hi] hold
 * nsend[lo|hi]*nv values. If counts are unknown they are exchanged first.
 * On return rbuf[lo] holds what came from the lo neighbour, nrecv[lo] grains. */
static PetscErrorCode StageExchange(GritDomain *dom, PetscInt lo, PetscInt hi, PetscInt nv, const PetscInt ns[2], PetscInt nr[2], PetscBool counts_known)
{
  MPI_Request req[4];
  const PetscInt dir[2] = {lo, hi};
  PetscFunctionBeginUser;
  if (!counts_known) {
    nr[0] = nr[1] = 0;
    for (PetscInt s = 0; s < 2; s++) PetscCallMPI(MPI_Irecv(&nr[s], 1, MPIU_INT, dom->nb[dir[s]], 100 + (PetscMPIInt)(1 - s), dom->comm, &req[s]));
    for (PetscInt s = 0; s < 2; s++) PetscCallMPI(MPI_Isend((void *)&ns[s], 1, MPIU_INT, dom->nb[dir[s]], 100 + (PetscMPIInt)s, dom->comm, &req[2 + s]));
    PetscCallMPI(MPI_Waitall(4, req, MPI_STATUSES_IGNORE));
  }
  for (PetscInt s = 0; s < 2; s++) {
    PetscCall(EnsureBuf(&dom->rbuf[dir[s]], &dom->rbufcap[dir[s]], nr[s] * nv + 1));
    PetscCallMPI(MPI_Irecv(dom->rbuf[dir[s]], (PetscMPIInt)(nr[s] * nv), MPIU_REAL, dom->nb[dir[s]], 200 + (PetscMPIInt)(1 - s), dom->comm, &req[s]));
  }
  for (PetscInt s = 0; s < 2; s++) PetscCallMPI(MPI_Isend(dom->sbuf[dir[s]], (PetscMPIInt)(ns[s] * nv), MPIU_REAL, dom->nb[dir[s]], 200 + (PetscMPIInt)s, dom->comm, &req[2 + s]));
  PetscCallMPI(MPI_Waitall(4, req, MPI_STATUSES_IGNORE));
  PetscFunctionReturn(PETSC_SUCCESS);
}

#define NV_MIGRATE (GR_NREAL + GI_NINT)

static void PackFull(const GritGrains *g, PetscInt i, PetscReal *b)
{
  for (PetscInt f = 0; f < GR_NREAL; f++) b[f] = g->re[f][i];
  for (PetscInt f = 0; f < GI_NINT; f++) b[GR_NREAL + f] = (PetscReal)g->in[f][i];
}

static void UnpackFull(GritGrains *g, PetscInt i, const PetscReal *b)
{
  for (PetscInt f = 0; f < GR_NREAL; f++) g->re[f][i] = b[f];
  for (PetscInt f = 0; f < GI_NINT; f++) g->in[f][i] = (PetscInt)b[GR_NREAL + f];
}

/* Move owned grains to the rank whose region holds them; ghosts are discarded.
 * A grain may cross one border per direction between rebuilds: the skin check
 * triggers a rebuild long before a grain can move a whole subdomain (>= rc). */
PetscErrorCode GritDomainMigrate(GritDomain *dom, GritGrains *g, PetscInt Nglobal)
{
  PetscInt nall;
  PetscFunctionBeginUser;
  PetscCall(PetscLogEventBegin(GritDemLog.migrate, 0, 0, 0, 0));
  g->nghost = 0;
  for (PetscInt stage = 0; stage < 2; stage++) {
    const PetscInt   lo = stage ? GD_DOWN : GD_LEFT, hi = stage ? GD_UP : GD_RIGHT;
    const PetscReal  blo = stage ? dom->ylo : dom->xlo, bhi = stage ? dom->yhi : dom->xhi;
    const PetscReal *c   = g->re[stage ? GR_Y : GR_X];
    PetscInt         ns[2] = {0, 0}, nr[2], keep = 0;
    for (PetscInt i = 0; i < g->nown; i++) {
      if (c[i] < blo) ns[0]++;
      else if (c[i] >= bhi) ns[1]++;
    }
    PetscCall(EnsureBuf(&dom->sbuf[lo], &dom->sbufcap[lo], ns[0] * NV_MIGRATE + 1));
    PetscCall(EnsureBuf(&dom->sbuf[hi], &dom->sbufcap[hi], ns[1] * NV_MIGRATE + 1));
    ns[0] = ns[1] = 0;
    for (PetscInt i = 0; i < g->nown; i++) {
      if (c[i] < blo) PackFull(g, i, dom->sbuf[lo] + NV_MIGRATE * ns[0]++);
      else if (c[i] >= bhi) PackFull(g, i, dom->sbuf[hi] + NV_MIGRATE * ns[1]++);
      else {
        if (keep != i) {
          for (PetscInt f = 0; f < GR_NREAL; f++) g->re[f][keep] = g->re[f][i];
          for (PetscInt f = 0; f < GI_NINT; f++) g->in[f][keep] = g->in[f][i];
        }
        keep++;
      }
    }
    PetscCheck((ns[0] == 0 || dom->nb[lo] != MPI_PROC_NULL) && (ns[1] == 0 || dom->nb[hi] != MPI_PROC_NULL), PETSC_COMM_SELF, PETSC_ERR_PLIB, "Grain outside every rank region");
    g->nown = keep;
    PetscCall(StageExchange(dom, lo, hi, NV_MIGRATE, ns, nr, PETSC_FALSE));
    PetscCall(GritGrainsReserve(g, g->nown + nr[0] + nr[1]));
    for (PetscInt s = 0; s < 2; s++)
      for (PetscInt k = 0; k < nr[s]; k++) UnpackFull(g, g->nown++, dom->rbuf[s ? hi : lo] + NV_MIGRATE * k);
  }
  /* every owned grain must now lie in this rank's region */
  for (PetscInt i = 0; i < g->nown; i++) {
    const PetscReal x = g->re[GR_X][i], y = g->re[GR_Y][i];
    PetscCheck(x >= dom->xlo && x < dom->xhi && y >= dom->ylo && y < dom->yhi, PETSC_COMM_SELF, PETSC_ERR_PLIB,
               "Grain %" PetscInt_FMT " at (%g, %g) m crossed more than one subdomain between neighbour-list rebuilds: the time step is too large for its speed (|v| = %g m/s)", g->in[GI_ID][i], (double)x, (double)y,
               (double)PetscSqrtReal(PetscSqr(g->re[GR_VX][i]) + PetscSqr(g->re[GR_VY][i])));
  }
  nall = g->nown;
  PetscCallMPI(MPIU_Allreduce(MPI_IN_PLACE, &nall, 1, MPIU_INT, MPI_SUM, dom->comm));
  PetscCheck(nall == Nglobal, dom->comm, PETSC_ERR_PLIB, "Grain count changed in migration: %" PetscInt_FMT " grains instead of %" PetscInt_FMT, nall, Nglobal);
  PetscCall(PetscLogEventEnd(GritDemLog.migrate, 0, 0, 0, 0));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* Send every owned grain to the rank whose region holds it, however far it moved
 * (after the initial placement is transformed, e.g. flipped). All-to-all. */
PetscErrorCode GritDomainRedistribute(GritDomain *dom, GritGrains *g, PetscInt Nglobal)
{
  PetscMPIInt *scnt, *rcnt, *sdsp, *rdsp, owner;
  PetscInt    *dest, keep = 0, ntot = 0, nall;
  PetscReal   *sb, *rb;
  PetscFunctionBeginUser;
  PetscCall(PetscLogEventBegin(GritDemLog.migrate, 0, 0, 0, 0));
  g->nghost = 0;
  PetscCall(PetscCalloc4(dom->size, &scnt, dom->size, &rcnt, dom->size + 1, &sdsp, dom->size + 1, &rdsp));
  PetscCall(PetscMalloc1(g->nown + 1, &dest));
  for (PetscInt i = 0; i < g->nown; i++) {
    PetscCall(GritDomainOwnerOf(dom, g->re[GR_X][i], g->re[GR_Y][i], &owner));
    dest[i] = owner;
    scnt[owner] += NV_MIGRATE;
  }
  PetscCallMPI(MPI_Alltoall(scnt, 1, MPI_INT, rcnt, 1, MPI_INT, dom->comm));
  for (PetscMPIInt r = 0; r < dom->size; r++) {
    sdsp[r + 1] = sdsp[r] + scnt[r];
    rdsp[r + 1] = rdsp[r] + rcnt[r];
  }
  PetscCall(PetscMalloc2(sdsp[dom->size] + 1, &sb, rdsp[dom->size] + 1, &rb));
  for (PetscMPIInt r = 0; r < dom->size; r++) scnt[r] = 0;
  for (PetscInt i = 0; i < g->nown; i++) {
    PackFull(g, i, sb + sdsp[dest[i]] + scnt[dest[i]]);
    scnt[dest[i]] += NV_MIGRATE;
  }
  PetscCallMPI(MPI_Alltoallv(sb, scnt, sdsp, MPIU_REAL, rb, rcnt, rdsp, MPIU_REAL, dom->comm));
  ntot = rdsp[dom->size] / NV_MIGRATE;
  PetscCall(GritGrainsReserve(g, ntot));
  for (PetscInt k = 0; k < ntot; k++) UnpackFull(g, keep++, rb + NV_MIGRATE * k);
  g->nown = keep;
  nall    = g->nown;
  PetscCallMPI(MPIU_Allreduce(MPI_IN_PLACE, &nall, 1, MPIU_INT, MPI_SUM, dom->comm));
  PetscCheck(nall == Nglobal, dom->comm, PETSC_ERR_PLIB, "Grain count changed in redistribution: %" PetscInt_FMT " grains instead of %" PetscInt_FMT, nall, Nglobal);
  PetscCall(PetscFree2(sb, rb));
  PetscCall(PetscFree(dest));
  PetscCall(PetscFree4(scnt, rcnt, sdsp, rdsp));
  PetscCall(PetscLogEventEnd(GritDemLog.migrate, 0, 0, 0, 0));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* Ghost payloads: at a rebuild everything the contact law needs of a neighbour;
 * on other steps only what changes (position and predicted velocity). */
#define NV_GHOST 7
#define NV_REFRESH 4

static void PackGhost(const GritGrains *g, PetscInt i, PetscReal *b, PetscBool full)
{
  b[0] = g->re[GR_X][i];
  b[1] = g->re[GR_Y][i];
  b[2] = g->re[GR_VPX][i];
  b[3] = g->re[GR_VPY][i];
  if (full) {
    b[4] = g->re[GR_R][i];
    b[5] = g->re[GR_M][i];
    b[6] = (PetscReal)g->in[GI_ID][i];
  }
}

static void UnpackGhost(GritGrains *g, PetscInt i, const PetscReal *b, PetscBool full)
{
  g->re[GR_X][i]   = b[0];
  g->re[GR_Y][i]   = b[1];
  g->re[GR_VPX][i] = b[2];
  g->re[GR_VPY][i] = b[3];
  if (full) {
    g->re[GR_R][i]  = b[4];
    g->re[GR_M][i]  = b[5];
    g->in[GI_ID][i] = (PetscInt)b[6];
  }
}

static PetscErrorCode GhostStages(GritDomain *dom, GritGrains *g, PetscBool full)
{
  const PetscInt nv = full ? NV_GHOST : NV_REFRESH;
  PetscFunctionBeginUser;
  if (full) g->nghost = 0;
  for (PetscInt stage = 0; stage < 2; stage++) {
    const PetscInt lo = stage ? GD_DOWN : GD_LEFT, hi = stage ? GD_UP : GD_RIGHT;
    PetscInt       ns[2], nr[2];
    if (full) { /* choose what to send: grains within rc of the border (owned, and x-ghosts in the y stage) */
      const PetscReal *c   = g->re[stage ? GR_Y : GR_X];
      const PetscReal  blo = (stage ? dom->ylo : dom->xlo) + dom->rc, bhi = (stage ? dom->yhi : dom->xhi) - dom->rc;
      const PetscInt   n   = g->nown + g->nghost;
      for (PetscInt s = 0; s < 2; s++) {
        const PetscInt d = s ? hi : lo;
        if (dom->sendcap[d] < n) {
          PetscCall(PetscFree(dom->send[d]));
          dom->sendcap[d] = PetscMax(n, 2 * dom->sendcap[d]);
          PetscCall(PetscMalloc1(dom->sendcap[d], &dom->send[d]));
        }
        dom->nsend[d] = 0;
        if (dom->nb[d] == MPI_PROC_NULL) continue;
        for (PetscInt i = 0; i < n; i++)
          if (s ? c[i] >= bhi : c[i] < blo) dom->send[d][dom->nsend[d]++] = i;
      }
    }
    for (PetscInt s = 0; s < 2; s++) {
      const PetscInt d = s ? hi : lo;
      PetscCall(EnsureBuf(&dom->sbuf[d], &dom->sbufcap[d], dom->nsend[d] * nv + 1));
      for (PetscInt k = 0; k < dom->nsend[d]; k++) PackGhost(g, dom->send[d][k], dom->sbuf[d] + nv * k, full);
      ns[s] = dom->nsend[d];
      nr[s] = dom->nrecv[d];
    }
    PetscCall(StageExchange(dom, lo, hi, nv, ns, nr, (PetscBool)!full));
    if (full) {
      PetscCall(GritGrainsReserve(g, g->nown + g->nghost + nr[0] + nr[1]));
      for (PetscInt s = 0; s < 2; s++) {
        const PetscInt d = s ? hi : lo;
        dom->nrecv[d]   = nr[s];
        dom->recvoff[d] = g->nown + g->nghost;
        g->nghost += nr[s];
      }
    }
    for (PetscInt s = 0; s < 2; s++) {
      const PetscInt d = s ? hi : lo;
      for (PetscInt k = 0; k < dom->nrecv[d]; k++) UnpackGhost(g, dom->recvoff[d] + k, dom->rbuf[d] + nv * k, full);
    }
  }
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritDomainGhostsBuild(GritDomain *dom, GritGrains *g)
{
  PetscFunctionBeginUser;
  PetscCall(PetscLogEventBegin(GritDemLog.ghost_build, 0, 0, 0, 0));
  PetscCall(GhostStages(dom, g, PETSC_TRUE));
  PetscCall(PetscLogEventEnd(GritDemLog.ghost_build, 0, 0, 0, 0));
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritDomainGhostsRefresh(GritDomain *dom, GritGrains *g)
{
  PetscFunctionBeginUser;
  if (dom->size == 1) PetscFunctionReturn(PETSC_SUCCESS);
  PetscCall(PetscLogEventBegin(GritDemLog.ghost_refresh, 0, 0, 0, 0));
  PetscCall(GhostStages(dom, g, PETSC_FALSE));
  PetscCall(PetscLogEventEnd(GritDemLog.ghost_refresh, 0, 0, 0, 0));
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritDomainView(const GritDomain *dom, PetscViewer v)
{
  PetscFunctionBeginUser;
  PetscCall(PetscViewerASCIIPrintf(v, "Grid: %" PetscInt_FMT " x %" PetscInt_FMT " nodes, spacing %g x %g m (%g mean diameters requested); ranks %" PetscInt_FMT " x %" PetscInt_FMT "\n", dom->Mx, dom->My, (double)dom->hx, (double)dom->hy, (double)dom->lfac, dom->px, dom->py));
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritDomainDestroy(GritDomain *dom)
{
  PetscFunctionBeginUser;
  for (PetscInt d = 0; d < 4; d++) {
    PetscCall(PetscFree(dom->send[d]));
    PetscCall(PetscFree(dom->sbuf[d]));
    PetscCall(PetscFree(dom->rbuf[d]));
  }
  PetscCall(PetscFree(dom->xcut));
  PetscCall(PetscFree(dom->ycut));
  PetscCall(DMDestroy(&dom->da));
  PetscFunctionReturn(PETSC_SUCCESS);
}
