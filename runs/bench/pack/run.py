#!/usr/bin/env python3
"""Benchmark of the two ways to make the settled packing (-init_pack settle | relax) for the
full-size air and water/glycerol scenes (180 000 grains, 2 ranks). One command:

    /usr/bin/python3 runs/bench/pack/run.py [--out DIR] [--np 2] [--strip-np 1] [--settle-time 0.0015] [--scenes air glycerol]

For each scene:
  1. the full 180 000-grain scene with relax, to the end;
  2. the full scene with settle, time-limited (-init_settle_time --settle-time): its steps/s;
  3. a full-height strip (2.5 mm of the 5 cm width, 8700 grains, the full scene's stiffness via
     -grain_pack_height; 1 rank) packed with both methods to the end: steps, simulated time, wall
     time, kinetic energy / threshold, unbalanced force, overlaps, packing fraction, its profile,
     height.
     settle's steps depend on the packing height, not its width (the fall and the decay of the
     column's vibrations), so its full-size wall time is extrapolated as the strip's step count
     over the full scene's steps/s (and the strip's relax step count is compared with the full
     scene's to check the premise). The full scene's settle steps/s is taken from relax's check
     phase (500 steps of settle's own dynamics, scene's time step, on the dense packing; -log_view
     event GritPackCheck), and from the time-limited settle where it ran (the lattice's fall).
Prints a table; writes DIR/results.json. The load (uptime) is printed before and after each run.
"""
import argparse
import json
import os
import re
import resource
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
TOP = os.path.dirname(os.path.dirname(os.path.dirname(HERE)))
sys.path.insert(0, HERE)
from packstats import stats  # noqa: E402

ENV = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1", OMPI_MCA_rmaps_base_oversubscribe="1")
SETTLED = re.compile(r"grit: settled (\d+) grains \((\w+)\) in (\S+) s of simulated time \((\d+) steps, (\S+) s wall\), kinetic energy (\S+) J "
                     r"\(threshold (\S+) J, ratio (\S+)\), unbalanced force / weight (\S+), overlap max (\S+) % d, mean (\S+) % d")
# the packing height of the full scenes' stiffness (-grain_pack_height derived from 180 000 grains over 5 cm)
HPACK = 180000 * 3.141592653589793 / 4 * 140e-6 ** 2 / (0.82 * 0.05)


def load():
    return open("/proc/loadavg").read().split()[0]


