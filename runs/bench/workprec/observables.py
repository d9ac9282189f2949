#!/usr/bin/env python3
"""A speed-up against the thesis observables, over seeds (issue 12 item 3; docs/performance.md).

    /usr/bin/python3 runs/bench/workprec/observables.py \\
        --variant reference out/thesis/visc-0.0182-strip out/thesis/visc-0.0182-strip+s2 ... \\
        --variant "overlap 2 %" out/thesis-ov0.02/visc-0.0182-strip ... [--json F] [-o F.png]

Each --variant is a label and the run directories of its seeds (the same scene, each seed its
own packing); the first variant is the reference. Per run, from its snapshots (gritpy):

* t_floor: the time the lowest grain first comes within 1 d of the floor (to the output
  interval; the runs of the campaign stop there, -stop_floor_distance);
* the pair-separation exponent b of fig. 6.5 (pairs closer than 2 d at t = 0, stopped when the
  first grain of the set is 10 d above the floor, fitted over the last decade): the mean
  distance <|r_ij|> of the first two grain rows (the thesis' 600 of 180 000, scaled) and of 600
  grains (the thesis' count), and the intermediate exponent of the pair vector
  <|r_ij(t) - r_ij(0)|> of the 600;
* the excess path r (eq. 6.2) of the lowest grains (the thesis' 8000 of 180 000, scaled) where
  their centre of mass has dropped by 0.1 and 0.2 cm;
* the drop of the whole packing's centre of mass at 40 ms (in d);
* fig. 5.1's density contrast at the first landing (the first frame with a grain within 1 d of
  the floor; gritpy contrast --above-floor 10): the median density of the fallen grains'
  bins over the packing's and the empty share of the gap zone;
* the wave number of the density field there (chapter 6 intro): the power-weighted mean
  wave number of the x-spectrum of the area fraction (2.5 d bins), averaged over the gap
  zone's rows that hold a fallen grain, at the same frame (gap_contrast's k_mean);
* the same median and empty share later, at 3.5 % of the grains fallen (past air's landing, where
  air and water/glycerol part; runs that stop at the floor earlier give none);
* that median averaged over the stage from 1 to 2.5 % fallen (every frame in it; runs that do
  not reach 2.5 % give none), so that one observable of the stage after the landing uses every
  frame of it, not one (added 2026-12-25 for the 0.5 cm water/glycerol strip, whose reference
  seeds stop at the floor with 2.8-6.1 % fallen and, at 2.5 % fallen, have medians 0.40-0.85).

A run directory that is gone (a finished campaign's snapshots are not kept) may be named if
--prior gives a JSON this script wrote with that run in it: its values are taken from there
(runs are bit-identical on any machine and rank count, so a rerun would give the same numbers),
the table says how many came from it, and observables the prior did not have are missing.

Per variant: the mean over the seeds, the standard deviation (the run-to-run spread) and the
standard error (with "(n of N)" where only n of the N seeds give a value: the intermediate
exponent needs a local slope that falls after the release). A variant's observable is "within the spread" when its mean lies within one
standard deviation of the reference seeds of the reference mean (the criterion of issue 12:
the observables stay within the run-to-run spread of the reference). Beside it, p: the
two-sided p of the pooled two-sample t test of the two means. With 3 seeds each, two sets
of one setting differ by more than one reference standard deviation about 1 time in 5, so an
"outside" with a large p is the noise of 3 seeds; a small p (< 0.05) marks a shift.
"""
import argparse
import functools
import glob
import json
import math
import os
import sys

import h5py
import numpy as np

TOP = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))
sys.path.insert(0, os.path.join(TOP, "python"))

from gritpy.figures import _mixing_series, pair_analysis  # noqa: E402
from gritpy.io import read_snapshot, scan_snapshots  # noqa: E402
from gritpy.mixing import at_arrival, at_fallen_fraction, excess_path_length, gap_contrast, scaled_count, seed_spread  # noqa: E402

