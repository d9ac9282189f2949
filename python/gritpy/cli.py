"""Command line of gritpy: ``python3 -m gritpy SUBCOMMAND ...``."""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np

from . import __version__
from .io import GritFormatError

DESCRIPTION = """\
Analysis of grit output (grain snapshots snap_NNNNN.h5, camera-like pictures).

subcommands:
  info       summary of a snapshot file or run directory
  render     camera-like picture of one snapshot (grey, tracers or layer colours)
  panel      time sequence of snapshots side by side (cf. thesis figs 5.1/5.2)
  animate    GIF animation of a run
  civ        correlation image velocimetry between two pictures or snapshots (eqs 3.1-3.7)
  civ-check  CIV on pictures rendered from two snapshots vs the simulated motion (angle alpha)
  stats      velocity histograms and dominant wave numbers of one snapshot
  mixing     excess path length (eq 6.2) and pair separation with power-law fit of a run
  figures    figures like thesis figs 6.1, 6.4, 6.5 for one or more runs
  synth      write synthetic grit-format data (for trying the tools)

Run 'python3 -m gritpy SUBCOMMAND --help' for the options of each.
Malformed input gives 'gritpy: error: ...' and exit status 2.
"""


def _add_render_opts(p, width=512, height=1024, mode="grey", supersample=1):
    p.add_argument("--width", type=int, default=width, help=f"picture width in pixels (default {width})")
    p.add_argument("--height", type=int, default=height, help=f"picture height in pixels (default {height})")
    p.add_argument("--mode", choices=("grey", "layers", "tracers"), default=mode,
                   help=f"grey: dark grains on bright background; tracers: tracer grains lighter grey; "
                        f"layers: RGB colour by layer tag (default {mode})")
    p.add_argument("--supersample", type=int, default=supersample,
                   help=f"anti-aliasing: draw s x s finer and average (default {supersample})")


def _add_civ_opts(p, both=False):
    """Options of 'civ' and 'civ-check'."""
    methods = ("multipass", "thesis", "both") if both else ("multipass", "thesis")
    p.add_argument("--method", choices=methods, default="multipass",
                   help="multipass: FFT first pass, window deformation, sub-pixel peaks, median-test validation "
                        "(default); thesis: the single integer pass of eqs 3.1-3.7"
                        + ("; both: run and report both" if both else ""))
    p.add_argument("--search", type=int, default=None,
                   help="largest displacement followed per axis, px (multipass: first pass, default 10; "
                        "thesis: l, default 6)")
    p.add_argument("--stride", type=int, default=None, help="pixels between zone centres (default 1)")
    p.add_argument("--subpixel", choices=("none", "parabolic", "gaussian"), default=None,
                   help="3-point sub-pixel peak fit (default gaussian for multipass, none for thesis)")
    g = p.add_argument_group("multipass options")
    g.add_argument("--windows", default=None,
                   help="window sides of the passes, px, odd, comma-separated (default 33,17,17,17)")
    g.add_argument("--refine-search", default=None,
                   help="search of the passes after the first, px, comma-separated (default 3,2,2)")
    g.add_argument("--median-threshold", type=float, default=None,
                   help="normalised median test threshold (default 2)")
    g.add_argument("--median-eps", type=float, default=None,
                   help="normalised median test: acceptable fluctuation, px (default 0.1)")
    g.add_argument("--no-smooth", action="store_true", help="do not smooth the predictor between passes")
    g = p.add_argument_group("thesis options (with --method thesis)")
    g.add_argument("--zone-half", type=int, default=None, help="i: zones of (2i+1)^2 pixels (default 3)")
    g.add_argument("--window", type=int, default=None,
                   help="side in px of the weighted running average, odd (default 2i+1 = 7)")
    g.add_argument("--norm", choices=("zone", "pixel"), default=None,
                   help="reading of eq. 3.3: zone normalisation (default) or literal per-pixel")
    g.add_argument("--subtract-mean", action="store_true", help="zero-mean correlation (not in the thesis)")


def _int_list(text, name):
    try:
        return tuple(int(v) for v in text.split(","))
    except ValueError:
        raise ValueError(f"{name} must be comma-separated integers, got {text!r}") from None


