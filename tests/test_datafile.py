"""read_data / write_data (SPEC 8): LAMMPS data files.

Every test runs on MPI.COMM_WORLD, so under ``mpirun -n 2 python -m pytest --with-mpi`` the same checks
run with the particles split over two ranks.  Decks run in a scratch directory shared by the ranks
(``rundir``); files are written by rank 0 before a barrier.

The LAMMPS-written files in ``tests/data/lammps_data`` were made by the real LAMMPS from the decks next
to them; the expected values here come from those decks' geometry (lattice points, nearest-neighbour
pairs, the atoms the deck's ``set`` commands changed), not from the files.
"""

import itertools
import os
import shutil
import subprocess
import time

import numpy as np
import pytest
from mpi4py import MPI

import conftest
from lammps_refs import LAMMPS_HOWTO, find_lammps, run_deck
from pshell.commands import datafile as cdata
from pshell.errors import DeckError, NotImplementedInPshell
from pshell.io import datafile as dio

COMM = MPI.COMM_WORLD
HERE = os.path.dirname(os.path.abspath(__file__))
LMP_DATA = os.path.join(HERE, "data", "lammps_data")
LAMMPS = find_lammps()

PDTYPE = np.dtype([("tag", np.int64), ("type", np.int32), ("x", np.float64, (3,)), ("v", np.float64, (3,)),
                   ("image", np.int32, (3,)), ("mass", np.float64), ("phase", np.int32), ("status", np.int32),
                   ("mask", np.int64), ("xref", np.float64, (3,)), ("rho", np.float64), ("esph", np.float64)])


def put(name, text):
    """Write ``text`` to ``name`` (rank 0) and wait for it on every rank."""
    if COMM.Get_rank() == 0:
        with open(name, "w") as fh:
            fh.write(text)
    COMM.Barrier()


def particles(sim):
    """All particles (every rank), sorted by tag; ``phase`` is ``status & 3`` (0 without a rheo style),
    fields the style lacks are zero."""
    p = sim.particles
    have = np.dtype([d for d in PDTYPE.descr if p.has(d[0])])
    mine = p.pack(np.arange(p.nlocal), have)
    out = np.zeros(len(mine), dtype=PDTYPE)
    for name in have.names:
        out[name] = mine[name]
    out["phase"] = out["status"] & 3
    rows = sim.par.allgather_rows(out)
    return rows[np.argsort(rows["tag"])]


def bonds(sim):
    """All bond rows (every rank), sorted by (tag1, tag2, btype)."""
    rows = sim.par.allgather_rows(sim.bonds.rows())
    return rows[np.lexsort((rows["btype"], rows["tag2"], rows["tag1"]))]


def lattice_pairs(shape, periodic, keep=lambda a: True):
    """Nearest-neighbour pairs of a simple cubic lattice of ``shape`` sites (spacing 1, site (i,j,k) at
    (i,j,k)) as a set of frozensets of site tuples, wrapping in the periodic dimensions."""
    pairs = set()
    for site in itertools.product(*[range(n) for n in shape]):
        if not keep(site):
            continue
        for d in range(3):
            other = list(site)
            other[d] += 1
            if other[d] == shape[d]:
                if not periodic[d]:
                    continue
                other[d] = 0
            other = tuple(other)
            if other != site and keep(other):
                pairs.add(frozenset((site, other)))
    return pairs


def site_pairs(rows, b):
    """Bond rows ``b`` as a set of frozensets of integer lattice sites (from the atoms' positions)."""
    pos = {int(t): tuple(int(round(c)) for c in x) for t, x in zip(rows["tag"], rows["x"])}
    return {frozenset((pos[int(a)], pos[int(c)])) for a, c in zip(b["tag1"], b["tag2"])}


