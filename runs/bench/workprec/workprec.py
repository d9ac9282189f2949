#!/usr/bin/env python3
"""Work-precision of the Darcy coupling (issue 11; docs/performance.md, "Work-precision").

    /usr/bin/python3 runs/bench/workprec/workprec.py [--scene runs/glycerol-small.opts] [--T 0.01]
        [--configs "K=1,rtol=1e-10" "K=10,rtol=1e-3" "K=50,rtol=1e-3,x" "tol=1e-2,K=200,rtol=1e-3" ...]

Every configuration runs the scene to T on 2 ranks from the same cached packing; the reference is
"K=1,rtol=1e-10" (a solve every step, CG to 1e-10), run first. For each configuration: the wall
time and its ratio to the reference's (both measured in this one invocation, one after the other),
the pressure solves, CG iterations (total and per solve), the RMS and largest grain-position error at
T against the reference (by id, in mean diameters d), the relative error of the packing's
centre-of-mass speed over [T/2, T], and the fluid's share of the run (-log_view: GritPressure,
GritDeposit and GritFluidForce over the Run stage; before -fluid_hold_forces existed the force
interpolation cost the same in every configuration and the share left it out). Configuration keys: K (-fluid_solve_every), rtol
(-pressure_ksp_rtol), tol (-fluid_solve_tol), x (-fluid_extrapolate), explicit / implicit
(-fluid_coupling), reuse (-pressure_reuse_pc), hold (-fluid_hold_forces); anything else is passed through as -key value. The
reference runs again after the configurations; speed-ups are against the mean of its two wall times
(the spread of the two says how much the machine's load moved the clock). A second speed-up is
free of the load: every run makes the same grain steps, so its non-fluid time G is the same, and
with the fluid share f measured within each run (-log_view), time = G / (1 - f): speed-up =
(1 - f) / (1 - f_reference); 1 / (1 - f_reference) is the largest any coupling can give.
"""
import argparse
import glob
import json
import os
import re
import shutil
import subprocess
import sys
import time

import h5py
import numpy as np

from logview import stage_times

HERE = os.path.dirname(os.path.abspath(__file__))
TOP = os.path.dirname(os.path.dirname(os.path.dirname(HERE)))
ENV = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1", OMPI_MCA_rmaps_base_oversubscribe="1")
KEYS = {"K": "-fluid_solve_every", "rtol": "-pressure_ksp_rtol", "tol": "-fluid_solve_tol", "reuse": "-pressure_reuse_pc"}
FLAGS = {"x": ["-fluid_extrapolate"], "hold": ["-fluid_hold_forces"], "explicit": ["-fluid_coupling", "explicit"], "implicit": ["-fluid_coupling", "implicit"]}


def options(cfg):
    out = []
    for item in cfg.split(","):
        if "=" in item:
            k, v = item.split("=", 1)
            out += [KEYS.get(k, "-" + k), v]
        else:
            out += FLAGS[item]
    return out


