#!/usr/bin/env python3
"""Time to solution of the thesis' runs (issue 12 item 5; docs/performance.md).

    /usr/bin/python3 runs/bench/tts/tts.py [--ranks 2] [--steps 3000] [--variant full|strip]
        [--only NAME,NAME] [--extra "OPTIONS"] [--json runs/bench/tts/results-full.json]

For every run of runs/thesis/run.sh at its campaign settings (the scene's options file, plus the
speed-up the campaign uses and says so: mass scaling S = 20 at 4.418 mPa s), this script

  * makes (or reads from the cache) the run's packing and logs its wall time;
  * runs the first --steps steps from it (timing after a third of them, -grit_timing_warmup),
    and reads the time step and the measured steps per second;
  * multiplies the simulated time the thesis' figures need (the table T_NEEDED below: each value
    with where it was measured) by 1/dt, and divides by the measured rate: the wall time of the
    whole run, extrapolated from its first part.

The rate of the first steps is that of a packing at rest. The 0.5 cm water/glycerol strip kept
its rate within the machine's noise over its whole fall to the floor, 2.4e6 steps (800-1000
steps/s in its monitor, docs/performance.md); a scene whose rate falls later in the run is
underestimated here by that factor. Run it on an idle machine: each rate is one run's.
"""
import argparse
import json
import os
import re
import shutil
import subprocess
import sys

TOP = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))
ENV = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1", OMPI_MCA_rmaps_base_oversubscribe="1")
STRIP = ["-cell_width", "0.0125", "-grain_count", "45000"]

# name, options file, the campaign's extra options, simulated time needed (s), what for and where it was measured
T_NEEDED = [
    ("air", "runs/air.opts", "", 1.0,
     "figs 5.1, 5.2 (settled cusps), 6.1: the grains rain through the bubbles until 0.9 s (air strip, measured to 1.0 s)"),
    ("glycerol", "runs/glycerol.opts", "", 20.0,
     "figs 5.1, 6.1 (the fall through the gap; projected from the 0.5 cm strip's floor at 2.2-2.8 s and the mu^0.8 fall time); 60 s for the whole sedimentation (fig. 5.2)"),
    ("bulk-1kPa", "runs/sweep/bulk-1kPa.opts", "", 0.15,
     "figs 6.2, 6.4a: past the thesis' 0.126 s and the lowest layer's landing (strips, measured)"),
    ("bulk-100kPa", "runs/sweep/bulk-100kPa.opts", "", 0.15, "as bulk 1 kPa"),
    ("bulk-inf", "runs/sweep/bulk-inf.opts", "", 0.15, "as bulk 1 kPa"),
    ("visc-0.0182", "runs/sweep/viscosity-0.0182.opts", "", 0.085,
     "figs 6.3-6.5 to the first grain at the floor: 0.069-0.084 s (strips, 3 seeds)"),
    ("visc-0.035", "runs/sweep/viscosity-0.035.opts", "", 0.10, "the floor: 0.083-0.10 s (strips, 3 seeds)"),
    ("visc-0.073", "runs/sweep/viscosity-0.073.opts", "", 0.14, "the floor: 0.122-0.139 s (strips, 3 seeds)"),
    ("visc-0.128", "runs/sweep/viscosity-0.128.opts", "", 0.20, "the floor: 0.199 s (strip, default seed)"),
    ("visc-0.3", "runs/sweep/viscosity-0.3.opts", "", 0.45, "the floor: 0.44-0.45 s (strips, 3 seeds)"),
    ("visc-0.678", "runs/sweep/viscosity-0.678.opts", "", 0.98, "the floor: 0.954-0.977 s (strips, 3 seeds)"),
    ("visc-4.418", "runs/sweep/viscosity-4.418.opts", "-grain_mass_scale 20", 6.5,
     "the floor at S = 20: 6.48 s (strip, default seed); S = 20 is inside the seed spread on the packing (docs/performance.md, mass scaling)"),
]


