#!/usr/bin/env bash
# runs/thesis/run.sh (ctest thesis_driver): every run's options are valid (check); one run, shrunk
# to a tiny cell through EXTRA, goes through run -> log -> done, and a second "run" of it does
# nothing; status lists it. The same run with seed 7 (NAME+s7) runs with -init_seed 7 in its
# own directory and, stopped at the floor, is logged so; a malformed seed is refused.
set -euo pipefail
GRIT=$1
WORK=$2
TOP=$(cd "$(dirname "$0")/.." && pwd)
rm -rf "$WORK" && mkdir -p "$WORK"
export GRIT OUT="$WORK/out" NP=2
"$TOP/runs/thesis/run.sh" check | tee "$WORK/check.log"
# every run of the list (two variants each), none invalid
test "$(grep -c ' valid$' "$WORK/check.log")" -eq "$("$TOP/runs/thesis/run.sh" list | awk 'NR > 1 && $2 ~ /\.opts$/' | wc -l)"
test "$(grep -c ' valid$' "$WORK/check.log")" -ge 24
if grep -q INVALID "$WORK/check.log"; then exit 1; fi
TINY="-cell_width 0.004 -cell_height 0.006 -grain_count 300 -init_settle_time 0.02 -dem_t_final 0.002 -out_interval 0.001"
EXTRA="$TINY" "$TOP/runs/thesis/run.sh" run visc-0.0182-strip > "$WORK/run.log"
grep -q "grit: done:" "$WORK/run.log"
test -f "$OUT/visc-0.0182-strip/done"
ls "$OUT"/visc-0.0182-strip/snap_*.h5 > /dev/null
grep -P "^visc-0.0182-strip\tend\t.*\treached T_MAX$" "$OUT/runs.tsv"
"$TOP/runs/thesis/run.sh" run visc-0.0182-strip | grep -q "is done"
"$TOP/runs/thesis/run.sh" status | grep -q "visc-0.0182-strip"
EXTRA="$TINY -dem_t_final 0.01 -stop_floor_distance 31.8 -stop_every 100" "$TOP/runs/thesis/run.sh" run visc-0.0182-strip+s7 > "$WORK/run-s7.log"
test -f "$OUT/visc-0.0182-strip+s7/done"
grep -P "^visc-0.0182-strip\+s7\tstart\t.*-init_seed 7" "$OUT/runs.tsv"
# the end is logged as what ended it: here the floor, not "settled" (the tiny packing of seed 7 starts 32.0 d above the floor)
grep -P "^visc-0.0182-strip\+s7\tend\t.*\tat the floor" "$OUT/runs.tsv"
if "$TOP/runs/thesis/run.sh" run visc-0.0182-strip+sx > "$WORK/bad.log" 2>&1; then exit 1; fi
grep -q "the seed after +s must be a non-negative integer" "$WORK/bad.log"
echo "thesis_driver: PASSED"
