"""CIV benchmark: accuracy, alpha and time of the thesis' method, the
multipass default and (when installed) OpenPIV, on the same pictures.

Usage (one core, as reported in docs/analysis.md):

    cd python && OMP_NUM_THREADS=1 taskset -c 0 PYTHON benchmarks/civ_benchmark.py \\
        [--out DIR] [--run RUN_DIR --pairs 30,31 40,41 ...] [--repeat 3] [--json FILE]

PYTHON is /usr/bin/python3, or a venv with OpenPIV for its columns (see
docs/analysis.md, section 3).  Cases:

* particle images, 512 x 1024 px (0.05 particles per px, 2.5 px
  diameter, exact pixel integration, gritpy.synthetic.particle_images):
  uniform shift (3.3, -2.6) px, rotation by 0.009 rad and shear of 0.01
  about the centre (at most 5.1 px: inside every method's search).  Error:
  RMS of (measured - true) over all vectors of each method, the truth taken
  where the method locates its vector (frame A or the midpoint); alpha:
  mean angle to the truth where |d| >= 1 px.
* the synthetic grit-format packing pair (183 488 grains, 5 x 8 cm,
  gritpy.synthetic.write_pair; written into --out), 512 x 1024 px;
* with --run: pairs of snapshots of a grit run, rendered at the thesis'
  pixel size (gritpy.civ.thesis_picture_size).  Error: RMS of (measured -
  grains' mean displacement) over the compared points; alpha over all
  vectors and over the interior (gritpy: half the last zone plus its
  search from the edges; OpenPIV: 10 px).  OpenPIV runs on the rendered
  pictures and on their inverse (``_inverted``: bright grains on dark), as
  its extended search clips the grey levels below each window's mean.

OpenPIV runs as ``ESA``: extended_search_area_piv, 16 px windows in 28 px
search areas, 16 px apart, Gaussian peaks, a single pass, validated and
replaced as in OpenPIV's tutorial1 (peak-to-peak ratio >= 1.2, |d| <= 6 px,
local mean), and ``windef``: windef.simple_multipass, windows 32, 16, 16 px, 16, 8, 8 px
apart, symmetric deformation, its default validation.  Times are the best
of --repeat runs of the CIV call alone (no rendering).  Also printed: the
rendering times, the CIV time by stride, and alpha of option sets of both
gritpy methods on the packing pair.  Everything is printed as JSON.
"""

import argparse
import json
import os
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from gritpy.civ import (alpha_against_simulation, angle_error, civ, civ_vs_simulation,  # noqa: E402
                        simulated_displacement, thesis_picture_size)
from gritpy.io import read_snapshot  # noqa: E402
from gritpy.render import Camera, render_snapshot  # noqa: E402
from gritpy.synthetic import affine_mapping, cellular_displacement, particle_images, write_pair  # noqa: E402

try:  # optional
    from openpiv import pyprocess as _opiv_pyprocess, windef as _opiv_windef
except ImportError:  # pragma: no cover
    _opiv_pyprocess = _opiv_windef = None


def best_of(f, n):
    ts, out = [], None
    for _ in range(n):
        t0 = time.perf_counter()
        out = f()
        ts.append(time.perf_counter() - t0)
    return min(ts), out


# ---------------------------------------------------------------------------
# every method as: vector positions (continuous pixel coordinates: pixel
# (r, c) centred at (c + 0.5, r + 0.5)), displacements (right, up) px, the
# window box (top-left pixel, size) for the grains' average, the location
# ---------------------------------------------------------------------------
def _gritpy(method, a, b, **kw):
    res = civ(a, b, method=method, **kw)
    rr, cc = np.meshgrid(res.rows, res.cols, indexing="ij")
    z = int(res.params["zone"])
    return dict(y=rr + 0.5, x=cc + 0.5, dx=res.dx_fa, dy=res.dy_fa, top=rr - z // 2, left=cc - z // 2, size=z,
                location=res.params["location"], margin=int(res.params["footprint"]))


