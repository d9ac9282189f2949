#!/usr/bin/env bash
# The coupled step's events per call, A/B: PAIRS rounds of runs of one scene from the same cached
# packing, one run per case in each round, the order reversed every other round (the first run of
# a round is often slower on these machines), a pressure solve every step so that the fluid's
# events show. Per run the -log_view time per call of the pressure events, the deposition, the
# fluid forces and, for scale, the contacts. Ratios inside a round are what count on a shared
# machine (docs/performance.md).
#   [SCENE=runs/glycerol.opts EXTRA="-cell_width 0.005 -grain_count 18000" STEPS=1500 PAIRS=3 NP=1 CACHE=dir OUT=dir] \
#     runs/bench/coupled/events.sh "LABEL=BUILD_DIR[:options]" "LABEL=BUILD_DIR[:options]" ...
# e.g. two builds: runs/bench/coupled/events.sh old=/tmp/old/build new=build
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd); top=$(cd "$here/../../.." && pwd)
[ $# -ge 2 ] || { sed -n '2,10p' "$0"; exit 2; }
scene=${SCENE:-$top/runs/glycerol.opts}
extra=${EXTRA:--cell_width 0.005 -grain_count 18000}
steps=${STEPS:-1500}; pairs=${PAIRS:-3}; np=${NP:-1}
cache=${CACHE:-$top/out/bench-coupled/cache}
out=${OUT:-$top/out/bench-coupled}; mkdir -p "$out"
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 OMPI_MCA_rmaps_base_oversubscribe=1
cases=("$@")
for c in "${cases[@]}"; do
  b=${c#*=}; b=${b%%:*}
  [ -x "$b/grit" ] || { echo "events.sh: $b/grit not found (case '$c'): build first" >&2; exit 2; }
done
echo "| round | case | GritPresAssemble µs/call | GritPressure µs/call | GritDeposit µs/call | GritFluidForce µs/call | GritContacts µs/step |"
echo "|---|---|---|---|---|---|---|"
for k in $(seq 1 "$pairs"); do
  order=("${cases[@]}")
  if [ $((k % 2)) -eq 0 ]; then # reversed every other round
    order=(); for ((i = ${#cases[@]} - 1; i >= 0; i--)); do order+=("${cases[$i]}"); done
  fi
  for c in "${order[@]}"; do
    label=${c%%=*}; rest=${c#*=}; b=${rest%%:*}; opts=""
    [ "$rest" != "$b" ] && opts=${rest#*:}
    d=$out/run-$k-$label; rm -rf "$d"
    # shellcheck disable=SC2086
    mpiexec -n "$np" "$b/grit" -options_file "$scene" $extra -init_cache_dir "$cache" -dem_max_steps "$steps" \
      -fluid_solve_every 1 -out_dir "$d" -out_interval 0 $opts -log_view > "$d.log" 2>&1 \
      || { echo "events.sh: round $k ($label) failed, see $d.log" >&2; tail -20 "$d.log" >&2; exit 1; }
    # the events of the Run stage: the ones called about once per step
    awk -v k="$k" -v m="$label" -v s="$steps" '
      $1 ~ /^Grit(PresAssemble|Pressure|Deposit|FluidForce|Contacts)$/ && $2 >= s - 1 { t[$1] = 1e6 * $4 / $2 }
      END { printf "| %s | %s | %.1f | %.1f | %.1f | %.1f | %.1f |\n", k, m,
            t["GritPresAssemble"], t["GritPressure"], t["GritDeposit"], t["GritFluidForce"], t["GritContacts"] }' "$d.log"
  done
done
