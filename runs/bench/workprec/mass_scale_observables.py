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

--spread RUN ...: more seeds (their own packings) of the last run's settings. Their observables
are printed too (no RMS: other packings), and for every run after the reference a verdict: is
its difference from the reference within the standard deviation over the last run and these
seeds (the seed spread)?  With the S = 1 seeds too costly, the scaled run's seeds stand for it.
"""
import argparse
import glob
import os

import h5py
import numpy as np


def series(d, T=None, every=1):
    out = []
    files = sorted(glob.glob(os.path.join(d, "snap_*.h5")))
    for f in files[:1] + files[1::every]:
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


def observables(d, T=None, ref=None, every=1):
    s = series(d, T, every)
    t = np.array([x[0] for x in s])
    dm = s[0][3]
    com = np.array([np.sum(x[2] ** 2 * x[1][:, 1]) / np.sum(x[2] ** 2) for x in s])
    low = np.array([np.min(x[1][:, 1] - x[2]) for x in s])
    hit = t[np.argmax(low < dm)] if np.any(low < dm) else float("nan")
    T = t[-1]
    drop = {q: float((com[0] - np.interp(q * T, t, com)) / dm) for q in (0.25, 0.5, 1.0)}
    near = float(np.mean(s[-1][1][:, 1] - s[-1][2] < 5 * dm))
    lowest = float(low[-1] / dm)
    q0 = np.quantile(s[0][1][:, 1], 0.01)
    sag = {q: float((q0 - np.quantile(at_time(s, q * T)[1][:, 1], 0.01)) / dm) for q in (0.25, 0.5, 1.0)}
    rms = {}
    if ref is not None:
        for q in (0.5, 1.0):
            a, b = at_time(s, q * T), at_time(ref, q * T)
            rms[q] = float(np.sqrt(np.mean(np.sum((a[1] - b[1]) ** 2, axis=1))) / dm) if a[1].shape == b[1].shape else float("nan")
    return dict(t_first=float(hit), drop=drop, sag=sag, rms=rms, near=near, lowest=lowest, T=float(T),
                dt_out=float(t[1] - t[0]), series=s if ref is None else None)


def scalars(o):
    """the observables compared against the seed spread, by name"""
    out = {f"COM drop at {q:g} T (d)": o["drop"][q] for q in (0.25, 0.5, 1.0)}
    out.update({f"lower-edge sag at {q:g} T (d)": o["sag"][q] for q in (0.25, 0.5, 1.0)})
    out["lowest grain at T (d above the floor)"] = o["lowest"]
    out["first grain at the floor (s)"] = o["t_first"]
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("runs", nargs="+")
    ap.add_argument("--labels", nargs="*")
    ap.add_argument("--T", type=float, default=None, help="cut every run at this simulated time (s)")
    ap.add_argument("--spread", nargs="*", default=[], help="more seeds of the last run's settings (the seed spread)")
    ap.add_argument("--every", type=int, default=1, help="read every k-th snapshot (memory: the reference is kept whole)")
    a = ap.parse_args()
    if a.every < 1:
        ap.error(f"--every must be >= 1, got {a.every}")
    labels = a.labels or [os.path.basename(r.rstrip("/")) for r in a.runs]
    labels += [os.path.basename(r.rstrip("/")) for r in a.spread]
    ref = observables(a.runs[0], a.T, every=a.every)
    obs = [ref] + [observables(r, a.T, ref["series"], a.every) for r in a.runs[1:]]
    obs += [observables(r, a.T, None, a.every) for r in a.spread]
    for o in obs[len(a.runs):]:
        o["series"], o["rms"] = None, {}
    print(f"T = {ref['T']:.4g} s")
    print(f"| run | first grain at the floor (s) | COM drop at T/4, T/2, T (d) | relative to the reference | lower-edge sag (1 % quantile) at T/4, T/2, T (d) | grains within 5 d of the floor at T | RMS position difference by id at T/2, T (d) |")
    print("|---|---|---|---|---|---|---|")
    for lab, o in zip(labels, obs):
        rel = ", ".join(f"{(o['drop'][q] - ref['drop'][q]) / ref['drop'][q]:+.1e}" if ref['drop'][q] else "-" for q in (0.25, 0.5, 1.0))
        rms = ", ".join(f"{o['rms'][q]:.2e}" for q in (0.5, 1.0)) if o["rms"] else "-"
        print(f"| {lab} | {o['t_first']:.3f} (± {o['dt_out']:.3f}) | {o['drop'][0.25]:.2f}, {o['drop'][0.5]:.2f}, {o['drop'][1.0]:.2f} | {rel} | "
              f"{o['sag'][0.25]:.3f}, {o['sag'][0.5]:.3f}, {o['sag'][1.0]:.3f} | {o['near']:.4f} | {rms} |")
    if a.spread:
        group = obs[len(a.runs) - 1:]
        print(f"\nseed spread: {labels[len(a.runs) - 1]} and {len(a.spread)} more seeds; a run is within when "
              "|run - reference| <= the spread's standard deviation")
        print("| observable | reference | spread: mean ± std | " + " | ".join(f"{lab}: difference" for lab in labels[1:len(a.runs)]) + " |")
        print("|---|---|---|" + "---|" * (len(a.runs) - 1))
        r0 = scalars(ref)
        for name in r0:
            v = np.array([scalars(o)[name] for o in group])
            if not np.all(np.isfinite(v)) or not np.isfinite(r0[name]):
                continue
            sd = float(np.std(v, ddof=1)) if v.size > 1 else float("nan")
            cells = []
            for o in obs[1:len(a.runs)]:
                dv = scalars(o)[name] - r0[name]
                cells.append(f"{dv:+.3g} ({'within' if abs(dv) <= sd else 'outside'})")
            print(f"| {name} | {r0[name]:.4g} | {np.mean(v):.4g} ± {sd:.2g} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
