"""Per-atom field registry, atom styles, status bits, generic ghost exchanges, restarts and data files
of the rheo styles (issue 12, Deliver 0 and 1).

In-process tests run on MPI.COMM_WORLD: the serial suite checks 1 rank, the 2-rank suite 2 ranks.
LAMMPS references: ``tests/data/lammps_data/atom_styles`` (written by LAMMPS 22 Jul 2025, see its
``make.sh``).
"""

import os

import h5py
import json
import numpy as np
import pytest
from mpi4py import MPI

from conftest import serial_only
from lammps_refs import run_deck
from pshell.errors import DeckError
from pshell.io import datafile as dio
from pshell.kernels import surface as ksurf
from pshell.state import fields as fl
from pshell.state import status as st
from pshell.state.particles import Particles

COMM = MPI.COMM_WORLD
HERE = os.path.dirname(os.path.abspath(__file__))
STYLES_DATA = os.path.join(HERE, "data", "lammps_data", "atom_styles")

# LAMMPS's lists, typed from atom_vec_rheo.cpp / atom_vec_rheo_thermal.cpp (22 Jul 2025), independent of
# pshell's tables: fields_grow, fields_border, fields_reverse and what force_clear zeroes
LAMMPS_RHEO = {"grow": ["status", "rho", "drho", "pressure", "viscosity"], "border": ["status", "rho"],
               "reverse": ["drho"], "clear": ["drho"]}
LAMMPS_THERMAL = {"grow": ["status", "rho", "drho", "pressure", "viscosity", "temperature", "esph", "heatflow",
                           "conductivity"],
                  "border": ["status", "rho", "esph"], "reverse": ["drho", "heatflow"], "clear": ["drho", "heatflow"]}


def _style_store(style):
    p = Particles()
    p.set_style(style)
    return p


@pytest.mark.parametrize("style,ref", [("rheo", LAMMPS_RHEO), ("rheo/thermal", LAMMPS_THERMAL),
                                       ("rheo/bond", LAMMPS_RHEO), ("bond/rheo/thermal", LAMMPS_THERMAL)])
def test_rheo_styles_carry_lammps_fields(style, ref):
    p = _style_store(style)
    extra = [n for n in p.fields if n not in fl.CORE and n != "xref"]
    assert extra == ref["grow"]
    assert [n for n in p.names_with("border") if n in ref["grow"]] == ref["border"]
    assert [n for n in p.names_with("reverse") if n != "f"] == ref["reverse"]
    assert [n for n in p.names_with("clear") if n != "f"] == ref["clear"]
    assert p.has("xref") == ("bond" in style)


def test_shell_only_scene_allocates_no_rheo_array(rundir):
    """Deliver 8: an atom_style bond scene with rheo/shell bonds holds, migrates and sends no SPH field."""
    deck = """units lj
atom_style bond
boundary p p p
lattice sc 1.0
region box block 0 4 0 4 0 4
create_box 1 box bond/types 1 extra/bond/per/atom 6
create_atoms 1 box
mass 1 1.0
pair_style zero 1.5
pair_coeff * *
create_bonds many all all 1 0.9 1.1
bond_style rheo/shell t/form 0.01
bond_coeff 1 1.0 0.1 0.1
velocity all create 0.01 12345 loop geom
fix 1 all nve
run 20
"""
    sim = run_deck("in.shell", {}, text=deck).sim
    p = sim.particles
    assert list(p.fields) == list(fl.CORE) + ["xref"]
    assert p.migrate_dtype.names == tuple(fl.CORE) + ("xref",)
    assert p.border_dtype.names == ("tag", "type", "mask", "x", "v", "mass", "xref")
    for name in ("status", "rho", "drho", "rsurface", "coord", "phase"):
        assert not hasattr(p, name), name


def test_a_second_atom_style_replaces_the_first(rundir):
    sim = run_deck("in.two", {}, text="atom_style rheo/thermal\natom_style bond\n").sim
    assert list(sim.particles.fields) == list(fl.CORE) + ["xref"]


