#!/usr/bin/env bash
# The thesis' simulation chapters (Niebling 2009, figs 5.1, 5.2, 6.1-6.5): one driver for every run.
#
#   runs/thesis/run.sh list                 the runs, their scene, variant and stop criterion
#   runs/thesis/run.sh run NAME             run (or resume) one run; NAME from the list, +sK for seed K
#   runs/thesis/run.sh all [strip|full]     every run of a variant (default: strip), in the list's order
#   runs/thesis/run.sh figures              gritpy's thesis figures of every finished run, b against mu over the sweep's seeds,
#                                           the bulk sweep's compaction and air against water/glycerol's density contrast
#   runs/thesis/run.sh status               the log: wall time, steps, simulated time, how each run ended
#   runs/thesis/run.sh check                every run's options validated (-grit_check), nothing computed
#
# Variants. "full": the thesis' cell, 5 x 8 cm, 180 000 grains (runs/*.opts, runs/sweep/*.opts).
# "strip": the thesis-height strip, 1.25 cm wide, 45 000 grains: the same height, gap below the
# packing, layer weight per width and bulk modulus (no rescaling of K is needed, unlike cells of
# smaller height), a quarter of the work. Which variant a figure came from is in docs/thesis.md.
#
# Every run ends at an event (-stop_settled: the grains have fallen and come to rest), with
# -dem_t_final as its upper bound; checkpoints every CKPT_MIN minutes (default 30) make it
# resumable: "run NAME" again continues from the newest intact checkpoint. Each start and end
# is logged in OUT/runs.tsv (OUT = out/thesis by default) with its wall time.
#
# Seeds: NAME+sK (e.g. visc-0.073-strip+s2) is the run NAME with -init_seed K (its own packing,
# cached beside the others), for the spread of an observable over seeds (gritpy exponent).
#
# Environment: NP (ranks, default 2), OUT, CKPT_MIN, GRIT (default build/grit), EXTRA (more options
# for every run, e.g. the speed-ups of docs/performance.md).
set -euo pipefail
cd "$(dirname "$0")/../.."
NP=${NP:-2}
OUT=${OUT:-out/thesis}
CKPT_MIN=${CKPT_MIN:-30}
GRIT=${GRIT:-build/grit}
EXTRA=${EXTRA:-}
PY=/usr/bin/python3
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 OMPI_MCA_rmaps_base_oversubscribe=1
# Open MPI 4 binds each mpirun's ranks to cores counted from core 0, so two runs side by side
# (e.g. two NP=1 seeds on the 2 cores) would share core 0 and run at half speed (measured: 445
# against 848 steps/s each, docs/performance.md). Unbound, the kernel spreads them. Only for
# NP=1: a lone 2-rank run bound was ~10 % faster than unbound (median of 5 pairs, 0.82-1.14).
if [ "$NP" -eq 1 ]; then export OMPI_MCA_hwloc_base_binding_policy=${OMPI_MCA_hwloc_base_binding_policy:-none}; fi

# name | scene | upper bound of the simulated time (s) | what the thesis shows
RUNS=(
  "air|runs/air.opts|1.0|fig. 5.1 (air, fingers and bubbles), 5.2 (cusps), 6.1"
  "glycerol|runs/glycerol.opts|60|fig. 5.1 (water/glycerol, thin dispersing fingers), 5.2 (mixing), 6.1"
  "bulk-1kPa|runs/sweep/bulk-1kPa.opts|1.0|fig. 6.2, 6.4: bubbles in the packing at 1 kPa"
  "bulk-100kPa|runs/sweep/bulk-100kPa.opts|1.0|fig. 6.2, 6.4"
  "bulk-inf|runs/sweep/bulk-inf.opts|1.0|fig. 6.2, 6.4"
  "visc-0.0182|runs/sweep/viscosity-0.0182.opts|1.0|fig. 6.3, 6.4, 6.5 (b = 1.0)"
  "visc-0.035|runs/sweep/viscosity-0.035.opts|1.0|beyond the thesis (its section 7): b on a finer grid of mu"
  "visc-0.073|runs/sweep/viscosity-0.073.opts|1.5|fig. 6.3, 6.4, 6.5 (b = 1.0)"
  "visc-0.128|runs/sweep/viscosity-0.128.opts|2.5|fig. 6.3, 6.4, 6.5 (b 0.5 -> 1.5)"
  "visc-0.3|runs/sweep/viscosity-0.3.opts|4|beyond the thesis (its section 7): b on a finer grid of mu"
  "visc-0.678|runs/sweep/viscosity-0.678.opts|10|fig. 6.3, 6.4, 6.5 (b 0.5 -> 1.5)"
  "visc-4.418|runs/sweep/viscosity-4.418.opts|60|fig. 6.3, 6.4, 6.5 (b 0.5 -> 1.5)"
)
STRIP=(-cell_width 0.0125 -grain_count 45000)
STOP=(-stop_settled 1e-3 -stop_every 1000)

field() { echo "$1" | cut -d'|' -f"$2"; }

