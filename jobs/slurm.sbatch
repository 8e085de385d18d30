#!/usr/bin/env bash
#SBATCH --job-name=pshell
#SBATCH --ntasks=4
#SBATCH --cpus-per-task=1
#SBATCH --time=01:00:00
#SBATCH --output=pshell-%j.out
##SBATCH --partition=compute
##SBATCH --account=myproject
#
# Run a pshell deck on --ntasks MPI ranks under SLURM (docs/jobs.md).
#
#   sbatch [sbatch options] jobs/slurm.sbatch [DECK] [pshell options]
#   sbatch jobs/slurm.sbatch examples/foo/in.foo -var x 1
#   sbatch --ntasks=64 --time=12:00:00 jobs/slurm.sbatch in.big -log log.big
#
# Submit from the directory the deck's relative paths refer to (the job runs there).  Without
# arguments, PSHELL_DECK and PSHELL_ARGS are used; without those either, the built-in default scene.
#
# Environment read (export before sbatch; SLURM passes your environment to the job by default):
#   PSHELL_VENV      venv to activate               (default: the checkout's .venv)
#   NUMBA_CACHE_DIR  numba's on-disk kernel cache   (default: $HOME/.cache/pshell-numba/pyX.Y-numbaZ)
#   PSHELL_WARMUP    once | node | no               (default once: compile the kernels in one process
#                    before srun; 'node' = one process per node, for a node-local NUMBA_CACHE_DIR)
#   PSHELL_NPROCS    ranks for srun                 (default: srun's own, i.e. --ntasks)
#   PSHELL_LAUNCHER  auto | srun | mpirun           (default auto: plain srun if SLURM_MPI_TYPE or the site's
#                    MpiDefault names an MPI plugin, else srun --mpi=pmi2 if available, else mpirun -n N)
#   PSHELL_DECK, PSHELL_ARGS   deck and options when the script gets no arguments
#
# Continuing a run in a chained job (the second starts only if the first exits 0):
#   jid=$(sbatch --parsable jobs/slurm.sbatch in.first)        # deck ends with: write_restart run.restart
#   sbatch --dependency=afterok:$jid jobs/slurm.sbatch in.next  # deck starts with: read_restart run.restart
#
# The script exits with pshell's exit status (the launcher's), so afterok chains and job accounting see failures.

# --- modules: load the MPI and parallel HDF5 that mpi4py and h5py were built against -------------------
# module purge
# module load openmpi/4.1.5          # or: mpich/4.1, intel-mpi/2021.9, cray-mpich
# module load hdf5-mpi/1.14.3        # or: hdf5/1.14.3-openmpi, cray-hdf5-parallel
set -euo pipefail
say() { printf 'pshell job: %s\n' "$*" >&2; }

# --- checkout and venv ----------------------------------------------------------------------------------
# sbatch runs a copy of this script from SLURM's spool directory, so "next to this script" only works when
# it is run directly (bash jobs/slurm.sbatch ...); otherwise look in the submit directory and its parent.
checkout=
for d in "$(cd "$(dirname "${BASH_SOURCE[0]}")/.." 2>/dev/null && pwd)" "${SLURM_SUBMIT_DIR:-$PWD}" \
         "$(dirname "${SLURM_SUBMIT_DIR:-$PWD}")"; do
  if [ -n "$d" ] && [ -f "$d/pshell/cli.py" ]; then checkout=$d; break; fi
done
PSHELL_VENV=${PSHELL_VENV:-${checkout:+$checkout/.venv}}
if [ -z "$PSHELL_VENV" ] || [ ! -f "$PSHELL_VENV/bin/activate" ]; then
  say "no venv found (PSHELL_VENV='${PSHELL_VENV}'); set PSHELL_VENV=/path/to/venv or submit from the checkout"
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

srun_n=()
if [ -n "${PSHELL_NPROCS:-}" ]; then srun_n=(--ntasks="$PSHELL_NPROCS"); fi

# --- launcher: srun must connect the tasks into one MPI job ---------------------------------------------------
# Under Slurm's default MpiDefault=none, plain srun starts N unconnected 1-rank copies (pshell refuses
# them at start-up).  Unless the site or the user chose an MPI plugin (SLURM_MPI_TYPE, or MpiDefault other
# than none), use srun --mpi=pmi2 if this Slurm has it, else mpirun inside the allocation.
launch=(srun ${srun_n[@]+"${srun_n[@]}"})
case "${PSHELL_LAUNCHER:-auto}" in
  srun) ;;
  mpirun) launch=(mpirun -n "${PSHELL_NPROCS:-${SLURM_NTASKS:-1}}") ;;
  auto)
    mpi_default=$(scontrol show config 2>/dev/null | sed -n 's/^MpiDefault *= *//p')
    if [ -z "${SLURM_MPI_TYPE:-}" ] && [ "${mpi_default:-none}" = none ]; then
      if srun --mpi=list 2>&1 | grep -qw pmi2; then
        launch=(srun --mpi=pmi2 ${srun_n[@]+"${srun_n[@]}"})
      elif command -v mpirun >/dev/null 2>&1; then
        launch=(mpirun -n "${PSHELL_NPROCS:-${SLURM_NTASKS:-1}}")
      else
        say "srun has no pmi2 plugin and there is no mpirun: set SLURM_MPI_TYPE to your MPI's plugin (srun --mpi=list)"
        exit 2
      fi
    fi ;;
  *) say "PSHELL_LAUNCHER must be auto, srun or mpirun (got '$PSHELL_LAUNCHER')"; exit 2 ;;
esac
say "job ${SLURM_JOB_ID:-?} on ${SLURM_JOB_NUM_NODES:-?} node(s) ${SLURM_JOB_NODELIST:-}, ranks ${PSHELL_NPROCS:-${SLURM_NTASKS:-?}}"
say "venv $PSHELL_VENV; numba cache $NUMBA_CACHE_DIR; cwd $PWD"
say "command: ${launch[*]} python -m pshell $*"

# --- warm the kernel cache: compile once, so no two ranks compile (and write the cache) at the same time ---
case "${PSHELL_WARMUP:-once}" in
  once) "$py" -c "import pshell.kernels; pshell.kernels.load_all()" ;;
  node) srun --nodes="${SLURM_JOB_NUM_NODES:-1}" --ntasks="${SLURM_JOB_NUM_NODES:-1}" --ntasks-per-node=1 \
          "$py" -c "import pshell.kernels; pshell.kernels.load_all()" ;;
  no|none|0) ;;
  *) say "PSHELL_WARMUP must be once, node or no (got '$PSHELL_WARMUP')"; exit 2 ;;
esac

# --- run ------------------------------------------------------------------------------------------------------
rc=0
"${launch[@]}" "$py" -m pshell "$@" || rc=$?
say "pshell exited with status $rc"
exit "$rc"
