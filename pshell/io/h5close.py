"""Closing HDF5 objects after a failed write without crashing the process.

When HDF5 (1.10, as shipped here) cannot flush a file on close (ENOSPC, EDQUOT, EIO), ``close``
raises and leaves the file half torn down; freeing the h5py object later (when the exception and
its frames are dropped, or at interpreter exit) calls ``H5F__close_cb`` / ``H5D_close`` on that
state and the process dies with SIGSEGV (exit 139, no ERROR line: issue 10).  pshell avoids the
failure in the first place by allocating the space before it writes
(:func:`pshell.io.outfiles.reserve_space`); :func:`close` is the last line of defence: an object
whose close failed is kept referenced for the rest of the process, and :func:`exit_if_poisoned`
ends the process with ``os._exit`` after the error was reported, before the interpreter or HDF5's
own exit handler can free it.  Rank-local.
"""

import os
import sys

_FAILED = []


def close(obj):
    """``obj.close()`` (an h5py File or a low-level ID); on failure keep ``obj`` alive and re-raise."""
    try:
        obj.close()
    except BaseException:
        _FAILED.append(obj)
        raise


def exit_if_poisoned(status):
    """If an HDF5 object failed to close, flush the standard streams and end the process now with
    ``status`` (no interpreter clean-up: freeing that object would crash the process)."""
    if not _FAILED:
        return
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    os._exit(status)
