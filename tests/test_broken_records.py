"""Broken-bond records (SPEC 6, issue 4): made once by the owning rank, published every N steps on
rank 0, visible to dump local on publication steps, and logged for the whole run."""

import os
import signal
import subprocess
import time

import h5py
import numpy as np
import pytest
from mpi4py import MPI

from conftest import PYTHON, serial_only
from lammps_refs import TWO_PARTICLE, run_deck
from pshell.io.dumpfile import read_dump
from pshell.output import broken_log as bl
from pshell.output.broken_log import read_log
from pshell.styles.broken_records import RECORD_DTYPE

SCENE = os.path.join(os.path.dirname(__file__), "..", "examples", "oxidize_tear_3d", "in.oxidize_tear")
SMALL = dict(nx=10, ny=5, nz=5, tform=0.25, nform=60, npull=400, vpull=0.5, nthermo=100, ndump=20)


def test_two_particle_deck_logs_three_generations(rundir):
    """The unchanged LAMMPS deck (no store/local): the default log holds one record per bond
    generation, at LAMMPS's break steps 808, 1737, 2806, and the next bonds appear at 809 and 1738."""
    run_deck(TWO_PARTICLE, dict(tag="p", oxgrp="all", mode="pull", v0=0.01, gam=0.0, nstep=3000))
    log = read_log("broken_bonds.h5")
    assert log["step"].tolist() == [808, 1737, 2806]
    assert log["id1"].tolist() == [1, 1, 1] and log["id2"].tolist() == [2, 2, 2]
    # symmetric pull about x = 0: every midpoint, and the reference midpoint, is the origin
    assert np.all(log["x"] == 0.0) and np.all(log["x_ref"] == 0.0)
    appear = [s for (s, _, rows), (_, _, prev) in zip(read_dump("bond_p.dump")[1:], read_dump("bond_p.dump"))
              if len(rows) and not len(prev)]
    assert appear == [1, 809, 1738]


def test_dump_every_n_holds_each_record_once(rundir):
    """A dump local every N (= the publication interval) writes every record exactly once, the same
    rows as the log, sorted by (time, id1, id2) within each block; the number of records equals
    the number of broken (type 0) bonds left in the table."""
    s = run_deck(SCENE, SMALL)
    snaps = read_dump("tear.broken.dump")
    rows = np.concatenate([r for _, _, r in snaps])
    log = read_log("broken_bonds.h5")
    assert len(rows) == len(log) > 0
    assert np.array_equal(rows[:, 1:4].astype(np.int64), np.stack([log["id1"], log["id2"], log["step"]], 1))
    keys = set(map(tuple, rows[:, 1:4].astype(np.int64)))
    assert len(keys) == len(rows)                               # no record twice
    for step, _, r in snaps:                                    # each block: this interval only, sorted
        assert np.all((r[:, 3] > step - SMALL["ndump"]) & (r[:, 3] <= step))
        order = np.lexsort((r[:, 2], r[:, 1], r[:, 3]))
        assert np.array_equal(order, np.arange(len(r)))
    b = s.sim.bonds
    broken = int(s.sim.par.sum(int(np.count_nonzero(b.btype[:b.n] == 0))))
    assert broken == len(log)


STRADDLE = """
units lj
atom_style bond
boundary p f f
region box block 0 10 -2 2 -2 2 units box
create_box 1 box bond/types 1
create_atoms 1 single 0.3 0.1 0 units box
create_atoms 1 single 9.8 -0.1 0 units box
mass 1 1.0
pair_style zero 1.0
pair_coeff * *
bond_style rheo/shell t/form 0.0 store/local brk 5 id1 id2 time x y z x/ref y/ref z/ref
bond_coeff 1 1.0 0.1 0.0
create_bonds single/bond 1 1 2
velocity all set 0 0 0
set atom 1 vx 0.05
set atom 2 vx -0.05
fix 1 all nve
fix 2 all setforce 0 0 0
comm_modify cutoff 3.0
timestep 0.01
dump 1 all local 5 brk.dump index f_brk[1] f_brk[2] f_brk[3] f_brk[4] f_brk[5] f_brk[7]
run 200
"""