lookup() { # NAME[-strip][+sK] -> the RUNS entry
  local base=${1%+s*} r
  base=${base%-strip}
  for r in "${RUNS[@]}"; do
    if [ "$(field "$r" 1)" = "$base" ]; then echo "$r"; return 0; fi
  done
  echo "runs/thesis/run.sh: no run named '$1' (see: runs/thesis/run.sh list)" >&2
  return 1
}

list() {
  printf "%-20s %-36s %-6s %-10s %s\n" NAME SCENE GRAINS "T_MAX (s)" "THESIS"
  local r n
  for r in "${RUNS[@]}"; do
    n=$(field "$r" 1)
    printf "%-20s %-36s %-6s %-10s %s\n" "$n-strip" "$(field "$r" 2) + strip" 45000 "$(field "$r" 3)" "$(field "$r" 4)"
    printf "%-20s %-36s %-6s %-10s %s\n" "$n" "$(field "$r" 2)" 180000 "$(field "$r" 3)" "$(field "$r" 4)"
  done
  echo "every run stops when its grains have fallen and come to rest (-stop_settled 1e-3), at T_MAX at the latest"
  echo "NAME+sK: the same run with seed K (-init_seed K, its own packing); EXTRA=\"-stop_floor_distance 0.05\": stop at the floor (figs 6.4, 6.5)"
}

log() { # name event wall steps t status
  mkdir -p "$OUT"
  [ -f "$OUT/runs.tsv" ] || printf "name\tevent\tdate\twall_s\tsteps\tt_s\tstatus\n" > "$OUT/runs.tsv"
  printf "%s\t%s\t%s\t%s\t%s\t%s\t%s\n" "$1" "$2" "$(date -u +%FT%TZ)" "$3" "$4" "$5" "$6" >> "$OUT/runs.tsv"
}