# ---- files written by the real LAMMPS -------------------------------------------------------------------
def test_lammps_file_atom_style_bond(rundir):
    s = run_deck("in.read", {}, text=f"units lj\natom_style bond\nread_data {LMP_DATA}/data.bond\n")
    sim = s.sim
    assert (sim.natoms, sim.maxtag, sim.ntypes, sim.nbondtypes) == (36, 36, 2, 2)
    assert np.array_equal(sim.box.lo, [0, 0, 0]) and np.array_equal(sim.box.hi, [4, 3, 3])
    rows = particles(sim)
    assert np.array_equal(rows["tag"], np.arange(1, 37))
    # the lattice of the deck: 4 x 3 x 3 points at integer coordinates, each once
    sites = sorted(tuple(x) for x in rows["x"].tolist())
    assert sites == sorted(itertools.product(range(4), range(3), range(3)))
    # what the deck's set/velocity commands changed
    assert np.array_equal(np.flatnonzero(rows["type"] == 2) + 1, [5, 6, 7, 8])
    assert sim.type_mass[1] == 1.0 and sim.type_mass[2] == 2.5 and sim.type_mass_set[1:].all()
    assert np.array_equal(rows["mass"], np.where(rows["type"] == 2, 2.5, 1.0))
    v = np.tile([0.1, -0.2, 0.3], (36, 1))
    v[6] = [1.5, 2.5, -3.5]
    assert np.array_equal(rows["v"], v)
    img = np.zeros((36, 3), dtype=np.int32)
    img[1] = [1, 0, -1]
    img[35] = [-2, 3, 0]
    assert np.array_equal(rows["image"], img)
    assert np.array_equal(rows["xref"], rows["x"] + img * np.array([4.0, 3.0, 3.0]))
    assert np.all(rows["phase"] == 0) and np.all(rows["mask"] == 1)
    # bonds: every nearest-neighbour pair of the periodic lattice once (type 1), plus 1-6 (type 2)
    b = bonds(sim)
    assert len(b) == 109
    t1 = b[b["btype"] == 1]
    assert site_pairs(rows, t1) == lattice_pairs((4, 3, 3), (True, True, True)) and len(t1) == 108
    t2 = b[b["btype"] == 2]
    assert [(int(r["tag1"]), int(r["tag2"])) for r in t2] == [(1, 6)]
    assert np.all(b["tag1"] < b["tag2"])
    # pending: the reference state is not in a data file
    assert np.all(b["timer"] == 0) and np.all(b["r0"] == 0) and np.all(b["enabled"] == 0)
    assert sim.max_bond_created == pytest.approx(np.sqrt(2.0), rel=1e-15)


RHEO_DECK = """units lj
atom_style hybrid rheo bond
boundary p p f
comm_modify vel yes
read_data {path} group fromfile
pair_style zero 1.5
pair_coeff * *
bond_style rheo/shell t/form 0.5
bond_coeff * 1.0 0.15 0.1
fix 1 all rheo 1.5 quintic 0 surface/detection coordination 22 8
fix 5 all rheo/oxidation 1.1 1 1.0
timestep 0.001
run {nsteps}
"""


def test_lammps_file_hybrid_rheo_bond(rundir):
    s = run_deck("in.read", {}, text=RHEO_DECK.format(path=f"{LMP_DATA}/data.rheo_bond", nsteps=0))
    sim = s.sim
    assert (sim.natoms, sim.ntypes, sim.nbondtypes) == (27, 2, 2)
    assert np.array_equal(sim.box.lo, [0, 0, -0.5]) and np.array_equal(sim.box.hi, [3, 3, 2.5])
    rows = particles(sim)
    assert np.array_equal(rows["tag"], np.arange(1, 28))
    assert sorted(tuple(x) for x in rows["x"].tolist()) == sorted(itertools.product(range(3), range(3), range(3)))
    # solid (phase 1): the z = 0 layer, atoms 1-9 (set rheo/status 1 in the deck); the status column
    # of the file is the full status integer, its solid bit is the phase
    assert np.array_equal(rows["phase"], (rows["x"][:, 2] == 0).astype(np.int32))
    assert np.array_equal(np.flatnonzero(rows["phase"]) + 1, np.arange(1, 10))
    assert np.array_equal(rows["status"] & 1, rows["phase"])
    assert np.array_equal(np.flatnonzero(rows["type"] == 2) + 1, [4, 5, 6])
    assert np.array_equal(rows["mass"], np.where(rows["type"] == 2, 3.0, 1.0))
    assert np.array_equal(rows["v"], np.tile([0.25, 0.0, -0.125], (27, 1)))
    img = np.zeros((27, 3), dtype=np.int32)
    img[13] = [-1, 2, 0]
    assert np.array_equal(rows["image"], img)
    assert np.all(rows["mask"] & sim.groups.bit("fromfile"))
    b = bonds(sim)
    # the deck's bonds: nearest neighbours inside the solid layer (3x3, periodic in x and y), and 10-11
    assert site_pairs(rows, b[b["btype"] == 1]) == \
        lattice_pairs((3, 3, 3), (True, True, False), keep=lambda a: a[2] == 0)
    assert len(b) == 19 and np.count_nonzero(b["btype"] == 1) == 18
    assert [(int(r["tag1"]), int(r["tag2"])) for r in b[b["btype"] == 2]] == [(10, 11)]
    assert np.all(b["timer"] == 0) and np.all(b["enabled"] == 0)
    # and the system runs on (fix rheo integrates; oxidation adds pending bonds between surface atoms)
    s = run_deck("in.read", {}, text=RHEO_DECK.format(path=f"{LMP_DATA}/data.rheo_bond", nsteps=5))
    assert s.sim.step == 5 and len(bonds(s.sim)) >= 19


