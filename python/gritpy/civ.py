"""Correlation image velocimetry (CIV), thesis section 3.1.1, eqs. 3.1-3.7.

For every zone centre (r, c) on a grid (stride ``stride`` pixels) and every
integer shift (Dr, Dc) with |Dr|, |Dc| <= ``search`` (the thesis' l = 6),

    C(r, c, Dr, Dc) = <s1 s2(+D)>_i / sqrt(<s1 s1>_i(r, c) <s2 s2>_i(r+Dr, c+Dc))

where <.>_i is the sum over the (2i+1)^2 zone (eqs. 3.1, 3.2; i = 3).  This
is our reading of eqs. 3.3-3.4 ("zone" normalisation, the default): each
picture is divided by the square root of the sum of its squared grey levels
over the zone being compared, so that C <= 1 (Cauchy-Schwarz) and the weight
w = 1/(3 - 2 Cmax) lies in [1/3, 1].  The literal per-pixel reading of
eq. 3.3 (every pixel divided by the sqrt of the zone sum centred on that
pixel, then summed) is available as ``norm='pixel'``; it is not bounded by 1.
``subtract_mean=True`` gives the zero-mean (ZNCC) variant, not in the thesis.

The integer displacement maximises C (eq. 3.5; ties go to the smallest
|D|).  An optional 3-point fit (parabolic or Gaussian) along each axis
through the peak gives a sub-pixel displacement.  The displacement field is
then averaged over running square windows with the weight w (eqs. 3.6,
3.7).  Window side: ``window`` pixels (odd), default 2i+1 = 7, the <.>_i of
eqs. 3.6-3.7; the text's "linear size l" (l = 6) is not odd, so it cannot
be a centred window; ``window=13`` (= 2l+1) is the other reading.

Implementation: one pass over the 169 shifts, each a product of two whole
pictures and a separable box sum by cumulative sums, sampled at the zone
centres -- no Python loop over pixels.

Sign conventions of the result: ``dx`` is the displacement to the right
(+column), ``dy`` the displacement *up* (-row), both in pixels, so that a
camera picture with row 0 at the top gives (dx, dy) along the cell's (x, y).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

__all__ = ["CIVResult", "civ", "box_sum", "civ_vs_simulation", "angle_error"]


def _take(a: np.ndarray, start: int, length: int, axis: int) -> np.ndarray:
    idx = [slice(None)] * a.ndim
    idx[axis] = slice(start, start + length)
    return a[tuple(idx)]


class _RunSum:
    """Sums of n consecutive elements along an axis ("valid" part, length
    len - n + 1) by binary doubling: ~2 log2(n) array additions, no long
    accumulation (no cumulative round-off).  Work arrays are kept between
    calls (the CIV loop calls this 2 x 169 times on same-shaped arrays), so
    the result of a call is overwritten by the next call with that shape."""

    def __init__(self, reuse: bool = True):
        self.reuse = reuse
        self.buffers = {}

    def _buf(self, key, shape):
        if not self.reuse:
            return np.empty(shape)
        b = self.buffers.get(key)
        if b is None:
            b = self.buffers[key] = np.empty(shape)
        return b

    def __call__(self, a: np.ndarray, n: int, axis: int) -> np.ndarray:
        length = a.shape[axis]
        m = length - n + 1
        if m < 1:
            raise ValueError("window longer than the array")

        def shape_with(k):
            shp = list(a.shape)
            shp[axis] = k
            return tuple(shp)

        out = self._buf(("out", a.shape, axis), shape_with(m))
        first = True
        pos = 0
        p = a
        plen = 1
        level = 0
        bits = n
        while bits:
            if bits & 1:
                term = _take(p, pos, m, axis)
                if first:
                    out[...] = term
                    first = False
                else:
                    out += term
                pos += plen
            bits >>= 1
            if bits:
                lp = p.shape[axis] - plen
                level += 1
                q = self._buf(("lvl", a.shape, axis, level), shape_with(lp))
                np.add(_take(p, 0, lp, axis), _take(p, plen, lp, axis), out=q)
                p = q
                plen *= 2
        return out


def _run_sum(a: np.ndarray, n: int, axis: int) -> np.ndarray:
    """Fresh-array version of :class:`_RunSum`."""
    return _RunSum(reuse=False)(a, n, axis)


def box_sum(a: np.ndarray, n: int) -> np.ndarray:
    """Sums over all n x n sub-squares ("valid" part).

    Result[r, c] = a[r:r+n, c:c+n].sum(); shape (H-n+1, W-n+1).
    """
    return _run_sum(_run_sum(a, n, axis=1), n, axis=0)


def _box_same(a: np.ndarray, n: int) -> np.ndarray:
    """Centred n x n sums, same shape as ``a``, zero outside (truncated)."""
    return box_sum(np.pad(a, n // 2), n)


def _box_strided(a: np.ndarray, n: int, stride: int, nr: int, nc: int, rs=_run_sum) -> np.ndarray:
    """Zone sums for zones with top-left pixels (k*stride, l*stride),
    k < nr, l < nc: running sum along columns, keep every stride-th column,
    then along rows.  ``rs`` may be a work-array-keeping :class:`_RunSum`."""
    r = rs(a, n, 1)[:, ::stride][:, :nc]
    return rs(r, n, 0)[::stride][:nr]


@dataclass
class CIVResult:
    """CIV displacement field on the grid of zone centres.

    rows, cols : 1-D pixel indices of the zone centres (pixel (r, c) has its
        centre at continuous image coordinates (c + 0.5, r + 0.5)).
    dx, dy : raw displacements (right, up) [px], NaN where invalid.
    cmax : maximum correlation, NaN where invalid.
    weight : w = 1/(3 - 2 cmax), 0 where invalid.
    dx_fa, dy_fa : weighted running-window averages (eqs. 3.6, 3.7).
    """

    rows: np.ndarray
    cols: np.ndarray
    dx: np.ndarray
    dy: np.ndarray
    cmax: np.ndarray
    weight: np.ndarray
    dx_fa: np.ndarray
    dy_fa: np.ndarray
    params: dict = field(default_factory=dict)
    seconds: float = 0.0

    @property
    def valid(self) -> np.ndarray:
        return np.isfinite(self.dx)

    def save(self, path: str) -> None:
        np.savez_compressed(
            str(path), rows=self.rows, cols=self.cols, dx=self.dx, dy=self.dy, cmax=self.cmax,
            weight=self.weight, dx_fa=self.dx_fa, dy_fa=self.dy_fa,
            params=np.array(repr(self.params)), seconds=self.seconds,
        )


def _fit3(cm, c0, cp, method: str):
    """Sub-pixel offset of a peak from three samples at -1, 0, +1."""
    with np.errstate(invalid="ignore", divide="ignore"):
        if method == "parabolic":
            den = cm - 2.0 * c0 + cp
            d = 0.5 * (cm - cp) / den
        elif method == "gaussian":
            lm, l0, lp = np.log(cm), np.log(c0), np.log(cp)
            den = lm - 2.0 * l0 + lp
            d = 0.5 * (lm - lp) / den
        else:
            raise ValueError("subpixel must be None, 'parabolic' or 'gaussian'")
    ok = np.isfinite(d) & (den < 0) & (np.abs(d) <= 0.5)
    return np.where(ok, d, 0.0)


def _window_average(values: np.ndarray, weight: np.ndarray, k: int) -> np.ndarray:
    """sum(w v)/sum(w) over (2k+1)^2 running windows of grid points."""
    if k == 0:
        return np.where(weight > 0, values, np.nan)
    n = 2 * k + 1
    wv = np.where(weight > 0, weight * np.nan_to_num(values), 0.0)
    num = _box_same(wv, n)
    den = _box_same(weight, n)
    with np.errstate(invalid="ignore", divide="ignore"):
        out = num / den
    return np.where(den > 0, out, np.nan)


def civ(
    img_a: np.ndarray,
    img_b: np.ndarray,
    zone_half: int = 3,
    search: int = 6,
    stride: int = 1,
    window: Optional[int] = None,
    subpixel: Optional[str] = None,
    norm: str = "zone",
    subtract_mean: bool = False,
    min_std: float = 0.0,
) -> CIVResult:
    """Displacement field between two pictures (eqs. 3.1-3.7).

    Parameters
    ----------
    img_a, img_b : 2-D arrays (rows, cols), grey levels (any real type).
    zone_half : i, zones are (2i+1)^2 pixels (thesis: 3).
    search : largest |shift| searched along each axis (thesis: l = 6).
    stride : distance in pixels between zone centres.
    window : side in pixels of the running averaging window (odd, default
        2i+1).  On a strided grid the window covers the centres within
        window//2 pixels, i.e. 2*(window//2 // stride)+1 grid points.
    subpixel : None, 'parabolic' or 'gaussian' 3-point peak fit.
    norm : 'zone' (default) or 'pixel' reading of eq. 3.3 (module doc).
    subtract_mean : subtract zone means before correlating (ZNCC).
    min_std : zones of picture A whose grey-level standard deviation is at
        most this (default 0: only flat zones) are invalid (no texture).
    """
    t0 = time.perf_counter()
    a = np.asarray(img_a, dtype=np.float64)
    b = np.asarray(img_b, dtype=np.float64)
    if a.ndim != 2 or a.shape != b.shape:
        raise ValueError(f"CIV needs two 2-D pictures of equal shape, got {a.shape} and {b.shape}")
    i = int(zone_half)
    L = int(search)
    n = 2 * i + 1
    nn = float(n * n)
    H, W = a.shape
    if H < n or W < n:
        raise ValueError(f"pictures of {a.shape} are smaller than one zone ({n}x{n})")
    if norm not in ("zone", "pixel"):
        raise ValueError("norm must be 'zone' or 'pixel'")
    if norm == "pixel" and subtract_mean:
        raise ValueError("subtract_mean is only defined with norm='zone'")
    window = n if window is None else int(window)
    if window < 1 or window % 2 == 0:
        raise ValueError("window must be a positive odd number of pixels")
    stride = int(stride)
    if stride < 1:
        raise ValueError("stride must be >= 1")
    rows = np.arange(i, H - i, stride)
    cols = np.arange(i, W - i, stride)
    nr, nc = rows.size, cols.size

    runsum = _RunSum()

    def zones(x):  # zone sums at the centres (zones indexed by top-left pixel)
        return _box_strided(x, n, stride, nr, nc, runsum)

    # zone statistics of A at the centres
    s1a = zones(a).copy()
    s2a = zones(a * a).copy()
    var_a = s2a / nn - (s1a / nn) ** 2
    flat = var_a <= max(float(min_std), 0.0) ** 2 + 1e-10 * (s2a / nn)

    pad = ((L, L), (L, L))
    if norm == "pixel":
        # eq. 3.3 taken literally: each pixel by the zone centred on it
        with np.errstate(invalid="ignore", divide="ignore"):
            na = a / np.sqrt(_box_same(a * a, n))
            nb = b / np.sqrt(_box_same(b * b, n))
        a_use = np.nan_to_num(na, posinf=0.0, neginf=0.0)
        b_pad = np.pad(np.nan_to_num(nb, posinf=0.0, neginf=0.0), pad)
    else:
        a_use = a
        b_pad = np.pad(b, pad)

    # Zone sums of B for every possible zone (indexed by top-left pixel),
    # padded by L with NaN: a zone leaving the picture is never a candidate.
    def inv_sqrt(x):
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(x > 0, 1.0 / np.sqrt(x), np.nan)

    sb2 = box_sum(b * b, n)
    if norm == "pixel":
        q_norm = np.pad(np.zeros_like(sb2), pad, constant_values=np.nan)
        a_norm = 1.0
    elif subtract_mean:
        sb1 = box_sum(b, n)
        sb1_pad = np.pad(sb1, pad, constant_values=np.nan)
        q_norm = np.pad(inv_sqrt(sb2 - sb1 * sb1 / nn), pad, constant_values=np.nan)
        a_norm = inv_sqrt(s2a - s1a * s1a / nn)
    else:
        q_norm = np.pad(inv_sqrt(sb2), pad, constant_values=np.nan)
        a_norm = inv_sqrt(s2a)
    rend = (nr - 1) * stride + 1
    cend = (nc - 1) * stride + 1

    prod = np.empty_like(a)

    def corr(dr: int, dc: int) -> np.ndarray:
        """C at all centres for one shift (a work array: use before the next call)."""
        bs = b_pad[L + dr: L + dr + H, L + dc: L + dc + W]
        np.multiply(a_use, bs, out=prod)
        num = zones(prod)
        qs = q_norm[L + dr: L + dr + rend: stride, L + dc: L + dc + cend: stride]
        if norm == "pixel":
            num += qs  # qs is 0 inside, NaN where B's zone leaves the picture
            return num
        if subtract_mean:
            q1 = sb1_pad[L + dr: L + dr + rend: stride, L + dc: L + dc + cend: stride]
            num -= s1a * q1 / nn
        num *= a_norm
        num *= qs
        return num

    # shifts in order of increasing |D|: ties go to the smaller displacement
    shifts = [(dr, dc) for dr in range(-L, L + 1) for dc in range(-L, L + 1)]
    shifts.sort(key=lambda s: (s[0] ** 2 + s[1] ** 2, s))
    shape = (nr, nc)
    best = np.full(shape, -np.inf)
    kr = np.zeros(shape, dtype=np.int64)
    kc = np.zeros(shape, dtype=np.int64)
    tie = 1e-12  # relative round-off guard: equal C within it counts as a tie
    better = np.empty(shape, dtype=bool)
    for dr, dc in shifts:
        c = corr(dr, dc)
        with np.errstate(invalid="ignore"):
            np.greater(c, best + tie, out=better)  # NaN compares False
        np.copyto(best, c, where=better)
        np.copyto(kr, dr, where=better)
        np.copyto(kc, dc, where=better)

    valid = np.isfinite(best) & ~flat
    drow = kr.astype(np.float64)
    dcol = kc.astype(np.float64)
    if subpixel:
        if subpixel not in ("parabolic", "gaussian"):
            raise ValueError("subpixel must be None, 'parabolic' or 'gaussian'")
        # correlation at the 4 axis neighbours of each peak: second pass over
        # only the shifts that are such a neighbour somewhere
        side = 2 * L + 1
        want = {"rm": (kr - 1, kc), "rp": (kr + 1, kc), "cm": (kr, kc - 1), "cp": (kr, kc + 1)}
        codes = {}
        for key, (wr, wc) in want.items():
            inside = valid & (np.abs(wr) <= L) & (np.abs(wc) <= L)
            codes[key] = np.where(inside, (wr + L) * side + (wc + L), -1)
        needed = np.unique(np.concatenate([c.ravel() for c in codes.values()]))
        neigh = {k: np.full(shape, np.nan) for k in want}
        for code in needed[needed >= 0]:
            dr, dc = int(code) // side - L, int(code) % side - L
            c = corr(dr, dc)
            for key in want:
                m = codes[key] == code
                neigh[key][m] = c[m]
        drow = drow + _fit3(neigh["rm"], best, neigh["rp"], subpixel)
        dcol = dcol + _fit3(neigh["cm"], best, neigh["cp"], subpixel)

    cmax = np.where(valid, best, np.nan)
    with np.errstate(invalid="ignore"):
        weight = np.where(valid, 1.0 / (3.0 - 2.0 * cmax), 0.0)
    dx = np.where(valid, dcol, np.nan)
    dy = np.where(valid, -drow, np.nan)
    k = (window // 2) // stride
    dx_fa = _window_average(dx, weight, k)
    dy_fa = _window_average(dy, weight, k)
    params = dict(zone_half=i, search=L, stride=stride, window=window, subpixel=subpixel,
                  norm=norm, subtract_mean=subtract_mean, min_std=min_std)
    return CIVResult(rows, cols, dx, dy, cmax, weight, dx_fa, dy_fa, params,
                     time.perf_counter() - t0)


# --------------------------------------------------------------------------
# validation against a simulation
# --------------------------------------------------------------------------
def angle_error(u1x, u1y, u2x, u2y) -> np.ndarray:
    """|arccos(u1.u2 / (|u1||u2|))| in degrees (NaN if a vector is zero)."""
    dot = u1x * u2x + u1y * u2y
    nrm = np.hypot(u1x, u1y) * np.hypot(u2x, u2y)
    with np.errstate(invalid="ignore", divide="ignore"):
        cosv = np.clip(dot / nrm, -1.0, 1.0)
    return np.degrees(np.abs(np.arccos(np.where(nrm > 0, cosv, np.nan))))


def civ_vs_simulation(
    snap_a,
    snap_b,
    width: int = 512,
    height: int = 1024,
    mode: str = "tracers",
    supersample: int = 4,
    stride: int = 1,
    dmin: float = 0.9,
    dmax: float = 3.2,
    sim_window: Optional[int] = None,
    compare: str = "final",
    **civ_kw,
) -> dict:
    """Compare CIV on rendered pictures with the simulated grain motion.

    The two snapshots are rendered to camera pictures, CIV is run, and the
    grains' displacement between the frames (permanent ids, in pixels) is
    averaged over the zone around every CIV centre (grains binned by their
    position in frame A; box of ``sim_window`` pixels, default the zone
    size).  α = <|arccos(u_civ.u_sim/(|u_civ||u_sim|))|> (degrees) over the
    centres where the simulated displacement is between ``dmin`` and
    ``dmax`` mean grain diameters and CIV is valid.  Angles are taken in
    physical units (pixel displacements times the pixel size).

    ``compare`` = 'final' compares the averaged field (eqs. 3.6-3.7), 'raw'
    the per-zone maxima.  Returns a dict with alpha_deg, n_points and more.
    """
    from .io import Snapshot, read_snapshot
    from .render import Camera, render_snapshot

    sa = snap_a if isinstance(snap_a, Snapshot) else read_snapshot(snap_a, velocity=False)
    sb = snap_b if isinstance(snap_b, Snapshot) else read_snapshot(snap_b, velocity=False)
    if sa.n != sb.n or not np.array_equal(sa.id, sb.id):
        raise ValueError("the two snapshots do not hold the same grains")
    cam = Camera.for_snapshot(sa, width, height)
    img_a = render_snapshot(sa, width, height, mode, supersample)
    img_b = render_snapshot(sb, width, height, mode, supersample)
    res = civ(img_a, img_b, stride=stride, **civ_kw)
    n = 2 * res.params["zone_half"] + 1
    nsim = n if sim_window is None else int(sim_window)

    # simulated displacement per grain, in pixels (right, up)
    disp = cam.displacement_to_pixels(sb.position - sa.position)
    col, row = cam.to_pixel(sa.position[:, 0], sa.position[:, 1])
    ci = np.floor(col).astype(np.int64)
    ri = np.floor(row).astype(np.int64)
    ok = (ci >= 0) & (ci < width) & (ri >= 0) & (ri < height)
    lin = ri[ok] * width + ci[ok]
    cnt = np.bincount(lin, minlength=width * height).reshape(height, width).astype(np.float64)
    sx = np.bincount(lin, disp[ok, 0], minlength=width * height).reshape(height, width)
    sy = np.bincount(lin, disp[ok, 1], minlength=width * height).reshape(height, width)
    h = nsim // 2
    sel_rc = np.ix_(res.rows, res.cols)
    bc = _box_same(cnt, 2 * h + 1)[sel_rc]
    bx = _box_same(sx, 2 * h + 1)[sel_rc]
    by = _box_same(sy, 2 * h + 1)[sel_rc]
    with np.errstate(invalid="ignore", divide="ignore"):
        ux_sim = np.where(bc > 0, bx / bc, np.nan)
        uy_sim = np.where(bc > 0, by / bc, np.nan)

    if compare == "final":
        ux_civ, uy_civ = res.dx_fa, res.dy_fa
    elif compare == "raw":
        ux_civ, uy_civ = res.dx, res.dy
    else:
        raise ValueError("compare must be 'final' or 'raw'")
    # physical units for angles and the distance criterion
    ex_sim, ey_sim = ux_sim * cam.sx, uy_sim * cam.sy
    ex_civ, ey_civ = ux_civ * cam.sx, uy_civ * cam.sy
    dist = np.hypot(ex_sim, ey_sim) / sa.grain_diameter
    sel = np.isfinite(dist) & (dist >= dmin) & (dist <= dmax) & np.isfinite(ex_civ) & np.isfinite(ey_civ)
    ang = angle_error(ex_civ, ey_civ, ex_sim, ey_sim)
    sel &= np.isfinite(ang)
    a = ang[sel]
    ratio = np.hypot(ex_civ, ey_civ)[sel] / np.hypot(ex_sim, ey_sim)[sel]
    return dict(
        alpha_deg=float(np.mean(a)) if a.size else float("nan"),
        median_deg=float(np.median(a)) if a.size else float("nan"),
        n_points=int(a.size),
        n_centres=int(res.dx.size),
        magnitude_ratio_median=float(np.median(ratio)) if a.size else float("nan"),
        civ_seconds=res.seconds,
        pixel_size=(cam.sx, cam.sy),
        civ=res,
        sim_dx=ux_sim,
        sim_dy=uy_sim,
        selected=sel,
        angles=ang,
    )
