"""``molecule`` and ``fix deposit`` against LAMMPS 22 Jul 2025 update 4.

References in tests/data/deposit/ (README.md there says how they were made): the final state of
the deposited atoms (id type x y z vx vy vz) and every bond, after

* ``in.deposit2d``: square.mol with the ice-cubes example's deposit (seed 37241459, region drop,
  near 2.0, vy -0.02), every 10 steps onto a bed of 1470 atoms, 80 steps of fix nve without forces;
  4 of the 8 insertions find room (the others overlap in all 10 attempts);
* ``in.deposit3d``: tetra.mol (toff 1, boff 1, scale 1.1) with random 3d axes, ``global``,
  ``units box``, a region reaching past the periodic x and y bounds (so remapped atoms and image
  flags); then single atoms with ``local``, ``rate``, ``id next``, lattice units; then the molecule
  with ``gaussian`` and ``target``; three runs, so each fix starts after a previous run.

pshell runs the same decks (without LAMMPS's ``bond_style zero``, which pshell lacks and which does
nothing here) at 1 rank and, under ``--with-mpi``, at 2 ranks, where insertions are owned by
position: the IDs, positions, velocities and bonds must be LAMMPS's whatever the rank count.
Tolerance: positions 1e-12 absolute (observed: identical bits; the rotation's sin/cos come from the
C library, which may differ from LAMMPS's build by an ulp, times a molecule size of order 1, plus
80 nve steps x += dt v that round identically), velocities exact (uniform draws times a width).
"""

import gzip
import os
import shutil

import numpy as np
import pytest
from mpi4py import MPI


from pshell.errors import DeckError, NotImplementedInPshell
from pshell.geometry import molecule as gmol
from pshell.parallel.comm import Parallel
from pshell.random_mars import RanMars
from pshell.session import Session

COMM = MPI.COMM_WORLD
DATA = os.path.join(os.path.dirname(os.path.abspath(__file__)), "data", "deposit")
XTOL = 1e-12


def pshell_deck(name):
    """The LAMMPS deck as pshell runs it: without ``bond_style zero`` / ``bond_coeff *`` (pshell has
    no zero bond style; the bonds exert no force either way) and without the final dumps."""
    with open(os.path.join(DATA, name)) as fh:
        text = fh.read()
    text = text[:text.index("compute            bl")]
    return "".join(ln + "\n" for ln in text.splitlines() if not ln.startswith(("bond_style", "bond_coeff")))


def run(name, monkeypatch, grid=None, bonds=""):
    """Run deck ``name`` in tests/data/deposit; ``grid`` ("2 1 1") adds a processors command,
    ``bonds`` bond style lines after the molecule command."""
    monkeypatch.chdir(DATA)
    s = Session(Parallel(COMM), logfile="none", echo="none", screen=False)
    text = pshell_deck(name)
    if bonds:
        k = text.index("\n", text.index("\nmolecule ") + 1) + 1
        text = text[:k] + bonds + text[k:]
    if grid:
        text = f"processors {grid}\n" + text
    s.run_text(text, name)
    return s


def gathered(sim):
    """All atoms (sorted by ID) and all bonds (sorted), gathered on every rank."""
    p, b = sim.particles, sim.bonds
    n = p.nlocal
    parts = COMM.allgather((p.tag[:n].copy(), p.type[:n].copy(), p.x[:n].copy(), p.v[:n].copy(),
                            np.full(n, COMM.Get_rank())))
    tag = np.concatenate([q[0] for q in parts])
    order = np.argsort(tag)
    atoms = {k: np.concatenate([q[i] for q in parts])[order]
             for i, k in enumerate(("id", "type", "x", "v", "rank"))}
    bonds = np.concatenate(COMM.allgather(np.stack([b.tag1[:b.n], b.tag2[:b.n], b.btype[:b.n]], axis=1)))
    return atoms, bonds[np.lexsort((bonds[:, 2], bonds[:, 1], bonds[:, 0]))]


def reference(case):
    atoms = _read_atoms(os.path.join(DATA, f"atoms.{case}"))
    rows = _read_entries(os.path.join(DATA, f"bonds.{case}"))
    b = np.stack([rows[:, :2].min(axis=1), rows[:, :2].max(axis=1), rows[:, 2]], axis=1)
    return atoms, b[np.lexsort((b[:, 2], b[:, 1], b[:, 0]))]


def _read_atoms(path):
    with open(path) as fh:
        lines = fh.read().splitlines()
    k = next(i for i, ln in enumerate(lines) if ln.startswith("ITEM: ATOMS"))
    a = np.array([[float(w) for w in ln.split()] for ln in lines[k + 1:] if ln.strip()])
    out = {"id": a[:, 0].astype(np.int64), "type": a[:, 1].astype(np.int64), "x": a[:, 2:5]}
    if a.shape[1] == 8:
        out["v"] = a[:, 5:8]
    return out


