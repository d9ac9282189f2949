"""Statistics of grain velocity and density fields (thesis chapter 6).

* velocity histograms (components and speed);
* binning of grain quantities on a regular grid (cell counts, mean
  velocities, area fraction);
* Fourier power spectra along x (row-averaged) and radially averaged, and
  the dominant wave number k = 2 pi / lambda [rad/m];
* the 2-D velocity autocorrelation C_alpha(d) of eq. 6.1, computed with
  zero-padded FFTs (non-periodic), plus a direct-summation reference.

Eq. 6.1 as implemented:

    C_a(d) = sum_r (u_a(r) - <u_a>)(u_a(r + d) - <u_a>) / sum_r (u_a(r) - <u_a>)^2

The sum in the numerator runs over the points r for which r and r + d are
both in the field (points outside are absent, i.e. zero after mean
subtraction); it is *not* divided by the number of overlapping pairs, so
C(0) = 1 and C falls off towards large |d| also because fewer pairs
overlap (the thesis' formula as written).  ``<u_a>`` is the mean over the
valid points; invalid points (NaN, e.g. empty bins) count as absent.
"""

from __future__ import annotations

from typing import Optional, Tuple

import numpy as np

__all__ = [
    "velocity_histogram",
    "bin_grains",
    "area_fraction",
    "power_spectrum_x",
    "power_spectrum_radial",
    "dominant_wavenumber",
    "mean_wavenumber",
    "autocorrelation_2d",
    "autocorrelation_2d_direct",
]


def velocity_histogram(velocity: np.ndarray, bins: int = 100, vrange: Optional[Tuple[float, float]] = None,
                       density: bool = True) -> dict:
    """Histograms of v_x, v_y and |v|.

    ``velocity`` (N, 2); returns dict with 'edges' and 'vx', 'vy' (common
    bins over ``vrange``, default symmetric about 0 covering all data) and
    'speed_edges', 'speed'.  ``density=True`` normalises to unit area.
    """
    v = np.asarray(velocity, dtype=np.float64)
    v = v[np.all(np.isfinite(v), axis=1)]
    if vrange is None:
        m = float(np.max(np.abs(v))) if v.size else 1.0
        m = m if m > 0 else 1.0
        vrange = (-m, m)
    hx, edges = np.histogram(v[:, 0], bins=bins, range=vrange, density=density)
    hy, _ = np.histogram(v[:, 1], bins=bins, range=vrange, density=density)
    sp = np.hypot(v[:, 0], v[:, 1])
    hs, sedges = np.histogram(sp, bins=bins, range=(0.0, max(abs(vrange[0]), abs(vrange[1]))), density=density)
    return dict(edges=edges, vx=hx, vy=hy, speed_edges=sedges, speed=hs,
                mean=v.mean(axis=0) if v.size else np.full(2, np.nan),
                std=v.std(axis=0) if v.size else np.full(2, np.nan))


def bin_grains(position: np.ndarray, values: Optional[np.ndarray], cell_width: float, cell_height: float,
               nx: int, ny: int, weights: Optional[np.ndarray] = None):
    """Average grain quantities in an nx x ny grid of cells covering the cell.

    Returns (mean, count): ``mean`` has shape (ny, nx[, k]) with row 0 at
    the *bottom* (y = 0, array orientation, not image orientation), NaN in
    empty cells; ``count`` (ny, nx) is the number (or summed weight) of
    grains per cell.  ``values`` may be None (then only counts).
    """
    pos = np.asarray(position, dtype=np.float64)
    ix = np.clip((pos[:, 0] / cell_width * nx).astype(np.int64), 0, nx - 1)
    iy = np.clip((pos[:, 1] / cell_height * ny).astype(np.int64), 0, ny - 1)
    lin = iy * nx + ix
    w = np.ones(pos.shape[0]) if weights is None else np.asarray(weights, dtype=np.float64)
    cnt = np.bincount(lin, weights=w, minlength=nx * ny).reshape(ny, nx)
    if values is None:
        return None, cnt
    vals = np.asarray(values, dtype=np.float64)
    flat = vals.reshape(vals.shape[0], -1)
    out = np.empty((ny * nx, flat.shape[1]))
    for k in range(flat.shape[1]):
        out[:, k] = np.bincount(lin, weights=w * flat[:, k], minlength=nx * ny)
    with np.errstate(invalid="ignore", divide="ignore"):
        out = out / cnt.reshape(-1, 1)
    out[cnt.reshape(-1) == 0] = np.nan
    out = out.reshape((ny, nx) + vals.shape[1:])
    return out, cnt


def area_fraction(position, radius, cell_width, cell_height, nx, ny):
    """2-D solid (area) fraction per grid cell: sum of disk areas of the
    grains whose centre lies in the cell, over the cell area.  (ny, nx),
    row 0 at the bottom."""
    _, a = bin_grains(position, None, cell_width, cell_height, nx, ny,
                      weights=np.pi * np.asarray(radius) ** 2)
    return a / ((cell_width / nx) * (cell_height / ny))


def power_spectrum_x(field: np.ndarray, dx: float, detrend: bool = True):
    """Power spectrum along x (axis 1), averaged over rows.

    Each row has its mean removed (``detrend``); NaNs are set to the row
    mean and rows without any finite value are left out.  Returns
    (k [rad/m], P) for k = 2 pi m / (nx dx), m = 0..nx/2.
    """
    f = np.array(field, dtype=np.float64)
    if f.ndim == 1:
        f = f[None, :]
    f = f[np.isfinite(f).any(axis=1)]
    if f.shape[0] == 0:
        raise ValueError("power_spectrum_x: the field has no finite value")
    rowmean = np.nanmean(f, axis=1, keepdims=True)
    f = np.where(np.isfinite(f), f, rowmean)
    if detrend:
        f = f - rowmean
    nx = f.shape[1]
    F = np.fft.rfft(f, axis=1)
    P = np.mean(np.abs(F) ** 2, axis=0) / nx
    k = 2.0 * np.pi * np.fft.rfftfreq(nx, d=dx)
    return k, P


