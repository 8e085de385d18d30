"""I/O faults (issue 10): a full disk, a quota, an I/O error on the log, a dump, the broken-bond log
or a restart stops the run on every rank with ONE ``ERROR:`` line naming the file, the step and what
is safe on disk, exit status 1, no traceback, no segfault, no temporary file left, and the file holds
exactly what the line says.

Faults are injected three ways:

* a real full disk: a small tmpfs mounted for the test (needs root; skipped with the reason
  otherwise), at 1 and 2 ranks (``mpirun``);
* ``/dev/full`` behind a symlink (every write fails with ENOSPC; no root needed);
* in-process, by making a system call fail (EDQUOT from ``posix_fallocate``, EIO from a write), at
  the rank count of the suite.

"What is safe" is checked against an independent reading of the file: the dump is parsed snapshot
by snapshot, the broken-bond log's rows are compared with those of the same deck run on a normal
disk (the run is deterministic, so the records up to the step the log claims must be identical).
"""

import errno
import os
import re
import subprocess
import sys

import h5py
import numpy as np
import pytest
from mpi4py import MPI

from conftest import PYTHON, mpirun, run_pshell, serial_only
from lammps_refs import run_deck
from pshell.errors import RunError
from pshell.io.dumpfile import read_dump
from pshell.output.broken_log import read_log

COMM = MPI.COMM_WORLD
NATOMS = 2965            # atoms of SHEET (60 x 24 hex cells)

# the sheet of examples/sheet_tear_2d, outputs named by variables: breaks start near step 800
SHEET = """variable nsteps index 2000
variable dump   index sheet.dump
variable blog   index broken_bonds.h5
variable rst    index none
units          lj
dimension      2
atom_style     bond
boundary       s s p
lattice        hex 0.9
region         box block 0 60 0 24 -0.5 0.5
create_box     1 box bond/types 1
create_atoms   1 box
mass           1 1.0
region         notch block 29 31 INF 6 INF INF
group          notch region notch
group          sheet subtract all notch
pair_style     zero 1.5
pair_coeff     * *
bond_style     rheo/shell t/form 0.0 store/local brk 100 id1 id2 time x y x/ref y/ref log ${blog}
bond_coeff     1 1.0 0.03 0.5
create_bonds   many sheet sheet 1 0.5 1.3
region         left  block INF 1.5 INF INF INF INF
region         right block 58.5 INF INF INF INF INF
group          left  region left
group          right region right
group          edges union left right
velocity       sheet ramp vx -0.05 0.05 x 0 60
fix            1 all nve
fix            2 edges setforce 0.0 0.0 0.0
fix            3 all enforce2d
timestep       0.01
thermo         100
dump           1 all custom 100 ${dump} id x y vx vy
dump_modify    1 sort id
run            ${nsteps}
"""

# pshell with the space reservation switched off, to reach HDF5's own ENOSPC (and its crash)
NO_RESERVE = """import sys
import pshell.io.restart as r, pshell.output.broken_log as b
r.reserve_space = b.reserve_space = lambda path, nbytes: None
b.CHUNK_ROWS = int(sys.argv.pop(1))
from pshell.cli import main
sys.exit(main(sys.argv[1:]))
"""


# ---- helpers -------------------------------------------------------------------------------------
@pytest.fixture
def small_disk(tmp_path):
    """``make(kbytes)``: a tmpfs of that size mounted under tmp_path (unmounted afterwards)."""
    mounted = []

    def make(kbytes, name="disk"):
        if os.geteuid() != 0:
            pytest.skip("a disk-full test needs a small tmpfs, and mounting one needs root")
        path = tmp_path / name
        path.mkdir()
        r = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={kbytes}k", "tmpfs", str(path)],
                           capture_output=True, text=True)
        if r.returncode != 0:
            pytest.skip(f"cannot mount a tmpfs here: {r.stderr.strip()}")
        mounted.append(path)
        return path

    yield make
    for path in mounted:
        subprocess.run(["umount", "-l", str(path)], capture_output=True)


