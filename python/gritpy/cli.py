"""Command line of gritpy: ``python3 -m gritpy SUBCOMMAND ...``."""

from __future__ import annotations

import argparse
import json
import os
import signal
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
  sequence   thesis figs 5.1/6.2/6.3: density pictures (grey/black layer stripes) at equal time steps
  settled    thesis fig 5.2: settled pattern with mixing index, sorting index, boundary roughness
  autocorr   thesis fig 6.1: C_x, C_y maps (eq 6.1) at equal steps, wave number of the C_y lines
  spectra    thesis ch. 6: velocity histograms, wave numbers of density and velocity fields in time
  compaction thesis fig 6.2: the packing's drop and the dilation of its upper zone (bulk modulus)
  contrast   thesis fig 5.1: density of the fingers and empty share of the gap below the packing
  excess     thesis fig 6.4: excess path length vs centre-of-mass drop, frame-interval dependence
  pairs      thesis fig 6.5: pair separation in three readings, power-law fits, local slopes
  exponent   pair-separation exponent of several runs (seeds), mean and spread per viscosity
  figures    all the thesis figures above for one or more runs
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


def _frame_spacing(text):
    """--frame-spacing: 'auto' or a positive time [s]."""
    if text == "auto":
        return text
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be auto or a time in seconds, got {text!r}") from None
    if not v > 0:
        raise argparse.ArgumentTypeError(f"must be positive, got {text!r}")
    return v


FRAME_SPACING_HELP = ("time between the two snapshots of each CIV picture pair (--source civ): auto (default) picks "
                      "per analysed time the later snapshot for which the fastest 10 %% of the grains (p90 of "
                      "|v| dt) move 0.9-3.2 d, about 2 d, within the CIV search, and warns which -out_interval "
                      "to use when no snapshot does; or a time in seconds (the nearest available spacing)")


def _print_frame_pairs(pairs, prefix=""):
    for fp in pairs or []:
        print(f"{prefix}t = {fp['time']:.4g} s: CIV frames {fp['frame_times'][0]:.4g}-{fp['frame_times'][1]:.4g} s, "
              f"{fp['dt'] * 1e3:.3g} ms apart, fastest 10 % move {fp['p90_diameters']:.2g} d "
              f"({fp['p90_px']:.2g} px)" + ("" if fp["in_window"] else " (outside 0.9-3.2 d)"))
    _warn([m for fp in pairs or [] for m in fp["warnings"]])


def _warn(messages, prefix="warning"):
    for m in messages:
        print(f"gritpy: {prefix}: {m}", file=sys.stderr)


def _add_runs_args(p, labels_help=None):
    """the run directories, the output picture and the curve (row) labels of a figure subcommand"""
    p.add_argument("runs", nargs="+", metavar="RUN_DIR")
    p.add_argument("-o", "--output", required=True, help="output picture (.png)")
    p.add_argument("--labels", nargs="+", help=labels_help)


def _add_packing_args(p):
    """the runs, the last time and the bin size of the packing measures (compaction, contrast)"""
    _add_runs_args(p)
    p.add_argument("--t-end", type=float, help="last time [s] (default the last snapshot)")
    p.add_argument("--bin-diameters", type=float, default=2.5, help="bin size (default 2.5 d)")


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

    _add_thesis_parsers(sub)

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


# ---- thesis analyses (figures / mixing / stats; docs/thesis.md) ----------
COUNT_HELP = ("N (absolute), P%% (of the cell's grains), Llayers (thesis particle layers of 300 grains "
              "per 5 cm of width) or auto (default: the thesis' {} of 180 000 grains, scaled to the cell)")


FRAME_HELP = ("frames of eq. 6.2: camera (default: the thesis' 1 ms, 1000 fps; every frame, with a note, when "
              "the output is coarser), glycerol (20 ms, 50 fps), all (every frame) or an interval [s]")


def _add_count_args(p, n=True, m=True):
    if n:
        p.add_argument("--n", default="auto", help="grains for the excess path length: " + COUNT_HELP.format("8000"))
    if m:
        p.add_argument("--m", default="auto", help="lowest grains for the pair separation: " + COUNT_HELP.format("600"))


