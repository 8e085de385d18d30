"""Test configuration shared by the serial and the 2-rank runs.

Under ``mpirun -n 2 python -m pytest --with-mpi`` every test runs on both ranks with
``MPI.COMM_WORLD``, so an unmarked test is the same check at 2 ranks.  A test failing on one rank
aborts the job (the other rank would otherwise wait forever in a collective), after printing the
failure.

The serial suite runs in two pytest-xdist workers (tools/test.sh); each works in its own temporary
directory, so two decks that write default-named files (``broken_bonds.h5`` and its lock) at the
same moment do not meet.
"""

import atexit
import os
import shutil
import subprocess
import sys
import tempfile

import pytest
from mpi4py import MPI

COMM = MPI.COMM_WORLD
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PYTHON = sys.executable


def pytest_configure(config):
    worker = os.environ.get("PYTEST_XDIST_WORKER")
    if worker:
        scratch = tempfile.mkdtemp(prefix=f"pshell-tests-{worker}-")
        os.chdir(scratch)
        atexit.register(shutil.rmtree, scratch, ignore_errors=True)


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    rep = outcome.get_result()
    if COMM.Get_size() > 1 and rep.failed:
        sys.stderr.write(f"\n[rank {COMM.Get_rank()}] FAILED {item.nodeid}\n{rep.longreprtext}\n")
        sys.stderr.flush()
        COMM.Abort(1)


@pytest.fixture
def rundir(tmp_path):
    """A scratch directory shared by all ranks (rank 0's tmp_path), made the working directory."""
    path = COMM.bcast(str(tmp_path) if COMM.Get_rank() == 0 else None)
    old = os.getcwd()
    os.chdir(path)
    yield path
    COMM.Barrier()
    os.chdir(old)


def serial_only():
    """Skip marker for tests that launch their own MPI jobs (never from inside an MPI run)."""
    return pytest.mark.skipif(COMM.Get_size() > 1, reason="launches its own mpirun; run in the serial suite")


def mpirun():
    return shutil.which("mpirun") or "mpirun"


def run_pshell(args, nprocs=1, cwd=None, timeout=120, env=None):
    """Run ``python -m pshell ARGS`` (under mpirun if nprocs > 1); returns the CompletedProcess."""
    cmd = [PYTHON, "-m", "pshell"] + list(args)
    if nprocs > 1:
        cmd = [mpirun(), "-n", str(nprocs)] + cmd
    e = dict(os.environ)
    e.setdefault("MPIEXEC_TIMEOUT", str(timeout))
    if env:
        e.update(env)
    return subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=timeout + 10, env=e)
