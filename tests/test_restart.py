"""Restarts (SPEC 2 and 8, issue 5): bitwise continuation, any rank count, crash safety, damaged files.

In-process tests run on MPI.COMM_WORLD, so the serial suite checks 1 rank and the 2-rank suite 2
ranks; the cross-rank-count and damaged-file tests launch their own mpirun.
"""

import os
import subprocess
import time

import h5py
import numpy as np
import pytest
from mpi4py import MPI

from conftest import PYTHON, mpirun, run_pshell, serial_only
from lammps_refs import run_deck
from pshell.errors import RunError
from pshell.io import restart as rio
from pshell.io.dumpfile import read_dump
from pshell.output.broken_log import read_log

# A block with a bonded solid core and a liquid skin that oxidizes while the block is stretched:
# at step 200 there are pending, enabled and broken bonds and unpublished records (N = 30).
COMMON = """
units          lj
atom_style     hybrid rheo bond
boundary       s s s
comm_modify    vel yes
lattice        sc 1.0
region         box block -1 11 -1 6 -1 6
create_box     1 box bond/types 2
region         body block 0 10 0 5 0 5
create_atoms   1 region body
mass           1 1.0
region         inner block 0.5 9.5 0.5 4.5 0.5 4.5
group          core region inner
group          skin subtract all core
set            group core rheo/status 1
set            group skin rheo/status 0
pair_style     zero 1.5
pair_coeff     * *
bond_style     rheo/shell t/form 0.25 store/local brk 30 id1 id2 time x y z
create_bonds   many core core 1 0.9 1.1
velocity       all ramp vx -0.5 0.5 x 0 10 units box
velocity       all create 0.01 4928 sum yes
"""
STYLES = """
bond_style     rheo/shell t/form 0.25 store/local brk 30 id1 id2 time x y z
bond_coeff     1 1.0 0.12 0.2
bond_coeff     2 0.6 0.05 0.2
fix            1 all rheo 1.5 quintic 0 surface/detection coordination 17 4
fix            2 all rheo/viscosity * constant 0.1
fix            3 all rheo/pressure * linear
fix            4 skin rheo/oxidation 1.1 2 0.5
timestep       0.005
thermo         50
"""
FINAL = "write_dump all custom final.dump id x y z vx vy vz fx fy fz modify sort id format float %.17g\n"


def state_of(session):
    """Global particle and bond tables (gathered, sorted) of a finished session."""
    sim = session.sim
    p, b = sim.particles, sim.bonds
    rows = sim.par.allgather_rows(p.pack(np.arange(p.nlocal)))
    rows = rows[np.argsort(rows["tag"])]
    bonds = sim.par.allgather_rows(b.rows())
    bonds = bonds[np.lexsort((bonds["tag2"], bonds["tag1"]))]
    return rows, bonds


def assert_same_state(a, b):
    for name in ("tag", "x", "v", "f", "image", "status", "rsurface"):
        assert np.array_equal(a[0][name], b[0][name]), f"particles differ in {name}"
    for name in a[1].dtype.names:
        assert np.array_equal(a[1][name], b[1][name]), f"bonds differ in {name}"