def fill(disk, leave_kbytes):
    """Fill ``disk`` with a file so that about ``leave_kbytes`` stay free."""
    st = os.statvfs(disk)
    free = st.f_bavail * st.f_frsize
    with open(disk / "filler", "wb") as fh:
        fh.write(b"\0" * max(0, free - leave_kbytes * 1024))


def run(tmp_path, args, nprocs=1, script=None):
    """Run SHEET (or ``script`` with ``args``) in tmp_path; returns the CompletedProcess."""
    (tmp_path / "in.sheet").write_text(SHEET)
    if script is None:
        return run_pshell(["in.sheet", "-screen", "none"] + args, nprocs=nprocs, cwd=tmp_path, timeout=240)
    (tmp_path / "wrapper.py").write_text(script)
    cmd = [PYTHON, "wrapper.py"] + args[:1] + ["in.sheet", "-screen", "none"] + args[1:]
    if nprocs > 1:
        cmd = [mpirun(), "-n", str(nprocs)] + cmd
    env = dict(os.environ, MPIEXEC_TIMEOUT="240")
    return subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, timeout=260, env=env)


def one_error(proc, *phrases):
    """The run failed cleanly: status 1, no traceback or crash, exactly one ERROR line (returned)
    holding every phrase."""
    text = (proc.stdout or "") + (proc.stderr or "")
    assert proc.returncode == 1, f"exit status {proc.returncode}\n{text[-3000:]}"
    assert "Traceback" not in text and "Segmentation" not in text and "signal" not in text, text[-3000:]
    errors = [ln for ln in text.splitlines() if "ERROR" in ln]
    assert len(errors) == 1, f"expected one ERROR line, got:\n{text[-3000:]}"
    for p in phrases:
        assert p in errors[0], (p, errors[0])
    return errors[0]


def leftovers(*dirs):
    """Temporary and lock files left in ``dirs`` (there must be none after a run ended)."""
    return [f"{d}/{n}" for d in dirs for n in os.listdir(d) if re.search(r"\.tmp\d*$|\.lock$", n)]


def reference_records(tmp_path, nprocs):
    """The broken-bond records of SHEET run on a normal disk at ``nprocs`` ranks (the same rank
    count: records are not bitwise rank-independent, see docs/verification.md)."""
    ref = tmp_path.parent / f"reference_sheet_{nprocs}"
    if not (ref / "broken_bonds.h5").exists():
        ref.mkdir(exist_ok=True)
        proc = run(ref, ["-log", "none"], nprocs)
        assert proc.returncode == 0, proc.stderr
    return read_log(str(ref / "broken_bonds.h5"))


# ---- a real full disk (tmpfs) ----------------------------------------------------------------------
@serial_only()
@pytest.mark.parametrize("nprocs", [1, 2])
def test_dump_on_a_full_disk_keeps_its_complete_snapshots(tmp_path, small_disk, nprocs):
    """The atom dump fills a 1 MB disk: one line naming the dump, the step and the last complete
    snapshot; the file parses and holds exactly the snapshots up to that step, every one whole; the
    log (elsewhere) holds the error line too."""
    disk = small_disk(1024)
    proc = run(tmp_path, ["-var", "dump", f"{disk}/sheet.dump"], nprocs)
    line = one_error(proc, "dump 1: cannot write", "No space left on device", "in.sheet:35: run")
    step, last = map(int, re.search(r"at step (\d+) .*through step (\d+)", line).groups())
    assert last == step - 100
    snaps = read_dump(str(disk / "sheet.dump"))
    assert [s[0] for s in snaps] == list(range(0, last + 1, 100))
    assert all(rows.shape == (NATOMS, 5) for _, _, rows in snaps)
    assert line in (tmp_path / "log.pshell").read_text()
    assert leftovers(disk, tmp_path) == []