def run(a, name, cfg):
    d = os.path.join(a.work, name)
    shutil.rmtree(d, ignore_errors=True)
    os.makedirs(d)
    cmd = ["mpiexec", "-n", str(a.ranks), a.grit, "-options_file", os.path.join(TOP, a.scene), "-init_cache_dir", a.cache,
           "-dem_t_final", repr(a.T), "-out_interval", repr(a.T / 2), "-out_dir", d, "-grit_monitor", "-grit_monitor_every", "100000000",
           "-log_view", f":{d}/log.csv:ascii_csv"] + (options(a.extra) if a.extra else []) + options(cfg)
    t0 = time.time()
    p = subprocess.run(cmd, env=ENV, cwd=TOP, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    wall = time.time() - t0
    if p.returncode:
        raise SystemExit(f"{cfg}: failed\n{p.stdout[-3000:]}")
    m = re.findall(r"(\d+) solves, ([0-9.]+) its/solve", p.stdout)[-1]
    tm = stage_times(f"{d}/log.csv")
    return dict(cfg=cfg, dir=d, wall=wall, solves=int(m[0]), its=float(m[1]) * int(m[0]),
                fluid=100 * (tm.get("GritPressure", 0) + tm.get("GritDeposit", 0) + tm.get("GritFluidForce", 0)) / tm["summary"])


def snaps(d):
    return sorted(glob.glob(os.path.join(d, "snap_*.h5")))


def com_speed(d):
    s = snaps(d)
    with h5py.File(s[1]) as A, h5py.File(s[-1]) as B:
        return (B["grains/position"][()][:, 1].mean() - A["grains/position"][()][:, 1].mean()) / (B.attrs["time"] - A.attrs["time"])


def errors(ref, d):
    with h5py.File(snaps(ref)[-1]) as A, h5py.File(snaps(d)[-1]) as B:
        dm = A.attrs["grain_diameter"]
        e = np.linalg.norm(A["grains/position"][()] - B["grains/position"][()], axis=1) / dm
    vr, v = com_speed(ref), com_speed(d)
    return float(np.sqrt(np.mean(e ** 2))), float(e.max()), float(abs(v - vr) / abs(vr)) if vr else float("nan")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--grit", default=os.path.join(TOP, "build", "grit"))
    ap.add_argument("--scene", default="runs/glycerol-small.opts")
    ap.add_argument("--T", type=float, default=0.01)
    ap.add_argument("--ranks", type=int, default=2)
    ap.add_argument("--work", default="/tmp/grit-workprec")
    ap.add_argument("--cache", default=None)
    ap.add_argument("--configs", nargs="*", default=["K=1,rtol=1e-3", "K=10,rtol=1e-3", "K=10,rtol=1e-3,x", "K=50,rtol=1e-3", "K=50,rtol=1e-3,x",
                                                      "tol=1e-3,K=200,rtol=1e-3", "tol=1e-2,K=200,rtol=1e-3", "tol=1e-2,K=200,rtol=1e-3,x"])
    ap.add_argument("--extra", default="", help="options for every run, the reference too (configuration syntax)")
    ap.add_argument("--json", default=None)
    ap.add_argument("--ref", default="K=1,rtol=1e-10", help="the reference configuration (default: a solve every step, rtol 1e-10)")
    a = ap.parse_args()
    a.cache = a.cache or os.path.join(a.work, "cache")
    ref = run(a, "ref", a.ref)
    rows = [ref]
    print(f"# reference `{a.ref}`: {ref['wall']:.1f} s, {ref['solves']} solves, {ref['its'] / ref['solves']:.1f} its/solve, fluid {ref['fluid']:.1f} % of the run; "
          f"{a.scene}{' ' + a.extra if a.extra else ''}, T = {a.T} s, {a.ranks} ranks", flush=True)
    print("| configuration | wall (s) | speed-up | solves | CG its | its/solve | fluid share (%) | RMS error (d) | max error (d) | COM speed error |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for i, cfg in enumerate(a.configs):
        r = run(a, f"c{i}", cfg)
        r["rms"], r["max"], r["com"] = errors(ref["dir"], r["dir"])
        rows.append(r)
        print(f"| `{cfg}` | {r['wall']:.1f} | {ref['wall'] / r['wall']:.2f} | {r['solves']} | {r['its']:.0f} | {r['its'] / r['solves']:.2f} | {r['fluid']:.1f} | "
              f"{r['rms']:.2e} | {r['max']:.2e} | {r['com']:.1e} |", flush=True)
    again = run(a, "ref2", a.ref)
    mean = 0.5 * (ref["wall"] + again["wall"])
    print(f"# reference again: {again['wall']:.1f} s (first {ref['wall']:.1f} s); speed-ups against their mean {mean:.1f} s:")
    print("| configuration | speed-up (mean reference) | speed-up from the fluid shares |")
    print("|---|---|---|")
    for r in rows[1:]:
        r["speedup"] = mean / r["wall"]
        r["speedup_share"] = (100 - r["fluid"]) / (100 - ref["fluid"])
        print(f"| `{r['cfg']}` | {r['speedup']:.2f} | {r['speedup_share']:.2f} |")
    print(f"# the largest speed-up the fluid allows here (no fluid cost at all): {100 / (100 - ref['fluid']):.2f}")
    rows.append(again)
    if a.json:
        with open(a.json, "w") as f:
            json.dump(rows, f, indent=1)


if __name__ == "__main__":
    sys.exit(main())