def test_lammps_file_fix_section_skipped(rundir):
    """data.rheo_bond has a section written by bond rheo/shell's fix property/atom: skipped with a note."""
    text = dio.read_text(f"{LMP_DATA}/data.rheo_bond")
    assert "bond_rheo_shell_fix_property_atom" in text
    df = dio.parse(text, "data.rheo_bond", "rheo/bond", 3, [("p", "p"), ("p", "p"), ("f", "f")])
    assert any("bond_rheo_shell_fix_property_atom" in n and "skipped" in n for n in df.notes)
    assert len(df.tag) == 27 and len(df.bond_tag1) == 19


# ---- round trip ---------------------------------------------------------------------------------------------
ROUND_TRIP = """units lj
atom_style {style}
boundary p p {zb}
lattice sc 1.0
region box block 0 4 0 3 -0.5 2.5 units box
create_box 2 box {bondtypes}
create_atoms 1 box
mass 1 1.0
mass 2 2.5
group two id 5:8
set group two type 2
velocity all set 0.1 -0.2 0.3
set atom 7 vx 1.5 vy 2.5 vz -3.5
displace_atoms two move 4.5 -3.25 0 units box
{phase}
pair_style zero 1.5
pair_coeff * *
{bonds}
timestep 0.005
run 20
{delete}
write_data data.rt
"""
BONDS = """create_bonds many all all 1 0.9 1.1
create_bonds single/bond 2 1 6
bond_style rheo/shell t/form 0.05
bond_coeff * 1.0 0.15 0.0"""


@pytest.mark.parametrize("style", ["atomic", "bond", "rheo", "rheo/thermal", "hybrid rheo bond", "hybrid bond rheo",
                                   "hybrid rheo/thermal bond", "hybrid bond rheo/thermal"])
def test_round_trip(rundir, style):
    has_bonds = "bond" in style
    deck = ROUND_TRIP.format(style=style, zb="f" if "rheo" in style else "p",
                             bondtypes="bond/types 2" if has_bonds else "",
                             phase=("set group two rheo/status 1\nset atom 3 rheo/rho 2.25" if "rheo" in style
                                    else "") + ("\nset atom 2 sph/e -0.75" if "thermal" in style else ""),
                             bonds=BONDS if has_bonds else "",
                             delete="delete_bonds two bond 1" if has_bonds else "")
    a = run_deck("in.write", {}, text=deck).sim
    assert not [f for f in os.listdir(".") if ".tmp" in f]
    zb = "f" if "rheo" in style else "p"
    b = run_deck("in.read", {}, text=f"units lj\natom_style {style}\nboundary p p {zb}\nread_data data.rt\n").sim
    assert (b.natoms, b.maxtag, b.ntypes, b.nbondtypes) == (a.natoms, a.maxtag, a.ntypes, a.nbondtypes)
    assert np.array_equal(b.box.lo, a.box.lo) and np.array_equal(b.box.hi, a.box.hi)
    assert np.array_equal(b.type_mass, a.type_mass)
    pa, pb = particles(a), particles(b)
    for field in ("tag", "type", "x", "v", "image", "mass", "phase"):
        assert np.array_equal(pa[field], pb[field]), field
    assert np.any(pa["image"] != 0)                  # displace_atoms moved group two across the boundaries
    if has_bonds:
        assert np.array_equal(pb["xref"], pb["x"] + pb["image"] * b.box.prd)
    if "rheo" in style:
        assert np.array_equal(np.flatnonzero(pb["phase"]) + 1, [5, 6, 7, 8])
        assert np.array_equal(pa["status"], pb["status"]) and np.array_equal(pa["rho"], pb["rho"])
        assert pb["rho"].tolist() == [1.0] * 2 + [2.25] + [1.0] * (len(pb) - 3)   # create_atoms gives rho 1
    if "thermal" in style:
        assert pb["esph"].tolist() == [0.0, -0.75] + [0.0] * (len(pb) - 2)
    if not has_bonds:
        return
    with open("data.rt") as fh:          # rheo/shell coefficients: comments (LAMMPS could not read the section)
        text = fh.read()
    assert "# bond_coeff 1 1.0 0.15 0.0\n# bond_coeff 2 1.0 0.15 0.0\n" in text and "Bond Coeffs" not in text
    ba, bb = bonds(a), bonds(b)
    live = ba[ba["btype"] > 0]
    assert np.any(ba["btype"] == 0)                  # delete_bonds turned some off: not written
    assert np.any(live["enabled"] == 1)              # and the others enabled during the run
    assert np.array_equal(bb[["tag1", "tag2", "btype"]], live[["tag1", "tag2", "btype"]])
    assert np.all(bb["timer"] == 0) and np.all(bb["r0"] == 0) and np.all(bb["enabled"] == 0)
    # the ghost cutoff must cover the longest bond of the file (minimum image)
    pos = {int(t): x for t, x in zip(pa["tag"], pa["x"])}
    d = a.box.minimum_image(np.array([pos[int(i)] - pos[int(j)] for i, j in zip(live["tag1"], live["tag2"])]))
    assert b.max_bond_created == pytest.approx(np.sqrt((d * d).sum(axis=1)).max(), rel=1e-12)


