"""Mixing measures of thesis section 6.2 (figs 6.4 and 6.5).

Excess path length (eq. 6.2) of the N lowest grains at t = 0:

    r(t_s) = (1/N) sum_i sum_{j=1..s} |r_i(t_j) - r_i(t_{j-1})| - |r_c(t_s) - r_c(0)|

with r_c the centre of mass of those N grains (mass-weighted, grain mass
proportional to radius^2 in the 2-D model; ``weighted=False`` gives the
plain mean) and Delta r_c(t) = |r_c(t) - r_c(0)|.  The path length is the
sum over the frames used, so it depends on the frame interval: a coarse
interval cuts the corners of wiggly paths.  ``frame_interval`` subsamples
the frames (:func:`subsample_frames`); its default, 'camera', is the
thesis' air camera interval, 1 ms (1000 fps, thesis section 3.1;
:func:`resolve_frame_interval`, docs/thesis.md section 5);
:func:`excess_path_vs_interval` gives r(Delta r_c) for several intervals.

Pair separation: among the M lowest grains at t = 0, the pairs closer than
``max_sep`` (default 2 mean diameters) at t = 0.  Three readings of the
thesis' Delta d (``docs/thesis.md``, "Pair separation: which Delta d"):

    kind='mean'         Delta d(t) = < |r_ij(t)| >                  (default: the thesis')
    kind='vector'       Delta d(t) = < |r_ij(t) - r_ij(0)| >
    kind='mean-change'  Delta d(t) = < |r_ij(t)| > - < |r_ij(0)| >

with r_ij = r_i - r_j and <.> the mean over the pairs.  ('absolute' and
'distance', the names of an earlier version, are accepted for 'mean' and
'mean-change'.)  :func:`pair_separation` returns all three.  The series is
cut before the first frame in which any grain of the M set is within
``stop`` (default 10 mean diameters) of the bottom wall.

Power law: Delta d = a t^b fitted by least squares of log Delta d on log t
(:func:`fit_power_law`); a continuous two-segment fit for a crossover
(:func:`fit_broken_power_law`); a spatial block bootstrap over the pairs
(:func:`bootstrap_exponent`); the spread over seeds (:func:`seed_spread`).

Counts: the thesis' 8000 and 600 grains are counts in a cell of 180 000
grains; :func:`scaled_count` turns them into the same fraction of a smaller
cell (or takes an absolute count and says when it is capped).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Optional, Sequence, Union

import numpy as np

from .io import Series

__all__ = [
    "THESIS_GRAINS",
    "THESIS_N_EXCESS",
    "THESIS_M_PAIRS",
    "THESIS_LAYER_PER_M",
    "PAIR_KINDS",
    "CountChoice",
    "scaled_count",
    "lowest",
    "THESIS_FRAME_INTERVAL",
    "resolve_frame_interval",
    "subsample_frames",
    "excess_path_length",
    "excess_path_vs_interval",
    "pair_separation",
    "time_origin",
    "local_slope",
    "fit_power_law",
    "fit_broken_power_law",
    "bootstrap_exponent",
    "seed_spread",
    "exponent_crossings",
    "viscosity_from_options",
    "layer_thickness",
    "layer_mixing_entropy",
    "interface_heights",
    "interface_roughness",
    "PowerLawFit",
    "BrokenPowerLawFit",
]

#: grains in the thesis' simulations (5 cm x 8 cm cell, 140 um, chapter 3)
THESIS_GRAINS = 180000
#: grains of the excess path length (thesis fig. 6.4, eq. 6.2)
THESIS_N_EXCESS = 8000
#: grains of the pair separation, "the first two particle layers" (fig. 6.5)
THESIS_M_PAIRS = 600

#: canonical pair-separation kinds; aliases of an earlier version
PAIR_KINDS = ("mean", "vector", "mean-change")
_KIND_ALIASES = {"absolute": "mean", "distance": "mean-change"}


def _kind(kind: str) -> str:
    k = _KIND_ALIASES.get(kind, kind)
    if k not in PAIR_KINDS:
        raise ValueError(f"kind must be one of {', '.join(PAIR_KINDS)} (or absolute, distance), not {kind!r}")
    return k


# --------------------------------------------------------------------------
# grain counts
# --------------------------------------------------------------------------
@dataclass
class CountChoice:
    """A grain count chosen for a cell of ``total`` grains."""

    count: int
    requested: str
    total: int
    rule: str  # 'fraction' | 'layers' | 'absolute' | 'capped'
    #: the thesis' count for this analysis and its cell's grains, for the hint
    thesis_count: Optional[int] = None
    thesis_total: int = THESIS_GRAINS

    def hint(self) -> Optional[str]:
        """For an absolute count on a cell that is not the thesis' size: the
        thesis' fraction of this cell (what 'auto' gives)."""
        if self.rule not in ("absolute", "capped") or not self.thesis_count or self.total == self.thesis_total:
            return None
        same = max(2, min(self.total, int(round(self.thesis_count / self.thesis_total * self.total))))
        return (f"the thesis' {self.thesis_count} are {100.0 * self.thesis_count / self.thesis_total:.3g} % of "
                f"its {self.thesis_total} grains; the same fraction of this cell is {same} (the default, auto)")

    def describe(self, what: str) -> str:
        text = self._describe(what)
        h = self.hint()
        return text if h is None else f"{text}; {h}"

    def _describe(self, what: str) -> str:
        pct = 100.0 * self.count / self.total if self.total else 0.0
        if self.rule == "fraction":
            return f"{what}: {self.count} of {self.total} grains ({pct:.3g} %, {self.requested})"
        if self.rule == "layers":
            return (f"{what}: {self.count} of {self.total} grains ({pct:.3g} %, {self.requested} of "
                    f"{THESIS_LAYER_PER_M * 0.01:.0f} grains per cm of width)")
        if self.rule == "capped":
            return (f"{what}: {self.requested} requested but the cell holds only {self.total} grains: "
                    f"using all {self.count}")
        return f"{what}: {self.count} of {self.total} grains ({pct:.3g} %, absolute count)"

    def as_dict(self):
        return dict(count=self.count, requested=self.requested, total=self.total, rule=self.rule)


#: grains in one "particle layer" per metre of cell width: the thesis' 600
#: grains are "the first two particle layers" of its 5 cm cell
THESIS_LAYER_PER_M = THESIS_M_PAIRS / 2 / 0.05


