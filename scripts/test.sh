#!/usr/bin/env bash
# Set up, build and run every test: ctest (C unit/verification tests, 1-, 2- and 3-rank runs)
# and pytest for python/ (run by ctest as the python_analysis test).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh --paraview  # ParaView + Xvfb: the tests open grit's XDMF in ParaView
scripts/build.sh
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
cd build && ctest --output-on-failure "$@"