def test_round_trip_runs_on(rundir):
    """A system read from a data file runs: its pending bonds form again after t/form."""
    deck = ROUND_TRIP.format(style="bond", zb="p", bondtypes="bond/types 2", phase="", bonds=BONDS, delete="")
    run_deck("in.write", {}, text=deck)
    s = run_deck("in.read", {}, text="units lj\natom_style bond\nread_data data.rt\npair_style zero 1.5\n"
                                      "pair_coeff * *\nbond_style rheo/shell t/form 0.05\nbond_coeff * 1.0 0.15 0.0\n"
                                      "timestep 0.005\nrun 11\n")
    b = bonds(s.sim)
    assert len(b) and np.all(b["enabled"] == 1)


def test_write_keeps_old_file_on_failure(rundir, monkeypatch):
    """The file is written under a temporary name and renamed: a failure leaves the old file."""
    put("data.keep", "old contents\n")

    def fail(src, dst):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(dio.os, "replace", fail)
    deck = ROUND_TRIP.format(style="atomic", zb="p", bondtypes="", phase="", bonds="", delete="")
    deck = deck.replace("write_data data.rt", "write_data data.keep")
    with pytest.raises(DeckError, match="cannot write data file 'data.keep': No space left on device"):
        run_deck("in.write", {}, text=deck)
    COMM.Barrier()
    with open("data.keep") as fh:
        assert fh.read() == "old contents\n"
    assert not [f for f in os.listdir(".") if ".tmp" in f]


@conftest.serial_only()
@pytest.mark.skipif(LAMMPS is None, reason=LAMMPS_HOWTO)
def test_lammps_reads_pshell_file(rundir):
    """LAMMPS reads what pshell writes, and writes back the same atoms and bonds."""
    deck = ROUND_TRIP.format(style="hybrid rheo bond", zb="f", bondtypes="bond/types 2",
                             phase="set group two rheo/status 1", bonds=BONDS, delete="delete_bonds two bond 1")
    run_deck("in.write", {}, text=deck)
    put("in.lmp", "units lj\natom_style hybrid rheo bond\nboundary p p f\nread_data data.rt\n"
                  "write_data data.lmp nofix\n")
    exe, env = LAMMPS
    r = subprocess.run([exe, "-in", "in.lmp", "-log", "none"], capture_output=True, text=True, timeout=60, env=env)
    assert r.returncode == 0, r.stdout + r.stderr
    bnd = [("p", "p"), ("p", "p"), ("f", "f")]
    ours = dio.parse(dio.read_text("data.rt"), "data.rt", "rheo/bond", 3, bnd)
    theirs = dio.parse(dio.read_text("data.lmp"), "data.lmp", "rheo/bond", 3, bnd)
    o, t = np.argsort(ours.tag), np.argsort(theirs.tag)
    for field in ("tag", "type", "x", "v", "image", "status"):
        assert np.array_equal(getattr(ours, field)[o], getattr(theirs, field)[t]), field
    assert ours.masses == theirs.masses
    ob = sorted(zip(ours.bond_tag1.tolist(), ours.bond_tag2.tolist(), ours.bond_type.tolist()))
    tb = sorted(zip(theirs.bond_tag1.tolist(), theirs.bond_tag2.tolist(), theirs.bond_type.tolist()))
    assert ob == tb and len(ob) > 0


# ---- hand-written files: format rules ---------------------------------------------------------------------
GOOD = """# a hand-written file: comments, blank lines, sections in any order
  6 atoms      # trailing comment
2 bonds
1 atom types
1 bond types
1 extra bond per atom

0 3 xlo xhi
0 3 ylo yhi
0 3 zlo zhi

Velocities

6 0 0 6
1 0 0 1

2 0 0 2
3 0 0 3
4 0 0 4
5 0 0 5

Atoms # bond

# wrapped into the periodic box on reading, with the image flags updated
1 0 1 0.5 0.5 0.5
2 0 1 3.5 0.5 0.5
3 0 1 -0.5 0.5 0.5   # an atom left of the box
4 0 1 0.5 6.5 0.5
5 0 1 0.5 0.5 3.0
6 0 1 1.5 1.5 1.5

Bonds

1 1 2 1      # atom1 > atom2: stored as 1-2
2 1 6 5
"""