def scaled_count(spec: Union[None, int, float, str], total: int, thesis_count: int,
                 thesis_total: int = THESIS_GRAINS, cell_width: Optional[float] = None) -> CountChoice:
    """The number of grains to use in a cell of ``total`` grains.

    ``spec``:
      * None or 'auto': the thesis' fraction, thesis_count / thesis_total
        (8000 of 180 000 = 4.44 %, 600 of 180 000 = 0.333 %) of ``total``,
        at least 2;
      * 'P%' (e.g. '4.44%'): that percentage of ``total``;
      * 'Llayers' (e.g. '2layers'): L of the thesis' particle layers
        across ``cell_width`` (600 grains = 2 layers of the 5 cm cell, so
        300 grains per layer per 5 cm: 2 layers of a 1 cm cell = 120);
      * an integer (or a digit string): that absolute count; capped at
        ``total``, and then the rule is 'capped' so callers can say so.
    """
    total = int(total)
    if total < 1:
        raise ValueError("the cell holds no grain")
    if isinstance(spec, str) and spec.strip().lower().endswith("layers"):
        if cell_width is None:
            raise ValueError("a count in layers needs the cell width")
        try:
            nl = float(spec.strip()[:-6])
        except ValueError:
            raise ValueError(f"bad grain count {spec!r}: expected N, P%, Llayers or auto") from None
        if nl <= 0:
            raise ValueError(f"bad grain count {spec!r}: the number of layers must be positive")
        c = int(round(nl * THESIS_LAYER_PER_M * cell_width))
        rule = "capped" if c > total else "layers"
        return CountChoice(max(2, min(c, total)), spec.strip(), total, rule)
    if spec is None or (isinstance(spec, str) and spec.strip().lower() == "auto"):
        frac = thesis_count / thesis_total
        c = int(round(frac * total))
        return CountChoice(max(2, min(c, total)), f"{thesis_count}/{thesis_total} of the cell", total, "fraction")
    if isinstance(spec, str):
        s = spec.strip()
        if s.endswith("%"):
            try:
                p = float(s[:-1])
            except ValueError:
                raise ValueError(f"bad grain count {spec!r}: expected N, P% or auto") from None
            if not 0 < p <= 100:
                raise ValueError(f"bad grain count {spec!r}: the percentage must be in (0, 100]")
            c = int(round(p / 100.0 * total))
            return CountChoice(max(2, min(c, total)), s, total, "fraction")
        try:
            spec = int(s)
        except ValueError:
            raise ValueError(f"bad grain count {spec!r}: expected N, P% or auto") from None
    if isinstance(spec, float) and not float(spec).is_integer():
        raise ValueError(f"bad grain count {spec!r}: an absolute count must be an integer")
    n = int(spec)
    if n < 2:
        raise ValueError(f"bad grain count {spec!r}: need at least 2 grains")
    if n > total:
        return CountChoice(total, str(n), total, "capped", thesis_count, thesis_total)
    return CountChoice(n, str(n), total, "absolute", thesis_count, thesis_total)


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


# --------------------------------------------------------------------------
# excess path length, eq. 6.2
# --------------------------------------------------------------------------
#: frame interval of eq. 6.2 by default [s]: the thesis' camera took 1000 fps
#: in air (50 fps in water/glycerol, section 3.1); the simulated sweep of
#: fig. 6.4 is the air system with the viscosity raised, and one interval
#: for all its curves keeps them comparable (docs/thesis.md section 5)
THESIS_FRAME_INTERVAL = 1e-3
#: the camera's other rate, for water/glycerol experiments
THESIS_FRAME_INTERVAL_GLYCEROL = 20e-3


def resolve_frame_interval(spec, times):
    """The frame interval [s] that eq. 6.2 uses for these frame ``times``,
    and a note for the user (or None).

    ``spec``: 'camera' -> THESIS_FRAME_INTERVAL (1 ms); 'glycerol' ->
    20 ms; None, 'all', 'every' or 0 -> every frame (returned as None); a
    number [s] -> that interval.  When the output
    is coarser than the camera interval the camera cannot be imitated:
    every frame is used and the note says so (the excess path is then an
    underestimate: by 2-7 % at 5 ms before landing on grit's air-viscosity
    runs, docs/thesis.md section 9).  An explicit interval finer than the output stays an error
    (:func:`subsample_frames`)."""
    t = np.asarray(times, dtype=np.float64)
    key = spec.strip().lower() if isinstance(spec, str) else None
    if spec is None or key in ("all", "every", "none"):
        return None, None
    if key not in ("camera", "glycerol"):
        try:
            value = float(spec)
        except ValueError:
            raise ValueError(f"bad frame interval {spec!r}: expected camera, glycerol, all or seconds") from None
        return (value, None) if value > 0 else (None, None)
    want = THESIS_FRAME_INTERVAL if key == "camera" else THESIS_FRAME_INTERVAL_GLYCEROL
    name = "the thesis' camera interval" if key == "camera" else "the thesis' water/glycerol camera interval"
    if t.size < 2:
        return None, None
    dt_out = float(np.median(np.diff(t)))
    if dt_out > want * (1 + 1e-6):
        return None, (f"output every {dt_out * 1e3:.3g} ms is coarser than {name} ({want * 1e3:.3g} ms): "
                      f"eq. 6.2 sums every frame, which shortens wiggly paths (write snapshots at least "
                      f"every {want * 1e3:.3g} ms with -out_interval)")
    k = want / dt_out
    note = None
    if abs(k - round(k)) > 1e-3:
        note = (f"{name} ({want * 1e3:.3g} ms) is not a multiple of the output interval "
                f"({dt_out * 1e3:.3g} ms): the nearest frames are used")
    return want, note


def subsample_frames(times, interval: Optional[float]) -> np.ndarray:
    """Indices of the frames spaced by ``interval`` [s]: the first frame,
    then for k = 1, 2, ... the frame nearest to t_0 + k interval (each
    frame at most once, in order).  ``interval`` None or <= 0: all frames.

    With equally spaced output at dt and interval = k dt this is every
    k-th frame.  The interval must be at least the output interval
    (a finer one cannot be made up); a ValueError says so."""
    t = np.asarray(times, dtype=np.float64)
    if interval is None or interval <= 0 or t.size < 2:
        return np.arange(t.size)
    dt_out = float(np.median(np.diff(t)))
    if interval < dt_out * (1 - 1e-6):
        raise ValueError(f"frame interval {interval:g} s is finer than the output interval {dt_out:g} s")
    targets = t[0] + interval * np.arange(0, int(np.floor((t[-1] - t[0]) / interval + 1e-9)) + 1)
    out = []  # the nearest frame to each target, each frame once
    for tg in targets:
        j = int(np.argmin(np.abs(t - tg)))
        if not out or j > out[-1]:
            out.append(j)
    return np.asarray(out, dtype=np.int64)


def excess_path_length(series, positions=None, n: int = 8000, radius=None, weighted: bool = True,
                       frame_interval: Union[None, float, str] = "camera"):
    """Eq. 6.2.

    ``series``: a :class:`gritpy.io.Series` (or times (T,) with
    ``positions`` (T, N, 2)).  ``frame_interval``: sum the path over
    frames this far apart [s] (:func:`subsample_frames`); 'camera'
    (default): the thesis' 1 ms, or every frame when the output is
    coarser; None, 0 or 'all': every frame (:func:`resolve_frame_interval`).
    Returns dict with t, excess r(t), path (mean path length), drop
    (|r_c(t) - r_c(0)|), com (T', 2), frames (indices used), the grain
    indices used, the interval (the median spacing of the frames used) and
    interval_note (why the interval differs from the one asked for, or None).
    """
    t, pos = _times_positions(series, positions)
    if radius is None and isinstance(series, Series):
        radius = series.radius
    frame_interval, note = resolve_frame_interval(frame_interval, t)
    frames = subsample_frames(t, frame_interval)
    t = t[frames]
    sel = lowest(pos[0], n)
    p = pos[frames][:, sel, :]
    step = np.linalg.norm(np.diff(p, axis=0), axis=2)  # (T-1, n)
    path = np.concatenate([[0.0], np.cumsum(step.mean(axis=1))])
    if weighted and radius is not None:
        w = np.asarray(radius, dtype=np.float64)[sel] ** 2
    else:
        w = np.ones(sel.size)
    com = np.einsum("tnk,n->tk", p, w) / w.sum()
    drop = np.linalg.norm(com - com[0], axis=1)
    interval = float(np.median(np.diff(t))) if t.size > 1 else float("nan")
    return dict(t=t, excess=path - drop, path=path, drop=drop, com=com, grains=sel, frames=frames,
                interval=interval, interval_note=note)


