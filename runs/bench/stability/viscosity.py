#!/usr/bin/env python3
"""Stability stress test of the Darcy coupling over the viscosity (issue 11; docs/performance.md).

    /usr/bin/python3 runs/bench/stability/viscosity.py [--grit build/grit] [--ranks 2] [--T 0.005]

For every viscosity 1e-6 ... 1e4 Pa s (one value per decade) and each scene (runs/glycerol-small.opts,
runs/small.opts) the scene runs with its own contact time step to the simulated time T. A run is
stable when it reaches T (the guards stop a run that is not: NaN, grains outside, overlaps).

The packing's fall speed v (of its volume-weighted centre of mass, over [T/2, T]) is held against the
Darcy plug: a rigid layer spanning the width in a closed cell falls at U = kappa (rho_m - rho_f) g
rho_s / mu after relaxing on tau = rho_e kappa rho_s / mu (docs/model.md). The layer is not uniform,
and for flow across it the effective permeability lies between the harmonic and the arithmetic mean
of kappa over its nodes (Wiener bounds); with the mean over [T/2, T] of the relaxation U (1 -
exp(-t/tau)) this gives [lo, hi]. That is the rigid plug's; the packing is not rigid (its lower
edge, on partly covered nodes whose kappa rs is up to 40 x the bulk's, starts the instability
and falls faster than the bulk), so the verdict's upper bound is the deformable packing's hi_g,
each grain at most at the Darcy speed of the medium at it (grain_bound; the same Wiener-type
arithmetic bound, over the grains, edges included); whether v is within the rigid plug's bounds
is shown too. The verdict allows for the unloading of the contacts (the
settled packing was compressed by its weight; once the fluid carries the weight it expands). The
expansion moves the centre of mass by at most half the sum of the contact overlaps along the
vertical per column, dL/2, so by dL / T over [T/2, T]; and no faster than the Darcy flux the
contact stress (at most the weight) can drive, the bound hi_g itself. The allowance is the
smaller of the two. A second verdict also allows three standard errors of the mean velocity
(the grains' velocity fluctuations / sqrt(N)): that bound is loose (the speed is measured from
displacements over T/2, which average the contact vibrations out), so it is shown, not relied on.
The exit status is that of stability: 0 when every run reached T. With plate friction (glycerol-small) the plates may hold the packing back:
there v must lie in [-allowance, hi + allowance]. The table gives the speeds, the bounds, the drag
time against the time step, the solves done implicitly and the wall time of each run, and, shown
but not in the verdict, the bulk's fall speed (the grains between the 10 % and 90 % height
quantiles) and the largest deviation of a tenth of the packing by height from the centre of mass:
a plug falls alike at every height, and internal motion (Darcy-limited too) that the centre of
mass averages out shows there.
"""
import argparse
import glob
import json
import math
import os
import re
import shutil
import subprocess
import sys
import time

import h5py
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
TOP = os.path.dirname(os.path.dirname(os.path.dirname(HERE)))
ISSUE_RANGE = (1e-5, 1e3)  # Pa s: the viscosities issue 11 asks to be stable and within Darcy
ENV = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1", OMPI_MCA_rmaps_base_oversubscribe="1")


def opts_of(path):
    d = {}
    for line in open(path):
        line = line.split("#")[0].split()
        if line and line[0].startswith("-"):
            d[line[0]] = line[1] if len(line) > 1 else "true"
    return d