@serial_only()
def test_dump_and_log_on_one_full_disk(tmp_path, small_disk):
    """The dump fills the disk that also holds the log: one ERROR line (before: the error handler
    raised its own traceback on the full log and log.pshell was empty); the log keeps whole lines
    with the thermo rows up to the stop."""
    disk = small_disk(1024)
    proc = run(tmp_path, ["-log", f"{disk}/log.pshell", "-var", "dump", f"{disk}/sheet.dump"])
    line = one_error(proc, "dump 1: cannot write", "No space left on device")
    step = int(re.search(r"at step (\d+)", line).group(1))
    text = (disk / "log.pshell").read_text()
    assert text.endswith("\n") and re.search(rf"^\s+{step - 100} ", text, re.M)
    assert leftovers(disk, tmp_path) == []


@serial_only()
@pytest.mark.parametrize("nprocs", [1, 2])
def test_log_on_a_full_disk(tmp_path, small_disk, nprocs):
    """The log fills its disk: the run stops at the next thermo row with one line on stderr (the
    error handler does not try the full log again), the log holds only whole lines, and the other
    outputs are complete up to the stop."""
    disk = small_disk(64)
    fill(disk, 8)              # one page for the lock file, one for the log
    proc = run(tmp_path, ["-log", f"{disk}/log.pshell"], nprocs)
    line = one_error(proc, f"log file '{disk}/log.pshell': cannot write at step", "No space left on device")
    text = (disk / "log.pshell").read_text()
    assert text and text.endswith("\n")
    assert "Setting up Verlet run" in text
    assert leftovers(disk, tmp_path) == []
    assert line.startswith("ERROR: ")


@serial_only()
@pytest.mark.parametrize("nprocs", [1, 2])
def test_broken_log_on_a_full_disk_is_refused_before_hdf5_writes(tmp_path, small_disk, nprocs):
    """A 200 kB disk cannot take the broken-bond log's first chunk (256 kB): the space reservation
    refuses the block before HDF5 sees it; the file claims nothing it does not hold."""
    disk = small_disk(200)
    proc = run(tmp_path, ["-log", "none", "-var", "blog", f"{disk}/b.h5"], nprocs)
    one_error(proc, f"broken-bond log: '{disk}/b.h5': cannot append the block of step", "No space left",
              "holds no records yet")
    with h5py.File(disk / "b.h5", "r") as f:
        assert int(f.attrs["complete_through_step"]) == -1 and int(f.attrs["complete_rows"]) == 0
    assert len(read_log(str(disk / "b.h5"))) == 0
    assert leftovers(disk, tmp_path) == []


@serial_only()
@pytest.mark.parametrize("nprocs", [1, 2])
def test_broken_log_full_mid_run_without_reservation(tmp_path, small_disk, nprocs):
    """HDF5 itself hits ENOSPC in the middle of the run (reservation off, 64-row chunks so the log
    grows every few blocks).  Before: exit 139 (segfault) and a log claiming rows that were zeros.
    Now: one line, and the log's records up to the step it claims are exactly those of the same run
    on a normal disk, with no row past them."""
    disk = small_disk(48)
    proc = run(tmp_path, ["64", "-log", "none", "-var", "blog", f"{disk}/b.h5"], nprocs, script=NO_RESERVE)
    line = one_error(proc, f"broken-bond log: '{disk}/b.h5': cannot append the block of step")
    got = read_log(str(disk / "b.h5"))
    with h5py.File(disk / "b.h5", "r") as f:
        through = int(f.attrs["complete_through_step"])
        assert int(f.attrs["complete_rows"]) == len(got)
    assert f"complete through step {through} ({len(got)} records)" in line
    ref = reference_records(tmp_path, nprocs)
    want = ref[ref["step"] <= through]
    assert len(got) > 0 and len(want) > len(got) // 2
    assert np.array_equal(got, want)
    assert leftovers(disk, tmp_path) == []