def _civ_kwargs(a, method):
    """Keyword arguments of gritpy.civ.civ for ``method`` from the options;
    options of the other method are an error."""
    kw = {}
    if a.search is not None:
        kw["search"] = a.search
    if a.stride is not None:
        kw["stride"] = a.stride
    if a.subpixel is not None:
        kw["subpixel"] = None if a.subpixel == "none" else a.subpixel
    mp = dict(windows=a.windows, refine_search=a.refine_search, median_threshold=a.median_threshold,
              median_eps=a.median_eps, smooth_predictor=False if a.no_smooth else None)
    th = dict(zone_half=a.zone_half, window=a.window, norm=a.norm, subtract_mean=a.subtract_mean or None)
    mine, other = (mp, th) if method == "multipass" else (th, mp)
    given = [k for k, v in other.items() if v is not None]
    if given and a.method != "both":
        raise ValueError(f"option(s) {', '.join('--' + k.replace('_', '-') for k in given)} do not apply to "
                         f"--method {method}")
    for k, v in mine.items():
        if v is None:
            continue
        if k in ("windows", "refine_search"):
            v = _int_list(v, "--" + k.replace("_", "-"))
        kw[k] = v
    return kw


def _add_civ_picture_opts(p):
    """Rendering options of 'civ' and 'civ-check' (snapshots as input): by
    default the picture has the thesis' pixel size (512 x 1024 for the
    5 x 8 cm cell), so grains and displacements span as many pixels as in
    the thesis."""
    p.add_argument("--width", type=int, default=None,
                   help="picture width in pixels (default: the thesis' pixel size, 512 px for a 5 cm cell)")
    p.add_argument("--height", type=int, default=None,
                   help="picture height in pixels (default: the thesis' pixel size, 1024 px for an 8 cm cell)")
    p.add_argument("--mode", choices=("grey", "layers", "tracers"), default="tracers",
                   help="grey: dark grains on bright background; tracers: tracer grains lighter grey "
                        "(default); layers is drawn as tracers")
    p.add_argument("--supersample", type=int, default=4,
                   help="anti-aliasing: draw s x s finer and average (default 4)")


