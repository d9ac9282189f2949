#!/usr/bin/env bash
# Stability stress test of the compressible pressure (issue #4, docs/compressible.md).
#   runs/bench/stability/run.sh [build-dir]   -> runs/bench/stability/results.md
set -euo pipefail
cd "$(dirname "$0")/../../.."
B=${1:-build}
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
"$B/runs/bench/stability/bench_stability" "${@:2}" | tee runs/bench/stability/results.md
