"""``group ID dynamic``: the oxidation deck's surface group and the place of its fix GROUP_ID.

The timing and the membership against LAMMPS are in tests/test_deck_extras_lammps.py (cases
group_dynamic and group_wrap); here: the oxidation example's form ``variable surf atom c_coord<22``
+ ``group surf dynamic all var surf every 10`` on a still slab whose coordinations are known
(RHEO_SPEC/SPEC 5: rows of 17, 23, 28, 30 neighbours from the free surface), and the fix list
the group command builds (LAMMPS's rules: at the command's place, replaced at the end, removed by
``static`` and ``delete``).  Runs at 1 and 2 ranks.
"""

import numpy as np
from mpi4py import MPI

from pshell.parallel.comm import Parallel
from pshell.session import Session
from pshell.step import Step

COMM = MPI.COMM_WORLD

SLAB = """units          lj
dimension      2
atom_style     hybrid rheo bond
boundary       p f p
lattice        hex 1.0
region         box block 0 8 -4 12 -0.5 0.5
create_box     1 box bond/types 1
region         slab block 0 8 0 6.9 -0.5 0.5
create_atoms   1 region slab
mass           1 1.0
set            group all rheo/status 0
pair_style     zero 3.0
pair_coeff     * *
compute        coord all rheo/property/atom coordination
variable       surf atom c_coord<22
group          surf dynamic all var surf every 10
fix            1 all rheo 3.0 quintic 0 surface/detection coordination 20 8
fix            2 all enforce2d
"""


def session(text):
    s = Session(Parallel(COMM), logfile="none", echo="none", screen=False)
    s.run_text(text, "deck.in")
    return s


def members(sim, group):
    p = sim.particles
    n = p.nlocal
    return (p.mask[:n] & sim.groups.bit(group)) != 0


def test_oxidation_surface_group_is_coordination_below_22():
    s = session(SLAB)
    sim = s.sim
    assert not sim.par.any(bool(np.any(members(sim, "surf"))))    # empty until a run, as LAMMPS
    for steps in ("run 3", "run 7"):             # set-up assignment, then the step-10 assignment
        s.run_text(steps + "\n", "deck.in")
        coord = sim.computes["coord"].peratom(sim)
        surf = members(sim, "surf")
        assert np.array_equal(surf, coord < 22)
        # the two free surfaces (coordination 17) and nothing else: rows 23 and more are out
        assert set(np.unique(coord[surf]).tolist()) <= {17.0}
        assert sim.par.sum(int(np.count_nonzero(surf))) == sim.par.sum(int(np.count_nonzero(coord == 17)))
        # ghosts carry the owners' membership
        p = sim.particles
        n, nall = p.nlocal, p.nall
        owned = sim.par.allgather((p.tag[:n].copy(), surf.copy()))
        tags = np.concatenate([o[0] for o in owned])
        flags = np.concatenate([o[1] for o in owned])
        by_tag = dict(zip(tags.tolist(), flags.tolist()))
        ghost = (p.mask[n:nall] & sim.groups.bit("surf")) != 0
        assert all(by_tag[int(t)] == bool(g) for t, g in zip(p.tag[n:nall], ghost))
    s.close()


FIXES = """units lj
dimension 2
atom_style atomic
lattice sq 1.0
region box block 0 4 0 4 -0.5 0.5
create_box 1 box
create_atoms 1 box
mass 1 1.0
pair_style zero 1.0
pair_coeff * *
variable s atom x<1.5
fix a all nve
group g dynamic all var s every 2
fix b g addforce 0.1 0 0
"""


def ids(sim):
    return [f.id for f in sim.fixes]


