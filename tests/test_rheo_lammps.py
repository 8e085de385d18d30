"""The official LAMMPS RHEO fluid decks in pshell against LAMMPS 22Jul2025u4's own dumps.

The decks are LAMMPS's (tests/data/lammps_shared/rheo/EX/in.*.short, the official deck with only
``run N`` shortened); the references are LAMMPS's 1-rank full-precision dumps of the same decks at
steps 1, 10 and 100, matched by atom ID (pshell's create_atoms gives LAMMPS's 1-rank IDs at every
rank count, decision P10).  Run serially and at 2 ranks (pytest-mpi): both compare with the same
1-rank LAMMPS dump.

Tolerance: 1e-12 of the field's largest magnitude (x, v, f) and 1e-12 absolute on rho (~1): pshell
sums pairs in its own order (decision P13), so a pair sum differs from LAMMPS's by round-off
(~1e-16 relative per step); over 100 steps the measured differences are below 1e-13 (docs/verification.md).
A per-element relative tolerance would be meaningless for velocities that are zero to round-off
(walls, atoms at rest).  Discrete labels (status word, coordination) must be identical.
"""

import os

import numpy as np
import pytest
from mpi4py import MPI

from lammps_refs import SHARED_REF
from pshell import Simulation
from pshell.io.dumpfile import read_dump

RHEO_REF = os.path.join(SHARED_REF, "rheo")
TOL = 1e-12

CASES = {
    "poiseuille": "in.rheo.poiseuille.short",
    "dam-break": "in.rheo.dam.break.short",
    "taylor-green": "in.rheo.taylor.green.short",
    "balloon": "in.rheo.balloon.short",
}


def deck_without_run(example):
    with open(os.path.join(RHEO_REF, example, CASES[example])) as fh:
        return "\n".join(line for line in fh.read().splitlines() if not line.strip().startswith("run"))


def reference(example):
    return {step: (cols, rows) for step, cols, rows in read_dump(os.path.join(RHEO_REF, example, "ref.np1.dump.gz"))}


def compare(sim, cols, rows, step, what):
    """Fields of the gathered pshell state against one LAMMPS snapshot (rank 0 checks)."""
    got = {name: sim.gather(name) for name in ("id", "x", "v", "f", "rho", "status", "coordination")}
    if MPI.COMM_WORLD.rank != 0:
        return
    rows = rows[np.argsort(rows[:, cols.index("id")])]
    assert np.array_equal(got["id"], rows[:, cols.index("id")].astype(np.int64)), f"{what}: atom IDs differ"
    for name, keys in (("x", ("x", "y", "z")), ("v", ("vx", "vy", "vz")), ("f", ("fx", "fy", "fz"))):
        ref = rows[:, [cols.index(k) for k in keys]]
        err = np.max(np.abs(got[name] - ref)) / np.max(np.abs(ref))
        assert err < TOL, f"{what} step {step}: {name} differs from LAMMPS by {err:.2e} of its largest value"
    err = np.max(np.abs(got["rho"] - rows[:, cols.index("rho")]))
    assert err < TOL, f"{what} step {step}: rho differs from LAMMPS by {err:.2e}"
    for name, key in (("status", "status"), ("coordination", "coordination")):
        diff = np.flatnonzero(got[name] != rows[:, cols.index(key)].astype(np.int64))
        assert len(diff) == 0, (f"{what} step {step}: {name} of {len(diff)} atoms differs from LAMMPS, first "
                                f"id {int(got['id'][diff[0]])}")


@pytest.mark.parametrize("example", sorted(CASES))
def test_fluid_deck_matches_lammps_after_1_10_100_steps(example):
    ref = reference(example)
    sim = Simulation.from_text(deck_without_run(example), log="none", screen=False)
    done = 0
    for step in (1, 10, 100):
        sim.run(step - done)
        done = step
        cols, rows = ref[step]
        compare(sim, cols, rows, step, example)
