"""The thesis' figures (Niebling 2009, chapters 5 and 6) from grit run directories.

One function (and one ``gritpy`` subcommand) per figure; every one returns
the numbers behind its picture, which the subcommands also write as JSON.

====================  =============================  ============================================
thesis figure         function                       subcommand
====================  =============================  ============================================
5.1, 6.2, 6.3         :func:`fig_sequence`           ``sequence``: density pictures, equal steps
5.2                   :func:`fig_settled`            ``settled``: last frame + mixing measures
6.1                   :func:`fig_autocorrelation`    ``autocorr``: C_x, C_y maps, C_y line k(t)
chapter 6 intro       :func:`fig_spectra`            ``spectra``: histograms, wave numbers k(t)
6.4                   :func:`fig_excess_path`        ``excess``: r(Delta r_c), frame intervals
6.5                   :func:`fig_pair_separation`    ``pairs``: Delta d(t), fits, local slopes
(beyond: 13.4)        :func:`pair_exponents`         ``exponent``: b over seeds, grouped by mu
====================  =============================  ============================================

:func:`make_figures` (``figures``) makes them all.  Definitions and the
choices where the thesis is not explicit are in ``docs/thesis.md``.
"""

from __future__ import annotations

import json
import os
from typing import Optional, Sequence

import numpy as np

from .io import read_series, read_snapshot, scan_snapshots
from .mixing import (THESIS_M_PAIRS, THESIS_N_EXCESS, bootstrap_exponent, excess_at_drop, excess_path_length, exponent_crossings,
                     intermediate_exponent, fit_broken_power_law, fit_power_law, interface_roughness, layer_mixing_entropy,
                     layer_thickness, local_slope, lowest, pair_separation, scaled_count, seed_spread,
                     time_origin, viscosity_from_options)
from .stats import autocorrelation_2d, bin_grains, dominant_wavenumber, mean_wavenumber, power_spectrum_x

__all__ = [
    "THESIS_PIXEL",
    "equal_time_entries",
    "density_picture",
    "velocity_grid",
    "velocity_field",
    "moving_rows",
    "cy_line_wavenumber",
    "fig_sequence",
    "fig_settled",
    "settled_measures",
    "fig_autocorrelation",
    "fig_spectra",
    "fig_excess_path",
    "excess_interval_study",
    "fig_pair_separation",
    "pair_analysis",
    "pair_exponents",
    "merge_exponent_runs",
    "group_exponents",
    "make_figures",
]

#: the thesis' camera: 512 x 1024 px over the 5 cm x 8 cm cell (m per pixel, x and y)
THESIS_PIXEL = (0.05 / 512, 0.08 / 1024)
#: grey levels of the density pictures (figs 6.2, 6.3): white background, grey and black stripes
WHITE, GREY, BLACK = 255, 150, 0


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _safe(label: str) -> str:
    return "".join(ch if ch.isalnum() or ch in "-_." else "_" for ch in label)


def _labels(run_dirs, labels):
    labels = list(labels) if labels else [os.path.basename(os.path.normpath(d)) or d for d in run_dirs]
    if len(labels) != len(run_dirs):
        raise ValueError(f"{len(labels)} labels for {len(run_dirs)} runs")
    return labels


def _dump(obj, path):
    def conv(o):
        if isinstance(o, np.ndarray):
            return o.tolist()
        if isinstance(o, (np.floating, np.integer)):
            return o.item()
        raise TypeError(type(o))

    with open(path, "w") as fh:
        json.dump(obj, fh, indent=2, default=conv)


# --------------------------------------------------------------------------
# time steps
# --------------------------------------------------------------------------
def equal_time_entries(entries, n: int, t_start: Optional[float] = None, t_end: Optional[float] = None):
    """The snapshots nearest to n equally spaced times from ``t_start``
    (default the first snapshot) to ``t_end`` (default the last), as the
    thesis' sequences ("time progresses in equal time steps").

    ``entries`` from :func:`gritpy.io.scan_snapshots`.  Returns (chosen
    entries, target times, largest |snapshot time - target|)."""
    if n < 1:
        raise ValueError("need at least one time")
    times = np.array([e[1] for e in entries])
    t0 = times[0] if t_start is None else float(t_start)
    t1 = times[-1] if t_end is None else float(t_end)
    targets = np.linspace(t0, t1, n) if n > 1 else np.array([t0])
    idx = [int(np.argmin(np.abs(times - tg))) for tg in targets]
    dev = float(np.max(np.abs(times[idx] - targets)))
    return [entries[i] for i in idx], targets, dev


