"""``velocity create`` against LAMMPS's velocities, and pshell's RanPark against Park & Miller.

The references (tests/data/velocity_lammps/refs.npz) are LAMMPS 22 Jul 2025 update 4's velocities
for the scenes and commands of tests/data/velocity_lammps/cases.py (fcc 500 atoms, sc 24 atoms with
two masses, 2d sq 30 atoms, a 6-atom line whose inertia tensor is singular; two seeds; loop all/local/geom, dist uniform/gaussian, mom, rot, sum,
temp, a sub-group), made by make_refs.py there.  Tolerance 1e-14 absolute on velocities of order 1:
the random numbers are bit-identical, so what remains is the order of the global sums behind the
momentum, angular momentum and temperature (a few ulp).  Under ``--with-mpi`` (2 ranks) the
``loop all`` and ``loop geom`` cases are checked against the same 1-rank LAMMPS numbers;
``loop local`` is rank-dependent by design (as in LAMMPS) and checked serially only.
"""

import importlib.util
import os

import numpy as np
import pytest
from mpi4py import MPI

from pshell.errors import DeckError
from pshell.parallel.comm import Parallel
from pshell.random_park import GAUSSIAN, UNIFORM, RanPark, triples_by_coordinate, triples_by_tag
from pshell.session import Session

COMM = MPI.COMM_WORLD
DATA = os.path.join(os.path.dirname(os.path.abspath(__file__)), "data", "velocity_lammps")
_spec = importlib.util.spec_from_file_location("velocity_cases", os.path.join(DATA, "cases.py"))
cases = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(cases)
REFS = np.load(os.path.join(DATA, "refs.npz"))
TOL = 1e-14


def session(text):
    s = Session(Parallel(COMM), logfile="none", echo="none", screen=False)
    s.run_text(text, "deck.in")
    return s


def velocities_by_tag(sim):
    """(N, 3) velocities of all atoms, row k for ID k+1 (gathered on every rank)."""
    p = sim.particles
    n = p.nlocal
    parts = COMM.allgather((p.tag[:n].copy(), p.v[:n].copy()))
    tags = np.concatenate([t for t, _ in parts])
    v = np.concatenate([x for _, x in parts])
    return v[np.argsort(tags)]


def checked_cases(scene):
    return [c for c in cases.cases_of(scene) if COMM.Get_size() == 1 or not c.startswith("local")]


@pytest.mark.parametrize("seed", cases.SEEDS)
@pytest.mark.parametrize("scene", list(cases.SCENES))
def test_velocity_create_matches_lammps(scene, seed):
    s = session(cases.SCENES[scene] + cases.GROUPS)
    try:
        for case in checked_cases(scene):
            s.run_text(cases.case_commands(case, seed), "deck.in")
            ours = velocities_by_tag(s.sim)
            theirs = REFS[cases.key(scene, seed, case)]
            err = np.abs(ours - theirs).max()
            assert err <= TOL, f"{scene} seed {seed} {case}: max |v - v_LAMMPS| = {err:.3g}"
    finally:
        s.close()


@pytest.mark.parametrize("loop", ["all", "geom", "local"])
def test_500_fcc_atoms_get_500_distinct_velocities(loop):
    """The old position key gave 87 distinct vectors for loop geom on this lattice."""
    s = session(cases.SCENES["fcc"] + f"velocity all create 1.44 87287 loop {loop}\n")
    try:
        v = velocities_by_tag(s.sim)
        assert len(v) == 500
        assert len(np.unique(v, axis=0)) == 500
    finally:
        s.close()


def test_park_miller_minimal_standard():
    """Park & Miller (1988): from seed 1 the 10000th state of x -> 16807 x mod (2^31 - 1) is
    1043618065."""
    r = RanPark(1)
    for _ in range(10000):
        u = r.uniform()
    assert r.state() == 1043618065
    assert u == 1043618065 / 2147483647


def test_uniform_matches_plain_integer_recurrence():
    """Schrage's factorisation against the recurrence in Python's exact integers."""
    r, x = RanPark(4928459), 4928459
    for _ in range(1000):
        x = 16807 * x % 2147483647
        assert r.uniform() == x * (1.0 / 2147483647)