def _add_pair_args(p):
    p.add_argument("--kind", choices=("mean", "vector", "mean-change", "absolute", "distance"), default="mean",
                   help="Delta d: mean = <|r_ij(t)|> (default, the thesis'), vector = <|r_ij(t) - r_ij(0)|>, "
                        "mean-change = <|r_ij(t)|> - <|r_ij(0)|> (absolute, distance: old names)")
    p.add_argument("--fit-tmin", type=float, help="fit window start [s from the time origin] (default t_end/10)")
    p.add_argument("--fit-tmax", type=float, help="fit window end [s from the time origin] (default t_end)")
    p.add_argument("--origin", default="release",
                   help="time origin: release (t = 0, default), first-frame, motion (mean displacement "
                        "0.1 d) or a time [s]")


def _add_time_args(p, n=6):
    p.add_argument("--times", type=int, default=n, help=f"number of equal time steps (default {n})")
    p.add_argument("--t-start", type=float, help="first time [s] (default the first snapshot)")
    p.add_argument("--t-end", type=float, help="last time [s] (default the last snapshot)")


def _origin(v):
    try:
        return float(v)
    except ValueError:
        return v


def _add_thesis_parsers(sub):
    p = sub.add_parser("mixing", help="excess path length and pair separation of a run",
                       description="Eq. 6.2 and the pair separation of one run as JSON (all three readings "
                                   "of Delta d; docs/thesis.md). The counts used are printed on stderr.")
    p.add_argument("directory")
    _add_count_args(p)
    _add_pair_args(p)
    p.add_argument("--frame-interval", default="camera", help=FRAME_HELP)
    p.add_argument("--every", type=int, default=1, help="use every k-th snapshot (default 1)")
    p.add_argument("--json", help="write the results to this file")

    p = sub.add_parser("sequence", help="thesis figs 5.1/6.2/6.3: density pictures at equal time steps",
                       description="One row per run, grains grey/black by layer tag on white, at equal time "
                                   "steps (the same times in every row).")
    _add_runs_args(p, "row labels (default: directory names)")
    _add_time_args(p, 6)
    p.add_argument("--no-stripes", action="store_true", help="all grains black")
    p.add_argument("--layers-per-stripe", type=int, default=1, help="consecutive layer tags per stripe (default 1)")

    p = sub.add_parser("settled", help="thesis fig 5.2: settled pattern and mixing measures",
                       description="Last frame of each run with its layers; mixing index M (layer entropy on "
                                   "boxes of a quarter layer thickness over its value for shuffled tags: 0 "
                                   "layered, 1 random), sorting index S (0 sorted columns, 1 random) and "
                                   "boundary roughness R [d] (cusp amplitude).")
    _add_runs_args(p)
    p.add_argument("--colours", action="store_true", help="RGB layer colours instead of grey/black stripes")
    p.add_argument("--box-fraction", type=float, default=0.25,
                   help="entropy box side over the initial layer thickness (default 0.25)")
    p.add_argument("--column-diameters", type=float, default=4.0,
                   help="column width for the boundary heights, in diameters (default 4)")
    p.add_argument("--history", type=int, default=0,
                   help="also print M, S, R at this many equal time steps of each run (default 0: none)")
    p.add_argument("--json", help="write the numbers to this file")

    p = sub.add_parser("autocorr", help="thesis fig 6.1: velocity autocorrelation maps and C_y line wave number",
                       description="C_x (top) and C_y (bottom) of eq. 6.1 at equal time steps; the wave number "
                                   "of the vertical lines of C_y at each time is printed.")
    p.add_argument("directory")
    p.add_argument("-o", "--output", required=True, help="output picture (.png)")
    _add_time_args(p, 5)
    p.add_argument("--source", choices=("grains", "grid", "civ"), default="grains",
                   help="velocity: grains binned (default), grid = /fields/grain_velocity, civ = CIV between "
                        "camera-like pictures of two snapshots (see --frame-spacing)")
    p.add_argument("--frame-spacing", type=_frame_spacing, default="auto", help=FRAME_SPACING_HELP)
    p.add_argument("--bin-diameters", type=float, default=2.5, help="bin size for --source grains (default 2.5 d)")
    p.add_argument("--zone", choices=("all", "moving"), default="all",
                   help="all: the whole field (eq. 6.1, default); moving: only the rows of moving grains")
    p.add_argument("--json", help="write the numbers to this file")

    p = sub.add_parser("spectra", help="velocity histograms and wave numbers of density and velocity in time")
    _add_runs_args(p)
    _add_time_args(p, 5)
    p.add_argument("--bin-diameters", type=float, default=2.5, help="field bin size (default 2.5 d)")
    p.add_argument("--ymin", type=float, help="only rows above this height [m] for the spectra")
    p.add_argument("--ymax", type=float, help="only rows below this height [m] for the spectra")
    p.add_argument("--json", help="write the numbers to this file")

    p = sub.add_parser("contrast", help="thesis fig 5.1: the density contrast of fingers and bubbles below the packing",
                       description="Per run: the density at which the grains that have left the packing sit (binned area "
                                   "fraction over the packing's; 1 = fingers as dense as the packing, ~0 = single grains "
                                   "raining), and the empty share of the gap below the packing, against the fraction of grains "
                                   "fallen, so that air and water/glycerol are compared at the same stage of their fall.")
    _add_packing_args(p)
    p.add_argument("--every", type=int, default=1, help="use every k-th snapshot (default 1)")
    p.add_argument("--margin", type=float, default=2.0,
                   help="the gap zone starts this many d below the packing's bottom at release (default 2)")
    p.add_argument("--empty", type=float, default=0.1, help="empty threshold, fraction of the packing's density (default 0.1)")
    p.add_argument("--above-floor", type=float, default=0.0, metavar="K",
                   help="leave the bin rows within K mean diameters of the floor out of the gap zone: the pile "
                        "of landed grains (default 0: the whole gap)")
    p.add_argument("--at", type=float, nargs="+", default=[0.005, 0.01, 0.025, 0.05],
                   help="fallen fractions of the printed table (default 0.005 0.01 0.025 0.05)")
    p.add_argument("--json", help="write the numbers to this file")

    p = sub.add_parser("compaction", help="thesis fig 6.2: the packing's drop and the dilation of its upper zone",
                       description="Per run against time: the fall of the packing's bottom and top surfaces (the "
                                   "gap's fluid compressed), the area fraction of its upper zone over its value at release, and "
                                   "the fraction of that zone below --low times the packing's density; the thesis' "
                                   "bubbles in the packing's top at 1 kPa for t <= 0.126 s.")
    _add_packing_args(p)
    p.add_argument("--zone", type=float, default=0.25, help="depth of the upper zone, fraction of the initial packing height (default 0.25)")
    p.add_argument("--low", type=float, default=0.8, help="low-density threshold, fraction of the packing's density (default 0.8)")
    p.add_argument("--bubble-time", type=float, default=0.126, help="time marked in the plots [s] (default 0.126, the thesis' end of the bubbles at 1 kPa)")
    p.add_argument("--at", type=float, nargs="+", default=[0.02, 0.04, 0.06, 0.08, 0.1, 0.126],
                   help="times of the printed table [s] (the nearest snapshots)")
    p.add_argument("--json", help="write the numbers to this file")

    p = sub.add_parser("excess", help="thesis fig 6.4: excess path length vs centre-of-mass drop",
                       description="Eq. 6.2 of the N lowest grains for each run; the second panel shows, for "
                                   "the first run, how it depends on the frame interval.")
    _add_runs_args(p)
    _add_count_args(p, m=False)
    p.add_argument("--frame-interval", default="camera", help=FRAME_HELP + " (main panel)")
    p.add_argument("--intervals", type=float, nargs="+",
                   help="intervals [s] of the interval panel (default: every frame, 1 ms, 20 ms, 2/5/10 x output)")
    p.add_argument("--every", type=int, default=1, help="read every k-th snapshot")
    p.add_argument("--at-drop", type=float, nargs="+", metavar="CM",
                   help="also print and store r where the centre-of-mass drop first reaches these values [cm]")
    p.add_argument("--json", help="write the numbers to this file")

    p = sub.add_parser("pairs", help="thesis fig 6.5: pair separation, fits and local slopes",
                       description="Delta d(t) of the pairs closer than 2 d among the M lowest grains, until a "
                                   "grain is 10 d from the floor, in three readings, with a t^b over the fit "
                                   "window, a two-segment fit (early/late exponents) and a block bootstrap.")
    _add_runs_args(p)
    _add_count_args(p, n=False)
    _add_pair_args(p)
    p.add_argument("--frame-interval", type=float, help="use frames this far apart [s]")
    p.add_argument("--every", type=int, default=1, help="read every k-th snapshot")
    p.add_argument("--json", help="write the numbers to this file")

    p = sub.add_parser("exponent", help="pair-separation exponent over seeds, grouped by viscosity",
                       description="b of Delta d = a t^b for each run and, per viscosity (-fluid_viscosity of "
                                   "the run), the mean, standard deviation over seeds and standard error.")
    p.add_argument("runs", nargs="*", metavar="RUN_DIR")
    _add_count_args(p, n=False)
    _add_pair_args(p)
    p.add_argument("--no-group", action="store_true", help="one group for all runs")
    p.add_argument("--merge", nargs="+", default=[], metavar="JSON",
                   help="earlier results (--json of this command, same --kind, --m and fit settings) whose runs "
                        "join the groups without their snapshots; a run given as RUN_DIR replaces one of the same name")
    p.add_argument("--json", help="write the numbers to this file")
    p.add_argument("-o", "--output", help="plot b against the viscosity (with the thesis' values) to this PNG")

    p = sub.add_parser("figures", help="all thesis figures (5.1-6.5) for one or more runs",
                       description="Writes sequence.png, settled.png, autocorr_<run>.png, spectra.png, "
                                   "excess_path.png, pair_separation.png and figures.json.")
    p.add_argument("runs", nargs="+", metavar="RUN_DIR", help="grit output directories (snap_*.h5)")
    p.add_argument("-o", "--output", required=True, help="output directory")
    p.add_argument("--labels", nargs="+", help="curve labels (default: directory names)")
    _add_count_args(p)
    _add_pair_args(p)
    p.add_argument("--times", type=int, default=5, help="equal time steps in the sequences (default 5)")
    p.add_argument("--bin-diameters", type=float, default=2.5,
                   help="velocity bin size in mean diameters (default 2.5)")
    p.add_argument("--source", choices=("grains", "grid", "civ"), default="grains",
                   help="velocity field of the autocorrelation (default grains)")
    p.add_argument("--frame-spacing", type=_frame_spacing, default="auto", help=FRAME_SPACING_HELP)
    p.add_argument("--frame-interval", default="camera", help=FRAME_HELP)
    p.add_argument("--every", type=int, default=1, help="use every k-th snapshot for the mixing measures")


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


