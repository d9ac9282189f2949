#!/usr/bin/env bash
# Work-precision of the pressure coupling on a scene (default runs/small.opts; SCENE=file to change):
# grain positions at t = T against a reference run (pressure solved every step, rtol 1e-10),
# for solve intervals and KSP tolerances; prints RMS and max position error (in d) and
# wall time. Both ranks; the cached packing is shared by all runs.
#   [SCENE=runs/glycerol-small.opts] runs/bench/workprec/run.sh [BUILD_DIR] [T]
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd); top=$(cd "$here/../../.." && pwd)
build=${1:-$top/build}; T=${2:-0.02}
scene=${SCENE:-$top/runs/small.opts}
out=$top/out/bench-workprec-$(basename "$scene" .opts); mkdir -p "$out"
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
np=2; [ "$(nproc)" -lt 2 ] && np=1
runit() { # name, extra options
  local d=$out/$1; shift; rm -rf "$d"
  local t0=$(date +%s.%N)
  mpiexec -n $np "$build/grit" -options_file "$scene" -dem_t_final "$T" -out_dir "$d" -out_interval "$T" -grit_monitor 0 "$@" > "$d.log" 2>&1
  awk -v a=$t0 -v b=$(date +%s.%N) 'BEGIN{printf "%.2f", b-a}'
}
tref=$(runit ref -fluid_solve_every 1 -pressure_ksp_rtol 1e-10)
echo "# reference: solve every step, rtol 1e-10: $tref s (T = $T s, $(basename "$scene"))"
printf "%-12s %-8s %10s %12s %12s\n" solve_every rtol "wall (s)" "rms err (d)" "max err (d)"
# the floor: the reference settings on another decomposition (1x2 instead of 2x1): what the
# dynamics make of round-off-sized differences by time T
for k in floor 1 2 5 10 20; do
  for rt in 1e-4 1e-6 1e-8; do
    extra=()
    if [ $k = floor ]; then [ $rt = 1e-4 ] || continue; k1=1; rt=1e-10; extra=(-da_processors_x 1 -da_processors_y 2); else k1=$k; fi
    [ $k != floor ] && [ $k -ne 1 ] && [ $rt != 1e-8 ] && [ $k -ne 10 ] && continue
    t=$(runit k$k-rt$rt -fluid_solve_every $k1 -pressure_ksp_rtol $rt "${extra[@]}")
    e=$(/usr/bin/python3 - "$out/ref" "$out/k$k-rt$rt" <<'PY'
import sys, glob, h5py, numpy as np
a = sorted(glob.glob(sys.argv[1] + "/snap_*.h5"))[-1]; b = sorted(glob.glob(sys.argv[2] + "/snap_*.h5"))[-1]
with h5py.File(a) as A, h5py.File(b) as B:
    d = A.attrs["grain_diameter"]; e = np.linalg.norm(A["grains/position"][()] - B["grains/position"][()], axis=1) / d
print(f"{np.sqrt(np.mean(e**2)):.3e} {e.max():.3e}")
PY
)
    printf "%-12s %-8s %10s %12s %12s\n" $k $rt $t $e
  done
done
