"""Screen and log-file output.  Only rank 0 writes; every method may be called on all ranks."""

import sys


class Output:
    """Writes to the screen (stdout) and to the log file, as LAMMPS does.

    ``echo`` is ``screen``, ``log``, ``both`` or ``none`` (the ``echo`` command / ``-echo`` flag):
    where deck lines are echoed.  ``screen`` may be set False to silence the screen (``-screen none``).
    """

    def __init__(self, par, logfile="log.pshell", echo="none", screen=True):
        self.par = par
        self.echo = echo
        self.screen = screen and par.is_root
        self.logfh = None
        self.logname = None
        if logfile and logfile != "none":
            self.open_log(logfile)

    def open_log(self, path, append=False):
        """Switch the log file (``log`` command); ``none`` closes it."""
        if self.logfh:
            self.logfh.close()
            self.logfh = None
        self.logname = None if path == "none" else path
        if self.logname:
            self.logfh = self.par.root_io(lambda: open(path, "a" if append else "w"), "log")

    def print(self, text="", screen=True, log=True):
        """One or more lines (a trailing newline is added)."""
        if not self.par.is_root:
            return
        if screen and self.screen:
            sys.stdout.write(text + "\n")
        if log and self.logfh:
            self.logfh.write(text + "\n")

    def flush(self):
        if self.par.is_root:
            if self.screen:
                sys.stdout.flush()
            if self.logfh:
                self.logfh.flush()

    def echo_line(self, text):
        if self.echo in ("screen", "both"):
            self.print(text, screen=True, log=False)
        if self.echo in ("log", "both"):
            self.print(text, screen=False, log=True)

    def warning(self, text):
        self.print(f"WARNING: {text}")

    def note(self, text):
        self.print(f"NOTE: {text}")

    def error(self, text):
        """Error line: to stderr and the log (rank 0 only)."""
        if not self.par.is_root:
            return
        sys.stdout.flush()
        sys.stderr.write(f"ERROR: {text}\n")
        sys.stderr.flush()
        if self.logfh:
            self.logfh.write(f"ERROR: {text}\n")
            self.logfh.flush()

    def close(self):
        if self.logfh:
            self.logfh.close()
            self.logfh = None