def _strip_arrays(d):
    return {k: v for k, v in d.items() if k not in ("t", "dd_mean", "dd_vector", "dd_change", "local_slope")}


def _cmd_mixing(a):
    from .figures import _first_snapshot, _mixing_series, pair_analysis
    from .mixing import THESIS_N_EXCESS, excess_path_length, scaled_count

    first = _first_snapshot(a.directory)
    cn = scaled_count(a.n, first.n, THESIS_N_EXCESS, cell_width=first.cell_width)
    print(cn.describe("excess path"), file=sys.stderr)
    ser = _mixing_series(a.directory, cn.count, a.every)
    ex = excess_path_length(ser.times, ser.position, n=cn.count, radius=ser.radius, frame_interval=a.frame_interval)
    if ex["interval_note"]:
        _warn([ex["interval_note"]], "note")
    pa = pair_analysis(a.directory, m=a.m, kind=a.kind, fit_tmin=a.fit_tmin, fit_tmax=a.fit_tmax,
                       origin=_origin(a.origin), every=a.every, bootstrap=0)
    print(pa["count_text"], file=sys.stderr)
    out = dict(directory=a.directory, frames=int(ser.n_frames), n_total=first.n, n_lowest=int(ex["grains"].size),
               n_count=cn.as_dict(), frame_interval=ex["interval"], frame_interval_note=ex["interval_note"],
               excess_frames=int(ex["frames"].size),
               final_time=float(ex["t"][-1]), final_drop_m=float(ex["drop"][-1]),
               final_excess_m=float(ex["excess"][-1]))
    out.update(pairs=_strip_arrays(pa), kind=pa["kind"], fit=pa["fits"][pa["kind"]])
    return _emit_json(out, a.json)