def test_format_rules(rundir):
    put("data.good", GOOD)
    sim = run_deck("in.read", {}, text="atom_style bond\nread_data data.good\nmass 1 2.0\n").sim
    rows = particles(sim)
    assert np.array_equal(rows["v"][:, 2], np.arange(1, 7))
    assert np.allclose(rows["x"], [[0.5, 0.5, 0.5], [0.5, 0.5, 0.5], [2.5, 0.5, 0.5], [0.5, 0.5, 0.5],
                                   [0.5, 0.5, 0.0], [1.5, 1.5, 1.5]], rtol=0, atol=1e-15)
    assert rows["image"].tolist() == [[0, 0, 0], [1, 0, 0], [-1, 0, 0], [0, 2, 0], [0, 0, 1], [0, 0, 0]]
    assert np.allclose(rows["xref"], [[0.5, 0.5, 0.5], [3.5, 0.5, 0.5], [-0.5, 0.5, 0.5], [0.5, 6.5, 0.5],
                                      [0.5, 0.5, 3.0], [1.5, 1.5, 1.5]], rtol=0, atol=1e-15)
    assert np.all(rows["mass"] == 2.0)
    b = bonds(sim)
    assert b[["tag1", "tag2"]].tolist() == [(1, 2), (5, 6)]
    # minimum image: atoms 1 and 2 are at the same wrapped place, 5 and 6 are (1, 1, 1.5) apart
    assert sim.max_bond_created == pytest.approx(np.sqrt(4.25), rel=1e-15)


def test_2d_file(rundir):
    put("data.2d", "title\n\n2 atoms\n1 atom types\n0 2 xlo xhi\n0 2 ylo yhi\n-0.5 0.5 zlo zhi\n\n"
                   "Masses\n\n1 1.5\n\nAtoms # atomic\n\n1 1 0.5 0.5 0.0\n2 1 1.5 0.5 0.0\n")
    sim = run_deck("in.read", {}, text="dimension 2\nread_data data.2d\n").sim
    assert sim.atom_style == "atomic" and sim.natoms == 2 and np.all(particles(sim)["x"][:, 2] == 0)


def test_coefficients_given_to_defined_styles(rundir):
    """Pair/Bond Coeffs go to styles defined before read_data; pshell defines styles only after the box,
    so this is exercised on the helper directly."""
    s = run_deck("in.box", {}, text="atom_style bond\nregion b block 0 2 0 2 0 2\ncreate_box 2 b bond/types 1\n"
                                     "pair_style lj/cut 2.5\nbond_style rheo/shell t/form 1\n")
    summary = {"pair": (None, [(20, ["1", "1.0", "1.1"]), (21, ["2", "0.5", "0.9"])]),
               "pairij": ("lj/cut", [(30, ["1", "2", "0.7", "1.0", "2.0"])]),
               "bond": ("rheo/shell", [(40, ["1", "2.0", "0.2", "0.5"])])}
    cdata._apply_coeffs(s.deck, "data.x", summary, nocoeff=False)
    pair, bond = s.sim.pair, s.sim.bond_style
    assert pair.coeffs[(1, 1)] == [1.0, 1.1, 2.5] and pair.coeffs[(2, 2)] == [0.5, 0.9, 2.5]
    assert pair.coeffs[(1, 2)] == [0.7, 1.0, 2.0]
    assert (bond.k[1], bond.ecrit[1], bond.gamma[1]) == (2.0, 0.2, 0.5) and bond.setflag[1]
    with pytest.raises(DeckError, match=r"data.x:50: Pair Coeffs: .*expected I J epsilon sigma"):
        cdata._apply_coeffs(s.deck, "data.x", {"pair": (None, [(50, ["1"])]), "pairij": (None, []),
                                               "bond": (None, [])}, nocoeff=False)


# ---- errors --------------------------------------------------------------------------------------------------
HEAD = "title\n\n{n} atoms\n{nb} bonds\n1 atom types\n1 bond types\n\n0 4 xlo xhi\n0 4 ylo yhi\n0 4 zlo zhi\n"
ATOMS3 = "\nAtoms # bond\n\n1 0 1 0.5 0.5 0.5\n2 0 1 1.5 0.5 0.5\n3 0 1 2.5 0.5 0.5\n"
BONDS2 = "\nBonds\n\n1 1 1 2\n2 1 2 3\n"