@serial_only()
@pytest.mark.parametrize("nprocs", [1, 2])
def test_write_restart_on_a_full_disk_keeps_the_previous_file(tmp_path, small_disk, nprocs):
    """A restart that does not fit: one line naming the file and the step; no temporary file (before:
    segfault at 1 rank, traceback + MPI abort at 2, and the temporary file filled the disk); the
    previous restart of that name is unchanged.  With the reservation off HDF5 fails itself, and the
    process still ends with the one line (before: exit 139)."""
    disk = small_disk(2048)
    deck = SHEET.replace("run            ${nsteps}", "run ${nsteps}\nwrite_restart ${rst}")
    (tmp_path / "in.first").write_text(deck)
    first = run_pshell(["in.first", "-screen", "none", "-log", "none", "-var", "nsteps", "100",
                        "-var", "rst", f"{disk}/r.h5", "-var", "blog", "none"], nprocs=nprocs, cwd=tmp_path)
    assert first.returncode == 0, first.stderr
    fill(disk, 300)
    for script in (None, NO_RESERVE):
        (tmp_path / "in.sheet").write_text(deck)
        args = ["-log", "none", "-var", "nsteps", "200", "-var", "rst", f"{disk}/r.h5", "-var", "blog", "none"]
        if script is None:
            proc = run_pshell(["in.sheet", "-screen", "none"] + args, nprocs=nprocs, cwd=tmp_path)
        else:
            cmd = [PYTHON, "wrapper.py", "4096", "in.sheet", "-screen", "none"] + args
            (tmp_path / "wrapper.py").write_text(script)
            cmd = ([mpirun(), "-n", str(nprocs)] if nprocs > 1 else []) + cmd
            proc = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, timeout=260,
                                  env=dict(os.environ, MPIEXEC_TIMEOUT="240"))
        # HDF5's mpio driver does not pass the system's reason on: 'Unable to flush cached data'
        reason = "No space left on device" if script is None or nprocs == 1 else "cannot write the file"
        one_error(proc, f"write_restart '{disk}/r.h5' at step 200", reason, f"'{disk}/r.h5' is as it was before")
        with h5py.File(disk / "r.h5", "r") as f:
            assert int(f.attrs["step"]) == 100
        assert leftovers(disk, tmp_path) == []


# ---- /dev/full: every write fails (no root needed) ---------------------------------------------------
@serial_only()
def test_log_and_screen_on_dev_full(tmp_path):
    """The log is /dev/full: one ERROR line on stderr, exit 1.  The screen (stdout) is /dev/full: the
    same, and Python's own flush at exit does not turn it into a traceback or exit status 120."""
    if not os.path.exists("/dev/full"):
        pytest.skip("no /dev/full on this system")
    os.symlink("/dev/full", tmp_path / "full.log")
    proc = run(tmp_path, ["-log", "full.log", "-var", "nsteps", "200"])
    one_error(proc, "log file 'full.log': cannot write", "No space left on device")
    (tmp_path / "in.sheet").write_text(SHEET)
    with open("/dev/full", "w") as full:
        proc = subprocess.run([PYTHON, "-m", "pshell", "in.sheet", "-log", "none", "-var", "nsteps", "200"],
                              cwd=tmp_path, stdout=full, stderr=subprocess.PIPE, text=True, timeout=240)
    one_error(proc, "screen output (stdout): cannot write", "No space left on device")


@serial_only()
def test_dump_on_dev_full(tmp_path):
    """A dump that cannot be written at all stops the run at its first snapshot, with one line."""
    if not os.path.exists("/dev/full"):
        pytest.skip("no /dev/full on this system")
    os.symlink("/dev/full", tmp_path / "full.dump")
    proc = run(tmp_path, ["-var", "dump", "full.dump", "-var", "nsteps", "200"])
    one_error(proc, "dump 1: cannot write 'full.dump' at step 0", "No space left on device")
    assert leftovers(tmp_path) == []


# ---- in-process: EDQUOT and EIO (serial and --with-mpi) ------------------------------------------------
SMALL = SHEET.replace("region         box block 0 60 0 24", "region         box block 0 30 0 12") \
             .replace("region         notch block 29 31 INF 6", "region         notch block 14 16 INF 3") \
             .replace("region         right block 58.5", "region         right block 28.5") \
             .replace("x 0 60", "x 0 30").replace("0.05 0.5", "0.01 0.5")