def _cmd_sequence(a):
    from .figures import fig_sequence

    r = fig_sequence(a.runs, a.output, n=a.times, t_start=a.t_start, t_end=a.t_end, labels=a.labels,
                     stripes=not a.no_stripes, layers_per_stripe=a.layers_per_stripe)
    for run in r["runs"]:
        print(f"{run['label']}: t = {', '.join(f'{t:.4g}' for t in run['times'])} s "
              f"(largest deviation from equal steps {run['max_time_deviation']:.3g} s)")
    print(f"{a.output}")
    return 0


def _cmd_settled(a):
    from .figures import fig_settled

    from .figures import equal_time_entries, settled_measures
    from .io import scan_snapshots

    r = fig_settled(a.runs, a.output, labels=a.labels, colours=a.colours, box_fraction=a.box_fraction,
                    column_diameters=a.column_diameters)
    for run in r["runs"]:
        m0, m1 = run["initial"], run["settled"]
        print(f"{run['label']}: t = {m1['time']:.4g} s: M = {m1['M']:.3f} +- {m1['se_M']:.3f} (t0: {m0['M']:.3f}), "
              f"S = {m1['sorting_index']:.3f} (t0: {m0['sorting_index']:.3f}), R = {m1['roughness_d']:.2f} d "
              f"(t0: {m0['roughness_d']:.2f} d); boxes {m1['box_size_m'] * 1e3:.3g} mm")
        if a.history > 0:
            entries = scan_snapshots(run["run"])
            chosen, _, _ = equal_time_entries(entries, a.history)
            index = {e[2]: i for i, e in enumerate(entries)}
            run["history"] = []
            for _, t, p in chosen:
                m = settled_measures(run["run"], frame=index[p], box_fraction=a.box_fraction,
                                     column_diameters=a.column_diameters)
                run["history"].append(m)
                print(f"  t = {t:.4g} s: M = {m['M']:.3f}, S = {m['sorting_index']:.3f}, R = {m['roughness_d']:.2f} d")
    if a.json:
        from .figures import _dump

        _dump(r, a.json)
    print(a.output)
    return 0