def test_record_straddling_periodic_and_rank_boundary(rundir):
    """A bond across the periodic x boundary (and, at 2 ranks, across the rank boundary) breaks once;
    its midpoint and reference midpoint are at x = 0.05 (the minimum image), not half a box away."""
    run_deck("straddle.in", {}, text=STRADDLE)
    log = read_log("broken_bonds.h5")
    assert len(log) == 1
    rec = log[0]
    assert (rec["id1"], rec["id2"]) == (1, 2)
    # both atoms move symmetrically, so the midpoint (0.3 + 9.8 - 10) / 2 = 0.05 never moves
    assert rec["x"] == pytest.approx(0.05, abs=1e-12) or rec["x"] == pytest.approx(10.05, abs=1e-12)
    assert rec["x_ref"] == pytest.approx(0.05, abs=1e-12)
    assert rec["y"] == pytest.approx(0.0, abs=1e-15) and rec["y_ref"] == pytest.approx(0.0, abs=1e-15)
    # separation (0.5 + 0.001 s, 0.2, 0) at step s; r0 = r(1) (t/form 0 enables at the first tick);
    # the bond breaks at the first step with (r - r0)/r0 > 0.1
    r = [np.hypot(0.5 + 0.001 * s, 0.2) for s in range(200)]
    expected = next(s for s in range(2, 200) if (r[s] - r[1]) / r[1] > 0.1)
    assert abs(rec["step"] - expected) <= 1        # +-1: r = 0.5 + 0.001 s accumulates round-off
    dumped = np.concatenate([r for _, _, r in read_dump("brk.dump")])
    assert len(dumped) == 1 and dumped[0, 3] == rec["step"]


SHEET = os.path.join(os.path.dirname(__file__), "..", "examples", "sheet_tear_2d", "in.sheet_tear")


@serial_only()
def test_log_survives_sigkill(tmp_path):
    """Kill a run with SIGKILL mid-way: the log still reads and holds every block published before the
    kill (a prefix of the uninterrupted run's log).  The slowly pulled sheet breaks bonds over
    thousands of steps (about 3 s of run time), so the kill lands between the first and last break."""
    args = [SHEET, "-var", "vpull", "0.02", "-var", "nsteps", "8000", "-var", "ndump", "50",
            "-echo", "none", "-screen", "none", "-log", "none"]
    full = tmp_path / "full"
    full.mkdir()
    subprocess.run([PYTHON, "-m", "pshell"] + args, cwd=full, check=True, timeout=300)
    ref = read_log(str(full / "broken_bonds.h5"))
    middle = int(np.median(ref["step"]))
    killed = tmp_path / "killed"
    killed.mkdir()
    proc = subprocess.Popen([PYTHON, "-m", "pshell"] + args, cwd=killed)
    path = killed / "broken_bonds.h5"
    deadline = time.time() + 240
    while time.time() < deadline and proc.poll() is None:
        time.sleep(0.02)
        try:
            with h5py.File(path, "r") as f:
                if int(f.attrs["complete_through_step"]) >= middle:
                    break
        except (OSError, KeyError):
            continue
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    got = read_log(str(path))
    with h5py.File(path, "r") as f:
        through = int(f.attrs["complete_through_step"])
    assert 0 < len(got) < len(ref), "the kill must land while bonds are still breaking"
    assert np.array_equal(got, ref[:len(got)])
    assert np.array_equal(got, ref[ref["step"] <= through])


def _block(times):
    """A block of records in the layout BrokenBondLog.write takes, one per time."""
    block = np.zeros(len(times), dtype=RECORD_DTYPE)
    block["step"] = times
    block["id1"], block["id2"] = 1, 2
    return block