def grit(a, name, extra, np):
    out = os.path.join(a.out, name)
    # the scene first: an option given later on the command line overrides the options file
    cmd = ["mpirun", "--oversubscribe", "-n", str(np), os.path.join(TOP, "build", "grit")] + extra + [
        "-init_cache_dir", os.path.join(a.out, "cache"), "-dem_t_final", "0", "-out_every", "1", "-out_dir", out, "-out_overwrite",
        "-grit_monitor", "-grit_monitor_every", "20000", "-init_flip", "0", "-log_view", f":{out}.log_view"]
    l0, t0 = load(), time.time()
    c0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    with open(out + ".log", "w") as log:  # written as it runs: the monitor's lines can be followed
        p = subprocess.run(cmd, env=ENV, stdout=log, stderr=subprocess.STDOUT, text=True)
    p.stdout = open(out + ".log").read()
    wall = time.time() - t0
    c1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (c1.ru_utime + c1.ru_stime - c0.ru_utime - c0.ru_stime) / np  # per rank: about the wall time on an idle machine
    if p.returncode:
        print(p.stdout[-3000:])
        raise SystemExit(f"FAILED: {' '.join(cmd)}")
    m = SETTLED.search(p.stdout)
    keys = ["n", "method", "sim_time_s", "steps", "pack_wall_s", "ke_J", "ke0_J", "ke_ratio", "unbalanced", "ov_max_pct", "ov_mean_pct"]
    r = dict(zip(keys, m.groups()))
    r = {k: (v if k == "method" else float(v)) for k, v in r.items()}
    r.update(name=name, run_wall_s=wall, cpu_per_rank_s=cpu, load_before=l0, load_after=load())
    for line in open(out + ".log_view"):  # the settle dynamics on the dense packing: relax's check phase
        tok = line.split()
        if tok and tok[0] == "GritPackCheck":
            r["check_time_s"] = float(tok[3])
    snap = sorted(f for f in os.listdir(out) if f.startswith("snap_"))[0]
    r["stats"] = stats(os.path.join(out, snap), bins=8)
    print(f"  {name}: {int(r['steps'])} steps, {r['pack_wall_s']:.1f} s wall (load {l0} -> {r['load_after']}), run {wall:.0f} s wall, {cpu:.0f} s CPU per rank, KE/thr {r['ke_ratio']:.3g}, "
          f"phi {r['stats']['phi_bulk']:.4f}, height {1e3 * r['stats']['height_m']:.2f} mm", flush=True)
    return r


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default=os.path.join(TOP, "out", "bench-pack"))
    ap.add_argument("--np", type=int, default=2)
    ap.add_argument("--strip-np", type=int, default=1, help="ranks of the strips (small: 2 ranks wait on each other on a loaded machine)")
    ap.add_argument("--settle-time", type=float, default=0.0015, help="simulated time of the time-limited full-size settle (s)")
    ap.add_argument("--scenes", nargs="+", default=["air", "glycerol"])
    ap.add_argument("--skip-full", action="store_true", help="strips only")
    ap.add_argument("--skip-strips", action="store_true", help="full scenes only")
    ap.add_argument("--skip-full-settle", action="store_true", help="no time-limited full-size settle (its steps/s is the same for both scenes)")
    a = ap.parse_args()
    os.makedirs(a.out, exist_ok=True)
    res = {}
    for sc in a.scenes:
        opts = ["-options_file", os.path.join(TOP, "runs", f"{sc}.opts")]
        strip = opts + ["-cell_width", "0.0025", "-grain_count", "8700", "-grain_pack_height", repr(HPACK), "-init_cache", "0"]
        print(f"{sc}:", flush=True)
        r = {}
        if not a.skip_full:
            r["full_relax"] = grit(a, f"{sc}-full-relax", opts + ["-init_pack", "relax", "-init_cache", "0"], a.np)
            if not a.skip_full_settle:
                r["full_settle_limited"] = grit(a, f"{sc}-full-settle-limited", opts + ["-init_pack", "settle", "-init_cache", "0", "-init_settle_time", repr(a.settle_time)], a.np)
        if not a.skip_strips:
            r["strip_settle"] = grit(a, f"{sc}-strip-settle", strip + ["-init_pack", "settle"], a.strip_np)
            r["strip_relax"] = grit(a, f"{sc}-strip-relax", strip + ["-init_pack", "relax"], a.strip_np)
        if not a.skip_full and not a.skip_strips:
            # settle's cost per step on the dense packing: relax's check phase is settle's dynamics at the scene's step
            sps = 500 / r["full_relax"]["check_time_s"]
            r["full_settle_extrapolated"] = {"steps_per_s": sps, "steps": r["strip_settle"]["steps"], "wall_s": r["strip_settle"]["steps"] / sps,
                                             "relax_steps_strip_over_full": r["strip_relax"]["steps"] / r["full_relax"]["steps"],
                                             "relax_steps_per_s": r["full_relax"]["steps"] / r["full_relax"]["pack_wall_s"]}
        res[sc] = r
        json.dump(res, open(os.path.join(a.out, "results.json"), "w"), indent=1)
        json.dump(res, open(os.path.join(a.out, "results.json"), "w"), indent=1)
    print("\n| scene | cell | method | steps | sim. time (s) | packing wall (s) [CPU/rank] | KE/threshold | unbalanced F/W | overlap max / mean (% d) | phi bulk | height (mm) | phi profile (bottom to top) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for sc, r in res.items():
        for k, v in r.items():
            if k == "full_settle_extrapolated":
                print(f"| {sc} | 180 000 | settle (extrapolated: strip steps / {v['steps_per_s']:.1f} steps/s of the check phase) | {int(v['steps'])} | | **{v['wall_s']:.0f}** | | | | | | |")
                continue
            s = v["stats"]
            cell = "strip 2.5 mm, 8700" if k.startswith("strip") else "180 000"
            meth = v["method"] + (f" (limited to {a.settle_time} s)" if "limited" in k else "")
            prof = " ".join(f"{x:.3f}" for x in s["phi_profile"])
            print(f"| {sc} | {cell} | {meth} | {int(v['steps'])} | {v['sim_time_s']:.4g} | {v['pack_wall_s']:.1f} [{v['cpu_per_rank_s']:.0f}] | {v['ke_ratio']:.3g} | {v['unbalanced']:.3g} | "
                  f"{s['overlap_max_pct_d']:.3f} / {s['overlap_mean_pct_d']:.4f} | {s['phi_bulk']:.4f} | {1e3 * s['height_m']:.2f} | {prof} |")
    print(f"\nload average at the end: {load()}")


if __name__ == "__main__":
    sys.exit(main())
