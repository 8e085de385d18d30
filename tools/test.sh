#!/usr/bin/env bash
# The whole test suite: set-up (if needed), then pytest serially, then the same suite on 2 MPI ranks.
#
#   tools/test.sh [pytest args...]
#
# Exits non-zero if any test fails on any rank.  A failing or hanging rank cannot stall the job: the
# suite's conftest aborts the MPI job on a failure, pytest-timeout bounds each test, and
# MPIEXEC_TIMEOUT bounds the whole parallel run.
set -uo pipefail
top=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$top"
tools/setup.sh || exit 1
py="$top/.venv/bin/python"
export OMP_NUM_THREADS=1 NUMBA_NUM_THREADS=1 PYTHONDONTWRITEBYTECODE=1
# compile the numba kernels once, before several processes want them
"$py" -c "import pshell.kernels; pshell.kernels.load_all()" || exit 1

# the serial suite in two worker processes, a test file per worker at a time (pytest-xdist), so both
# cores compile and run; a file's kernels are compiled once, by its worker
echo "=== serial suite (2 worker processes) ==="
"$py" -m pytest -q -x -p no:cacheprovider -n 2 --dist loadfile "$@"
serial=$?

echo "=== 2-rank suite (mpirun -n 2 ... --with-mpi) ==="
logdir=$(mktemp -d)
MPIEXEC_TIMEOUT=${MPIEXEC_TIMEOUT:-1500} mpirun -n 2 bash -c '
  if [ "${PMI_RANK:-0}" = 0 ]; then exec "$0" -m pytest -q -x -p no:cacheprovider --with-mpi "${@}";
  else exec "$0" -m pytest -q -x -p no:cacheprovider --with-mpi "${@}" > "'"$logdir"'/rank1.log" 2>&1; fi' "$py" "$@"
parallel=$?
if [ $parallel -ne 0 ] && [ -s "$logdir/rank1.log" ]; then
  echo "--- rank 1 output ---"; tail -n 60 "$logdir/rank1.log"
fi
rm -rf "$logdir"
echo "serial suite: exit $serial; 2-rank suite: exit $parallel"
[ $serial -eq 0 ] && [ $parallel -eq 0 ]