def _warn(messages, prefix="warning"):
    for m in messages:
        print(f"gritpy: {prefix}: {m}", file=sys.stderr)


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="gritpy", description=DESCRIPTION,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--version", action="version", version=f"gritpy {__version__}")
    ap.add_argument("--traceback", action="store_true", help="show Python tracebacks on errors (debugging)")
    sub = ap.add_subparsers(dest="command", metavar="SUBCOMMAND")
    sub.required = True

    p = sub.add_parser("info", help="summary of a snapshot file or run directory")
    p.add_argument("path", help="snap_NNNNN.h5 file or output directory")

    p = sub.add_parser("render", help="camera-like picture of one snapshot",
                       description="Render SNAP.h5 to an 8-bit picture; row 0 is the top of the cell.")
    p.add_argument("snapshot")
    p.add_argument("-o", "--output", required=True, help="output picture (.png or .tif)")
    _add_render_opts(p)
    p.add_argument("--invert", action="store_true", help="bright grains on dark background")
    p.add_argument("--aspect", choices=("stretch", "square"), default="stretch",
                   help="stretch: the cell fills the picture (default); square: square pixels, cell centred")

    p = sub.add_parser("panel", help="time sequence of snapshots side by side",
                       description="N snapshots evenly spaced over the run, axes in cm.")
    p.add_argument("directory")
    p.add_argument("-o", "--output", required=True)
    p.add_argument("--n", type=int, default=6, help="number of snapshots (default 6)")
    p.add_argument("--times", type=float, nargs="+", help="use the snapshots nearest these times [s] instead")
    _add_render_opts(p, 256, 512, "layers", 2)

    p = sub.add_parser("animate", help="GIF animation of a run")
    p.add_argument("directory")
    p.add_argument("-o", "--output", required=True, help="output .gif")
    p.add_argument("--fps", type=int, default=10, help="frames per second (default 10)")
    p.add_argument("--every", type=int, default=1, help="use every k-th snapshot (default 1)")
    _add_render_opts(p, 128, 256, "layers", 2)

    p = sub.add_parser("civ", help="correlation image velocimetry between two pictures",
                       description="CIV between A and B: 8-bit pictures, or two grit snapshots which are "
                                   "rendered first (tracers mode, supersample 4, the thesis' pixel size by "
                                   "default). Writes an .npz with rows, cols (zone centres), dx, dy (raw, px, "
                                   "right/up), cmax, weight, dx_fa, dy_fa (final field: validated for multipass, "
                                   "averaged by eqs 3.6-3.7 for thesis) and status (multipass: 0 measured, "
                                   "1 replaced, 2 masked). Warns when the displacement approaches the search "
                                   "range and says which frame spacing to use.")
    p.add_argument("a", help="first picture (.png/.tif) or snapshot (.h5)")
    p.add_argument("b", help="second picture or snapshot")
    p.add_argument("-o", "--output", required=True, help="output .npz")
    p.add_argument("--plot", help="also draw white arrows of the final field over picture A (.png)")
    p.add_argument("--arrow-step", type=int, default=16, help="pixels between arrows in --plot (default 16)")
    p.add_argument("--dt", type=float, default=None,
                   help="time between the pictures [s], for the frame-spacing advice (snapshots: their times)")
    _add_civ_opts(p)
    _add_civ_picture_opts(p)

    p = sub.add_parser("civ-check", help="CIV of rendered snapshots vs simulated grain motion",
                       description="Render two snapshots, run CIV and report alpha = <|angle(u_civ, u_sim)|> "
                                   "where grains move DMIN-DMAX diameters between the frames, over all CIV "
                                   "vectors and over the interior (away from the cell walls). Warns when the "
                                   "displacement approaches the search range and says which frame spacing "
                                   "to use.")
    p.add_argument("a")
    p.add_argument("b")
    p.add_argument("--dmin", type=float, default=0.9, help="min displacement in diameters (default 0.9)")
    p.add_argument("--dmax", type=float, default=3.2, help="max displacement in diameters (default 3.2)")
    p.add_argument("--compare", choices=("final", "raw"), default="final",
                   help="compare the final (default) or the raw CIV field")
    p.add_argument("--sim-window", type=int, default=None,
                   help="box over which the grains' displacement is averaged, px (default: the last zone)")
    p.add_argument("--interior-margin", type=int, default=None,
                   help="interior = centres at least this far from the picture edges, px (default: half the "
                        "last zone plus its search)")
    p.add_argument("--json", help="write the results to this file")
    _add_civ_opts(p, both=True)
    _add_civ_picture_opts(p)

    p = sub.add_parser("stats", help="velocity histograms and wave numbers of one snapshot")
    p.add_argument("snapshot")
    p.add_argument("--bins", type=int, default=60, help="histogram bins (default 60)")
    p.add_argument("--bin-diameters", type=float, default=2.5,
                   help="grid bin size for the fields, in mean diameters (default 2.5)")
    p.add_argument("--ymin", type=float, default=None, help="only rows above this height [m] for spectra")
    p.add_argument("--ymax", type=float, default=None, help="only rows below this height [m] for spectra")
    p.add_argument("--plot", help="write a PNG with the histograms and spectra")
    p.add_argument("--json", help="write the numbers to this file")

    p = sub.add_parser("mixing", help="excess path length and pair separation of a run")
    p.add_argument("directory")
    _add_mixing_args(p)
    p.add_argument("--every", type=int, default=1, help="use every k-th snapshot (default 1)")
    p.add_argument("--json", help="write the results to this file")

    p = sub.add_parser("figures", help="figures like thesis figs 6.1, 6.4, 6.5",
                       description="Writes autocorr_<run>.png, excess_path.png, pair_separation.png and "
                                   "figures.json into the output directory.")
    p.add_argument("runs", nargs="+", metavar="RUN_DIR", help="grit output directories (snap_*.h5)")
    p.add_argument("-o", "--output", required=True, help="output directory")
    p.add_argument("--labels", nargs="+", help="curve labels (default: directory names)")
    _add_mixing_args(p)
    p.add_argument("--times", type=int, default=5, help="instants in the autocorrelation figure (default 5)")
    p.add_argument("--bin-diameters", type=float, default=2.5,
                   help="velocity bin size in mean diameters (default 2.5)")
    p.add_argument("--every", type=int, default=1, help="use every k-th snapshot for the mixing measures")

    p = sub.add_parser("synth", help="write synthetic grit-format data",
                       description="pair: two frames of a packing moved by a cellular displacement field "
                                   "(CIV validation); run: a short run with grains falling ballistically.")
    p.add_argument("directory")
    p.add_argument("--kind", choices=("pair", "run"), default="pair")
    p.add_argument("--width-cm", type=float, default=5.0, help="cell width [cm] (default 5)")
    p.add_argument("--height-cm", type=float, default=8.0, help="cell height [cm] (default 8)")
    p.add_argument("--amplitude", type=float, default=1.0, help="pair: cell amplitude in diameters (default 1)")
    p.add_argument("--drift", type=float, default=2.0, help="pair: downward drift in diameters (default 2)")
    p.add_argument("--wavelength-cm", type=float, default=1.0, help="pair: cell wavelength [cm] (default 1)")
    p.add_argument("--bottom-cm", type=float, default=1.5,
                   help="pair: the packing fills the cell above this height [cm] (default 1.5)")
    p.add_argument("--seed", type=int, default=0)
    return ap


