"""Figures analogous to thesis figs 6.1, 6.4 and 6.5 from grit run directories.

* ``autocorr_<run>.png`` (fig 6.1): C_x(d) (top row) and C_y(d) (bottom row)
  at ``n_times`` instants evenly spaced over the run, from grain velocities
  averaged in square bins of ``bin_diameters`` mean diameters (eq. 6.1,
  empty bins absent).
* ``excess_path.png`` (fig 6.4): excess path length r versus centre-of-mass
  drop Delta r_c of the N lowest grains (eq. 6.2), one curve per run.
* ``pair_separation.png`` (fig 6.5): Delta d(t) log-log for each run with
  the power-law fit a t^b over the chosen window.
* ``figures.json``: the numbers behind the plots (fits with standard
  errors, pair counts, stop times).
"""

from __future__ import annotations

import json
import os
from typing import Optional, Sequence

import numpy as np

from .io import read_series, read_snapshot, scan_snapshots
from .mixing import excess_path_length, fit_power_law, lowest, pair_separation
from .stats import autocorrelation_2d, bin_grains

__all__ = ["velocity_grid", "fig_autocorrelation", "fig_excess_path", "fig_pair_separation", "make_figures"]


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def velocity_grid(snap, bin_diameters: float = 2.5):
    """Grain velocities averaged on square bins of ``bin_diameters`` x d.

    Returns (ux, uy, h): arrays (ny, nx) with row 0 at the bottom, NaN in
    empty bins, and the bin sizes (hx, hy) [m]."""
    h = bin_diameters * snap.grain_diameter
    nx = max(1, int(round(snap.cell_width / h)))
    ny = max(1, int(round(snap.cell_height / h)))
    mean, _ = bin_grains(snap.position, snap.velocity, snap.cell_width, snap.cell_height, nx, ny)
    return mean[..., 0], mean[..., 1], (snap.cell_width / nx, snap.cell_height / ny)


def fig_autocorrelation(run_dir: str, out: str, n_times: int = 5, bin_diameters: float = 2.5,
                        max_lag: Optional[float] = None, label: Optional[str] = None) -> dict:
    """Fig. 6.1 analogue for one run.  ``max_lag`` [m] limits the plotted
    lags (default: half the cell width).  Returns the times used."""
    plt = _plt()
    entries = scan_snapshots(run_dir)
    k = np.unique(np.rint(np.linspace(0, len(entries) - 1, min(n_times, len(entries)))).astype(int))
    chosen = [entries[i] for i in k]
    fig, axes = plt.subplots(2, len(chosen), figsize=(2.2 * len(chosen) + 1.0, 4.6), squeeze=False)
    times = []
    im = None
    for col, (_, t, p) in enumerate(chosen):
        snap = read_snapshot(p)
        ux, uy, (hx, hy) = velocity_grid(snap, bin_diameters)
        lag = 0.5 * snap.cell_width if max_lag is None else max_lag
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
            im = ax.imshow(C, origin="lower", extent=ext, cmap="RdBu_r", vmin=-1, vmax=1,
                           interpolation="nearest")
            ax.set_xlim(-lag * 100, lag * 100)
            ax.set_ylim(-lag * 100, lag * 100)
            ax.tick_params(labelsize=6)
            if row == 0:
                ax.set_title(f"t = {t:.3f} s", fontsize=8)
            if col == 0:
                ax.set_ylabel(f"${name[0]}_{name[2]}$   d_y [cm]", fontsize=8)
            if row == 1:
                ax.set_xlabel("d_x [cm]", fontsize=8)
        times.append(t)
    if im is not None:
        fig.colorbar(im, ax=axes.ravel().tolist(), shrink=0.8)
    fig.suptitle(f"velocity autocorrelation (eq. 6.1){' - ' + label if label else ''}", fontsize=9)
    fig.savefig(str(out), dpi=130)
    plt.close(fig)
    return dict(times=times, bin_diameters=bin_diameters)


def _mixing_series(run_dir: str, n_lowest: int, every: int = 1):
    first = read_snapshot(scan_snapshots(run_dir)[0][2], velocity=False)
    sel = lowest(first.position, n_lowest)
    return read_series(run_dir, velocity=False, grains=sel, every=every)


