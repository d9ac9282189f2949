#!/usr/bin/env python3
"""Randomised reliability sweep (docs/reliability.md): short grit runs with parameters
drawn, from a seeded generator, inside the documented ranges; each run is checked:
no crash, no lost or duplicated grain (the ids of the last snapshot are 0..N-1 once
each), and every failure a clean, documented refusal (a message from the list below,
a non-zero exit, no signal, no hang).

  /usr/bin/python3 runs/bench/sweep/sweep.py [--grit build/grit] [--runs 50] [--seed 6]
                   [--out out/sweep] [--compressible] [--timeout 300]

--compressible also draws the bulk modulus -fluid_bulk_modulus in 1 kPa .. 1e8 Pa
(log-uniform) or infinity (a quarter of the runs); it needs the compressible solver."""
import argparse
import glob
import math
import os
import random
import re
import shutil
import subprocess
import sys
import time

import h5py
import numpy as np

# refusals grit documents (docs/reliability.md); anything else that exits != 0 is a failure
REFUSALS = ["is out of range", "does not fit in the cell", "grit: GUARD:", "A subdomain is", "Stiffness is zero",
            "needs -fluid_density > 0", "is not writable", "less than one snapshot"]
CRASH = ["Caught signal", "Segmentation", "SEGV", "Aborted", "core dumped", "ORTE_ERROR"]
ENV = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1")


def draw(rng, k, compressible):
    """one parameter set inside the documented ranges"""
    d = rng.uniform(100e-6, 300e-6)
    p = {"ranks": rng.choice([1, 2]),
         "grain_diameter": d, "grain_spread": rng.uniform(0.0, 0.2), "grain_density": rng.uniform(1000, 3000),
         "fluid_model": rng.choice(["darcy", "darcy", "darcy", "none"]),
         "fluid_viscosity": math.exp(rng.uniform(math.log(1e-5), math.log(5e-3))),
         "plate_friction": rng.choice([0.0, rng.uniform(0.1, 0.6)]), "plate_janssen": rng.uniform(0.3, 1.0),
         "cell_width": d * rng.uniform(25, 40), "cell_height": d * rng.uniform(40, 60),
         "grain_count": rng.randint(200, 800)}
    p["fluid_density"] = rng.choice([0.0, rng.uniform(0.0, 0.6) * p["grain_density"]])
    p["fluid_added_mass"] = p["fluid_model"] == "darcy" and p["fluid_density"] > 0 and rng.random() < 0.5
    p["fluid_plate_drag"] = p["fluid_model"] == "darcy" and rng.random() < 0.5
    if compressible and p["fluid_model"] == "darcy":
        p["fluid_bulk_modulus"] = math.inf if rng.random() < 0.25 else math.exp(rng.uniform(math.log(1e3), math.log(1e8)))
    return p


def options(p, out):
    o = ["-cell_width", f"{p['cell_width']:.6g}", "-cell_height", f"{p['cell_height']:.6g}", "-grain_count", str(p["grain_count"]),
         "-grain_diameter", f"{p['grain_diameter']:.6g}", "-grain_spread", f"{p['grain_spread']:.4f}",
         "-grain_density", f"{p['grain_density']:.1f}", "-fluid_density", f"{p['fluid_density']:.1f}",
         "-grain_impact_velocity", "0.3", "-plate_friction", f"{p['plate_friction']:.3f}", "-plate_janssen", f"{p['plate_janssen']:.3f}",
         "-fluid_model", p["fluid_model"], "-init_cache", "0", "-init_settle_time", "0.02",
         "-dem_max_steps", "800", "-dem_t_final", "1", "-out_every", "400", "-out_dir", out, "-options_left"]
    if p["fluid_model"] == "darcy":
        o += ["-fluid_viscosity", f"{p['fluid_viscosity']:.4g}", "-fluid_solve_every", "10"]
        if not ("fluid_bulk_modulus" in p and math.isfinite(p["fluid_bulk_modulus"])):
            o += ["-pressure_ksp_rtol", "1e-6"]  # the Poisson solver's option: unused (an error) with a finite K_T
        if p["fluid_added_mass"]:
            o.append("-fluid_added_mass")
        if p["fluid_plate_drag"]:
            o.append("-fluid_plate_drag")
        if "fluid_bulk_modulus" in p and math.isfinite(p["fluid_bulk_modulus"]):
            o += ["-fluid_bulk_modulus", f"{p['fluid_bulk_modulus']:.4g}"]
    return o