def _cmd_autocorr(a):
    from .figures import _dump, fig_autocorrelation

    r = fig_autocorrelation(a.directory, a.output, a.times, a.bin_diameters, source=a.source, t_start=a.t_start,
                            t_end=a.t_end, zone=a.zone, frame_spacing=a.frame_spacing)
    _print_frame_pairs(r.get("frame_pairs"))
    for t, ln in zip(r["times"], r["lines"]):
        txt = "no lines" if not ln or not np.isfinite(ln["k"]) else \
            f"C_y lines: k = {ln['k']:.4g} rad/m, spacing {ln['wavelength'] * 1e3:.3g} mm"
        if ln and np.isfinite(ln.get("half_width", np.nan)):
            txt += f"; central line half width {ln['half_width'] * 1e3:.3g} mm"
        print(f"t = {t:.4g} s: {txt}")
    if a.json:
        _dump(r, a.json)
    print(a.output)
    return 0


def _cmd_spectra(a):
    from .figures import _dump, fig_spectra

    r = fig_spectra(a.runs, a.output, a.times, a.bin_diameters, labels=a.labels, ymin=a.ymin, ymax=a.ymax,
                    t_start=a.t_start, t_end=a.t_end)
    for run in r["runs"]:
        for i, t in enumerate(run["times"]):
            ks = ", ".join(f"{n} {run['k'][n]['mean'][i]:.4g}" for n in ("density", "ux", "uy"))
            print(f"{run['label']} t = {t:.4g} s: std(v_x, v_y) = ({run['vx_std'][i]:.3g}, {run['vy_std'][i]:.3g}) "
                  f"m/s; mean k [rad/m]: {ks}")
    if a.json:
        _dump(r, a.json)
    print(a.output)
    return 0