# --------------------------------------------------------------------------
# density pictures (figs 5.1, 6.2, 6.3) and the settled pattern (fig 5.2)
# --------------------------------------------------------------------------
def density_picture(snap, width: Optional[int] = None, height: Optional[int] = None, supersample: int = 2,
                    stripes: bool = True, layers_per_stripe: int = 1) -> np.ndarray:
    """Grey picture of the grains like the thesis' density sequences: white
    where there is no grain, grains grey or black by layer tag
    (tag // layers_per_stripe even: grey, odd: black: "the stripes are
    added artificially to better demonstrate the dynamics", fig. 6.2);
    ``stripes=False`` draws every grain black.  Default size: the thesis'
    camera pixel (97.7 x 78.1 um).  Row 0 is the top of the cell."""
    from .render import Camera, rasterise_labels

    if width is None:
        width = max(8, int(round(snap.cell_width / THESIS_PIXEL[0])))
    if height is None:
        height = max(8, int(round(snap.cell_height / THESIS_PIXEL[1])))
    cam = Camera.for_snapshot(snap, width, height, "stretch")
    s = int(supersample)
    labels = rasterise_labels(cam, snap.position, snap.radius, s)
    lut = np.full(snap.n + 1, float(BLACK))
    if stripes:
        odd = (np.asarray(snap.layer) // max(1, int(layers_per_stripe))) % 2 == 1
        lut[:-1] = np.where(odd, float(BLACK), float(GREY))
    lut[-1] = float(WHITE)
    img = lut[labels]
    if s > 1:
        img = img.reshape(height, s, width, s).mean(axis=(1, 3))
    return np.clip(np.rint(img), 0, 255).astype(np.uint8)


def fig_sequence(run_dirs: Sequence[str], out: str, n: int = 6, t_start: Optional[float] = None,
                 t_end: Optional[float] = None, labels: Optional[Sequence[str]] = None, stripes: bool = True,
                 layers_per_stripe: int = 1, supersample: int = 2, dpi: int = 150) -> dict:
    """Figs 5.1, 6.2, 6.3: one row per run, ``n`` density pictures at equal
    time steps from ``t_start`` to ``t_end`` (default: the first run's
    first and last snapshots; the same times in every row).  Axes in cm.
    Returns the target times and, per run, the snapshot times used."""
    plt = _plt()
    labels = _labels(run_dirs, labels)
    entries = [scan_snapshots(d) for d in run_dirs]
    t0 = entries[0][0][1] if t_start is None else t_start
    t1 = entries[0][-1][1] if t_end is None else t_end
    first = read_snapshot(entries[0][0][2], velocity=False)
    wcm, hcm = first.cell_width * 100, first.cell_height * 100
    panel_w = 1.9 * wcm / hcm * 2.2
    fig, axes = plt.subplots(len(run_dirs), n, figsize=(n * panel_w + 0.8, 2.2 * 2 * len(run_dirs) + 0.3),
                             squeeze=False)
    info = dict(targets=None, runs=[])
    for row, (ent, lab) in enumerate(zip(entries, labels)):
        chosen, targets, dev = equal_time_entries(ent, n, t0, t1)
        info["targets"] = targets.tolist()
        for col, (_, t, p) in enumerate(chosen):
            snap = read_snapshot(p, velocity=False)
            img = density_picture(snap, supersample=supersample, stripes=stripes,
                                  layers_per_stripe=layers_per_stripe)
            ax = axes[row][col]
            ax.imshow(img, cmap="gray", vmin=0, vmax=255, extent=(0, snap.cell_width * 100, 0,
                                                                 snap.cell_height * 100),
                      interpolation="nearest")
            ax.tick_params(labelsize=6)
            if row == 0 or len(run_dirs) > 1:
                ax.set_title(f"t = {t:.3f} s", fontsize=7)
            if col == 0:
                ax.set_ylabel(f"{lab}\ny [cm]", fontsize=7)
            if row == len(run_dirs) - 1:
                ax.set_xlabel("x [cm]", fontsize=7)
        info["runs"].append(dict(run=run_dirs[row], label=lab, times=[c[1] for c in chosen],
                                 max_time_deviation=dev))
    fig.subplots_adjust(left=0.08, right=0.98, bottom=0.08, top=0.93, wspace=0.35, hspace=0.3)
    fig.savefig(str(out), dpi=dpi)
    plt.close(fig)
    return info


def settled_measures(run_dir: str, frame: int = -1, box_fraction: float = 0.25, column_diameters: float = 4.0,
                     snap=None) -> dict:
    """Mixing measures of one frame (default the last: the settled pattern).

    The box of the mixing entropy is ``box_fraction`` x the mean layer
    thickness *at the first frame* (the same box at every frame of a run);
    columns of the interface heights are ``column_diameters`` wide.
    Returns M (:func:`gritpy.mixing.layer_mixing_entropy`), its standard
    error, the sorting index, the interface roughness and peak-to-peak
    range in diameters, and the box and column sizes."""
    ent = scan_snapshots(run_dir)
    first = read_snapshot(ent[0][2], velocity=False)
    s = snap if snap is not None else read_snapshot(ent[frame][2], velocity=False)
    box = box_fraction * layer_thickness(first.position, first.layer)
    me = layer_mixing_entropy(s.position, s.layer, s.cell_width, cell_size=box)
    ir = interface_roughness(s.position, s.layer, s.cell_width, column_diameters * s.grain_diameter,
                             s.grain_diameter)
    return dict(time=s.time, M=me["M"], se_M=me["se_M"], box_size_m=box, n_boxes=me["n_boxes"],
                sorting_index=ir["sorting_index"], roughness_d=ir["roughness"],
                peak_to_peak_d=ir["peak_to_peak"], column_width_m=ir["column_width"],
                n_boundaries=ir["n_boundaries"], n_layers=me["n_layers"])


def fig_settled(run_dirs: Sequence[str], out: str, labels: Optional[Sequence[str]] = None,
                colours: bool = False, supersample: int = 2, dpi: int = 150, **measure_kw) -> dict:
    """Fig. 5.2: the last frame of every run with its layers, and the
    mixing measures of the first and the last frame in the title:
    M (0 layers, 1 random), the sorting index S (0 sorted columns, 1 random)
    and the boundary roughness R in diameters (cusp amplitude).
    ``colours``: RGB layer colours instead of grey/black stripes."""
    from .render import render_snapshot

    plt = _plt()
    labels = _labels(run_dirs, labels)
    res = []
    fig, axes = plt.subplots(1, len(run_dirs), figsize=(3.0 * len(run_dirs) + 0.4, 5.2), squeeze=False)
    for ax, d, lab in zip(axes[0], run_dirs, labels):
        ent = scan_snapshots(d)
        last = read_snapshot(ent[-1][2], velocity=False)
        m1 = settled_measures(d, snap=last, **measure_kw)
        m0 = settled_measures(d, frame=0, **measure_kw)
        if colours:
            img = render_snapshot(last, max(8, int(round(last.cell_width / THESIS_PIXEL[0]))),
                                  max(8, int(round(last.cell_height / THESIS_PIXEL[1]))), "layers", supersample)
            ax.imshow(img, extent=(0, last.cell_width * 100, 0, last.cell_height * 100), interpolation="nearest")
        else:
            img = density_picture(last, supersample=supersample)
            ax.imshow(img, cmap="gray", vmin=0, vmax=255, extent=(0, last.cell_width * 100, 0,
                                                                 last.cell_height * 100),
                      interpolation="nearest")
        ax.set_title(f"{lab}, t = {last.time:.3f} s\nM = {m1['M']:.2f} (t=0: {m0['M']:.2f}), "
                     f"S = {m1['sorting_index']:.2f}\nR = {m1['roughness_d']:.1f} d", fontsize=7)
        ax.set_xlabel("x [cm]", fontsize=7)
        ax.tick_params(labelsize=6)
        res.append(dict(run=d, label=lab, initial=m0, settled=m1))
    axes[0][0].set_ylabel("y [cm]", fontsize=7)
    fig.subplots_adjust(left=0.1, right=0.97, bottom=0.08, top=0.86, wspace=0.35)
    fig.savefig(str(out), dpi=dpi)
    plt.close(fig)
    return dict(runs=res)


# --------------------------------------------------------------------------
# velocity fields and autocorrelation (fig 6.1)
# --------------------------------------------------------------------------
def velocity_grid(snap, bin_diameters: float = 2.5):
    """Grain velocities averaged on square bins of ``bin_diameters`` x d.

    Returns (ux, uy, h): arrays (ny, nx) with row 0 at the bottom, NaN in
    empty bins, and the bin sizes (hx, hy) [m]."""
    h = bin_diameters * snap.grain_diameter
    nx = max(1, int(round(snap.cell_width / h)))
    ny = max(1, int(round(snap.cell_height / h)))
    mean, _ = bin_grains(snap.position, snap.velocity, snap.cell_width, snap.cell_height, nx, ny)
    return mean[..., 0], mean[..., 1], (snap.cell_width / nx, snap.cell_height / ny)


def velocity_field(entries, k: int, source: str = "grains", bin_diameters: float = 2.5, civ_stride: int = 2,
                   civ_supersample: int = 4, frame_spacing="auto", info: Optional[dict] = None):
    """Velocity field of snapshot ``k`` of a run (entries from
    :func:`gritpy.io.scan_snapshots`), row 0 at the bottom.

    * 'grains': grain velocities averaged on bins of ``bin_diameters`` d;
    * 'grid': the simulation's node field /fields/grain_velocity (halo
      average on the 2.5 d lattice, thesis eq. 4.11);
    * 'civ': CIV (thesis eqs 3.1-3.7) between camera-like pictures of
      snapshot k and a later one (tracers, anti-aliased, at the thesis'
      pixel size), displacements over the time between them.  The partner
      is picked from the grains' own velocities at k
      (:func:`gritpy.civ.pick_frame_pair`, ``frame_spacing`` 'auto'): the
      fastest 10 % move 0.9-3.2 d (about 2 d) and stay inside the search;
      a number [s] takes the snapshot nearest that spacing.  The choice
      (dt, predicted displacement, warnings) goes into ``info`` if given.

    Returns (ux, uy, (hx, hy), time) [m/s, m]."""
    _, t, p = entries[k]
    if source == "grains":
        snap = read_snapshot(p)
        ux, uy, h = velocity_grid(snap, bin_diameters)
        return ux, uy, h, t
    if source == "grid":
        snap = read_snapshot(p, fields=True, velocity=False)
        f = snap.fields
        if f is None or "grain_velocity" not in f.data:
            raise ValueError(f"{p}: no /fields/grain_velocity for source 'grid'")
        gv = f.data["grain_velocity"]
        return gv[..., 0], gv[..., 1], tuple(float(x) for x in f.spacing), t
    if source == "civ":
        from .civ import MULTIPASS_SEARCH, civ, grain_speed_percentiles, pick_frame_pair
        from .render import Camera, render_snapshot

        sk = read_snapshot(p)
        w = max(16, int(round(sk.cell_width / THESIS_PIXEL[0])))
        hgt = max(16, int(round(sk.cell_height / THESIS_PIXEL[1])))
        cam = Camera.for_snapshot(sk, w, hgt)
        v90, px90 = grain_speed_percentiles(sk.velocity, (cam.sx, cam.sy))
        pick = pick_frame_pair([e[1] for e in entries], k, v90, sk.grain_diameter, px90, MULTIPASS_SEARCH,
                               spacing=frame_spacing)
        a, b = pick["a"], pick["b"]
        sa = sk if a == k else read_snapshot(entries[a][2], velocity=False)
        sb = sk if b == k else read_snapshot(entries[b][2], velocity=False)
        ia = render_snapshot(sa, w, hgt, "tracers", civ_supersample)
        ib = render_snapshot(sb, w, hgt, "tracers", civ_supersample)
        r = civ(ia, ib, stride=civ_stride)
        dt = entries[b][1] - entries[a][1]
        if info is not None:
            info.update(pick, time=t, frame_times=[entries[a][1], entries[b][1]], p90_speed=v90)
        ux = (r.dx_fa * cam.sx / dt)[::-1]
        uy = (r.dy_fa * cam.sy / dt)[::-1]
        return ux, uy, (cam.sx * civ_stride, cam.sy * civ_stride), t
    raise ValueError("velocity source must be grains, grid or civ")


def moving_rows(ux, uy, fraction: float = 0.1) -> np.ndarray:
    """Rows of a velocity field (row 0 at the bottom) between the lowest and
    the highest row whose mean speed is at least ``fraction`` of the
    largest row mean: the zone of falling grains and rising bubbles,
    without the resting packing above and the empty gap below."""
    sp = np.hypot(np.asarray(ux, dtype=np.float64), np.asarray(uy, dtype=np.float64))
    with np.errstate(invalid="ignore"):
        rm = np.array([np.nanmean(r) if np.isfinite(r).any() else np.nan for r in sp])
    ok = np.isfinite(rm) & (rm >= fraction * np.nanmax(rm)) if np.isfinite(rm).any() and np.nanmax(rm) > 0 \
        else np.zeros(sp.shape[0], dtype=bool)
    out = np.zeros(sp.shape[0], dtype=bool)
    if ok.any():
        i = np.flatnonzero(ok)
        out[i[0]:i[-1] + 1] = True
    return out


def cy_line_wavenumber(C: np.ndarray, hx: float, hy: float, band: Optional[float] = None) -> dict:
    """Wave number of the vertical lines of C_y(d) (fig. 6.1, second rows).

    ``C`` is an :func:`gritpy.stats.autocorrelation_2d` map (centre = zero
    lag).  The lines run along d_y, so C is averaged over |d_y| <= ``band``
    (default a quarter of the field height) and symmetrised in d_x; the
    line spacing lambda is the first maximum at d_x > 0 that follows a
    minimum (parabolic vertex through the three points around it), and
    k = 2 pi / lambda.  ``contrast`` = maximum - minimum (no lines: NaN).
    ``half_width``: the half width at half height of the central line (the
    d_x > 0 where the averaged profile first falls below half its value at
    d_x = 0, interpolated linearly; the thesis' lines are "thinner" in
    water/glycerol); NaN when it never does.
    Eq. 6.1 is not divided by the number of overlapping points, which
    tapers C by (1 - |d_x| / L) and moves a peak at lambda by about
    -lambda^2 / (4 pi^2 (L - lambda)); cf. docs/thesis.md."""
    C = np.asarray(C, dtype=np.float64)
    ny2, nx2 = C.shape
    cy, cx = ny2 // 2, nx2 // 2
    nb = (ny2 // 2) // 4 if band is None else int(round(band / hy))
    nb = max(0, min(nb, cy))
    prof = C[cy - nb:cy + nb + 1].mean(axis=0)
    p = 0.5 * (prof[cx:] + prof[cx::-1])
    out = dict(k=float("nan"), wavelength=float("nan"), contrast=float("nan"), profile=p, band_rows=nb,
               half_width=float("nan"))
    below = np.flatnonzero(p[1:] < 0.5 * p[0]) + 1 if p[0] > 0 else np.array([], dtype=int)
    if below.size:
        j = int(below[0])
        out["half_width"] = float((j - 1 + (p[j - 1] - 0.5 * p[0]) / (p[j - 1] - p[j])) * hx)
    imin = None
    for i in range(1, p.size - 1):
        if imin is None:
            if p[i] < p[i - 1] and p[i] <= p[i + 1]:
                imin = i
        elif p[i] > p[i - 1] and p[i] >= p[i + 1] and p[i] > p[imin]:
            den = p[i - 1] - 2 * p[i] + p[i + 1]
            dl = 0.5 * (p[i - 1] - p[i + 1]) / den if den < 0 else 0.0
            lam = (i + float(np.clip(dl, -0.5, 0.5))) * hx
            out.update(k=2 * np.pi / lam, wavelength=lam, contrast=float(p[i] - p[imin]))
            break
    return out


def fig_autocorrelation(run_dir: str, out: str, n_times: int = 5, bin_diameters: float = 2.5,
                        max_lag: Optional[float] = None, label: Optional[str] = None, source: str = "grains",
                        t_start: Optional[float] = None, t_end: Optional[float] = None, zone: str = "all",
                        frame_spacing="auto") -> dict:
    """Fig. 6.1 for one run: C_x (top row) and C_y (bottom row) of eq. 6.1 at
    ``n_times`` equal time steps (the steps of :func:`fig_sequence` with the
    same arguments), velocity from ``source`` (:func:`velocity_field`);
    ``max_lag`` [m] limits the plotted lags (default half the cell width).
    ``zone``: 'all' (eq. 6.1 over the whole field, default) or 'moving'
    (only the rows of :func:`moving_rows`: in a small cell the contrast
    between the falling layer and the resting packing otherwise fills C_y
    with a horizontal band).  Returns the times and, per time, the wave
    number and spacing of the vertical lines in C_y (:func:`cy_line_wavenumber`);
    with source 'civ' also ``frame_pairs``: per time the frame pair picked
    by ``frame_spacing`` (see :func:`velocity_field`) and its warnings."""
    plt = _plt()
    entries = scan_snapshots(run_dir)
    chosen, targets, dev = equal_time_entries(entries, n_times, t_start, t_end)
    index = {e[2]: i for i, e in enumerate(entries)}
    fig, axes = plt.subplots(2, len(chosen), figsize=(2.2 * len(chosen) + 1.0, 4.6), squeeze=False)
    res = dict(source=source, zone=zone, times=[], lines=[], max_time_deviation=dev, bin_diameters=bin_diameters)
    if source == "civ":
        res.update(frame_spacing=frame_spacing, frame_pairs=[])
    im = None
    for col, (_, t, p) in enumerate(chosen):
        info = {} if source == "civ" else None
        ux, uy, (hx, hy), _ = velocity_field(entries, index[p], source, bin_diameters, frame_spacing=frame_spacing,
                                             info=info)
        if info is not None:
            res["frame_pairs"].append(info)
        if zone == "moving":
            rows = moving_rows(ux, uy)
            if rows.any():
                ux, uy = ux[rows], uy[rows]
        elif zone != "all":
            raise ValueError("zone must be all or moving")
        ncell = read_snapshot(p, velocity=False)
        lag = 0.5 * ncell.cell_width if max_lag is None else max_lag
        line = None
        for row, (u, name) in enumerate(((ux, "C_x"), (uy, "C_y"))):
            ax = axes[row][col]
            try:
                C = autocorrelation_2d(u)
            except ValueError:  # constant or empty field: nothing to correlate
                ax.text(0.5, 0.5, "no signal", ha="center", va="center", transform=ax.transAxes)
                ax.set_xticks([])
                ax.set_yticks([])
                continue
            ny, nx = u.shape
            ext = (-(nx - 1) * hx * 100, (nx - 1) * hx * 100, -(ny - 1) * hy * 100, (ny - 1) * hy * 100)
            im = ax.imshow(C, origin="lower", extent=ext, cmap="RdBu_r", vmin=-1, vmax=1, interpolation="nearest")
            ax.set_xlim(-lag * 100, lag * 100)
            ax.set_ylim(-lag * 100, lag * 100)
            ax.tick_params(labelsize=6)
            if row == 1:
                line = cy_line_wavenumber(C, hx, hy)
                if np.isfinite(line["wavelength"]):
                    for s in (-1, 1):
                        ax.axvline(s * line["wavelength"] * 100, color="k", lw=0.5, ls=":")
            if row == 0:
                ttl = f"t = {t:.3f} s"
                if info:
                    ttl += f", frames {info['dt'] * 1e3:.3g} ms apart"
                ax.set_title(ttl, fontsize=8 if not info else 6)
            if col == 0:
                ax.set_ylabel(f"${name[0]}_{name[2]}$   d_y [cm]", fontsize=8)
            if row == 1:
                ax.set_xlabel("d_x [cm]", fontsize=8)
        res["times"].append(t)
        res["lines"].append(None if line is None else dict(k=line["k"], wavelength=line["wavelength"],
                                                            contrast=line["contrast"], half_width=line["half_width"]))
    if im is not None:
        fig.colorbar(im, ax=axes.ravel().tolist(), shrink=0.8)
    fig.suptitle(f"velocity autocorrelation (eq. 6.1), {source}{' - ' + label if label else ''}", fontsize=9)
    fig.savefig(str(out), dpi=130)
    plt.close(fig)
    return res


# --------------------------------------------------------------------------
# velocity histograms and wave numbers (chapter 6 introduction)
# --------------------------------------------------------------------------
def fig_spectra(run_dirs: Sequence[str], out: str, n_times: int = 5, bin_diameters: float = 2.5,
                labels: Optional[Sequence[str]] = None, bins: int = 60, ymin: Optional[float] = None,
                ymax: Optional[float] = None, t_start: Optional[float] = None, t_end: Optional[float] = None) -> dict:
    """Velocity histograms (v_x, v_y of all grains) at equal time steps and
    the wave numbers of the density (area fraction) and velocity fields
    (u_x, u_y) against time.  Fields are binned at ``bin_diameters`` d; the
    x-spectrum is averaged over rows (``ymin``..``ymax`` [m] if given);
    k_dom is its largest peak at k > 0, k_mean = sum k P / sum P over
    k > 0 (:func:`gritpy.stats.mean_wavenumber`), which follows the
    coarsening more smoothly."""
    from .stats import area_fraction, velocity_histogram

    plt = _plt()
    labels = _labels(run_dirs, labels)
    fig, axes = plt.subplots(len(run_dirs), 3, figsize=(11, 3.0 * len(run_dirs)), squeeze=False)
    res = []
    for row, (d, lab) in enumerate(zip(run_dirs, labels)):
        entries = scan_snapshots(d)
        chosen, targets, dev = equal_time_entries(entries, n_times, t_start, t_end)
        rr = dict(run=d, label=lab, times=[], vx_std=[], vy_std=[], vy_mean=[], k={})
        for name in ("density", "ux", "uy"):
            rr["k"][name] = dict(dominant=[], mean=[])
        vmax = 0.0
        snaps = [read_snapshot(p) for _, _, p in chosen]
        for s in snaps:
            if s.n:
                vmax = max(vmax, float(np.max(np.abs(s.velocity))))
        vmax = vmax if vmax > 0 else 1.0
        for s in snaps:
            hist = velocity_histogram(s.velocity, bins=bins, vrange=(-vmax, vmax))
            c = 0.5 * (hist["edges"][1:] + hist["edges"][:-1])
            axes[row][0].semilogy(c, np.where(hist["vx"] > 0, hist["vx"], np.nan), lw=0.8, label=f"{s.time:.3f} s")
            axes[row][1].semilogy(c, np.where(hist["vy"] > 0, hist["vy"], np.nan), lw=0.8, label=f"{s.time:.3f} s")
            ux, uy, (hx, hy) = velocity_grid(s, bin_diameters)
            ny, nx = ux.shape
            phi = area_fraction(s.position, s.radius, s.cell_width, s.cell_height, nx, ny)
            yc = (np.arange(ny) + 0.5) * hy
            rows = np.ones(ny, dtype=bool)
            if ymin is not None:
                rows &= yc >= ymin
            if ymax is not None:
                rows &= yc <= ymax
            for name, f in (("density", phi), ("ux", ux), ("uy", uy)):
                try:
                    k, P = power_spectrum_x(f[rows], hx)
                    kd, _ = dominant_wavenumber(k, P)
                    km = mean_wavenumber(k, P)
                except ValueError:
                    kd = km = float("nan")
                if not (np.isfinite(P[1:]).any() and np.nansum(P[1:]) > 0):
                    kd = km = float("nan")
                rr["k"][name]["dominant"].append(kd)
                rr["k"][name]["mean"].append(km)
            rr["times"].append(s.time)
            rr["vx_std"].append(float(hist["std"][0]))
            rr["vy_std"].append(float(hist["std"][1]))
            rr["vy_mean"].append(float(hist["mean"][1]))
        for j, comp in enumerate(("v_x", "v_y")):
            axes[row][j].set_xlabel(f"${comp}$ [m/s]", fontsize=8)
            axes[row][j].set_ylabel(f"{lab}\nprobability density", fontsize=8)
            axes[row][j].legend(fontsize=6)
        ax = axes[row][2]
        for name, st in (("density", "o-"), ("ux", "s-"), ("uy", "^-")):
            ax.plot(rr["times"], rr["k"][name]["mean"], st, ms=3, lw=0.8, label=f"{name} (mean k)")
            ax.plot(rr["times"], rr["k"][name]["dominant"], st, ms=3, lw=0.4, alpha=0.4, label=f"{name} (peak)")
        ax.set_xlabel("t [s]", fontsize=8)
        ax.set_ylabel("k [rad/m]", fontsize=8)
        ax.legend(fontsize=5)
        rr["max_time_deviation"] = dev
        res.append(rr)
    fig.subplots_adjust(left=0.07, right=0.98, bottom=0.12, top=0.95, wspace=0.3, hspace=0.35)
    fig.savefig(str(out), dpi=130)
    plt.close(fig)
    return dict(bin_diameters=bin_diameters, runs=res)


# --------------------------------------------------------------------------
# excess path length (fig 6.4)
# --------------------------------------------------------------------------
def _first_snapshot(run_dir):
    return read_snapshot(scan_snapshots(run_dir)[0][2], velocity=False)


def _mixing_series(run_dir: str, n_lowest: int, every: int = 1):
    """The n_lowest lowest grains (at the first frame) of every frame,
    sorted by their initial height."""
    first = _first_snapshot(run_dir)
    sel = lowest(first.position, n_lowest)
    return read_series(run_dir, velocity=False, grains=sel, every=every)


def excess_interval_study(series, n: int, intervals: Sequence[Optional[float]]) -> list:
    """Eq. 6.2 for several frame intervals (subsampled frames): per interval
    the interval, frames used, final drop and final excess, and the curves.
    The series is first cut at the last multiple of the largest interval,
    so that every interval ends at the same frame and the finals compare."""
    t = series.times
    big = max([iv for iv in intervals if iv] or [0.0])
    nt = t.size
    if big > 0:
        t_last = t[0] + np.floor((t[-1] - t[0]) / big + 1e-6) * big
        nt = int(np.argmin(np.abs(t - t_last))) + 1
    out = []
    for iv in intervals:
        r = excess_path_length(t[:nt], series.position[:nt, :n], n=n, radius=series.radius[:n],
                               frame_interval=iv)
        out.append(dict(interval=r["interval"], requested=iv, frames=int(r["frames"].size),
                        final_time=float(r["t"][-1]), final_drop=float(r["drop"][-1]),
                        final_excess=float(r["excess"][-1]),
                        drop=r["drop"], excess=r["excess"]))
    return out


def default_intervals(times) -> list:
    """Frame intervals worth comparing: every frame, the thesis' camera
    intervals (1 ms air, 20 ms water/glycerol) and 2, 5, 10 x the output
    interval, those at least the output interval and at most a third of
    the run, sorted."""
    t = np.asarray(times)
    if t.size < 2:
        return [None]
    dt = float(f"{float(np.median(np.diff(t))):.3g}")  # the nominal output interval
    span = t[-1] - t[0]
    cand = {float(f"{dt * k:.3g}") for k in (2, 5, 10)} | {1e-3, 2e-2}
    ivs = sorted(c for c in cand if c > dt * (1 + 1e-3) and c <= span / 3 * (1 + 1e-6))
    return [None] + ivs


def fig_excess_path(run_dirs: Sequence[str], out: str, n=None, labels: Optional[Sequence[str]] = None,
                    frame_interval="camera", intervals: Optional[Sequence[float]] = None,
                    every: int = 1, at_drop: Optional[Sequence[float]] = None) -> dict:
    """Fig. 6.4: excess path length r against the centre-of-mass drop
    Delta r_c of the N lowest grains (eq. 6.2), one curve per run, with the
    path summed over frames ``frame_interval`` apart (default 'camera':
    the thesis' 1 ms, or every frame with a note when the output is
    coarser; :func:`gritpy.mixing.resolve_frame_interval`).  ``n``: grain count spec (:func:`gritpy.mixing.scaled_count`;
    default the thesis' 8000 of 180 000).  A second panel shows, for the
    first run, r(Delta r_c) for several frame intervals (``intervals``,
    default :func:`default_intervals`): eq. 6.2 depends on the interval.
    ``at_drop``: Delta r_c values [m] at which r is also returned (:func:`gritpy.mixing.excess_at_drop`).
    Returns counts, finals, r at those drops, the largest drop and the interval study."""
    plt = _plt()
    labels = _labels(run_dirs, labels)
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.6))
    res = dict(runs=[], frame_interval=frame_interval)
    for i, (d, lab) in enumerate(zip(run_dirs, labels)):
        first = _first_snapshot(d)
        cn = scaled_count(n, first.n, THESIS_N_EXCESS, cell_width=first.cell_width)
        ser = _mixing_series(d, cn.count, every)
        ex = excess_path_length(ser.times, ser.position, n=cn.count, radius=ser.radius,
                                frame_interval=frame_interval)
        axes[0].plot(ex["drop"] * 100, ex["excess"] * 100, label=lab)
        info = dict(run=d, label=lab, count=cn.as_dict(), count_text=cn.describe("excess path"),
                    interval=ex["interval"], interval_note=ex["interval_note"], frames=int(ex["frames"].size),
                    final_drop=float(ex["drop"][-1]), final_excess=float(ex["excess"][-1]),
                    max_drop=float(ex["drop"].max()))
        if at_drop:
            info["at_drop"] = excess_at_drop(ex["drop"], ex["excess"], at_drop)
        if i == 0:
            ivs = default_intervals(ser.times) if intervals is None else list(intervals)
            study = excess_interval_study(ser, cn.count, ivs)
            for s in study:
                axes[1].plot(s["drop"] * 100, s["excess"] * 100, label=f"every {s['interval'] * 1e3:.3g} ms "
                                                                        f"({s['frames']} frames)")
            axes[1].set_title(f"{lab}: frame interval", fontsize=8)
            info["interval_study"] = [{k: v for k, v in s.items() if k not in ("drop", "excess")} for s in study]
        res["runs"].append(info)
    for ax in axes:
        ax.set_xlabel(r"$\Delta r_c$ [cm]")
        ax.set_ylabel("excess path length r [cm]")
        ax.legend(fontsize=6)
    fig.subplots_adjust(left=0.08, right=0.98, bottom=0.14, top=0.92, wspace=0.25)
    fig.savefig(str(out), dpi=130)
    plt.close(fig)
    return res