# --------------------------------------------------------------------------


def _add_mixing_args(p):
    """Options shared by 'mixing' and 'figures' (thesis section 6.2 measures)."""
    p.add_argument("--n", type=int, default=8000, help="grains for the excess path length (default 8000)")
    p.add_argument("--m", type=int, default=600, help="lowest grains for pair separation (default 600)")
    p.add_argument("--kind", choices=("vector", "distance", "absolute"), default="vector",
                   help="definition of Delta d (default vector: <|r_ij(t) - r_ij(0)|>)")
    p.add_argument("--fit-tmin", type=float, help="fit window start [s after the first frame]")
    p.add_argument("--fit-tmax", type=float, help="fit window end [s after the first frame]")

def _emit_json(out, path):
    """Print a result as JSON and, with --json PATH, also write it there."""
    print(json.dumps(out, indent=2))
    if path:
        with open(path, "w") as fh:
            json.dump(out, fh, indent=2)
    return 0

def _cmd_info(a):
    from .io import read_snapshot, scan_snapshots

    if os.path.isdir(a.path):
        entries = scan_snapshots(a.path)
        s = read_snapshot(entries[0][2], velocity=False)
        print(f"{a.path}: {len(entries)} snapshots, steps {entries[0][0]}..{entries[-1][0]}, "
              f"t = {entries[0][1]:.6g}..{entries[-1][1]:.6g} s")
        path = entries[0][2]
    else:
        path = a.path
    s = read_snapshot(path, fields=True)
    print(f"{path}: grit_version {s.grit_version}, step {s.step}, t = {s.time:.6g} s, "
          f"{s.n} grains, nranks {s.nranks}")
    print(f"  cell {s.cell_width * 100:.4g} x {s.cell_height * 100:.4g} cm, gap {s.plate_gap}, "
          f"mean diameter {s.grain_diameter * 1e6:.4g} um; tracers {int(s.tracer.sum())}, "
          f"layers {int(s.layer.min()) if s.n else 0}..{int(s.layer.max()) if s.n else 0}")
    if s.fields is not None:
        print(f"  fields {sorted(s.fields.data)} on {s.fields.shape[1]} x {s.fields.shape[0]} nodes, "
              f"spacing {s.fields.spacing}")
    if s.options:
        print(f"  options: {s.options}")
    return 0


def _cmd_render(a):
    from .io import read_snapshot, write_image
    from .render import render_snapshot

    t0 = time.perf_counter()
    snap = read_snapshot(a.snapshot, velocity=False)
    img = render_snapshot(snap, a.width, a.height, a.mode, a.supersample, a.invert, a.aspect)
    write_image(a.output, img)
    print(f"{a.output}: {img.shape[1]} x {img.shape[0]} px, {snap.n} grains, "
          f"{time.perf_counter() - t0:.2f} s")
    return 0


def _cmd_panel(a):
    from .render import panel

    used = panel(a.directory, a.output, a.n, a.mode, a.width, a.height, a.supersample, a.times)
    print(f"{a.output}: {len(used)} snapshots")
    return 0


def _cmd_animate(a):
    from .render import animate

    n = animate(a.directory, a.output, a.mode, a.width, a.height, a.supersample, a.fps, a.every)
    print(f"{a.output}: {n} frames")
    return 0


