#!/usr/bin/env bash
# The pressure operator's assembly inside the coupled run: written straight into the AIJ arrays
# (-pressure_direct_assembly true, the default) against MatSetValuesStencil per row (false), the
# same matrix bit for bit (test "assembly"): runs/bench/coupled/events.sh with the two settings,
# alternating pairs of runs of the 0.5 cm glycerol strip with a solve every step
# (docs/performance.md, "The pressure operator's assembly").
#   [SCENE=runs/glycerol.opts EXTRA="-cell_width 0.005 -grain_count 18000" STEPS=1500 PAIRS=3 NP=1 CACHE=dir] \
#     runs/bench/pressure/assembly.sh [BUILD_DIR]
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd); top=$(cd "$here/../../.." && pwd)
build=${1:-$top/build}
export CACHE=${CACHE:-$top/out/bench-assembly/cache} OUT=${OUT:-$top/out/bench-assembly}
exec "$top/runs/bench/coupled/events.sh" "direct=$build:-pressure_direct_assembly true" "MatSetValuesStencil=$build:-pressure_direct_assembly false"
