"""pshell against the real LAMMPS on the shared decks, run unchanged (SPEC 3, 4; issue 3 acceptance).

Every test runs in-process on MPI.COMM_WORLD: serially in the serial suite, at 2 ranks (one atom per
rank, the bond straddling the rank boundary) in the 2-rank suite.

Tolerance: per step, |pshell - LAMMPS| <= 1e-12 |LAMMPS| + 1e-14 for positions, velocities and forces
(the issue's acceptance bound; pshell does the same operations in the same order, so in practice the
numbers agree bit for bit).

Bonds made before the first run (``create_bonds``) enable one step later in pshell than in LAMMPS,
which also ticks the timer at run set-up (SPEC 3).  Those decks are compared twice: unchanged, for the
event steps pshell must show, and with ``-var tform`` lowered by one timestep, which moves pshell's
enabling onto LAMMPS's step; then the whole trajectory must agree.
"""

import os

import numpy as np
import pytest

from lammps_refs import (EXTRA_REF, SHARED_REF, TIMER, TWO_PARTICLE, assert_close, dump_series, read_csv,
                         run_deck)
from pshell.io.dumpfile import read_dump

A_REF = os.path.join(SHARED_REF, "a_two_particle")
B_REF = os.path.join(SHARED_REF, "b_timer")

A_VARIANTS = {  # tag: deck variables of the shared README table
    "a1_pull_g0": dict(v0=0.01, gam=0.0, mode="pull", oxgrp="none", nstep=1000),
    "a1_pull_g05": dict(v0=0.01, gam=0.5, mode="pull", oxgrp="none", nstep=1000),
    "a2_oxpull_g0": dict(v0=0.01, gam=0.0, mode="pull", oxgrp="all", nstep=3000),
    "a3_free_osc": dict(v0=0.05, gam=0.0, mode="free", oxgrp="none", nstep=1000),
    "a3_free_brk": dict(v0=0.2, gam=0.1, mode="free", oxgrp="none", nstep=1000),
}


def bond_events(path):
    """From a dump local of (index btype batom1 batom2 dist force r0): steps where a bond appears
    (created), gets r0 > 0 (enabled) and disappears (broken or deleted), per atom pair."""
    created, enabled, gone = {}, {}, {}
    live = {}
    for step, cols, rows in read_dump(path):
        now = {}
        for r in rows:
            pair = (int(r[2]), int(r[3]))
            now[pair] = r[6]
            if pair not in live:
                created.setdefault(pair, []).append(step)
            if r[6] > 0 and not (pair in live and live[pair] > 0):
                enabled.setdefault(pair, []).append(step)
        for pair in live:
            if pair not in now:
                gone.setdefault(pair, []).append(step)
        live = now
    return created, enabled, gone


def compare_atoms(ours_path, ref_rows, tags, columns=("x", "vx", "fx")):
    """Compare per-atom columns of our dump with LAMMPS rows {step: {tag: {col: value}}}."""
    snaps = read_dump(ours_path)
    assert len(snaps) == len(ref_rows)
    for step, cols, rows in snaps:
        ref = ref_rows[step]
        for tag in tags:
            row = rows[rows[:, cols.index("id")] == tag][0]
            for c in columns:
                assert_close(row[cols.index(c)], ref[tag][c], f"step {step} atom {tag} {c}")


def a_ref_rows(tag):
    """LAMMPS a_two_particle CSV as {step: {1: {...}, 2: {...}}}."""
    out = {}
    for r in read_csv(os.path.join(A_REF, f"{tag}.csv")):
        s = int(r["step"])
        out[s] = {1: {"x": float(r["x1"]), "vx": float(r["vx1"]), "fx": float(r["fx1_applied"])},
                  2: {"x": float(r["x2"]), "vx": float(r["vx2"]), "fx": float(r["fx2_applied"])}}
    return out


@pytest.mark.parametrize("tag", sorted(A_VARIANTS))
def test_two_particle_lammps_trajectory(tag, rundir):
    """Every step of every variant matches LAMMPS; create_bonds variants with t/form - dt."""
    v = dict(A_VARIANTS[tag], tag="p")
    if v["oxgrp"] == "none":
        v["tform"] = 0.5 - 0.01
    run_deck(TWO_PARTICLE, v)
    compare_atoms("atoms_p.dump", a_ref_rows(tag), (1, 2))


def test_oxidation_events_match_lammps(rundir):
    """a2: three bond generations created, enabled and broken on LAMMPS's steps."""
    run_deck(TWO_PARTICLE, dict(A_VARIANTS["a2_oxpull_g0"], tag="p"))
    created, enabled, gone = bond_events("bond_p.dump")
    assert created[(1, 2)] == [1, 809, 1738]
    assert enabled[(1, 2)] == [50, 858, 1787]
    assert gone[(1, 2)] == [808, 1737, 2806]
    # r0 of the first bond is the length at its enabling step (LAMMPS: 1.01)
    r0 = {s: rows[0, 6] for s, _, rows in read_dump("bond_p.dump") if len(rows)}
    r = dump_series("atoms_p.dump", "x", 2)
    assert r0[50] == pytest.approx(2 * r[50], rel=1e-15)


