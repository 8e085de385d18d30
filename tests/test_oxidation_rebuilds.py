"""Bonds made by ``fix rheo/oxidation`` join the bond table without a neighbour rebuild (issue 13
deliverable 6; RHEO_SPEC 2.4 and P13), with the physics of a code that rebuilds for each of them.

LAMMPS sets ``next_reneighbor`` whenever the fix adds a bond, so it rebuilds at almost every step
once candidates with a solid end are made and deleted each step.  pshell inserts each new bond into
the table at the row a rebuild would sort it to (:meth:`pshell.state.bonds.BondTable.insert_sorted`)
with its two local rows already resolved, so nothing else needs a rebuild.  The tests run each deck
twice: as pshell does it, and with the fix asking for a rebuild at every step in which it made a bond
(LAMMPS's schedule, forced through ``Simulation.request_rebuild``), and compare the trajectories:

* bonds only (``pair_style zero``): bitwise on one rank.  Over several ranks a rebuild also migrates
  atoms that crossed into another rank's domain, which regroups their force sums: round-off only.
* the SPH drop on a solid plate (``tests/data/solid_pending/in.drop_plate``): a rebuild reorders the
  neighbour lists, and the SPH sums (pair rheo, kernels) follow list order in their last bit, as they
  do for any change of the rebuild schedule (``neigh_modify``).  Round-off only.
"""

import os

import numpy as np
import pytest

from lammps_refs import HERE, assert_close, run_deck
from pshell.io.dumpfile import read_dump
from pshell.state.bonds import BOND_DTYPE, BondTable
from pshell.styles.fix_rheo import FixRheoOxidation

PLATE = os.path.join(HERE, "data", "solid_pending", "in.drop_plate")

BLOCK = """
dimension      2
units          lj
atom_style     hybrid rheo bond
boundary       f f p
comm_modify    vel yes
newton         off
region         box block -30 30 -30 30 -0.01 0.01 units box
create_box     1 box bond/types 1 extra/bond/per/atom 15
lattice        hex 1.0
region         blk block -8 8 -5 5 -0.01 0.01 units box
create_atoms   1 region blk
mass           * 1.0
set            group all rheo/status 0
set            group all rheo/rho 1.0
velocity       all create 0.02 4928 loop geom
pair_style     zero 3.0
pair_coeff     * *
bond_style     rheo/shell t/form 0.2
bond_coeff     1 1.0 0.3 0.5
fix            1 all rheo 3.0 quintic 0 surface/detection coordination 22 8
fix            2 all rheo/viscosity * constant 0.05
fix            3 all rheo/pressure * linear
fix            4 all rheo/oxidation 1.5 1 1.0
fix            7 all enforce2d
timestep       0.02
dump           1 all custom 10 traj.dump id x y vx vy
dump_modify    1 sort id format float %.17g
run            1000
"""


@pytest.fixture
def creation_steps(monkeypatch):
    """Record the steps in which fix rheo/oxidation made bonds; with ``force = True`` also ask for a
    neighbour rebuild in each of them (what LAMMPS does)."""
    original = FixRheoOxidation.post_integrate
    log = {"steps": set(), "force": False}

    def post_integrate(self, sim):
        before = self.created
        original(self, sim)
        if self.created != before:
            log["steps"].add(sim.step)
            if log["force"]:
                sim.request_rebuild()

    monkeypatch.setattr(FixRheoOxidation, "post_integrate", post_integrate)
    return log


def run_twice(path, text, variables, log, tmp):
    """(trajectory as built, trajectory with a rebuild per creation step, builds of each, creation steps)."""
    out = []
    for force in (False, True):
        log["force"], log["steps"] = force, set()
        os.makedirs(os.path.join(tmp, str(force)), exist_ok=True)
        os.chdir(os.path.join(tmp, str(force)))
        s = run_deck(path, variables, text=text)
        out.append((read_dump("traj.dump"), s.sim.nbuilds, set(log["steps"])))
        os.chdir(tmp)
    (a, builds_a, steps_a), (b, builds_b, steps_b) = out
    assert steps_a == steps_b       # the same bonds made at the same steps
    return a, b, builds_a, builds_b, steps_a