def test_gaussian_moments():
    """Polar-method normals: mean 0, variance 1 within 5 standard errors (n = 200000)."""
    g = triples_by_tag(12345, 200000 // 3, np.arange(1, 200000 // 3 + 1), GAUSSIAN).ravel()
    se = 1.0 / np.sqrt(len(g))
    assert abs(g.mean()) < 5 * se
    assert abs(g.var() - 1.0) < 5 * np.sqrt(2.0) * se


def test_vector_kernels_agree_with_the_scalar_generator():
    x = np.array([[0.0, 0.0, 0.0], [1.5, -2.25, 3.0], [1e-300, 7.0, -0.0]])
    r = RanPark(1)
    for row, got in zip(x, triples_by_coordinate(777, x, UNIFORM)):
        r.reset(777, row)
        assert list(got) == [r.uniform() - 0.5 for _ in range(3)]
    tags = np.array([3, 1, 2])
    r.reset(99)
    stream = [[r.gaussian() for _ in range(3)] for _ in range(3)]
    assert triples_by_tag(99, 3, tags, GAUSSIAN).tolist() == [stream[2], stream[0], stream[1]]


GAPPED_DATA = """three atoms whose IDs skip 3 and 4

3 atoms
1 atom types

0 4 xlo xhi
0 4 ylo yhi
0 4 zlo zhi

Masses

1 1.0

Atoms

1 1 0.5 0.5 0.5
2 1 1.5 0.5 0.5
5 1 2.5 0.5 0.5
"""


def test_ids_with_a_gap_refuse_loop_all(rundir):
    if COMM.Get_rank() == 0:
        with open("gapped.data", "w") as fh:
            fh.write(GAPPED_DATA)
    COMM.Barrier()
    s = session("units lj\natom_style atomic\nread_data gapped.data\n")
    try:
        with pytest.raises(DeckError, match="consecutive"):
            s.run_text("velocity all create 1.0 87287 loop all\n", "deck.in")
        s.run_text("velocity all create 1.0 87287 loop geom\n", "deck.in")
    finally:
        s.close()


@pytest.mark.parametrize("options, message", [
    ("bias yes", "needs a temperature compute"),
    ("temp tlow bias yes", "does not calculate a velocity bias"),
    ("temp nothere", "no compute with ID 'nothere'"),
    ("loop sideways", "expected all or local or geom"),
    ("rigid body", "rigid"),
])
def test_bad_velocity_options(options, message):
    s = session(cases.SCENES["sc"] + cases.GROUPS)
    try:
        with pytest.raises(DeckError, match=message):
            s.run_text(f"velocity all create 1.0 87287 {options}\n", "deck.in")
    finally:
        s.close()


@pytest.mark.parametrize("command, message", [
    ("velocity all create 1.0 0", "1..2147483646"),
    ("velocity all create 1.0 2147483647", "1..2147483646"),
    ("group none empty\nvelocity none create 1.0 5", "no atoms"),
    ("velocity all set 0 0 0\nvelocity all scale 2.0", "temperature of 0"),
])
def test_bad_velocity_commands(command, message):
    s = session(cases.SCENES["sc"])
    try:
        with pytest.raises(DeckError, match=message):
            s.run_text(command + "\n", "deck.in")
    finally:
        s.close()


def test_velocity_zero_angular_removes_the_angular_momentum():
    s = session(cases.SCENES["sc"] + "velocity all create 1.0 4928459 loop geom\nvelocity all zero angular\n")
    try:
        p = s.sim.particles
        n = p.nlocal
        m, x, v = p.mass[:n], p.x[:n] + p.image[:n] * s.sim.box.prd, p.v[:n]
        tot = COMM.allreduce(np.concatenate(([m.sum()], (m[:, None] * x).sum(axis=0))))
        xcm = tot[1:] / tot[0]
        angmom = COMM.allreduce((m[:, None] * np.cross(x - xcm, v)).sum(axis=0))
        assert np.abs(angmom).max() < 1e-13
    finally:
        s.close()


def test_loop_local_accepts_the_largest_seed_at_any_rank_count():
    """LAMMPS seeds rank r with SEED + r; pshell wraps past 2147483646, so the verdict does not depend on the
    rank count (rank 0 still uses SEED itself, as LAMMPS)."""
    s = session(cases.SCENES["sc"] + "velocity all create 1.0 2147483646 loop local\n")
    try:
        v = velocities_by_tag(s.sim)
        assert len(np.unique(v, axis=0)) == len(v) == 24
    finally:
        s.close()
