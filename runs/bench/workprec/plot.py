"""Plot a work-precision table written by run.sh: wall time against RMS position error.
  /usr/bin/python3 runs/bench/workprec/plot.py runs/bench/workprec/results-T0.005.txt docs/figures/workprec.png"""
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

rows, ref = [], None
for line in open(sys.argv[1]):
    if line.startswith("# reference"):
        ref = float(line.split(":")[2].split()[0])
    parts = line.split()
    if len(parts) == 5 and parts[0] != "solve_every":
        rows.append((parts[0], parts[1], float(parts[2]), float(parts[3])))
fig, ax = plt.subplots(figsize=(5.5, 4))
for k, rt, t, e in rows:
    if k == "floor":
        ax.axvline(e, color="grey", ls="--", label=f"floor: reference on another decomposition ({e:.1e} d)")
        continue
    ax.plot(e, t, "o", color={"1e-4": "C0", "1e-6": "C1", "1e-8": "C2"}[rt])
    ax.annotate(f"every {k}, rtol {rt}", (e, t), fontsize=7, xytext=(3, 3), textcoords="offset points")
if ref:
    ax.axhline(ref, color="k", lw=0.8, label=f"reference: every step, rtol 1e-10 ({ref:.1f} s)")
ax.set_xscale("log")
ax.set_yscale("log")
ax.set_xlabel("RMS grain position error at T (mean diameters)")
ax.set_ylabel("wall time on 2 ranks (s)")
ax.set_title("small scene: pressure solve interval and tolerance", fontsize=9)
ax.legend(fontsize=7)
fig.tight_layout()
fig.savefig(sys.argv[2], dpi=120)
print("wrote", sys.argv[2])