def test_insert_sorted_is_a_stable_sort_of_append():
    """insert_sorted == append + stable sort by (tag1, tag2), every column, with ties (a broken bond
    of the same pair already there, two new bonds of one pair) placed after the rows already there."""
    rng = np.random.default_rng(7)
    table = BondTable()
    rows = np.zeros(40, dtype=BOND_DTYPE)
    rows["tag1"] = rng.integers(1, 30, 40)
    rows["tag2"] = rows["tag1"] + rng.integers(1, 10, 40)
    rows["btype"] = rng.integers(0, 3, 40)
    rows["r0"] = rng.random(40)
    table.append(rows, np.arange(40), np.arange(40) + 100)
    table.sort()
    new = np.zeros(12, dtype=BOND_DTYPE)
    new["tag1"] = np.r_[rows["tag1"][:6], rng.integers(1, 40, 6)]
    new["tag2"] = np.r_[rows["tag2"][:6], new["tag1"][6:] + 3]          # 6 pairs already in the table
    new["tag1"][7], new["tag2"][7] = new["tag1"][6], new["tag2"][6]        # and one pair made twice
    new["btype"] = 1
    new["timer"] = np.arange(12) + 1.0
    ref = BondTable()
    ref.append(table.rows(), table.i1[:table.n], table.i2[:table.n])
    ref.append(new, np.arange(12) + 500, np.arange(12) + 600)
    order = np.lexsort((ref.tag2[:ref.n], ref.tag1[:ref.n]))          # stable
    table.insert_sorted(new, np.arange(12) + 500, np.arange(12) + 600)
    assert table.n == ref.n == 52
    for name in list(ref.persistent) + ["i1", "i2"]:
        assert np.array_equal(getattr(table, name)[:table.n], getattr(ref, name)[:ref.n][order]), name


def test_bond_scene_created_bonds_need_no_rebuild(creation_steps, rundir):
    """Bonds only: the trajectory is the one of a run that rebuilds at each creation step -- bitwise on
    one rank, to the issue's 1e-12 relative on several (migration regroups sums) -- with far fewer builds."""
    a, b, builds, forced, steps = run_twice("block.in", BLOCK, {}, creation_steps, rundir)
    assert len(steps) > 50 and forced >= len(steps) and builds < forced - 50
    from mpi4py import MPI
    for (s1, _, r1), (s2, _, r2) in zip(a, b):
        assert s1 == s2
        if MPI.COMM_WORLD.Get_size() == 1:
            assert np.array_equal(r1, r2), f"step {s1}"
        else:
            assert_close(r1, r2, f"step {s1}")


def test_drop_on_plate_created_bonds_need_no_rebuild(creation_steps, rundir):
    """The SPH drop lands on the solid plate and its skin meets it (solid/pending delete: the candidates
    with a solid end are made and deleted every step, LAMMPS's case): pshell rebuilds a fraction of
    the times LAMMPS's schedule does, and the trajectories agree to 1e-10 over the 1200 steps, RHEO_SPEC
    P13's budget for pshell's own summation-order differences (rank counts, rebuild schedule)."""
    with open(PLATE) as fh:
        text = fh.read()
    text = text.replace("t/form ${tform}", "t/form ${tform} solid/pending delete")
    text = text.replace("run            ${nsteps}", "dump 1 all custom 10 traj.dump id x y vx vy\n"
                        "dump_modify 1 sort id format float %.17g\nrun 1200")
    a, b, builds, forced, steps = run_twice(PLATE, text, {}, creation_steps, rundir)
    assert len(steps) > 200 and forced >= len(steps) and 3 * builds < forced
    for (s1, _, r1), (s2, _, r2) in zip(a, b):
        assert s1 == s2
        assert_close(r1, r2, f"step {s1}", rel=0.0, abs_=1e-10)


def test_keep_is_a_boolean_selection_of_every_column():
    """keep(mask) == each column's rows where mask is true, in order (numpy's boolean selection as the
    independent reference), for masks that drop nothing, the first row, the last row, or rows at random."""
    rng = np.random.default_rng(11)
    rows = np.zeros(30, dtype=BOND_DTYPE)
    rows["tag1"] = np.arange(30) + 1
    rows["tag2"] = rows["tag1"] + 1
    rows["btype"] = rng.integers(0, 3, 30)
    rows["r0"] = rng.random(30)
    rows["timer"] = rng.random(30)
    rows["enabled"] = rng.integers(0, 2, 30)
    masks = [np.ones(30, bool), np.arange(30) != 0, np.arange(30) != 29, rng.random(30) < 0.6, np.zeros(30, bool)]
    for mask in masks:
        table = BondTable()
        table.append(rows, np.arange(30) + 7, np.arange(30) + 70)
        want = {name: getattr(table, name)[:30][mask].copy() for name in list(table.persistent) + ["i1", "i2"]}
        table.keep(mask)
        assert table.n == int(mask.sum())
        for name, col in want.items():
            assert np.array_equal(getattr(table, name)[:table.n], col), name