def test_add_field_is_one_call_and_grows_with_the_store():
    p = _style_store("rheo")
    p.nlocal = 3
    p.add_field("gradv_test", np.float64, (3, 3), border=True)
    assert p.gradv_test.shape == (p.capacity, 3, 3) and "gradv_test" in p.border_dtype.names
    p.add_field("gradv_test")                      # again: kept as it is
    p.gradv_test[:3] = 1.5
    p.ensure_capacity(10 * p.capacity)
    assert p.gradv_test.shape[0] == p.capacity and np.all(p.gradv_test[:3] == 1.5)
    with pytest.raises(ValueError, match="already allocated"):
        p.add_field("gradv_test", np.float64, (3,))
    q = _style_store("rheo")                       # another store (scene) may lay it out differently
    q.add_field("gradv_test", np.float64, (3,))
    assert q.gradv_test.shape == (q.capacity, 3)
    with pytest.raises(ValueError, match="per-atom field 'rho' is"):
        q.add_field("rho", np.float64, (2,))       # a field every rheo store has keeps its layout


def test_status_masks_are_lammps_bits():
    # fix_rheo.h: the unsigned masks, compared as 32-bit patterns
    assert st.OPTIONSMASK & 0xFFFFFFFF == 0xFFFFFC3F
    assert st.SURFACEMASK & 0xFFFFFFFF == 0xFFFFFFC3
    assert st.PHASEMASK & 0xFFFFFFFF == 0xFFFFFFFC
    bits = [st.SOLID, st.BULK, st.LAYER, st.SURFACE, st.SPLASH, st.NO_SHIFT, st.NO_INTEGRATION, st.FREEZING,
            st.MELTING]
    assert bits == [1, 4, 8, 16, 32, 64, 128, 256, 512]
    assert np.int32(st.OPTIONSMASK) == st.OPTIONSMASK       # fits an int32 status word


def test_classify_sets_only_the_surface_class():
    """Phase and temporary bits survive surface classification; the old class is replaced."""
    coord = np.array([30, 30, 10, 2, 30], dtype=np.int32)
    mask = np.array([1, 1, 1, 1, 2], dtype=np.int64)       # row 4 outside the group (bit 0)
    status = np.array([st.SOLID | st.NO_SHIFT | st.SURFACE, st.MELTING | st.SPLASH, st.FREEZING | st.BULK,
                       st.LAYER, st.NO_SHIFT | st.BULK | st.SOLID], dtype=np.int32)
    rsurf = np.full(5, 7.0)
    nopen = ksurf.classify(coord, mask, 1, 5, 22, 8, 1.5, status, rsurf)
    assert status.tolist() == [st.SOLID | st.NO_SHIFT | st.BULK, st.MELTING | st.BULK, st.FREEZING | st.SURFACE,
                               st.SPLASH, st.NO_SHIFT | st.SOLID]
    assert rsurf.tolist() == [1.5, 1.5, 0.0, 0.0, 0.0] and nopen == 1


def _gathered(sim):
    """Every field of every atom (all ranks), sorted by tag."""
    p = sim.particles
    rows = sim.par.allgather_rows(p.pack(np.arange(p.nlocal)))
    return rows[np.argsort(rows["tag"])]


def _ghosts_match_owners(sim, names):
    p = sim.particles
    n, nall = p.nlocal, p.nall
    own = _gathered(sim)
    row = np.searchsorted(own["tag"], p.tag[n:nall])
    for name in names:
        assert np.array_equal(getattr(p, name)[n:nall], own[name][row]), name


SURFACE_DECK = """units lj
atom_style hybrid rheo/thermal bond
boundary p p p
comm_modify vel yes
lattice sc 1.0
region box block 0 8 0 4 0 4
create_box 1 box bond/types 1
create_atoms 1 box
mass 1 1.0
variable r atom 1+0.001*id
variable e atom 0.5*id
set group all rheo/rho v_r
set group all sph/e v_e
region low block INF INF INF INF INF 1.5
set region low rheo/status 1
pair_style zero 1.5
pair_coeff * *
fix 1 all rheo 1.5 quintic 0 surface/detection coordination 22 8
velocity all create 0.05 4928 loop geom
timestep 0.005
"""


