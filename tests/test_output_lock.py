"""One run per output set (issue 10): a second run writing the same log, dump, broken-bond log or
restart files while the first runs is refused with one line; the first is unharmed.  A lock whose
process is gone is taken over; temporaries of dead runs are removed and named at the next start.

Before this, two runs in one directory both exited 0 and the broken-bond log held 1,581 records
plus 1,564 duplicates.
"""

import os
import socket
import subprocess
import sys
import time

import numpy as np
import pytest

from conftest import PYTHON, run_pshell, serial_only
from pshell.io import outfiles
from pshell.output.broken_log import read_log

DECK = """variable nsteps index 3000
variable out    index a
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
bond_style     rheo/shell t/form 0.0 store/local brk 100 id1 id2 time x y log ${out}.h5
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
dump           1 all custom 100 ${out}.dump id x y
restart        1000 ${out}.*.restart
run            ${nsteps}
"""


def dead_pid():
    """The pid of a process that has just ended."""
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def start_ticks(pid=None):
    """Start time of ``pid`` (default: this process) in clock ticks since boot (field 22 of
    /proc/PID/stat), read here independently of pshell."""
    with open(f"/proc/{pid or os.getpid()}/stat") as fh:
        return int(fh.read().rsplit(")", 1)[1].split()[19])


# ---- the lock file itself -------------------------------------------------------------------------
def test_lock_is_exclusive_and_released(tmp_path):
    path = str(tmp_path / "x.dump")
    lock, why = outfiles.take_lock(path)
    assert why is None and os.path.exists(lock)
    text = open(lock).read()
    assert f"host={socket.gethostname()}" in text and f"pid={os.getpid()}" in text
    assert outfiles.take_lock(path) == (lock, None)          # the same process may claim again
    outfiles.release_lock(lock)
    assert not os.path.exists(lock)


def test_lock_of_a_live_process_is_refused(tmp_path):
    path = str(tmp_path / "x.dump")
    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    try:
        time.sleep(0.2)
        ticks = start_ticks(sleeper.pid)
        with open(path + ".lock", "w") as fh:
            fh.write(f"pshell-lock host={socket.gethostname()} pid={sleeper.pid} start={ticks}\n")
        lock, why = outfiles.take_lock(path)
        assert lock is None
        assert f"pid {sleeper.pid} on host {socket.gethostname()}" in why and "another pshell run" in why
    finally:
        sleeper.kill()
        sleeper.wait()
    lock, why = outfiles.take_lock(path)                      # gone now: taken over
    assert why is None
    outfiles.release_lock(lock)


@pytest.mark.parametrize("case", ["dead pid", "pid reused", "unreadable"])
def test_stale_lock_is_taken_over(tmp_path, case):
    path = str(tmp_path / "x.h5")
    host = socket.gethostname()
    text = {"dead pid": f"pshell-lock host={host} pid={dead_pid()} start=1\n",
            # our own pid, but started at another time: a process that reused the pid of a dead run
            "pid reused": f"pshell-lock host={host} pid={os.getppid()} start={start_ticks() + 12345}\n",
            "unreadable": "garbage\n"}[case]
    with open(path + ".lock", "w") as fh:
        fh.write(text)
    if case == "unreadable":
        os.utime(path + ".lock", (time.time() - 60, time.time() - 60))
    lock, why = outfiles.take_lock(path)
    assert why is None
    assert f"pid={os.getpid()}" in open(lock).read()
    outfiles.release_lock(lock)


def test_lock_of_another_host_is_never_taken_over(tmp_path):
    path = str(tmp_path / "x.h5")
    with open(path + ".lock", "w") as fh:
        fh.write(f"pshell-lock host=other-node-17 pid={dead_pid()} start=1\n")
    lock, why = outfiles.take_lock(path)
    assert lock is None and "on host other-node-17" in why


def test_stale_temporaries(tmp_path):
    """A temporary of a dead pid holding HDF5, the CSV log or zeros is stale; of a live pid, of a
    name a live run holds locked (a run of another host writing it), or holding anything else
    (another program's ``*.tmpNNN``), it is not."""
    hdf5 = b"\x89HDF\r\n\x1a\n" + b"\0" * 92
    dead = {tmp_path / f"r.h5.tmp{dead_pid()}": hdf5,
            tmp_path / f"b.csv.tmp{dead_pid()}": b"id1,id2,time[step],x[sigma]\n",
            tmp_path / f"z.h5.tmp{dead_pid()}": b"\0" * 100}
    kept = {tmp_path / f"s.h5.tmp{os.getppid()}": hdf5,
            tmp_path / f"t.h5.tmp{dead_pid()}": hdf5,
            tmp_path / f"notes.txt.tmp{dead_pid()}": b"my notes\n"}
    (tmp_path / "t.h5.lock").write_text("pshell-lock host=other-node-17 pid=4 start=1\n")
    for f, data in {**dead, **kept}.items():
        f.write_bytes(data)
    removed = outfiles.remove_stale_temporaries(str(tmp_path / "*.tmp*"))
    assert sorted(removed) == sorted((str(f), len(d)) for f, d in dead.items())
    assert all(f.exists() for f in kept) and not any(f.exists() for f in dead)


