#!/usr/bin/env bash
#PBS -N pshell
#PBS -l select=1:ncpus=4:mpiprocs=4
#PBS -l walltime=01:00:00
#PBS -j oe
##PBS -q workq
##PBS -A myproject
# Torque instead of PBS Pro:   #PBS -l nodes=1:ppn=4
#
# Run a pshell deck on all MPI slots of a PBS Pro / Torque job (docs/jobs.md).  Ranks = lines of
# $PBS_NODEFILE (select=NODES:ncpus=C:mpiprocs=M gives NODES*M), unless PSHELL_NPROCS is set.
# Output goes to pshell.o<jobid> in the submit directory (-j oe joins stderr into it).
#
# PBS does not pass your environment or script arguments by default; any of these works:
#   PSHELL_DECK=examples/foo/in.foo PSHELL_ARGS="-var x 1" qsub -V jobs/pbs.sh   # -V: export environment
#   qsub -v PSHELL_DECK=examples/foo/in.foo jobs/pbs.sh
#   qsub -F "examples/foo/in.foo -var x 1" jobs/pbs.sh                           # Torque: arguments
# Arguments, if any, are [DECK] [pshell options] as for python -m pshell; they win over PSHELL_DECK/ARGS.
#
# Environment read:
#   PSHELL_VENV      venv to activate               (default: .venv of the checkout, found next to this
#                    script or in/above $PBS_O_WORKDIR)
#   NUMBA_CACHE_DIR  numba's on-disk kernel cache   (default: $HOME/.cache/pshell-numba/pyX.Y-numbaZ)
#   PSHELL_WARMUP    once | no                      (default once: compile the kernels in one process first)
#   PSHELL_NPROCS    number of ranks                (default: wc -l < $PBS_NODEFILE)
#   PSHELL_MPIRUN    launcher, word-split; '-n N' is appended (default: mpirun -machinefile $PBS_NODEFILE)
#   PSHELL_DECK, PSHELL_ARGS   deck and options when the script gets no arguments
#
# Continuing a run in a chained job (the second starts only if the first exits 0):
#   jid=$(PSHELL_DECK=in.first qsub -V jobs/pbs.sh)            # deck ends with: write_restart run.restart
#   PSHELL_DECK=in.next qsub -V -W depend=afterok:$jid jobs/pbs.sh   # starts with: read_restart run.restart
#
# The script exits with pshell's exit status (the launcher's), so afterok chains see failures.

# --- modules: load the MPI and parallel HDF5 that mpi4py and h5py were built against -------------------
# module purge
# module load openmpi/4.1.5          # or: mpich/4.1, intel-mpi/2021.9
# module load hdf5-mpi/1.14.3        # or: hdf5/1.14.3-openmpi
set -euo pipefail
say() { printf 'pshell job: %s\n' "$*" >&2; }
here=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." 2>/dev/null && pwd) || here=
cd "${PBS_O_WORKDIR:-$PWD}"

# --- checkout and venv ----------------------------------------------------------------------------------
# PBS runs a copy of this script from its spool directory: look next to it, then in/above the submit dir.
checkout=
for d in "$here" "$PWD" "$(dirname "$PWD")"; do
  if [ -n "$d" ] && [ -f "$d/pshell/cli.py" ]; then checkout=$d; break; fi
done
PSHELL_VENV=${PSHELL_VENV:-${checkout:+$checkout/.venv}}
if [ -z "$PSHELL_VENV" ] || [ ! -f "$PSHELL_VENV/bin/activate" ]; then
  say "no venv found (PSHELL_VENV='${PSHELL_VENV}'); pass PSHELL_VENV with qsub -v, or submit from the checkout"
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
elif [ -n "${PBS_NODEFILE:-}" ] && [ -s "$PBS_NODEFILE" ]; then
  np=$(wc -l < "$PBS_NODEFILE")
else
  say "no \$PBS_NODEFILE (not inside a PBS job?) and no PSHELL_NPROCS"; exit 2
fi
if [ -n "${PSHELL_MPIRUN:-}" ]; then
  # shellcheck disable=SC2206
  launcher=($PSHELL_MPIRUN)
else
  launcher=(mpirun ${PBS_NODEFILE:+-machinefile "$PBS_NODEFILE"})
fi
# Some launchers (Open MPI's) do not forward the environment to other nodes: pass what pshell needs.
run_env=(env OMP_NUM_THREADS=1 NUMBA_NUM_THREADS=1 NUMBA_CACHE_DIR="$NUMBA_CACHE_DIR" PATH="$PATH"
         VIRTUAL_ENV="$PSHELL_VENV" ${LD_LIBRARY_PATH:+LD_LIBRARY_PATH="$LD_LIBRARY_PATH"})
nnodes=$( { [ -n "${PBS_NODEFILE:-}" ] && sort -u "$PBS_NODEFILE" | wc -l; } || echo '?')
say "job ${PBS_JOBID:-?} on $nnodes node(s), ranks $np"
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
"${launcher[@]}" -n "$np" "${run_env[@]}" "$py" -m pshell "$@" || rc=$?
say "pshell exited with status $rc"
exit "$rc"