DROPS = (0.1e-2, 0.2e-2)  # m, the excess path where the lowest grains' COM has dropped this far
T_COM = 0.04  # s
FLOOR_D = 10.0  # d: the floor rows left out of the gap zone (run.sh figures: --above-floor 10)
FALLEN = 0.035  # the stage after the landing where air and water/glycerol part (docs/thesis.md §12)
STAGE = (0.01, 0.025)  # the fallen fractions over which the fallen density's median is averaged


def snapshots(d):
    return sorted(glob.glob(os.path.join(d, "snap_*.h5")))


@functools.lru_cache(maxsize=None)
def floor_and_com(d):
    t, low, com = [], [], []
    for f in snapshots(d):
        with h5py.File(f, "r") as h:
            y = h["grains/position"][()][:, 1]
            r = h["grains/radius"][()].ravel()
            dm = float(h.attrs["grain_diameter"])
            t.append(float(h.attrs["time"]))
            low.append(float(np.min(y - r)))
            com.append(float(np.sum(r * r * y) / np.sum(r * r)))
    t, low, com = np.array(t), np.array(low), np.array(com)
    hit = float(t[np.argmax(low < dm)]) if np.any(low < dm) else float("nan")
    drop = float((com[0] - np.interp(T_COM, t, com)) / dm) if t[-1] >= T_COM else float("nan")
    return hit, drop


@functools.lru_cache(maxsize=None)
def excess_at(d):
    with h5py.File(snapshots(d)[0], "r") as h:
        total = h["grains/position"].shape[0]
    n = scaled_count(None, total, 8000).count
    e = excess_path_length(_mixing_series(d, n), n=n, frame_interval="all")
    out = []
    for x in DROPS:
        out.append(float(np.interp(x, e["drop"], e["excess"])) if e["drop"][-1] >= x else float("nan"))
    return tuple(out)


@functools.lru_cache(maxsize=None)
def contrast(d):
    return gap_contrast([read_snapshot(p, velocity=False) for _, _, p in scan_snapshots(d)], floor_diameters=FLOOR_D)


def landing(d):
    """(median fallen density, empty share, density k_mean [rad/mm]) at the first landing."""
    row = at_arrival(contrast(d))
    if row is None:
        return (float("nan"),) * 3
    return row["finger_density_q"][1], row["empty_area"], 1e-3 * row["k_mean"]


def after_landing(d):
    """The median fallen density and the empty share when FALLEN of the grains have fallen."""
    rows = at_fallen_fraction(contrast(d), (FALLEN,))
    return (rows[0]["finger_density_q"][1], rows[0]["empty_area"]) if rows else (float("nan"),) * 2


def stage_density(d):
    """The fallen grains' median density (of the packing's), averaged over the frames whose fallen
    fraction lies in STAGE; NaN if the run does not reach its end."""
    c = contrast(d)
    f = np.asarray(c["fallen_fraction"])
    if not f.size or f.max() < STAGE[1]:
        return float("nan")
    k = np.flatnonzero((f >= STAGE[0]) & (f <= STAGE[1]))
    return float(np.mean([c["finger_density_q"][i][1] for i in k])) if k.size else float("nan")


def pair_b(d, kind, m, which):
    a = pair_analysis(d, kind=kind, m=m, bootstrap=0)
    if which == "fit":
        return a["fits"][a["kind"]].get("b")
    return a["intermediate"][a["kind"]].get("b")


OBS = [
    ("t_floor (s)", lambda d: floor_and_com(d)[0]),
    ("COM drop at 40 ms (d)", lambda d: floor_and_com(d)[1]),
    ("b, mean distance, 2 rows (600 of 180 000 scaled)", lambda d: pair_b(d, "mean", None, "fit")),
    ("b, mean distance, 600 grains", lambda d: pair_b(d, "mean", 600, "fit")),
    ("b, pair vector, 600 grains, intermediate", lambda d: pair_b(d, "vector", 600, "intermediate")),
    ("excess r at 0.1 cm drop (cm)", lambda d: 100 * excess_at(d)[0]),
    ("excess r at 0.2 cm drop (cm)", lambda d: 100 * excess_at(d)[1]),
    ("fallen density at landing, median (of the packing's)", lambda d: landing(d)[0]),
    ("empty share of the gap at landing", lambda d: landing(d)[1]),
    ("density wave number at landing, k_mean (rad/mm)", lambda d: landing(d)[2]),
    (f"fallen density at {100 * FALLEN:g} % fallen, median", lambda d: after_landing(d)[0]),
    (f"empty share of the gap at {100 * FALLEN:g} % fallen", lambda d: after_landing(d)[1]),
    (f"fallen density over {100 * STAGE[0]:g}-{100 * STAGE[1]:g} % fallen, mean of the medians", stage_density),
]