# ---- whole runs -----------------------------------------------------------------------------------
@serial_only()
def test_second_run_on_the_same_files_is_refused(tmp_path):
    """Two runs in one directory: the second is refused at once with one line naming the file and
    the first run; the first is unharmed (exit 0, its log without duplicate records, the same
    records as the run alone).  A third run naming other files runs beside the first."""
    (tmp_path / "in.deck").write_text(DECK)
    env = dict(os.environ, MPIEXEC_TIMEOUT="300")
    first = subprocess.Popen([PYTHON, "-m", "pshell", "in.deck", "-screen", "none", "-var", "nsteps", "6000"],  # about 10 s
                             cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        deadline = time.monotonic() + 120
        while "Setting up Verlet run" not in _read(tmp_path / "log.pshell"):
            assert first.poll() is None and time.monotonic() < deadline, "the first run did not start"
            time.sleep(0.2)
        second = run_pshell(["in.deck", "-screen", "none", "-log", "log.second"], cwd=tmp_path)
        assert first.poll() is None, "the first run ended before the second was tried"
        third = run_pshell(["in.deck", "-screen", "none", "-log", "log.third", "-var", "out", "b",
                            "-var", "nsteps", "2000"], cwd=tmp_path)
    finally:
        out, err = first.communicate(timeout=300)
    assert first.returncode == 0, err
    assert second.returncode == 1
    errors = [ln for ln in (second.stdout + second.stderr).splitlines() if ln.strip()]
    assert len(errors) == 1, errors
    assert errors[0].startswith("ERROR: in.deck:17: bond_style rheo/shell log: 'a.h5' is being written by another "
                                f"pshell run (pid {first.pid} on host {socket.gethostname()}"), errors[0]
    assert third.returncode == 0, third.stderr
    recs = read_log(str(tmp_path / "a.h5"))
    pairs = set(zip(recs["id1"].tolist(), recs["id2"].tolist()))
    assert len(recs) > 1000 and len(pairs) == len(recs)                  # each bond breaks once
    alone = read_log(str(tmp_path / "b.h5"))                             # the same deck, other names
    assert np.array_equal(recs[recs["step"] <= 2000], alone)
    assert sorted(os.listdir(tmp_path)) == sorted(
        ["in.deck", "log.pshell", "log.second", "log.third", "a.h5", "a.dump", "b.h5", "b.dump",
         "a.1000.restart", "a.2000.restart", "a.3000.restart", "a.4000.restart", "a.5000.restart",
         "a.6000.restart", "b.1000.restart", "b.2000.restart"])            # no lock or temporary left


@serial_only()
def test_dead_runs_lock_and_temporary_are_cleaned_at_the_next_start(tmp_path):
    """A killed run left its locks and a restart's ``NAME.tmpPID``: the next run in that directory
    takes the locks over, removes the temporary and names it in a NOTE."""
    (tmp_path / "in.deck").write_text(DECK)
    pid = dead_pid()
    host = socket.gethostname()
    for name in ("log.pshell", "a.h5", "a.dump"):
        (tmp_path / f"{name}.lock").write_text(f"pshell-lock host={host} pid={pid} start=1\n")
    (tmp_path / f"a.1000.restart.tmp{pid}").write_bytes(b"\0" * 5000)
    proc = run_pshell(["in.deck", "-screen", "none", "-var", "nsteps", "100"], cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    log = (tmp_path / "log.pshell").read_text()
    assert f"NOTE: removed './a.1000.restart.tmp{pid}' (5 kB), the temporary file of a run that is gone" in log
    assert f"NOTE: removed './a.h5.lock', the lock file of pid {pid} (a run that is gone)" in log
    assert sorted(os.listdir(tmp_path)) == ["a.dump", "in.deck", "log.pshell"]


def _read(path):
    try:
        return path.read_text()
    except OSError:
        return ""


def test_a_killed_process_not_yet_reaped_holds_no_lock():
    """A process killed but not yet reaped (a zombie, as the ranks of a killed mpirun are for a moment)
    holds no file: its lock counts as stale."""
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    for _ in range(500):                  # exited but not waited for: state Z
        with open(f"/proc/{child.pid}/stat") as fh:
            if fh.read().rsplit(")", 1)[1].split()[0] == "Z":
                break
        time.sleep(0.01)
    try:
        assert not outfiles.pid_alive(child.pid)
        assert outfiles.pid_alive(os.getpid(), start_ticks())
    finally:
        child.wait()
