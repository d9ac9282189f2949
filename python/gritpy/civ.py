"""Correlation image velocimetry (CIV): two methods.

**multipass** (the default, :func:`civ_multipass`): standard modern PIV
practice -- FFT cross-correlation (zero-mean, normalised at each lag) of
33-px windows within a +-10 px search, then passes on pictures deformed by
the current estimate (symmetric window deformation, B-spline interpolation)
with 17-px windows (an extended search once, then the same window in both
pictures), each refining the displacement by a residual found within
+-2-3 px, so that displacements far beyond the last search are followed.  Sub-pixel peaks come from a 3-point
Gaussian fit, and each pass's field is validated by the normalised median
test (Westerweel & Scarano 2005) with outliers replaced by the median of
their neighbours.  Windows stay inside the picture and flat (texture-free)
windows are masked, so no vector comes from the picture edges (the cell
walls) or from empty fluid.  Vectors are located at the midpoint between
the frames.

**thesis** (:func:`civ_thesis`): section 3.1.1, eqs. 3.1-3.7, as follows.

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
pictures and a separable box sum by binary doubling, sampled at the zone
centres -- no Python loop over pixels.  The refining passes of the
multipass method use the same box sums (one product per lag); its first
pass is one batch of FFTs per group of window rows.

Sign conventions of the result: ``dx`` is the displacement to the right
(+column), ``dy`` the displacement *up* (-row), both in pixels, so that a
camera picture with row 0 at the top gives (dx, dy) along the cell's (x, y).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Optional

import numpy as np
import scipy.fft as sfft
from numpy.lib.stride_tricks import sliding_window_view
from scipy import ndimage

__all__ = ["CIVResult", "civ", "civ_thesis", "civ_multipass", "normalized_median_test", "box_sum",
           "civ_vs_simulation", "angle_error", "displacement_check", "spacing_advice", "bad_fraction", "thesis_picture_size",
           "pick_frame_pair", "grain_speed_percentiles", "METHODS"]

#: CIV methods: the default multi-pass one and the thesis' single pass (eqs 3.1-3.7)
METHODS = ("multipass", "thesis")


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

        out = self._buf(("out", a.shape, axis, m), shape_with(m))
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
    """CIV displacement field on the grid of zone (window) centres.

    rows, cols : 1-D pixel indices of the zone centres (pixel (r, c) has its
        centre at continuous image coordinates (c + 0.5, r + 0.5)).
    dx, dy : raw displacements (right, up) [px], NaN where invalid
        (multipass: the last pass with its outliers removed).
    cmax : maximum correlation, NaN where invalid.
    weight : thesis: w = 1/(3 - 2 cmax), 0 where invalid; multipass: 1
        where the last correlation succeeded, else 0.
    dx_fa, dy_fa : the final field: thesis: weighted running-window
        averages (eqs. 3.6, 3.7); multipass: the validated field with the
        outliers replaced.
    status : multipass only: 0 measured, 1 replaced outlier, 2 masked.
    params : the options, with 'method', 'location' ('frame_a' or
        'midpoint': where the displacement is located), 'followable' (the
        largest displacement per axis the search can find, px) and
        'footprint' (half-size of the last zone plus its search, px).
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
    status: Optional[np.ndarray] = None

    @property
    def valid(self) -> np.ndarray:
        return np.isfinite(self.dx)

    def save(self, path: str) -> None:
        np.savez_compressed(
            str(path), rows=self.rows, cols=self.cols, dx=self.dx, dy=self.dy, cmax=self.cmax,
            weight=self.weight, dx_fa=self.dx_fa, dy_fa=self.dy_fa,
            params=np.array(repr(self.params)), seconds=self.seconds,
            **({} if self.status is None else {"status": self.status}),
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


def civ_thesis(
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
    """Displacement field between two pictures by the thesis' method
    (eqs. 3.1-3.7: integer peaks, weighted running average).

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
    params = dict(method="thesis", zone_half=i, search=L, stride=stride, window=window, subpixel=subpixel,
                  norm=norm, subtract_mean=subtract_mean, min_std=min_std, location="frame_a",
                  followable=L, zone=n, footprint=i + L)
    return CIVResult(rows, cols, dx, dy, cmax, weight, dx_fa, dy_fa, params,
                     time.perf_counter() - t0)


# --------------------------------------------------------------------------
# multi-pass CIV with window deformation (the default method)
# --------------------------------------------------------------------------
#: first-pass search of the default method, px per axis (largest followable displacement)
MULTIPASS_SEARCH = 10
#: window sides of the default passes, px (odd)
MULTIPASS_WINDOWS = (33, 17, 17, 17)
#: search of the passes after the first, px per axis (a residual around the predictor)
MULTIPASS_REFINE = (3, 2, 2)


def _zone_tables(x: np.ndarray, n: int, rs) -> np.ndarray:
    """Sums over every n x n square of ``x``, indexed by its top-left pixel."""
    return rs(rs(x, n, 1), n, 0).copy()


def _nanmedian0(x: np.ndarray) -> np.ndarray:
    """Median along axis 0 ignoring NaN (NaN where all are NaN), by one sort."""
    s = np.sort(x, axis=0)  # NaN sort last
    cnt = np.isfinite(x).sum(axis=0)
    lo = np.maximum((cnt - 1) // 2, 0)[None]
    hi = np.maximum(cnt // 2, 0)[None]
    hi = np.minimum(hi, x.shape[0] - 1)
    med = 0.5 * (np.take_along_axis(s, lo, 0)[0] + np.take_along_axis(s, hi, 0)[0])
    return np.where(cnt > 0, med, np.nan)


def _neighbours(f: np.ndarray, k: int) -> np.ndarray:
    """The 8 neighbours of every grid point at offsets of k points (NaN
    outside the grid): array (8, ny, nx)."""
    p = np.pad(f, k, constant_values=np.nan)
    ny, nx = f.shape
    return np.stack([p[k + di:k + di + ny, k + dj:k + dj + nx]
                     for di in (-k, 0, k) for dj in (-k, 0, k) if di or dj])


def _neighbour_medians(u, v, ii, jj, k):
    """Medians of the finite values among the 8 neighbours at offsets of k
    grid points of the points (ii, jj) (NaN where there is none)."""
    ny, nx = u.shape
    out = []
    for f in (u, v):
        vals = np.full((8, ii.size), np.nan)
        for q, (di, dj) in enumerate((di, dj) for di in (-k, 0, k) for dj in (-k, 0, k) if di or dj):
            yi, xj = ii + di, jj + dj
            inside = (yi >= 0) & (yi < ny) & (xj >= 0) & (xj < nx)
            vals[q, inside] = f[yi[inside], xj[inside]]
        out.append(_nanmedian0(vals))
    return out


def normalized_median_test(u: np.ndarray, v: np.ndarray, k: int = 1, eps: float = 0.1,
                           threshold: float = 2.0):
    """Normalised median test of Westerweel & Scarano (2005) on a grid.

    For each component, r = |u0 - u_m| / (r_m + eps), u_m the median of the
    valid (finite) neighbours among the 8 at offsets of ``k`` grid points,
    r_m the median of their residuals |u_i - u_m|, eps the acceptable
    fluctuation (0.1 px); a vector is an outlier when
    sqrt(r_u^2 + r_v^2) > ``threshold`` (2).  Points without valid
    neighbours are not tested.  Where one neighbour of an opposite pair is
    missing (picture edge, masked point), it is extrapolated linearly from
    the two beyond the point on the other side, 3 u(x+o) - 2 u(x+2o): a
    one-sided neighbourhood then does not flag a smooth gradient as an
    outlier, and the estimate does not depend on the vector under test.
    Returns the outlier mask.
    """
    r2 = np.zeros(u.shape)
    for f in (u, v):
        nb = _neighbours(f, k)
        far = _neighbours(f, 2 * k)
        ext = 3.0 * nb - 2.0 * far  # extrapolated to the opposite neighbour
        for i in range(4):  # opposite pairs (i, 7 - i)
            j = 7 - i
            lone_i, lone_j = ~np.isfinite(nb[i]) & np.isfinite(nb[j]), ~np.isfinite(nb[j]) & np.isfinite(nb[i])
            nb[i] = np.where(lone_i, ext[j], nb[i])
            nb[j] = np.where(lone_j, ext[i], nb[j])
        med = _nanmedian0(nb)
        rm = _nanmedian0(np.abs(nb - med[None]))
        with np.errstate(invalid="ignore"):
            r2 += (np.abs(f - med) / (rm + eps)) ** 2
    with np.errstate(invalid="ignore"):
        out = np.isfinite(u) & np.isfinite(r2) & (np.sqrt(r2) > threshold)
    return out


def _peaks(C: np.ndarray, subpixel: Optional[str]):
    """Integer arg-max of each correlation map C[:, :, k] (shape (n, n, k),
    lag-major), lags centred on 0, plus a 3-point fit along each axis.  The Gaussian fit falls back to
    the parabolic one where a sample is not positive.  Returns (drow, dcol,
    cmax, code): code 0 success; 1 peak on the border of the lag range
    (the true peak may lie beyond: rejected); 2 no valid lag, or a lag
    next to the peak is invalid (its sub-window of B reaches outside the
    picture)."""
    n, _, k = C.shape
    m = n // 2
    flat = C.reshape(n * n, k)
    cmax = np.full(k, -np.inf)
    idx = np.zeros(k, dtype=np.int64)
    better = np.empty(k, dtype=bool)
    for j in range(n * n):  # running arg-max over the lags (NaN compares False)
        np.greater(flat[j], cmax, out=better)
        np.copyto(cmax, flat[j], where=better)
        idx[better] = j
    kk = np.arange(k)
    cmax = np.where(np.isfinite(cmax), cmax, np.nan)
    pr, pc = np.divmod(idx, n)
    border = (pr == 0) | (pr == n - 1) | (pc == 0) | (pc == n - 1)
    pr1 = np.clip(pr, 1, n - 2)
    pc1 = np.clip(pc, 1, n - 2)
    c0 = C[pr1, pc1, kk]
    missing = ~np.isfinite(cmax)
    offs = []
    for cm, cp in ((C[pr1 - 1, pc1, kk], C[pr1 + 1, pc1, kk]), (C[pr1, pc1 - 1, kk], C[pr1, pc1 + 1, kk])):
        missing |= ~(np.isfinite(cm) & np.isfinite(cp))
        if subpixel is None:
            offs.append(np.zeros(k))
            continue
        d = _fit3(cm, c0, cp, "parabolic")
        if subpixel == "gaussian":
            pos = (cm > 0) & (c0 > 0) & (cp > 0)
            dg = _fit3(np.where(pos, cm, 1.0), np.where(pos, c0, 1.0), np.where(pos, cp, 1.0), "gaussian")
            d = np.where(pos, dg, d)
        offs.append(d)
    code = np.where(missing & ~border, 2, np.where(border, 1, 0))
    code = np.where(~np.isfinite(cmax), 2, code)
    return pr - m + offs[0], pc - m + offs[1], cmax, code


def _inv_std_tables(B, vB, N, m, flat_var, rs, min_inside=1.0):
    """1/sqrt(sum of squared deviations) of every N x N sub-window of B
    padded by m with zeros (index: top-left in the padded picture); NaN
    where the sub-window is flat or where less than ``min_inside`` of its
    pixels are inside the picture (vB True)."""
    nn = float(N * N)
    Bp = np.pad(B, m)
    t1 = _zone_tables(Bp, N, rs)
    var = _zone_tables(Bp * Bp, N, rs) - t1 * t1 / nn
    inside = _zone_tables(np.pad(vB.astype(np.float64), m), N, rs)
    good = (inside > min_inside * nn - 0.5) & (var > flat_var * nn)
    with np.errstate(invalid="ignore", divide="ignore"):
        inv = np.where(good, 1.0 / np.sqrt(np.where(good, var, 1.0)), np.nan)
    return Bp, t1, inv


def _fft_pass(A, B, rows, cols, N, m, flat_var, vA=None, vB=None, chunk=1_500_000):
    """Extended search: N x N windows of A centred on the grid correlated
    with the (N + 2m)^2 search areas of B around them, by FFT, normalised
    at every lag by the A window and by the B sub-window it overlaps
    (zero-mean, full overlap: a true ZNCC).  Undeformed pictures (vA, vB
    None): B is padded with its mean (the pictures have zero mean), and a
    lag whose B sub-window is at least 3/4 inside the picture is still a
    candidate, so that windows at the edge find content that moves towards
    it.  Deformed pictures: vA, vB flag the pixels sampled inside the
    picture; a window of A or a sub-window of B with any other pixel is
    NaN.  Lags further out, and windows whose grey-level variance is at
    most ``flat_var`` (no texture), are NaN.  Returns C (2m+1, 2m+1,
    nr*nc) and A's window variance (0 for flat or invalid windows)."""
    h, n, S = N // 2, 2 * m + 1, N + 2 * m
    nn = float(N * N)
    rs = _RunSum()
    if vB is None:
        Bp, _, inv_b = _inv_std_tables(B, np.ones(B.shape, dtype=bool), N, m, flat_var, rs, 0.75)
    else:
        Bp, _, inv_b = _inv_std_tables(B, vB, N, m, flat_var, rs, 1.0)
    wA = sliding_window_view(A, (N, N))
    wB = sliding_window_view(Bp, (S, S))
    wI = sliding_window_view(inv_b, (n, n))
    r0, c0 = rows - h, cols - h  # top-left of A's windows = of B's search areas in Bp
    ok_a = None
    if vA is not None:
        ok_a = _zone_tables(vA.astype(np.float64), N, rs)[np.ix_(r0, c0)] > nn - 0.5
    P = sfft.next_fast_len(S, real=True)
    nr, nc = rows.size, cols.size
    C = np.empty((nr, nc, n, n))
    var_a = np.empty((nr, nc))
    per = max(1, chunk // max(1, nc * P * P))
    for i in range(0, nr, per):
        rr = r0[i:i + per]
        k = rr.size
        wa = wA[rr[:, None], c0[None, :]].reshape(k * nc, N, N)
        a = wa - wa.mean(axis=(1, 2), keepdims=True)
        sa2 = np.einsum("kij,kij->k", a, a)
        # single precision FFTs: the correlation to ~1e-6, far below what a
        # peak fit resolves (this pass only finds the estimate to refine)
        fa = sfft.rfft2(a.astype(np.float32), s=(P, P), workers=1)
        np.conjugate(fa, out=fa)
        fa *= sfft.rfft2(wB[rr[:, None], c0[None, :]].reshape(k * nc, S, S).astype(np.float32), s=(P, P), workers=1)
        num = sfft.irfft2(fa, s=(P, P), workers=1)[:, :n, :n].reshape(k, nc, n, n).astype(np.float64)
        tex = sa2 > flat_var * nn
        if ok_a is not None:
            tex &= ok_a[i:i + k].ravel()
        with np.errstate(invalid="ignore", divide="ignore"):
            inv_a = np.where(tex, 1.0 / np.sqrt(np.where(tex, sa2, 1.0)), np.nan).reshape(k, nc, 1, 1)
        num *= inv_a
        num *= wI[rr[:, None], c0[None, :]]
        C[i:i + k] = num
        var_a[i:i + k] = np.where(tex, sa2 / nn, 0.0).reshape(k, nc)
    return np.ascontiguousarray(C.reshape(nr * nc, n, n).transpose(1, 2, 0)), var_a


def _same_window_pass(A, B, vA, vB, rows, cols, N, m, flat_var):
    """Correlation of the same N x N window in both (deformed) pictures:
    c(s) = sum over the overlap of the window and the window shifted by s
    of a'(x) b'(x + s), a' and b' the grey levels minus their window
    means, divided by sqrt(sum_W a'^2 sum_W b'^2) (the linear, zero-padded
    correlation of the two windows).  After deformation the two windows
    hold the same grains, and grains cut by the window's edge are cut
    alike in both, so they do not bias the peak (an extended search, A's
    window against B's sub-windows, cuts them differently at every lag).
    Rectangle sums from summed-area tables: one whole-picture product per
    lag (the pictures have zero mean, so the tables' round-off stays far
    below what the peak fit resolves).  On a regular grid; windows with a
    pixel sampled outside the picture (vA, vB False) or flat in either
    picture are NaN."""
    H, W = A.shape
    h, n = N // 2, 2 * m + 1
    nn = float(N * N)
    nr, nc = rows.size, cols.size
    sr = int(rows[1] - rows[0]) if nr > 1 else 1
    sc = int(cols[1] - cols[0]) if nc > 1 else 1
    r0, c0 = int(rows[0]) - h, int(cols[0]) - h  # top-left of the first window

    def sat(x):  # summed-area table with a leading row and column of zeros
        t = np.zeros((x.shape[0] + 1, x.shape[1] + 1))
        np.cumsum(x, axis=0, out=t[1:, 1:])
        np.cumsum(t[1:, 1:], axis=1, out=t[1:, 1:])
        return t

    def rect(t, hr, hc, dr=0, dc=0):  # sums over hr x hc rectangles at the windows' top-left + (dr, dc)
        ra = slice(r0 + dr, r0 + dr + sr * (nr - 1) + 1, sr)
        rb = slice(r0 + dr + hr, r0 + dr + hr + sr * (nr - 1) + 1, sr)
        ca = slice(c0 + dc, c0 + dc + sc * (nc - 1) + 1, sc)
        cb = slice(c0 + dc + hc, c0 + dc + hc + sc * (nc - 1) + 1, sc)
        return t[rb, cb] - t[ra, cb] - t[rb, ca] + t[ra, ca]

    ta, tb = sat(A), sat(B)
    sa1, sb1 = rect(ta, N, N), rect(tb, N, N)
    sa2 = rect(sat(A * A), N, N) - sa1 * sa1 / nn
    sb2 = rect(sat(B * B), N, N) - sb1 * sb1 / nn
    ok = ((rect(sat(vA.astype(np.float64)), N, N) > nn - 0.5) & (rect(sat(vB.astype(np.float64)), N, N) > nn - 0.5)
          & (sa2 > flat_var * nn) & (sb2 > flat_var * nn))
    with np.errstate(invalid="ignore", divide="ignore"):
        norm = np.where(ok, 1.0 / np.sqrt(np.where(ok, sa2 * sb2, 1.0)), np.nan)
    ma, mb = sa1 / nn, sb1 / nn
    C = np.empty((n, n, nr, nc))
    for dr in range(-m, m + 1):
        for dc in range(-m, m + 1):
            hr, hc = N - abs(dr), N - abs(dc)
            ar, ac = max(0, -dr), max(0, -dc)  # the overlap in A, from the window's top-left
            # prod[y, x] = A[y + ar, x + ac] B[y + ar + dr, x + ac + dc]: its rectangle at the
            # windows' top-left is the overlap
            prod = A[ar:H - max(0, dr), ac:W - max(0, dc)] * B[max(0, dr):H - ar, max(0, dc):W - ac]
            out = C[dr + m, dc + m]
            out[...] = rect(sat(prod), hr, hc)
            out -= mb * rect(ta, hr, hc, ar, ac)
            out -= ma * rect(tb, hr, hc, ar + dr, ac + dc)
            out += (hr * hc) * ma * mb
            out *= norm
    return C.reshape(n, n, nr * nc), np.where(ok, sa2 / nn, 0.0)


def _grid(length: int, N: int, step: int) -> np.ndarray:
    """Centres of N-px windows that lie inside [0, length), ``step`` apart,
    the grid centred in the picture."""
    h = N // 2
    first, last = h, length - 1 - h
    if last < first:
        return np.zeros(0, dtype=np.int64)
    cnt = (last - first) // step + 1
    off = ((last - first) - (cnt - 1) * step) // 2
    return first + off + step * np.arange(cnt, dtype=np.int64)


def _fill_nearest(f: np.ndarray) -> np.ndarray:
    """NaN replaced by the nearest finite value (0 if there is none)."""
    bad = ~np.isfinite(f)
    if not bad.any():
        return f
    if bad.all():
        return np.zeros_like(f)
    idx = ndimage.distance_transform_edt(bad, return_distances=False, return_indices=True)
    return f[tuple(idx)]


def _grid_to_pixels(f: np.ndarray, rows: np.ndarray, cols: np.ndarray, H: int, W: int) -> np.ndarray:
    """Bilinear interpolation of a field on a regular grid to every pixel
    (constant beyond the outermost centres)."""
    sr = (rows[1] - rows[0]) if rows.size > 1 else 1
    sc = (cols[1] - cols[0]) if cols.size > 1 else 1
    r = (np.arange(H) - rows[0]) / sr
    c = (np.arange(W) - cols[0]) / sc
    rr, cc = np.meshgrid(r, c, indexing="ij")
    return ndimage.map_coordinates(f, [rr, cc], order=1, mode="nearest")


def _deform(img: np.ndarray, drow: np.ndarray, dcol: np.ndarray, sign: float, order: int):
    """Picture sampled at (r + sign drow/2, c + sign dcol/2) with a B-spline
    of ``order``; also the mask of samples inside the picture."""
    H, W = img.shape
    rr, cc = np.mgrid[0:H, 0:W].astype(np.float64)
    sr = rr + (0.5 * sign) * drow
    sc = cc + (0.5 * sign) * dcol
    inside = (sr >= -0.5) & (sr <= H - 0.5) & (sc >= -0.5) & (sc <= W - 0.5)
    return ndimage.map_coordinates(img, [sr, sc], order=order, mode="nearest"), inside


def civ_multipass(
    img_a: np.ndarray,
    img_b: np.ndarray,
    windows=MULTIPASS_WINDOWS,
    search: int = MULTIPASS_SEARCH,
    refine_search=MULTIPASS_REFINE,
    stride: int = 1,
    subpixel: Optional[str] = "gaussian",
    median_eps: float = 0.1,
    median_threshold: float = 2.0,
    smooth_predictor: bool = True,
    deform_order: int = 3,
    min_std: float = 0.0,
) -> CIVResult:
    """Multi-pass CIV with symmetric window deformation (the default).

    Pass 1 correlates ``windows[0]``-px windows of A with search areas of
    B that reach ``search`` + 1 px further along each axis (FFT, zero-mean
    and normalised at every lag, on a grid of windows[0]//4 px); peaks on
    the border of the lag range are rejected, so ``search`` px per axis is
    the largest displacement that can be followed.  Every field is
    validated by the normalised median test (neighbours a quarter window
    away); outliers, and textured windows whose correlation failed, are
    replaced by the median of their valid neighbours.  The field (smoothed
    over 3 x 3 grid points unless ``smooth_predictor`` is False) is
    interpolated bilinearly to every pixel, and both pictures are deformed
    by half of it in opposite directions (B-spline of ``deform_order``), A
    backwards and B forwards.  Each further pass correlates the deformed
    pictures at lags up to +-(``refine_search[p]`` + 1) px and adds the
    residual to the window average of the predictor (the deformation the
    window saw): pass 2 by extended search like pass 1 (robust where the
    first estimate is poor), the later ones with the same window in both
    pictures (:func:`_same_window_pass`: accurate once the residual is
    small, as grains cut by the window edge are cut alike in both).  The
    last pass runs on the output grid (every ``stride`` px).  Sub-pixel peaks:
    3-point fit along each axis (``subpixel``).

    Windows must lie inside the picture (no vector within windows[-1]//2
    px of an edge or wall).  A window is masked (NaN, status 2) when it is
    flat (no texture; ``min_std`` > 0: a grey-level standard deviation of
    at most min_std counts as flat) in picture A or in a deformed picture,
    when a deformed sample fell outside the picture, or (first pass) when
    the lags next to its peak reach outside the picture.  The displacement
    is that of the midpoint between the two frames (symmetric
    deformation), ``params['location'] = 'midpoint'``.

    Result: ``dx, dy`` the last pass's measurement with outliers removed
    (NaN), ``dx_fa, dy_fa`` the validated field with them replaced;
    ``status`` 0 measured, 1 replaced, 2 masked; ``cmax`` the correlation
    peak; ``params['passes']`` the counts of each pass.
    """
    t0 = time.perf_counter()
    a = np.asarray(img_a, dtype=np.float64)
    b = np.asarray(img_b, dtype=np.float64)
    if a.ndim != 2 or a.shape != b.shape:
        raise ValueError(f"CIV needs two 2-D pictures of equal shape, got {a.shape} and {b.shape}")
    windows = tuple(int(w) for w in windows)
    refine = tuple(int(s) for s in refine_search)
    if not windows:
        raise ValueError("windows must hold at least one window size")
    if any(w < 3 or w % 2 == 0 for w in windows):
        raise ValueError(f"window sizes must be odd and >= 3 px, got {windows}")
    if len(refine) < len(windows) - 1:
        refine = refine + (refine[-1] if refine else 2,) * (len(windows) - 1 - len(refine))
    search = int(search)
    stride = int(stride)
    if search < 1 or stride < 1 or any(s < 1 for s in refine):
        raise ValueError("search, refine_search and stride must be >= 1")
    if subpixel not in (None, "parabolic", "gaussian"):
        raise ValueError("subpixel must be None, 'parabolic' or 'gaussian'")
    H, W = a.shape
    if min(H, W) < max(windows):
        raise ValueError(f"pictures of {a.shape} are smaller than the largest window ({max(windows)} px); "
                         f"use smaller windows")
    flat_var = max(float(min_std) ** 2, 1e-10 * max(np.mean(a * a), np.mean(b * b)), 1e-300)
    # one global mean off each picture: ZNCC is unchanged, round-off is smaller
    a = a - a.mean()
    b = b - b.mean()
    margins = (search + 1,) + tuple(s + 1 for s in refine[:len(windows) - 1])
    rs = _RunSum()
    pr = np.zeros((H, W))
    pc = np.zeros((H, W))
    passes = []
    npass = len(windows)
    for p, (N, m) in enumerate(zip(windows, margins)):
        last = p == npass - 1
        step = stride if last else max(1, N // 4)
        rows, cols = _grid(H, N, step), _grid(W, N, step)
        if p == 0:
            C, var_a = _fft_pass(a, b, rows, cols, N, m, flat_var)
            pre_r = np.zeros((rows.size, cols.size))
            pre_c = np.zeros_like(pre_r)
        else:
            A, vA = _deform(a, pr, pc, -1.0, deform_order)
            B, vB = _deform(b, pr, pc, +1.0, deform_order)
            if p == 1:  # robust to a poor first estimate: extended search
                C, var_a = _fft_pass(A, B, rows, cols, N, m, flat_var, vA, vB)
            else:  # accurate once the residual is small: the same window in both
                C, var_a = _same_window_pass(A, B, vA, vB, rows, cols, N, m, flat_var)
            # the residual is relative to the deformation over the whole
            # window: add it to the predictor's window average
            sel = np.ix_(rows - N // 2, cols - N // 2)
            pre_r = _zone_tables(pr, N, rs)[sel] / (N * N)
            pre_c = _zone_tables(pc, N, rs)[sel] / (N * N)
        shape = (rows.size, cols.size)
        drow, dcol, cmax, code = _peaks(C, subpixel)
        code = code.reshape(shape)
        # masked: windows flat in picture A (as it is: deformation smears
        # texture into flat areas), flat or with samples from outside the
        # picture after deformation, or whose search is cut by the edge
        tex_a = _zone_tables(a * a, N, rs)[np.ix_(rows - N // 2, cols - N // 2)]
        s1 = _zone_tables(a, N, rs)[np.ix_(rows - N // 2, cols - N // 2)]
        textured = (tex_a - s1 * s1 / (N * N) > flat_var * N * N) & (var_a.reshape(shape) > 0) & (code != 2)
        ok = textured & (code == 0)
        fr = np.where(ok, pre_r + drow.reshape(shape), np.nan)
        fc = np.where(ok, pre_c + dcol.reshape(shape), np.nan)
        k = max(1, int(round(N / (4.0 * step))))  # neighbours a quarter window away
        out = normalized_median_test(fr, fc, k, median_eps, median_threshold)
        raw_r = np.where(out, np.nan, fr)
        raw_c = np.where(out, np.nan, fc)
        # replace outliers and failed textured windows by the median of the valid neighbours
        fin_r, fin_c = raw_r.copy(), raw_c.copy()
        for _ in range(3):
            ii, jj = np.nonzero(textured & ~np.isfinite(fin_r))
            if not ii.size:
                break
            mr, mc = _neighbour_medians(fin_r, fin_c, ii, jj, k)
            fin_r[ii, jj] = mr
            fin_c[ii, jj] = mc
        status = np.where(np.isfinite(raw_r), 0, np.where(np.isfinite(fin_r), 1, 2)).astype(np.int8)
        passes.append(dict(window=N, search=m - 1, stride=step, centres=int(ok.size),
                           textured=int(textured.sum()), no_peak=int((textured & (code == 1)).sum()),
                           outliers=int(out.sum()), replaced=int((status == 1).sum()),
                           masked=int((status == 2).sum())))
        if last:
            break
        gr, gc = _fill_nearest(fin_r), _fill_nearest(fin_c)
        if smooth_predictor and gr.size > 1:
            gr = ndimage.uniform_filter(gr, 3, mode="nearest")
            gc = ndimage.uniform_filter(gc, 3, mode="nearest")
        pr = _grid_to_pixels(gr, rows, cols, H, W)
        pc = _grid_to_pixels(gc, rows, cols, H, W)

    cm = cmax.reshape(shape)
    params = dict(method="multipass", windows=windows, search=search, refine_search=refine[:npass - 1],
                  stride=stride, subpixel=subpixel, median_eps=median_eps, median_threshold=median_threshold,
                  smooth_predictor=smooth_predictor, deform_order=deform_order, min_std=min_std,
                  location="midpoint",
                  followable=search, window=windows[-1], zone=windows[-1], footprint=windows[-1] // 2 + margins[-1],
                  passes=passes)
    return CIVResult(rows, cols, raw_c, -raw_r, np.where(ok, cm, np.nan), ok.astype(np.float64),
                     fin_c, -fin_r, params, time.perf_counter() - t0, status)


def civ(img_a: np.ndarray, img_b: np.ndarray, method: str = "multipass", **kw) -> CIVResult:
    """CIV between two pictures.  ``method`` 'multipass' (the default,
    :func:`civ_multipass`) or 'thesis' (eqs. 3.1-3.7, :func:`civ_thesis`);
    the other keyword arguments go to that function."""
    if method == "multipass":
        return civ_multipass(img_a, img_b, **kw)
    if method == "thesis":
        return civ_thesis(img_a, img_b, **kw)
    raise ValueError(f"method must be one of {METHODS}, got {method!r}")


# --------------------------------------------------------------------------
# frame spacing: is the displacement inside what the search can follow?
# --------------------------------------------------------------------------
#: pixel size of the thesis' camera [m]: the 5 x 8 cm cell on 512 x 1024 px
THESIS_PIXEL = (0.05 / 512, 0.08 / 1024)
#: the thesis compares CIV and simulation where grains move 0.9-3.2 d between frames
THESIS_DMIN, THESIS_DMAX = 0.9, 3.2
#: warn when the 90th-percentile displacement exceeds this fraction of the followable one
NEAR_SEARCH = 0.7
#: warn when more than this fraction of the textured windows gives no peak or an outlier
MAX_BAD_FRACTION = 0.15


def thesis_picture_size(cell_width: float, cell_height: float):
    """(width, height) in px of a picture of the cell at the thesis' pixel
    size (512 x 1024 for the 5 x 8 cm cell; 102 x 205 for 1 x 1.6 cm)."""
    return (max(1, int(round(cell_width / THESIS_PIXEL[0]))),
            max(1, int(round(cell_height / THESIS_PIXEL[1]))))


def bad_fraction(res: CIVResult) -> dict:
    """Fraction of the textured windows whose correlation found no peak
    inside the search or gave an outlier of the normalised median test.
    Multipass: windows of the first pass without a peak inside the search
    (does the search reach?), and both kinds in each later pass (where the
    first estimate was wrong, the second pass's search around it fails;
    the first pass's own outliers are not counted, as a coarse window
    meets them in a strong but smooth gradient);
    thesis: the raw field tested with neighbours one zone apart, with an
    acceptable fluctuation of 1 px for integer peaks (their resolution: a
    one-pixel step between neighbours is not an outlier) and the usual
    0.1 px with a sub-pixel fit."""
    if res.params.get("method") == "multipass":
        passes = res.params["passes"]
        out = dict(first_pass=passes[0]["no_peak"] / max(1, passes[0]["textured"]))
        for i, p in enumerate(passes[1:], start=2):
            out[f"pass_{i}"] = (p["no_peak"] + p["outliers"]) / max(1, p["textured"])
        return out
    k = max(1, int(res.params["zone"]) // int(res.params["stride"]))
    out = normalized_median_test(res.dx, res.dy, k, eps=1.0 if res.params.get("subpixel") is None else 0.1)
    return dict(raw_field=float(out.sum()) / max(1, int(np.isfinite(res.dx).sum())))


def _fmt_time(t: float) -> str:
    return f"{t * 1e3:.3g} ms" if t < 1 else f"{t:.3g} s"


def spacing_advice(dx, dy, followable: float, dt: Optional[float] = None, pixel_size=None,
                   grain_diameter: Optional[float] = None, bad: Optional[dict] = None,
                   measured: bool = True) -> dict:
    """Displacements (dx, dy) [px] against the search range and the thesis window.

    p50/p90 of max(|dx|, |dy|) over the finite points (the search is
    square) against the largest followable displacement F, and, with
    ``pixel_size`` (sx, sy) [m] and ``grain_diameter`` [m], p90 of |d| in
    diameters against the thesis window 0.9-3.2 d.  A warning is issued
    when p90 > 0.7 F (CIV then loses the fastest regions: a displacement
    beyond F is not found, and a measured one is capped near F), when
    p90 > 3.2 d, or when a fraction in ``bad`` (see :func:`bad_fraction`)
    exceeds 15 % (a displacement beyond the search gives no peak or a
    random one).  The suggested frame spacing scales ``dt`` so that p90
    stays below 0.7 F and 3.2 d (the fastest 10 % then move 0.9-3.2 d for
    the spacings in ``suggested_dt``); when the field is incoherent the
    measured displacement says little, and at most half the present
    spacing is suggested.  ``measured`` False: (dx, dy) is the true
    displacement (e.g. of the simulated grains), not capped by the search.
    Returns a dict with the numbers and a list of ``warnings`` (sentences).
    """
    dx = np.asarray(dx, dtype=np.float64)
    dy = np.asarray(dy, dtype=np.float64)
    ok = np.isfinite(dx) & np.isfinite(dy)
    F = float(followable)
    bad = dict(bad or {})
    out = dict(followable_px=F, dt=dt, n=int(ok.sum()), bad_fraction=bad, warnings=[])
    if not ok.any():
        out["warnings"].append("no valid displacement: check the pictures (texture, same scene)")
        return out
    axis = np.maximum(np.abs(dx[ok]), np.abs(dy[ok]))
    p50, p90 = float(np.percentile(axis, 50)), float(np.percentile(axis, 90))
    out.update(p50_px=p50, p90_px=p90, p90_over_followable=p90 / F)
    f_max = NEAR_SEARCH * F / p90 if p90 > 0 else np.inf  # spacing factor keeping p90 < 0.7 F
    f_lo = None
    p90_d = None
    if pixel_size is not None and grain_diameter:
        mag = np.hypot(dx[ok] * pixel_size[0], dy[ok] * pixel_size[1]) / grain_diameter
        p90_d = float(np.percentile(mag, 90))
        out["p90_diameters"] = p90_d
        if p90_d > 0:
            f_max = min(f_max, THESIS_DMAX / p90_d)
            f_lo = THESIS_DMIN / p90_d
    near = p90 > NEAR_SEARCH * F
    beyond = p90_d is not None and p90_d > THESIS_DMAX
    worst = max(bad.values()) if bad else 0.0
    incoherent = worst > MAX_BAD_FRACTION
    if incoherent:
        f_max = min(f_max, 0.5)
        f_lo = None
    if dt:
        out["suggested_dt_max"] = f_max * dt
        if f_lo is not None and f_lo < f_max:
            out["suggested_dt"] = [f_lo * dt, f_max * dt]
    if near or beyond or incoherent:
        what = []
        if incoherent:
            what.append(f"{worst:.0%} of the windows found no correlation peak inside the search or gave an "
                        f"outlier: grains probably move further than the search follows ({F:.3g} px per axis) "
                        f"or the pictures changed too much between the frames")
        if near:
            what.append(f"the 90th-percentile displacement, {p90:.2g} px along an axis, is {p90 / F:.0%} of the "
                        f"largest the search follows ({F:.3g} px)")
        if beyond:
            what.append(f"the fastest 10 % move more than {p90_d:.2g} grain diameters between frames "
                        f"(the thesis compares CIV where grains move {THESIS_DMIN}-{THESIS_DMAX} d)")
        msg = "; ".join(what)
        if dt:
            msg += f". Frames are {_fmt_time(dt)} apart: use frames at most {_fmt_time(f_max * dt)} apart"
            if "suggested_dt" in out:
                msg += (f" (the fastest 10 % then move {THESIS_DMIN}-{THESIS_DMAX} d for spacings of "
                        f"{_fmt_time(f_lo * dt)}-{_fmt_time(f_max * dt)})")
        else:
            msg += f". Use frames at most {f_max:.2g} times the present spacing apart"
        if incoherent:
            msg += " and check again: the measured displacement is unreliable here"
        elif near and measured:
            msg += "; the measured displacement is capped by the search, so the spacing may have to be shorter still"
        out["warnings"].append(msg)
    return out


def displacement_check(res: CIVResult, dt: Optional[float] = None, pixel_size=None,
                       grain_diameter: Optional[float] = None) -> dict:
    """:func:`spacing_advice` for the final field of a CIV result, with
    its followable displacement and its :func:`bad_fraction`."""
    return spacing_advice(res.dx_fa, res.dy_fa, res.params["followable"], dt, pixel_size, grain_diameter,
                          bad_fraction(res))


# --------------------------------------------------------------------------
# frame pair from the grains' own velocities (snapshots as camera frames)
# --------------------------------------------------------------------------
#: p90 displacement the automatic frame spacing aims at [grain diameters]
TARGET_D = 2.0


def grain_speed_percentiles(velocity, pixel_size, q: float = 90.0):
    """(p90 of |v| [m/s], p90 of max(|v_x|/s_x, |v_y|/s_y) [px/s]) of the
    grains' velocities (N, 2) for pixels of ``pixel_size`` (s_x, s_y) [m]:
    how far the fastest 10 % move per second in metres and along the
    worse axis of the square CIV search."""
    v = np.asarray(velocity, dtype=np.float64).reshape(-1, 2)
    v = v[np.all(np.isfinite(v), axis=1)]
    if v.size == 0:
        return 0.0, 0.0
    mag = np.hypot(v[:, 0], v[:, 1])
    axis = np.maximum(np.abs(v[:, 0]) / pixel_size[0], np.abs(v[:, 1]) / pixel_size[1])
    return float(np.percentile(mag, q)), float(np.percentile(axis, q))


def pick_frame_pair(times, k: int, p90_speed: float, grain_diameter: float, p90_px_speed: Optional[float] = None,
                    followable: float = MULTIPASS_SEARCH, spacing="auto", target: float = TARGET_D,
                    dmin: float = THESIS_DMIN, dmax: float = THESIS_DMAX) -> dict:
    """The partner of frame ``k`` among the snapshot ``times`` for CIV.

    With ``spacing`` 'auto' the partner is the later snapshot (the earlier
    ones only when ``k`` is the last) whose time difference dt puts the
    fastest 10 % of the grains, p90(|v|) dt, inside the thesis window
    ``dmin``-``dmax`` diameters (closest to ``target``, 2 d, in ratio) and
    never beyond NEAR_SEARCH (0.7) of the displacement the search follows
    (``p90_px_speed`` dt <= 0.7 ``followable`` px per axis).  When no
    snapshot reaches the window the nearest one is taken (the closest
    below the window, or the next snapshot when even that is too far) and
    a warning says which -out_interval gives the window.  A number
    ``spacing`` [s]: the snapshot whose time difference is closest to it.

    Returns a dict: a, b (the pair's indices, a < b), dt, spacing (the
    request), p90_diameters and p90_px (predicted displacement of the
    fastest 10 %), in_window, window_dt ([lo, hi] [s] of spacings that give
    the window, None for grains at rest), aim_dt (spacing giving ``target``
    within the search) and warnings (sentences)."""
    times = np.asarray(times, dtype=np.float64)
    n = times.size
    if n < 2:
        raise ValueError("CIV needs two snapshots")
    later = np.arange(k + 1, n)
    cand = later if later.size else np.arange(0, k)[::-1]
    dts = np.abs(times[cand] - times[k])
    d = p90_speed * dts / grain_diameter
    px = (p90_px_speed or 0.0) * dts
    ok_search = px <= NEAR_SEARCH * followable if p90_px_speed is not None else np.ones(dts.size, bool)
    inwin = (d >= dmin) & (d <= dmax) & ok_search
    out = dict(spacing=spacing, warnings=[], window_dt=None, aim_dt=None)
    dt_hi = np.inf
    if p90_speed > 0:
        dt_lo, dt_hi = dmin * grain_diameter / p90_speed, dmax * grain_diameter / p90_speed
        if p90_px_speed:
            dt_hi = min(dt_hi, NEAR_SEARCH * followable / p90_px_speed)
        aim = target * grain_diameter / p90_speed
        out["window_dt"] = [dt_lo, dt_hi] if dt_lo <= dt_hi else None
        out["aim_dt"] = float(min(aim, dt_hi))
    if spacing != "auto":
        i = int(np.argmin(np.abs(dts - float(spacing))))
    elif inwin.any():
        good = np.flatnonzero(inwin)
        i = int(good[np.argmin(np.abs(np.log(d[good] / target)))])
    elif ok_search.any() and (d[ok_search] > 0).any():
        # none inside: the followable one nearest to the window (in ratio)
        ok = np.flatnonzero(ok_search & (d > 0))
        miss = np.maximum(np.log(dmin / d[ok]), np.log(d[ok] / dmax))
        i = int(ok[np.argmin(miss)])
    else:
        i = 0  # even the nearest snapshot is too far: the shortest spacing there is
    j = int(cand[i])
    a, b = min(k, j), max(k, j)
    out.update(a=a, b=b, dt=float(dts[i]), p90_diameters=float(d[i]), p90_px=float(px[i]),
               in_window=bool(inwin[i]))
    if not out["in_window"]:
        t = _fmt_time(times[k]) if times[k] > 0 else "0"
        if p90_speed <= 0:
            out["warnings"].append(f"t = {t}: the grains are at rest, no frame spacing gives a displacement of "
                                   f"{dmin}-{dmax} d")
        elif out["window_dt"] is None:
            out["warnings"].append(
                f"t = {t}: the CIV search ({followable:g} px) cannot follow {dmin} d at these pixels: "
                f"use a larger search or finer pixels")
        else:
            lo, hi = out["window_dt"]
            what = (f"t = {t}: frames {_fmt_time(out['dt'])} apart move the fastest 10 % of the grains "
                    f"{out['p90_diameters']:.2g} d ({out['p90_px']:.2g} px)")
            if spacing != "auto":
                what += (f", outside {dmin}-{dmax} d within the search: use --frame-spacing auto or a spacing "
                         f"of {_fmt_time(lo)}-{_fmt_time(hi)}")
            elif d[i] > dmax or not ok_search[i] or (d > dmax).any() or (~ok_search).any():
                what += (f", and no snapshot after it gives {dmin}-{dmax} d within the search: the output is "
                         f"too coarse, write snapshots with -out_interval {out['aim_dt']:.3g} "
                         f"(at most {hi:.3g} s)")
            else:
                what += (f", short of {dmin}-{dmax} d even for the furthest snapshot: the snapshots end too "
                         f"soon after this time; frames {_fmt_time(lo)}-{_fmt_time(hi)} apart are needed, so "
                         f"run to t >= {times[k] + lo:.3g} s (any -out_interval up to {hi - lo:.3g} s "
                         f"gives such a pair)")
            out["warnings"].append(what)
    return out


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


def simulated_displacement(snap_a, snap_b, cam, top, left, size: int, location: str = "frame_a"):
    """Mean displacement (right, up) [px] of the grains in the boxes of
    size x size pixels whose top-left pixels are (top, left) (arrays of
    one shape), grains binned by their position in frame A ('frame_a') or
    at the midpoint between the frames ('midpoint'); NaN where a box holds
    no grain.  Boxes may reach outside the picture (nothing is there)."""
    disp = cam.displacement_to_pixels(snap_b.position - snap_a.position)
    where = snap_a.position if location == "frame_a" else 0.5 * (snap_a.position + snap_b.position)
    W, H = cam.width, cam.height
    col, row = cam.to_pixel(where[:, 0], where[:, 1])
    ci = np.floor(col).astype(np.int64)
    ri = np.floor(row).astype(np.int64)
    ok = (ci >= 0) & (ci < W) & (ri >= 0) & (ri < H)
    lin = ri[ok] * W + ci[ok]
    size = int(size)
    sums = []
    for w in (None, disp[ok, 0], disp[ok, 1]):
        grid = np.bincount(lin, w, minlength=W * H).reshape(H, W).astype(np.float64)
        table = np.zeros((H + 2 * size + 1, W + 2 * size + 1))  # summed-area table, padded by size
        table[size + 1:size + 1 + H, size + 1:size + 1 + W] = grid
        table = table.cumsum(0).cumsum(1)
        t = np.clip(np.asarray(top) + size, 0, H + size)
        l_ = np.clip(np.asarray(left) + size, 0, W + size)
        b, r = t + size, l_ + size
        sums.append(table[b, r] - table[t, r] - table[b, l_] + table[t, l_])
    cnt, sx, sy = sums
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(cnt > 0.5, sx / cnt, np.nan), np.where(cnt > 0.5, sy / cnt, np.nan)


def alpha_against_simulation(ux, uy, ux_sim, uy_sim, cam, grain_diameter: float, dmin: float = THESIS_DMIN,
                             dmax: float = THESIS_DMAX, interior=None) -> dict:
    """α = <|angle(u, u_sim)|> [deg] over the points where |u_sim| is
    between dmin and dmax grain diameters and u is finite (angles in
    physical units: px times the pixel size), also over ``interior`` (a
    mask) when given; median |u|/|u_sim|.  Displacements in px (right, up)."""
    ex, ey = ux * cam.sx, uy * cam.sy
    ex_sim, ey_sim = ux_sim * cam.sx, uy_sim * cam.sy
    dist = np.hypot(ex_sim, ey_sim) / grain_diameter
    ang = angle_error(ex, ey, ex_sim, ey_sim)
    with np.errstate(invalid="ignore"):
        sel = (np.isfinite(dist) & (dist >= dmin) & (dist <= dmax) & np.isfinite(ex) & np.isfinite(ey)
               & np.isfinite(ang))
    sel_in = sel & (True if interior is None else interior)
    a, a_in = ang[sel], ang[sel_in]

    def stat(f, x):
        return float(f(x)) if x.size else float("nan")

    ratio = np.hypot(ex, ey)[sel] / np.hypot(ex_sim, ey_sim)[sel]
    return dict(alpha_deg=stat(np.mean, a), median_deg=stat(np.median, a), n_points=int(a.size),
                alpha_interior_deg=stat(np.mean, a_in), median_interior_deg=stat(np.median, a_in),
                n_points_interior=int(a_in.size), magnitude_ratio_median=stat(np.median, ratio),
                selected=sel, angles=ang)


def civ_vs_simulation(
    snap_a,
    snap_b,
    width: Optional[int] = None,
    height: Optional[int] = None,
    mode: str = "tracers",
    supersample: int = 4,
    stride: Optional[int] = None,
    dmin: float = THESIS_DMIN,
    dmax: float = THESIS_DMAX,
    sim_window: Optional[int] = None,
    compare: str = "final",
    method: str = "multipass",
    interior_margin: Optional[int] = None,
    **civ_kw,
) -> dict:
    """Compare CIV on rendered pictures with the simulated grain motion.

    The two snapshots are rendered to camera pictures (default size: the
    thesis' pixel size, :func:`thesis_picture_size`), CIV is run
    (``method``), and the grains' displacement between the frames
    (permanent ids, in pixels) is averaged over the box of ``sim_window``
    px around every CIV centre (default: the method's last zone, 2i+1 for
    the thesis, the last window for multipass).  Grains are binned where
    the method locates its displacement: at their position in frame A
    (thesis) or at the midpoint between the frames (multipass, symmetric
    deformation).  α = <|arccos(u_civ.u_sim/(|u_civ||u_sim|))|> (degrees)
    over the centres where the simulated displacement is between ``dmin``
    and ``dmax`` mean grain diameters and CIV gives a vector; angles are
    taken in physical units (pixel displacements times the pixel size).
    ``alpha_interior_deg`` is the same over the centres at least
    ``interior_margin`` px (default: the method's footprint, half its last
    zone plus its search) from every picture edge -- the cell walls, as
    the picture frames the cell.

    ``compare`` = 'final' compares the final field (thesis: averaged,
    eqs. 3.6-3.7; multipass: validated, outliers replaced), 'raw' the
    per-zone maxima (multipass: outliers removed).  Returns a dict with
    alpha_deg, alpha_interior_deg, n_points, the frame-spacing check
    (:func:`displacement_check`, key 'spacing') and more.
    """
    from .io import Snapshot, read_snapshot
    from .render import Camera, render_snapshot

    sa = snap_a if isinstance(snap_a, Snapshot) else read_snapshot(snap_a, velocity=False)
    sb = snap_b if isinstance(snap_b, Snapshot) else read_snapshot(snap_b, velocity=False)
    if sa.n != sb.n or not np.array_equal(sa.id, sb.id):
        raise ValueError("the two snapshots do not hold the same grains")
    if width is None or height is None:
        tw, th = thesis_picture_size(sa.cell_width, sa.cell_height)
        width = tw if width is None else width
        height = th if height is None else height
    cam = Camera.for_snapshot(sa, width, height)
    img_a = render_snapshot(sa, width, height, mode, supersample)
    img_b = render_snapshot(sb, width, height, mode, supersample)
    if stride is not None:
        civ_kw["stride"] = stride
    res = civ(img_a, img_b, method=method, **civ_kw)
    nsim = int(res.params["zone"]) if sim_window is None else int(sim_window)

    if compare == "final":
        ux_civ, uy_civ = res.dx_fa, res.dy_fa
    elif compare == "raw":
        ux_civ, uy_civ = res.dx, res.dy
    else:
        raise ValueError("compare must be 'final' or 'raw'")
    h = nsim // 2
    top, left = np.meshgrid(res.rows - h, res.cols - h, indexing="ij")
    ux_sim, uy_sim = simulated_displacement(sa, sb, cam, top, left, 2 * h + 1, res.params["location"])
    margin = int(res.params["footprint"]) if interior_margin is None else int(interior_margin)
    rr, cc = np.meshgrid(res.rows, res.cols, indexing="ij")
    inner = (rr >= margin) & (rr < height - margin) & (cc >= margin) & (cc < width - margin)
    al = alpha_against_simulation(ux_civ, uy_civ, ux_sim, uy_sim, cam, sa.grain_diameter, dmin, dmax, inner)
    sel, ang = al.pop("selected"), al.pop("angles")

    dt = sb.time - sa.time
    spacing = displacement_check(res, dt, (cam.sx, cam.sy), sa.grain_diameter)
    # the same advice from the grains' own displacement (exact, not capped by the search)
    sim_spacing = spacing_advice(np.where(np.isfinite(ux_civ), ux_sim, np.nan), uy_sim, res.params["followable"],
                                 dt, (cam.sx, cam.sy), sa.grain_diameter, measured=False)
    return dict(
        method=res.params["method"],
        **al,
        interior_margin_px=margin,
        n_centres=int(res.dx.size),
        civ_seconds=res.seconds,
        picture_size=(int(width), int(height)),
        pixel_size=(cam.sx, cam.sy),
        sim_window=nsim,
        location=res.params["location"],
        spacing=spacing,
        sim_spacing=sim_spacing,
        civ=res,
        sim_dx=ux_sim,
        sim_dy=uy_sim,
        selected=sel,
        interior=inner,
        angles=ang,
    )