def _openpiv_esa(a, b):
    from openpiv import filters, validation

    w, s, ov = 16, 28, 12
    u, v, s2n = _opiv_pyprocess.extended_search_area_piv(a.astype(np.float32), b.astype(np.float32),
                                                         window_size=w, overlap=ov, search_area_size=s,
                                                         sig2noise_method="peak2peak")
    # validation and replacement as in OpenPIV's tutorial1
    flags = validation.sig2noise_val(s2n, threshold=1.2) | validation.global_val(u, v, (-6, 6), (-6, 6))
    u, v = filters.replace_outliers(u, v, flags, method="localmean", max_iter=10, kernel_size=2)
    x, y = _opiv_pyprocess.get_coordinates(a.shape, search_area_size=s, overlap=ov)
    # x, y: pixel-index coordinates of the search areas' centres; the A
    # window covers pixels [x - w/2, x + w/2); v is the row displacement
    return dict(y=y, x=x, dx=u, dy=-v, top=(y - w // 2).astype(int), left=(x - w // 2).astype(int), size=w,
                location="frame_a", margin=10)


def _openpiv_windef(a, b):
    s = _opiv_windef.PIVSettings()
    s.windowsizes, s.overlap, s.num_iterations = (32, 16, 16), (16, 8, 8), 3
    s.show_plot = s.show_all_plots = False
    x, y, u, v, _ = _opiv_windef.simple_multipass(a.astype(np.float64), b.astype(np.float64), s)
    rows = y.max() + y.min() - y  # transform_coordinates flipped y (and v) to point up
    w = 16
    # its deformation field (and so its vectors) sits at pixel index (rows, x)
    return dict(y=rows + 0.5, x=x + 0.5, dx=u, dy=v, top=(rows - w // 2).astype(int),
                left=(x - w // 2).astype(int), size=w, location="midpoint", margin=10)


def methods():
    out = {"thesis": lambda a, b: _gritpy("thesis", a, b), "multipass": lambda a, b: _gritpy("multipass", a, b)}
    if _opiv_pyprocess is not None:
        out["openpiv_esa"] = _openpiv_esa
        out["openpiv_windef"] = _openpiv_windef
    return out


# ---------------------------------------------------------------------------
def particle_case(name, repeat):
    H, W = 1024, 512
    c = (W / 2, H / 2)
    th, g = 0.009, 0.01
    F, shift = {"uniform": (np.eye(2), (3.3, -2.6)),
                "rotation": (np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]]), (0.0, 0.0)),
                "shear": (np.array([[1.0, g], [0.0, 1.0]]), (0.0, 0.0))}[name]
    a, b = particle_images((H, W), affine_mapping(F, shift, c), seed=1)
    I2 = np.eye(2)
    s = np.asarray(shift)
    out = {}
    for label, run in methods().items():
        t, f = best_of(lambda: run(a, b), repeat)
        # continuous (x, y) with y along rows; truth where the method locates its vector
        X, Y = f["x"] - c[0], f["y"] - c[1]
        P = np.stack([X, Y], axis=-1)
        if f["location"] == "frame_a":
            d = P @ (F - I2).T + s
        else:  # x_m - c = (I + F)/2 (x_A - c) + s/2
            xa = (P - s / 2) @ np.linalg.inv((I2 + F) / 2).T
            d = xa @ (F - I2).T + s
        tx, ty = d[..., 0], -d[..., 1]  # up = -row
        ok = np.isfinite(f["dx"]) & np.isfinite(f["dy"])
        err = np.hypot(f["dx"] - tx, f["dy"] - ty)[ok]
        big = ok & (np.hypot(tx, ty) >= 1.0)
        ang = angle_error(f["dx"], f["dy"], tx, ty)[big]
        out[label] = dict(rms_px=float(np.sqrt(np.mean(err ** 2))), alpha_deg=float(np.mean(ang)),
                          n_vectors=int(ok.sum()), seconds=round(t, 3))
    return out


def snapshot_case(sa, sb, width, height, repeat):
    cam = Camera.for_snapshot(sa, width, height)
    a = render_snapshot(sa, width, height, "tracers", 4)
    b = render_snapshot(sb, width, height, "tracers", 4)
    out = {}
    todo = []
    for label, run in methods().items():
        todo.append((label, run, a, b))
        if label.startswith("openpiv"):
            # OpenPIV's extended search normalises each window and clips the
            # grey levels below its mean: try bright grains on dark as well
            todo.append((label + "_inverted", run, 255 - a, 255 - b))
    for label, run, pa, pb in todo:
        try:
            t, f = best_of(lambda: run(pa, pb), repeat)
        except ValueError as exc:  # OpenPIV windef on pictures with texture-free areas
            out[label] = dict(error=str(exc))
            continue
        if not np.any(np.nan_to_num(f["dx"])) and not np.any(np.nan_to_num(f["dy"])):
            out[label] = dict(error="the whole field is zero")
            continue
        ux, uy = simulated_displacement(sa, sb, cam, f["top"], f["left"], f["size"], f["location"])
        m = f["margin"]
        inner = (f["y"] >= m) & (f["y"] <= height - m) & (f["x"] >= m) & (f["x"] <= width - m)
        al = alpha_against_simulation(f["dx"], f["dy"], ux, uy, cam, sa.grain_diameter, interior=inner)
        sel = al.pop("selected")
        al.pop("angles")
        diff = np.hypot(f["dx"] - ux, f["dy"] - uy)[sel]
        al.update(rms_vs_grains_px=float(np.sqrt(np.mean(diff ** 2))) if diff.size else float("nan"),
                  seconds=round(t, 3), sim_window=f["size"], interior_margin_px=m)
        out[label] = al
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", help="directory for the synthetic packing pair (default: a temporary one)")
    ap.add_argument("--run", help="grit output directory for the real-run rows")
    ap.add_argument("--pairs", nargs="+", default=["30,31", "40,41", "50,51", "59,60"],
                    help="snapshot numbers of the pairs of --run (default 30,31 40,41 50,51 59,60)")
    ap.add_argument("--repeat", type=int, default=3, help="timing: best of this many runs (default 3)")
    ap.add_argument("--skip-packing", action="store_true", help="skip the 183 488-grain packing pair")
    ap.add_argument("--json", help="also write the report here")
    args = ap.parse_args()
    report = dict(openpiv="not installed" if _opiv_pyprocess is None else "installed")
    if _opiv_pyprocess is not None:
        from importlib.metadata import version

        report["openpiv"] = version("openpiv")

    report["particle_images_512x1024"] = {name: particle_case(name, args.repeat)
                                         for name in ("uniform", "rotation", "shear")}

    if not args.skip_packing:
        outdir = args.out or tempfile.mkdtemp(prefix="gritpy-civ-")
        d = 140e-6
        pa, pb = write_pair(outdir, cellular_displacement(1.0 * d, 2.0 * d, 0.01), bottom=0.015)
        sa, sb = read_snapshot(pa), read_snapshot(pb)
        report["packing_pair"] = dict(paths=[pa, pb], n_grains=sa.n)
        t_render, img_a = best_of(lambda: render_snapshot(sa, 512, 1024, "tracers", 4), args.repeat)
        img_b = render_snapshot(sb, 512, 1024, "tracers", 4)
        report["render_seconds_tracers_ss4"] = round(t_render, 3)
        report["render_seconds_grey_ss1"] = round(best_of(lambda: render_snapshot(sa, 512, 1024, "grey", 1),
                                                          args.repeat)[0], 3)
        timing = {}
        for method, variants in (("thesis", (dict(stride=1), dict(stride=1, subpixel="parabolic"),
                                             dict(stride=2), dict(stride=4))),
                                 ("multipass", (dict(stride=1), dict(stride=2), dict(stride=4)))):
            for kw in variants:
                t, res = best_of(lambda: civ(img_a, img_b, method=method, **kw), args.repeat)
                timing[f"{method} {kw}"] = dict(seconds=round(t, 3), centres=int(res.dx.size))
        report["civ_timing_512x1024"] = timing
        report["packing_512x1024"] = snapshot_case(sa, sb, 512, 1024, args.repeat)
        alphas = {}
        for label, kw in (
            ("thesis defaults (stride 1, window 7, no subpixel)", dict(method="thesis")),
            ("thesis, raw field (no averaging)", dict(method="thesis", compare="raw")),
            ("thesis, parabolic subpixel", dict(method="thesis", subpixel="parabolic")),
            ("thesis, window 13", dict(method="thesis", window=13)),
            ("thesis, zero-mean (ZNCC)", dict(method="thesis", subtract_mean=True)),
            ("thesis, literal per-pixel eq 3.3", dict(method="thesis", norm="pixel")),
            ("thesis, stride 4 (window 7 -> no averaging)", dict(method="thesis", stride=4)),
            ("thesis, grey mode (no tracers)", dict(method="thesis", mode="grey")),
            ("thesis, tracers, supersample 1", dict(method="thesis", supersample=1)),
            ("multipass defaults (stride 1)", dict(method="multipass")),
            ("multipass, raw field (outliers removed, not replaced)", dict(method="multipass", compare="raw")),
            ("multipass, stride 2", dict(method="multipass", stride=2)),
            ("multipass, parabolic subpixel", dict(method="multipass", subpixel="parabolic")),
            ("multipass, grey mode (no tracers)", dict(method="multipass", mode="grey")),
            ("multipass, tracers, supersample 1", dict(method="multipass", supersample=1)),
        ):
            kw = dict(kw)
            kw.setdefault("supersample", 4)
            r = civ_vs_simulation(sa, sb, width=512, height=1024, **kw)
            alphas[label] = dict(alpha_deg=round(r["alpha_deg"], 3), median_deg=round(r["median_deg"], 3),
                                 alpha_interior_deg=round(r["alpha_interior_deg"], 3), n_points=r["n_points"],
                                 magnitude_ratio_median=round(r["magnitude_ratio_median"], 4))
        report["alpha_packing_options"] = alphas

    if args.run:
        runs = {}
        for pair in args.pairs:
            i, j = (int(v) for v in pair.split(","))
            sa = read_snapshot(os.path.join(args.run, f"snap_{i:05d}.h5"))
            sb = read_snapshot(os.path.join(args.run, f"snap_{j:05d}.h5"))
            w, h = thesis_picture_size(sa.cell_width, sa.cell_height)
            runs[f"{i}->{j} ({(sb.time - sa.time) * 1e3:.3g} ms, t = {sa.time * 1e3:.3g} ms, {w}x{h} px)"] = \
                snapshot_case(sa, sb, w, h, args.repeat)
        report["run"] = dict(directory=args.run, pairs=runs)

    text = json.dumps(report, indent=2)
    print(text)
    if args.json:
        with open(args.json, "w") as fh:
            fh.write(text + "\n")


if __name__ == "__main__":
    main()