def p_value(r, v):
    """Two-sided p of the difference of the variant's mean from the reference's under the
    pooled two-sample t test (equal spreads; a one-seed variant takes the reference's spread,
    n_r - 1 degrees of freedom): the chance that two sets of seeds of one setting differ this
    much. NaN without a spread."""
    from scipy.stats import t as student

    if r["n"] < 2 or v["n"] < 1 or math.isnan(v["mean"]):
        return float("nan")
    dof = r["n"] + v["n"] - 2
    var = ((r["n"] - 1) * r["std"] ** 2 + (v["n"] - 1) * (v["std"] ** 2 if v["n"] > 1 else 0.0)) / dof
    se = math.sqrt(var * (1 / r["n"] + 1 / v["n"]))
    if se == 0:
        return 0.0 if v["mean"] != r["mean"] else 1.0
    return float(2 * student.sf(abs(v["mean"] - r["mean"]) / se, dof))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--variant", nargs="+", action="append", required=True, metavar=("LABEL", "RUN"),
                    help="a label and the run directories of its seeds (repeat; the first is the reference)")
    ap.add_argument("--json", help="write the per-run values and the table to this file")
    ap.add_argument("--prior", action="append", default=[], metavar="JSON",
                    help="an earlier --json of this script: the values of runs whose snapshots are gone (repeat)")
    a = ap.parse_args()
    prior = {}
    for fn in a.prior:
        with open(fn) as fh:
            for p in json.load(fh):
                for i, d in enumerate(p["runs"]):
                    prior[os.path.normpath(d)] = {k: x[i] for k, x in p["values"].items()}
    for v in a.variant:
        if len(v) < 2:
            ap.error(f"--variant {v[0]}: give the run directories of its seeds after the label")
        for d in v[1:]:
            if not snapshots(d) and os.path.normpath(d) not in prior:
                ap.error(f"--variant {v[0]}: {d} holds no snapshots and no --prior has its values")
    per = []
    for v in a.variant:
        old = [d for d in v[1:] if not snapshots(d)]
        vals = {name: [prior[os.path.normpath(d)].get(name, float("nan")) if d in old else f(d)
                       for d in v[1:]] for name, f in OBS}
        per.append(dict(label=v[0], runs=v[1:], from_prior=old, values=vals,
                        stats={k: seed_spread(x) for k, x in vals.items()}))
        if old:
            print(f"{v[0]}: {len(old)} of {len(v) - 1} runs from --prior: {' '.join(old)}", file=sys.stderr)
    ref = per[0]["stats"]
    def seeds(p):
        k = len(p["from_prior"])
        return f"{len(p['runs'])} seeds" + (f", {k} from --prior" if k else "")

    head = "| observable | " + " | ".join(f"{p['label']} ({seeds(p)}): mean ± std" for p in per) + " |"
    print(head)
    print("|---" * (len(per) + 1) + "|")
    for name, _ in OBS:
        cells = []
        for i, p in enumerate(per):
            s = p["stats"][name]
            c = f"{s['mean']:.4g} ± {s['std']:.2g}" + (f" ({s['n']} of {len(p['runs'])})" if s["n"] < len(p["runs"]) else "")
            if i > 0 and not math.isnan(ref[name]["std"]):
                ok = abs(s["mean"] - ref[name]["mean"]) <= ref[name]["std"]
                pv = p_value(ref[name], s)
                c += (" (within" if ok else " (**outside**") + (f", p {pv:.2g})" if not math.isnan(pv) else ")")
                s["p_value"] = pv
            cells.append(c)
        print(f"| {name} | " + " | ".join(cells) + " |")
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(per, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