# --------------------------------------------------------------------------
# the packing's compaction and dilation (fig 6.2)
# --------------------------------------------------------------------------
def fig_compaction(run_dirs: Sequence[str], out: str, labels: Optional[Sequence[str]] = None,
                   t_end: Optional[float] = None, zone: float = 0.25, bin_diameters: float = 2.5,
                   low: float = 0.8, bubble_time: float = 0.126,
                   at: Sequence[float] = (0.02, 0.04, 0.06, 0.08, 0.1, 0.126)) -> dict:
    """Fig. 6.2's bulk-modulus statements by number (:func:`gritpy.mixing.packing_compaction`):
    per run against time, the fall of the packing's bottom and top surfaces (the gap's fluid
    compressed under the packing's weight; the bottom until grains rain out of it), the area
    fraction of the packing's upper zone relative to release (its dilation: the thesis'
    "bubbles of low particle density ... in the top of the cell" at 1 kPa, t <= 0.126 s,
    ``bubble_time``, marked) and the fraction of that zone below ``low`` times the packing's
    density. ``rows``: the values at the snapshots nearest to the times ``at``."""
    from .mixing import packing_compaction

    plt = _plt()
    labels = _labels(run_dirs, labels)
    fig, axes = plt.subplots(1, 3, figsize=(11, 3.4))
    res = dict(runs=[], zone=zone, bin_diameters=bin_diameters, low=low, bubble_time=bubble_time)
    for d, lab in zip(run_dirs, labels):
        snaps = [read_snapshot(p, velocity=False) for _, t, p in scan_snapshots(d) if t_end is None or t <= t_end + 1e-12]
        c = packing_compaction(snaps, zone=zone, bin_diameters=bin_diameters, low=low)
        t = np.asarray(c["times"])
        ln, = axes[0].plot(t, np.asarray(c["bottom_drop"]) * 1e3, label=f"{lab}: bottom")
        axes[0].plot(t, np.asarray(c["top_drop"]) * 1e3, "--", color=ln.get_color(), label=f"{lab}: top")
        axes[1].plot(t, c["dilation"], label=lab)
        axes[2].plot(t, c["low_area"], label=lab)
        rows = []
        for ta in at:
            if ta <= t[-1] + 1e-12:
                k = int(np.argmin(np.abs(t - ta)))
                rows.append({key: (float(t[k]) if key == "times" else c[key][k])
                             for key in ("times", "bottom_drop", "top_drop", "com_drop", "dilation", "low_area")})
        res["runs"].append(dict(run=d, label=lab, rows=rows, **c))
    for ax, yl in zip(axes, ("packing's bottom and top surfaces: drop [mm]", "upper zone: area fraction / at release",
                             f"upper zone: area below {low:g} x packing density")):
        ax.axvline(bubble_time, color="0.7", lw=0.6)
        ax.set_xlabel("t [s]", fontsize=8)
        ax.set_ylabel(yl, fontsize=8)
        ax.legend(fontsize=6)
    fig.subplots_adjust(left=0.06, right=0.98, bottom=0.14, top=0.95, wspace=0.3)
    fig.savefig(str(out), dpi=130)
    plt.close(fig)
    return res