@pytest.mark.parametrize("tag", ["a1_pull_g0", "a1_pull_g05", "a3_free_brk", "a3_free_osc"])
def test_create_bonds_enable_one_step_after_lammps(tag, rundir):
    """Unchanged deck: a bond from create_bonds enables at step 50 (LAMMPS 49) for dt 0.01,
    t/form 0.5, with r0 = its length then, and breaks on the first step its strain exceeds 0.15."""
    run_deck(TWO_PARTICLE, dict(A_VARIANTS[tag], tag="p"))
    created, enabled, removed = bond_events("bond_p.dump")
    assert created[(1, 2)] == [0]
    assert enabled[(1, 2)] == [50]
    x1, x2 = dump_series("atoms_p.dump", "x", 1), dump_series("atoms_p.dump", "x", 2)
    r = {s: x2[s] - x1[s] for s in x1}
    r0 = r[50]
    over = [s for s in sorted(r) if s > 50 and abs(r[s] - r0) / r0 > 0.15]
    assert removed.get((1, 2), [None]) == [over[0] if over else None]
    if tag.startswith("a1"):
        assert removed[(1, 2)] == [808]      # LAMMPS: 807 (its r0 is one step shorter)


@pytest.mark.parametrize("tag", ["ox_free_brk", "ox_free_osc", "ox_free_damp"])
def test_oxidation_free_dynamics_forces(tag, rundir):
    """Bonds made by fix rheo/oxidation under free dynamics (with and without damping): positions,
    velocities and applied forces at every step equal LAMMPS's, unchanged deck."""
    params = {"ox_free_brk": (0.2, 0.1, 300), "ox_free_osc": (0.05, 0.0, 600), "ox_free_damp": (0.05, 0.5, 600)}
    v0, gam, n = params[tag]
    run_deck(TWO_PARTICLE, dict(tag="p", oxgrp="all", mode="free", v0=v0, gam=gam, nstep=n))
    ref = {}
    for step, cols, rows in read_dump(os.path.join(EXTRA_REF, f"atoms_{tag}.dump")):
        ref[step] = {int(r[cols.index("id")]): {c: r[cols.index(c)] for c in cols} for r in rows}
    compare_atoms("atoms_p.dump", ref, (1, 2), columns=("x", "vx", "fx"))
    if tag == "ox_free_brk":
        _, enabled, gone = bond_events("bond_p.dump")
        assert enabled[(1, 2)][0] == 50 and gone[(1, 2)][0] > 50


def b_ref_rows(name):
    out = {}
    for r in read_csv(os.path.join(B_REF, f"atoms_{name}.csv")):
        out.setdefault(int(r["step"]), {})[int(r["id"])] = {c: float(r[c]) for c in ("x", "vx", "fx")}
    return out


@pytest.mark.parametrize("name,variables", [
    ("b1_create_dt0.01", dict(oxgrp="none", dt=0.01, tform=0.99)),
    ("b2_oxid_dt0.01", dict(oxgrp="all", dt=0.01, tform=1.0)),
    ("b3_create_dt0.1", dict(oxgrp="none", dt=0.1, tform=1.0, nstep=40, vA=0.3)),
])
def test_timer_deck_trajectories(name, variables, rundir):
    """b_timer: all six atoms at every step.  b1 needs t/form - dt (LAMMPS's setup tick); b3 needs
    nothing: LAMMPS's 11 ticks of 0.1 and pshell's 10 both enable at step 10."""
    run_deck(TIMER, dict(variables, tag="p"))
    compare_atoms("atoms_p.dump", b_ref_rows(name), range(1, 7))


def test_timer_deck_events(rundir):
    """b1 unchanged: pair A deleted at 63 (r > cut 1.5), pair B enabled at 100 (LAMMPS 99),
    pair C (solid partner) kept and enabled at 100 (LAMMPS deletes it at set-up)."""
    run_deck(TIMER, dict(tag="p", oxgrp="none", dt=0.01, tform=1.0))
    created, enabled, gone = bond_events("bond_p.dump")
    assert gone[(1, 2)] == [63] and (1, 2) not in enabled
    assert enabled[(3, 4)] == [100]
    assert enabled[(5, 6)] == [100] and (5, 6) not in gone


def test_timer_deck_oxidation_solid_partner_forms(rundir):
    """b2: A created 1, deleted 63; B enabled 100; C (solid partner) created once and enabled at 100."""
    run_deck(TIMER, dict(tag="p", oxgrp="all", dt=0.01, tform=1.0))
    created, enabled, gone = bond_events("bond_p.dump")
    assert created[(1, 2)] == [1] and gone[(1, 2)] == [63]
    assert created[(3, 4)] == [1] and enabled[(3, 4)] == [100]
    assert created[(5, 6)] == [1] and enabled[(5, 6)] == [100] and (5, 6) not in gone


def test_timer_dt01_enables_on_tick_10(rundir):
    """b3 unchanged: dt 0.1, t/form 1.0: pshell enables on its 10th tick (10 x 0.1 sums to
    0.9999999999999999), which is step 10."""
    run_deck(TIMER, dict(tag="p", oxgrp="none", dt=0.1, tform=1.0, nstep=40, vA=0.3))
    _, enabled, _ = bond_events("bond_p.dump")
    assert enabled[(3, 4)] == [10]
    steps = [s for s, _, rows in read_dump("bond_p.dump")]
    assert np.all(np.diff(steps) == 1)