def _civ_inputs(a):
    """Pictures A and B and what the frame-spacing advice needs: the time
    between them, the pixel size [m] and the grain diameter [m] (None for
    pictures, except --dt)."""
    from .civ import thesis_picture_size
    from .io import read_image, read_snapshot
    from .render import Camera, render_snapshot

    snaps = [p.lower().endswith((".h5", ".hdf5")) for p in (a.a, a.b)]
    if any(snaps) and not all(snaps):
        raise GritFormatError("give two pictures or two snapshots, not one of each")
    if not all(snaps):
        return read_image(a.a), read_image(a.b), a.dt, None, None
    sa, sb = read_snapshot(a.a, velocity=False), read_snapshot(a.b, velocity=False)
    tw, th = thesis_picture_size(sa.cell_width, sa.cell_height)
    w = tw if a.width is None else a.width
    h = th if a.height is None else a.height
    mode = a.mode if a.mode != "layers" else "tracers"
    cam = Camera.for_snapshot(sa, w, h)
    dt = a.dt if a.dt is not None else sb.time - sa.time
    return (render_snapshot(sa, w, h, mode, a.supersample), render_snapshot(sb, w, h, mode, a.supersample),
            dt, (cam.sx, cam.sy), sa.grain_diameter)


def _cmd_civ(a):
    from .civ import civ, displacement_check

    img_a, img_b, dt, pixel, diameter = _civ_inputs(a)
    if img_a.ndim != 2 or img_a.shape != img_b.shape:
        raise GritFormatError(f"pictures differ in shape: {img_a.shape} and {img_b.shape}")
    res = civ(img_a, img_b, method=a.method, **_civ_kwargs(a, a.method))
    res.save(a.output)
    ok = np.isfinite(res.dx_fa)
    print(f"{a.output}: {a.method}, {img_a.shape[1]} x {img_a.shape[0]} px picture, {res.dx.shape[1]} x "
          f"{res.dx.shape[0]} zone centres, {int(ok.sum())} valid, CIV {res.seconds:.2f} s; median (dx, dy) = "
          f"({np.nanmedian(res.dx_fa):.3g}, {np.nanmedian(res.dy_fa):.3g}) px (right, up)")
    _warn(displacement_check(res, dt, pixel, diameter)["warnings"])
    if a.plot:
        _plot_arrows(img_a, res, a.plot, a.arrow_step)
    return 0