# --------------------------------------------------------------------------
# the density contrast of fingers and bubbles (fig 5.1)
# --------------------------------------------------------------------------
def fig_contrast(run_dirs: Sequence[str], out: str, labels: Optional[Sequence[str]] = None,
                 t_end: Optional[float] = None, every: int = 1, bin_diameters: float = 2.5,
                 margin_diameters: float = 2.0, empty: float = 0.1,
                 at: Sequence[float] = (0.005, 0.01, 0.025, 0.05), floor_diameters: float = 0.0) -> dict:
    """Fig. 5.1's density contrast by number (:func:`gritpy.mixing.gap_contrast`): per run, the
    density at which the fallen grains sit (1: fingers as dense as the packing) and the empty
    share of the gap zone, both against the fallen fraction, so that runs of different speed
    (air and water/glycerol) are compared at the same stage. ``rows``: the values where the
    fallen fraction first reaches each of ``at``; ``arrival``: the values when the first grain
    lands (within 1 d of the floor), before any floor pile; ``floor_diameters``: the floor rows
    left out of the gap zone (:func:`gritpy.mixing.gap_contrast`)."""
    from .mixing import at_arrival, at_fallen_fraction, gap_contrast

    plt = _plt()
    labels = _labels(run_dirs, labels)
    fig, axes = plt.subplots(1, 2, figsize=(8, 3.4))
    res = dict(runs=[], bin_diameters=bin_diameters, margin_diameters=margin_diameters, empty=empty,
               floor_diameters=floor_diameters)
    for d, lab in zip(run_dirs, labels):
        entries = [e for e in scan_snapshots(d) if t_end is None or e[1] <= t_end + 1e-12]
        entries = entries[:1] + entries[1::max(1, int(every))]
        c = gap_contrast([read_snapshot(p, velocity=False) for _, _, p in entries], bin_diameters=bin_diameters,
                         margin_diameters=margin_diameters, empty=empty, floor_diameters=floor_diameters)
        f = np.asarray(c["fallen_fraction"])
        ok = f > 0
        q = np.asarray(c["finger_density_q"])
        ln, = axes[0].semilogx(f[ok], np.asarray(c["finger_density"])[ok], label=lab)
        axes[0].fill_between(f[ok], q[ok, 0], q[ok, 2], color=ln.get_color(), alpha=0.15, lw=0)
        axes[1].semilogx(f[ok], np.asarray(c["empty_area"])[ok], label=lab)
        arr = at_arrival(c)
        if arr is not None:
            axes[1].plot([arr["fallen_fraction"]], [arr["empty_area"]], "o", color=ln.get_color(), ms=5)
        res["runs"].append(dict(run=d, label=lab, rows=at_fallen_fraction(c, at), arrival=arr, **c))
    axes[0].set_ylabel("fallen grains: local density / packing's (mean, 10-90 %)", fontsize=8)
    axes[1].set_ylabel(f"gap zone: area below {empty:g} x packing density", fontsize=8)
    axes[1].set_title("o: the first grain lands", fontsize=7)
    for ax in axes:
        ax.set_xlabel("fallen fraction of the grains", fontsize=8)
        ax.legend(fontsize=6)
    fig.subplots_adjust(left=0.08, right=0.98, bottom=0.14, top=0.95, wspace=0.3)
    fig.savefig(str(out), dpi=130)
    plt.close(fig)
    return res


