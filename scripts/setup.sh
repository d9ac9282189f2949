#!/usr/bin/env bash
# Install every Debian package grit needs (idempotent; fast when all is present).
# Usage: scripts/setup.sh [--bench] [--paraview] [--valgrind]
#   --bench     also install LAMMPS (side-by-side DEM benchmark)
#   --paraview  also install ParaView + Xvfb (headless check of the XDMF output)
#   --valgrind  also install valgrind (memcheck of a short 2-rank run, docs/reliability.md)
set -euo pipefail
pkgs=(build-essential cmake pkg-config petsc-dev libhdf5-openmpi-dev libmetis-dev
      openmpi-bin libopenmpi-dev python3-petsc4py python3-numpy python3-h5py
      python3-matplotlib python3-scipy python3-pytest python3-pil)
for a in "$@"; do
  case "$a" in
    --bench) pkgs+=(lammps) ;;
    --paraview) pkgs+=(paraview python3-paraview xvfb xauth) ;;
    --valgrind) pkgs+=(valgrind) ;;
    *) echo "setup.sh: unknown argument '$a' (allowed: --bench, --paraview, --valgrind)" >&2; exit 2 ;;
  esac
done
missing=()
for p in "${pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then exit 0; fi
echo "setup.sh: installing ${missing[*]}"
SUDO=""; [ "$(id -u)" -eq 0 ] || SUDO="sudo"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
