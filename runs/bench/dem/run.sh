#!/usr/bin/env bash
# Side-by-side dry DEM benchmark: grit against LAMMPS (Debian 'lammps', binary lmp) on the
# dense case of shared/bench/lammps-gran2d.in: 180 000 and 45 000 grains, 1 and 2 ranks,
# 2000 timed steps after 200 warm-up steps. Prints a table of us per grain-step.
#   runs/bench/dem/run.sh [BUILD_DIR] [REPEATS]
# Needs: scripts/setup.sh --bench (installs lammps). Output and -log_view in out/bench-dem/.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
top=$(cd "$here/../../.." && pwd)
build=${1:-$top/build}
reps=${2:-1}
shared=${GRIT_SHARED:-$top/../shared}
lin=$shared/bench/lammps-gran2d.in
out=$top/out/bench-dem
mkdir -p "$out"
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
command -v lmp >/dev/null || { echo "run.sh: lmp not found: run scripts/setup.sh --bench" >&2; exit 2; }
[ -f "$lin" ] || { echo "run.sh: $lin not found (set GRIT_SHARED)" >&2; exit 2; }
# no --oversubscribe for P <= cores: Open MPI then busy-polls instead of yielding (lower latency)
mpi() { if [ "$1" -eq 1 ]; then shift; "$@"; else n=$1; shift; if [ "$n" -le "$(nproc)" ]; then mpiexec -n "$n" "$@"; else mpiexec --oversubscribe -n "$n" "$@"; fi; fi; }
sizes=${GRIT_BENCH_SIZES:-"180000 45000"}

printf "%-8s %-6s %-4s %12s %12s %8s\n" grains ranks rep "grit us/gs" "lammps us/gs" ratio
declare -A G L   # best (smallest) time over the repeats: these machines are noisy
for N in $sizes; do
  if [ $N -eq 180000 ]; then NX=300; NYC=300; else NX=150; NYC=150; fi
  W=$(awk -v nx=$NX 'BEGIN{printf "%.6f", nx + 0.5}')
  H=$(awk -v ny=$NYC 'BEGIN{printf "%.6f", 2*ny*sqrt(3)/2 + 2}')
  for P in 1 2; do
    for r in $(seq 1 "$reps"); do
      gl=$out/grit-$N-$P-$r.log; ll=$out/lammps-$N-$P-$r.log
      mpi $P "$build/grit" -options_file "$here/gran2d.opts" -grain_count $N -cell_width $W -cell_height $H \
        -da_processors_x $P -da_processors_y 1 -log_view > "$gl" 2>&1
      px=$([ $P -eq 2 ] && echo 2 || echo '*')
      (cd "$out" && mpi $P lmp -in "$lin" -var NX $NX -var NYC $NYC -var a 1.0 -var JLO 0 -var WARM 200 -var NRUN 2000 -var PX "$px" -log none > "$ll" 2>&1)
      g=$(sed -n 's/.*: \([0-9.]*\) us per grain-step.*/\1/p' "$gl")
      lt=$(awk '/^Loop time/{t=$4} END{print t}' "$ll")
      l=$(awk -v t=$lt -v n=$N 'BEGIN{printf "%.4f", 1e6*t/(2000*n)}')
      ratio=$(awk -v a=$g -v b=$l 'BEGIN{printf "%.2f", b/a}')
      printf "%-8s %-6s %-4s %12s %12s %8s\n" $N $P $r $g $l $ratio
      G[$N-$P]=$(awk -v a=${G[$N-$P]:-1e9} -v b=$g 'BEGIN{print (b<a)?b:a}')
      L[$N-$P]=$(awk -v a=${L[$N-$P]:-1e9} -v b=$l 'BEGIN{print (b<a)?b:a}')
    done
  done
  for P in 1 2; do
    printf "%-8s %-6s %-4s %12s %12s %8s\n" $N $P best ${G[$N-$P]} ${L[$N-$P]} $(awk -v a=${G[$N-$P]} -v b=${L[$N-$P]} 'BEGIN{printf "%.2f", b/a}')
  done
  eff=$(awk -v a=${G[$N-1]} -v b=${G[$N-2]} 'BEGIN{printf "%.1f", 100*a/(2*b)}')
  effl=$(awk -v a=${L[$N-1]} -v b=${L[$N-2]} 'BEGIN{printf "%.1f", 100*a/(2*b)}')
  echo "# $N grains: 2-rank parallel efficiency (best times) grit $eff %, LAMMPS $effl %"
done
for P in 1 2; do
  echo "# grit -log_view, stage Run ($(echo $sizes | awk '{print $1}') grains, $P rank(s)): event, calls, max time (s), % of stage time"
  f=$out/grit-$(echo $sizes | awk '{print $1}')-$P-$reps.log
  awk '/Event Stage 2: Run/{on=1} on && /^Grit/{printf "#   %-16s %6s %10s %4s %%\n", $1, $2, $4, $(NF-5)}' "$f"
done
