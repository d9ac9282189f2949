"""Both readings of the thesis' Delta d on grit runs, side by side (issue 16.3).

    cd python && /usr/bin/python3 benchmarks/pair_definitions.py RUN_DIR... [--m auto 2layers 600] [--json OUT]

For every run and grain count M: the pairs (closer than 2 d at t = 0 among the
M lowest grains), the stop (a grain of the set 10 d above the floor), how far
the pairs got (<|r_ij|> / <|r_ij(0)|> and <|r_ij - r_ij(0)|> / d at the last
frame), and for both readings

    mean    Delta d = <|r_ij(t)|>             (the thesis', gritpy's default)
    vector  Delta d = <|r_ij(t) - r_ij(0)|>

the power-law exponent b over the last decade [t_end/10, t_end] (gritpy's
default window), over the last factor of 2 [t_end/2, t_end] ("late slope"),
and the range of the local slope d ln Delta d / d ln t over [t_end/2, t_end]
(smoothed over 5 frames).  Time from the release (t = 0).  The numbers in
docs/thesis.md section 8 come from this script.
"""

import argparse
import json
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from gritpy.figures import pair_analysis  # noqa: E402
from gritpy.mixing import fit_power_law  # noqa: E402


def _smoothed_slope(t, y, k=5):
    """Local slope from a straight-line fit of log y on log t over k frames."""
    ok = (t > 0) & (y > 0)
    t, y = t[ok], y[ok]
    x, z = np.log(t), np.log(y)
    out = np.full(t.size, np.nan)
    h = k // 2
    for i in range(h, t.size - h):
        xs, zs = x[i - h:i + h + 1], z[i - h:i + h + 1]
        out[i] = np.polyfit(xs, zs, 1)[0]
    return t, out


def analyse(run, m):
    a = pair_analysis(run, m=m, bootstrap=0)
    t = a["t"]
    t_end = float(t[t > 0].max())
    row = dict(run=run, m=m, count=a["count"]["count"], n_total=a["n_total"], n_pairs=a["n_pairs"],
               r0_over_d=a["r0_mean"] / a["diameter"], stop_time=a["stop_time"], t_end=t_end,
               final_mean_over_r0=a["final_mean_over_r0"], final_vector_over_d=a["final_vector_over_d"])
    for kind, key in (("mean", "dd_mean"), ("vector", "dd_vector")):
        y = a[key]
        row[f"{kind}_b_decade"] = fit_power_law(t, y, t_end / 10, t_end).b
        row[f"{kind}_b_late"] = fit_power_law(t, y, t_end / 2, t_end).b
        ts, sl = _smoothed_slope(t, y)
        late = (ts >= t_end / 2) & np.isfinite(sl)
        row[f"{kind}_slope_late_min"] = float(np.min(sl[late]))
        row[f"{kind}_slope_late_max"] = float(np.max(sl[late]))
    return row


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("runs", nargs="+")
    ap.add_argument("--m", nargs="+", default=["auto", "2layers", "600"])
    ap.add_argument("--json")
    a = ap.parse_args(argv)
    rows = [analyse(r, m) for r in a.runs for m in a.m]
    print("| run | M (pairs) | <r0> [d] | stop [ms] | final <r>/<r0> | final vector [d] "
          "| mean: b decade / late, local | vector: b decade / late, local |")
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        stop = "none" if r["stop_time"] is None else f"{r['stop_time'] * 1e3:.1f}"
        cells = []
        for k in ("mean", "vector"):
            cells.append(f"{r[k + '_b_decade']:.2f} / {r[k + '_b_late']:.2f}, "
                         f"{r[k + '_slope_late_min']:.2f}–{r[k + '_slope_late_max']:.2f}")
        print(f"| {os.path.basename(r['run'].rstrip('/'))} | {r['m']}: {r['count']} ({r['n_pairs']}) | "
              f"{r['r0_over_d']:.2f} | {stop} | {r['final_mean_over_r0']:.2f} | {r['final_vector_over_d']:.2f} | "
              f"{cells[0]} | {cells[1]} |")
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(rows, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
