#!/usr/bin/env bash
# Pressure solves inside the coupled run, in MatMult work units from PETSc's flop counts
# (deterministic, unlike wall times on the shared machine): the full water/glycerol scene
# from its cached packing, N steps, -log_view as CSV. One row per case:
#   solves, CG its/solve, WU per solve of KSPSolve, of the preconditioner set-up amortised
#   over the solves (GritPresSetUp), of the whole warm solve (GritPresSolve + GritPresSetUp,
#   i.e. with the warm-start residual, null-space projections and the final residual),
#   assembly, and the time shares of GritPressure and of its parts in the Run stage.
# Time WU (in brackets): KSPSolve time / time of one fine-grid MatMult, taken as the run's
# MatMult time per MatMult flop x the flops of one fine MatMult (hypre logs no flops: use these).
# WU = flops of one MatMult on the pressure grid = 2 nnz - N (5-point stencil, no-flux edges).
#   [SCENE=runs/glycerol.opts STEPS=2000 CACHE=dir] runs/bench/pressure/coupled.sh BUILD_DIR label "options" [label "options" ...]
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd); top=$(cd "$here/../../.." && pwd)
build=$1; shift
scene=${SCENE:-$top/runs/glycerol.opts}; steps=${STEPS:-2000}
cache=${CACHE:-$top/build/cache}
out=${OUT:-$top/out/bench-pressure-coupled}; mkdir -p "$out"
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
printf "| case | solves | its/solve | KSPSolve WU/solve | set-up WU/solve (amortised) | warm solve WU/solve (amortised) | assembly WU/solve | pressure %% of Run | KSPSolve s/solve (time WU) | µs/grain-step |\n|---|---|---|---|---|---|---|---|---|---|\n"
while [ $# -ge 2 ]; do
  label=$1; opts=$2; shift 2
  log=$out/$label.log; csv=$out/$label.csv; rm -rf "$out/$label"
  # shellcheck disable=SC2086
  mpiexec -n 2 "$build/grit" -options_file "$scene" -dem_max_steps "$steps" -grit_timing_warmup $((steps / 4)) \
    -init_cache_dir "$cache" -out_dir "$out/$label" -out_interval 100 -grit_monitor_every 100000 \
    -log_view ":$csv:ascii_csv" $opts > "$log" 2>&1 || { echo "coupled.sh: $label failed, see $log" >&2; tail -20 "$log" >&2; exit 1; }
  /usr/bin/python3 - "$log" "$csv" "$label" <<'PY'
import sys, re, csv, collections
log, csvf, label = sys.argv[1:4]
txt = open(log).read()
mx, my = map(int, re.search(r"GritPressure: Darcy pressure, (\d+) x (\d+) nodes", txt).groups())
nnz = 5 * mx * my - 2 * (mx + my); wu = 2 * nnz - mx * my
its = re.findall(r"(\d+) solves, ([0-9.]+) its/solve", txt)[-1]
us = re.findall(r"([0-9.]+) us per grain-step", txt)[-1]
fl = collections.defaultdict(float); tm = collections.defaultdict(float); cnt = {}
for row in csv.reader(open(csvf)):
    if len(row) < 9 or row[0] != "Run": continue
    fl[row[1]] += float(row[8]); tm[row[1]] = max(tm[row[1]], float(row[4])); cnt[row[1]] = int(row[3])
n = cnt["GritPresSolve"]
w = lambda e: fl[e] / n / wu
twu = tm["MatMult"] * wu / fl["MatMult"]  # time of one fine-grid MatMult's worth of MatMult flops
print(f"| {label} | {n} | {its[1]} | {w('KSPSolve'):.1f} | {w('GritPresSetUp'):.1f} | {w('GritPresSolve') + w('GritPresSetUp'):.1f} | {w('GritPresAssemble'):.1f} | {100 * tm['GritPressure'] / tm['summary']:.1f} | {tm['KSPSolve'] / n * 1e3:.2f} ms ({tm['KSPSolve'] / n / twu:.0f}) | {us} |")
PY
done