def test_forward_and_reverse_of_field_tuples(rundir):
    s = run_deck("in.fw", {}, text=SURFACE_DECK + "run 5\n")
    sim = s.sim
    p, ex = sim.particles, sim.exchange
    n, nall = p.nlocal, p.nall
    assert p.nghost > 0
    # scramble the ghosts, then one tuple exchange restores the owners' values
    for name in ("v", "status", "rho", "esph"):
        getattr(p, name)[n:nall] = -7
    ex.forward(("v", "status", "rho", "esph"))
    _ghosts_match_owners(sim, ("v", "status", "rho", "esph"))
    # reverse: every ghost row contributes 1 (f) and 2 (drho) to its owner; the owner's total is its ghost count
    p.f[:nall] = 0.0
    p.drho[:nall] = 0.0
    p.f[n:nall] = 1.0
    p.drho[n:nall] = 2.0
    ex.reverse(("f", "drho"), "sum")
    tags = sim.par.allgather(p.tag[n:nall].copy())
    copies = np.bincount(np.concatenate(tags), minlength=sim.maxtag + 1)
    assert np.array_equal(p.f[:n], np.repeat(copies[p.tag[:n]][:, None], 3, axis=1).astype(float))
    assert np.array_equal(p.drho[:n], 2.0 * copies[p.tag[:n]])
    s.close()


@pytest.mark.parametrize("style", ["rheo", "rheo/thermal", "hybrid rheo/thermal bond"])
def test_restart_continues_every_field_bitwise(rundir, style):
    """run 40 == run 20, write_restart, (new session) read_restart, run 20: every field of the store,
    bitwise, with rho, status and esph set per atom and surface detection running."""
    deck = SURFACE_DECK.replace("hybrid rheo/thermal bond", style)
    if "thermal" not in style:
        deck = deck.replace("set group all sph/e v_e\n", "")
    if "bond" not in style:
        deck = deck.replace(" bond/types 1", "")
    fix = "fix 1 all rheo 1.5 quintic 0 surface/detection coordination 22 8\n"
    rest = fix + "timestep 0.005\n"
    one = run_deck("one.in", {}, text=deck + "run 40\n")
    run_deck("a.in", {}, text=deck + "run 20\nwrite_restart r.h5\n")
    two = run_deck("b.in", {}, text="read_restart r.h5\npair_style zero 1.5\npair_coeff * *\n" + rest + "run 20\n")
    a, b = _gathered(one.sim), _gathered(two.sim)
    assert a.dtype == b.dtype
    for name in a.dtype.names:
        assert np.array_equal(a[name], b[name]), name
    assert np.any(a["status"] & st.SOLID) and np.any(a["status"] & st.SURFACE) and np.unique(a["rho"]).size == len(a)
    with h5py.File("r.h5", "r") as f:
        assert int(f.attrs["version"]) == 3
        names = [d["name"] for d in json.loads(f.attrs["fields"])]
    assert names == list(a.dtype.names)


@serial_only()
def test_restart_of_the_previous_layout_still_loads(rundir):
    """A version-2 file (every field for every style, the phase in its own column) loads: the phase
    goes into the status word's phase bits, the old surface class is kept."""
    run_deck("a.in", {}, text=SURFACE_DECK.replace("hybrid rheo/thermal bond", "hybrid rheo bond")
             .replace("set group all sph/e v_e\n", "") + "run 5\nwrite_restart r.h5\n")
    with h5py.File("r.h5", "r+") as f:
        new = f["particles"][:]
        old_dtype = np.dtype(new.dtype.descr + [("phase", np.int32)])
        old = np.zeros(len(new), dtype=old_dtype)
        for name in new.dtype.names:
            old[name] = new[name]
        old["phase"] = new["status"] & 1
        old["status"] = new["status"] & ~1 | (new["status"] & 1)     # v2 kept the solid bit in both
        del f["particles"]
        f.create_dataset("particles", data=old)
        del f.attrs["fields"]
        f.attrs["version"] = 2
    b = run_deck("b.in", {}, text="read_restart r.h5\n")
    rows = _gathered(b.sim)
    assert "phase" not in rows.dtype.names
    assert np.array_equal(rows["status"], new["status"]) and np.array_equal(rows["rho"], new["rho"])


def _atoms_lines(path):
    lines = open(path).read().splitlines()
    i = next(k for k, ln in enumerate(lines) if ln.startswith("Atoms"))
    j = next(k for k in range(i + 2, len(lines)) if not lines[k].strip())
    rows = sorted([float(w) for w in ln.split()] for ln in lines[i + 2:j])
    return lines[i], rows