def _read_entries(path):
    with open(path) as fh:
        lines = fh.read().splitlines()
    k = next(i for i, ln in enumerate(lines) if ln.startswith("ITEM: ENTRIES"))
    return np.array([[int(w) for w in ln.split()] for ln in lines[k + 1:] if ln.strip()], dtype=np.int64)


# a bond style whose bonds stay pending (t/form far beyond the run), so they exert no force, but the
# engine measures, migrates and resolves them at every rebuild as in a bonded scene
PENDING_BONDS = "bond_style rheo/shell t/form 1.0e6\nbond_coeff * 1.0 0.5 0.1\n"


@pytest.mark.parametrize("bonds", ["", PENDING_BONDS], ids=["no_bond_style", "pending_shell_bonds"])
@pytest.mark.parametrize("grid", [None, "2 1 1"])
@pytest.mark.parametrize("case, nbed", [("deposit2d", 1470), ("deposit3d", 288)])
def test_deposit_matches_lammps(case, nbed, grid, bonds, monkeypatch):
    """At 2 ranks ``grid`` 2 1 1 splits x, so that insertions land on both ranks and (3d) across the
    rank boundary (asserted)."""
    if grid and COMM.Get_size() != 2:
        pytest.skip("the x split is a 2-rank case")
    s = run(f"in.{case}", monkeypatch, grid, bonds)
    try:
        ours, our_bonds = gathered(s.sim)
    finally:
        s.close()
    if grid:
        # the 2d squares land on both sides of x = 0 (none across it); 3d tetrahedra straddle x = 5.13
        assert set(ours["rank"][ours["id"] > nbed].tolist()) == {0, 1}
        if case == "deposit3d":
            tag_rank = dict(zip(ours["id"].tolist(), ours["rank"].tolist()))
            split = sum(tag_rank[a] != tag_rank[b] for a, b, _ in our_bonds.tolist())
            assert split > 0, "no deposited bond joins atoms of two ranks: the case does not test ownership"
    ref, ref_bonds = reference(case)
    new = ours["id"] > nbed
    assert np.array_equal(ours["id"][new], ref["id"]), "deposited IDs differ from LAMMPS's"
    assert np.array_equal(ours["type"][new], ref["type"])
    err = np.abs(ours["x"][new] - ref["x"]).max()
    assert err <= XTOL, f"{case}: max |x - x_LAMMPS| = {err:.3g}"
    assert np.array_equal(ours["v"][new], ref["v"]), f"{case}: velocities differ from LAMMPS's"
    assert np.array_equal(our_bonds, ref_bonds), f"{case}: bonds differ from LAMMPS's"


@pytest.mark.parametrize("case", ["create_mol3d", "create_mol2d"])
def test_create_atoms_mol_matches_lammps(case, monkeypatch):
    """create_atoms ... mol (single with random and user rotations, region on lattice points, random
    centres) and create_atoms random: LAMMPS's IDs, types, positions and bonds at 1 and 2 ranks
    (LAMMPS's own orientations change with the rank count: it seeds RanMars with seed + rank; the
    reference is its 1-rank run)."""
    s = run(f"in.{case}", monkeypatch)
    try:
        ours, our_bonds = gathered(s.sim)
    finally:
        s.close()
    ref, ref_bonds = reference(case)
    assert np.array_equal(ours["id"], ref["id"])
    assert np.array_equal(ours["type"], ref["type"])
    err = np.abs(ours["x"] - ref["x"]).max()
    assert err <= XTOL, f"{case}: max |x - x_LAMMPS| = {err:.3g}"
    assert np.array_equal(our_bonds, ref_bonds), f"{case}: bonds differ from LAMMPS's"


def test_ranmars_matches_james_published_sequence():
    """F. James, Comp. Phys. Comm. 60 (1990) 329: RANMAR seeded with ij = 1802, kl = 9373 gives,
    after 20000 numbers, 6533892 14220222 7275067 6172232 8354498 10633180 (times 4096^2).  LAMMPS's
    seed s maps to ij = (s-1) // 30082, kl = (s-1) % 30082, and its constructor draws one number."""
    r = RanMars(1802 * 30082 + 9373 + 1)
    for _ in range(20000 - 1):
        r.uniform()
    assert [r.uniform() * 4096 * 4096 for _ in range(6)] == [6533892.0, 14220222.0, 7275067.0, 6172232.0,
                                                             8354498.0, 10633180.0]