# --------------------------------------------------------------------------
# pair separation (fig 6.5) and the exponent over seeds
# --------------------------------------------------------------------------
def pair_analysis(run_dir: str, m=None, kind: str = "mean", fit_tmin: Optional[float] = None,
                  fit_tmax: Optional[float] = None, origin="release", every: int = 1, bootstrap: int = 200,
                  frame_interval: Optional[float] = None) -> dict:
    """Delta d(t) of one run in all three readings, with fits.

    ``m``: grain count spec (default the thesis' 600 of 180 000);
    ``origin``: the time origin (:func:`gritpy.mixing.time_origin`);
    the fit window defaults to the last decade before the stop,
    [t_end / 10, t_end] (t from the origin); fits of every reading over
    that window, a two-segment fit over all t > 0 (early and late
    exponents, crossover time) and a block bootstrap of the chosen
    reading's b (``bootstrap`` draws; 0: none).  Returns a dict (arrays
    t, dd_* and local slopes included)."""
    first = _first_snapshot(run_dir)
    cm = scaled_count(m, first.n, THESIS_M_PAIRS, cell_width=first.cell_width)
    ser = _mixing_series(run_dir, cm.count, every)
    times, pos = ser.times, ser.position
    if frame_interval:
        from .mixing import subsample_frames

        fr = subsample_frames(times, frame_interval)
        times, pos = times[fr], pos[fr]
    ps = pair_separation(times, pos, m=cm.count, diameter=ser.grain_diameter, kind=kind)
    t0 = time_origin(ps["t"], pos[:ps["n_frames_used"]], origin, diameter=ser.grain_diameter)
    t = ps["t"] - t0
    pos_t = t[t > 0]
    if pos_t.size < 3:
        raise ValueError(f"{run_dir}: fewer than 3 frames after the time origin before the stop")
    t_end = float(pos_t.max())
    tmin = t_end / 10 if fit_tmin is None else fit_tmin
    tmax = t_end if fit_tmax is None else fit_tmax
    fits, broken, slopes, mid = {}, {}, {}, {}
    for k, key in (("mean", "dd_mean"), ("vector", "dd_vector"), ("mean-change", "dd_change")):
        try:
            mid[k] = intermediate_exponent(t, ps[key])
        except ValueError as exc:
            mid[k] = dict(error=str(exc))
        try:
            fits[k] = fit_power_law(t, ps[key], tmin, tmax).as_dict()
        except ValueError as exc:
            fits[k] = dict(error=str(exc))
        try:
            broken[k] = fit_broken_power_law(t, ps[key]).as_dict()
        except ValueError as exc:
            broken[k] = dict(error=str(exc))
        slopes[k] = local_slope(t, ps[key])
    boot = None
    if bootstrap:
        try:
            boot = bootstrap_exponent(ps, t, kind, tmin, tmax, n_boot=bootstrap)
        except ValueError as exc:
            boot = dict(error=str(exc))
    return dict(run=run_dir, kind=ps["kind"], count=cm.as_dict(), count_text=cm.describe("pair separation"),
                n_total=first.n, n_pairs=ps["n_pairs"], r0_mean=ps["r0_mean"], diameter=ser.grain_diameter,
                frames=ps["n_frames_used"], stop_time=ps["stop_time"], origin=origin, t0=t0,
                fit_window=[tmin, tmax], fits=fits, broken=broken, intermediate=mid, bootstrap=boot,
                final_mean_over_r0=float(ps["dd_mean"][-1] / ps["r0_mean"]),
                final_vector_over_d=float(ps["dd_vector"][-1] / ser.grain_diameter),
                viscosity=viscosity_from_options(ser.options), t=t, dd_mean=ps["dd_mean"],
                dd_vector=ps["dd_vector"], dd_change=ps["dd_change"], local_slope=slopes)