def _cmd_compaction(a):
    from .figures import _dump, fig_compaction

    r = fig_compaction(a.runs, a.output, labels=a.labels, t_end=a.t_end, zone=a.zone, bin_diameters=a.bin_diameters,
                       low=a.low, bubble_time=a.bubble_time, at=a.at)
    print(f"upper zone: {r['zone']:g} of the packing's height at release; low density: below {a.low:g} x the packing's")
    print("run | t [s] | bottom drop [mm] | top drop [mm] | centre-of-mass drop [mm] | upper zone / at release | low-density area")
    for run in r["runs"]:
        for w in run["rows"]:
            print(f"{run['label']} | {w['times']:.4g} | {w['bottom_drop'] * 1e3:.3g} | {w['top_drop'] * 1e3:.3g} | "
                  f"{w['com_drop'] * 1e3:.3g} | {w['dilation']:.3f} | {w['low_area']:.3f}")
    if a.json:
        _dump(r, a.json)
    print(a.output)
    return 0


def _cmd_contrast(a):
    from .figures import _dump, fig_contrast

    if a.every < 1:
        raise ValueError(f"contrast: --every must be >= 1, got {a.every}")
    r = fig_contrast(a.runs, a.output, labels=a.labels, t_end=a.t_end, every=a.every, bin_diameters=a.bin_diameters,
                     margin_diameters=a.margin, empty=a.empty, at=a.at, floor_diameters=a.above_floor)
    print(f"gap zone: below {r['margin_diameters']:g} d under the packing's bottom at release"
          + (f", above {r['floor_diameters']:g} d over the floor" if r["floor_diameters"] > 0 else "")
          + f"; bins of {r['bin_diameters']:g} d; empty: below {r['empty']:g} x the packing's density")
    print("run | fallen fraction | t [s] | fallen grains' density / packing's: mean (10, 50, 90 %) | "
          "empty share of the gap zone | lowest grain [mm] | on the floor rows | density wave number in the gap, "
          "mean (peak) [rad/mm]")

    def row(label, w):
        q = w["finger_density_q"]
        print(f"{label} | {w['fallen_fraction']:.4f} | {w['time']:.4g} | {w['finger_density']:.3f} "
              f"({q[0]:.2f}, {q[1]:.2f}, {q[2]:.2f}) | {w['empty_area']:.3f} | {w['lowest'] * 1e3:.2f} | "
              f"{w['floor_fraction']:.4f} | {w['k_mean'] * 1e-3:.3g} ({w['k_dominant'] * 1e-3:.3g})")

    for run in r["runs"]:
        if not run["rows"]:
            print(f"{run['label']} | the fallen fraction reaches none of --at: at most "
                  f"{max(run['fallen_fraction']):.2g}")
        for w in run["rows"]:
            row(run["label"], w)
        if run["arrival"] is not None:
            row(run["label"] + " (first grain lands)", run["arrival"])
    if a.json:
        _dump(r, a.json)
    print(a.output)
    return 0


def _cmd_excess(a):
    from .figures import _dump, fig_excess_path

    r = fig_excess_path(a.runs, a.output, n=a.n, labels=a.labels, frame_interval=a.frame_interval,
                        intervals=a.intervals, every=a.every, at_drop=[c / 100 for c in a.at_drop or []])
    for run in r["runs"]:
        print(run["count_text"])
        if run["interval_note"]:
            print(f"note: {run['interval_note']}")
        print(f"{run['label']}: every {run['interval'] * 1e3:.3g} ms, drop {run['final_drop'] * 1e3:.4g} mm, "
              f"excess {run['final_excess'] * 1e3:.4g} mm (largest drop {run['max_drop'] * 1e3:.4g} mm)")
        for x in run.get("at_drop", []):
            r_txt = "not reached" if x["excess"] is None else f"r = {x['excess'] * 100:.4g} cm"
            print(f"  at drop {x['at'] * 100:.4g} cm: {r_txt}")
        for s in run.get("interval_study", []):
            print(f"  interval {s['interval'] * 1e3:.3g} ms ({s['frames']} frames, to t = {s['final_time']:.4g} s): "
                  f"drop {s['final_drop'] * 1e3:.4g} mm, excess {s['final_excess'] * 1e3:.4g} mm")
    if a.json:
        _dump(r, a.json)
    print(a.output)
    return 0


