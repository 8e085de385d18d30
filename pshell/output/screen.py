"""Screen and log-file output.  Only rank 0 writes; every method may be called on all ranks.

The log is line-buffered: every line printed is in the file when ``print`` returns, so a run that
stops (an error, a kill, a full disk) leaves its log complete up to that moment.  A failing write
of the log or of the screen (ENOSPC, EDQUOT, EIO, a closed pipe) never raises where it happens,
on rank 0 alone: it is recorded as :attr:`Output.fault`, that output is closed, and the next
collective :meth:`Output.raise_faults` (every thermo row and the end of the deck) stops the run on
every rank with one ERROR line.
"""

import os
import sys

from ..errors import RunError
from ..io.outfiles import OutputClaims


class Output:
    """Writes to the screen (stdout) and to the log file, as LAMMPS does.

    ``echo`` is ``screen``, ``log``, ``both`` or ``none`` (the ``echo`` command / ``-echo`` flag):
    where deck lines are echoed.  ``screen`` may be set False to silence the screen (``-screen none``).
    ``claims`` holds the locks of every output file of the run (:mod:`pshell.io.outfiles`).
    ``current_step`` (set by the session) gives the step named in a fault message.
    """

    def __init__(self, par, logfile="log.pshell", echo="none", screen=True):
        self.par = par
        self.echo = echo
        self.screen = screen and par.is_root
        self.logfh = None
        self.logname = None
        self.log_bytes = 0             # bytes of whole lines in the log (rank 0)
        self.fault = None
        self.current_step = lambda: None
        self.warnings = []             # every warning of the session, in order (all ranks; for the API and tests)
        self.claims = OutputClaims(par, self)
        if logfile and logfile != "none":
            self.open_log(logfile)

    def open_log(self, path, append=False):
        """Switch the log file (``log`` command); ``none`` closes it.  Collective."""
        if self.logfh:
            self._close_log()
        self.logname = None if path == "none" else path
        if self.logname:
            self.claims.claim(path, "log")
            self.logfh = self.par.root_io(lambda: open(path, "a" if append else "w", buffering=1), "log")
            self.log_bytes = (self.par.root_io(lambda: os.path.getsize(path), "log") or 0) if append else 0

    def print(self, text="", screen=True, log=True):
        """One or more lines (a trailing newline is added)."""
        if not self.par.is_root:
            return
        if screen and self.screen:
            try:
                sys.stdout.write(text + "\n")
            except OSError as e:
                self._screen_failed(e)
        if log and self.logfh:
            self._write_log(text + "\n")

    def flush(self):
        """Rank-local: push the screen's buffer out (the log is line-buffered)."""
        if self.par.is_root and self.screen:
            try:
                sys.stdout.flush()
            except OSError as e:
                self._screen_failed(e)

    def echo_line(self, text):
        if self.echo in ("screen", "both"):
            self.print(text, screen=True, log=False)
        if self.echo in ("log", "both"):
            self.print(text, screen=False, log=True)

    def warning(self, text):
        self.warnings.append(text)
        self.print(f"WARNING: {text}")

    def note(self, text):
        self.print(f"NOTE: {text}")

    def error(self, text):
        """Error line: to stderr and the log (rank 0 only).  Never raises: an error line that cannot
        be written (the disk holding the log or the job's output is full) is dropped."""
        if not self.par.is_root:
            return
        if self.screen:
            try:
                sys.stdout.flush()
            except OSError as e:
                self._screen_failed(e)
        try:
            sys.stderr.write(f"ERROR: {text}\n")
            sys.stderr.flush()
        except OSError:
            _discard_stream(sys.stderr)
        if self.logfh:
            self._write_log(f"ERROR: {text}\n")

    def raise_faults(self):
        """Collective: if the log or the screen could not be written, raise RunError on every rank."""
        self.par.check(self.fault, RunError)

    def close(self):
        """Close the log and release the locks of the run's output files (rank-local, never raises)."""
        if self.logfh:
            self._close_log()
        self.claims.release()

    # ---- faults (rank 0) -----------------------------------------------------------------------------
    def _fault(self, what, exc):
        if self.fault is None:
            step = self.current_step()
            at = f" at step {step}" if step is not None else ""
            reason = exc.strerror or str(exc)
            self.fault = f"{what}: cannot write{at} ({reason}); {self._safe()}"

    def _safe(self):
        return (f"the log '{self.logname}' holds every line printed before the failure"
                if self.logname and self.logfh else "the other output files are unaffected")

    def _write_log(self, text):
        """Write whole lines to the log; on a failure cut off the part of ``text`` that got out."""
        try:
            self.logfh.write(text)
            self.log_bytes += len(text.encode())
        except OSError as e:
            self._fault(f"log file '{self.logname}'", e)
            self._close_log()
            try:
                os.truncate(self.logname, self.log_bytes)
            except OSError:
                pass

    def _screen_failed(self, exc):
        self._fault("screen output (stdout)", exc)
        self.screen = False
        _discard_stream(sys.stdout)

    def _close_log(self):
        fh, self.logfh = self.logfh, None
        try:
            fh.close()
        except OSError:
            pass


def _discard_stream(stream):
    """Point the file descriptor of a failing standard stream at /dev/null, so the bytes Python still
    buffers for it (flushed at exit) cannot fail again and change the exit status."""
    try:
        fd = stream.fileno()
        null = os.open(os.devnull, os.O_WRONLY)
        os.dup2(null, fd)
        os.close(null)
    except (OSError, ValueError):
        pass
