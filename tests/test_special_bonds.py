"""Special-bond weights with bpm/spring bonds (RHEO_SPEC decision P14) against LAMMPS and an
independent reference.

tests/data/special_bonds/in.special_break: four solid RHEO particles, 1-2 and 2-3 bonded by
bpm/spring inside the rheo/solid cutoff, 4 unbonded within the cutoff of 1 and 2; atom 3 moves off
until bond 2-3 breaks in the force call of step 16.  ref.np1.dump.gz is LAMMPS 22Jul2025u4's 1-rank
dump of every step (made with ``lmp -in in.special_break``; the deck's own dump command).  In it,
step 16's force on atom 3 is exactly 0 (the pair still has lj weight 0 in the call that broke the
bond) and from step 17 on rheo/solid acts on 2-3: LAMMPS's fix update/special/bonds clears the
special bits in its pre_force, i.e. at the next force call, not at the next neighbour rebuild.
"""

import os

import numpy as np
import pytest
from mpi4py import MPI

from pshell import Simulation
from pshell.errors import DeckError, NotImplementedInPshell
from pshell.io.dumpfile import read_dump
from pshell.kernels import special

HERE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "data", "special_bonds")
BREAK_STEP = 16      # the step whose force call breaks bond 2-3 in the LAMMPS reference


def test_broken_bond_pair_interacts_from_the_next_force_call_as_lammps(tmp_path, monkeypatch):
    """The deck unchanged (its run 40 and per-step dump), at any rank count: the dump equals LAMMPS's."""
    comm = MPI.COMM_WORLD
    shared = comm.bcast(str(tmp_path) if comm.rank == 0 else None)
    monkeypatch.chdir(shared)                  # the broken-bond log is written in the working directory
    out = os.path.join(shared, "dump.special")
    with open(os.path.join(HERE, "in.special_break")) as fh:
        # processors * 1 1: at 2 ranks the slabs meet at x = 1, so bond 2-3 and its pair cross ranks
        # (rank 1 learns the bond from rank 0 at the list build and its break at the next force call)
        text = fh.read().replace("dump.special", out).replace("newton             off",
                                                                 "newton             off\nprocessors * 1 1")
    Simulation.from_text(text, log="none", screen=False).close()
    if comm.rank != 0:
        return
    ref = read_dump(os.path.join(HERE, "ref.np1.dump.gz"))
    got = read_dump(out)
    assert [s for s, _, _ in got] == [s for s, _, _ in ref] == list(range(41))
    for (step, cols, rows), (_, gcols, grows) in zip(ref, got):
        assert gcols == cols
        assert np.array_equal(grows[:, cols.index("id")], rows[:, cols.index("id")])
        assert np.array_equal(grows[:, cols.index("c_nb")], rows[:, cols.index("c_nb")]), f"step {step}: bonds"
        for keys in (("x", "y"), ("vx", "vy"), ("fx", "fy")):
            idx = [cols.index(k) for k in keys]
            # 1e-12 of the largest value: 4 atoms and a few pair terms, so pshell differs from LAMMPS
            # only by the summation order of 2-3 terms (round-off, ~1e-16)
            err = np.max(np.abs(grows[:, idx] - rows[:, idx])) / np.max(np.abs(rows[:, idx]))
            assert err < 1e-12, f"step {step}: {keys} differ from LAMMPS by {err:.2e}"
        if step == BREAK_STEP:
            # the breaking call: bond gone and the pair still weighted 0, so atom 3 feels nothing
            assert np.all(grows[2, [cols.index("fx"), cols.index("fy")]] == 0.0)
        if step == BREAK_STEP + 1:
            assert grows[2, cols.index("fx")] > 0.0       # rheo/solid pushes 3 away from 2 again


def _reference_weights(tag, nlocal, start, nbr, bonded, w12):
    """Per-entry weights by a plain Python set lookup (independent of the kernel's binary search)."""
    out = []
    for i in range(nlocal):
        for k in range(start[i], start[i + 1]):
            pair = frozenset((int(tag[i]), int(tag[nbr[k]])))
            out.append(w12 if pair in bonded else 1.0)
    return np.array(out)