def _print_pairs(run):
    print(run["count_text"])
    stop = "none" if run["stop_time"] is None else f"{run['stop_time']:.4g} s"
    print(f"  {run['n_pairs']} pairs, <|r_ij(0)|> = {run['r0_mean'] / run['diameter']:.3f} d, {run['frames']} frames, "
          f"stop {stop}, origin {run['origin']} (t0 = {run['t0']:.4g} s), "
          f"fit window [{run['fit_window'][0]:.4g}, {run['fit_window'][1]:.4g}] s")
    print(f"  at the last frame: <|r_ij|> = {run['final_mean_over_r0']:.2f} <|r_ij(0)|>, "
          f"<|r_ij - r_ij(0)|> = {run['final_vector_over_d']:.2f} d")
    for k in ("mean", "vector", "mean-change"):
        f, bk = run["fits"][k], run["broken"][k]
        fit = f"b = {f['b']:.3f} +- {f['se_b']:.3f} ({f['n']} points)" if "b" in f else f["error"]
        brk = (f"early {bk['b1']:.3f} +- {bk['se_b1']:.3f}, late {bk['b2']:.3f} +- {bk['se_b2']:.3f}, "
               f"t_c = {bk['t_c']:.4g} s") if "b1" in bk else bk["error"]
        mark = " <- default" if k == run["kind"] else ""
        im = run.get("intermediate", {}).get(k, {})
        mid = (f"; intermediate {im['b']:.3f} +- {im['se_b']:.3f} over [{im['tmin']:.4g}, {im['tmax']:.4g}] s"
               if "b" in im else "")
        print(f"  {k:11s}: {fit}; two segments: {brk}{mid}{mark}")
    bt = run.get("bootstrap")
    if bt and "se" in bt:
        print(f"  block bootstrap of b ({run['kind']}): se {bt['se']:.3f}, 95 % [{bt['q025']:.3f}, {bt['q975']:.3f}]")


def _cmd_pairs(a):
    from .figures import _dump, fig_pair_separation

    r = fig_pair_separation(a.runs, a.output, labels=a.labels, m=a.m, kind=a.kind, fit_tmin=a.fit_tmin,
                            fit_tmax=a.fit_tmax, origin=_origin(a.origin), every=a.every,
                            frame_interval=a.frame_interval)
    for run in r["runs"]:
        print(run["run"])
        _print_pairs(run)
    if a.json:
        _dump(r, a.json)
    print(a.output)
    return 0


def _cmd_exponent(a):
    from .figures import _dump, pair_exponents

    if not a.runs and not a.merge:
        print("gritpy exponent: give run directories (RUN_DIR) or earlier results (--merge JSON)", file=sys.stderr)
        return 2
    r = pair_exponents(a.runs, kind=a.kind, group_by="none" if a.no_group else "viscosity", m=a.m,
                       fit_tmin=a.fit_tmin, fit_tmax=a.fit_tmax, origin=_origin(a.origin), merge=a.merge)
    for run in r["runs"]:
        if "merged_from" in run:
            print(f"{run['run']}: mu = {run['viscosity']}, b = "
                  f"{'-' if run['b'] is None else format(run['b'], '.3f')} (from {run['merged_from']})")
            continue
        if run["b"] is None:
            print(f"{run['run']}: no fit")
            continue
        bse = run["bootstrap_se"]
        print(f"{run['run']}: mu = {run['viscosity']}, {run['count']} grains, {run['n_pairs']} pairs, "
              f"b = {run['b']:.3f} +- {run['se_b']:.3f} (bootstrap {'-' if bse is None else f'{bse:.3f}'}) over "
              f"[{run['fit_window'][0]:.4g}, {run['fit_window'][1]:.4g}] s"
              + (f"; intermediate {run['intermediate']['b']:.3f} at {run['intermediate']['t_star']:.4g} s"
                 if "b" in run["intermediate"] else ""))
    for g in r["groups"]:
        b = g["b"]
        print(f"mu = {g['viscosity']}: b = {b['mean']:.3f}, std {b['std']:.3f}, sem {b['sem']:.3f} over {b['n']} runs"
              f" ({r['kind']}); two segments: early {g['b_early']['mean']:.3f} +- {g['b_early']['std']:.3f}, "
              f"late {g['b_late']['mean']:.3f} +- {g['b_late']['std']:.3f}; intermediate "
              f"{g['b_intermediate']['mean']:.3f} +- {g['b_intermediate']['std']:.3f}")
    for c in r["crossings"]:
        name = {"b_intermediate": "intermediate", "b_early": "two segments, early"}[c["key"]]
        if c["mu"] is None:
            print(f"{name} exponent does not cross {c['level']:g} between the viscosities with >= 2 seeds")
            continue
        lo = "below the range" if c["mu_lo"] is None else f"{c['mu_lo'] * 1e3:.3g}"
        hi = "beyond the range" if c["mu_hi"] is None else f"{c['mu_hi'] * 1e3:.3g}"
        print(f"{name} exponent crosses {c['level']:g} at mu = {c['mu'] * 1e3:.3g} mPa s (16-84 %: {lo} ... {hi} "
              f"mPa s; between {c['bracket'][0] * 1e3:.3g} and {c['bracket'][1] * 1e3:.3g}; "
              f"{100 * c['in_range_share']:.0f} % of the draws cross inside the range)")
    if a.output:
        from .figures import fig_exponent_vs_viscosity

        print(fig_exponent_vs_viscosity(r, a.output))
    if a.json:
        _dump(r, a.json)
    return 0