def fig_pair_separation(run_dirs: Sequence[str], out: str, labels: Optional[Sequence[str]] = None,
                        **kw) -> dict:
    """Fig. 6.5: Delta d(t) on log-log axes for every run, one panel per
    reading (the thesis' <|r_ij|>, the change of the pair vector, the
    change of the mean distance), with the power law a t^b fitted over
    the window (solid) and a fourth panel of local slopes d ln Delta d /
    d ln t.  Keyword arguments go to :func:`pair_analysis`."""
    plt = _plt()
    labels = _labels(run_dirs, labels)
    fig, axes = plt.subplots(1, 4, figsize=(15, 3.8))
    titles = {"mean": r"$\langle|r_{ij}(t)|\rangle$ (thesis)", "vector": r"$\langle|r_{ij}(t)-r_{ij}(0)|\rangle$",
              "mean-change": r"$\langle|r_{ij}(t)|\rangle-\langle|r_{ij}(0)|\rangle$"}
    res = []
    for d, lab in zip(run_dirs, labels):
        a = pair_analysis(d, **kw)
        t = a["t"]
        ok = t > 0
        for ax, (k, key) in zip(axes, (("mean", "dd_mean"), ("vector", "dd_vector"), ("mean-change", "dd_change"))):
            y = a[key]
            good = ok & (y > 0)
            line, = ax.loglog(t[good], y[good] * 100, ".", ms=3, label=lab)
            f = a["fits"][k]
            if "b" in f:
                tt = np.geomspace(f["tmin"], f["tmax"], 30)
                ax.loglog(tt, f["a"] * tt ** f["b"] * 100, "-", color=line.get_color(), lw=1,
                          label=f"b = {f['b']:.2f} ± {f['se_b']:.2f} [{f['tmin'] * 1e3:.3g}, {f['tmax'] * 1e3:.3g}] ms")
            ax.set_title(titles[k], fontsize=8)
            ax.set_xlabel("t [s]")
            axes[3].semilogx(t[ok], a["local_slope"][k][ok], lw=0.8, color=line.get_color(),
                             ls={"mean": "-", "vector": "--", "mean-change": ":"}[k])
        res.append({k: v for k, v in a.items() if k not in ("t", "dd_mean", "dd_vector", "dd_change",
                                                            "local_slope")})
    axes[0].set_ylabel(r"$\Delta d$ [cm]")
    for ax in axes[:3]:
        ax.legend(fontsize=5)
    axes[3].set_ylabel("local slope (solid: thesis, dashed: vector, dotted: change)", fontsize=7)
    axes[3].set_xlabel("t [s]")
    for b in (0.5, 1.0, 1.5):
        axes[3].axhline(b, color="grey", lw=0.5)
    axes[3].set_ylim(-0.5, 3.5)  # the change readings diverge where they cross zero
    fig.subplots_adjust(left=0.06, right=0.99, bottom=0.13, top=0.92, wspace=0.28)
    fig.savefig(str(out), dpi=130)
    plt.close(fig)
    return dict(runs=res)