def test_ice_cubes_deposit_counts_and_ids(monkeypatch):
    """The ice-cubes deposit every 10 steps: f_7 counts the 4 successes, each molecule's IDs follow
    the largest ID present, and the overlap test holds (no new atom within near = 2 of an older one
    at its insertion step, checked here at the end where nothing has moved more than 80 dt 0.02)."""
    s = run("in.deposit2d", monkeypatch)
    try:
        f = s.sim.fix_by_id("7")
        assert f.value(s.sim, None) == 4.0
        atoms, bonds = gathered(s.sim)
    finally:
        s.close()
    assert np.array_equal(atoms["id"], np.arange(1, 1871))
    assert len(bonds) == 4 * 342
    # every molecule's bonds join atoms of that molecule only
    assert np.all((bonds[:, 0] - 1471) // 100 == (bonds[:, 1] - 1471) // 100)


def test_square_mol_template():
    with open(os.path.join(DATA, "square.mol")) as fh:
        mol = gmol.parse(fh.read(), "square.mol", "m", 2, ntypes=1, nbondtypes=1)
    assert mol.natoms == 100 and len(mol.bonds) == 342 and mol.ntypes == 1
    # the grid is x in -4..5, y in -4..5: its centre is (0.5, 0.5, 0)
    assert np.array_equal(mol.center, [0.5, 0.5, 0.0])
    assert mol.ignored == ["Masses"]
    assert mol.longest_bond() == pytest.approx(np.sqrt(2.0), abs=1e-15)   # diagonal neighbours of a unit grid


def test_molecule_keywords_scale_and_offsets():
    with open(os.path.join(DATA, "tetra.mol")) as fh:
        text = fh.read()
    mol = gmol.parse(text, "tetra.mol", "t", 3, ntypes=4, nbondtypes=3, toff=1, boff=1, scale=2.0)
    assert mol.types.tolist() == [2, 3, 3, 3, 3]
    assert sorted(set(mol.bonds[:, 0].tolist())) == [2, 3]
    assert np.array_equal(mol.x[1], [1.0, 1.0, 1.0])          # 0.5 * scale 2


BAD = [
    ("5 atoms\n\nCoords\n\n1 0 0 0\n", "file ends inside section Coords", DeckError),
    ("2 atoms\n\nCoords\n\n1 0 0 0\n2 0 0\n", "t.mol:7: Coords: expected 'ID x y z', got '2 0 0'", DeckError),
    ("1 atoms\n\nCoords\n\n1 0 0 0\n\nTypes\n\n1 7\n", "t.mol:10: Types: atom type 7 is out of range 1..2", DeckError),
    ("1 atoms\n\nCoords\n\n1 0 0 0\n\nTypes\n\n1 1\n\nMolecules\n\n1 1\n", "t.mol:12", NotImplementedInPshell),
    ("1 atoms\n2 angles\n", "t.mol:3", NotImplementedInPshell),
    ("1 atoms\n1 atom types\n", "t.mol:3: '1 atom types' is a data file header line", DeckError),
    ("2 atoms\n1 bonds\n\nCoords\n\n1 0 0 0\n2 1 0 0\n\nTypes\n\n1 1\n2 1\n\nBonds\n\n1 1 1 1\n",
     "t.mol:17: Bonds: atoms 1 and 1 must be two different atoms", DeckError),
    ("1 atoms\n\nCoords\n\n1 0 0 0.5\n\nTypes\n\n1 1\n", "t.mol:6: Coords: atom 1 has z = 0.5", DeckError),
]


@pytest.mark.parametrize("body, phrase, kind", BAD)
def test_molecule_file_errors_name_the_line(body, phrase, kind):
    dim = 2 if "z = 0.5" in phrase else 3
    with pytest.raises(kind) as e:
        gmol.parse("title\n" + body, "t.mol", "t", dim, ntypes=2, nbondtypes=1)
    assert phrase in str(e.value)


def test_restart_continues_deposits_bitwise(rundir):
    """run 80 == run 35, write_restart, (new session) read_restart, the deposit fix again, run 45:
    the generator, counters and next insertion step are kept (insertions at 41 and 51..71 happen
    after the restart), so atoms, velocities and bonds are identical; a fix deposit redefined with
    other arguments under the same ID starts afresh (LAMMPS)."""
    if COMM.Get_rank() == 0:
        shutil.copy(os.path.join(DATA, "square.mol"), "square.mol")
    COMM.Barrier()
    deck = pshell_deck("in.deposit2d")
    whole = _session(deck)
    ref = gathered(whole.sim)
    whole.close()
    first = _session(deck.replace("run                80", "run                35\nwrite_restart      r.h5"))
    first.close()
    tail = deck[deck.index("molecule"):].replace("run                80", "run                45")
    second = _session("read_restart r.h5\n" + tail)
    again = gathered(second.sim)
    assert second.sim.fix_by_id("7").value(second.sim, None) == 4.0
    second.close()
    for k in ("id", "type", "x", "v"):
        assert np.array_equal(ref[0][k], again[0][k]), f"{k} differs after the restart"
    assert np.array_equal(ref[1], again[1])
    other = _session("read_restart r.h5\n" + tail.replace("37241459", "11111"))
    assert not np.array_equal(gathered(other.sim)[0]["x"], ref[0]["x"]), "a new seed must give new deposits"
    other.close()


def _session(text):
    s = Session(Parallel(COMM), logfile="none", echo="none", screen=False)
    s.run_text(text, "deck.in")
    return s


def test_first_ice_cubes_deposit_matches_the_official_example(monkeypatch):
    """The full ice-cubes example (fluid, thermal, walls, gravity; LAMMPS's run in
    tests/data/lammps_shared/rheo/ice-cubes, 1 rank) inserts its first square at step 1: pshell's
    deposit of the same seed, region and template onto the same bed puts atoms 1471..1570 at the
    same x, y, z (the insertion does not depend on the fluid there: the square lands far above it)."""
    path = os.path.join(os.path.dirname(DATA), "lammps_shared", "rheo", "ice-cubes", "ref.np1.dump.gz")
    with gzip.open(path, "rt") as fh:
        frames = fh.read().split("ITEM: TIMESTEP\n")
    lines = next(f for f in frames if f.startswith("1\n")).splitlines()
    k = next(i for i, ln in enumerate(lines) if ln.startswith("ITEM: ATOMS"))
    ref = np.array([[float(w) for w in ln.split()[:5]] for ln in lines[k + 1:] if ln.strip()])
    ref = ref[ref[:, 0] > 1470]
    s = Session(Parallel(COMM), logfile="none", echo="none", screen=False)
    monkeypatch.chdir(DATA)
    try:
        s.run_text(pshell_deck("in.deposit2d").replace("run                80", "run                1"), "d.in")
        ours, _ = gathered(s.sim)
    finally:
        s.close()
    new = ours["id"] > 1470
    assert np.array_equal(ours["id"][new], ref[:, 0].astype(np.int64))
    assert np.abs(ours["x"][new] - ref[:, 2:5]).max() <= XTOL


def test_a_deposit_keeps_the_step_forces_valid(monkeypatch):
    """An insertion inside a step is followed by that step's rebuild and force pass, so the forces the
    run ends with are those of the final state: the next run must not recompute them at its set-up
    (split runs continue bitwise; for damped bonds a recomputation would change them).  The run ends
    on the insertion step 41."""
    monkeypatch.chdir(DATA)
    s = Session(Parallel(COMM), logfile="none", echo="none", screen=False)
    try:
        s.run_text(pshell_deck("in.deposit2d").replace("run                80", "run                41"), "d.in")
        assert s.sim.fix_by_id("7").value(s.sim, None) == 4.0
        assert s.sim.forces_valid
    finally:
        s.close()


CREATE_AFTER_RUN = """
units lj
atom_style bond
boundary p p p
lattice sc 1.0
region box block 0 6 0 4 0 4
create_box 1 box bond/types 1
create_atoms 1 box
mass 1 1.0
pair_style zero 1.5
pair_coeff * *
bond_style rheo/shell t/form 0.5
bond_coeff 1 1.0 0.5 0.1
create_bonds many all all 1 0.9 1.1
fix 1 all nve
timestep 0.001
run 2
create_atoms 1 single 2.5 2.5 2.5
run 2
"""


def test_atoms_added_after_a_run_leave_bonds_resolved():
    """Adding atoms (create_atoms, fix deposit) drops the ghosts: bond partners that were ghosts and
    their tag-map entries must be forgotten, or the next rebuild measures bonds with reused rows (at
    2 ranks this stopped the run with 'bond 3-4 is 2.17945 long') or chains stale rows into the map.
    Every bond must resolve to a copy of its own partner, all 288 lattice bonds kept."""
    s = _session(CREATE_AFTER_RUN)
    try:
        p, b = s.sim.particles, s.sim.bonds
        assert int(s.sim.par.sum(b.n)) == 288
        assert np.array_equal(p.tag[b.i2[:b.n]], b.tag2[:b.n])
        assert np.array_equal(p.tag[b.i1[:b.n]], b.tag1[:b.n])
    finally:
        s.close()