def power_spectrum_radial(field: np.ndarray, dx: float, dy: float, nbins: Optional[int] = None):
    """Radially averaged 2-D power spectrum (periodic FFT of the mean-removed
    field).  Returns (k [rad/m] bin centres, P)."""
    f = np.array(field, dtype=np.float64)
    m = np.nanmean(f)
    f = np.where(np.isfinite(f), f, m) - m
    ny, nx = f.shape
    P2 = np.abs(np.fft.fft2(f)) ** 2 / (nx * ny)
    kx = 2 * np.pi * np.fft.fftfreq(nx, d=dx)
    ky = 2 * np.pi * np.fft.fftfreq(ny, d=dy)
    kk = np.hypot(*np.meshgrid(kx, ky))
    kmax = min(np.pi / dx, np.pi / dy)
    dk = max(2 * np.pi / (nx * dx), 2 * np.pi / (ny * dy))
    nb = int(kmax / dk) if nbins is None else int(nbins)
    edges = np.linspace(0.0, kmax, nb + 1)
    idx = np.digitize(kk.ravel(), edges) - 1
    ok = (idx >= 0) & (idx < nb)
    s = np.bincount(idx[ok], weights=P2.ravel()[ok], minlength=nb)
    c = np.bincount(idx[ok], minlength=nb)
    with np.errstate(invalid="ignore", divide="ignore"):
        P = s / c
    return 0.5 * (edges[1:] + edges[:-1]), P


def dominant_wavenumber(k: np.ndarray, P: np.ndarray, kmin: float = 0.0) -> Tuple[float, float]:
    """Wave number of the largest power for k > kmin (k = 0 excluded).
    Returns (k*, wavelength 2 pi / k*)."""
    k = np.asarray(k)
    P = np.asarray(P)
    ok = (k > max(kmin, 0.0)) & np.isfinite(P)
    if not ok.any():
        return float("nan"), float("nan")
    j = np.flatnonzero(ok)[np.argmax(P[ok])]
    return float(k[j]), float(2 * np.pi / k[j])


def mean_wavenumber(k: np.ndarray, P: np.ndarray, kmin: float = 0.0) -> float:
    """Power-weighted mean wave number sum k P / sum P over k > kmin (k = 0
    excluded): the spectral centroid, which moves smoothly as structures
    coarsen where the peak of a noisy spectrum jumps between bins.  NaN when
    there is no power."""
    k = np.asarray(k, dtype=np.float64)
    P = np.asarray(P, dtype=np.float64)
    ok = (k > max(kmin, 0.0)) & np.isfinite(P)
    tot = float(np.sum(P[ok]))
    if not ok.any() or tot <= 0:
        return float("nan")
    return float(np.sum(k[ok] * P[ok]) / tot)


def _prepare(u: np.ndarray):
    u = np.asarray(u, dtype=np.float64)
    if u.ndim != 2:
        raise ValueError("autocorrelation needs a 2-D field")
    valid = np.isfinite(u)
    if not valid.any():
        raise ValueError("field has no valid point")
    mean = u[valid].mean()
    f = np.where(valid, u - mean, 0.0)
    return f, valid


def autocorrelation_2d(u: np.ndarray) -> np.ndarray:
    """C(d) of eq. 6.1 by zero-padded FFT.

    ``u`` (ny, nx) (NaN = absent).  Returns an array (2 ny - 1, 2 nx - 1);
    element [ny - 1 + dj, nx - 1 + di] is C for the lag d = (di, dj) in
    grid units (x = column, y = row), so the centre is d = 0 with C = 1.
    """
    f, _ = _prepare(u)
    ny, nx = f.shape
    sy, sx = 2 * ny - 1, 2 * nx - 1  # enough zero padding: no wrap-around
    F = np.fft.rfft2(f, s=(sy, sx))
    corr = np.fft.irfft2(F * np.conj(F), s=(sy, sx))
    # corr[dj, di] = sum_r f(r) f(r + d) for d >= 0; negative lags wrap to
    # the end: shift so that lag 0 sits at (ny - 1, nx - 1)
    corr = np.roll(corr, (ny - 1, nx - 1), axis=(0, 1))
    norm = float(np.sum(f * f))
    if norm == 0.0:
        raise ValueError("field is constant: C(d) undefined")
    return corr / norm


def autocorrelation_2d_direct(u: np.ndarray) -> np.ndarray:
    """Reference implementation of eq. 6.1 by direct summation (slow,
    O(N^2); for tests on small arrays)."""
    f, _ = _prepare(u)
    ny, nx = f.shape
    out = np.zeros((2 * ny - 1, 2 * nx - 1))
    norm = float(np.sum(f * f))
    for dj in range(-(ny - 1), ny):
        for di in range(-(nx - 1), nx):
            r0 = max(0, -dj)
            r1 = min(ny, ny - dj)
            c0 = max(0, -di)
            c1 = min(nx, nx - di)
            out[ny - 1 + dj, nx - 1 + di] = np.sum(f[r0:r1, c0:c1] * f[r0 + dj:r1 + dj, c0 + di:c1 + di])
    return out / norm