def test_quota_on_the_broken_log_stops_every_rank(rundir, monkeypatch):
    """EDQUOT from the space reservation (a quota: free space would not show it) stops the run on
    every rank with a RunError naming the log and the step; the log claims nothing."""
    def quota(fd, offset, length):
        raise OSError(errno.EDQUOT, os.strerror(errno.EDQUOT))

    monkeypatch.setattr(os, "posix_fallocate", quota)
    with pytest.raises(RunError, match=r"broken-bond log: 'broken_bonds.h5': cannot .* step \d+ .*Disk quota"):
        run_deck("q.in", {"nsteps": "1000", "dump": "q.dump"}, text=SMALL)
    monkeypatch.undo()
    COMM.Barrier()
    assert not os.path.exists("broken_bonds.h5") or len(read_log("broken_bonds.h5")) == 0
    assert not [n for n in os.listdir(".") if ".tmp" in n]


def test_io_error_in_a_dump_cuts_the_partial_snapshot(rundir, monkeypatch):
    """EIO in the middle of the third snapshot: the file keeps the first two, whole, and the run stops
    on every rank with the file, the step and the last complete snapshot."""
    from pshell.styles import dumps
    real = dumps.Dump._write_text
    calls = []

    def flaky(self, sim, data, fname, mode, new_file):
        calls.append(sim.step)
        if len(calls) == 3:
            with open(fname, mode) as fh:
                fh.write("ITEM: TIMESTEP\n200\nITEM: NUMBER OF")
            raise OSError(errno.EIO, os.strerror(errno.EIO))
        real(self, sim, data, fname, mode, new_file)

    monkeypatch.setattr(dumps.Dump, "_write_text", flaky)
    with pytest.raises(RunError, match=r"dump 1: cannot write 'e.dump' at step 200 \(Input/output error\); "
                                       r"the file was cut back to its complete snapshots \(through step 100\)"):
        run_deck("e.in", {"nsteps": "400", "dump": "e.dump", "blog": "none"}, text=SMALL)
    COMM.Barrier()
    snaps = read_dump("e.dump")
    assert [s[0] for s in snaps] == [0, 100]


# ---- the log file itself (rank-local: each rank works in its own directory) ----------------------------
def _block(step, n, first_id=1):
    from pshell.styles.broken_records import RECORD_DTYPE
    rows = np.zeros(n, dtype=RECORD_DTYPE)
    rows["id1"] = np.arange(first_id, first_id + n)
    rows["id2"] = rows["id1"] + 1000
    rows["step"] = step
    rows["x"] = 0.5 * rows["id1"]
    return rows


def test_hdf5_log_growth_stays_within_the_reserved_space(tmp_path, monkeypatch):
    """Each append grows the file by no more than the space reserved for it (the estimate that
    stands between a full disk and HDF5's crash), over appends that open new chunks and that do not."""
    from pshell.output import broken_log
    monkeypatch.setattr(broken_log, "CHUNK_ROWS", 64)
    asked = []
    monkeypatch.setattr(broken_log, "reserve_space", lambda path, nbytes: asked.append(nbytes))
    log = broken_log.BrokenBondLog(str(tmp_path / "b.h5"), "lj", continuing=False)
    sizes = []
    for k, n in enumerate([1, 30, 64, 200, 0, 5, 700]):
        log.write(_block(100 * (k + 1), n, first_id=1 + 1000 * k), 100 * (k + 1))
        sizes.append(os.path.getsize(tmp_path / "b.h5"))
    growth = np.diff(sizes)
    assert np.all(growth <= np.array(asked[2:])), (growth, asked)   # asked[0:2]: creation, first block
    assert len(read_log(str(tmp_path / "b.h5"))) == 1000