def run(cmd, log):
    p = subprocess.run(cmd, env=ENV, cwd=TOP, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    with open(log, "w") as f:
        f.write(p.stdout)
    if p.returncode:
        sys.exit(f"{' '.join(cmd)}: failed (exit {p.returncode}); its output in {log}:\n{p.stdout[-3000:]}")
    return p.stdout


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--grit", default=os.path.join(TOP, "build", "grit"))
    ap.add_argument("--ranks", type=int, default=2)
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--variant", choices=("full", "strip"), default="full")
    ap.add_argument("--only", default="", help="comma-separated names of T_NEEDED")
    ap.add_argument("--extra", default="", help="more options for every run (a speed-up not yet a default, e.g. -dem_steps_per_contact 10)")
    ap.add_argument("--cache", default=os.path.join(TOP, "out", "tts", "cache"))
    ap.add_argument("--work", default=os.path.join(TOP, "out", "tts"))
    ap.add_argument("--json", default="")
    a = ap.parse_args()
    only = set(a.only.split(",")) if a.only else None
    mpi = ["mpiexec", "-n", str(a.ranks)] if a.ranks > 1 else []
    rows = []
    for name, scene, extra, tneed, why in T_NEEDED:
        if only and name not in only:
            continue
        d = os.path.join(a.work, a.variant, name)
        shutil.rmtree(d, ignore_errors=True)
        os.makedirs(d)
        common = [a.grit, "-options_file", scene, "-init_cache_dir", a.cache, "-out_interval", "0", "-out_overwrite",
                  "-grit_monitor_every", "100000000"] + (STRIP if a.variant == "strip" else []) + extra.split() + a.extra.split()
        # the packing alone (0 steps), so that its wall time is its own; a cached one is read back
        out = run(mpi + common + ["-out_dir", os.path.join(d, "pack"), "-dem_max_steps", "0"], os.path.join(d, "pack.log"))
        m = re.search(r"settled (\d+) grains \(([^)]*)\) in [^(]*\((\d+) steps, ([0-9.]+) s wall\)", out)
        pack = {"method": m.group(2), "steps": int(m.group(3)), "wall_s": float(m.group(4))} if m else None
        out = run(mpi + common + ["-out_dir", os.path.join(d, "run"), "-dem_max_steps", str(a.steps),
                                        "-grit_timing_warmup", str(a.steps // 3)], os.path.join(d, "run.log"))
        dt = float(re.search(r"Time step ([0-9.eE+-]+) s", out).group(1))
        grains = int(re.search(r"Grains: N (\d+)", out).group(1))
        tm = re.findall(r"timing: ([0-9.]+) s for (\d+) steps after \d+ warm-up steps: ([0-9.]+) us per grain-step", out)
        sec, nst, us = float(tm[-1][0]), int(tm[-1][1]), float(tm[-1][2])
        rate = nst / sec
        steps = tneed / dt
        hours = steps / rate / 3600
        row = dict(name=name, scene=scene, extra=extra, grains=grains, ranks=a.ranks, dt_s=dt, t_needed_s=tneed, why=why,
                   steps=steps, steps_per_s=rate, us_per_grain_step=us, wall_h=hours, packing=pack)
        rows.append(row)
        pk = f"{pack['wall_s']:.0f} s ({pack['method']})" if pack else "cached"
        print(f"{name}: {grains} grains, dt {dt:.3g} s, {rate:.1f} steps/s ({us} us/grain-step), {tneed} s -> {steps:.3g} steps, "
              f"{hours:.2f} h on {a.ranks} ranks; packing {pk}", flush=True)
    print(f"\n{a.variant}, {a.ranks} ranks, the first {a.steps} steps of each run (timed after {a.steps // 3}){', with ' + a.extra if a.extra else ''}:\n")
    print("| run | simulated time needed (s) | dt (s) | steps | steps/s, measured | µs per grain-step | wall time (h) | ≤ 6 h | packing |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        pk = f"{r['packing']['wall_s']:.0f} s" if r["packing"] else "cached"
        print(f"| {r['name']}{' (' + r['extra'] + ')' if r['extra'] else ''} | {r['t_needed_s']} | {r['dt_s']:.3g} | {r['steps']:.3g} | "
              f"{r['steps_per_s']:.0f} | {r['us_per_grain_step']:.4f} | {r['wall_h']:.2f} | {'yes' if r['wall_h'] <= 6 else '**no**'} | {pk} |")
    total = sum(r["wall_h"] for r in rows)
    print(f"\nthe set: {total:.1f} h")
    if a.json:
        with open(a.json + ".tmp", "w") as f:
            json.dump(dict(variant=a.variant, ranks=a.ranks, steps=a.steps, extra=a.extra, runs=rows, total_h=total), f, indent=1)
        os.replace(a.json + ".tmp", a.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
