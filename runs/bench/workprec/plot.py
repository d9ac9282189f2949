"""Plot a work-precision table written by run.sh: cost against RMS position error.
  /usr/bin/python3 runs/bench/workprec/plot.py RESULTS.txt OUT.png [wall|its] [title]
Cost: wall time (default for the old 5-column tables) or, with 'its' (needs the solves and
its/solve columns of the current run.sh), the total number of CG iterations of the run -
deterministic, unlike wall times on a shared machine (a warm MG iteration is ~10 MatMult
work units on these grids, docs/pressure.md)."""
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

rows, ref = [], None
mode = sys.argv[3] if len(sys.argv) > 3 else "wall"
title = sys.argv[4] if len(sys.argv) > 4 else "pressure solve interval and tolerance"
for line in open(sys.argv[1]):
    parts = line.split()
    if line.startswith("# reference"):
        ref_t = float(line.split(":")[2].split()[0])
        ref_its = None
        if "solves," in line:
            w = line.replace(",", " ").split()
            ref_its = float(w[w.index("solves") - 1]) * float(w[w.index("its/solve") - 1])
        ref = ref_t if mode == "wall" else ref_its
    if len(parts) in (5, 8) and parts[0] != "solve_every" and not line.startswith("#"):
        cost = float(parts[2]) if mode == "wall" else float(parts[5]) * float(parts[6])
        rows.append((parts[0], parts[1], cost, float(parts[3])))
colors = {"1e-2": "C4", "1e-3": "C3", "1e-4": "C0", "1e-6": "C1", "1e-8": "C2", "1e-10": "C5"}
fig, ax = plt.subplots(figsize=(6, 4.5))
seen = set()
for k, rt, t, e in rows:
    if k == "floor":
        if "floor" in seen:
            continue
        seen.add("floor")
        ax.axvline(e, color="grey", ls="--", label=f"floor: reference on another decomposition ({e:.1e} d)")
        continue
    ax.plot(e, max(t, 0.5), "o", color=colors.get(rt, "k"), label=None if rt in seen else f"rtol {rt}")
    seen.add(rt)
    ax.annotate(f"{k}", (e, max(t, 0.5)), fontsize=7, xytext=(3, 3), textcoords="offset points")
if ref:
    ax.axhline(ref, color="k", lw=0.8, label=f"reference: every step, rtol 1e-10 ({ref:.3g})")
ax.set_xscale("log")
ax.set_yscale("log")
ax.set_xlabel("RMS grain position error at T (mean diameters); label = solve interval")
ax.set_ylabel("wall time on 2 ranks (s)" if mode == "wall" else "CG iterations in the run (total)")
ax.set_title(title, fontsize=9)
ax.legend(fontsize=7, loc="lower left")
fig.tight_layout()
fig.savefig(sys.argv[2], dpi=120)
print("wrote", sys.argv[2])
