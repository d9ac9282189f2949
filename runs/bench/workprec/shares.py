#!/usr/bin/env python3
"""Where a coupled step goes: the fluid part against the grain step (issue 12 item 4; docs/performance.md).

    /usr/bin/python3 runs/bench/workprec/shares.py [--ranks 2] [--steps 2000] [--cache DIR] \\
        SCENE.opts "LABEL:extra options" ["LABEL:extra options" ...]

Each case runs SCENE from its cached packing for --steps steps (timing after a quarter of them,
-grit_timing_warmup) with -log_view as CSV, and prints the Run stage's time shares: contacts
(with the neighbour lists and ghosts), integration, the fluid forces, the pressure (incompressible
solve or compressible TS step), the deposition; the fluid part (forces, pressure, deposition) in %
of the run and against the rest (the grain step: issue 12 item 4 asks at most 50 %), and the
wall time per grain-step and steps per second of the timed part. Run it on an idle machine: the
shares are measured within each run, the rates are not comparable under load.
"""
import argparse
import os
import re
import shutil
import subprocess
import sys

from logview import stage_times

TOP = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))
ENV = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1", OMPI_MCA_rmaps_base_oversubscribe="1")
GRAIN = ("GritContacts", "GritNeighList", "GritGhostBuild", "GritGhostRefresh", "GritMigrate")
FLUID = ("GritFluidForce", "GritPressure", "GritCStep", "GritDeposit")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("scene")
    ap.add_argument("cases", nargs="+", help="LABEL:options (the options may be empty)")
    ap.add_argument("--grit", default=os.path.join(TOP, "build", "grit"))
    ap.add_argument("--ranks", type=int, default=2)
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--cache", default=os.path.join(TOP, "out", "cache"))
    ap.add_argument("--work", default="/tmp/grit-shares")
    a = ap.parse_args()
    print(f"`{a.scene}`, {a.ranks} rank(s), {a.steps} steps (timed after {a.steps // 4}), -log_view stage Run:\n")
    print("| case | contacts + lists | integrate | fluid forces | pressure | deposit | fluid, % of the run | fluid / the rest | µs/grain-step | steps/s |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for case in a.cases:
        label, _, extra = case.partition(":")
        d = os.path.join(a.work, re.sub(r"[^A-Za-z0-9_.-]", "_", label))
        shutil.rmtree(d, ignore_errors=True)
        os.makedirs(d)
        cmd = (["mpiexec", "-n", str(a.ranks)] if a.ranks > 1 else []) + [
            a.grit, "-options_file", os.path.join(TOP, a.scene), "-dem_max_steps", str(a.steps), "-grit_timing_warmup", str(a.steps // 4),
            "-init_cache_dir", a.cache, "-out_interval", "0", "-out_dir", d, "-grit_monitor_every", "100000000",
            "-log_view", f":{d}/log.csv:ascii_csv"] + extra.split()
        p = subprocess.run(cmd, env=ENV, cwd=TOP, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        if p.returncode:
            sys.exit(f"{label}: failed\n{p.stdout[-3000:]}")
        tm = stage_times(os.path.join(d, "log.csv"))
        run = tm["summary"]
        sh = lambda *ev: 100 * sum(tm[e] for e in ev) / run  # noqa: E731
        pres = sh("GritPressure") if tm["GritPressure"] else sh("GritCStep")
        fluid = sh("GritFluidForce", "GritDeposit") + pres
        us = re.findall(r"([0-9.]+) us per grain-step", p.stdout)
        steps_s = re.findall(r"timing: ([0-9.]+) s for (\d+) steps", p.stdout)
        rate = int(steps_s[-1][1]) / float(steps_s[-1][0]) if steps_s else float("nan")
        print(f"| {label} | {sh(*GRAIN):.1f} % | {sh('GritIntegrate'):.1f} % | {sh('GritFluidForce'):.1f} % | {pres:.1f} % | {sh('GritDeposit'):.1f} % | "
              f"{fluid:.1f} % | **{100 * fluid / (100 - fluid):.0f} %** | {us[-1] if us else '-'} | {rate:.0f} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