def bounds(snap0, o, mu, T):
    """the Darcy plug's mean fall speed over [T/2, T] between the Wiener bounds of kappa"""
    with h5py.File(snap0, "r") as f:
        rs = f["fields/solid_fraction"][()].ravel()
        kmu = f["fields/permeability_over_mu"][()].ravel()
    rsmin, rsmax = 0.15, 0.9
    rho_m = float(o.get("-grain_density", 2500))
    rho_f = float(o.get("-fluid_density", 0))
    g = 9.81
    inp = rs > 0.5 * (rs.max())  # nodes inside the packing (its edges hold partial coverage)
    rsc = np.clip(rs[inp], rsmin, rsmax)
    kappa = kmu[inp] * mu
    rs_mean = rsc.mean()
    phi = 1 - rsc.mean()
    rho_e = rho_m + (rho_f * phi / rs_mean if "-fluid_added_mass" in o else 0)
    out = []
    for k in (1 / np.mean(1 / kappa), np.mean(kappa)):
        U = k * (rho_m - rho_f) * g * rs_mean / mu
        tau = rho_e * k * rs_mean / mu
        x = T / tau
        # mean of 1 - exp(-t/tau) over [T/2, T]
        m = 1 - (2 / x) * (math.exp(-x / 2) - math.exp(-x)) if x < 700 else 1.0
        out.append((U * m, tau))
    (lo, tau_lo), (hi, tau_hi) = out
    return lo, hi, tau_lo, tau_hi


def grain_bound(snap0, o, mu, T):
    """the upper bound for a packing that may deform: each grain falls at most at the Darcy speed of
    the medium at it, U_i = kappa_i (rho_m - rho_f) g rs_i / mu with kappa and rs interpolated to the
    grain as the forces read them (rs clamped to rs_min), relaxed on its own tau_i; the volume-weighted
    mean over the grains (the arithmetic, Wiener-type bound with the packing's edges, which the
    rigid plug's node bound leaves out: the partly covered nodes at the free lower edge have up to
    40 x the bulk's kappa rs)"""
    with h5py.File(snap0, "r") as f:
        rs = f["fields/solid_fraction"][()]
        kmu = f["fields/permeability_over_mu"][()]
        x = f["grains/position"][()]
        w = f["grains/radius"][()].ravel() ** 2
        W, H = f.attrs["cell_width"], f.attrs["cell_height"]
    My, Mx = rs.shape
    fx, fy = x[:, 0] / (W / (Mx - 1)), x[:, 1] / (H / (My - 1))
    i, j = np.clip(fx.astype(int), 0, Mx - 2), np.clip(fy.astype(int), 0, My - 2)
    tx, ty = fx - i, fy - j

    def at(F):
        return (1 - tx) * (1 - ty) * F[j, i] + tx * (1 - ty) * F[j, i + 1] + (1 - tx) * ty * F[j + 1, i] + tx * ty * F[j + 1, i + 1]
    rsg, kappa = np.maximum(at(rs), 0.15), at(kmu) * mu
    rho_m, rho_f = float(o.get("-grain_density", 2500)), float(o.get("-fluid_density", 0))
    rho_e = rho_m + (rho_f * (1 - np.minimum(rsg, 0.9)) / rsg if "-fluid_added_mass" in o else 0)
    U, x_ = kappa * (rho_m - rho_f) * 9.81 * rsg / mu, np.minimum(T / (rho_e * kappa * rsg / mu), 700)
    m = 1 - (2 / x_) * (np.exp(-x_ / 2) - np.exp(-x_))  # the mean of 1 - exp(-t/tau) over [T/2, T], as in bounds()
    return float(np.sum(w * U * m) / np.sum(w))


def unloading(snap0):
    """the vertical compression of the packing by its contacts: sum over the contacts of overlap * |n_y|
    per column of grains (the packing's elastic expansion once its weight is carried by the fluid)"""
    from scipy.spatial import cKDTree
    with h5py.File(snap0, "r") as f:
        x = f["grains/position"][()]
        r = f["grains/radius"][()].ravel()
        W = f.attrs["cell_width"]
    pairs = cKDTree(x).query_pairs(2 * r.max(), output_type="ndarray")
    d = x[pairs[:, 0]] - x[pairs[:, 1]]
    dist = np.hypot(d[:, 0], d[:, 1])
    ov = r[pairs[:, 0]] + r[pairs[:, 1]] - dist
    inside = ov > 0
    total = float(np.sum(ov[inside] * np.abs(d[inside, 1]) / dist[inside]))
    return total / (W / (2 * r.mean()))