def test_split_runs_and_restart_are_bitwise_identical(rundir):
    """run 400 == run 200 + run 200 == run 200, write_restart, (new session) read_restart, run 200:
    bitwise positions, velocities, forces, bond tables and broken-bond records."""
    os.makedirs("one", exist_ok=True)
    os.makedirs("two", exist_ok=True)
    os.makedirs("rst", exist_ok=True)
    MPI.COMM_WORLD.Barrier()
    os.chdir("one")
    one = run_deck("one.in", {}, text=COMMON + STYLES + "run 400\n" + FINAL)
    os.chdir("../two")
    two = run_deck("two.in", {}, text=COMMON + STYLES + "run 200\nrun 200\n" + FINAL)
    os.chdir("../rst")
    first = run_deck("a.in", {}, text=COMMON + STYLES + "run 200\nwrite_restart r.h5\n")
    b = first.sim.bonds
    pending = int(first.sim.par.sum(int(np.count_nonzero((b.btype[:b.n] > 0) & (b.enabled[:b.n] == 0)))))
    enabled = int(first.sim.par.sum(int(np.count_nonzero(b.enabled[:b.n] == 1))))
    broken = int(first.sim.par.sum(int(np.count_nonzero(b.btype[:b.n] == 0))))
    with h5py.File("r.h5", "r") as f:
        unpublished = f["broken_records"].shape[0]
    assert pending > 0 and enabled > 0 and broken > 0 and unpublished > 0, "scene must exercise all states"
    saved = state_of(first)
    second = run_deck("b.in", {}, text="read_restart r.h5\n" + STYLES + "run 200\n" + FINAL)
    os.chdir("..")
    ref = state_of(one)
    assert_same_state(ref, state_of(two))
    assert_same_state(ref, state_of(second))
    for d in ("two", "rst"):
        assert open(f"{d}/final.dump").read() == open("one/final.dump").read()
        assert np.array_equal(read_log(f"{d}/broken_bonds.h5"), read_log("one/broken_bonds.h5"))
    # the file holds the writer's state exactly: timers of pending bonds, r0 of enabled ones
    with h5py.File("rst/r.h5", "r") as f:
        fb = f["bonds"][:]
        fp = f["particles"][:]
    for name in ("tag1", "tag2", "btype", "r0", "timer", "enabled", "fbond"):
        assert np.array_equal(fb[name], saved[1][name])
    assert np.array_equal(fp["x"], saved[0]["x"]) and np.array_equal(fp["xref"], saved[0]["xref"])
    assert np.all(np.diff(fp["tag"]) > 0)
    # sorted by (tag1, tag2); a pair may hold a broken bond and a newer one
    assert np.all((np.diff(fb["tag1"]) > 0) | ((np.diff(fb["tag1"]) == 0) & (np.diff(fb["tag2"]) >= 0)))


def test_writing_a_restart_does_not_change_the_run(rundir):
    """restart N inside a run (files every 50 steps, alternating) leaves the trajectory bitwise unchanged."""
    os.makedirs("plain", exist_ok=True)
    os.makedirs("with", exist_ok=True)
    MPI.COMM_WORLD.Barrier()
    os.chdir("plain")
    run_deck("p.in", {}, text=COMMON + STYLES + "run 300\n" + FINAL)
    os.chdir("../with")
    run_deck("w.in", {}, text=COMMON + STYLES + "restart 50 ra.h5 rb.h5\nrun 300\n" + FINAL)
    os.chdir("..")
    assert open("with/final.dump").read() == open("plain/final.dump").read()
    with h5py.File("with/ra.h5", "r") as f:
        a = int(f.attrs["step"])
    with h5py.File("with/rb.h5", "r") as f:
        b = int(f.attrs["step"])
    assert (a, b) == (250, 300)


@serial_only()
def test_written_at_2_read_at_1_3_4(tmp_path):
    """A restart written at 2 ranks continues at 1, 3 and 4 ranks within 1e-12 (round-off of a
    different force summation order over 200 steps), with identical broken-bond records."""
    (tmp_path / "a.in").write_text(COMMON + STYLES + "run 200\nwrite_restart r.h5\n")
    (tmp_path / "b.in").write_text("read_restart r.h5\n" + STYLES + "run 200\n" + FINAL)
    opts = ["-echo", "none", "-screen", "none"]
    assert run_pshell(["a.in"] + opts, nprocs=2, cwd=tmp_path).returncode == 0
    results = {}
    for n in (2, 1, 3, 4):
        d = tmp_path / f"n{n}"
        d.mkdir()
        os.symlink(tmp_path / "r.h5", d / "r.h5")
        os.symlink(tmp_path / "b.in", d / "b.in")
        proc = run_pshell(["b.in"] + opts, nprocs=n, cwd=d, timeout=200)
        assert proc.returncode == 0, proc.stderr[-1500:]
        results[n] = (read_dump(d / "final.dump")[0][2], read_log(str(d / "broken_bonds.h5")))
    ref_rows, ref_log = results[2]
    for n in (1, 3, 4):
        rows, log = results[n]
        assert np.array_equal(rows[:, 0], ref_rows[:, 0])
        assert np.allclose(rows[:, 1:], ref_rows[:, 1:], rtol=0, atol=1e-12), f"{n} ranks"
        assert np.array_equal(log[["id1", "id2", "step"]], ref_log[["id1", "id2", "step"]]), f"{n} ranks"


