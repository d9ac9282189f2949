"""Mixing measures of thesis section 6.2.

Excess path length (eq. 6.2) of the N lowest grains at t = 0:

    r(t_s) = (1/N) sum_i sum_{j=1..s} |r_i(t_j) - r_i(t_{j-1})| - |r_c(t_s) - r_c(0)|

with r_c the centre of mass of those N grains (mass-weighted, grain mass
proportional to radius^2 in the 2-D model; ``weighted=False`` gives the
plain mean) and Delta r_c(t) = |r_c(t) - r_c(0)|.  The path length is the
sum over the *output* frames, so it depends on the output interval
(a coarse interval under-estimates wiggly paths).

Pair separation: among the M lowest grains at t = 0, the pairs closer
than ``max_sep`` (default 2 mean diameters) at t = 0;

    Delta d(t) = < |(r_i - r_j)(t) - (r_i - r_j)(0)| >_pairs   (kind='vector', default)

the mean change of the pair vector, which grows as t^(1/2) for diffusive,
t for ballistic and t^(3/2) for Richardson separation.  The thesis calls
Delta d "the average relative distance of particle pairs"; the other
readings are ``kind='distance'`` (<|r_ij(t)|> - <|r_ij(0)|>) and
``kind='absolute'`` (<|r_ij(t)|>).  The series is cut before the first
frame where any grain of the M set is within ``stop`` (default 10 mean
diameters) of the bottom wall.

Power law: Delta d = a t^b fitted by least squares of log Delta d on
log t; the standard error of b from the residuals,
se_b = sqrt(sum res^2 / (n - 2) / sum (log t - <log t>)^2).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from .io import Series

__all__ = [
    "lowest",
    "excess_path_length",
    "pair_separation",
    "fit_power_law",
    "PowerLawFit",
]


def lowest(position0: np.ndarray, n: int) -> np.ndarray:
    """Indices of the n grains with the smallest y (ties by index)."""
    y = np.asarray(position0)[:, 1]
    n = min(int(n), y.size)
    return np.argsort(y, kind="stable")[:n]


def _times_positions(series_or_times, positions=None):
    if isinstance(series_or_times, Series):
        return series_or_times.times, series_or_times.position
    if positions is None:
        raise TypeError("give a Series, or times and positions")
    return np.asarray(series_or_times, dtype=np.float64), np.asarray(positions, dtype=np.float64)


def excess_path_length(series, positions=None, n: int = 8000, radius=None, weighted: bool = True):
    """Eq. 6.2.

    ``series``: a :class:`gritpy.io.Series` (or times (T,) with
    ``positions`` (T, N, 2)).  Returns dict with t (T,), excess r(t) (T,),
    path (mean path length), drop (|r_c(t) - r_c(0)|), com (T, 2), and the
    indices of the grains used.
    """
    t, pos = _times_positions(series, positions)
    if radius is None and isinstance(series, Series):
        radius = series.radius
    sel = lowest(pos[0], n)
    p = pos[:, sel, :]
    step = np.linalg.norm(np.diff(p, axis=0), axis=2)  # (T-1, n)
    path = np.concatenate([[0.0], np.cumsum(step.mean(axis=1))])
    if weighted and radius is not None:
        w = np.asarray(radius, dtype=np.float64)[sel] ** 2
    else:
        w = np.ones(sel.size)
    com = np.einsum("tnk,n->tk", p, w) / w.sum()
    drop = np.linalg.norm(com - com[0], axis=1)
    return dict(t=t, excess=path - drop, path=path, drop=drop, com=com, grains=sel)


def pair_separation(series, positions=None, m: int = 600, max_sep: Optional[float] = None,
                    stop: Optional[float] = None, diameter: Optional[float] = None,
                    kind: str = "vector"):
    """Pair separation Delta d(t) (see module doc).

    ``max_sep`` and ``stop`` default to 2 and 10 mean diameters (the
    ``diameter`` argument or the series' grain_diameter).  Returns dict with
    t, dd (Delta d), n_pairs, pairs (P, 2), n_frames_used and stop_time (the
    time of the first frame excluded, None if none was).
    """
    t, pos = _times_positions(series, positions)
    if diameter is None:
        if not isinstance(series, Series):
            raise TypeError("give diameter= when not passing a Series")
        diameter = series.grain_diameter
    max_sep = 2.0 * diameter if max_sep is None else max_sep
    stop = 10.0 * diameter if stop is None else stop
    sel = lowest(pos[0], m)
    p = pos[:, sel, :]
    # pairs closer than max_sep at t = 0 (m <= a few thousand: dense is fine)
    d0 = p[0, :, None, :] - p[0, None, :, :]
    dist0 = np.linalg.norm(d0, axis=2)
    ii, jj = np.nonzero(np.triu(dist0 < max_sep, k=1))
    if ii.size == 0:
        raise ValueError("no pair closer than max_sep at t = 0")
    # stop before the first frame where a grain of the set is near the bottom
    near = np.any(p[:, :, 1] < stop, axis=1)
    if near[0]:
        raise ValueError("a grain of the set starts within the stop distance of the bottom")
    nt = int(np.argmax(near)) if near.any() else p.shape[0]
    rij = p[:nt, ii, :] - p[:nt, jj, :]
    if kind == "vector":
        dd = np.linalg.norm(rij - rij[0], axis=2).mean(axis=1)
    elif kind == "distance":
        dist = np.linalg.norm(rij, axis=2)
        dd = dist.mean(axis=1) - dist[0].mean()
    elif kind == "absolute":
        dd = np.linalg.norm(rij, axis=2).mean(axis=1)
    else:
        raise ValueError("kind must be 'vector', 'distance' or 'absolute'")
    return dict(t=t[:nt], dd=dd, n_pairs=int(ii.size), pairs=np.column_stack([sel[ii], sel[jj]]),
                n_frames_used=nt, stop_time=float(t[nt]) if nt < t.size else None)


@dataclass
class PowerLawFit:
    """Delta d = a t^b on [tmin, tmax]."""

    a: float
    b: float
    se_b: float
    se_log_a: float
    n: int
    tmin: float
    tmax: float
    residual_std: float

    def __call__(self, t):
        return self.a * np.asarray(t, dtype=np.float64) ** self.b

    def as_dict(self):
        return dict(a=self.a, b=self.b, se_b=self.se_b, se_log_a=self.se_log_a, n=self.n,
                    tmin=self.tmin, tmax=self.tmax, residual_std=self.residual_std)


def fit_power_law(t, y, tmin: Optional[float] = None, tmax: Optional[float] = None) -> PowerLawFit:
    """Least-squares fit of log y = log a + b log t over tmin <= t <= tmax
    (points with t <= 0 or y <= 0 are skipped).  Needs >= 3 points."""
    t = np.asarray(t, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    ok = (t > 0) & (y > 0) & np.isfinite(t) & np.isfinite(y)
    if tmin is not None:
        ok &= t >= tmin
    if tmax is not None:
        ok &= t <= tmax
    n = int(ok.sum())
    if n < 3:
        raise ValueError(f"power-law fit needs at least 3 points with t, y > 0 in the window, has {n}")
    x = np.log(t[ok])
    z = np.log(y[ok])
    xm = x.mean()
    sxx = np.sum((x - xm) ** 2)
    b = np.sum((x - xm) * (z - z.mean())) / sxx
    la = z.mean() - b * xm
    res = z - (la + b * x)
    s2 = np.sum(res ** 2) / (n - 2)
    se_b = np.sqrt(s2 / sxx)
    se_la = np.sqrt(s2 * (1.0 / n + xm ** 2 / sxx))
    return PowerLawFit(a=float(np.exp(la)), b=float(b), se_b=float(se_b), se_log_a=float(se_la), n=n,
                       tmin=float(t[ok].min()), tmax=float(t[ok].max()), residual_std=float(np.sqrt(s2)))
