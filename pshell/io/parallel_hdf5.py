"""Whether this h5py can write and read restart files at the job's rank count.

Restart files (:mod:`pshell.io.restart`) are written and read by all ranks at once through h5py's
``mpio`` driver, which only an h5py built against parallel HDF5 has; the wheel from the package index
is serial.  At one rank a serial h5py is enough.  The broken-bond log is written by rank 0 alone
and works with either build.

A run that would need parallel HDF5 is refused before its first step: the command line scans the
deck for restart commands before running it (:func:`first_restart_command`), and each restart command
checks again when it runs (:func:`require_parallel_hdf5`), for decks that reach one through
``include`` or the Python interface.  The same verdict on every rank: it depends only on the
installed h5py and the rank count.
"""

from ..deck.reader import logical_lines, strip_comment
from ..errors import DeckError

H5PY_BUILD = "CC=mpicc HDF5_MPI=ON pip install --no-binary=h5py --no-build-isolation --force-reinstall h5py"


def h5py_has_mpi():
    """True if the installed h5py was built against parallel HDF5 (has the ``mpio`` driver)."""
    import h5py
    return bool(h5py.get_config().mpi)


def missing_parallel_hdf5(nranks):
    """The one-line reason restart files cannot work at ``nranks`` ranks, or None if they can."""
    if nranks == 1 or h5py_has_mpi():
        return None
    return (f"restart files at {nranks} ranks need h5py built with parallel HDF5, and this h5py is serial: "
            f"run on 1 rank, or build h5py against your MPI's parallel HDF5 ({H5PY_BUILD}; "
            f"README 'Installing' gives the build dependencies)")


def require_parallel_hdf5(nranks):
    """Raise :class:`DeckError` (on every rank) if restart files cannot work at ``nranks`` ranks."""
    reason = missing_parallel_hdf5(nranks)
    if reason:
        raise DeckError(reason)


def first_restart_command(text):
    """``(command, line number)`` of the first command in deck ``text`` that reads or writes a restart
    file (``read_restart``, ``write_restart``, ``restart N ...`` with N not 0), or None.  Lines whose
    command name comes from a variable are not seen; the commands' own check covers them."""
    for line, lineno in logical_lines(text):
        words = strip_comment(line).split()
        if words and (words[0] in ("read_restart", "write_restart") or
                      (words[0] == "restart" and words[1:2] != ["0"])):
            return words[0], lineno
    return None


def check_deck_file(par, path):
    """Raise :class:`DeckError` (every rank) naming the deck line if the deck file ``path`` has a
    restart command and restart files cannot work at this job's rank count.  ``par`` is the job's
    :class:`~pshell.parallel.comm.Parallel`; rank 0 reads the file.  An unreadable deck passes here:
    running it reports that."""
    reason = missing_parallel_hdf5(par.size)
    if reason is None:
        return
    found = None
    if par.is_root:
        try:
            with open(path, encoding="utf-8") as fh:
                found = first_restart_command(fh.read())
        except (OSError, UnicodeDecodeError):
            found = None
    _refuse(reason, par.bcast(found), path)


def check_deck_text(par, text, name):
    """As :func:`check_deck_file` for deck ``text`` held by every rank (a deck read from standard
    input), named ``name`` in the message."""
    reason = missing_parallel_hdf5(par.size)
    if reason is not None:
        _refuse(reason, first_restart_command(text), name)


def _refuse(reason, found, name):
    """Raise the DeckError for ``found`` = (command, line) of deck ``name``; nothing if None."""
    if found:
        command, lineno = found
        raise DeckError(reason, where=f"{name}:{lineno}: {command}")
