"""Output files a run owns: up-front checks, one-run-per-file locks, stale temporaries, disk space.

Every file a run writes (the log, dumps, the broken-bond log, restarts) is *claimed* when the deck
names it (:meth:`OutputClaims.claim`, rank 0, collective error):

* the name must not be a directory and its directory must exist and be writable, so a bad name
  stops the deck at the command that gave it, with its deck line;
* a lock file ``NAME.lock`` holding ``host pid start`` is created atomically next to ``NAME``.  A
  second run naming the same file while the first runs is refused.  A lock whose process is gone
  (same host, and the pid is dead or now belongs to a process started later) is taken over; a lock
  of another host is never taken over (its process cannot be checked from here).  Locks are
  released when the session closes, on every exit path the interpreter survives; a killed run
  leaves a stale lock that the next run takes over;
* temporary files ``NAME.tmpPID`` left by a killed run (a restart or a log being created) are
  removed, with a NOTE naming them, when their process is gone, no live run holds ``NAME.lock``
  and they hold what pshell writes there (HDF5, the CSV log, or zeros).

:func:`reserve_space` makes sure a write of a known size fits on the disk before HDF5 is asked to
do it: HDF5 reports ENOSPC only when it flushes its caches, after which the open file can neither
be written nor closed (and h5py crashed at exit on such a file, see docs/broken-bonds.md).

Everything here runs on rank 0 (file names are the same on all ranks); :meth:`OutputClaims.claim`
is collective.
"""

import errno
import glob
import os
import re
import socket
import time

from ..errors import DeckError

LOCK_SUFFIX = ".lock"
TMP_PATTERN = re.compile(r"\.tmp(\d+)$")
SPACE_MARGIN = 64 * 1024          # bytes kept free beyond an estimate (HDF5 metadata, file system)
HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"


def tmp_name(path):
    """The temporary name of ``path`` for this process (renamed onto ``path`` when complete)."""
    return f"{path}.tmp{os.getpid()}"


def path_problem(path):
    """None if ``path`` can be created or replaced by this process, else the reason (one line)."""
    if os.path.isdir(path):
        return f"cannot write '{path}': it is a directory (expected a file name)"
    folder = os.path.dirname(path) or "."
    if not os.path.isdir(folder):
        return f"cannot write '{path}': no directory '{folder}'"
    if not os.access(folder, os.W_OK | os.X_OK):
        return f"cannot write '{path}': directory '{folder}' is not writable"
    if os.path.exists(path) and not os.access(path, os.W_OK):
        return f"cannot write '{path}': the file exists and is not writable"
    return None


# ---- processes -------------------------------------------------------------------------------------
def _proc_stat(pid):
    """(state letter, start time in clock ticks since boot) of process ``pid`` from Linux /proc, or
    (None, None) where /proc cannot tell."""
    try:
        with open(f"/proc/{pid}/stat") as fh:
            fields = fh.read().rsplit(")", 1)[1].split()
        return fields[0], int(fields[19])
    except (OSError, ValueError, IndexError):
        return None, None


def pid_alive(pid, start=None):
    """True if process ``pid`` runs on this host (and, if ``start`` is given, is the process that
    started then, not a later one reusing the pid)."""
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        pass
    state, now = _proc_stat(pid)
    if state in ("Z", "X"):        # killed and not yet reaped: it holds no file any more
        return False
    if start is not None:
        return now is None or now == start
    return True


# ---- lock files -----------------------------------------------------------------------------------
def _read_lock(lock):
    """(host, pid, start) of a lock file, or None if it cannot be read as one."""
    try:
        with open(lock) as fh:
            fields = dict(w.split("=", 1) for w in fh.read().split() if "=" in w)
        start = fields.get("start")
        return fields["host"], int(fields["pid"]), (int(start) if start not in (None, "?") else None)
    except (OSError, KeyError, ValueError):
        return None