LAMMPS_FILES = {"rheo": "data.rheo", "rheo/thermal": "data.rheo-thermal", "hybrid rheo bond": "data.hybrid_rheo_bond",
                "hybrid bond rheo": "data.hybrid_bond_rheo", "hybrid rheo/thermal bond": "data.hybrid_rheo-thermal_bond",
                "hybrid bond rheo/thermal": "data.hybrid_bond_rheo-thermal"}


@pytest.mark.parametrize("style", sorted(LAMMPS_FILES))
def test_lammps_data_file_reads_and_writes_back(rundir, style):
    """LAMMPS's write_data of each style: values as the deck set them (make.sh), and pshell's
    write_data gives the same Atoms section (header comment, columns and values; pshell writes floats
    as Python's shortest repr, "1.0" where LAMMPS writes "1", so values are compared as numbers)."""
    path = os.path.join(STYLES_DATA, LAMMPS_FILES[style])
    s = run_deck("in.rd", {}, text=f"units lj\natom_style {style}\nread_data {path}\nwrite_data back.data\n")
    rows = _gathered(s.sim)
    assert rows["tag"].tolist() == [1, 2, 3, 4] and rows["type"].tolist() == [1, 1, 1, 2]
    assert rows["status"].tolist() == [1, 0, 0, 0]
    assert rows["rho"].tolist() == [1.0, 2.5, 1.0, 1.0]
    if "thermal" in style:
        assert rows["esph"].tolist() == [0.0, 3.25, -0.125, 0.0]
    assert rows["image"][2].tolist() == [1, -1, 0]
    assert np.array_equal(rows["x"][:, 2], [0.3] * 4)
    if COMM.Get_rank() == 0:
        assert _atoms_lines("back.data") == _atoms_lines(path)


@serial_only()
def test_set_rheo_status_overwrites_the_word_as_lammps(rundir):
    """LAMMPS (data.rheo_surface*): after surface detection every atom is SURFACE (16); set rheo/status
    then stores the value itself, clearing the surface class, as set.cpp does."""
    deck = open(os.path.join(STYLES_DATA, "in.rheo_surface")).read()
    deck = deck.replace("pair_style rheo 3.0", "pair_style zero 3.0")
    deck = deck.replace("write_data data.s1", "write_data s1.data").replace("write_data data.s2", "write_data s2.data")
    run_deck("in.s", {}, text=deck)
    for mine, ref in (("s1.data", "data.rheo_surface"), ("s2.data", "data.rheo_surface_set")):
        assert _atoms_lines(mine)[1] == _atoms_lines(os.path.join(STYLES_DATA, ref))[1]


@pytest.mark.parametrize("line,message", [
    ("set atom 1 sph/e 1.0", "set sph/e: atom_style rheo has no such attribute"),
    ("set atom 1 rheo/status 13", "set rheo/status: expected 0 \\(fluid\\) or 1 \\(solid\\), got 13"),
])
def test_set_refuses_what_lammps_refuses(rundir, line, message):
    deck = "units lj\natom_style rheo\nregion b block 0 2 0 2 0 2\ncreate_box 1 b\ncreate_atoms 1 single 1 1 1\n"
    with pytest.raises(DeckError, match=message):
        run_deck("in.e", {}, text=deck + line + "\n")


def test_bond_style_refuses_rheo_set(rundir):
    deck = "units lj\natom_style bond\nregion b block 0 2 0 2 0 2\ncreate_box 1 b\ncreate_atoms 1 single 1 1 1\n"
    with pytest.raises(DeckError, match="set rheo/rho: atom_style bond has no such attribute"):
        run_deck("in.e", {}, text=deck + "set atom 1 rheo/rho 2.0\n")


def test_datafile_column_tables_match_lammps_order():
    assert dio.ATOM_COLUMNS["rheo/thermal"] == ("id", "type", "status", "rho", "esph", "x", "y", "z")
    assert dio.ATOM_COLUMNS["bond/rheo/thermal"] == ("id", "type", "x", "y", "z", "mol", "status", "rho", "esph")
    assert dio.ATOM_COLUMNS["rheo/thermal/bond"] == ("id", "type", "x", "y", "z", "status", "rho", "esph", "mol")
