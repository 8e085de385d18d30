"""``bond_style rheo/shell ... solid/pending keep|delete`` (issue 13 deliverable 5) on a tiny deck.

``tests/data/solid_pending/in.solid_pending``: a fluid surface atom next to a solid atom (1-2), a
fluid pair (3-4) and a solid atom between two fluid surface atoms (5-6-7), bonds made by
``fix rheo/oxidation`` (``ox``) or by ``create_bonds`` before the run (``create``).  The LAMMPS
references beside it (``make_refs.sh``, the real LAMMPS 22Jul2025u4) hold every bond at the end of every
step and x, v, f of every atom.

* ``solid/pending delete`` must reproduce LAMMPS: the same bonds at every step (LAMMPS deletes a
  candidate with a solid end in the force call of the step that made it, or at the run's set-up for a
  ``create_bonds`` bond), no broken-bond record for the deletions, and the same trajectories.
* ``keep`` (the default) must do what SPEC.md section 4 says: such a bond lives, ticks and enables at
  t/form like any other, and changes the trajectory of its fluid atom from the step it enables.
* pshell creates the bonds without a neighbour rebuild: LAMMPS rebuilds at all 120 steps of ``ox``
  (``builds_ox.txt``), pshell only at the run's set-up (the atoms move less than skin/2).

Runs in-process on MPI.COMM_WORLD: serially, and at 2 ranks in the 2-rank suite (the pairs straddle
x = 0, where the two ranks' domains meet).
"""

import csv
import os

import numpy as np
import pytest

from lammps_refs import HERE, assert_close, run_deck
from pshell.io.dumpfile import read_dump

REF = os.path.join(HERE, "data", "solid_pending")
DECK = os.path.join(REF, "in.solid_pending")
NSTEP = 120
# as make_refs.sh runs them, but t/form one step shorter for create: LAMMPS also ticks the timer at
# the run set-up (SPEC 3), so pshell enables a bond made before the run at the same step
VARIANTS = {"ox": {}, "create": dict(oxgrp="none", create="yes", tform=0.49)}
LINE = "bond_style     rheo/shell t/form ${tform}"


def deck_text(mode=None, run=None):
    """The reference deck, with ``solid/pending MODE`` added to its bond_style and the run replaced."""
    with open(DECK) as fh:
        text = fh.read()
    assert LINE in text
    if mode is not None:
        text = text.replace(LINE, f"{LINE} solid/pending {mode}")
    if run is not None:
        text = text.replace("run            ${nstep}", run)
    return text


def lammps_bonds(tag):
    """{step: set of (atom1, atom2)} at the end of each step, from the LAMMPS dump local."""
    out = {s: set() for s in range(NSTEP + 1)}
    with open(os.path.join(REF, f"bonds_{tag}.csv")) as fh:
        for row in csv.DictReader(fh):
            out[int(row["step"])].add((int(row["atom1"]), int(row["atom2"])))
    return out


def lammps_atoms(tag):
    """{step: array (7, 9) of x y z vx vy vz fx fy fz by atom id}."""
    data = np.loadtxt(os.path.join(REF, f"atoms_{tag}.csv"), delimiter=",", skiprows=1)
    return {int(s): data[data[:, 0] == s][np.argsort(data[data[:, 0] == s][:, 1]), 2:]
            for s in np.unique(data[:, 0])}


def our_bonds(path):
    out = {}
    for step, cols, rows in read_dump(path):
        a, b = rows[:, cols.index("c_pl[2]")], rows[:, cols.index("c_pl[3]")]
        out[step] = {(int(min(i, j)), int(max(i, j))) for i, j in zip(a, b)}
    return out


def our_atoms(path):
    out = {}
    for step, cols, rows in read_dump(path):
        rows = rows[np.argsort(rows[:, cols.index("id")])]
        out[step] = rows[:, [cols.index(c) for c in ("x", "y", "z", "vx", "vy", "vz", "fx", "fy", "fz")]]
    return out


def lammps_builds(tag):
    with open(os.path.join(REF, f"builds_{tag}.txt")) as fh:
        return int(fh.read().split("=")[1])