def excess_at_drop(drop, excess, at: Sequence[float]) -> list:
    """r where the drop Delta r_c first reaches each value of ``at`` (the units of ``drop``),
    interpolated linearly between the two frames around the crossing; None where the drop never
    gets there. The first crossing counts: a layer that swings back (the 1 kPa scene) is read on
    its way down. Returns one dict per value: at, excess, time index of the crossing frame."""
    drop, excess = np.asarray(drop, dtype=np.float64), np.asarray(excess, dtype=np.float64)
    out = []
    for a in at:
        k = int(np.argmax(drop >= a)) if drop.size and drop.max() >= a else -1
        if k < 0:
            out.append(dict(at=float(a), excess=None, frame=None))
        elif k == 0 or drop[k] == drop[k - 1]:
            out.append(dict(at=float(a), excess=float(excess[k]), frame=k))
        else:
            w = (a - drop[k - 1]) / (drop[k] - drop[k - 1])
            out.append(dict(at=float(a), excess=float(excess[k - 1] + w * (excess[k] - excess[k - 1])), frame=k))
    return out


def excess_path_vs_interval(series, intervals: Sequence[float], positions=None, n: int = 8000,
                            radius=None, weighted: bool = True):
    """r(Delta r_c) of eq. 6.2 for several frame intervals [s].

    Returns a list of the :func:`excess_path_length` dicts, one per
    interval (None or 0: every frame)."""
    return [excess_path_length(series, positions, n=n, radius=radius, weighted=weighted, frame_interval=iv)
            for iv in intervals]


# --------------------------------------------------------------------------
# pair separation
# --------------------------------------------------------------------------
def time_origin(times, positions=None, mode: Union[str, float] = "release", diameter: Optional[float] = None,
                threshold: float = 0.1) -> float:
    """The time counted as t = 0 of the pair separation.

    * 'release' (default): t = 0 of the simulation, when the layer is let go
      (grit's time is 0 at release; the thesis' two lowest layers "start
      moving instantaneously");
    * 'first-frame': the time of the first frame;
    * 'motion': the time at which the mean displacement of the grains
      reaches ``threshold`` mean diameters, linearly interpolated between
      frames (an experiment's choice when the release is not seen);
    * a number: that time [s].
    """
    t = np.asarray(times, dtype=np.float64)
    if isinstance(mode, (int, float)) and not isinstance(mode, bool):
        return float(mode)
    if mode == "release":
        return 0.0
    if mode == "first-frame":
        return float(t[0])
    if mode == "motion":
        if positions is None or diameter is None:
            raise ValueError("time origin 'motion' needs positions and the grain diameter")
        p = np.asarray(positions, dtype=np.float64)
        disp = np.linalg.norm(p - p[0], axis=2).mean(axis=1) / diameter
        above = np.flatnonzero(disp >= threshold)
        if above.size == 0:
            raise ValueError(f"the grains never move {threshold} diameters")
        j = int(above[0])
        if j == 0:
            return float(t[0])
        f = (threshold - disp[j - 1]) / (disp[j] - disp[j - 1])
        return float(t[j - 1] + f * (t[j] - t[j - 1]))
    raise ValueError(f"time origin must be release, first-frame, motion or a number, not {mode!r}")


def _pairs_dd(rij, kind):
    """Delta d of every kind for pair vectors rij (T, P, 2); per-pair
    contributions (T, P) so that subsets of pairs can be averaged."""
    dist = np.linalg.norm(rij, axis=2)
    if kind == "mean":
        return dist
    if kind == "vector":
        return np.linalg.norm(rij - rij[0], axis=2)
    return dist - dist[0]  # 'mean-change': the mean over pairs of this is <|r|> - <|r0|>


def _close_pairs(p0, max_sep):
    """Index pairs (i < j) of the points closer than max_sep, sorted."""
    from scipy.spatial import cKDTree

    pr = cKDTree(p0).query_pairs(max_sep * (1 - 1e-15), output_type="ndarray")
    pr = pr[np.linalg.norm(p0[pr[:, 0]] - p0[pr[:, 1]], axis=1) < max_sep] if pr.size else pr.reshape(0, 2)
    pr = np.sort(pr, axis=1)
    pr = pr[np.lexsort((pr[:, 1], pr[:, 0]))]
    return pr[:, 0].astype(np.int64), pr[:, 1].astype(np.int64)


def pair_separation(series, positions=None, m: int = 600, max_sep: Optional[float] = None,
                    stop: Optional[float] = None, diameter: Optional[float] = None,
                    kind: str = "mean"):
    """Pair separation Delta d(t) (see module doc).

    ``max_sep`` and ``stop`` default to 2 and 10 mean diameters (the
    ``diameter`` argument or the series' grain_diameter).  Returns dict with
    t (the frame times, not shifted), dd (Delta d of ``kind``), dd_mean,
    dd_vector, dd_change (all three readings), r0_mean (<|r_ij(0)|>),
    n_pairs, pairs (P, 2), x0 (pair midpoints' x at t = 0), n_grains (M
    used), n_frames_used and stop_time (the time of the first frame
    excluded, None if none was), kind.
    """
    kind = _kind(kind)
    t, pos = _times_positions(series, positions)
    if diameter is None:
        if not isinstance(series, Series):
            raise TypeError("give diameter= when not passing a Series")
        diameter = series.grain_diameter
    max_sep = 2.0 * diameter if max_sep is None else max_sep
    stop = 10.0 * diameter if stop is None else stop
    sel = lowest(pos[0], m)
    p = pos[:, sel, :]
    ii, jj = _close_pairs(p[0], max_sep)
    if ii.size == 0:
        raise ValueError("no pair closer than max_sep at t = 0")
    # stop before the first frame where a grain of the set is near the bottom
    near = np.any(p[:, :, 1] < stop, axis=1)
    if near[0]:
        raise ValueError("a grain of the set starts within the stop distance of the bottom")
    nt = int(np.argmax(near)) if near.any() else p.shape[0]
    rij = p[:nt, ii, :] - p[:nt, jj, :]
    per = {k: _pairs_dd(rij, k) for k in PAIR_KINDS}
    out = dict(t=t[:nt], kind=kind, n_pairs=int(ii.size), pairs=np.column_stack([sel[ii], sel[jj]]),
               x0=0.5 * (p[0, ii, 0] + p[0, jj, 0]), n_grains=int(sel.size), n_frames_used=nt,
               stop_time=float(t[nt]) if nt < t.size else None,
               r0_mean=float(np.linalg.norm(rij[0], axis=1).mean()),
               dd_mean=per["mean"].mean(axis=1), dd_vector=per["vector"].mean(axis=1),
               dd_change=per["mean-change"].mean(axis=1), per_pair=per)
    out["dd"] = {"mean": out["dd_mean"], "vector": out["dd_vector"], "mean-change": out["dd_change"]}[kind]
    return out


