#!/usr/bin/env python3
"""Mass scaling against the sedimentation observables (issue 12 item 3; docs/performance.md).

    /usr/bin/python3 runs/bench/workprec/mass_scale_observables.py RUN_S1 RUN_S4 ... [--labels ...]

Each RUN is a grit output directory of the same scene run with a different -grain_mass_scale
(snapshots at equal times, e.g. -out_interval 0.01). The first is the reference. Observables, from
the snapshots: the time the first grain comes within 1 d of the floor (to the output interval),
the drop of the packing's area-weighted centre of mass at a quarter, half and the whole of the
run, the sag of its lower edge (the drop of the 1 % quantile of the grains' heights) at the same
times, the fraction of grains within 5 d of the floor at the end, and the RMS difference of the
grains' positions by id from the reference's at T/2 and T (the runs start from the same packing).
--T cuts every run at the same simulated time (the reference may have run longer).
"""
import argparse
import glob
import os

import h5py
import numpy as np


def series(d, T=None):
    out = []
    for f in sorted(glob.glob(os.path.join(d, "snap_*.h5"))):
        with h5py.File(f, "r") as h:
            t = float(h.attrs["time"])
            if T is not None and t > T * (1 + 1e-6):
                break
            i = np.argsort(h["grains/id"][()].ravel())
            p = h["grains/position"][()][i]
            r = h["grains/radius"][()].ravel()[i]
            out.append((t, p, r, float(h.attrs["grain_diameter"])))
    return out


def at_time(s, t):
    """the snapshot of the series nearest to time t"""
    return s[int(np.argmin([abs(x[0] - t) for x in s]))]


def observables(d, T=None, ref=None):
    s = series(d, T)
    t = np.array([x[0] for x in s])
    dm = s[0][3]
    com = np.array([np.sum(x[2] ** 2 * x[1][:, 1]) / np.sum(x[2] ** 2) for x in s])
    low = np.array([np.min(x[1][:, 1] - x[2]) for x in s])
    hit = t[np.argmax(low < dm)] if np.any(low < dm) else float("nan")
    T = t[-1]
    drop = {q: float((com[0] - np.interp(q * T, t, com)) / dm) for q in (0.25, 0.5, 1.0)}
    near = float(np.mean(s[-1][1][:, 1] - s[-1][2] < 5 * dm))
    q0 = np.quantile(s[0][1][:, 1], 0.01)
    sag = {q: float((q0 - np.quantile(at_time(s, q * T)[1][:, 1], 0.01)) / dm) for q in (0.25, 0.5, 1.0)}
    rms = {}
    if ref is not None:
        for q in (0.5, 1.0):
            a, b = at_time(s, q * T), at_time(ref, q * T)
            rms[q] = float(np.sqrt(np.mean(np.sum((a[1] - b[1]) ** 2, axis=1))) / dm) if a[1].shape == b[1].shape else float("nan")
    return dict(t_first=float(hit), drop=drop, sag=sag, rms=rms, near=near, T=float(T), dt_out=float(t[1] - t[0]), series=s)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("runs", nargs="+")
    ap.add_argument("--labels", nargs="*")
    ap.add_argument("--T", type=float, default=None, help="cut every run at this simulated time (s)")
    a = ap.parse_args()
    labels = a.labels or [os.path.basename(r.rstrip("/")) for r in a.runs]
    ref = observables(a.runs[0], a.T)
    obs = [ref] + [observables(r, a.T, ref["series"]) for r in a.runs[1:]]
    print(f"T = {ref['T']:.4g} s")
    print(f"| run | first grain at the floor (s) | COM drop at T/4, T/2, T (d) | relative to the reference | lower-edge sag (1 % quantile) at T/4, T/2, T (d) | grains within 5 d of the floor at T | RMS position difference by id at T/2, T (d) |")
    print("|---|---|---|---|---|---|---|")
    for lab, o in zip(labels, obs):
        rel = ", ".join(f"{(o['drop'][q] - ref['drop'][q]) / ref['drop'][q]:+.1e}" if ref['drop'][q] else "-" for q in (0.25, 0.5, 1.0))
        rms = ", ".join(f"{o['rms'][q]:.2e}" for q in (0.5, 1.0)) if o["rms"] else "-"
        print(f"| {lab} | {o['t_first']:.3f} (± {o['dt_out']:.3f}) | {o['drop'][0.25]:.2f}, {o['drop'][0.5]:.2f}, {o['drop'][1.0]:.2f} | {rel} | "
              f"{o['sag'][0.25]:.3f}, {o['sag'][0.5]:.3f}, {o['sag'][1.0]:.3f} | {o['near']:.4f} | {rms} |")


if __name__ == "__main__":
    main()
