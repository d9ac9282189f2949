/* Cell lists, the Verlet neighbour list and the contact forces.
 *
 * Ordering. On a rebuild the owned grains are sorted by the key
 * (global cell index, id) and all local grains (owned and ghosts) are binned
 * in the same key order. The half list pairs each grain only with grains
 * later in key order, skipping ghost-ghost pairs, and the force loop walks the
 * grains in key order. Every pair force is computed by the same expression on
 * every rank that holds it, and the contributions to each owned grain are
 * added in the same sequence whatever the decomposition: runs on any number of
 * ranks give bit-identical trajectories. Forces on ghosts are discarded
 * ("newton off" across ranks), so nothing is sent back.
 */
#include "dem_impl.h"

PetscErrorCode GritContactCreate(GritContact *ct)
{
  PetscFunctionBeginUser;
  PetscCall(PetscNew(ct));
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritContactSetUp(GritContact ct, const GritParams *par, const GritDomain *dom, PetscReal rc)
{
  PetscFunctionBeginUser;
  ct->ncx = PetscMax(1, (PetscInt)PetscFloorReal(par->W / rc));
  ct->ncy = PetscMax(1, (PetscInt)PetscFloorReal(par->H / rc));
  ct->cw  = par->W / ct->ncx;
  ct->ch  = par->H / ct->ncy;
  {
    const PetscReal x0 = PetscMax(0, dom->xlo - rc), x1 = PetscMin(par->W, dom->xhi + rc);
    const PetscReal y0 = PetscMax(0, dom->ylo - rc), y1 = PetscMin(par->H, dom->yhi + rc);
    ct->cx0 = PetscMin(ct->ncx - 1, (PetscInt)(x0 / ct->cw));
    ct->cy0 = PetscMin(ct->ncy - 1, (PetscInt)(y0 / ct->ch));
    ct->lcx = PetscMin(ct->ncx - 1, (PetscInt)(x1 / ct->cw)) - ct->cx0 + 1;
    ct->lcy = PetscMin(ct->ncy - 1, (PetscInt)(y1 / ct->ch)) - ct->cy0 + 1;
  }
  PetscCall(PetscFree(ct->cellstart));
  PetscCall(PetscMalloc1(ct->lcx * ct->lcy + 1, &ct->cellstart));
  ct->cellcap = ct->lcx * ct->lcy + 1;
  PetscFunctionReturn(PETSC_SUCCESS);
}

static PetscErrorCode EnsureSort(GritContact ct, PetscInt n)
{
  PetscFunctionBeginUser;
  if (n + 1 > ct->sortcap) {
    PetscCall(PetscFree4(ct->cellof, ct->perm, ct->order, ct->pos));
    PetscCall(PetscFree(ct->nstart));
    ct->sortcap = PetscMax(n + 1, (PetscInt)(1.5 * ct->sortcap));
    PetscCall(PetscMalloc4(ct->sortcap, &ct->cellof, ct->sortcap, &ct->perm, ct->sortcap, &ct->order, ct->sortcap, &ct->pos));
    PetscCall(PetscMalloc1(ct->sortcap, &ct->nstart));
  }
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* Local cell of a point, clamped to the local window. */
static inline PetscInt LocalCell(const struct _n_GritContact *ct, PetscReal x, PetscReal y)
{
  PetscInt cx = (PetscInt)PetscFloorReal(x / ct->cw) - ct->cx0, cy = (PetscInt)PetscFloorReal(y / ct->ch) - ct->cy0;
  cx = cx < 0 ? 0 : (cx >= ct->lcx ? ct->lcx - 1 : cx);
  cy = cy < 0 ? 0 : (cy >= ct->lcy ? ct->lcy - 1 : cy);
  return cx + ct->lcx * cy;
}

/* Counting sort of grains [0,n) by (cell, id): fills ct->cellstart and out[] (grain indices in key order). */
static void KeySort(GritContact ct, const GritGrains *g, PetscInt n, PetscInt *out)
{
  const PetscInt  nc = ct->lcx * ct->lcy;
  const PetscReal *x = g->re[GR_X], *y = g->re[GR_Y];
  const PetscInt  *id = g->in[GI_ID];
  PetscInt        *cs = ct->cellstart, *co = ct->cellof;
  for (PetscInt c = 0; c <= nc; c++) cs[c] = 0;
  for (PetscInt i = 0; i < n; i++) {
    co[i] = LocalCell(ct, x[i], y[i]);
    cs[co[i] + 1]++;
  }
  for (PetscInt c = 0; c < nc; c++) cs[c + 1] += cs[c];
  for (PetscInt i = 0; i < n; i++) out[cs[co[i]]++] = i; /* cs[c] now holds the end of cell c */
  for (PetscInt c = nc; c > 0; c--) cs[c] = cs[c - 1];
  cs[0] = 0;
  for (PetscInt c = 0; c < nc; c++) /* insertion sort by id inside each (small) cell */
    for (PetscInt a = cs[c] + 1; a < cs[c + 1]; a++) {
      const PetscInt v = out[a];
      PetscInt       b = a - 1;
      while (b >= cs[c] && id[out[b]] > id[v]) {
        out[b + 1] = out[b];
        b--;
      }
      out[b + 1] = v;
    }
}

/* Spatial sort of the owned grains (cache locality and a rank-independent order). */
PetscErrorCode GritContactSortOwned(GritContact ct, GritGrains *g)
{
  PetscFunctionBeginUser;
  PetscCall(EnsureSort(ct, g->cap));
  KeySort(ct, g, g->nown, ct->perm);
  PetscCall(GritGrainsPermuteOwned(g, ct->perm));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* Half neighbour list over owned + ghost grains within r_i + r_j + skin. */
PetscErrorCode GritContactBuildList(GritContact ct, const GritParams *par, GritGrains *g, PetscReal skin)
{
  const PetscInt   n = g->nown + g->nghost, nown = g->nown;
  const PetscReal *x, *y, *r, *m, cd = par->cdamp;
  const PetscInt   lcx = ct->lcx, lcy = ct->lcy;
  const PetscInt  *cs, *order;
  size_t           nn = 0;
  PetscFunctionBeginUser;
  PetscCall(PetscLogEventBegin(GritDemLog.list, 0, 0, 0, 0));
  PetscCall(EnsureSort(ct, g->cap));
  KeySort(ct, g, n, ct->order);
  for (PetscInt p = 0; p < n; p++) ct->pos[ct->order[p]] = p;
  x = g->re[GR_X]; y = g->re[GR_Y]; r = g->re[GR_R]; m = g->re[GR_M];
  cs = ct->cellstart; order = ct->order;
  if (!ct->nbrcap) {
    ct->nbrcap = (size_t)(8 * n + 64);
    PetscCall(PetscMalloc2(ct->nbrcap, &ct->nbr, ct->nbrcap, &ct->gam));
  }
  for (PetscInt p = 0; p < n; p++) {
    const PetscInt  i = order[p], c = ct->cellof[i], cx = c % lcx, cy = c / lcx;
    const PetscReal xi = x[i], yi = y[i], ri = r[i] + skin, mi = m[i];
    const PetscBool gi = (PetscBool)(i >= nown);
    /* forward half stencil in key order: rest of own cell, then (+1,0), (-1,+1), (0,+1), (+1,+1) */
    const PetscInt  ox[5] = {0, 1, -1, 0, 1}, oy[5] = {0, 0, 1, 1, 1};
    PetscInt        cand = 0;
    ct->nstart[p] = (PetscInt)nn;
    for (PetscInt s = 0; s < 5; s++) { /* bound on what this grain can add */
      const PetscInt qx = cx + ox[s], qy = cy + oy[s];
      if (qx < 0 || qx >= lcx || qy >= lcy) continue;
      cand += cs[qx + lcx * qy + 1] - cs[qx + lcx * qy];
    }
    if (nn + (size_t)cand > ct->nbrcap) {
      PetscInt *b;
      ct->nbrcap = PetscMax(2 * ct->nbrcap, nn + (size_t)cand);
      PetscReal *c;
      PetscCall(PetscMalloc2(ct->nbrcap, &b, ct->nbrcap, &c));
      PetscCall(PetscArraycpy(b, ct->nbr, nn));
      PetscCall(PetscArraycpy(c, ct->gam, nn));
      PetscCall(PetscFree2(ct->nbr, ct->gam));
      ct->nbr = b;
      ct->gam = c;
    }
    for (PetscInt s = 0; s < 5; s++) {
      const PetscInt qx = cx + ox[s], qy = cy + oy[s];
      PetscInt       q0, q1;
      if (qx < 0 || qx >= lcx || qy >= lcy) continue;
      q0 = s ? cs[qx + lcx * qy] : p + 1;
      q1 = cs[qx + lcx * qy + 1];
      for (PetscInt q = q0; q < q1; q++) {
        const PetscInt  j  = order[q];
        const PetscReal dx = xi - x[j], dy = yi - y[j], rs = ri + r[j];
        if (gi && j >= nown) continue;
        if (dx * dx + dy * dy < rs * rs) { /* dashpot coefficient of the pair, fixed while listed */
          ct->gam[nn]   = cd * PetscSqrtReal(mi * m[j] / (mi + m[j]));
          ct->nbr[nn++] = j;
        }
      }
    }
  }
  ct->nstart[n] = (PetscInt)nn;
  ct->nnbr      = nn;
  ct->nbuilds++;
  PetscCall(PetscLogEventEnd(GritDemLog.list, 0, 0, 0, 0));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* Contact, wall and gravity forces. PN (a compile-time constant at each call)
 * also sums the repulsive normal force on each grain, for the plate friction;
 * the two instances keep the pair loop free of option branches. */
static inline __attribute__((always_inline)) void ForceKernel(GritContact ct, const GritParams *par, PetscReal fy0, PetscReal fv, GritGrains *g, const int PN)
{
  const PetscInt   nown = g->nown, n = g->nown + g->nghost;
  const PetscReal *x = g->re[GR_X], *y = g->re[GR_Y], *vpx = g->re[GR_VPX], *vpy = g->re[GR_VPY], *r = g->re[GR_R], *m = g->re[GR_M];
  PetscReal       *fx = g->fx, *fy = g->fy, *pn = g->fcap;
  const PetscInt  *order = ct->order, *ns = ct->nstart, *nbr = ct->nbr;
  const PetscReal *gam = ct->gam;
  const PetscReal  k = par->k, cd = par->cdamp, W = par->W, H = par->H;
  const PetscReal  gfac = par->g * (1 - par->rho_f / par->rho_m);
  PetscReal        maxov = ct->maxov;
  /* gravity with buoyancy, and the four rigid walls (same spring-dashpot, m_eff = m; the
     floor moves at floor_v) */
  for (PetscInt i = 0; i < nown; i++) {
    PetscReal o[4], fxi = 0, fyi = -m[i] * gfac, pni = 0;
    GritWallOverlaps(x[i], y[i], r[i], W, H, fy0, o);
    if (o[0] > 0 || o[1] > 0 || o[2] > 0 || o[3] > 0) {
      const PetscReal gw = cd * PetscSqrtReal(m[i]);
      if (o[0] > 0) { fxi += k * o[0] - gw * vpx[i]; maxov = PetscMax(maxov, o[0]); pni += k * o[0]; }
      if (o[1] > 0) { fxi -= k * o[1] + gw * vpx[i]; maxov = PetscMax(maxov, o[1]); pni += k * o[1]; }
      if (o[2] > 0) { fyi += k * o[2] - gw * (vpy[i] - fv); maxov = PetscMax(maxov, o[2]); pni += k * o[2]; }
      if (o[3] > 0) { fyi -= k * o[3] + gw * vpy[i]; maxov = PetscMax(maxov, o[3]); pni += k * o[3]; }
    }
    fx[i] = fxi;
    fy[i] = fyi;
    if (PN) pn[i] = pni;
  }
  for (PetscInt i = nown; i < n; i++) {
    fx[i] = fy[i] = 0;
    if (PN) pn[i] = 0;
  }
  /* pair forces over the half list, in key order */
  for (PetscInt p = 0; p < n; p++) {
    const PetscInt  i = order[p];
    const PetscReal xi = x[i], yi = y[i], ri = r[i], vxi = vpx[i], vyi = vpy[i];
    PetscReal       fxi = 0, fyi = 0, pni = 0;
    for (PetscInt q = ns[p]; q < ns[p + 1]; q++) {
      const PetscInt  j  = nbr[q];
      const PetscReal dx = xi - x[j], dy = yi - y[j], rs = ri + r[j];
      const PetscReal rsq = dx * dx + dy * dy;
      if (rsq < rs * rs) {
        const PetscReal dist = PetscSqrtReal(rsq), inv = 1 / dist, ov = rs - dist;
        const PetscReal nx = dx * inv, ny = dy * inv;
        const PetscReal vn = (vxi - vpx[j]) * nx + (vyi - vpy[j]) * ny;
        const PetscReal fn = k * ov - gam[q] * vn;
        fxi += fn * nx;
        fyi += fn * ny;
        fx[j] -= fn * nx;
        fy[j] -= fn * ny;
        if (PN) {
          pni += k * ov;
          pn[j] += k * ov;
        }
        maxov = PetscMax(maxov, ov);
      }
    }
    fx[i] += fxi;
    fy[i] += fyi;
    if (PN) pn[i] += pni;
  }
  ct->maxov = maxov;
}

/* Forces on the owned grains (ghost slots get garbage). Dashpots use the predicted end-of-step
 * velocity VP (see docs/model.md). With PN, fcap[i] = the sum of the repulsive normal forces on
 * grain i (the caller turns it into the plate-friction cap). */
PetscErrorCode GritContactForces(GritContact ct, const GritParams *par, PetscReal floor_y, PetscReal floor_v, PetscBool PN, GritGrains *g)
{
  PetscFunctionBeginUser;
  PetscCall(PetscLogEventBegin(GritDemLog.force, 0, 0, 0, 0));
  if (PN) ForceKernel(ct, par, floor_y, floor_v, g, 1);
  else ForceKernel(ct, par, floor_y, floor_v, g, 0);
  PetscCall(PetscLogFlops(30.0 * (PetscLogDouble)ct->nnbr + 20.0 * g->nown));
  PetscCall(PetscLogEventEnd(GritDemLog.force, 0, 0, 0, 0));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* The largest overlap now on this rank: grain pair (local indices i, j) or grain and wall (j = -1 - wall). */
PetscErrorCode GritContactLargestOverlap(GritContact ct, const GritParams *par, PetscReal floor_y, const GritGrains *g, PetscReal *ov, PetscInt *bi, PetscInt *bj)
{
  const PetscReal *x = g->re[GR_X], *y = g->re[GR_Y], *r = g->re[GR_R];
  PetscFunctionBeginUser;
  *ov = -1;
  *bi = *bj = -1;
  for (PetscInt i = 0; i < g->nown; i++) {
    PetscReal o[4];
    GritWallOverlaps(x[i], y[i], r[i], par->W, par->H, floor_y, o);
    for (PetscInt w = 0; w < 4; w++)
      if (o[w] > *ov) { *ov = o[w]; *bi = i; *bj = -1 - w; }
  }
  for (PetscInt p = 0; p < g->nown + g->nghost && ct->nstart; p++) {
    const PetscInt i = ct->order[p];
    for (PetscInt q = ct->nstart[p]; q < ct->nstart[p + 1]; q++) {
      const PetscInt  j = ct->nbr[q];
      const PetscReal o = r[i] + r[j] - PetscSqrtReal(PetscSqr(x[i] - x[j]) + PetscSqr(y[i] - y[j]));
      if (o > *ov) { *ov = o; *bi = i; *bj = j; }
    }
  }
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* Overlaps now, one pass over the walls and the contact list of the owned grains: the largest
 * overlap (pairs and walls), the sum and count of the pair overlaps, and the elastic energy
 * k ov^2/2 of pairs and walls. A pair with a ghost counts one half here (its other half is on
 * the ghost's owner). */
PetscErrorCode GritContactOverlaps(GritContact ct, const GritParams *par, PetscReal floor_y, const GritGrains *g, GritOverlapSums *os)
{
  const PetscInt   n = g->nown + g->nghost;
  const PetscReal *x = g->re[GR_X], *y = g->re[GR_Y], *r = g->re[GR_R];
  PetscReal        mx = 0, s = 0, c = 0, pe = 0;
  PetscFunctionBeginUser;
  for (PetscInt i = 0; i < g->nown; i++) {
    PetscReal o[4];
    GritWallOverlaps(x[i], y[i], r[i], par->W, par->H, floor_y, o);
    for (PetscInt w = 0; w < 4; w++) {
      mx = PetscMax(mx, o[w]);
      if (o[w] > 0) pe += 0.5 * par->k * o[w] * o[w];
    }
  }
  for (PetscInt p = 0; p < n && ct->nstart; p++) {
    const PetscInt i = ct->order[p];
    for (PetscInt q = ct->nstart[p]; q < ct->nstart[p + 1]; q++) {
      const PetscInt  j  = ct->nbr[q];
      const PetscReal dx = x[i] - x[j], dy = y[i] - y[j], rs = r[i] + r[j], d2 = dx * dx + dy * dy;
      if (d2 < rs * rs) {
        const PetscReal ov = rs - PetscSqrtReal(d2), w = (i < g->nown && j < g->nown) ? 1 : 0.5;
        mx = PetscMax(mx, ov);
        s += w * ov;
        c += w;
        pe += w * 0.5 * par->k * ov * ov;
      }
    }
  }
  os->max    = mx;
  os->sum    = s;
  os->npairs = c;
  os->energy = pe;
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* Brute-force check of the list (tests): every pair involving an owned grain with
 * distance < r_i + r_j + margin must be in the list exactly once (margin = skin
 * right after a build, 0 later: pairs in contact). */
PetscErrorCode GritContactListBrute(GritContact ct, const GritGrains *g, PetscReal margin, PetscInt *npairs, PetscInt *nmissing)
{
  const PetscInt   n = g->nown + g->nghost;
  const PetscReal *x = g->re[GR_X], *y = g->re[GR_Y], *r = g->re[GR_R];
  PetscInt         found = 0, miss = 0;
  PetscFunctionBeginUser;
  for (PetscInt i = 0; i < n; i++)
    for (PetscInt j = i + 1; j < n; j++) {
      const PetscReal dx = x[i] - x[j], dy = y[i] - y[j], rs = r[i] + r[j] + margin;
      PetscInt        cnt = 0;
      if (i >= g->nown && j >= g->nown) continue;
      if (dx * dx + dy * dy >= rs * rs) continue;
      found++;
      {
        const PetscInt pi = ct->pos[i], pj = ct->pos[j];
        const PetscInt a = pi < pj ? pi : pj, b = pi < pj ? j : i;
        for (PetscInt q = ct->nstart[a]; q < ct->nstart[a + 1]; q++) cnt += (ct->nbr[q] == b);
      }
      if (cnt != 1) miss++;
    }
  *npairs   = found;
  *nmissing = miss;
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritContactDestroy(GritContact *ct)
{
  PetscFunctionBeginUser;
  if (!*ct) PetscFunctionReturn(PETSC_SUCCESS);
  PetscCall(PetscFree((*ct)->cellstart));
  PetscCall(PetscFree4((*ct)->cellof, (*ct)->perm, (*ct)->order, (*ct)->pos));
  PetscCall(PetscFree((*ct)->nstart));
  PetscCall(PetscFree2((*ct)->nbr, (*ct)->gam));
  PetscCall(PetscFree(*ct));
  PetscFunctionReturn(PETSC_SUCCESS);
}