def local_slope(t, y):
    """d ln y / d ln t at the points (centred differences in log t, one-sided
    at the ends; NaN where t <= 0 or y <= 0)."""
    t = np.asarray(t, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    out = np.full(t.shape, np.nan)
    ok = (t > 0) & (y > 0)
    if ok.sum() >= 2:
        out[ok] = np.gradient(np.log(y[ok]), np.log(t[ok]))
    return out


def intermediate_exponent(t, y, skip: int = 1, width: float = 2.0) -> dict:
    """The exponent of the regime between the release and the instability's
    fast growth: grains released from rest first accelerate (local slope
    d ln y / d ln t near 2 for a displacement), the instability later makes
    the separation grow faster than any power (the slope's maximum); between
    the two the slope has its minimum.  Returns the power-law fit of y over a
    window of ``width`` in time centred (in log t) on that minimum, widened to
    at least the frames on either side of it, the minimum searched after the
    first ``skip`` frames with t > 0 and before the slope's maximum:
    dict(b, se_b, t_star, tmin, tmax, n, slope_min, slope_max, t_slope_max).
    Raises ValueError if there are too few frames, or if there is no such
    regime (the slope's maximum at the first frame searched, or its minimum
    there: a slope that never falls after the release)."""
    t = np.asarray(t, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    s = local_slope(t, y)
    idx = np.flatnonzero((t > 0) & np.isfinite(s))
    if idx.size < skip + 4:
        raise ValueError(f"intermediate exponent needs at least {skip + 4} frames with t > 0, has {idx.size}")
    every = idx
    idx = idx[skip:]
    jmax = idx[int(np.argmax(s[idx]))]
    before = idx[idx < jmax]
    if before.size == 0:
        raise ValueError("the local slope has its maximum at the first frame searched: no intermediate regime")
    jmin = before[int(np.argmin(s[before]))]
    if jmin == before[0]:
        raise ValueError("the local slope does not fall after the release: no intermediate regime")
    ts = float(t[jmin])
    k = int(np.searchsorted(every, jmin))  # at least the frames on either side of the minimum
    lo = min(ts / np.sqrt(width), float(t[every[max(k - 1, 0)]]))
    hi = max(ts * np.sqrt(width), float(t[every[min(k + 1, every.size - 1)]]))
    f = fit_power_law(t, y, lo, hi)
    return dict(b=f.b, se_b=f.se_b, t_star=ts, tmin=f.tmin, tmax=f.tmax, n=f.n, slope_min=float(s[jmin]),
                slope_max=float(s[jmax]), t_slope_max=float(t[jmax]))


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


def _window(t, y, tmin, tmax):
    t = np.asarray(t, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    ok = (t > 0) & (y > 0) & np.isfinite(t) & np.isfinite(y)
    if tmin is not None:
        ok &= t >= tmin * (1 - 1e-12)
    if tmax is not None:
        ok &= t <= tmax * (1 + 1e-12)
    return t[ok], y[ok]


def fit_power_law(t, y, tmin: Optional[float] = None, tmax: Optional[float] = None) -> PowerLawFit:
    """Least-squares fit of log y = log a + b log t over tmin <= t <= tmax
    (points with t <= 0 or y <= 0 are skipped).  Needs >= 3 points.

    ``se_b`` is the usual standard error from the residuals,
    sqrt(sum res^2 / (n - 2) / sum (log t - <log t>)^2).  It assumes
    independent residuals; the residuals of a smooth Delta d(t) curve are
    correlated, so for real runs the spread over seeds
    (:func:`seed_spread`) or over pair blocks (:func:`bootstrap_exponent`)
    is the uncertainty to quote."""
    tt, yy = _window(t, y, tmin, tmax)
    n = int(tt.size)
    if n < 3:
        raise ValueError(f"power-law fit needs at least 3 points with t, y > 0 in the window, has {n}")
    x = np.log(tt)
    z = np.log(yy)
    xm = x.mean()
    sxx = np.sum((x - xm) ** 2)
    b = np.sum((x - xm) * (z - z.mean())) / sxx
    la = z.mean() - b * xm
    res = z - (la + b * x)
    s2 = np.sum(res ** 2) / (n - 2)
    se_b = np.sqrt(s2 / sxx)
    se_la = np.sqrt(s2 * (1.0 / n + xm ** 2 / sxx))
    return PowerLawFit(a=float(np.exp(la)), b=float(b), se_b=float(se_b), se_log_a=float(se_la), n=n,
                       tmin=float(tt.min()), tmax=float(tt.max()), residual_std=float(np.sqrt(s2)))


@dataclass
class BrokenPowerLawFit:
    """Continuous two-segment power law: a t^b1 below t_c, a t_c^(b1-b2) t^b2 above."""

    a: float
    b1: float
    b2: float
    t_c: float
    se_b1: float
    se_b2: float
    n: int
    n1: int
    n2: int
    tmin: float
    tmax: float
    residual_std: float

    def __call__(self, t):
        t = np.asarray(t, dtype=np.float64)
        return np.where(t < self.t_c, self.a * t ** self.b1,
                        self.a * self.t_c ** (self.b1 - self.b2) * t ** self.b2)

    def as_dict(self):
        return dict(a=self.a, b1=self.b1, b2=self.b2, t_c=self.t_c, se_b1=self.se_b1, se_b2=self.se_b2,
                    n=self.n, n1=self.n1, n2=self.n2, tmin=self.tmin, tmax=self.tmax,
                    residual_std=self.residual_std)


def fit_broken_power_law(t, y, tmin: Optional[float] = None, tmax: Optional[float] = None,
                         min_points: int = 3, n_grid: int = 200) -> BrokenPowerLawFit:
    """Fit log y = log a + b1 x + (b2 - b1) max(0, x - x_c), x = log t:
    a continuous log-log line with one break at t_c = exp(x_c).

    For each trial x_c on a grid of ``n_grid`` values between the data
    points (each side keeping >= ``min_points`` points) the model is linear,
    so it is solved by least squares; the x_c of the smallest residual
    wins.  se_b1, se_b2 are the residual standard errors at that x_c (the
    break held fixed), with the caveat of :func:`fit_power_law`."""
    tt, yy = _window(t, y, tmin, tmax)
    n = tt.size
    if n < 2 * min_points + 1:
        raise ValueError(f"broken power-law fit needs at least {2 * min_points + 1} points, has {n}")
    order = np.argsort(tt)
    x = np.log(tt[order])
    z = np.log(yy[order])
    lo, hi = x[min_points - 1], x[n - min_points]
    best = None
    for xc in np.linspace(lo, hi, n_grid):
        A = np.column_stack([np.ones(n), x, np.maximum(0.0, x - xc)])
        coef, *_ = np.linalg.lstsq(A, z, rcond=None)
        rss = float(np.sum((z - A @ coef) ** 2))
        if best is None or rss < best[0]:
            best = (rss, xc, coef, A)
    rss, xc, coef, A = best
    s2 = rss / max(n - 4, 1)  # 4 parameters: a, b1, b2, x_c
    cov = s2 * np.linalg.inv(A.T @ A)
    # b2 = coef[1] + coef[2]
    se_b1 = float(np.sqrt(cov[1, 1]))
    se_b2 = float(np.sqrt(cov[1, 1] + cov[2, 2] + 2 * cov[1, 2]))
    n1 = int(np.sum(x < xc))
    return BrokenPowerLawFit(a=float(np.exp(coef[0])), b1=float(coef[1]), b2=float(coef[1] + coef[2]),
                             t_c=float(np.exp(xc)), se_b1=se_b1, se_b2=se_b2, n=int(n), n1=n1, n2=int(n - n1),
                             tmin=float(tt.min()), tmax=float(tt.max()), residual_std=float(np.sqrt(s2)))


def bootstrap_exponent(ps: dict, t, kind: Optional[str] = None, tmin: Optional[float] = None,
                       tmax: Optional[float] = None, blocks: int = 8, n_boot: int = 200, seed: int = 0) -> dict:
    """Spread of the fitted exponent over the pairs: a spatial block bootstrap.

    The pairs of :func:`pair_separation` result ``ps`` are split into
    ``blocks`` vertical strips by their x at t = 0 (pairs in one strip see
    the same finger, so they are not independent; strips of the cell width
    / blocks are treated as independent).  Strips are drawn with
    replacement ``n_boot`` times, Delta d is averaged over the drawn pairs
    and fitted over [tmin, tmax] on the times ``t`` (already shifted to the
    chosen origin).  Returns b (the fit on all pairs), se (the bootstrap
    standard deviation), the 2.5/97.5 % quantiles, and n_boot."""
    kind = _kind(kind or ps["kind"])
    per = ps["per_pair"][kind]
    x0 = ps["x0"]
    edges = np.quantile(x0, np.linspace(0, 1, blocks + 1))
    blk = np.clip(np.searchsorted(edges, x0, side="right") - 1, 0, blocks - 1)
    members = [np.flatnonzero(blk == k) for k in range(blocks)]
    members = [m for m in members if m.size]
    sums = np.stack([per[:, m].sum(axis=1) for m in members], axis=1)  # (T, B)
    counts = np.array([m.size for m in members], dtype=np.float64)
    full = fit_power_law(t, sums.sum(axis=1) / counts.sum(), tmin, tmax)
    rng = np.random.default_rng(seed)
    bs = []
    for _ in range(int(n_boot)):
        pick = rng.integers(0, len(members), len(members))
        dd = sums[:, pick].sum(axis=1) / counts[pick].sum()
        try:
            bs.append(fit_power_law(t, dd, tmin, tmax).b)
        except ValueError:
            continue
    bs = np.asarray(bs)
    return dict(b=full.b, se=float(bs.std(ddof=1)) if bs.size > 1 else float("nan"),
                q025=float(np.quantile(bs, 0.025)) if bs.size else float("nan"),
                q975=float(np.quantile(bs, 0.975)) if bs.size else float("nan"),
                n_boot=int(bs.size), blocks=len(members))


def seed_spread(values: Sequence[float]) -> dict:
    """Mean, sample standard deviation and standard error of the mean of
    an exponent measured on several seeds (>= 2 for a spread)."""
    v = np.asarray([x for x in values if x is not None and np.isfinite(x)], dtype=np.float64)
    if v.size == 0:
        return dict(n=0, mean=float("nan"), std=float("nan"), sem=float("nan"), values=[])
    std = float(v.std(ddof=1)) if v.size > 1 else float("nan")
    return dict(n=int(v.size), mean=float(v.mean()), std=std,
                sem=std / np.sqrt(v.size) if v.size > 1 else float("nan"), values=v.tolist())


def exponent_crossings(groups: Sequence[dict], key: str = "b_intermediate", levels: Sequence[float] = (1.0, 0.5),
                       n_draws: int = 2000, seed: int = 1) -> list:
    """Where the seed-mean exponent ``key`` of :func:`gritpy.figures.group_exponents` crosses each of ``levels``
    as the viscosity grows (the thesis' ballistic b = 1 and diffusive b = 0.5; its open question
    of where the one turns into the other, §7): the first pair of neighbouring viscosities whose
    means bracket the level, interpolated linearly in log mu.  Its uncertainty comes from
    ``n_draws`` draws of every group mean from a normal law of its standard error (groups of one
    seed are not used), each crossed the same way; a draw that stays above the level crosses
    beyond the largest viscosity, one that starts below it before the smallest.  ``mu_lo`` and
    ``mu_hi`` are the 16 and 84 % quantiles of the draws' crossings, None where that quantile lies
    outside the measured range; ``in_range_share`` the share of draws crossing inside it.  Per
    level a dict with mu [Pa s] (None where no pair of means brackets it), mu_lo, mu_hi, bracket."""
    gs = [g for g in groups if not isinstance(g["viscosity"], str) and g[key]["n"] > 1
          and np.isfinite(g[key]["mean"]) and np.isfinite(g[key]["sem"])]
    gs.sort(key=lambda g: g["viscosity"])
    lmu = np.log(np.array([g["viscosity"] for g in gs], dtype=float))
    m = np.array([g[key]["mean"] for g in gs], dtype=float)
    se = np.array([g[key]["sem"] for g in gs], dtype=float)

    def cross(vals, level):
        """(bracket index, log mu) of the first crossing; (None, +-inf) beyond the range."""
        for i in range(len(vals) - 1):
            a, b = vals[i] - level, vals[i + 1] - level
            if a == 0 or a * b < 0:
                return i, lmu[i] + (lmu[i + 1] - lmu[i]) * a / (a - b)
        return None, (np.inf if len(vals) and vals[0] > level else -np.inf)

    rng = np.random.default_rng(seed)
    draws = m[None, :] + se[None, :] * rng.standard_normal((n_draws, m.size))
    out = []
    for level in levels:
        row = dict(level=float(level), key=key, mu=None, mu_lo=None, mu_hi=None, bracket=None, in_range_share=0.0)
        if m.size >= 2:
            i, x = cross(m, level)
            xs = np.array([cross(d, level)[1] for d in draws])
            lo, hi = np.quantile(xs, (0.16, 0.84), method="inverted_cdf")  # no interpolation: xs may hold +-inf
            row.update(mu_lo=float(np.exp(lo)) if np.isfinite(lo) else None,
                       mu_hi=float(np.exp(hi)) if np.isfinite(hi) else None,
                       in_range_share=float(np.mean(np.isfinite(xs))))
            if i is not None:
                row.update(mu=float(np.exp(x)), bracket=[float(np.exp(lmu[i])), float(np.exp(lmu[i + 1]))])
        out.append(row)
    return out


_OPT_RE = re.compile(r"(?:^|\s)-fluid_viscosity\s+(\S+)")


def viscosity_from_options(options: Optional[str]) -> Optional[float]:
    """-fluid_viscosity [Pa s] from a snapshot's options string (None if absent)."""
    if not options:
        return None
    m = _OPT_RE.findall(options)
    if not m:
        return None
    try:
        return float(m[-1])
    except ValueError:
        return None


# --------------------------------------------------------------------------
# mixing of the layers in a settled pattern (thesis fig. 5.2)
# --------------------------------------------------------------------------
def layer_thickness(position, layer) -> float:
    """Mean thickness of the colour layers: the height spanned by the
    grains over the number of layers (the layers of grit's -init_layers
    and of the thesis' experiments are equally thick at t = 0)."""
    y = np.asarray(position)[:, 1]
    k = np.unique(np.asarray(layer)).size
    return float((y.max() - y.min()) / max(k, 1))


def _cell_entropy(ix, iy, lab, nx, ny, n_lab):
    """Per-cell plug-in entropy (nats) of the layer composition and counts."""
    cell = iy * nx + ix
    counts = np.bincount(cell * n_lab + lab, minlength=nx * ny * n_lab).reshape(nx * ny, n_lab).astype(np.float64)
    n = counts.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        p = counts / n[:, None]
        h = -np.where(counts > 0, p * np.log(np.where(p > 0, p, 1.0)), 0.0).sum(axis=1)
    return h, n


def layer_mixing_entropy(position, layer, cell_width: float, cell_size: Optional[float] = None,
                         cell_fraction: float = 0.25, seed: int = 0, n_shuffle: int = 4, offsets: int = 4) -> dict:
    """Inter-layer mixing index M of a packing from its layer tags.

    The cell is covered with square boxes of side ``cell_size`` (default
    ``cell_fraction`` x the mean layer thickness, :func:`layer_thickness`).
    In each box the layer composition p_k gives the entropy
    S = -sum p_k ln p_k; <S> is its grain-weighted mean over the boxes.
    The same estimator is applied to the packing with its tags randomly
    permuted (``n_shuffle`` permutations, fixed ``seed``): the fully mixed
    reference at the same box occupancy, which cancels the small-sample
    bias of the plug-in entropy.  M = <S> / <S>_shuffled:

    * 0 for horizontal layers (only boxes cut by a layer boundary count);
    * still small for layers deformed into cusps, because a smooth
      deformation on scales above the box keeps every box single-layer;
    * 1 for a packing whose tags are spatially random (complete mixing).

    Unmixed layers still give M > 0 from the boxes that a boundary cuts,
    about (box / thickness) ln 2 / <S>_shuffled, which depends on where the
    boundaries fall in the box grid; M is therefore averaged over
    ``offsets`` x ``offsets`` box grids shifted by box / offsets in x and y
    (``offsets=1``: one grid, origin at the lowest grain and the left wall).

    Returns M, its standard error (box-to-box scatter, sqrt(var_S / n_boxes)
    for each mean, combined; on the first grid), the mean entropies, the
    box size, the number of boxes with grains, the per-grid M values and the
    per-box map (ny, nx) of S on the first grid (NaN where empty)."""
    if offsets < 1:
        raise ValueError("offsets must be >= 1")
    pos = np.asarray(position, dtype=np.float64)
    c = cell_size if cell_size is not None else cell_fraction * layer_thickness(pos, layer)
    runs = [_mixing_entropy_grid(pos, layer, cell_width, c, (i * c / offsets, j * c / offsets), seed, n_shuffle)
            for j in range(offsets) for i in range(offsets)]
    out = dict(runs[0])
    Ms = np.array([r["M"] for r in runs])
    out["M_grid"] = Ms.tolist()
    out["M"] = float(Ms.mean())
    out["S_mean"] = float(np.mean([r["S_mean"] for r in runs]))
    out["S_shuffled"] = float(np.mean([r["S_shuffled"] for r in runs]))
    return out


def _mixing_entropy_grid(pos, layer, cell_width, c, shift, seed, n_shuffle):
    """M of :func:`layer_mixing_entropy` on one box grid whose origin is
    shifted by ``shift`` = (sx, sy) from (0, lowest grain) (boxes are
    extended by one on each side to cover the cell)."""
    lab_raw = np.asarray(layer)
    uniq, lab = np.unique(lab_raw, return_inverse=True)
    if uniq.size < 2:
        raise ValueError("layer mixing needs at least two layer tags")
    x0 = -shift[0] if shift[0] > 0 else 0.0
    y0 = pos[:, 1].min() - shift[1]
    nx = max(1, int(np.ceil((cell_width - x0) / c)))
    ny = max(1, int(np.ceil((pos[:, 1].max() - y0) / c + 1e-12)))
    ix = np.clip(((pos[:, 0] - x0) / c).astype(np.int64), 0, nx - 1)
    iy = np.clip(((pos[:, 1] - y0) / c).astype(np.int64), 0, ny - 1)
    h, n = _cell_entropy(ix, iy, lab, nx, ny, uniq.size)
    occ = n > 0
    w = n[occ] / n[occ].sum()
    s_data = float(np.sum(w * h[occ]))
    var_data = float(np.sum(w * (h[occ] - s_data) ** 2))
    rng = np.random.default_rng(seed)
    s_sh, var_sh = [], []
    for _ in range(max(1, int(n_shuffle))):
        hs, _ = _cell_entropy(ix, iy, rng.permutation(lab), nx, ny, uniq.size)
        m = float(np.sum(w * hs[occ]))
        s_sh.append(m)
        var_sh.append(float(np.sum(w * (hs[occ] - m) ** 2)))
    s_ref = float(np.mean(s_sh))
    nb = int(occ.sum())
    M = s_data / s_ref if s_ref > 0 else float("nan")
    # standard errors of the two weighted means (boxes as independent samples)
    se_data = np.sqrt(var_data / nb)
    se_ref = np.sqrt(np.mean(var_sh) / nb / len(s_sh))
    se_M = M * np.sqrt((se_data / s_data) ** 2 + (se_ref / s_ref) ** 2) if s_data > 0 else se_ref / s_ref
    smap = np.full(nx * ny, np.nan)
    smap[occ] = h[occ]
    return dict(M=float(M), se_M=float(se_M), S_mean=s_data, S_shuffled=s_ref, S_max=float(np.log(uniq.size)),
                cell_size=float(c), n_boxes=nb, n_layers=int(uniq.size), entropy_map=smap.reshape(ny, nx),
                origin_x=float(x0), origin_y=float(y0))


def interface_heights(position, layer, cell_width: float, column_width: float):
    """Heights h_k(x) of the boundaries between the colour layers.

    Layers are ordered by their mean height.  In each column of width
    ``column_width`` and for each boundary k (between the k+1 lowest layers
    and the rest), with n_k the column's grains of the k+1 lowest layers,
    h_k is half-way between the n_k-th and the (n_k+1)-th grain from the
    bottom: the height that would separate them if they were sorted.  The
    grains on the wrong side of h_k measure the mixing across the boundary.

    Returns dict with x (column centres), h (K-1, ncol; NaN where a column
    has no grain on one side), order (layer tags bottom to top) and
    ``sorting_index``: the number of upper-group grains among the n_k
    lowest of a column, summed over columns and boundaries, over its
    expectation for randomly placed tags, sum n_k (n - n_k) / n
    (hypergeometric mean).  It is 0 when every column is sorted by layer,
    whatever the shape of the boundaries (flat or cusped, as long as they
    do not fold over within a column), and 1 for random tags."""
    pos = np.asarray(position, dtype=np.float64)
    layer = np.asarray(layer)
    tags = np.unique(layer)
    means = np.array([pos[layer == t, 1].mean() for t in tags])
    order = tags[np.argsort(means)]
    rank = np.empty(layer.shape, dtype=np.int64)
    for r, t in enumerate(order):
        rank[layer == t] = r
    ncol = max(1, int(round(cell_width / column_width)))
    w = cell_width / ncol
    col = np.clip((pos[:, 0] / w).astype(np.int64), 0, ncol - 1)
    K = tags.size
    h = np.full((K - 1, ncol), np.nan)
    wrong = 0
    expected = 0.0
    for j in range(ncol):
        sel = col == j
        y = pos[sel, 1]
        rk = rank[sel]
        o = np.argsort(y, kind="stable")
        y, rk = y[o], rk[o]
        for k in range(K - 1):
            below = rk <= k
            nk = int(below.sum())
            if 0 < nk < y.size:
                h[k, j] = 0.5 * (y[nk - 1] + y[nk])
                # the upper group's grains among the lowest nk (= the lower group's above h)
                wrong += int(np.sum(~below[:nk]))
                expected += nk * (y.size - nk) / y.size
    return dict(x=(np.arange(ncol) + 0.5) * w, h=h, order=order,
                sorting_index=float(wrong / expected) if expected > 0 else float("nan"))


def interface_roughness(position, layer, cell_width: float, column_width: float, diameter: float) -> dict:
    """Deformation of the layer boundaries (cusp amplitude).

    From :func:`interface_heights`: for every inner boundary the standard
    deviation over x of h_k(x) and its peak-to-peak range, in grain
    diameters; their means over the boundaries are ``roughness`` and
    ``peak_to_peak``.  A boundary is inner when it has a height in every
    column.  Flat layers give about the grain-scale scatter (< 1 d), cusps
    their amplitude; in a fully mixed packing the boundaries are
    ill-defined (the count-based h is nearly flat) and ``sorting_index``
    is near 1 instead."""
    ih = interface_heights(position, layer, cell_width, column_width)
    h = ih["h"]
    ok = np.all(np.isfinite(h), axis=1)
    if not ok.any():
        raise ValueError("no layer boundary crosses every column")
    std = np.std(h[ok], axis=1) / diameter
    ptp = np.ptp(h[ok], axis=1) / diameter
    return dict(roughness=float(std.mean()), peak_to_peak=float(ptp.mean()), per_boundary=std.tolist(),
                sorting_index=ih["sorting_index"], n_boundaries=int(ok.sum()), column_width=float(cell_width / h.shape[1]),
                x=ih["x"], h=h)


# --------------------------------------------------------------------------
# the packing's compaction and dilation (thesis fig. 6.2, the bulk-modulus sweep)
# --------------------------------------------------------------------------
def packing_surfaces(position, cell_width: float, column_width: float, q: float = 0.02):
    """The packing's top and bottom surfaces: per column of ``column_width``, the heights below
    which a fraction 1 - q and q of the column's grains lie; the medians over the columns that
    hold at least 1/q grains. (q of the grains of a column may rattle above its top or fall out
    below its bottom without moving the surface.)"""
    pos = np.asarray(position, dtype=np.float64)
    nx = max(1, int(round(cell_width / column_width)))
    ix = np.clip((pos[:, 0] / cell_width * nx).astype(np.int64), 0, nx - 1)
    tops, bots = [], []
    for c in range(nx):
        y = pos[ix == c, 1]
        if y.size >= 1 / q:
            tops.append(np.quantile(y, 1 - q))
            bots.append(np.quantile(y, q))
    if not tops:
        raise ValueError("no packing: no column holds enough grains")
    return float(np.median(tops)), float(np.median(bots))


def _release_bins(series, bin_diameters: float):
    """The snapshots as a list, the first (release), its mean diameter d, the bin size
    ``bin_diameters`` d and the grid (nx, ny) of square-ish bins over the cell, and the
    packing's density: the median area fraction of the bins above 0.3 at release."""
    from .stats import area_fraction

    series = list(series)
    if not series:
        raise ValueError("no snapshots")
    s0 = series[0]
    d = 2 * float(np.mean(s0.radius))
    b = bin_diameters * d
    nx, ny = max(1, int(round(s0.cell_width / b))), max(1, int(round(s0.cell_height / b)))
    phi0 = area_fraction(s0.position, s0.radius, s0.cell_width, s0.cell_height, nx, ny)
    full = phi0[phi0 > 0.3]
    if not full.size:
        raise ValueError("no packing: no bin has an area fraction above 0.3 at release")
    return series, s0, d, b, nx, ny, float(np.median(full))


def packing_compaction(series, zone: float = 0.25, bin_diameters: float = 2.5, low: float = 0.8) -> dict:
    """How the packing is squeezed down and opened up (thesis fig. 6.2: at 1 kPa "bubbles of
    low particle density occur in the packing of grains in the top of the cell", and "the
    fluid in the empty bottom part of the cell is compacted noticeably until the fluid
    supports the weight of the particle layer").

    ``series``: Snapshot objects in time order (the first at release). Per snapshot, since t0:
    ``bottom_drop`` and ``top_drop``, the fall of the packing's bottom and top surfaces
    (:func:`packing_surfaces`, columns of ``bin_diameters`` mean diameters; the bottom moves
    down while the gap's fluid is compressed, until grains rain out of it), ``com_drop`` that of
    the centre of mass (area-weighted); ``dilation``, the mean area fraction of the packing's
    upper zone (from the top surface down by ``zone`` of the initial packing height; square bins
    of ``bin_diameters`` d, :func:`gritpy.stats.area_fraction`) over its value at t0; and
    ``low_area``, the fraction of that zone's bins below ``low`` times the packing's density
    (the median area fraction of the bins above 0.3 at t0): the low-density patches."""
    from .stats import area_fraction

    series, s0, d, b, nx, ny, ref = _release_bins(series, bin_diameters)
    hy = s0.cell_height / ny
    yc = (np.arange(ny) + 0.5) * hy
    top0, bot0 = packing_surfaces(s0.position, s0.cell_width, b)
    depth = zone * (top0 - bot0)

    def com(s):
        w = np.asarray(s.radius) ** 2
        return float(np.sum(w * np.asarray(s.position)[:, 1]) / np.sum(w))
    c0 = com(s0)
    out = dict(times=[], top_drop=[], bottom_drop=[], com_drop=[], dilation=[], low_area=[], zone_depth=depth,
               ref_density=ref, bin_size=b, low=low)
    z0 = None
    for s in series:
        top, bot = packing_surfaces(s.position, s.cell_width, b)
        phi = area_fraction(s.position, s.radius, s.cell_width, s.cell_height, nx, ny)
        zphi = phi[(yc <= top) & (yc > top - depth)]
        m = float(np.mean(zphi)) if zphi.size else float("nan")
        z0 = m if z0 is None else z0
        out["times"].append(float(s.time))
        out["top_drop"].append(top0 - top)
        out["bottom_drop"].append(bot0 - bot)
        out["com_drop"].append(c0 - com(s))
        out["dilation"].append(m / z0 if z0 else float("nan"))
        out["low_area"].append(float(np.mean(zphi < low * ref)) if zphi.size else float("nan"))
    return out


# --------------------------------------------------------------------------
# the density contrast of fingers and bubbles below the packing (thesis fig. 5.1)
# --------------------------------------------------------------------------
def gap_contrast(series, bin_diameters: float = 2.5, margin_diameters: float = 2.0, empty: float = 0.1,
                 floor_diameters: float = 0.0) -> dict:
    """Fig. 5.1's "density contrast between bubbles and fingers", by number, in the gap below
    the packing (the thesis: less pronounced in water/glycerol than in air, where dense fingers
    fall between empty bubbles).

    ``series``: Snapshot objects in time order (the first at release). The area fraction is
    binned in squares of ``bin_diameters`` mean diameters (:func:`gritpy.stats.area_fraction`)
    and divided by the packing's density (the median of the bins above 0.3 at release). The
    gap zone is the bin rows that lie wholly below the lowest grain centre at release less
    ``margin_diameters`` d; its grains are the *fallen* ones (none at release). With
    ``floor_diameters`` > 0 the bin rows that reach below that height above the floor are left
    out of the zone: the pile that grows on the floor once the first grains land would
    otherwise count as a dense finger (the grains there are counted in ``floor_fraction``).
    Per snapshot:

    - ``fallen_fraction``: the fallen grains' share of all grains;
    - ``finger_density``: the mean over the fallen grains (area-weighted) of the density of the
      bin each sits in: 1 for grains falling in fingers as dense as the packing, ~0 for single
      grains raining through the fluid;
    - ``finger_density_q``: the 10, 50 and 90 % quantiles of that density over the fallen grains;
    - ``empty_area``: the share of the gap zone's bins (down to the row of the lowest fallen
      grain) below ``empty`` times the packing's density: the bubbles and the clear fluid;
    - ``lowest``: the height of the lowest fallen grain [m] (above the floor rows);
    - ``lowest_all``: the height of the lowest grain of all [m] (its arrival at the floor);
    - ``floor_fraction``: the share of all grains in the floor rows;
    - ``k_dominant``, ``k_mean``: the wave number of the density field in the gap [rad/m] (the
      thesis' chapter 6 intro): the peak and the power-weighted mean (:func:`gritpy.stats.mean_wavenumber`)
      of the x-spectrum of the area fraction, averaged over the gap zone's rows that hold a
      fallen grain (NaN without one, or when those rows are uniform).
    """
    from .stats import area_fraction, dominant_wavenumber, mean_wavenumber, power_spectrum_x

    series, s0, d, b, nx, ny, ref = _release_bins(series, bin_diameters)
    hy = s0.cell_height / ny
    bot0 = float(np.min(np.asarray(s0.position)[:, 1]))
    cut = int(np.floor((bot0 - margin_diameters * d) / hy))  # rows 0 .. cut-1 form the gap zone
    if floor_diameters < 0:
        raise ValueError(f"floor_diameters must be >= 0, got {floor_diameters:g}")
    low = int(np.ceil(floor_diameters * d / hy - 1e-9))  # rows 0 .. low-1: the floor pile
    if cut < 1 or low >= cut:
        raise ValueError(f"no gap below the packing: its bottom surface is at {bot0:g} m, the zone would end at "
                         f"{cut * hy:g} m and start at {low * hy:g} m (floor_diameters {floor_diameters:g})")
    out = dict(times=[], fallen_fraction=[], finger_density=[], finger_density_q=[], empty_area=[], lowest=[],
               lowest_all=[], floor_fraction=[], k_dominant=[], k_mean=[], ref_density=ref, bin_size=b, zone_top=cut * hy,
               zone_bottom=low * hy, packing_bottom=bot0, empty=empty, diameter=d)
    for s in series:
        pos = np.asarray(s.position, dtype=np.float64)
        area = np.pi * np.asarray(s.radius, dtype=np.float64) ** 2
        rho = area_fraction(pos, s.radius, s.cell_width, s.cell_height, nx, ny) / ref
        ix = np.clip((pos[:, 0] / s.cell_width * nx).astype(np.int64), 0, nx - 1)
        iy = np.clip((pos[:, 1] / s.cell_height * ny).astype(np.int64), 0, ny - 1)
        fallen = (iy < cut) & (iy >= low)
        out["times"].append(float(s.time))
        out["fallen_fraction"].append(float(np.count_nonzero(fallen)) / pos.shape[0])
        out["lowest_all"].append(float(pos[:, 1].min()))
        out["floor_fraction"].append(float(np.count_nonzero(iy < low)) / pos.shape[0])
        if not np.any(fallen):
            for k in ("finger_density", "empty_area", "lowest", "k_dominant", "k_mean"):
                out[k].append(float("nan"))
            out["finger_density_q"].append([float("nan")] * 3)
            continue
        rg = rho[iy[fallen], ix[fallen]]
        w = area[fallen]
        out["finger_density"].append(float(np.sum(w * rg) / np.sum(w)))
        out["finger_density_q"].append([float(q) for q in np.quantile(rg, (0.1, 0.5, 0.9))])
        low_row = int(iy[fallen].min())  # >= low
        out["empty_area"].append(float(np.mean(rho[low_row:cut] < empty)))
        out["lowest"].append(float(pos[fallen, 1].min()))
        held = np.unique(iy[fallen])  # the gap rows with a fallen grain
        k, P = power_spectrum_x(rho[held], s.cell_width / nx)
        have = np.nansum(P[1:]) > 0
        out["k_dominant"].append(dominant_wavenumber(k, P)[0] if have else float("nan"))
        out["k_mean"].append(mean_wavenumber(k, P) if have else float("nan"))
    return out


def at_fallen_fraction(contrast: dict, fractions: Sequence[float]) -> list:
    """The rows of :func:`gap_contrast` at the first snapshots whose fallen fraction reaches
    each of ``fractions`` (runs compared at the same stage of their fall, not at the same time);
    fractions never reached are left out."""
    f = np.asarray(contrast["fallen_fraction"])
    rows = []
    for fr in fractions:
        k = np.flatnonzero(f >= fr)
        if k.size:
            k = int(k[0])
            rows.append(dict(fraction=float(fr), **_contrast_row(contrast, k)))
    return rows


def _contrast_row(contrast: dict, k: int) -> dict:
    """Snapshot k of :func:`gap_contrast` as one row."""
    row = dict(time=contrast["times"][k])
    for key in ("fallen_fraction", "finger_density", "finger_density_q", "empty_area", "lowest", "floor_fraction",
                "k_dominant", "k_mean"):
        row[key] = contrast[key][k]
    return row


def at_arrival(contrast: dict, within: float = 1.0) -> Optional[dict]:
    """The row of :func:`gap_contrast` at the first snapshot whose lowest grain is within
    ``within`` mean grain diameters of the floor: both fluids compared at the
    moment their first grains land, before a floor pile exists (None if never)."""
    low = np.asarray(contrast["lowest_all"])
    k = np.flatnonzero(low <= within * contrast["diameter"])
    if not k.size:
        return None
    return _contrast_row(contrast, int(k[0]))
