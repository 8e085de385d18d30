"""pshell: MPI particle code for breakable, time-formed rheo/shell bonds.

From Python: ``pshell.Simulation`` (see :mod:`pshell.api` and docs/python.md); errors of a command
raise ``pshell.PshellError`` (``DeckError`` for bad input, ``RunError`` when a run cannot go on).
"""
__version__ = "0.1.0"

from .api import Simulation  # noqa: E402
from .errors import DeckError, NotImplementedInPshell, PshellError, RunError  # noqa: E402

__all__ = ["Simulation", "PshellError", "DeckError", "RunError", "NotImplementedInPshell", "__version__"]
