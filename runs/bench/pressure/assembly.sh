#!/usr/bin/env bash
# The pressure operator's assembly inside the coupled run: written straight into the AIJ arrays
# (-pressure_direct_assembly true, the default) against MatSetValuesStencil per row (false), the
# same matrix bit for bit (test "assembly"). PAIRS alternating pairs of runs of the same scene from
# the same cached packing, a solve every step so that the pressure's share shows; per run the
# -log_view time per call of the pressure events and, for scale, of the contacts. Ratios inside a
# pair (whose order alternates) are what count on a shared machine (docs/performance.md, "The pressure operator's assembly").
#   [SCENE=runs/glycerol.opts EXTRA="-cell_width 0.005 -grain_count 18000" STEPS=1500 PAIRS=3 NP=1 CACHE=dir] \
#     runs/bench/pressure/assembly.sh [BUILD_DIR]
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd); top=$(cd "$here/../../.." && pwd)
build=${1:-$top/build}
scene=${SCENE:-$top/runs/glycerol.opts}
extra=${EXTRA:--cell_width 0.005 -grain_count 18000}
steps=${STEPS:-1500}; pairs=${PAIRS:-3}; np=${NP:-1}
cache=${CACHE:-$top/out/bench-assembly/cache}
out=${OUT:-$top/out/bench-assembly}; mkdir -p "$out"
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 OMPI_MCA_rmaps_base_oversubscribe=1
[ -x "$build/grit" ] || { echo "assembly.sh: $build/grit not found: build first" >&2; exit 2; }
echo "| pair | assembly | GritPresAssemble µs/call | GritPressure µs/call | GritDeposit µs/call | GritFluidForce µs/call | GritContacts µs/step |"
echo "|---|---|---|---|---|---|---|"
for k in $(seq 1 "$pairs"); do
  order="true false"; [ $((k % 2)) -eq 0 ] && order="false true" # which goes first alternates
  for m in $order; do
    d=$out/run-$k-$m; rm -rf "$d"
    # shellcheck disable=SC2086
    mpiexec -n "$np" "$build/grit" -options_file "$scene" $extra -init_cache_dir "$cache" -dem_max_steps "$steps" \
      -fluid_solve_every 1 -out_dir "$d" -out_interval 0 -pressure_direct_assembly "$m" -log_view > "$d.log" 2>&1 \
      || { echo "assembly.sh: run $k ($m) failed, see $d.log" >&2; tail -20 "$d.log" >&2; exit 1; }
    # the events of the Run stage: the ones called about once per step
    awk -v k="$k" -v m="$m" -v s="$steps" '
      $1 ~ /^Grit(PresAssemble|Pressure|Deposit|FluidForce|Contacts)$/ && $2 >= s - 1 { t[$1] = 1e6 * $4 / $2 }
      END { printf "| %s | %s | %.1f | %.1f | %.1f | %.1f | %.1f |\n", k, (m == "true" ? "direct" : "MatSetValuesStencil"),
            t["GritPresAssemble"], t["GritPressure"], t["GritDeposit"], t["GritFluidForce"], t["GritContacts"] }' "$d.log"
  done
done