# (file text, deck atom_style, boundary, expected message without the deck's "in.read:2: read_data: " prefix,
#  exception class)
ERRORS = {
    "columns": (HEAD.format(n=3, nb=0) + "\nAtoms # bond\n\n1 0 1 0.5 0.5 0.5\n2 0 1 1.5 0.5\n3 0 1 2.5 0.5 0.5\n",
                "bond", "p p p", "data.bad:15: Atoms: expected 6 values (id mol type x y z) or 9 with image flags "
                "ix iy iz, got 5", DeckError),
    "columns_atomic": ("title\n\n2 atoms\n1 atom types\n0 4 xlo xhi\n0 4 ylo yhi\n0 4 zlo zhi\n\nAtoms\n\n"
                       "1 1 0.5 0.5 0.5\n2 1 1.5 0.5\n", "atomic", "p p p",
                       "data.bad:12: Atoms: expected 5 values (id type x y z) or 8 with image flags ix iy iz, got 4",
                       DeckError),
    "image_flags_some_lines": (HEAD.format(n=3, nb=0) + "\nAtoms\n\n1 0 1 0.5 0.5 0.5 0 0 1\n2 0 1 1.5 0.5 0.5\n"
                               "3 0 1 2.5 0.5 0.5 0 0 0\n", "bond", "p p p",
                               "data.bad:15: Atoms: expected 9 values (id mol type x y z ix iy iz, as on the first "
                               "line), got 6", DeckError),
    "not_a_number": (HEAD.format(n=3, nb=0) + ATOMS3.replace("1.5 0.5 0.5", "1.5 abc 0.5"), "bond", "p p p",
                     "data.bad:15: Atoms: expected a number for y, got 'abc'", DeckError),
    "not_an_integer": (HEAD.format(n=3, nb=0) + ATOMS3.replace("2 0 1 1.5", "2 0 1.5 1.5"), "bond", "p p p",
                       "data.bad:15: Atoms: expected an integer for type, got '1.5'", DeckError),
    "missing_atom": (HEAD.format(n=3, nb=2) + ATOMS3 + BONDS2.replace("2 1 2 3", "2 1 2 99"), "bond", "p p p",
                     "data.bad:21: bond 2 refers to atom 99, which does not exist", DeckError),
    "self_bond": (HEAD.format(n=3, nb=2) + ATOMS3 + BONDS2.replace("2 1 2 3", "2 1 2 2"), "bond", "p p p",
                  "data.bad:21: Bonds: bond 2 joins atom 2 to itself", DeckError),
    "bond_type": (HEAD.format(n=3, nb=2) + ATOMS3 + BONDS2.replace("2 1 2 3", "2 3 2 3"), "bond", "p p p",
                  "data.bad:21: Bonds: bond type 3 is out of range 1..1 (header: 1 bond types)", DeckError),
    "duplicate_id": (HEAD.format(n=3, nb=0) + ATOMS3.replace("3 0 1 2.5", "1 0 1 2.5"), "bond", "p p p",
                     "data.bad:16: Atoms: atom id 1 appears twice (first on line 14)", DeckError),
    "atom_type": (HEAD.format(n=3, nb=0) + ATOMS3.replace("3 0 1 2.5", "3 0 2 2.5"), "bond", "p p p",
                  "data.bad:16: Atoms: atom type 2 is out of range 1..1 (header: 1 atom types)", DeckError),
    "too_few_atoms": (HEAD.format(n=4, nb=2) + ATOMS3 + BONDS2, "bond", "p p p",
                      "data.bad:18: Atoms: expected 4 lines (header: 4 atoms), got 3 before the Bonds section",
                      DeckError),
    "file_ends": (HEAD.format(n=4, nb=0) + ATOMS3, "bond", "p p p",
                  "data.bad: Atoms: expected 4 lines (header: 4 atoms), the file ended after 3", DeckError),
    "too_many_atoms": (HEAD.format(n=2, nb=0) + ATOMS3, "bond", "p p p",
                       "data.bad:16: Atoms: more lines than the 2 expected (header: 2 atoms)", DeckError),
    "no_bonds_section": (HEAD.format(n=3, nb=2) + ATOMS3, "bond", "p p p",
                         "data.bad: no Bonds section (header: 2 bonds)", DeckError),
    "unknown_section": (HEAD.format(n=3, nb=0) + ATOMS3 + "\nCharges\n\n1 0.5\n", "bond", "p p p",
                        "data.bad:18: unknown section 'Charges' (expected one of Masses, Atoms, Velocities, Bonds, "
                        "Pair Coeffs, PairIJ Coeffs, Bond Coeffs)", DeckError),
    "second_section": (HEAD.format(n=3, nb=0) + ATOMS3 + ATOMS3, "bond", "p p p",
                       "data.bad:18: a second Atoms section (the first is on line 12)", DeckError),
    "unknown_header": ("title\n\n3 atomz\n", "bond", "p p p",
                       "data.bad:3: unknown header keyword 'atomz' (expected atoms, bonds, atom types, bond types, "
                       "xlo xhi, ylo yhi, zlo zhi)", DeckError),
    "bad_bounds": ("title\n\n0 atoms\n1 atom types\n4 0 xlo xhi\n", "bond", "p p p",
                   "data.bad:5: xlo xhi: expected lo < hi, got 4 0", DeckError),
    "triclinic": (HEAD.format(n=3, nb=0) + "0.5 0 0 xy xz yz\n" + ATOMS3, "bond", "p p p",
                  "data.bad:11: pshell does not implement 'triclinic boxes ('xy xz yz')' (orthogonal boxes only)",
                  NotImplementedInPshell),
    "angles": (HEAD.format(n=3, nb=0) + "2 angles\n" + ATOMS3, "bond", "p p p",
               "data.bad:11: pshell does not implement 'angles in data files (2 angles)' (bonds only)",
               NotImplementedInPshell),
    "angles_section": (HEAD.format(n=3, nb=0) + ATOMS3 + "\nAngles\n\n1 1 1 2 3\n", "bond", "p p p",
                       "data.bad:18: pshell does not implement 'the data file section 'Angles'' (bonds only)",
                       NotImplementedInPshell),
    "style_comment": (HEAD.format(n=3, nb=0) + ATOMS3, "atomic", "p p p",
                      "data.bad:12: Atoms: the section is for atom_style bond but the deck's atom_style is atomic "
                      "(set the matching atom_style before read_data)", DeckError),
    "bonds_in_atomic": ("title\n\n1 atoms\n1 bonds\n1 atom types\n1 bond types\n0 4 xlo xhi\n\nAtoms\n\n"
                        "1 1 0.5 0.5 0.5\n", "atomic", "p p p",
                        "data.bad: no Bonds section (header: 1 bonds)", DeckError),
    "outside_fixed": (HEAD.format(n=3, nb=0) + ATOMS3.replace("2.5 0.5 0.5", "2.5 0.5 4.5"), "bond", "p p f",
                      "data.bad:16: Atoms: atom 3 has z = 4.5, outside the fixed boundary zlo zhi = 0 4", DeckError),
    "velocity_atom": (HEAD.format(n=3, nb=0) + ATOMS3 + "\nVelocities\n\n1 0 0 0\n2 0 0 0\n7 0 0 0\n", "bond",
                      "p p p", "data.bad:22: Velocities: atom 7 does not exist (not in the Atoms section)",
                      DeckError),
    "mass": (HEAD.format(n=3, nb=0) + "\nMasses\n\n1 -1\n" + ATOMS3, "bond", "p p p",
             "data.bad:14: Masses: mass must be > 0, got -1", DeckError),
}