def fig_excess_path(results: Sequence[dict], labels: Sequence[str], out: str):
    """Fig. 6.4 analogue: excess path length vs centre-of-mass drop [cm]."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(4.5, 3.5))
    for r, lab in zip(results, labels):
        ax.plot(r["drop"] * 100, r["excess"] * 100, label=lab)
    ax.set_xlabel(r"$\Delta r_c$ [cm]")
    ax.set_ylabel("excess path length r [cm]")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(str(out), dpi=130)
    plt.close(fig)


def fig_pair_separation(results: Sequence[dict], fits: Sequence, labels: Sequence[str], out: str):
    """Fig. 6.5 analogue: Delta d(t) log-log with power-law fits."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(4.5, 3.5))
    for r, f, lab in zip(results, fits, labels):
        ok = (r["t"] > 0) & (r["dd"] > 0)
        line, = ax.loglog(r["t"][ok], r["dd"][ok] * 100, ".", ms=3, label=lab)
        if f is not None:
            tt = np.geomspace(f.tmin, f.tmax, 50)
            ax.loglog(tt, f(tt) * 100, "-", color=line.get_color(), lw=1,
                      label=f"fit b = {f.b:.2f} ± {f.se_b:.2f}")
    ax.set_xlabel("t [s]")
    ax.set_ylabel(r"$\Delta d$ [cm]")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(str(out), dpi=130)
    plt.close(fig)


def make_figures(run_dirs: Sequence[str], outdir: str, n_lowest: int = 8000, pairs_m: int = 600,
                 fit_tmin: Optional[float] = None, fit_tmax: Optional[float] = None,
                 n_times: int = 5, bin_diameters: float = 2.5, every: int = 1,
                 labels: Optional[Sequence[str]] = None, kind: str = "vector") -> dict:
    """All three figures for the given runs; returns the summary dict (also
    written to ``outdir/figures.json``)."""
    os.makedirs(outdir, exist_ok=True)
    labels = list(labels) if labels else [os.path.basename(os.path.normpath(d)) or d for d in run_dirs]
    if len(labels) != len(run_dirs):
        raise ValueError(f"{len(labels)} labels for {len(run_dirs)} runs")
    summary = dict(runs=[])
    excess, pairs, fits = [], [], []
    for d, lab in zip(run_dirs, labels):
        safe = "".join(ch if ch.isalnum() or ch in "-_." else "_" for ch in lab)
        info = dict(run=d, label=lab)
        info["autocorrelation"] = fig_autocorrelation(d, os.path.join(outdir, f"autocorr_{safe}.png"),
                                                      n_times, bin_diameters, label=lab)
        ser = _mixing_series(d, max(n_lowest, pairs_m), every)
        # the series holds the max(N, M) lowest grains sorted by height
        ex = excess_path_length(ser.times, ser.position[:, :n_lowest], n=n_lowest,
                                radius=ser.radius[:n_lowest])
        ps = pair_separation(ser.times, ser.position, m=pairs_m, diameter=ser.grain_diameter, kind=kind)
        try:
            fit = fit_power_law(ps["t"] - ser.times[0], ps["dd"], fit_tmin, fit_tmax)
        except ValueError as exc:
            fit = None
            info["fit_error"] = str(exc)
        ps["t"] = ps["t"] - ser.times[0]
        excess.append(ex)
        pairs.append(ps)
        fits.append(fit)
        info.update(n_lowest=int(ex["grains"].size), final_drop=float(ex["drop"][-1]),
                    final_excess=float(ex["excess"][-1]), n_pairs=ps["n_pairs"],
                    pair_frames=ps["n_frames_used"], pair_stop_time=ps["stop_time"],
                    fit=None if fit is None else fit.as_dict())
        summary["runs"].append(info)
    fig_excess_path(excess, labels, os.path.join(outdir, "excess_path.png"))
    fig_pair_separation(pairs, fits, labels, os.path.join(outdir, "pair_separation.png"))
    with open(os.path.join(outdir, "figures.json"), "w") as fh:
        json.dump(summary, fh, indent=2)
    return summary