def test_entry_weights_equal_a_set_lookup_of_the_bonded_pairs():
    rng = np.random.default_rng(7)
    nall, nlocal = 60, 40
    tag = rng.permutation(np.arange(1, nall + 1)).astype(np.int64)
    tag[50:] = tag[:10]                                  # periodic images: same tag, several rows
    counts = rng.integers(0, 8, nlocal)
    start = np.concatenate(([0], np.cumsum(counts))).astype(np.int64)
    nbr = rng.integers(0, nall, int(start[-1])).astype(np.int32)
    bonded = {frozenset((int(tag[i]), int(tag[nbr[k]]))) for i in range(nlocal)
              for k in range(start[i], start[i + 1]) if rng.random() < 0.3}
    bonded.add(frozenset((1000, 1001)))                  # a bond whose pair is in no list
    base = 1002
    keys = np.unique([min(p) * base + max(p) for p in bonded if len(p) == 2]).astype(np.int64)
    out = np.full(len(nbr), -1.0)
    first = special.key_offsets(keys, base)
    assert all(np.all(keys[first[t]:first[t + 1]] // base == t) for t in range(base))
    assert first[base] == len(keys)
    special.entry_weights(tag, nlocal, start, nbr, len(nbr), keys, first, base, 0.0, out)
    want = _reference_weights(tag, nlocal, start, nbr, {p for p in bonded if len(p) == 2}, 0.0)
    assert np.array_equal(out, want)

    # releasing a pair sets every entry of it (any image of the partner) back to 1, and no other
    i = 3
    k = int(start[i]) if counts[i] else None
    if k is not None:
        t1, t2 = int(tag[i]), int(tag[nbr[k]])
        tagmap = np.full(base, -1, dtype=np.int64)
        for row in range(nall - 1, -1, -1):
            tagmap[tag[row]] = row
        special.release_pairs(tag, tagmap, nlocal, start, nbr, out, np.array([t1]), np.array([t2]), 1)
        released = _reference_weights(tag, nlocal, start, nbr,
                                      {p for p in bonded if len(p) == 2 and p != frozenset((t1, t2))}, 0.0)
        # the release acts on the owned rows of t1 and t2 only (tagmap's head), as LAMMPS's owned atoms
        assert np.array_equal(out, released)


SHELL_DECK = """
dimension 2
units lj
atom_style hybrid rheo bond
boundary f f p
comm_modify vel yes
newton off
region box block -3 5 -3 5 -0.01 0.01 units box
create_box 1 box bond/types 1 extra/bond/per/atom 4 extra/special/per/atom 8
create_atoms 1 single 0.0 0.0 0.0 units box
create_atoms 1 single 0.9 0.0 0.0 units box
mass * 1.0
set group all rheo/status 1
timestep 0.01
pair_style rheo/solid
pair_coeff * * 1.0 1.0 0.5
{bonds}
fix 1 all nve
"""


def test_a_shell_bond_scene_builds_no_weights_and_its_bonded_pair_interacts(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    sim = Simulation.from_text(SHELL_DECK.format(bonds="bond_style rheo/shell t/form 1.0\nbond_coeff 1 1.0 1.0 0.1"
                                                 "\ncreate_bonds single/bond 1 1 2"), log="none", screen=False)
    sim.run(0)
    assert sim.engine.special is None
    # r = 0.9 < sigma 1: fpair = k (sigma - r) / r = 0.1 / 0.9 on the pair along x (no velocities)
    f = sim.gather("f")
    if MPI.COMM_WORLD.rank == 0:
        # the bond is pending (t/form not reached), so the force is rheo/solid's alone, which a shell
        # bond never excludes: k (sigma - r) = 1.0 * (1.0 - 0.9) along -x on atom 1 (one rounding)
        assert abs(f[0, 0] + 0.1) < 1e-15


def test_bpm_scene_with_unit_weight_builds_no_weights(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    text = SHELL_DECK.format(bonds="special_bonds lj/coul 1 1 1\nbond_style bpm/spring overlay/pair yes\n"
                                   "bond_coeff 1 1.0 0.5 0.0\ncreate_bonds single/bond 1 1 2")
    sim = Simulation.from_text(text, log="none", screen=False)
    sim.run(0)
    assert sim.engine.special is None
    f = sim.gather("f")
    if MPI.COMM_WORLD.rank == 0:
        # overlay/pair yes: the rheo/solid force k (sigma - r) = 0.1 acts on top of the unstretched
        # bond (r0 = r at the first force call, so the bond adds 0): f_1 = -0.1 along x
        assert abs(f[0, 0] + 0.1) < 1e-15


def test_overlay_pair_no_refuses_a_pair_style_without_weights(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    text = SHELL_DECK.format(bonds="special_bonds lj 0 1 1 coul 1 1 1\nbond_style bpm/spring\n"
                                   "bond_coeff 1 1.0 0.5 0.0\ncreate_bonds single/bond 1 1 2")
    text = text.replace("pair_style rheo/solid\npair_coeff * * 1.0 1.0 0.5", "pair_style lj/cut 1.0\npair_coeff * * 1.0 1.0")
    with pytest.raises(NotImplementedInPshell, match="lj/cut"):
        Simulation.from_text(text, log="none", screen=False).run(0)


def test_overlay_pair_no_with_rheo_solid_skips_the_bonded_pair(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    text = SHELL_DECK.format(bonds="special_bonds lj 0 1 1 coul 1 1 1\nbond_style bpm/spring\n"
                                   "bond_coeff 1 1.0 0.5 0.0\ncreate_bonds single/bond 1 1 2")
    sim = Simulation.from_text(text, log="none", screen=False)
    sim.run(0)
    f = sim.gather("f")
    if MPI.COMM_WORLD.rank == 0:
        assert np.all(f == 0.0)          # bond unstretched (r0 = r) and the pair weighted 0


def test_lj_and_coul_zero_with_bpm_bonds_in_a_rheo_scene_is_refused(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    text = SHELL_DECK.format(bonds="special_bonds lj/coul 0 1 1\nbond_style bpm/spring break no smooth no\n"
                                   "bond_coeff 1 1.0 0.5 0.0\ncreate_bonds single/bond 1 1 2")
    with pytest.raises(NotImplementedInPshell, match="coul 0"):
        Simulation.from_text(text, log="none", screen=False).run(0)


def _deck_before_run(*extra, drop=("dump", "run")):
    """in.special_break without the lines starting with ``drop`` (its dump and run), then ``extra``
    lines and ``run 0``."""
    with open(os.path.join(HERE, "in.special_break")) as fh:
        lines = [ln for ln in fh.read().splitlines() if not ln.startswith(drop)]
    return "\n".join(lines + list(extra) + ["run 0"]) + "\n"


@pytest.mark.parametrize("how", ["all multi", "all bond 1", "all bond 1 remove", "all multi special"])
def test_delete_bonds_that_lammps_keeps_weighted_is_refused(how, tmp_path, monkeypatch):
    """LAMMPS's delete_bonds leaves the special lists alone unless ``special`` rebuilds them, and the
    rebuild counts turned-off bonds: only ``remove special`` lets a bonded pair interact again.
    pshell's weights follow the live bonds, so every other form on bonds in the special lists
    (weight 0 here) would give other forces than LAMMPS; it is refused by name, on every rank."""
    monkeypatch.chdir(MPI.COMM_WORLD.bcast(str(tmp_path)))
    with pytest.raises(NotImplementedInPshell, match="remove special"):
        Simulation.from_text(_deck_before_run(f"delete_bonds {how}"), log="none", screen=False)


def test_delete_bonds_remove_special_gives_the_unbonded_forces(tmp_path, monkeypatch):
    """After ``delete_bonds all multi remove special`` the former 1-2 pairs interact as if they had
    never been bonded: the forces equal those of the deck without create_bonds, exactly."""
    monkeypatch.chdir(MPI.COMM_WORLD.bcast(str(tmp_path)))
    deleted = Simulation.from_text(_deck_before_run("delete_bonds all multi remove special"), log="none",
                                   screen=False)
    never = Simulation.from_text(_deck_before_run(drop=("dump", "run", "create_bonds")), log="none", screen=False)
    bonded = Simulation.from_text(_deck_before_run(), log="none", screen=False)
    forces = []
    for s in (deleted, never, bonded):
        p = s.session.sim.particles
        order = np.argsort(p.tag[:p.nlocal])
        forces.append((p.tag[:p.nlocal][order].copy(), p.f[:p.nlocal][order].copy()))
        s.close()
    assert np.array_equal(forces[0][0], forces[1][0])
    assert np.array_equal(forces[0][1], forces[1][1])
    # with the bonds kept, their pairs (r = 0.9 inside the cutoff 1) are weighted 0: other forces
    differs = not np.array_equal(forces[2][1], forces[1][1])
    assert MPI.COMM_WORLD.allreduce(differs, op=MPI.LOR)


def test_delete_bonds_keywords_pshell_lacks_are_refused(tmp_path, monkeypatch):
    monkeypatch.chdir(MPI.COMM_WORLD.bcast(str(tmp_path)))
    with pytest.raises(NotImplementedInPshell, match="delete_bonds keyword any"):
        Simulation.from_text(_deck_before_run("delete_bonds all multi any remove special"), log="none",
                             screen=False)
    with pytest.raises(DeckError, match="unexpected 'nonsense'"):
        Simulation.from_text(_deck_before_run("delete_bonds all multi nonsense"), log="none", screen=False)