def pair_exponents(run_dirs: Sequence[str], kind: str = "mean", group_by: str = "viscosity",
                   merge: Sequence[str] = (), **kw) -> dict:
    """The pair-separation exponent b of several runs (seeds), grouped by
    viscosity (from each run's -fluid_viscosity; ``group_by='none'``: one
    group): per group the mean, the sample standard deviation over the
    seeds and the standard error of the mean (:func:`gritpy.mixing.seed_spread`),
    and per run b, its residual standard error, its block-bootstrap
    standard error and the fit window.  Keyword arguments go to
    :func:`pair_analysis` (fit window, counts, origin).

    ``merge``: JSON files of earlier results (``gritpy exponent --json``)
    whose runs join the groups without their snapshots, so that a sweep
    measured over several sessions (or machines) is summarised in one
    place; see :func:`merge_exponent_runs`."""
    kw.setdefault("bootstrap", 100)
    settings = dict(kind=kind, m=kw.get("m"), fit_tmin=kw.get("fit_tmin"), fit_tmax=kw.get("fit_tmax"),
                    origin=kw.get("origin", "release"))
    runs = []
    for d in run_dirs:
        a = pair_analysis(d, kind=kind, **kw)
        f = a["fits"][a["kind"]]
        runs.append(dict(run=d, viscosity=a["viscosity"], b=f.get("b"), se_b=f.get("se_b"),
                         bootstrap_se=(a["bootstrap"] or {}).get("se"), fit_window=a["fit_window"],
                         n_pairs=a["n_pairs"], count=a["count"]["count"], broken=a["broken"][a["kind"]],
                         intermediate=a["intermediate"][a["kind"]]))
    runs = merge_exponent_runs(runs, merge, settings)
    groups = group_exponents(runs, group_by)
    crossings = [c for key in ("b_intermediate", "b_early") for c in exponent_crossings(groups, key)]
    return dict(kind=kind, settings=settings, groups=groups, crossings=crossings, runs=runs)


def merge_exponent_runs(runs: list, merge: Sequence[str], settings: dict) -> list:
    """``runs`` followed by the runs of the earlier results in the JSON files
    ``merge`` (each marked with ``merged_from``).  A run analysed afresh
    replaces a merged one of the same directory name.  The files must have
    been made with the same reading (``kind``) and, where they record them
    (``settings``), the same fit settings; otherwise the exponents would not
    be comparable and a ValueError names the difference.  The count is
    compared as resolved: merged runs must have the fresh runs' grain count
    (the M of the pairs), however ``m`` was spelled."""
    fresh = {os.path.basename(os.path.normpath(r["run"])) for r in runs}
    counts = {r["count"] for r in runs}
    out = list(runs)
    for path in merge:
        with open(path) as fh:
            old = json.load(fh)
        if old.get("kind") != settings["kind"]:
            raise ValueError(f"--merge {path}: made with --kind {old.get('kind')}, not {settings['kind']}")
        for key, val in (old.get("settings") or {}).items():
            # m is compared as the count it resolves to, per run below ("auto", "600" and 600 can be one count)
            if key not in ("kind", "m") and val != settings.get(key):
                raise ValueError(f"--merge {path}: made with {key} = {val!r}, here {settings.get(key)!r}")
        for r in old.get("runs", []):
            name = os.path.basename(os.path.normpath(r["run"]))
            if name in fresh:
                continue
            if not counts:
                counts.add(r.get("count"))
            if r.get("count") not in counts:
                raise ValueError(f"--merge {path}: run {r['run']} used {r.get('count')} grains, here "
                                 f"{sorted(counts)}: pass the same --m")
            fresh.add(name)
            out.append(dict(r, merged_from=path))
    return out