def fall_speed(run):
    """the volume-weighted centre of mass's speed over [T/2, T] (down positive) and its standard error"""
    snaps = sorted(glob.glob(os.path.join(run, "snap_*.h5")))
    with h5py.File(snaps[1], "r") as a, h5py.File(snaps[-1], "r") as b:
        ya, yb = a["grains/position"][()][:, 1], b["grains/position"][()][:, 1]
        w = a["grains/radius"][()].ravel() ** 2
        ta, tb = a.attrs["time"], b.attrs["time"]
        vb = b["grains/velocity"][()][:, 1]
    v = np.sum(w * (yb - ya)) / np.sum(w) / (tb - ta)
    return -v, vb.std() / math.sqrt(len(vb)), snaps[0]


def bulk_speed(run):
    """the fall speed over [T/2, T] of the grains between the 10 % and 90 % quantiles of the height at
    T/2 (volume-weighted, down positive), and the largest deviation from the centre of mass's speed of
    the mean over any tenth of the packing by height: a plug falls alike at every height, so these
    show internal motion that the centre of mass averages out (shown, not part of the verdict)"""
    snaps = sorted(glob.glob(os.path.join(run, "snap_*.h5")))
    with h5py.File(snaps[1], "r") as a, h5py.File(snaps[-1], "r") as b:
        ya, yb = a["grains/position"][()][:, 1], b["grains/position"][()][:, 1]
        w = a["grains/radius"][()].ravel() ** 2
        v = -(yb - ya) / (b.attrs["time"] - a.attrs["time"])
    q = np.quantile(ya, np.linspace(0, 1, 11))
    band = [np.sum(w[m] * v[m]) / np.sum(w[m]) for m in ((ya >= q[k]) & (ya <= q[k + 1]) for k in range(10))]
    com, inner = np.sum(w * v) / np.sum(w), (ya >= q[1]) & (ya <= q[9])
    return float(np.sum(w[inner] * v[inner]) / np.sum(w[inner])), float(max(abs(x - com) for x in band))