@pytest.mark.parametrize("tag", sorted(VARIANTS))
def test_delete_mode_matches_lammps(tag, rundir):
    """solid/pending delete: the same bonds at every step and the same trajectories as LAMMPS
    (1e-12 relative, the issue's acceptance bound; the operations are LAMMPS's, in its order)."""
    s = run_deck(DECK, dict(VARIANTS[tag], tag="p"), text=deck_text("delete"))
    ref = lammps_bonds(tag)
    ours = our_bonds("bond_p.dump")
    assert sorted(ours) == list(range(NSTEP + 1))
    for step in range(NSTEP + 1):
        assert ours[step] == ref[step], f"step {step}: pshell {sorted(ours[step])}, LAMMPS {sorted(ref[step])}"
    ref_atoms, atoms = lammps_atoms(tag), our_atoms("atoms_p.dump")
    for step in range(NSTEP + 1):
        assert_close(atoms[step], ref_atoms[step], f"{tag} step {step} x v f")
    # a deletion is not a break: no broken-bond record; the only bond is the fluid pair
    assert s.sim.bond_style.records.total_published == 0 and not len(s.sim.bond_style.records.unpublished())
    assert sum(s.sim.par.allgather(int(np.count_nonzero(s.sim.bonds.btype[:s.sim.bonds.n] == 0)))) == 0
    if tag == "ox":
        # the candidates with a solid end are made every step: LAMMPS rebuilds at every step, pshell never
        assert lammps_builds(tag) == NSTEP
        assert s.sim.nbuilds == 1
        ox = s.sim.fix_by_id("5")
        assert sum(s.sim.par.allgather(ox.created)) == 1 + 3 * NSTEP   # 3-4 once, 1-2 5-6 6-7 each step


@pytest.mark.parametrize("tag", sorted(VARIANTS))
def test_keep_mode_follows_spec(tag, rundir):
    """solid/pending keep (default): every pair with a solid end bonds like the fluid pair (SPEC 4),
    is enabled at the same step, and the fluid atom 1 leaves LAMMPS's trajectory once its bond to the
    solid acts -- and not before."""
    run_deck(DECK, dict(VARIANTS[tag], tag="p"), text=deck_text())
    ours = our_bonds("bond_p.dump")
    every = {(1, 2), (3, 4), (5, 6), (6, 7)}
    first = 1 if tag == "ox" else 0          # oxidation makes them in step 1, create_bonds before the run
    for step in range(NSTEP + 1):
        assert ours[step] == (every if step >= first else set()), f"step {step}"
    # the bond of the moving fluid atom 1 and solid 2 enables at step 50 (ox: created in step 1 and ticked
    # 50 times by dt = 0.01 to t/form 0.5; create: 49 ticks to t/form 0.49); then its damping acts on atom 1
    ref_atoms, atoms = lammps_atoms(tag), our_atoms("atoms_p.dump")
    enable = 50 if tag == "ox" else 49
    for step in range(enable):
        assert_close(atoms[step], ref_atoms[step], f"{tag} step {step}")
    assert np.any(atoms[enable][0, 6:] != 0.0) and not np.any(ref_atoms[enable][0, 6:])
    for step in range(NSTEP + 1):              # the fluid pair 3-4 is the same in both codes throughout
        assert_close(atoms[step][2:4], ref_atoms[step][2:4], f"{tag} step {step} atoms 3-4")


def test_restart_carries_the_mode(rundir):
    """write_restart in delete mode, read_restart without re-issuing bond_style: the mode comes from the
    file, the continuation shows LAMMPS's bonds at every step and is bitwise the uninterrupted run."""
    whole = run_deck(DECK, dict(tag="w"), text=deck_text("delete"))
    run_deck(DECK, dict(tag="a"), text=deck_text("delete", run="run 60\nwrite_restart r.h5"))
    text = deck_text("delete")
    rest = "\n".join(line for line in text.splitlines()
                     if line.split()[:1] in (["fix"], ["compute"], ["dump"], ["dump_modify"], ["thermo"],
                                             ["thermo_style"], ["thermo_modify"], ["neigh_modify"],
                                             ["variable"]))
    s = run_deck(DECK, dict(tag="b"), text="read_restart r.h5\n" + rest + "\nrun 60\n")
    assert s.sim.bond_style.solid_pending == "delete"
    ref = lammps_bonds("ox")
    ours = our_bonds("bond_b.dump")
    for step in range(60, NSTEP + 1):
        assert ours[step] == ref[step], f"step {step}"
    a, w = our_atoms("atoms_b.dump"), our_atoms("atoms_w.dump")
    for step in range(60, NSTEP + 1):
        assert np.array_equal(a[step], w[step]), f"step {step}"
    assert whole.sim.step == s.sim.step == NSTEP


def test_bad_value_is_one_line_error(rundir):
    from pshell.errors import DeckError
    with pytest.raises(DeckError, match="solid/pending expects keep or delete"):
        run_deck(DECK, dict(tag="p"), text=deck_text("remove"))


def test_delete_mode_as_hybrid_sub_style(rundir):
    """The keyword belongs to the rheo/shell sub-style of bond_style hybrid (the official oxidation deck's
    form): the same bonds as LAMMPS at every step."""
    text = deck_text().replace(LINE, "bond_style     hybrid rheo/shell t/form ${tform} solid/pending delete")
    text = text.replace("bond_coeff     1 1.0 0.15 0.1", "bond_coeff     1 rheo/shell 1.0 0.15 0.1")
    run_deck(DECK, dict(tag="p"), text=text)
    ref, ours = lammps_bonds("ox"), our_bonds("bond_p.dump")
    for step in range(NSTEP + 1):
        assert ours[step] == ref[step], f"step {step}"
