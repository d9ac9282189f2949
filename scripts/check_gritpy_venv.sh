#!/usr/bin/env bash
# Install gritpy into a fresh venv of the given Python (packages from PyPI) and run its
# test suite there: the check that 'pip install -e python[test]' works. Needs network.
# Usage: scripts/check_gritpy_venv.sh PYTHON [PIP_REQUIREMENT ...]
#   scripts/check_gritpy_venv.sh python3                      # the newest numpy, h5py, ...
#   scripts/check_gritpy_venv.sh ~/.pyenv/versions/3.9.18/bin/python \
#       numpy==1.24.2 h5py==3.7.0 matplotlib==3.6.3 Pillow==9.4.0   # the lower bounds
# Prints the versions installed; the exit status is pytest's. The venv is removed at the end.
set -euo pipefail
py=${1:?usage: scripts/check_gritpy_venv.sh PYTHON [PIP_REQUIREMENT ...]}
shift
root=$(cd "$(dirname "$0")/.." && pwd)
venv=$(mktemp -d "${TMPDIR:-/tmp}/gritpy-venv.XXXXXX")
trap 'rm -rf "$venv"' EXIT
"$py" -m venv "$venv"
"$venv/bin/python" -m pip install -q -e "$root/python[test]" "$@"
"$venv/bin/python" - <<'EOF'
import sys
from importlib import metadata
vers = {d: metadata.version(d) for d in ("numpy", "h5py", "matplotlib", "Pillow", "pytest", "setuptools", "pip")}
import h5py
print(f"Python {sys.version.split()[0]}: " + ", ".join(f"{k} {v}" for k, v in vers.items())
      + f"; HDF5 {h5py.version.hdf5_version}")
EOF
"$venv/bin/gritpy" --version
cd "$root"
# no PYTHONPATH: the tests must find gritpy through the install
env -u PYTHONPATH "$venv/bin/pytest" -q -p no:cacheprovider python/tests