@pytest.mark.skipif(MPI.COMM_WORLD.Get_size() > 1, reason="fault injected in-process on one rank; "
                    "the SIGKILL test covers 2 ranks")
def test_crash_before_rename_keeps_the_previous_file(rundir, monkeypatch):
    """A failure after the new file is written but before it replaces the old one (injected by making
    the rename fail) stops the run with one error, removes the temporary file and leaves the previous
    restart readable, and the run continues from it.  (A kill at that moment leaves the temporary
    file: tests/test_output_lock.py checks that the next run removes it.)"""
    run_deck("a.in", {}, text=COMMON + STYLES + "run 100\nwrite_restart r.h5\n")
    with h5py.File("r.h5", "r") as f:
        assert int(f.attrs["step"]) == 100

    def crash(src, dst):
        raise OSError("injected crash before rename")

    monkeypatch.setattr(rio, "_rename", crash)
    with pytest.raises(RunError, match="write_restart 'r.h5' at step 150: cannot rename .*injected"):
        run_deck("b.in", {}, text=COMMON + STYLES + "run 150\nwrite_restart r.h5\n")
    monkeypatch.undo()
    assert not any(name.startswith("r.h5.tmp") for name in os.listdir("."))
    assert rio.check_file("r.h5") is None
    with h5py.File("r.h5", "r") as f:
        assert int(f.attrs["step"]) == 100
    s = run_deck("c.in", {}, text="read_restart r.h5\n" + STYLES + "run 10\n")
    assert s.sim.step == 110


DAMAGED = ["truncated", "empty", "text", "foreign", "newer", "missing"]


@pytest.fixture(scope="module")
def good_restart(tmp_path_factory):
    """One valid restart file to damage in different ways."""
    d = tmp_path_factory.mktemp("good")
    (d / "w.in").write_text(COMMON + STYLES + "run 10\nwrite_restart good.h5\n")
    assert run_pshell(["w.in", "-echo", "none", "-screen", "none"], cwd=d).returncode == 0
    return d / "good.h5"