def group_exponents(runs: Sequence[dict], group_by: str = "viscosity") -> list:
    """Per group (viscosity, or ``group_by='none'``: one) of ``runs`` (entries of
    :func:`pair_exponents`), the seed spread of b, of the two-segment fit's
    early and late exponents and of the intermediate exponent, ordered by
    viscosity."""
    groups = {}
    for r in runs:
        key = "all" if group_by == "none" else (r["viscosity"] if r["viscosity"] is not None else "unknown")
        groups.setdefault(key, []).append(r)
    out = []
    for key, rs in groups.items():
        sp = seed_spread([r["b"] for r in rs])
        sp1 = seed_spread([r["broken"].get("b1") for r in rs])
        sp2 = seed_spread([r["broken"].get("b2") for r in rs])
        spm = seed_spread([r["intermediate"].get("b") for r in rs])
        out.append(dict(viscosity=key, b=sp, b_early=sp1, b_late=sp2, b_intermediate=spm, runs=[r["run"] for r in rs]))
    out.sort(key=lambda g: (isinstance(g["viscosity"], str), g["viscosity"] if not isinstance(g["viscosity"], str) else 0))
    return out


THESIS_B = ((1.82e-5, 7.3e-5, 1.0, "thesis: b = 1.0 (ballistic)"), (1.28e-4, 4.418e-3, 0.5, "thesis: 0.5 early"),
            (1.28e-4, 4.418e-3, 1.5, "thesis: 1.5 late"))


def fig_exponent_vs_viscosity(result: dict, out: str, title: Optional[str] = None) -> str:
    """The exponent b against the viscosity (beyond the thesis: issue 13.4), from
    :func:`pair_exponents`: every run's b (small dots), each group's mean with its
    standard error over the seeds (no bar for a single seed), the early and late
    exponents of the two-segment fit, the intermediate exponent
    (:func:`gritpy.mixing.intermediate_exponent`), and the thesis' values over
    the viscosity ranges it gives them for (fig. 6.5)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.2, 4.6))
    groups = [g for g in result["groups"] if not isinstance(g["viscosity"], str)]
    for key, lab, mk, col in (("b", f"fit over the window ({result['kind']})", "o", "k"),
                              ("b_early", "two segments: early", "v", "tab:blue"),
                              ("b_late", "two segments: late", "^", "tab:red"),
                              ("b_intermediate", "intermediate (slope minimum before the growth)", "s", "tab:purple")):
        mu = np.array([g["viscosity"] for g in groups], dtype=float)
        m = np.array([g[key]["mean"] for g in groups], dtype=float)
        e = np.array([g[key]["sem"] if g[key]["n"] > 1 else np.nan for g in groups], dtype=float)
        ok = np.isfinite(m)
        if not ok.any():
            continue
        ax.errorbar(mu[ok] * 1e3, m[ok], yerr=np.where(np.isfinite(e[ok]), e[ok], 0), fmt=mk + "-", color=col, ms=6,
                    lw=0.8, capsize=3, label=lab + " (mean ± se over seeds)")
    for r in result["runs"]:
        if r["b"] is not None and r["viscosity"] is not None:
            ax.plot(r["viscosity"] * 1e3, r["b"], ".", color="0.5", ms=4)
    for lo, hi, b, lab in THESIS_B:
        ax.plot([lo * 1e3, hi * 1e3], [b, b], "--", color="tab:green", lw=2, alpha=0.6)
        ax.annotate(lab, (lo * 1e3, b), fontsize=7, color="tab:green", xytext=(2, 3), textcoords="offset points")
    for c in result.get("crossings", []):
        if c["key"] == "b_intermediate" and c["mu"] is not None:
            lo, hi = c["mu_lo"] or c["mu"], c["mu_hi"] or c["mu"]  # open side: no bar (beyond the range)
            ax.errorbar([c["mu"] * 1e3], [c["level"]],
                        xerr=[[max(c["mu"] - lo, 0) * 1e3], [max(hi - c["mu"], 0) * 1e3]],
                        fmt="x", color="tab:purple", ms=9, capsize=4, lw=1.5)
            ax.annotate(f"b = {c['level']:g} at {c['mu'] * 1e3:.2g} mPa s", (c["mu"] * 1e3, c["level"]), fontsize=7,
                        color="tab:purple", xytext=(4, -11), textcoords="offset points")
    ax.set_xscale("log")
    ax.set_xlabel(r"$\mu$ [mPa s]")
    ax.set_ylabel("pair-separation exponent b")
    n = [g["b"]["n"] for g in groups]
    ax.set_title(title or f"b against viscosity, {min(n) if n else 0}-{max(n) if n else 0} seeds per point", fontsize=9)
    ax.legend(fontsize=6.5, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=2, frameon=False)
    fig.tight_layout()
    fig.savefig(out, dpi=130, bbox_inches="tight")
    plt.close(fig)
    return out


# --------------------------------------------------------------------------
def make_figures(run_dirs: Sequence[str], outdir: str, n_lowest=None, pairs_m=None,
                 fit_tmin: Optional[float] = None, fit_tmax: Optional[float] = None,
                 n_times: int = 5, bin_diameters: float = 2.5, every: int = 1,
                 labels: Optional[Sequence[str]] = None, kind: str = "mean", source: str = "grains",
                 frame_interval="camera", origin="release", frame_spacing="auto") -> dict:
    """All the figures for the given runs into ``outdir``: sequence.png,
    settled.png, autocorr_<run>.png, spectra.png, excess_path.png,
    pair_separation.png and figures.json (the numbers; with ``source``
    'civ' the frame pair of each CIV time, see :func:`velocity_field`,
    under autocorrelation/frame_pairs).  Counts: specs of
    :func:`gritpy.mixing.scaled_count` (default the thesis' fractions)."""
    os.makedirs(outdir, exist_ok=True)
    labels = _labels(run_dirs, labels)
    summary = dict(runs=run_dirs, labels=labels)
    summary["sequence"] = fig_sequence(run_dirs, os.path.join(outdir, "sequence.png"), n=n_times, labels=labels)
    summary["settled"] = fig_settled(run_dirs, os.path.join(outdir, "settled.png"), labels=labels)
    summary["autocorrelation"] = [
        fig_autocorrelation(d, os.path.join(outdir, f"autocorr_{_safe(lab)}.png"), n_times, bin_diameters,
                            label=lab, source=source, frame_spacing=frame_spacing)
        for d, lab in zip(run_dirs, labels)]
    summary["spectra"] = fig_spectra(run_dirs, os.path.join(outdir, "spectra.png"), n_times, bin_diameters,
                                     labels=labels)
    summary["excess"] = fig_excess_path(run_dirs, os.path.join(outdir, "excess_path.png"), n=n_lowest,
                                        labels=labels, frame_interval=frame_interval, every=every)
    summary["pairs"] = fig_pair_separation(run_dirs, os.path.join(outdir, "pair_separation.png"), labels=labels,
                                           m=pairs_m, kind=kind, fit_tmin=fit_tmin, fit_tmax=fit_tmax,
                                           every=every, origin=origin)
    _dump(summary, os.path.join(outdir, "figures.json"))
    return summary
