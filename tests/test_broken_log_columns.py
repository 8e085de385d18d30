"""The broken-bond log's columns and attributes (issue 11 item 4): bond type, r0, strain at the break,
step and time in time units, with dt, unit style, pshell version and deck name; layout-1 logs and
restarts still read.  Expected values come from the motion the decks prescribe, not from pshell."""

import os

import h5py
import numpy as np
import pytest
from mpi4py import MPI

import pshell
from conftest import serial_only
from lammps_refs import run_deck
from pshell.errors import DeckError
from pshell.io import restart as rio
from pshell.output import broken_log as bl
from pshell.output.broken_log import read_log

COMM = MPI.COMM_WORLD
SCENE = os.path.join(os.path.dirname(__file__), "..", "examples", "oxidize_tear_3d", "in.oxidize_tear")
SMALL = dict(nx=10, ny=5, nz=5, tform=0.25, nform=60, npull=400, vpull=0.5, nthermo=100, ndump=20)

# The README's first deck: two atoms moving apart at 0.01 each, forces held at 0 (setforce), so the
# separation is exactly 1 + 0.02 t; the bond enables at t = 0.5 (r0 = 1.01) and breaks at the first
# step with (r - r0) / r0 > 0.15.
PAIR = """
units          lj
atom_style     bond
boundary       f f f
region         box block -5 5 -5 5 -5 5
create_box     1 box bond/types 1
create_atoms   1 single -0.5 0 0
create_atoms   1 single  0.5 0 0
mass           1 1.0
pair_style     zero 2.0
pair_coeff     * *
bond_style     rheo/shell t/form 0.5 log LOG
bond_coeff     1 1.0 0.15 0.0
create_bonds   single/bond 1 1 2
velocity       all set 0 0 0
set            atom 1 vx -0.01
set            atom 2 vx  0.01
fix            1 all nve
fix            2 all setforce 0 0 0
timestep       0.01
run            1000
"""


def _pair_break_step():
    """First step n with strain > 0.15 for r = 1 + 0.0002 n, r0 = 1.01, in integers (units of 1e-4:
    r = 10000 + 2 n, r0 = 10100; (r - r0) / r0 <= 0.15  <=>  100 (r - r0) <= 15 r0)."""
    n = 0
    while 100 * (10000 + 2 * n - 10100) <= 15 * 10100:
        n += 1
    return n


@pytest.mark.parametrize("log", ["pair.h5", "pair.csv"])
def test_pair_record_has_type_r0_strain_and_time(rundir, log):
    run_deck("pair.in", {}, PAIR.replace("LOG", log))
    rec = read_log(log)
    step = _pair_break_step()
    assert step == 808                                   # as the README says
    assert len(rec) == 1 and rec["type"][0] == 1 and rec["step"][0] == step
    # time: 808 steps of dt 0.01 summed one by one; 1e-12 allows the accumulated round-off
    assert rec["time"][0] == pytest.approx(step * 0.01, abs=1e-12)
    # r0: the separation at t = 0.5; positions move linearly, round-off ~1e-15
    assert rec["r0"][0] == pytest.approx(1.01, abs=1e-13)
    r = 1.0 + 0.02 * step * 0.01
    assert rec["strain"][0] == pytest.approx((r - 1.01) / 1.01, abs=1e-12)
    assert rec["strain"][0] > 0.15
    if log.endswith(".h5"):
        with h5py.File(log, "r") as f:
            attrs = dict(f.attrs)
            units = dict(zip(bl.COLUMNS, [u.decode() if isinstance(u, bytes) else u
                                          for u in f["broken_bonds"].attrs["units"]]))
        assert attrs["pshell_broken_log"] == 2
        assert attrs["dt"] == 0.01 and attrs["unit_style"] == "lj"
        assert attrs["pshell_version"] == pshell.__version__ and attrs["deck"] == "pair.in"
        assert units["time"] == "tau" and units["step"] == "step" and units["r0"] == "sigma"
    else:
        lines = open(log).read().splitlines()
        assert lines[0].split(",")[:7] == ["id1", "id2", "type", "step[step]", "time[tau]", "r0[sigma]", "strain"]
        assert {"#unit_style=lj", "#dt=0.01", f"#pshell_version={pshell.__version__}", "#deck=pair.in"} <= set(lines)


