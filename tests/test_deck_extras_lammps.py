"""velocity set with variables, compute nbond/atom bond/type, fix wall/region, against LAMMPS.

The references (tests/data/extras_lammps/refs.npz) are LAMMPS 22 Jul 2025 update 4's numbers at the
check points of the decks in tests/data/extras_lammps/cases.py (made by make_refs.py there, 1 rank).
pshell runs the same decks (at 1 rank in the serial suite, 2 ranks under ``--with-mpi``) and is
compared by atom ID.  Positions, velocities and forces must be equal bit for bit: the decks use only
operations pshell performs in LAMMPS's order (velocity set, displace_atoms, nve, the wall's
per-contact force in LAMMPS's contact order), and every atom's force comes from one fix.  Wall
energies and total wall forces are sums over atoms whose order differs from LAMMPS's: relative
1e-14 (a few ulp of the sum).
"""

import importlib.util
import os

import numpy as np
import pytest
from mpi4py import MPI

from pshell.deck.context import SimContext
from pshell.parallel.comm import Parallel
from pshell.session import Session

COMM = MPI.COMM_WORLD
DATA = os.path.join(os.path.dirname(os.path.abspath(__file__)), "data", "extras_lammps")
_spec = importlib.util.spec_from_file_location("extras_cases", os.path.join(DATA, "cases.py"))
cases = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(cases)
REFS = np.load(os.path.join(DATA, "refs.npz"))
SUM_RTOL = 1e-14   # sums over atoms in another order than LAMMPS's: a few ulp


def gathered(sim, columns):
    """(N, 1 + len(columns)) [id, columns...] of all atoms sorted by ID, on every rank."""
    p = sim.particles
    n = p.nlocal
    cols = [p.tag[:n].astype(np.float64)]
    for c in columns:
        if c.startswith("c_"):
            cols.append(np.asarray(sim.computes[c[2:]].peratom(sim), dtype=np.float64))
        else:
            field, d = ("f" if c[0] == "f" else "v" if c[0] == "v" else "x"), "xyz".index(c[-1])
            cols.append(getattr(p, field)[:n, d].copy())
    local = np.stack(cols, axis=1)
    a = np.concatenate(COMM.allgather(local))
    return a[np.argsort(a[:, 0])]


def run_case(name):
    s = Session(Parallel(COMM), logfile="none", echo="none", screen=False)
    checked = 0
    for commands, (kind, tag, extra) in cases.pieces(cases.deck(name, "pshell")):
        s.run_text(commands, f"{name}.in")
        sim = s.sim
        if kind == "CHECK":
            ref = REFS[cases.key(name, tag)]
            got = gathered(sim, cases.columns(name) + extra)
            assert got.shape == ref.shape, f"{name} {tag}: {got.shape} atoms x columns, LAMMPS {ref.shape}"
            bad = np.argwhere(got != ref)
            assert len(bad) == 0, (f"{name} {tag}: differs from LAMMPS at atom {int(got[bad[0][0], 0])} column "
                                   f"{(('id',) + cases.columns(name) + extra)[bad[0][1]]}: "
                                   f"{got[tuple(bad[0])]!r} vs {ref[tuple(bad[0])]!r}")
        else:
            value = float(sim.variables.evaluate(extra[0], SimContext(sim)))
            ref = float(REFS[cases.key(name, tag, extra[0])][0])
            assert value == pytest.approx(ref, rel=SUM_RTOL, abs=1e-300), f"{name} {tag} {extra[0]}"
        checked += 1
    assert checked


@pytest.mark.parametrize("name", list(cases.CASES))
def test_matches_lammps(name):
    run_case(name)


def test_setforce_with_numbers_resets_the_group_and_reports_the_force_before():
    """fix setforce with numbers and NULL (the kernel path): the group's forces are set, NULL is left
    alone, atoms outside the group keep theirs, and f_ID is the group's total force before the reset
    (independent arithmetic: two atoms of the group, each with addforce 1 2 3)."""
    from pshell import Simulation
    sim = Simulation.from_text("""units lj
atom_style atomic
region box block 0 10 0 10 0 10
create_box 1 box
create_atoms 1 single 1 1 1
create_atoms 1 single 5 5 5
create_atoms 1 single 8 8 8
mass 1 1.0
pair_style zero 1.0
pair_coeff * *
group two id 1 3
fix a all addforce 1.0 2.0 3.0
fix s two setforce 0.5 NULL 0.0
variable s1 equal f_s[1]
variable s2 equal f_s[2]
variable s3 equal f_s[3]
run 0
""", log="none", screen=False)
    assert [sim.engine.variables.evaluate(f"s{k}", SimContext(sim.engine)) for k in (1, 2, 3)] == [2.0, 4.0, 6.0]
    f = sim.gather("f")
    if MPI.COMM_WORLD.rank == 0:
        assert f.tolist() == [[0.5, 2.0, 0.0], [1.0, 2.0, 3.0], [0.5, 2.0, 0.0]]
    sim.close()