def print_table(rows):
    """the markdown table of the rows (of a run, or of its --json file with --table)"""
    print("\n| scene | mu (Pa s) | tau / dt | implicit solves | stable | fall speed (m/s) | rigid plug [lo, hi] (m/s) | deformable: hi_g (m/s) | allowance: unloading; noise (m/s) | within (unloading) | within (with noise) | within the rigid plug's | bulk (10-90 %); largest band deviation (m/s) | wall (s) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        if r["stable"]:
            print(f"| {os.path.basename(r['scene'])} | {r['mu']:g} | {r['tau'] / r['dt']:.3g} | {r['implicit']} | yes | {r['v']:.3e} | "
                  f"[{r['lo']:.3e}, {r['hi']:.3e}]{' (friction: from 0)' if r['friction'] else ''} | {r['hig']:.3e} | {r['dv']:.1e}; {3 * r['se']:.1e} | {'yes' if r['ok'] else 'NO'} | {'yes' if r['ok_noise'] else 'NO'} | {'yes' if r['rigid'] else 'no'} | {r['vbulk']:.2e}; {r['vband']:.1e} | {r['wall']:.1f} |")
        else:
            print(f"| {os.path.basename(r['scene'])} | {r['mu']:g} | - | - | NO | - | - | - | - | - | - | - | - | {r['wall']:.1f} |")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--grit", default=os.path.join(TOP, "build", "grit"))
    ap.add_argument("--ranks", type=int, default=2)
    ap.add_argument("--T", type=float, default=0.005, help="simulated time of each run (s)")
    ap.add_argument("--work", default="/tmp/grit-viscosity")
    ap.add_argument("--cache", default=None, help="packing cache (default: WORK/cache)")
    ap.add_argument("--scenes", nargs="*", default=["runs/glycerol-small.opts", "runs/small.opts"])
    ap.add_argument("--mus", nargs="*", type=float, default=[10.0 ** e for e in range(-6, 5)])
    ap.add_argument("--json", default=None, help="write the rows to this file")
    ap.add_argument("--table", default=None, help="print the table of the rows of an earlier run's --json file and exit")
    ap.add_argument("--extra", default="", help="more grit options for every run, e.g. \"-fluid_subgrid_drag on\" (after the scene's)")
    a = ap.parse_args()
    if a.table:
        with open(a.table) as f:
            print_table(json.load(f))
        return 0
    cache = a.cache or os.path.join(a.work, "cache")
    rows, ok_all, within_all = [], True, True
    for sc in a.scenes:
        o = opts_of(os.path.join(TOP, sc))
        for mu in a.mus:
            run = os.path.join(a.work, os.path.basename(sc).replace(".opts", ""), f"mu{mu:g}")
            shutil.rmtree(run, ignore_errors=True)
            cmd = (["mpiexec", "-n", str(a.ranks)] if a.ranks > 1 else []) + [a.grit, "-options_file", os.path.join(TOP, sc),
                   "-fluid_viscosity", repr(mu), "-dem_t_final", repr(a.T), "-out_interval", repr(a.T / 2),
                   "-out_dir", run, "-init_cache_dir", cache, "-grit_monitor", "-grit_monitor_every", "1000000"] + a.extra.split()
            t0 = time.time()
            p = subprocess.run(cmd, env=ENV, cwd=TOP, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
            wall = time.time() - t0
            settled = "settled" in p.stdout
            stable = p.returncode == 0 and "grit: done:" in p.stdout
            dt = next((float(l.split("Time step")[1].split()[0]) for l in p.stdout.splitlines() if l.startswith("Time step")), float("nan"))
            row = dict(scene=sc, mu=mu, stable=stable, wall=wall, dt=dt, settled_here=settled)
            if stable:
                v, se, snap0 = fall_speed(run)
                vbulk, vband = bulk_speed(run)
                lo, hi, tau_lo, tau_hi = bounds(snap0, o, mu, a.T)
                hig = grain_bound(snap0, o, mu, a.T)
                unl = unloading(snap0) / a.T
                dv, dvr = min(unl, hig), min(unl, hi)
                friction = float(o.get("-plate_friction", 0)) > 0
                def within(tol):
                    return (-tol <= v <= hig + tol) if friction else (lo - tol <= v <= hig + tol)
                ok, ok_noise = within(dv), within(3 * se + dv)
                imp = re.findall(r"(\d+) solves, [0-9.]+ its/solve, (\d+) implicit", p.stdout)
                row["implicit"] = f"{imp[-1][1]}/{imp[-1][0]}" if imp else "?"
                row.update(v=float(v), vbulk=vbulk, vband=vband, se=float(se), dv=float(dv), lo=float(lo), hi=float(hi), hig=hig, rigid=bool((-dvr <= v <= hi + dvr) if friction else (lo - dvr <= v <= hi + dvr)), tau=float(math.sqrt(tau_lo * tau_hi)), friction=bool(friction), ok=bool(ok), ok_noise=bool(ok_noise))
                within_all &= ok
            else:
                row["log"] = p.stdout[-2000:]
                ok_all = False
            rows.append(row)
            print(json.dumps({k: v for k, v in row.items() if k != "log"}), flush=True)
    print_table(rows)
    if a.json:
        with open(a.json, "w") as f:
            json.dump(rows, f, indent=1)
    print(("all stable" if ok_all else "SOME RUNS WERE NOT STABLE") + "; " + ("all within the Darcy bounds and the unloading" if within_all else "some fall speeds outside the Darcy bounds and the unloading (see the table)"))
    rng = [r for r in rows if ISSUE_RANGE[0] <= r["mu"] <= ISSUE_RANGE[1]]
    if rng:
        print(f"mu in [{ISSUE_RANGE[0]:g}, {ISSUE_RANGE[1]:g}] Pa s (issue 11): {len(rng)} runs, " + ("all stable and within" if all(r["stable"] and r["ok"] for r in rng) else "NOT all stable and within"))
    return 0 if ok_all else 1


if __name__ == "__main__":
    sys.exit(main())