@pytest.mark.parametrize("case", sorted(ERRORS))
def test_errors(rundir, case):
    text, style, boundary, message, cls = ERRORS[case]
    put("data.bad", text)
    with pytest.raises(cls) as info:
        run_deck("in.read", {}, text=f"atom_style {style}\nboundary {boundary}\nread_data data.bad\n")
    assert str(info.value) == f"in.read:3: read_data: {message}"


def test_errors_without_a_file(rundir):
    with pytest.raises(DeckError, match=r"^in.read:1: read_data: cannot open data file 'data.none': No such file"):
        run_deck("in.read", {}, text="read_data data.none\n")
    put("data.ok", "title\n\n0 atoms\n1 atom types\n")
    with pytest.raises(DeckError, match="the simulation box already exists; reading a data file into an existing "
                                        "system .* is not implemented"):
        run_deck("in.read", {}, text="region b block 0 1 0 1 0 1\ncreate_box 1 b\nread_data data.ok\n")
    with pytest.raises(NotImplementedInPshell, match="read_data add"):
        run_deck("in.read", {}, text="read_data data.ok add append\n")
    with pytest.raises(DeckError, match="write_data: unknown keyword 'foo'"):
        run_deck("in.read", {}, text="read_data data.ok\nwrite_data data.out foo\n")


@conftest.serial_only()
def test_error_from_the_command_line_at_two_ranks(rundir):
    """One error case through ``mpirun -n 2 python -m pshell``: one line, non-zero status, no hang."""
    text, style, boundary, message, _ = ERRORS["missing_atom"]
    put("data.bad", text)
    put("in.bad", f"atom_style {style}\nboundary {boundary}\nread_data data.bad\nrun 10\n")
    if shutil.which(conftest.mpirun()) is None:
        pytest.skip("mpirun not found")
    t0 = time.monotonic()
    r = conftest.run_pshell(["in.bad", "-log", "none"], nprocs=2, cwd=rundir, timeout=20)
    assert time.monotonic() - t0 < 20
    assert r.returncode != 0
    errors = [line for line in r.stderr.splitlines() if line.startswith("ERROR")]
    assert errors == [f"ERROR: in.bad:3: read_data: {message}"], r.stderr
    assert "Traceback" not in r.stderr + r.stdout


