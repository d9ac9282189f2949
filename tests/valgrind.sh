#!/usr/bin/env bash
# valgrind memcheck of a short 2-rank coupled run (fluid, added mass, plate friction, snapshots,
# checkpoints) with the Open MPI/PMIx/hwloc/HDF5 suppressions of tests/valgrind-openmpi.supp.
# Needs scripts/setup.sh --valgrind. About 1-2 minutes. Usage: tests/valgrind.sh [BUILD_DIR]
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
build=${1:-$here/../build}
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
w=$(mktemp -d)
mpiexec -n 2 valgrind --leak-check=full --show-leak-kinds=definite,indirect --errors-for-leak-kinds=definite,indirect \
  --suppressions="$here/valgrind-openmpi.supp" --log-file="$w/vg.%p.log" "$build/grit" \
  -cell_width 0.003 -cell_height 0.004 -grain_count 200 -grain_impact_velocity 0.3 -init_cache 0 -init_settle_time 0.002 \
  -fluid_model darcy -fluid_viscosity 2.26e-3 -fluid_density 1065 -fluid_added_mass -plate_friction 0.3 \
  -dem_max_steps 60 -dem_t_final 1 -out_every 30 -checkpoint_every 30 -out_dir "$w/out" > "$w/run.log" 2>&1
grep -h "ERROR SUMMARY\|definitely lost\|indirectly lost" "$w"/vg.*.log
if grep -h "ERROR SUMMARY" "$w"/vg.*.log | grep -vq "ERROR SUMMARY: 0 errors"; then echo "valgrind: errors, logs in $w" >&2; exit 1; fi
echo "valgrind: clean (logs in $w)"