def _hold_open(path, seconds):
    """A separate process that opens ``path`` for reading with h5py's default locking and keeps it
    open for ``seconds``; returns once the file is open."""
    proc = subprocess.Popen([PYTHON, "-c", f"import h5py, sys, time\nf = h5py.File({str(path)!r}, 'r')\n"
                             f"print('open', flush=True)\ntime.sleep({seconds})"], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "open"
    return proc


@serial_only()
def test_log_waits_for_a_reader_holding_the_file(tmp_path, monkeypatch):
    """A reader that keeps the HDF5 log open (default locking) blocks appends: the writer waits for
    it instead of failing (found by the SIGKILL test, whose polling reader once stopped a run), and
    after LOCK_WAIT it fails with one message naming the file, leaving the file as it was."""
    path = tmp_path / "brk.h5"
    log = bl.BrokenBondLog(str(path), "lj", continuing=False)
    log.write(_block([5]), 10)
    reader = _hold_open(path, 1.0)
    t0 = time.monotonic()
    log.write(_block([12, 13]), 20)                 # waits for the reader (about 1 s)
    waited = time.monotonic() - t0
    reader.wait()
    assert waited > 0.3
    assert read_log(str(path))["step"].tolist() == [5, 12, 13]
    monkeypatch.setattr(bl, "LOCK_WAIT", 0.2)
    reader = _hold_open(path, 3.0)
    with pytest.raises(OSError, match=r"brk.h5' stayed locked by another process for 0.2 s"):
        log.write(_block([25]), 30)
    reader.kill()
    reader.wait()
    with h5py.File(path, "r") as f:
        assert int(f.attrs["complete_through_step"]) == 20
    assert read_log(str(path))["step"].tolist() == [5, 12, 13]


@pytest.mark.mpi(min_size=2)
def test_burst_of_a_million_breaks_at_two_ranks(rundir):
    """10^6 bonds breaking in one step, published in one block (one Gatherv) and logged."""
    n = 69          # 70^3 = 343,000 sites in a periodic cube, 3 * 70^3 = 1,029,000 nearest-neighbour bonds
    deck = f"""
units lj
atom_style bond
boundary p p p
lattice sc 1.0
region box block 0 {n + 1} 0 {n + 1} 0 {n + 1}
create_box 1 box bond/types 1
create_atoms 1 box
mass 1 1.0
pair_style zero 1.2
pair_coeff * *
bond_style rheo/shell t/form 0.0 store/local brk 2 id1 id2 time
bond_coeff 1 1.0 0.001 0.0
create_bonds many all all 1 0.9 1.1
velocity all set 0 0 0
fix 1 all nve
timestep 0.01
run 1
velocity all ramp vx 0 50 x 0 {n + 1} units box
velocity all ramp vy 0 50 y 0 {n + 1} units box sum yes
velocity all ramp vz 0 50 z 0 {n + 1} units box sum yes
run 1
"""
    run_deck("burst.in", {}, text=deck)
    nbond = 3 * (n + 1) ** 3
    if MPI.COMM_WORLD.Get_rank() == 0:
        log = read_log("broken_bonds.h5")
        # a homogeneous expansion: every bond is stretched by 0.7 % (> eps_c 0.1 %) in step 2
        assert nbond > 10 ** 6
        assert len(log) == nbond
        assert np.all(log["step"] == 2)
        assert len(np.unique(log["id1"] * 10 ** 7 + log["id2"])) == nbond


BLOW_UP = """
units lj
atom_style bond
boundary f f f
region box block -5 5 -5 5 -5 5 units box
create_box 1 box bond/types 1
create_atoms 1 single -0.5 0 0 units box
create_atoms 1 single 0.5 0 0 units box
create_atoms 1 single 1.5 0 0 units box
mass 1 1.0
pair_style zero 2.0
pair_coeff * *
bond_style rheo/shell t/form 0
bond_coeff 1 1.0 0.1 0.0
create_bonds single/bond 1 1 2
create_bonds single/bond 1 2 3
velocity all set 0 0 0
set atom 3 vx 2.0
fix 1 all nve
timestep 0.01
run 1000
"""


def test_records_survive_a_run_that_stops_with_an_error(rundir, monkeypatch, capfd):
    """Atom 3 breaks its bond at step 7 and later leaves the fixed box (an error at step 176, long
    before the default publication at step 1000): the break is still in the log."""
    import sys

    from pshell import cli
    monkeypatch.setattr(sys, "excepthook", sys.excepthook)    # cli installs an abort hook at > 1 rank
    with open("blow.in", "w") as fh:
        fh.write(BLOW_UP)
    MPI.COMM_WORLD.Barrier()
    rc = cli.main(["blow.in", "-log", "none", "-screen", "none", "-echo", "none"])
    err = capfd.readouterr().err
    assert rc == 1
    if MPI.COMM_WORLD.Get_rank() == 0:
        assert "particle 3 left the box" in err
        log = read_log("broken_bonds.h5")
        # velocity 2 stretches bond 2-3 by 0.02 per step from r0 = 1.02 (enabled at step 1): strain
        # (0.02 (s - 1)) / 1.02 > 0.1 first at s = 7
        assert log[["id1", "id2", "step"]].tolist() == [(2, 3, 7)]
