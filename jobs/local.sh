#!/usr/bin/env bash
# Run a pshell deck on a workstation with mpirun, with the same environment handling as the batch
# scripts jobs/slurm.sbatch and jobs/pbs.sh (docs/jobs.md).
#
#   jobs/local.sh [DECK] [pshell options]
#   jobs/local.sh examples/foo/in.foo -var x 1
#   PSHELL_NPROCS=2 jobs/local.sh in.tiny -log none
#
# Relative deck paths are relative to the current directory (the run happens there).  Without
# arguments, PSHELL_DECK and PSHELL_ARGS are used; without those either, the built-in default scene.
#
# Environment read:
#   PSHELL_VENV      venv to activate               (default: the checkout's .venv, next to this script)
#   NUMBA_CACHE_DIR  numba's on-disk kernel cache   (default: $HOME/.cache/pshell-numba/pyX.Y-numbaZ)
#   PSHELL_WARMUP    once | no                      (default once: compile the kernels in one process first)
#   PSHELL_NPROCS    number of ranks                (default: the number of cores, at most 4)
#   PSHELL_MPIRUN    launcher, word-split; '-n N' is appended (default: mpirun)
#   PSHELL_DECK, PSHELL_ARGS   deck and options when the script gets no arguments
#
# Exits with pshell's exit status (mpirun's).
set -euo pipefail
say() { printf 'pshell job: %s\n' "$*" >&2; }

# --- checkout and venv ----------------------------------------------------------------------------------
checkout=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
PSHELL_VENV=${PSHELL_VENV:-$checkout/.venv}
if [ ! -f "$PSHELL_VENV/bin/activate" ]; then
  say "no venv at '$PSHELL_VENV'; run tools/setup.sh or set PSHELL_VENV=/path/to/venv"
  exit 2
fi
set +u; source "$PSHELL_VENV/bin/activate"; set -u
py="$PSHELL_VENV/bin/python"

# --- threads and numba cache ------------------------------------------------------------------------------
# pshell parallelises with MPI ranks, one per core: numba/OpenMP threads would oversubscribe the cores.
export OMP_NUM_THREADS=1 NUMBA_NUM_THREADS=1
if [ -z "${NUMBA_CACHE_DIR:-}" ]; then
  NUMBA_CACHE_DIR="$HOME/.cache/pshell-numba/$("$py" -c 'import sys, numba; print("py%d.%d-numba%s" % (sys.version_info[:2] + (numba.__version__,)))')"
fi
export NUMBA_CACHE_DIR
mkdir -p "$NUMBA_CACHE_DIR"

# --- deck and pshell options --------------------------------------------------------------------------------
if [ $# -eq 0 ]; then
  set -- ${PSHELL_DECK:+"$PSHELL_DECK"}
  # shellcheck disable=SC2086
  if [ -n "${PSHELL_ARGS:-}" ]; then set -- "$@" $PSHELL_ARGS; fi   # word-split on purpose
fi
if [ $# -gt 0 ] && [ "${1#-}" = "$1" ] && [ ! -f "$1" ]; then
  say "deck '$1' not found (relative to $PWD)"; exit 2
fi

# --- ranks and launcher --------------------------------------------------------------------------------------
if [ -n "${PSHELL_NPROCS:-}" ]; then
  np=$PSHELL_NPROCS
else
  np=$(env -u OMP_NUM_THREADS -u OMP_THREAD_LIMIT nproc 2>/dev/null || echo 2)   # nproc obeys OMP_NUM_THREADS
  if [ "$np" -gt 4 ]; then np=4; fi
fi
# shellcheck disable=SC2206
launcher=(${PSHELL_MPIRUN:-mpirun})
say "local run on $(hostname), ranks $np"
say "venv $PSHELL_VENV; numba cache $NUMBA_CACHE_DIR; cwd $PWD"
say "command: ${launcher[*]} -n $np python -m pshell $*"

# --- warm the kernel cache: compile once, so no two ranks compile (and write the cache) at the same time ---
case "${PSHELL_WARMUP:-once}" in
  once) "$py" -c "import pshell.kernels; pshell.kernels.load_all()" ;;
  no|none|0) ;;
  *) say "PSHELL_WARMUP must be once or no (got '$PSHELL_WARMUP')"; exit 2 ;;
esac

# --- run ------------------------------------------------------------------------------------------------------
rc=0
"${launcher[@]}" -n "$np" "$py" -m pshell "$@" || rc=$?
say "pshell exited with status $rc"
exit "$rc"