def test_keywords_and_variants(rundir):
    """extra/atom/types, extra/bond/types, a gzipped file, 'Atoms # hybrid bond rheo' column order, a fix
    section skipped with the fix keyword, extra/.../per/atom ignored."""
    text = ("title\n\n2 atoms\n1 bonds\n1 atom types\n1 bond types\n0 4 xlo xhi\n0 4 ylo yhi\n0 4 zlo zhi\n\n"
            "Masses\n\n1 1.0\n\n"
            "Atoms # hybrid bond rheo\n\n1 1 0.5 0.5 0.5 7 17 1.0\n2 1 1.5 0.5 0.5 7 4 1.0\n\n"
            "Stuff\n\n1 2 3\n2 3 4\n\nBonds\n\n1 1 1 2\n")
    if COMM.Get_rank() == 0:
        import gzip
        with gzip.open("data.var.gz", "wt") as fh:
            fh.write(text)
    COMM.Barrier()
    sim = run_deck("in.read", {}, text="atom_style hybrid rheo bond\nread_data data.var.gz extra/atom/types 2 "
                                        "extra/bond/types 1 extra/bond/per/atom 4 fix F NULL Stuff\n").sim
    assert (sim.ntypes, sim.nbondtypes) == (3, 2)
    rows = particles(sim)
    assert rows["phase"].tolist() == [1, 0] and rows["status"].tolist() == [17, 4]
    assert [tuple(r) for r in bonds(sim)[["tag1", "tag2", "btype"]].tolist()] == [(1, 2, 1)]
    with pytest.raises(DeckError, match=r"data.var.gz:\d+: unknown section 'Stuff'"):
        run_deck("in.read", {}, text="atom_style hybrid rheo bond\nread_data data.var.gz\n")


COEFF_DECK = """units lj
atom_style bond
boundary f f f
newton on off
comm_modify vel yes
region box block -3 3 -3 3 -3 3
create_box 1 box bond/types 2 extra/bond/per/atom 2
create_atoms 1 single -0.5 0 0
create_atoms 1 single 0.5 0 0
create_atoms 1 single 0.5 1 0
mass 1 1.0
pair_style zero 1.5
pair_coeff * *
special_bonds lj 0 1 1 coul 1 1 1
{style}
create_bonds single/bond 1 1 2
create_bonds single/bond 2 2 3
write_data data.coeffs
"""


@pytest.mark.parametrize("style,coeffs,header,lines", [
    ("bond_style rheo/shell t/form 1", ["bond_coeff * 1.0 0.15 0.0"], "rheo/shell",
     ["1 1.0 0.15 0.0", "2 1.0 0.15 0.0"]),
    ("bond_style bpm/spring", ["bond_coeff 1 2.0 0.1 0.25", "bond_coeff 2 3.0 0.2 0.5"], "bpm/spring",
     ["1 2.0 0.1 0.25", "2 3.0 0.2 0.5"]),
    ("bond_style bpm/spring volume/factor yes", ["bond_coeff * 2.0 0.1 0.25 0.75"], "bpm/spring",
     ["1 2.0 0.1 0.25 0.75", "2 2.0 0.1 0.25 0.75"]),
    ("bond_style hybrid bpm/spring rheo/shell t/form 1", ["bond_coeff 1 bpm/spring 2.0 0.1 0.25",
                                                          "bond_coeff 2 rheo/shell 1.0 0.15 0.0"], "hybrid",
     ["1 bpm/spring 2.0 0.1 0.25", "2 rheo/shell 1.0 0.15 0.0"]),
])
def test_write_data_names_the_bond_style_of_its_coefficients(rundir, style, coeffs, header, lines):
    """write_data's commented bond coefficients name the deck's bond style (they said rheo/shell for
    every style) and hold that style's values, which read back as bond_coeff lines of the same style."""
    run_deck("in.coeffs", {}, text=COEFF_DECK.format(style="\n".join([style] + coeffs)))
    text = open("data.coeffs").read()
    assert f"# bond_style {header} coefficients" in text
    got = [ln[len("# bond_coeff "):] for ln in text.splitlines() if ln.startswith("# bond_coeff ")]
    assert got == lines
    # the lines are valid bond_coeff commands for the style they name
    back = run_deck("in.back", {}, text=COEFF_DECK.format(style="\n".join([style] + ["bond_coeff " + g for g in got]))
                    .replace("write_data data.coeffs", "run 0"))
    bs = back.sim.bond_style
    assert [" ".join(v if isinstance(v, str) else repr(float(v)) for v in bs.coeff_values(t)) for t in (1, 2)] == \
        [g.split(" ", 1)[1] for g in got]
