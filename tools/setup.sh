#!/usr/bin/env bash
# Set up everything pshell needs, skipping what is already there.
#
#   tools/setup.sh            system MPI + parallel HDF5 (Debian, as root), .venv, mpi4py/h5py built
#                             against that MPI, pshell in editable mode with its test extras.
#
# Idempotent: a second call checks and returns in a few seconds.  On a cluster without root, load an
# MPI and a parallel HDF5 module first (see README "Installing on a cluster"); the apt step is then
# skipped because mpicc and the parallel HDF5 pkg-config file are found.
set -euo pipefail
top=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$top"
venv="$top/.venv"
py=${PSHELL_PYTHON:-python3}
say() { printf 'pshell setup [%3d s]: %s\n' "$SECONDS" "$*" >&2; }

# --- 1. system MPI and parallel HDF5 ----------------------------------------------------------------
MPICC=${MPICC:-}
if [ -z "$MPICC" ]; then
  if command -v mpicc.mpich >/dev/null 2>&1; then MPICC=mpicc.mpich; elif command -v mpicc >/dev/null 2>&1; then MPICC=mpicc; fi
fi
HDF5_PC=${HDF5_PKGCONFIG_NAME:-}
have_phdf5() {
  if [ -n "$HDF5_PC" ]; then pkg-config --exists "$HDF5_PC" 2>/dev/null && return 0; fi
  for name in hdf5-mpich hdf5-openmpi hdf5; do
    if pkg-config --exists "$name" 2>/dev/null && pkg-config --cflags "$name" | grep -qE 'mpich|openmpi|mpi'; then
      HDF5_PC=$name; return 0
    fi
  done
  [ -n "${HDF5_DIR:-}" ] && [ -f "$HDF5_DIR/include/H5pubconf.h" ] && grep -q 'define H5_HAVE_PARALLEL 1' "$HDF5_DIR/include/H5pubconf.h"
}
if [ -z "$MPICC" ] || ! command -v pkg-config >/dev/null 2>&1 || ! have_phdf5; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    say "installing MPICH and parallel HDF5 from Debian packages"
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq
    apt-get install -y -qq --no-install-recommends mpich libmpich-dev libhdf5-mpich-dev pkg-config >/dev/null
    MPICC=mpicc.mpich
    have_phdf5 || { say "parallel HDF5 still not found after apt-get"; exit 1; }
  else
    say "no MPI compiler or no parallel HDF5 found, and cannot apt-get (not root or not Debian)."
    say "load an MPI and a parallel HDF5 module, or set MPICC and HDF5_DIR / HDF5_PKGCONFIG_NAME."
    exit 1
  fi
fi

# --- 2. virtual environment ---------------------------------------------------------------------------
if [ ! -x "$venv/bin/python" ]; then
  say "creating $venv"
  if ! "$py" -m venv "$venv" 2>/dev/null; then
    if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
      apt-get install -y -qq --no-install-recommends python3-venv python3-dev >/dev/null
      rm -rf "$venv"; "$py" -m venv "$venv"
    else
      say "'$py -m venv' failed; install the venv module or set PSHELL_PYTHON"; exit 1
    fi
  fi
fi
vpy="$venv/bin/python"
pipq() { "$vpy" -m pip install -q --disable-pip-version-check "$@"; }

# fast path: everything importable, h5py parallel, pshell installed from this checkout
if "$vpy" - "$top" <<'PY' 2>/dev/null
import sys, os
import mpi4py, h5py, numba, gsd.hoomd, pandas, pytest, pytest_mpi, xdist, matplotlib, pshell  # noqa: F401
assert h5py.get_config().mpi
assert os.path.realpath(os.path.dirname(pshell.__file__)) == os.path.realpath(os.path.join(sys.argv[1], "pshell"))
PY
then
  exit 0
fi

# --- 3. build tools, then mpi4py and h5py from source against the system MPI ------------------------------
pipq --upgrade pip "setuptools>=77" wheel
pipq "numpy>=1.22" "numba>=0.59" "cython>=3" pkgconfig
if ! "$vpy" -c "import mpi4py.MPI" 2>/dev/null; then
  say "building mpi4py against $MPICC (2-4 min on 2 cores)"
  MPICC="$MPICC" CFLAGS="-O1 -g0" pipq --no-binary=mpi4py --no-cache-dir "mpi4py>=3.1"
fi
if ! "$vpy" -c "import h5py, sys; sys.exit(0 if h5py.get_config().mpi else 1)" 2>/dev/null; then
  say "building h5py against parallel HDF5 ($HDF5_PC${HDF5_DIR:+ $HDF5_DIR}) (1.5-3 min on 2 cores)"
  "$vpy" -m pip uninstall -y -q h5py 2>/dev/null || true
  CC="$MPICC" HDF5_MPI=ON HDF5_PKGCONFIG_NAME="$HDF5_PC" CFLAGS="-O1 -g0" NPY_NUM_BUILD_JOBS=2 \
    pipq --no-binary=h5py --no-build-isolation --no-cache-dir "h5py>=3.8"
fi

# --- 4. pshell itself (after the source builds, so pip keeps them) -------------------------------------------
say "installing pshell (editable) with its test extras"
pipq -e "$top[test]"
"$vpy" -c "import h5py, sys; sys.exit(0 if h5py.get_config().mpi else 1)" || {
  say "h5py lost its MPI build during the install (a serial wheel replaced it)"; exit 1; }
say "ready: $venv"
