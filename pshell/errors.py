"""Exceptions that pshell turns into one-line messages and a non-zero exit on every rank.

Two kinds exist:

* :class:`DeckError` -- the input is wrong.  Raised while a deck command runs; the deck executor adds
  the file, line and command, so the message reads
  ``ERROR: in.deck:12: create_atoms: expected a region ID, got 'foo'``.
* :class:`RunError` -- the simulation cannot go on (a NaN, a particle lost through a fixed boundary, a
  bond partner out of reach).  Raised collectively through :meth:`pshell.parallel.comm.Parallel.check`
  so every rank stops together.

Both are raised on *every* rank: deck commands run identically everywhere, and rank-local conditions
go through a collective check first.  Anything else escaping on one rank is a bug; the CLI prints its
traceback and aborts the MPI job so nothing hangs.
"""


class PshellError(Exception):
    """Base class: an error pshell reports as one line and exits with status 1.  ``where`` is
    filled in by the deck executor (``file:line: command``)."""

    def __init__(self, message, where=None):
        super().__init__(message)
        self.message = message
        self.where = where

    def __str__(self):
        return f"{self.where}: {self.message}" if self.where else self.message


class DeckError(PshellError):
    """Bad input."""


class RunError(PshellError):
    """The run cannot continue (raised on all ranks after a collective check)."""


class NotImplementedInPshell(DeckError):
    """A LAMMPS command, style or keyword that pshell does not implement."""

    def __init__(self, what, hint=""):
        msg = f"pshell does not implement '{what}'"
        super().__init__(msg + (f" ({hint})" if hint else ""))
