#!/usr/bin/env bash
# Work-precision of the pressure coupling on a scene (default runs/small.opts; SCENE=file to change):
# grain positions at t = T against a reference run (pressure solved every step, rtol 1e-10),
# for solve intervals and KSP tolerances; prints RMS and max position error (in d), wall time,
# the number of pressure solves and CG iterations per solve, and the pressure share of the
# run (-log_view: GritPressure / stage Run). Both ranks; the cached packing is shared by all runs.
#   [SCENE=runs/glycerol-small.opts] [KS="1 2 5 10 20"] [RTOLS="1e-4 1e-6 1e-8 1e-10"] \
#   [CACHE=dir] [EXTRA="options for every run"] [OUT=dir] runs/bench/workprec/run.sh [BUILD_DIR] [T]
# KS/RTOLS: every combination is run (rtol 1e-10 with interval 1 is the reference itself and is
# skipped). The solve interval is capped by -fluid_solve_tau_fraction (grit's default 1), so a
# row may solve more often than asked: the "solves" column says what happened.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd); top=$(cd "$here/../../.." && pwd)
build=${1:-$top/build}; T=${2:-0.02}
scene=${SCENE:-$top/runs/small.opts}
ks=${KS:-1 2 5 10 20}; rtols=${RTOLS:-1e-4 1e-6 1e-8 1e-10}
out=${OUT:-$top/out/bench-workprec-$(basename "$scene" .opts)}; mkdir -p "$out"
cache=(); [ -n "${CACHE:-}" ] && cache=(-init_cache_dir "$CACHE")
read -r -a extra_all <<< "${EXTRA:-}"
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
np=2; [ "$(nproc)" -lt 2 ] && np=1
runit() { # name, extra options; prints wall time, solves, its/solve, pressure share (%)
  local d=$out/$1; shift; rm -rf "$d"
  local t0; t0=$(date +%s.%N)
  mpiexec -n $np "$build/grit" -options_file "$scene" "${cache[@]}" -dem_t_final "$T" -out_dir "$d" -out_interval "$T" \
    -grit_monitor -grit_monitor_every 100000000 -log_view ":$d.csv:ascii_csv" "${extra_all[@]}" "$@" > "$d.log" 2>&1 \
    || { echo "run.sh: $d failed, see $d.log" >&2; tail -5 "$d.log" >&2; exit 1; }
  local t1; t1=$(date +%s.%N)
  /usr/bin/python3 - "$d.log" "$d.csv" "$t0" "$t1" <<'PY'
import sys, re, csv
log, f, t0, t1 = sys.argv[1], sys.argv[2], float(sys.argv[3]), float(sys.argv[4])
m = re.findall(r"(\d+) solves, ([0-9.]+) its/solve", open(log).read())[-1]
tm = {}
for r in csv.reader(open(f)):
    if len(r) > 4 and r[0] == "Run": tm[r[1]] = max(tm.get(r[1], 0.0), float(r[4]))
print(f"{t1 - t0:.2f} {m[0]} {m[1]} {100 * tm.get('GritPressure', 0) / tm['summary']:.1f}")
PY
}
err() { /usr/bin/python3 - "$out/ref" "$out/$1" <<'PY'
import sys, glob, h5py, numpy as np
a = sorted(glob.glob(sys.argv[1] + "/snap_*.h5"))[-1]; b = sorted(glob.glob(sys.argv[2] + "/snap_*.h5"))[-1]
with h5py.File(a) as A, h5py.File(b) as B:
    d = A.attrs["grain_diameter"]; e = np.linalg.norm(A["grains/position"][()] - B["grains/position"][()], axis=1) / d
print(f"{np.sqrt(np.mean(e**2)):.3e} {e.max():.3e}")
PY
}
read -r tref sref iref pref <<< "$(runit ref -fluid_solve_every 1 -pressure_ksp_rtol 1e-10)"
echo "# reference: solve every step, rtol 1e-10: $tref s, $sref solves, $iref its/solve, pressure $pref % (T = $T s, $(basename "$scene")${EXTRA:+, $EXTRA})"
printf "%-12s %-8s %10s %12s %12s %8s %10s %10s\n" solve_every rtol "wall (s)" "rms err (d)" "max err (d)" solves "its/solve" "pres (%)"
# the floor: the reference settings on another decomposition (1x2 instead of 2x1): what the
# dynamics make of round-off-sized differences by time T
read -r t s i p <<< "$(runit floor -fluid_solve_every 1 -pressure_ksp_rtol 1e-10 -da_processors_x 1 -da_processors_y 2)"
printf "%-12s %-8s %10s %12s %12s %8s %10s %10s\n" floor 1e-10 "$t" $(err floor) "$s" "$i" "$p"
for k in $ks; do
  for rt in $rtols; do
    [ "$k" = 1 ] && [ "$rt" = 1e-10 ] && continue
    read -r t s i p <<< "$(runit k$k-rt$rt -fluid_solve_every "$k" -pressure_ksp_rtol "$rt")"
    printf "%-12s %-8s %10s %12s %12s %8s %10s %10s\n" "$k" "$rt" "$t" $(err "k$k-rt$rt") "$s" "$i" "$p"
  done
done