options_of() { # NAME -> the options of its run (in ARGS)
  local r scene tmax
  r=$(lookup "$1")
  scene=$(field "$r" 2)
  tmax=$(field "$r" 3)
  ARGS=(-options_file "$scene" -out_dir "$OUT/$1" -dem_t_final "$tmax" "${STOP[@]}" -checkpoint_minutes "$CKPT_MIN" -init_cache_dir "$OUT/cache")
  local base=${1%+s*}
  if [ "$base" != "${base%-strip}" ]; then ARGS+=("${STRIP[@]}"); fi
  if [ "$base" != "$1" ]; then
    local seed=${1##*+s}
    [[ "$seed" =~ ^[0-9]+$ ]] || { echo "runs/thesis/run.sh: '$1': the seed after +s must be a non-negative integer" >&2; return 2; }
    ARGS+=(-init_seed "$seed")
  fi
}

check() {
  local r n v bad=0
  for r in "${RUNS[@]}"; do
    for v in "" -strip; do
      n="$(field "$r" 1)$v"
      options_of "$n"
      # into a scratch -out_dir (the later setting wins): a run's own output in OUT/NAME would be
      # refused as "another run's" by the output guard, and the check must not touch it
      if "$GRIT" "${ARGS[@]}" -out_dir "/tmp/grit-thesis-check-$$/$n" -grit_check > "/tmp/grit-thesis-check-$$.log" 2>&1 && grep -q "the scene is valid" "/tmp/grit-thesis-check-$$.log"; then
        echo "runs/thesis: $n valid"
      else
        echo "runs/thesis: $n INVALID:"; tail -20 "/tmp/grit-thesis-check-$$.log"; bad=1
      fi
    done
  done
  rm -rf "/tmp/grit-thesis-check-$$.log" "/tmp/grit-thesis-check-$$"
  return $bad
}

run_one() {
  local name=$1 dir args=() t0 t1 rc=0 last steps t l0 this how
  options_of "$name"
  args=("${ARGS[@]}")
  dir="$OUT/$name"
  if [ -d "$dir/checkpoints" ] && ls "$dir"/checkpoints/ckpt_*.h5 > /dev/null 2>&1; then
    args+=(-grit_restart "$dir/checkpoints")
    echo "runs/thesis: resuming $name from $dir/checkpoints"
  elif [ -f "$dir/done" ]; then
    echo "runs/thesis: $name is done ($dir/done); remove $dir to run it again"
    return 0
  elif [ -d "$dir" ]; then
    args+=(-out_overwrite) # a run that never reached its first checkpoint starts again
  fi
  # shellcheck disable=SC2206
  args+=($EXTRA)
  log "$name" start 0 - - "mpirun -n $NP $GRIT ${args[*]}"
  l0=0 # the log grows over resumes: read only this run's part
  if [ -f "$OUT/$name.log" ]; then l0=$(wc -l < "$OUT/$name.log"); fi
  t0=$(date +%s)
  mpirun -n "$NP" "$GRIT" "${args[@]}" -grit_monitor 2>&1 | tee -a "$OUT/$name.log" || rc=$?
  t1=$(date +%s)
  this=$(tail -n +$((l0 + 1)) "$OUT/$name.log")
  last=$(echo "$this" | grep "grit: done:" | tail -1 || true)
  steps=$(echo "$last" | sed -n 's/.*done: \([0-9]*\) steps.*/\1/p')
  t=$(echo "$last" | sed -n 's/.* t = \([^ ]*\) s;.*/\1/p')
  if [ $rc -eq 0 ] && [ -n "$last" ]; then
    # here-strings, not "echo | grep -q": grep -q leaves at its first match, and under pipefail the
    # SIGPIPE of an echo still writing a long log (a 2.4e6-step run's) made the test false
    if grep -q "grit: stop: the grains have come to rest" <<<"$this"; then how=settled
    elif grep -q "grit: stop: the lowest grain" <<<"$this"; then how="at the floor (-stop_floor_distance)"
    elif grep -q "grit: stop:" <<<"$this"; then how="stopped by a -stop_ criterion"
    else how="reached T_MAX"; fi
    log "$name" end $((t1 - t0)) "$steps" "$t" "$how"
    date -u +%FT%TZ > "$dir/done"
  else
    log "$name" end $((t1 - t0)) "${steps:--}" "${t:--}" "stopped (exit $rc): run it again to resume"
    return $rc
  fi
}

figures() {
  local runs=() d
  for d in "$OUT"/*/; do [ -f "$d/done" ] && runs+=("${d%/}"); done
  [ ${#runs[@]} -gt 0 ] || { echo "runs/thesis: no finished run in $OUT"; return 1; }
  # No frame-spacing option here: with --source civ, gritpy figures picks the
  # CIV frame pair of each time from the grains' velocities itself
  # (--frame-spacing auto is the default; 0.9-3.2 d, issue 16 item 7), prints
  # the spacing used and warns which -out_interval to use if none fits.
  PYTHONPATH=python $PY -m gritpy figures "${runs[@]}" -o "$OUT/figures"
  # beyond the thesis (issue 13.4): the exponent against the viscosity over every seed of the
  # sweep, in the thesis' reading (mean distance) and the pair vector's
  local sweep=()
  for d in "${runs[@]}"; do case "$(basename "$d")" in visc-*) sweep+=("$d") ;; esac; done
  if [ ${#sweep[@]} -gt 0 ]; then
    for k in mean vector; do
      PYTHONPATH=python $PY -m gritpy exponent "${sweep[@]}" --kind "$k" -o "$OUT/figures/exponent_$k.png" --json "$OUT/figures/exponent_$k.json"
    done
  fi
  # fig. 6.2 and 6.4(a): the bulk-modulus sweep side by side (the default seed of each), to the
  # thesis' 0.126 s and beyond: the packing's drop and the dilation of its top by number
  local bulk=()
  for d in "${runs[@]}"; do case "$(basename "$d")" in bulk-*+s*) ;; bulk-*) bulk+=("$d") ;; esac; done
  if [ ${#bulk[@]} -gt 0 ]; then
    PYTHONPATH=python $PY -m gritpy sequence "${bulk[@]}" --t-end 0.14 --times 6 -o "$OUT/figures/sequence_bulk.png"
    PYTHONPATH=python $PY -m gritpy compaction "${bulk[@]}" -o "$OUT/figures/compaction_bulk.png" --json "$OUT/figures/compaction_bulk.json"
    PYTHONPATH=python $PY -m gritpy excess "${bulk[@]}" -o "$OUT/figures/excess_bulk.png" --json "$OUT/figures/excess_bulk.json"
  fi
  # fig. 5.1: the density contrast of fingers and bubbles, air against water/glycerol, compared
  # at equal fallen fractions (the first 0.5-5 % of the grains; the floor pile, 10 d, left out): finished or not, since
  # water/glycerol takes 20-60 s to settle but shows its fingers in the first 2 s
  local v
  for v in "" -strip; do
    if ls "$OUT/air$v"/snap_*.h5 > /dev/null 2>&1 && ls "$OUT/glycerol$v"/snap_*.h5 > /dev/null 2>&1; then
      PYTHONPATH=python $PY -m gritpy contrast "$OUT/air$v" "$OUT/glycerol$v" --labels air water/glycerol --above-floor 10 \
        -o "$OUT/figures/contrast$v.png" --json "$OUT/figures/contrast$v.json"
    fi
  done
}

case "${1:-list}" in
  list) list ;;
  run) [ $# -ge 2 ] || { echo "usage: runs/thesis/run.sh run NAME" >&2; exit 2; }; run_one "$2" ;;
  all)
    v=${2:-strip}
    for r in "${RUNS[@]}"; do
      n=$(field "$r" 1)
      [ "$v" = strip ] && n="$n-strip"
      run_one "$n"
    done ;;
  figures) figures ;;
  check) check ;;
  status) column -t -s $'\t' "$OUT/runs.tsv" 2>/dev/null || echo "no runs logged in $OUT" ;;
  *) sed -n '2,9p' "$0"; exit 2 ;;
esac