def test_rows_past_complete_rows_are_ignored_and_cut_on_continuing(tmp_path):
    """A failed append of an older run can leave rows (zeros) past ``complete_rows``: ``read_log``
    does not return them, and a run continuing the log cuts them off before it appends."""
    from pshell.output.broken_log import BrokenBondLog
    path = str(tmp_path / "b.h5")
    log = BrokenBondLog(path, "lj", continuing=False)
    log.write(_block(100, 10), 100)
    with h5py.File(path, "a") as f:                       # what a failed append leaves
        f["broken_bonds"].resize((25,))
    assert len(read_log(path)) == 10
    cont = BrokenBondLog(path, "lj", continuing=True)
    cont.write(_block(200, 4, first_id=50), 200)
    got = read_log(path)
    with h5py.File(path, "r") as f:
        assert f["broken_bonds"].shape == (14,) and int(f.attrs["complete_rows"]) == 14
        assert int(f.attrs["complete_through_step"]) == 200
    assert got["step"].tolist() == [100] * 10 + [200] * 4 and got["id1"].min() == 1


def test_csv_log_failure_is_cut_back_to_the_last_block(tmp_path, monkeypatch):
    """A CSV append that fails half-way (EIO at fsync) is cut back to the previous block's marker;
    the message names the step and the records the file holds; later writes are refused quietly."""
    from pshell.output.broken_log import BrokenBondLog
    path = str(tmp_path / "b.csv")
    log = BrokenBondLog(path, "lj", continuing=False)
    log.write(_block(100, 3), 100)
    before = open(path).read()

    def eio(fd):
        raise OSError(errno.EIO, os.strerror(errno.EIO))

    monkeypatch.setattr(os, "fsync", eio)
    with pytest.raises(OSError, match=r"'.*b.csv': cannot append the block of step 200 \(Input/output error\); "
                                      r"the file is complete through step 100 \(3 records\)"):
        log.write(_block(200, 5, first_id=10), 200)
    monkeypatch.undo()
    assert open(path).read() == before
    log.write(_block(300, 2, first_id=20), 300)         # the log takes no more writes
    assert open(path).read() == before
    resumed = BrokenBondLog(path, "lj", continuing=True)
    resumed.write(_block(400, 1, first_id=30), 400)
    assert resumed.nrows == 4 and len(read_log(path)) == 4


RESTART_DECK = SMALL.replace("run            ${nsteps}", "run ${nsteps}\nwrite_restart ${rst}")


def test_write_restart_to_a_directory_leaves_nothing(rundir):
    """write_restart on a directory name: one DeckError naming the deck line, before any file is
    made (before: a traceback and a 'NAME.tmpPID' file left behind)."""
    from pshell.errors import DeckError
    if COMM.Get_rank() == 0:
        os.mkdir("out.h5")
    COMM.Barrier()
    with pytest.raises(DeckError, match=r"^d.in:36: write_restart: cannot write 'out.h5': it is a directory"):
        run_deck("d.in", {"nsteps": "10", "dump": "d.dump", "blog": "none", "rst": "out.h5"}, text=RESTART_DECK)
    COMM.Barrier()
    assert not [n for n in os.listdir(".") if ".tmp" in n] and os.listdir("out.h5") == []


def test_quota_on_write_restart_keeps_the_previous_file(rundir, monkeypatch):
    """EDQUOT when the restart's space is reserved: a RunError on every rank naming the file and the
    step, no temporary file, and the restart written before under that name unchanged."""
    run_deck("a.in", {"nsteps": "10", "dump": "a.dump", "blog": "none", "rst": "r.h5"}, text=RESTART_DECK)

    def quota(fd, offset, length):
        raise OSError(errno.EDQUOT, os.strerror(errno.EDQUOT))

    monkeypatch.setattr(os, "posix_fallocate", quota)
    with pytest.raises(RunError, match=r"write_restart 'r.h5' at step 20: not enough space for the file: "
                                       r"Disk quota exceeded.*'r.h5' is as it was before"):
        run_deck("b.in", {"nsteps": "20", "dump": "b.dump", "blog": "none", "rst": "r.h5"}, text=RESTART_DECK)
    monkeypatch.undo()
    COMM.Barrier()
    assert not [n for n in os.listdir(".") if ".tmp" in n]
    with h5py.File("r.h5", "r") as f:
        assert int(f.attrs["step"]) == 10
