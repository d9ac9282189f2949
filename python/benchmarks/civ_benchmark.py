"""CIV timing and synthetic validation on full-size (512 x 1024) pictures.

Usage (one core, as reported in docs/analysis.md):

    cd python && OMP_NUM_THREADS=1 taskset -c 0 /usr/bin/python3 benchmarks/civ_benchmark.py [OUTDIR]

Writes a full-size synthetic snapshot pair (5 x 8 cm cell, disordered
packing from 1.5 cm to the top, cellular displacement 1 d + 2 d drift, see
gritpy.synthetic) into OUTDIR (default a temporary directory), renders it,
times CIV for several strides with and without sub-pixel fit (best of 3
runs), and prints alpha of civ_vs_simulation for several option sets.
All numbers are printed as JSON.
"""

import json
import os
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


from gritpy.civ import civ, civ_vs_simulation  # noqa: E402
from gritpy.io import read_snapshot  # noqa: E402
from gritpy.render import render_snapshot  # noqa: E402
from gritpy.synthetic import cellular_displacement, write_pair  # noqa: E402


def best_of(f, n=3):
    ts = []
    for _ in range(n):
        t0 = time.perf_counter()
        out = f()
        ts.append(time.perf_counter() - t0)
    return min(ts), out


def main():
    outdir = sys.argv[1] if len(sys.argv) > 1 else tempfile.mkdtemp(prefix="gritpy-civ-")
    d = 140e-6
    pa, pb = write_pair(outdir, cellular_displacement(1.0 * d, 2.0 * d, 0.01), bottom=0.015)
    sa, sb = read_snapshot(pa), read_snapshot(pb)
    report = dict(pair=[pa, pb], n_grains=sa.n)
    t_render, img_a = best_of(lambda: render_snapshot(sa, 512, 1024, "tracers", 4))
    img_b = render_snapshot(sb, 512, 1024, "tracers", 4)
    report["render_seconds_tracers_ss4"] = t_render
    report["render_seconds_grey_ss1"] = best_of(lambda: render_snapshot(sa, 512, 1024, "grey", 1))[0]
    timing = {}
    for stride in (1, 2, 4):
        for sub in (None, "parabolic"):
            t, res = best_of(lambda: civ(img_a, img_b, stride=stride, subpixel=sub))
            timing[f"stride={stride} subpixel={sub}"] = dict(seconds=round(t, 3), centres=int(res.dx.size))
    report["civ_timing_512x1024"] = timing
    alphas = {}
    for label, kw in (
        ("thesis defaults (stride 1, window 7, no subpixel)", dict(stride=1)),
        ("stride 1, raw field (no averaging)", dict(stride=1, compare="raw")),
        ("stride 1, parabolic subpixel", dict(stride=1, subpixel="parabolic")),
        ("stride 1, window 13", dict(stride=1, window=13)),
        ("stride 1, zero-mean (ZNCC)", dict(stride=1, subtract_mean=True)),
        ("stride 1, literal per-pixel eq 3.3", dict(stride=1, norm="pixel")),
        ("stride 4 (window 7 -> no averaging)", dict(stride=4)),
        ("stride 1, grey mode (no tracers)", dict(stride=1, mode="grey")),
        ("stride 1, tracers, supersample 1", dict(stride=1, supersample=1)),
    ):
        kw = dict(kw)
        kw.setdefault("supersample", 4)
        r = civ_vs_simulation(sa, sb, **kw)
        alphas[label] = dict(alpha_deg=round(r["alpha_deg"], 3), median_deg=round(r["median_deg"], 3),
                             n_points=r["n_points"], magnitude_ratio_median=round(r["magnitude_ratio_median"], 4))
    report["alpha_synthetic"] = alphas
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
