#!/usr/bin/env python3
"""Mass scaling against the sedimentation observables (issue 12 item 3; docs/performance.md).

    /usr/bin/python3 runs/bench/workprec/mass_scale_observables.py RUN_S1 RUN_S4 ... [--labels ...]

Each RUN is a grit output directory of the same scene run with a different -grain_mass_scale
(snapshots at equal times, e.g. -out_interval 0.01). The first is the reference. Observables, from
the snapshots: the time the first grain comes within 1 d of the floor (to the output interval),
the drop of the packing's area-weighted centre of mass at a quarter, half and the whole of the
run, and the fraction of grains within 5 d of the floor at the end.
"""
import argparse
import glob
import os

import h5py
import numpy as np


def series(d):
    out = []
    for f in sorted(glob.glob(os.path.join(d, "snap_*.h5"))):
        with h5py.File(f, "r") as h:
            p = h["grains/position"][()]
            r = h["grains/radius"][()].ravel()
            out.append((float(h.attrs["time"]), p, r, float(h.attrs["grain_diameter"])))
    return out


def observables(d):
    s = series(d)
    t = np.array([x[0] for x in s])
    dm = s[0][3]
    com = np.array([np.sum(x[2] ** 2 * x[1][:, 1]) / np.sum(x[2] ** 2) for x in s])
    low = np.array([np.min(x[1][:, 1] - x[2]) for x in s])
    hit = t[np.argmax(low < dm)] if np.any(low < dm) else float("nan")
    T = t[-1]
    drop = {q: float((com[0] - np.interp(q * T, t, com)) / dm) for q in (0.25, 0.5, 1.0)}
    near = float(np.mean(s[-1][1][:, 1] - s[-1][2] < 5 * dm))
    return dict(t_first=float(hit), drop=drop, near=near, T=float(T), dt_out=float(t[1] - t[0]))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("runs", nargs="+")
    ap.add_argument("--labels", nargs="*")
    a = ap.parse_args()
    labels = a.labels or [os.path.basename(r.rstrip("/")) for r in a.runs]
    obs = [observables(r) for r in a.runs]
    ref = obs[0]
    print(f"| run | first grain at the floor (s) | COM drop at T/4, T/2, T (d) | relative to the reference | grains within 5 d of the floor at T |")
    print("|---|---|---|---|---|")
    for lab, o in zip(labels, obs):
        rel = ", ".join(f"{(o['drop'][q] - ref['drop'][q]) / ref['drop'][q]:+.1e}" if ref['drop'][q] else "-" for q in (0.25, 0.5, 1.0))
        print(f"| {lab} | {o['t_first']:.3f} (± {o['dt_out']:.3f}) | {o['drop'][0.25]:.2f}, {o['drop'][0.5]:.2f}, {o['drop'][1.0]:.2f} | {rel} | {o['near']:.4f} |")


if __name__ == "__main__":
    main()
