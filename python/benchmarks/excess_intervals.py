"""Eq. 6.2 at several frame intervals, read at given centre-of-mass drops (issue 16.5).

    cd python && /usr/bin/python3 benchmarks/excess_intervals.py RUN_DIR [--drops 5e-3 1e-2] \
        [--intervals all 0.001 0.002 0.005 0.01 0.02] [--n auto]

The final excess of `gritpy excess` includes the landing on the floor; the
thesis compares the curves r(Delta r_c) before the collision ("almost zero
before the particles collide with the bottom of the cell at Delta r_c =
1.5 cm").  This prints r at the first frame where Delta r_c reaches each
drop (linear between the two frames around it), for each interval, and the
ratio to the 1 ms camera interval.
"""

import argparse
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from gritpy.figures import _first_snapshot, _mixing_series  # noqa: E402
from gritpy.mixing import THESIS_N_EXCESS, excess_path_length, scaled_count  # noqa: E402


def at_drop(r, d):
    """Excess where the drop first reaches d (NaN if it never does)."""
    drop, ex = r["drop"], r["excess"]
    above = np.flatnonzero(drop >= d)
    if above.size == 0:
        return float("nan")
    j = int(above[0])
    if j == 0:
        return float(ex[0])
    f = (d - drop[j - 1]) / (drop[j] - drop[j - 1])
    return float(ex[j - 1] + f * (ex[j] - ex[j - 1]))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("run")
    ap.add_argument("--drops", type=float, nargs="+", default=[5e-3, 1e-2])
    ap.add_argument("--intervals", nargs="+", default=["all", "0.001", "0.002", "0.005", "0.01", "0.02"])
    ap.add_argument("--n", default="auto")
    a = ap.parse_args(argv)
    first = _first_snapshot(a.run)
    cn = scaled_count(a.n, first.n, THESIS_N_EXCESS, cell_width=first.cell_width)
    ser = _mixing_series(a.run, cn.count)
    print(cn.describe("excess path"))
    rows = []
    for iv in a.intervals:
        r = excess_path_length(ser, n=cn.count, frame_interval=iv)
        rows.append((r["interval"], [at_drop(r, d) for d in a.drops]))
    ref = dict(rows).get(min((iv for iv, _ in rows), key=lambda x: abs(x - 1e-3)))
    print("| interval [ms] | " + " | ".join(f"r at drop {d * 1e3:g} mm [µm]" for d in a.drops) + " | ratio to 1 ms |")
    print("|---" * (len(a.drops) + 2) + "|")
    for iv, vals in rows:
        ratio = ", ".join(f"{v / r0:.3f}" for v, r0 in zip(vals, ref))
        print(f"| {iv * 1e3:.3g} | " + " | ".join(f"{v * 1e6:.2f}" for v in vals) + f" | {ratio} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
