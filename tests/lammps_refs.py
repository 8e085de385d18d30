"""Helpers to run the shared LAMMPS decks in-process and read LAMMPS reference tables."""

import csv
import os

import numpy as np
from mpi4py import MPI

from pshell.io.dumpfile import read_dump
from pshell.parallel.comm import Parallel
from pshell.session import Session

HERE = os.path.dirname(os.path.abspath(__file__))
# the shared LAMMPS references (decks, CSV tables), copied into the repository so a clone is complete
SHARED_REF = os.path.join(HERE, "data", "lammps_shared")
EXTRA_REF = os.path.join(HERE, "data", "lammps")
TWO_PARTICLE = os.path.join(SHARED_REF, "a_two_particle", "in.two_particle")
TIMER = os.path.join(SHARED_REF, "b_timer", "in.timer")

LAMMPS_VARIABLE = "PSHELL_LAMMPS"
LAMMPS_HOWTO = (f"no reference LAMMPS: set {LAMMPS_VARIABLE} to a venv made with 'python3 -m venv lmp && "
                f"lmp/bin/pip install lammps==2025.7.22.4.0 mpich' (docs/performance.md), or make it as lmp/ "
                f"in the checkout")


def find_lammps():
    """The reference LAMMPS (the ``lammps==2025.7.22.4.0`` wheel, docs/performance.md) as
    ``(lmp executable, environment for running it)``, or None.  Looked for in ``$PSHELL_LAMMPS`` (the
    venv holding the wheel, or the ``lmp`` executable itself), then in the venv ``lmp/`` of the checkout."""
    root = os.path.dirname(HERE)
    given = os.environ.get(LAMMPS_VARIABLE, "")
    candidates = [given] if given else [os.path.join(root, "lmp")]
    for path in candidates:
        exe = path if os.path.isfile(path) else os.path.join(path, "bin", "lmp")
        if os.access(exe, os.X_OK):
            lib = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(exe))), "lib")
            ld = os.pathsep.join(p for p in (lib, os.environ.get("LD_LIBRARY_PATH", "")) if p)
            return exe, dict(os.environ, LD_LIBRARY_PATH=ld)
    return None


def run_deck(path, variables, text=None):
    """Run a deck on MPI.COMM_WORLD in the current directory, quietly; returns the Session."""
    s = Session(Parallel(MPI.COMM_WORLD), logfile="none", echo="none", screen=False,
                variables={k: [str(v)] for k, v in variables.items()})
    if text is not None:
        s.run_text(text, path)
    else:
        s.run_file(path)
    s.finish()
    MPI.COMM_WORLD.Barrier()
    return s


def read_csv(path):
    with open(path) as fh:
        return list(csv.DictReader(fh))


def dump_series(path, column, tag):
    """{step: value} of per-atom ``column`` for atom ``tag`` from a text dump."""
    out = {}
    for step, cols, rows in read_dump(path):
        row = rows[rows[:, cols.index("id")] == tag]
        out[step] = float(row[0, cols.index(column)]) if len(row) else np.nan
    return out


def assert_close(ours, theirs, what, rel=1e-12, abs_=1e-14):
    """|a - b| <= rel |b| + abs, the acceptance tolerance of the shell-bond issue."""
    ours, theirs = np.asarray(ours, float), np.asarray(theirs, float)
    bad = np.abs(ours - theirs) > rel * np.abs(theirs) + abs_
    if np.any(bad):
        k = int(np.flatnonzero(bad)[0])
        raise AssertionError(f"{what}: entry {k}: pshell {ours.flat[k]!r} vs LAMMPS {theirs.flat[k]!r}")
