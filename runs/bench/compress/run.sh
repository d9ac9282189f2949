#!/usr/bin/env bash
# Compressible pressure (issue #4, docs/compressible.md): work-precision over the fluid step
# (grain steps per TS step) and the TS scheme against a fine reference, and the cost of the
# scene against the same scene with K_T = inf (Poisson solver), side by side in one run.
# Error at t = T: grain positions (RMS and max, in d) and the pressure field (max error /
# pressure range). Both ranks; the cached packing is shared by all runs.
#   [SCENE=runs/air-small.opts] runs/bench/compress/run.sh [BUILD_DIR] [T] [STEPS]
# STEPS (optional) limits the cost comparison to that many grain steps (default: to T).
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd); top=$(cd "$here/../../.." && pwd)
build=${1:-$top/build}; T=${2:-0.002}
scene=${SCENE:-$top/runs/air-small.opts}
out=$top/out/bench-compress-$(basename "$scene" .opts); mkdir -p "$out"
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
np=2; [ "$(nproc)" -lt 2 ] && np=1
runit() { # name, extra options -> wall seconds; log in $out/name.log
  local d=$out/$1; shift; rm -rf "$d"
  local t0=$(date +%s.%N)
  mpiexec -n $np "$build/grit" -options_file "$scene" -dem_t_final "$T" -out_dir "$d" -out_interval "$T" -grit_monitor 0 "$@" > "$d.log" 2>&1
  awk -v a=$t0 -v b=$(date +%s.%N) 'BEGIN{printf "%.2f", b-a}'
}
err() { /usr/bin/python3 - "$out/ref" "$out/$1" <<'PY'
import sys, glob, h5py, numpy as np
a = sorted(glob.glob(sys.argv[1] + "/snap_*.h5"))[-1]; b = sorted(glob.glob(sys.argv[2] + "/snap_*.h5"))[-1]
with h5py.File(a) as A, h5py.File(b) as B:
    d = A.attrs["grain_diameter"]; e = np.linalg.norm(A["grains/position"][()] - B["grains/position"][()], axis=1) / d
    pa, pb = A["fields/pressure"][()], B["fields/pressure"][()]
print(f"{np.sqrt(np.mean(e**2)):.2e} | {e.max():.2e} | {np.abs(pa - pb).max() / np.ptp(pa):.2e}")
PY
}
tight=(-compress_mass_rtol 1e-14 -compress_snes_rtol 1e-12 -compress_ksp_rtol 1e-12)
tref=$(runit ref -fluid_solve_every 1 -compress_ts_type bdf2 "${tight[@]}")
echo "# $(basename "$scene"), T = $T s; reference: BDF2, TS step = grain step, Newton/GMRES to 1e-12: $tref s"
echo "| scheme | solver | fluid step (grain steps) | wall (s) | RMS error (d) | max error (d) | pressure error / range |"
echo "|---|---|---|---|---|---|---|"
row() { # label scheme solver-label k options...
  local name=$1 sch=$2 sl=$3 k=$4; shift 4
  local t=$(runit $name -fluid_solve_every $k "$@")
  echo "| $sch | $sl | $k | $t | $(err $name) |"
}
row floor bdf2 "reference settings, 1x2 ranks" 1 -compress_ts_type bdf2 "${tight[@]}" -da_processors_x 1 -da_processors_y 2
for k in 1 2 5 10 20 50; do row bdf-k$k bdf2 newton $k -compress_ts_type bdf2; done
for k in 10 50; do row bdf-ko-k$k bdf2 "ksponly, PC lagged 5" $k -compress_ts_type bdf2 -compress_snes_type ksponly -compress_snes_lag_preconditioner 5 -compress_snes_lag_preconditioner_persists; done
for k in 1 10 50; do row cn-k$k cn newton $k -compress_ts_type cn; done
for k in 10 50; do row ark-k$k "arkimex l2" newton $k -compress_ts_type arkimex -compress_ts_arkimex_type l2; done
for k in 10 50; do row be-k$k beuler newton $k -compress_ts_type beuler; done