def test_group_fix_sits_at_the_group_command_and_follows_lammps_rules():
    s = session(FIXES)
    sim = s.sim
    assert ids(sim) == ["a", "GROUP_g", "b"]
    hook = Step(sim).hooks["post_integrate"]
    assert [f.id for f in hook.fixes] == ["GROUP_g"]
    s.run_text("run 1\n", "deck.in")
    count = sim.par.sum(int(np.count_nonzero(members(sim, "g"))))
    assert count == 8                              # x = 0 and 1 columns of a 4 x 4 lattice
    s.run_text("group g dynamic all var s every 5\n", "deck.in")
    assert ids(sim) == ["a", "b", "GROUP_g"]       # replaced at the end, as LAMMPS's delete_fix + add_fix
    s.run_text("group g static\n", "deck.in")
    assert ids(sim) == ["a", "b"]
    assert sim.par.sum(int(np.count_nonzero(members(sim, "g")))) == count    # members kept
    s.run_text("unfix b\ngroup g dynamic all var s\ngroup g delete\n", "deck.in")
    assert ids(sim) == ["a"] and "g" not in sim.groups.bits
    s.close()


MOVING = """units lj
dimension 2
atom_style atomic
boundary p p p
lattice sq 1.0
region box block 0 6 0 5 -0.5 0.5
create_box 1 box
create_atoms 1 box
mass 1 1.0
displace_atoms all random 0.3 0.3 0 4711 units box
velocity all set 0.3 0.2 0.0 units box
"""
STYLES = """pair_style zero 1.0
pair_coeff * *
variable sel atom "x>3.0 && y<2"
group g dynamic all var sel every 3
fix 1 all nve
fix 2 g addforce 0.1 0.0 0.0
fix 3 all enforce2d
timestep 0.5
"""


def state(sim):
    p = sim.particles
    n = p.nlocal
    parts = sim.par.allgather((p.tag[:n].copy(), p.x[:n].copy(), p.v[:n].copy(), members(sim, "g")))
    tags = np.concatenate([t[0] for t in parts])
    order = np.argsort(tags)
    return [np.concatenate([t[k] for t in parts])[order] for k in (1, 2, 3)]


def test_restart_continues_a_dynamic_group_bitwise(rundir):
    """run 7 + run 5 == run 7, write_restart, (new session) read_restart, the same commands, run 5:
    the second run's set-up re-assigns the group in both (as LAMMPS), the steps after it agree bitwise."""
    split = session(MOVING + STYLES + "run 7\nrun 5\n")
    first = session(MOVING + STYLES + "run 7\nwrite_restart g.h5\n")
    first.close()
    again = session("read_restart g.h5\n" + STYLES + "run 5\n")
    for a, b in zip(state(split.sim), state(again.sim)):
        assert np.array_equal(a, b)
    assert split.sim.par.sum(int(np.count_nonzero(members(split.sim, "g")))) > 0
    split.close()
    again.close()


# The official oxidation deck's geometry (examples/rheo/oxidation: a hex-lattice bar of two halves on a
# floor), its coordination compute and its dynamic surface group.  LAMMPS 22Jul2025u4 on the
# unchanged official deck prints count(surf) = 551 at steps 0, 10 and 20 (thermo of
# ``variable ns equal count(surf)`` added to in.rheo.oxidation with run 20, 1 rank).
OXIDATION_GEOMETRY = """dimension 2
units lj
atom_style hybrid rheo bond
boundary m m p
comm_modify vel yes
newton off
region box block -60 60 0 80 -0.01 0.01 units box
create_box 3 box bond/types 2 extra/bond/per/atom 20 extra/special/per/atom 50
region lbar block -15 0 3 80 EDGE EDGE units box
region rbar block 0 15 3 80 EDGE EDGE units box
region bar union 2 lbar rbar
region floor block EDGE EDGE EDGE 3.0 EDGE EDGE units box
lattice hex 1.0
create_atoms 1 region bar
create_atoms 3 region floor
set region rbar type 2
set group all rheo/status 1
mass * 1.0
pair_style zero 3.0
pair_coeff * *
compute coord all rheo/property/atom coordination
variable surf atom c_coord<22
group surf dynamic all var surf every 10
fix 1 all rheo 3.0 quintic 0 surface/detection coordination 22 8
fix 11 all enforce2d
run 0
"""


def test_oxidation_deck_surface_group_count_matches_lammps():
    s = session(OXIDATION_GEOMETRY)
    assert s.sim.par.sum(int(np.count_nonzero(members(s.sim, "surf")))) == 551
    s.close()