@serial_only()
@pytest.mark.parametrize("kind", DAMAGED)
def test_damaged_restart_gives_one_line_error_at_2_ranks(kind, tmp_path, good_restart):
    """Truncated, zero-byte, non-HDF5, another program's HDF5, a newer layout, a missing file: one
    ERROR line naming the problem, non-zero exit on every rank, within 20 seconds."""
    good = good_restart
    bad = tmp_path / "bad.h5"
    if kind == "truncated":
        data = good.read_bytes()
        bad.write_bytes(data[:len(data) // 2])
    elif kind == "empty":
        bad.write_bytes(b"")
    elif kind == "text":
        bad.write_text("this is not a restart file\n")
    elif kind == "foreign":
        with h5py.File(bad, "w") as f:
            f["data"] = np.arange(10)
    elif kind == "newer":
        bad.write_bytes(good.read_bytes())
        with h5py.File(bad, "a") as f:
            f.attrs["version"] = rio.VERSION + 1
    (tmp_path / "r.in").write_text("read_restart bad.h5\nrun 1\n")
    t0 = time.time()
    proc = run_pshell(["r.in", "-echo", "none"], nprocs=2, cwd=tmp_path, timeout=30)
    elapsed = time.time() - t0
    assert proc.returncode != 0
    assert elapsed < 20.0
    errors = [ln for ln in proc.stderr.splitlines() if ln.startswith("ERROR:")]
    assert len(errors) == 1, proc.stderr
    assert "r.in:1: read_restart" in errors[0] and "Traceback" not in proc.stderr
    expected = {"truncated": "truncated or damaged", "empty": "empty", "text": "not a readable HDF5",
                "foreign": "not a pshell restart", "newer": "newer than this pshell", "missing": "does not exist"}
    assert expected[kind] in errors[0]


@serial_only()
def test_sigkill_during_a_large_write_keeps_the_previous_restart(tmp_path):
    """Kill a process while it writes a large restart (about 250,000 particles): the previous
    restart file stays readable and a new run continues from it."""
    deck = """
units lj
atom_style bond
lattice sc 1.0
region box block 0 64 0 64 0 64
create_box 1 box bond/types 1
create_atoms 1 box
mass 1 1.0
pair_style zero 1.2
pair_coeff * *
bond_style rheo/shell t/form 0.0
bond_coeff 1 1.0 0.1 0.0
fix 1 all nve
run 0
write_restart r.h5
run 5
write_restart r.h5
"""
    (tmp_path / "big.in").write_text(deck)
    # The kill must land inside the second write, which takes a fraction of a second; if the machine is
    # slow to deliver it and the write completes first, the case under test did not happen: try again.
    for _attempt in range(4):
        for p in os.listdir(tmp_path):
            if p != "big.in":
                os.remove(tmp_path / p)
        killed = _kill_job_during_second_write(tmp_path)
        assert rio.check_file(str(tmp_path / "r.h5")) is None
        with h5py.File(tmp_path / "r.h5", "r") as f:
            step, n = int(f.attrs["step"]), f["particles"].shape[0]
        assert n == 64 ** 3
        left = [p for p in os.listdir(tmp_path) if p.startswith("r.h5.tmp")]
        if killed and step == 0 and left:   # the second write was interrupted; r.h5 is the first one
            break
        # a complete step-5 file is only possible if the kill came after the rename, so no temp file
        # (or the kill came between the probe and the HDF5 file: the previous file is intact either way)
        assert (step == 5 and not left) or step == 0
    assert step == 0 and left, "the second write finished before every attempt to interrupt it"
    assert [p for p in os.listdir(tmp_path) if p.startswith("r.h5.tmp")]    # the killed write's file
    (tmp_path / "c.in").write_text("read_restart r.h5\nbond_coeff 1 1.0 0.1 0.0\nfix 1 all nve\nrun 1\n")
    assert run_pshell(["c.in", "-echo", "none", "-screen", "none"], nprocs=2, cwd=tmp_path).returncode == 0
    # the next run in the directory removed the killed run's temporary file and its locks, naming them
    assert not [p for p in os.listdir(tmp_path) if ".tmp" in p or p.endswith(".lock")], os.listdir(tmp_path)
    log = (tmp_path / "log.pshell").read_text()
    assert "NOTE: removed './r.h5.tmp" in log and "the lock file of pid" in log


def _job_pids(pattern):
    """PIDs of this machine's processes whose command line contains pattern (read from /proc)."""
    pids = []
    for d in os.listdir("/proc"):
        if d.isdigit() and int(d) != os.getpid():
            try:
                with open(f"/proc/{d}/cmdline", "rb") as f:
                    if pattern in f.read().replace(b"\0", b" ").decode(errors="replace"):
                        pids.append(int(d))
            except OSError:
                pass
    return pids


def _is_hdf5(path):
    """Whether path begins with the HDF5 signature (False if it vanished meanwhile)."""
    try:
        with open(path, "rb") as f:
            return f.read(8) == b"\x89HDF\r\n\x1a\n"
    except OSError:
        return False


def _kill_job_during_second_write(tmp_path):
    """Run big.in at 2 ranks and SIGKILL every process of the job (launcher and ranks at once, so no
    surviving rank can run its failure path and clean up) as soon as the second restart write has
    started. Returns whether it killed the job before it ended."""
    proc = subprocess.Popen([mpirun(), "-n", "2", PYTHON, "-m", "pshell", "big.in", "-echo", "none",
                             "-screen", "none"], cwd=tmp_path)
    deadline = time.time() + 120
    killed = False
    pids = []
    while time.time() < deadline and proc.poll() is None:
        if len(pids) < 3:               # collected before the writes, so the kill is one syscall each
            pids = _job_pids("pshell big.in")
        tmps = [p for p in os.listdir(tmp_path) if p.startswith("r.h5.tmp")]
        # the second write has started: r.h5 exists and the temporary file is HDF5 already (before
        # it, write_restart's free-space probe has the same name and holds zeros)
        if tmps and os.path.exists(tmp_path / "r.h5") and _is_hdf5(tmp_path / tmps[0]):
            for pid in pids:
                try:
                    os.kill(pid, 9)
                except ProcessLookupError:
                    pass
            killed = True
            break
        time.sleep(0.002)
    proc.wait()
    subprocess.run(["pkill", "-9", "-f", "pshell big.in"], check=False)
    for _ in range(1000):           # the killed ranks must be gone before their locks count as stale
        if not _job_pids("pshell big.in"):
            break
        time.sleep(0.01)
    return killed