def _lock_is_live(owner):
    """True unless ``owner`` (host, pid, start) is a process of this host that is gone."""
    host, pid, start = owner
    if host != socket.gethostname():
        return True
    return pid == os.getpid() or pid_alive(pid, start)


def _describe(owner, lock):
    host, pid, _ = owner
    try:
        since = time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(os.path.getmtime(lock)))
    except OSError:
        since = "?"
    return f"pid {pid} on host {host}, since {since}"


def take_lock(path):
    """Create ``path.lock`` for this process.  Returns (lock name, None) or (None, reason) when
    another live run holds it; a lock of a process that is gone is taken over."""
    lock = path + LOCK_SUFFIX
    start = _proc_stat(os.getpid())[1]
    text = f"pshell-lock host={socket.gethostname()} pid={os.getpid()} start={start if start is not None else '?'}\n"
    for _ in range(3):
        try:
            fd = os.open(lock, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        except FileExistsError:
            owner = _read_lock(lock)
            if owner is not None and owner[:2] == (socket.gethostname(), os.getpid()):
                return lock, None
            if owner is not None and _lock_is_live(owner):
                return None, (f"'{path}' is being written by another pshell run ({_describe(owner, lock)}; "
                              f"lock file '{lock}'): give this run other file names, or wait for that run "
                              f"to end (delete the lock file only if that run is gone)")
            if owner is None and time.time() - _mtime(lock) < 5.0:
                time.sleep(0.2)       # a lock being written by a run starting right now
                continue
            try:
                os.unlink(lock)       # a stale lock (its process is gone) or an unreadable one
            except FileNotFoundError:
                pass
            continue
        try:
            os.write(fd, text.encode())
        finally:
            os.close(fd)
        return lock, None
    return None, f"could not take the lock file '{lock}' (another run keeps replacing it)"


def _mtime(path):
    try:
        return os.path.getmtime(path)
    except OSError:
        return 0.0


def release_lock(lock):
    """Remove ``lock`` if it is still this process's."""
    owner = _read_lock(lock)
    if owner is not None and owner[:2] == (socket.gethostname(), os.getpid()):
        try:
            os.unlink(lock)
        except OSError:
            pass


# ---- stale temporaries ----------------------------------------------------------------------------
def _holds_pshell_temporary(path):
    """True for what a pshell temporary can hold: an HDF5 file (a restart, a broken-bond log), a
    broken-bond CSV log, or nothing yet (zeros: a write killed early, the space reservation), so
    that another program's ``*.tmpNNN`` file is never removed."""
    try:
        with open(path, "rb") as fh:
            head = fh.read(512)
    except OSError:
        return False
    return head.startswith(HDF5_SIGNATURE) or head.startswith(b"id1,id2,") or not head.strip(b"\0")


def stale_temporaries(pattern):
    """Files matching the glob ``pattern`` named ``NAME.tmpPID`` whose process is gone from this
    host, whose ``NAME`` is not locked by a live run (a run of another host holds the lock while it
    writes ``NAME.tmpPID``) and whose content is what pshell writes there."""
    stale = []
    for tmp in sorted(glob.glob(pattern)):
        m = TMP_PATTERN.search(tmp)
        if not m or not os.path.isfile(tmp) or not _holds_pshell_temporary(tmp):
            continue
        pid = int(m.group(1))
        if pid == os.getpid() or pid_alive(pid):
            continue
        owner = _read_lock(tmp[:m.start()] + LOCK_SUFFIX)
        if owner is not None and _lock_is_live(owner):
            continue
        stale.append(tmp)
    return stale


def remove_stale_temporaries(pattern):
    """Remove the stale temporaries matching ``pattern``; returns [(name, bytes)] removed."""
    removed = []
    for tmp in stale_temporaries(pattern):
        try:
            size = os.path.getsize(tmp)
            os.unlink(tmp)
            removed.append((tmp, size))
        except OSError:
            pass
    return removed


def failure_reason(exc):
    """The short reason of a failed write: an OSError's text, or the system error inside an HDF5
    error (``... errno = 28, error message = 'No space left on device' ...``)."""
    text = " ".join(str(exc.strerror if isinstance(exc, OSError) and exc.strerror else exc).split())
    if "error message = '" in text:
        return text.split("error message = '", 1)[1].split("'", 1)[0]
    return text.split(" (")[0] or type(exc).__name__


def remove_quietly(path):
    """Remove ``path`` if it exists, ignoring every error (used on failure paths)."""
    try:
        os.unlink(path)
    except OSError:
        pass


# ---- disk space -----------------------------------------------------------------------------------
def reserve_space(path, nbytes):
    """Raise OSError (ENOSPC, EDQUOT, ...) unless ``nbytes`` plus a margin can be allocated in the
    directory of ``path``.  The space is allocated for real (``posix_fallocate`` of a temporary
    ``path.tmpPID``, removed at once), so quotas are seen too; where the file system cannot
    allocate ahead, its free-space count is compared instead.  Rank-local."""
    need = int(nbytes) + SPACE_MARGIN
    probe = tmp_name(path)
    fd = os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
    try:
        try:
            os.posix_fallocate(fd, 0, need)
        except OSError as e:
            if e.errno not in (errno.EOPNOTSUPP, errno.EINVAL, errno.ENOSYS):
                raise OSError(e.errno, f"{os.strerror(e.errno)}: needs about {_kb(need)} for "
                                       f"'{path}', {_kb(free_bytes(path))} free") from None
            if free_bytes(path) < need:
                raise OSError(errno.ENOSPC, f"{os.strerror(errno.ENOSPC)}: needs about {_kb(need)} "
                                            f"for '{path}', {_kb(free_bytes(path))} free") from None
    finally:
        os.close(fd)
        remove_quietly(probe)


def free_bytes(path):
    """Bytes available to this user in the file system holding ``path``."""
    st = os.statvfs(os.path.dirname(os.path.abspath(path)))
    return st.f_bavail * st.f_frsize


def _kb(n):
    return f"{n / 1024:.0f} kB" if n < 10 * 1024 * 1024 else f"{n / 1024 ** 2:.0f} MB"


# ---- the claims of one session --------------------------------------------------------------------
class OutputClaims:
    """The output files claimed by one session (locks held by rank 0) and the NOTEs about stale
    temporaries removed on the way."""

    def __init__(self, par, out):
        self.par = par
        self.out = out
        self.locks = {}

    def claim(self, path, what):
        """Check ``path`` and lock it for this run (collective; same ``path`` on all ranks).  A
        problem raises DeckError on every rank: ``WHAT: reason``."""
        message, removed = None, []
        if self.par.is_root and path not in self.locks:
            message = path_problem(path)
            if message is None:
                lock, message = take_lock(path)
                if lock is not None:
                    self.locks[path] = lock
                    removed = remove_stale_temporaries(glob.escape(path) + ".tmp*")
        message = self.par.bcast(message)
        if message:
            raise DeckError(f"{what}: {message}")
        self.note_removed(removed)

    def clean_directory(self, folder="."):
        """Remove the stale temporaries and lock files of dead runs in ``folder`` (rank 0 only, a
        NOTE for each)."""
        if not self.par.is_root:
            return
        self.note_removed(remove_stale_temporaries(os.path.join(glob.escape(folder), "*.tmp*")))
        for lock in sorted(glob.glob(os.path.join(glob.escape(folder), "*" + LOCK_SUFFIX))):
            owner = _read_lock(lock)
            if owner is not None and not _lock_is_live(owner):
                try:
                    os.unlink(lock)
                    self.out.note(f"removed '{lock}', the lock file of pid {owner[1]} (a run that is gone)")
                except OSError:
                    pass

    def note_removed(self, removed):
        for name, size in removed:
            self.out.note(f"removed '{name}' ({_kb(size)}), the temporary file of a run that is gone")

    def release(self):
        """Release every lock of this session (rank-local, never raises)."""
        for lock in self.locks.values():
            release_lock(lock)
        self.locks.clear()
