"""Invariant mode (--check, issue 6): passes on real scenes and catches each kind of corruption."""

import os

import numpy as np
import pytest
from mpi4py import MPI

from pshell.checks import InvariantChecker
from pshell.errors import RunError
from pshell.parallel.comm import Parallel
from pshell.session import Session

SCENE = os.path.join(os.path.dirname(__file__), "..", "examples", "oxidize_tear_3d", "in.oxidize_tear")
SMALL = dict(nx=10, ny=5, nz=5, tform=0.25, nform=60, npull=200, vpull=0.5, nthermo=100, ndump=100)


def checked_session(rundir):
    s = Session(Parallel(MPI.COMM_WORLD), logfile="none", echo="none", screen=False, check=True,
                variables={k: [str(v)] for k, v in SMALL.items()})
    s.run_file(SCENE)
    return s


def test_scene_passes_every_check(rundir):
    s = checked_session(rundir)
    assert s.sim.checks.steps_checked == SMALL["nform"] + SMALL["npull"]
    c = s.sim.checks
    events = s.sim.par.sum(np.array([c.created, c.broken]))
    assert events[1] > 0     # the pulling stage breaks bonds, so the bond balance was exercised


def test_duplicate_live_bond_is_caught(rundir):
    s = checked_session(rundir)
    sim = s.sim
    b = sim.bonds
    live = np.flatnonzero(b.btype[:b.n] > 0)
    has = sim.par.sum(len(live))
    assert has > 0
    if len(live):
        k = live[0]
        b.append(b.rows([k]), [b.i1[k]], [b.i2[k]])
    with pytest.raises(RunError, match="same pair|live bonds"):
        sim.checks.check(sim)


def test_particle_owned_twice_is_caught(rundir):
    s = checked_session(rundir)
    sim = s.sim
    p = sim.particles
    if sim.par.rank == sim.par.size - 1 and p.nlocal > 1:
        p.tag[1] = p.tag[0]
    with pytest.raises(RunError, match="owned by more than one rank"):
        sim.checks.check(sim)


def test_unbalanced_forces_are_caught(rundir):
    s = checked_session(rundir)
    sim = s.sim
    if sim.par.rank == 0 and sim.particles.nlocal:
        sim.particles.f[0, 1] += 1.0
    with pytest.raises(RunError, match="momentum is not conserved"):
        sim.checks.after_forces(sim)


def test_bond_balance_is_caught(rundir):
    s = checked_session(rundir)
    sim = s.sim
    checker = InvariantChecker(sim)
    checker.start_run(sim)
    checker.bonds_broken(1 if sim.par.rank == 0 else 0)
    with pytest.raises(RunError, match="live bonds"):
        checker.check(sim)


POISEUILLE = os.path.join(os.path.dirname(__file__), "data", "lammps_shared", "rheo", "poiseuille",
                          "in.rheo.poiseuille.short")


@pytest.mark.parametrize("conservative", [False, True])
def test_momentum_check_only_where_the_pair_law_conserves_momentum(rundir, conservative):
    """LAMMPS's pair rheo (V_j on i, V_i on j) is not antisymmetric, so its forces do not sum to zero
    and --check must not stop the official Poiseuille deck for it; with ``conservative yes`` the check
    applies, and runs clean because that form is antisymmetric."""
    with open(POISEUILLE) as fh:
        lines = [ln for ln in fh.read().splitlines() if not ln.strip().startswith("run")]
    if conservative:
        lines = [ln + " conservative yes" if ln.startswith("pair_style") else ln for ln in lines]
    s = Session(Parallel(MPI.COMM_WORLD), logfile="none", echo="none", screen=False, check=True)
    try:
        s.run_text("\n".join(lines + ["run 20"]), "in.pois")
        sim = s.sim
        assert sim.pair.conserves_momentum() is conservative
        assert sim.checks.steps_checked == 20
        assert ("check momentum" in sim.warned) is (not conservative)
        if conservative and sim.par.rank == 0 and sim.particles.nlocal:
            sim.particles.f[0, 0] += 1.0          # and it is really checked
        if conservative:
            with pytest.raises(RunError, match="momentum is not conserved"):
                sim.checks.after_forces(sim)
    finally:
        s.close()
