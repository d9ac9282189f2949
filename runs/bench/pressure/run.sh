#!/usr/bin/env bash
# Darcy pressure solver benchmark (docs/pressure.md), in the form of shared/bench/baselines.md:
# Carman-Kozeny coefficient with RT fingers (c varies ~150x) on the real grid (145 x 225 nodes,
# spacing ~ 2.5 d) and 4x / 16x more nodes (289 x 449, 577 x 897; (n-1) halves so geometric MG
# works), preconditioners GAMG, geometric MG (Galerkin) and hypre BoomerAMG, 1 and 2 ranks.
# Each number is the median of REPS repetitions inside one run; times also in work units
# (WU = one MatMult on the same grid, measured in the same run).
#   runs/bench/pressure/run.sh [BUILD_DIR] [REPS]
# Output: a table on stdout; raw lines and logs in out/bench-pressure/.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
top=$(cd "$here/../../.." && pwd)
build=${1:-$top/build}
reps=${2:-5}
exe=$build/runs/bench/pressure/bench_pressure
out=$top/out/bench-pressure
mkdir -p "$out"
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
[ -x "$exe" ] || { echo "run.sh: $exe not found: build first (cmake --build build)" >&2; exit 2; }
# The machine is shared (other work shows only in /proc/stat): before each case wait, up to
# 120 s, for a second in which the CPUs are at least 90 % idle; report a busy start.
busy() { # percent of CPU time not idle over 1 s, system-wide
  local a b
  read -r _ a1 a2 a3 a4 a5 a6 a7 a8 _ < /proc/stat; sleep 1
  read -r _ b1 b2 b3 b4 b5 b6 b7 b8 _ < /proc/stat
  a=$((a1+a2+a3+a4+a5+a6+a7+a8)); b=$((b1+b2+b3+b4+b5+b6+b7+b8))
  echo $(( 100 - 100 * ((b4+b5) - (a4+a5)) / (b - a > 0 ? b - a : 1) ))
}
wait_quiet() {
  local t=0 u
  while u=$(busy); [ "$u" -gt 10 ] && [ $t -lt 120 ]; do t=$((t+1)); done
  [ "$u" -gt 10 ] && echo "run.sh: warning: machine busy ($u %) at the start of $1" >&2
  echo "$u"
}
mpi() { if [ "$1" -eq 1 ]; then shift; "$@"; else n=$1; shift; mpiexec --oversubscribe -n "$n" "$@"; fi; }

# label:options. GAMG re-set-up in PETSc 3.18 keeps the aggregates and prolongators
# (-pc_gamg_reuse_interpolation defaults to true) and only redoes the Galerkin products;
# gamg-full rebuilds everything.
cases=("gamg:-pressure_pc_type gamg"
       "gamg-full:-pressure_pc_type gamg -pressure_pc_gamg_reuse_interpolation false"
       "mg:-pressure_pc_type mg"
       "hypre:-pressure_pc_type hypre")
res=$out/results.txt
: > "$res"
for grid in 145x225 289x449 577x897; do
  mx=${grid%x*}; my=${grid#*x}
  for P in 1 2; do
    for case in "${cases[@]}"; do
      label=${case%%:*}; opts=${case#*:}
      log=$out/$grid-$P-$label.log
      load=$(wait_quiet "$grid $P $label")
      # shellcheck disable=SC2086
      mpi $P "$exe" -bench_mx "$mx" -bench_my "$my" -bench_reps "$reps" $opts -log_view > "$log" 2>&1 \
        || { echo "run.sh: failed, see $log" >&2; tail -20 "$log" >&2; exit 1; }
      sed -n "s/^RESULT/RESULT label=$label busy_before=$load/p" "$log" >> "$res"
    done
  done
done

awk '
function kv(s,   n, a, i, b) { n = split(s, a, " "); for (i = 2; i <= n; i++) { split(a[i], b, "="); v[b[1]] = b[2] } }
function w(t) { return sprintf("%.3f (%.0f)", t, t / v["wu"]) }
BEGIN {
  printf "| grid | ranks | preconditioner | WU = MatMult (ms) | assembly s (WU) | set-up s (WU) | re-set-up s (WU) | cold: its, s (WU) | warm, PC reused: its, s (WU) | warm, PC rebuilt: its, s (WU) |\n"
  printf "|---|---|---|---|---|---|---|---|---|---|\n"
}
/^RESULT/ {
  delete v; kv($0)
  name = v["label"]; if (name == "gamg-full") name = "gamg, full re-set-up"; if (name == "mg") name = "mg, " v["levels"] " levels, Galerkin"; if (name == "hypre") name = "hypre BoomerAMG"
  printf "| %s | %s | %s | %.3f | %s | %s | %s | %s, %s | %s, %s | %s, %s |\n", v["grid"], v["ranks"], name, 1e3 * v["wu"], w(v["assemble"]), w(v["setup"]), w(v["resetup"]), v["cold_its"], w(v["cold"]), v["warmreuse_its"], w(v["warmreuse"]), v["warmrebuild_its"], w(v["warmrebuild"])
}' "$res"
echo "(raw: $res; logs with -log_view: $out/*.log; reps per number: $reps, median)"