def check(p, proc, out, elapsed):
    """verdict: ok / refused (documented) / FAIL, and a note"""
    text = proc.stdout
    if proc.returncode == 0:
        s = sorted(glob.glob(os.path.join(out, "snap_*.h5")))
        if not s or "grit: done" not in text:
            return "FAIL", "exit 0 without a final snapshot"
        with h5py.File(s[-1], "r") as f:
            ids = np.sort(f["grains/id"][()].ravel())
            steps = int(f.attrs["step"])
        if not np.array_equal(ids, np.arange(p["grain_count"])):
            return "FAIL", f"ids of the last snapshot are not 0..N-1 once each ({len(ids)} rows)"
        ov = re.search(r"maximum overlap reached (\S+) %", text)
        return "ok", f"{steps} steps, max overlap {ov.group(1) if ov else '?'} % d, {elapsed:.1f} s"
    if proc.returncode < 0 or any(c in text for c in CRASH):
        return "FAIL", f"crash (exit {proc.returncode})"
    for r in REFUSALS:
        if r in text:
            line = next((l for l in text.splitlines() if r in l), r)
            return "refused", re.sub(r"^\[\d\]PETSC ERROR: ", "", line)[:160]
    return "FAIL", f"exit {proc.returncode} without a documented message"


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--grit", default="build/grit")
    ap.add_argument("--mpiexec", default="mpiexec")
    ap.add_argument("--runs", type=int, default=50)
    ap.add_argument("--seed", type=int, default=6)
    ap.add_argument("--out", default="out/sweep")
    ap.add_argument("--timeout", type=float, default=300)
    ap.add_argument("--compressible", action="store_true", help="also draw -fluid_bulk_modulus (needs the compressible solver)")
    a = ap.parse_args()
    if a.compressible:
        h = subprocess.run([a.grit, "-help", "-fluid_model", "darcy"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=ENV).stdout
        if "-fluid_bulk_modulus" not in h:
            sys.exit("sweep: --compressible needs a grit with -fluid_bulk_modulus (the compressible solver)")
    rng = random.Random(a.seed)
    shutil.rmtree(a.out, ignore_errors=True)
    rows, counts = [], {"ok": 0, "refused": 0, "FAIL": 0}
    for k in range(a.runs):
        p = draw(rng, k, a.compressible)
        out = os.path.join(a.out, f"run{k:02d}")
        cmd = ([a.mpiexec, "-n", "2"] if p["ranks"] == 2 else []) + [a.grit] + options(p, out)
        t0 = time.time()
        try:
            proc = subprocess.run(cmd, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, timeout=a.timeout)
            verdict, note = check(p, proc, out, time.time() - t0)
        except subprocess.TimeoutExpired:
            verdict, note = "FAIL", f"hang (> {a.timeout:.0f} s)"
        counts[verdict] += 1
        desc = (f"{p['ranks']} | {p['grain_count']} | {1e6 * p['grain_diameter']:.0f} | {p['grain_density']:.0f} | {p['fluid_model']} | "
                f"{p['fluid_viscosity']:.2e} | {p['fluid_density']:.0f} | {'y' if p['fluid_added_mass'] else '-'} | {'y' if p['fluid_plate_drag'] else '-'} | "
                f"{p['plate_friction']:.2f}" + (f" | {p.get('fluid_bulk_modulus', math.inf):.3g}" if a.compressible else ""))
        rows.append(f"| {k} | {desc} | {verdict} | {note} |")
        print(rows[-1], flush=True)
        with open(os.path.join(a.out, f"run{k:02d}.log"), "w") as f:
            f.write(" ".join(cmd) + "\n" + (proc.stdout if verdict != "FAIL" or "hang" not in note else ""))
    head = ("| run | ranks | N | d (um) | rho_m | fluid | mu (Pa s) | rho_f | added mass | plate drag | friction" + (" | K_T (Pa)" if a.compressible else "") + " | verdict | note |\n"
            "|---|---|---|---|---|---|---|---|---|---|---|" + ("---|" if a.compressible else "") + "---|---|")
    summary = f"seed {a.seed}, {a.runs} runs: {counts['ok']} ok, {counts['refused']} refused cleanly, {counts['FAIL']} failed"
    with open(os.path.join(a.out, "results.md"), "w") as f:
        f.write(head + "\n" + "\n".join(rows) + "\n\n" + summary + "\n")
    print(summary)
    return 1 if counts["FAIL"] else 0


if __name__ == "__main__":
    sys.exit(main())