def test_two_bond_types_break_beyond_their_own_critical_strain(rundir):
    """The oxidized block: core bonds (type 1, eps_c 0.12) and oxide bonds (type 2, eps_c 0.05).
    Every record carries its type, and its strain is beyond that type's eps_c but by less than one
    step's stretch (the block is pulled at vpull 0.5 over a length of 10: strain rate <= 0.1 per
    time unit, 0.0005 per step; 0.01 allows local rates 20 times the mean)."""
    run_deck(SCENE, SMALL)
    rec = read_log("broken_bonds.h5")
    eps_c = {1: 0.12, 2: 0.05}
    types = set(rec["type"].tolist())
    assert types == {1, 2}, types
    over = np.abs(rec["strain"]) - np.array([eps_c[t] for t in rec["type"]])
    assert np.all(over > 0) and np.all(over < 0.01), (over.min(), over.max())
    assert np.allclose(rec["time"], rec["step"] * 0.005, rtol=0, atol=1e-9)
    assert np.all(rec["r0"] > 0.5) and np.all(rec["r0"] < 1.5)         # lattice 1.0 neighbours


@serial_only()
def test_layout_1_log_reads_and_a_continued_run_refuses_to_append(rundir):
    old = np.dtype([("id1", np.int64), ("id2", np.int64), ("time", np.int64)] +
                   [(c, np.float64) for c in ("x", "y", "z", "x_ref", "y_ref", "z_ref")])
    rows = np.zeros(2, dtype=old)
    rows["id1"], rows["id2"], rows["time"], rows["x_ref"] = [1, 3], [2, 4], [10, 20], [0.5, 1.5]
    with h5py.File("old.h5", "w") as f:
        f.attrs["pshell_broken_log"] = 1
        f.attrs["complete_through_step"] = 20
        f.create_dataset("broken_bonds", data=rows)
    rec = read_log("old.h5")
    assert rec["step"].tolist() == [10, 20] and rec["x_ref"].tolist() == [0.5, 1.5]
    assert rec["type"].tolist() == [-1, -1] and np.all(np.isnan(rec["r0"])) and np.all(np.isnan(rec["time"]))
    log = bl.BrokenBondLog("old.h5", "lj", continuing=True)
    with pytest.raises(OSError, match="has broken-bond log layout 1, this pshell appends layout 2 only"):
        log.check_appendable()


@serial_only()
def test_layout_1_restart_carries_its_records_into_the_new_log(rundir):
    """A version-1 restart (its /broken_records without type, r0, strain) still continues: the
    carried record gets type -1, NaN r0 and strain, and its time from its step and the file's dt."""
    first = PAIR.replace("log LOG", "store/local brk 1000 id1 log first.h5")
    run_deck("a.in", {}, first.replace("run            1000", "run 850\nwrite_restart r.h5"))
    with h5py.File("r.h5", "r+") as f:
        new = f["broken_records"][:]
        assert new["step"].tolist() == [808]              # unpublished: publication every 1000
        old = np.zeros(len(new), dtype=[("id1", np.int64), ("id2", np.int64), ("time", np.int64)] +
                       [(c, np.float64) for c in ("x", "y", "z", "x/ref", "y/ref", "z/ref")])
        for c in ("id1", "id2", "x", "y", "z"):
            old[c] = new[c]
        old["time"] = new["step"]
        del f["broken_records"]
        f.create_dataset("broken_records", data=old)
        f.attrs["version"] = 1
    run_deck("b.in", {}, "read_restart r.h5\nbond_style rheo/shell t/form 0.5 log second.h5\nrun 10")
    rec = read_log("second.h5")
    assert rec["step"].tolist() == [808] and rec["type"].tolist() == [-1]
    assert np.isnan(rec["r0"][0]) and np.isnan(rec["strain"][0])
    assert rec["time"][0] == pytest.approx(8.08, abs=1e-12)


def test_restart_of_a_newer_layout_is_refused(rundir):
    run_deck("a.in", {}, PAIR.replace("LOG", "x.h5").replace("run            1000", "run 5\nwrite_restart r.h5"))
    if COMM.Get_rank() == 0:
        with h5py.File("r.h5", "r+") as f:
            f.attrs["version"] = rio.VERSION + 1
    COMM.Barrier()
    with pytest.raises(DeckError, match=f"layout version {rio.VERSION + 1}, newer than this pshell reads"):
        run_deck("b.in", {}, "read_restart r.h5")