def _cmd_figures(a):
    from .figures import make_figures

    s = make_figures(a.runs, a.output, n_lowest=a.n, pairs_m=a.m, fit_tmin=a.fit_tmin, fit_tmax=a.fit_tmax,
                     n_times=a.times, bin_diameters=a.bin_diameters, every=a.every, labels=a.labels,
                     kind=a.kind, source=a.source, frame_interval=a.frame_interval, origin=_origin(a.origin),
                     frame_spacing=a.frame_spacing)
    for lab, ac in zip(s["labels"], s["autocorrelation"]):
        if ac.get("frame_pairs"):
            print(f"{lab}: velocity autocorrelation from CIV")
            _print_frame_pairs(ac["frame_pairs"], "  ")
    for ex, pr in zip(s["excess"]["runs"], s["pairs"]["runs"]):
        print(ex["count_text"])
        if ex["interval_note"]:
            print(f"note: {ex['interval_note']}")
        print(f"  eq. 6.2 over frames every {ex['interval'] * 1e3:.3g} ms")
        print(f"{pr['run']}")
        _print_pairs(pr)
    for st in s["settled"]["runs"]:
        m1 = st["settled"]
        print(f"{st['label']}: settled M = {m1['M']:.3f}, S = {m1['sorting_index']:.3f}, R = {m1['roughness_d']:.2f} d")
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
    "sequence": _cmd_sequence, "settled": _cmd_settled, "autocorr": _cmd_autocorr, "spectra": _cmd_spectra,
    "compaction": _cmd_compaction, "contrast": _cmd_contrast, "excess": _cmd_excess, "pairs": _cmd_pairs, "exponent": _cmd_exponent,
}


def _run(argv) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return COMMANDS[args.command](args)
    except BrokenPipeError:
        raise  # an OSError, but not an input error: main() ends quietly
    except (GritFormatError, ValueError, OSError) as exc:
        if args.traceback:
            raise
        print(f"gritpy: error: {exc}", file=sys.stderr)
        return 2


def _silence_broken_streams():
    """Point stdout/stderr at /dev/null if their reader has gone, so that the interpreter's
    final flush does not raise BrokenPipeError again ("Exception ignored ... Broken pipe")."""
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except BrokenPipeError:
            try:
                devnull = os.open(os.devnull, os.O_WRONLY)
                os.dup2(devnull, stream.fileno())
                os.close(devnull)
            except (OSError, ValueError, AttributeError):  # not a real file (e.g. captured)
                pass
        except (OSError, ValueError):
            pass


# exit status when the reader of our output went away (gritpy info DIR | head -1): what a
# shell reports for a C program killed by SIGPIPE, so `set -o pipefail` sees the same thing
EXIT_BROKEN_PIPE = 128 + getattr(signal, "SIGPIPE", 13)


def main(argv=None) -> int:
    """Entry point of ``gritpy`` and ``python3 -m gritpy``; returns the exit status."""
    try:
        try:
            return _run(argv)
        finally:
            # flush here, inside the handler, not at interpreter exit: with a block-buffered
            # stdout (a pipe) the write to a closed pipe happens only now
            sys.stdout.flush()
    except BrokenPipeError:
        _silence_broken_streams()
        return EXIT_BROKEN_PIPE


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
