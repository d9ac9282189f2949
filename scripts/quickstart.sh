#!/usr/bin/env bash
# Set up, build and run the small default scene on 2 MPI ranks; leaves HDF5 snapshots,
# snapshots.xmf (ParaView) and PNG pictures in out/small/.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
scripts/build.sh
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
mpiexec --oversubscribe -n 2 build/grit -options_file runs/small.opts -out_overwrite "$@"
last=$(ls out/small/snap_*.h5 | tail -1)
first=$(ls out/small/snap_*.h5 | head -1)
PYTHONPATH=python /usr/bin/python3 -m gritpy render "$last" -o out/small/grains.png --mode grey
PYTHONPATH=python /usr/bin/python3 -m gritpy render "$last" -o out/small/layers.png --mode layers
PYTHONPATH=python /usr/bin/python3 -m gritpy panel out/small -o out/small/panel.png --n 6
echo "quickstart: pictures in out/small/{grains,layers,panel}.png; open out/small/snapshots.xmf in ParaView"
