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
exp(-t/tau)) this gives [lo, hi]. The verdict allows for the unloading of the contacts (the
settled packing was compressed by its weight; once the fluid carries the weight it expands). The
expansion moves the centre of mass by at most half the sum of the contact overlaps along the
vertical per column, dL/2, so by dL / T over [T/2, T]; and no faster than the Darcy flux the
contact stress (at most the weight) can drive, the plug speed hi itself. The allowance is the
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


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--grit", default=os.path.join(TOP, "build", "grit"))
    ap.add_argument("--ranks", type=int, default=2)
    ap.add_argument("--T", type=float, default=0.005, help="simulated time of each run (s)")
    ap.add_argument("--work", default="/tmp/grit-viscosity")
    ap.add_argument("--cache", default=None, help="packing cache (default: WORK/cache)")
    ap.add_argument("--scenes", nargs="*", default=["runs/glycerol-small.opts", "runs/small.opts"])
    ap.add_argument("--mus", nargs="*", type=float, default=[10.0 ** e for e in range(-6, 5)])
    ap.add_argument("--json", default=None)
    ap.add_argument("--extra", default="", help="more grit options for every run, e.g. \"-fluid_subgrid_drag on\" (after the scene's)")
    a = ap.parse_args()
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
                dv = min(unloading(snap0) / a.T, hi)
                friction = float(o.get("-plate_friction", 0)) > 0
                def within(tol):
                    return (-tol <= v <= hi + tol) if friction else (lo - tol <= v <= hi + tol)
                ok, ok_noise = within(dv), within(3 * se + dv)
                imp = re.findall(r"(\d+) solves, [0-9.]+ its/solve, (\d+) implicit", p.stdout)
                row["implicit"] = f"{imp[-1][1]}/{imp[-1][0]}" if imp else "?"
                row.update(v=float(v), vbulk=vbulk, vband=vband, se=float(se), dv=float(dv), lo=float(lo), hi=float(hi), tau=float(math.sqrt(tau_lo * tau_hi)), friction=bool(friction), ok=bool(ok), ok_noise=bool(ok_noise))
                within_all &= ok
            else:
                row["log"] = p.stdout[-2000:]
                ok_all = False
            rows.append(row)
            print(json.dumps({k: v for k, v in row.items() if k != "log"}), flush=True)
    print("\n| scene | mu (Pa s) | tau / dt | implicit solves | stable | fall speed (m/s) | Darcy bounds [lo, hi] (m/s) | allowance: unloading; noise (m/s) | within (unloading) | within (with noise) | bulk (10-90 %); largest band deviation (m/s) | wall (s) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        if r["stable"]:
            print(f"| {os.path.basename(r['scene'])} | {r['mu']:g} | {r['tau'] / r['dt']:.3g} | {r['implicit']} | yes | {r['v']:.3e} | "
                  f"[{r['lo']:.3e}, {r['hi']:.3e}]{' (friction: from 0)' if r['friction'] else ''} | {r['dv']:.1e}; {3 * r['se']:.1e} | {'yes' if r['ok'] else 'NO'} | {'yes' if r['ok_noise'] else 'NO'} | {r['vbulk']:.2e}; {r['vband']:.1e} | {r['wall']:.1f} |")
        else:
            print(f"| {os.path.basename(r['scene'])} | {r['mu']:g} | - | - | NO | - | - | - | - | - | - | {r['wall']:.1f} |")
    if a.json:
        with open(a.json, "w") as f:
            json.dump(rows, f, indent=1)
    print(("all stable" if ok_all else "SOME RUNS WERE NOT STABLE") + "; " + ("all within the Darcy bounds and the unloading" if within_all else "some fall speeds outside the Darcy bounds and the unloading (see the table)"))
    return 0 if ok_all else 1


if __name__ == "__main__":
    sys.exit(main())