def _plot_arrows(img, res, out, step):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    k = max(1, step // res.params["stride"])
    rr, cc = np.meshgrid(res.rows[::k], res.cols[::k], indexing="ij")
    u = res.dx_fa[::k, ::k]
    v = res.dy_fa[::k, ::k]
    h, w = img.shape
    fig, ax = plt.subplots(figsize=(4, 4 * h / w))
    ax.imshow(img, cmap="gray", vmin=0, vmax=255, interpolation="nearest")
    # image axes have rows growing downwards; v is "up": draw -v in data coordinates
    # arrows scaled so that the 95th percentile length is 0.9 arrow spacings
    mag = np.nanpercentile(np.hypot(u, v), 95) if np.isfinite(u).any() else 0.0
    scale = mag / (0.9 * k * res.params["stride"]) if mag > 0 else 1.0
    ax.quiver(cc + 0.5, rr + 0.5, u, -v, color="white", angles="xy", scale_units="xy", scale=scale,
              width=0.003)
    ax.set_axis_off()
    fig.tight_layout()
    fig.savefig(str(out), dpi=150)
    plt.close(fig)


def _cmd_civ_check(a):
    from .civ import civ_vs_simulation
    from .io import read_snapshot

    sa, sb = read_snapshot(a.a, velocity=False), read_snapshot(a.b, velocity=False)
    methods = ("multipass", "thesis") if a.method == "both" else (a.method,)
    results = {}
    for method in methods:
        r = civ_vs_simulation(sa, sb, width=a.width, height=a.height,
                              mode=a.mode if a.mode != "layers" else "tracers", supersample=a.supersample,
                              dmin=a.dmin, dmax=a.dmax, compare=a.compare, method=method,
                              sim_window=a.sim_window, interior_margin=a.interior_margin,
                              **_civ_kwargs(a, method))
        out = {k: r[k] for k in ("method", "alpha_deg", "median_deg", "n_points", "alpha_interior_deg",
                                 "median_interior_deg", "n_points_interior", "interior_margin_px", "n_centres",
                                 "magnitude_ratio_median", "civ_seconds", "sim_window", "location")}
        out["picture_size"] = list(r["picture_size"])
        out["pixel_size_m"] = list(r["pixel_size"])
        out["civ_params"] = r["civ"].params
        out["spacing"] = r["spacing"]
        out["sim_spacing"] = r["sim_spacing"]
        out["warnings"] = r["spacing"]["warnings"] + [f"from the grains' own displacement: {m}"
                                                      for m in r["sim_spacing"]["warnings"]]
        _warn([f"{method}: {m}" for m in out["warnings"]])
        results[method] = out
    _note_pixel_size(r["pixel_size"], r["picture_size"], sa)
    return _emit_json(results if a.method == "both" else results[a.method], a.json)


def _note_pixel_size(pixel, size, snap):
    """Note when the pictures' pixels differ from the thesis' camera by more than 20 %."""
    from .civ import THESIS_PIXEL, thesis_picture_size

    ratio = max(pixel[0] / THESIS_PIXEL[0], pixel[1] / THESIS_PIXEL[1])
    ratio_min = min(pixel[0] / THESIS_PIXEL[0], pixel[1] / THESIS_PIXEL[1])
    if ratio > 1.2 or ratio_min < 1 / 1.2:
        tw, th = thesis_picture_size(snap.cell_width, snap.cell_height)
        _warn([f"the {size[0]} x {size[1]} px pictures have {pixel[0] * 1e6:.3g} x {pixel[1] * 1e6:.3g} um pixels, "
               f"the thesis' camera {THESIS_PIXEL[0] * 1e6:.3g} x {THESIS_PIXEL[1] * 1e6:.3g} um: displacements in px "
               f"scale with the inverse pixel size (the default, {tw} x {th} px for this cell, has the thesis' "
               f"pixel size)"], "note")


def _cmd_stats(a):
    from .figures import velocity_grid
    from .io import read_snapshot
    from .stats import (area_fraction, dominant_wavenumber, power_spectrum_radial, power_spectrum_x,
                        velocity_histogram)

    s = read_snapshot(a.snapshot, fields=True)
    hist = velocity_histogram(s.velocity, bins=a.bins)
    ux, uy, (hx, hy) = velocity_grid(s, a.bin_diameters)
    ny, nx = ux.shape
    phi = area_fraction(s.position, s.radius, s.cell_width, s.cell_height, nx, ny)
    yc = (np.arange(ny) + 0.5) * hy
    rows = np.ones(ny, dtype=bool)
    if a.ymin is not None:
        rows &= yc >= a.ymin
    if a.ymax is not None:
        rows &= yc <= a.ymax
    out = dict(snapshot=a.snapshot, time=s.time, n_grains=s.n,
               velocity_mean=hist["mean"].tolist(), velocity_std=hist["std"].tolist(),
               bin_size_m=[hx, hy])
    spectra = {}
    for name, f in (("solid_fraction", phi), ("vx", ux), ("vy", uy)):
        k, P = power_spectrum_x(f[rows], hx)
        kr, Pr = power_spectrum_radial(f[rows], hx, hy)
        kx_dom, lam_x = dominant_wavenumber(k, P)
        kr_dom, lam_r = dominant_wavenumber(kr, Pr)
        out[name] = dict(k_dominant_x=kx_dom, wavelength_x=lam_x, k_dominant_radial=kr_dom,
                         wavelength_radial=lam_r)
        spectra[name] = (k, P, kr, Pr)
    if s.fields is not None and "solid_fraction" in s.fields.data and np.all(np.isfinite(s.fields.spacing)):
        # the simulation's own node field, when the snapshot carries /fields
        hfx, hfy = s.fields.spacing
        f = s.fields.data["solid_fraction"]
        k, P = power_spectrum_x(f, hfx)
        kx_dom, lam_x = dominant_wavenumber(k, P)
        out["fields_solid_fraction"] = dict(k_dominant_x=kx_dom, wavelength_x=lam_x)
    print(json.dumps(out, indent=2))
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(out, fh, indent=2)
    if a.plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, axes = plt.subplots(1, 2, figsize=(8, 3.2))
        e = hist["edges"]
        c = 0.5 * (e[1:] + e[:-1])
        axes[0].semilogy(c, hist["vx"], label="v_x")
        axes[0].semilogy(c, hist["vy"], label="v_y")
        axes[0].set_xlabel("velocity [m/s]")
        axes[0].set_ylabel("probability density")
        axes[0].legend(fontsize=7)
        for name, (k, P, _, _) in spectra.items():
            axes[1].loglog(k[1:], P[1:], label=name)
        axes[1].set_xlabel("k_x [rad/m]")
        axes[1].set_ylabel("power (row average)")
        axes[1].legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(a.plot, dpi=130)
        plt.close(fig)
    return 0


def _cmd_mixing(a):
    from .figures import _mixing_series
    from .mixing import excess_path_length, fit_power_law, pair_separation

    ser = _mixing_series(a.directory, max(a.n, a.m), a.every)
    ex = excess_path_length(ser.times, ser.position[:, :a.n], n=a.n, radius=ser.radius[:a.n])
    ps = pair_separation(ser.times, ser.position, m=a.m, diameter=ser.grain_diameter, kind=a.kind)
    t = ps["t"] - ser.times[0]
    out = dict(directory=a.directory, frames=int(ser.n_frames), n_lowest=int(ex["grains"].size),
               final_time=float(ser.times[-1]), final_drop_m=float(ex["drop"][-1]),
               final_excess_m=float(ex["excess"][-1]), n_pairs=ps["n_pairs"],
               pair_frames=ps["n_frames_used"], pair_stop_time=ps["stop_time"], kind=a.kind)
    try:
        out["fit"] = fit_power_law(t, ps["dd"], a.fit_tmin, a.fit_tmax).as_dict()
    except ValueError as exc:
        out["fit"] = None
        out["fit_error"] = str(exc)
    return _emit_json(out, a.json)


def _cmd_figures(a):
    from .figures import make_figures

    s = make_figures(a.runs, a.output, n_lowest=a.n, pairs_m=a.m, fit_tmin=a.fit_tmin, fit_tmax=a.fit_tmax,
                     n_times=a.times, bin_diameters=a.bin_diameters, every=a.every, labels=a.labels,
                     kind=a.kind)
    for r in s["runs"]:
        f = r["fit"]
        fit = f"b = {f['b']:.3f} +- {f['se_b']:.3f}" if f else r.get("fit_error", "no fit")
        print(f"{r['label']}: {r['n_pairs']} pairs, {r['pair_frames']} frames, {fit}")
    print(f"figures in {a.output}")
    return 0


def _cmd_synth(a):
    from .synthetic import cellular_displacement, write_pair, write_run

    d = 140e-6
    W, H = a.width_cm / 100, a.height_cm / 100
    if a.kind == "pair":
        paths = write_pair(a.directory, cellular_displacement(a.amplitude * d, a.drift * d, a.wavelength_cm / 100),
                           cell_width=W, cell_height=H, diameter=d, seed=a.seed, bottom=a.bottom_cm / 100)
    else:
        rng = np.random.default_rng(a.seed)
        times = np.linspace(0.0, 0.05, 11)

        def traj(p0, tt):
            # each grain falls at its own constant speed with a small random
            # horizontal drift: ballistic spreading (Delta d ~ t)
            v = np.column_stack([rng.normal(0.0, 0.01, p0.shape[0]), -0.1 - 0.02 * rng.random(p0.shape[0])])
            p = p0[None, :, :] + tt[:, None, None] * v[None, :, :]
            p[..., 0] = np.clip(p[..., 0], 0.0, W)
            return p

        paths = write_run(a.directory, traj, times, cell_width=W, cell_height=H, diameter=d, seed=a.seed,
                          bottom=0.5 * H)
    print(f"{a.directory}: {len(paths)} snapshots")
    return 0


COMMANDS = {
    "info": _cmd_info, "render": _cmd_render, "panel": _cmd_panel, "animate": _cmd_animate,
    "civ": _cmd_civ, "civ-check": _cmd_civ_check, "stats": _cmd_stats, "mixing": _cmd_mixing,
    "figures": _cmd_figures, "synth": _cmd_synth,
}


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return COMMANDS[args.command](args)
    except (GritFormatError, ValueError, OSError) as exc:
        if args.traceback:
            raise
        print(f"gritpy: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
