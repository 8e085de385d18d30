"""Struct-of-arrays particle store: owned rows first, then ghosts.

Rank-local.  Rows ``[0, nlocal)`` are the particles this rank owns, rows ``[nlocal, nall)`` are
ghost copies of particles owned here or elsewhere (periodic images carry shifted positions).  Arrays
are allocated with spare capacity, so ``p.x`` is longer than ``nall``: always slice with
``p.x[:p.nall]`` or pass ``nall`` to a kernel.

Fields and units:

========== ======= ====================================================================
name        shape   meaning
========== ======= ====================================================================
tag         (n,)    global particle id, 1-based (int64)
type        (n,)    atom type, 1-based
mask        (n,)    group membership bits (bit 0 = group ``all``)
x           (n,3)   position (length); wrapped into the box for periodic dimensions
v           (n,3)   velocity (length/time)
f           (n,3)   force (force); part of the state, kept between runs and in restarts
image       (n,3)   periodic image counts (unwrapped x = x + image * box length)
mass        (n,)    mass (mass)
phase       (n,)    RHEO phase set by ``set ... rheo/status``: 0 fluid, 1 solid
status      (n,)    surface class bits of ``fix rheo`` (see :mod:`pshell.kernels.surface`)
coord       (n,)    coordination number of ``fix rheo`` surface detection
rsurface    (n,)    distance to the nearest surface particle (length)
xref        (n,3)   reference position: unwrapped position when ``bond_style`` ran (length)
xhold       (n,3)   position at the last neighbour-list build (for the skin check)
========== ======= ====================================================================

Every field is carried when a particle migrates; ``BORDER_FIELDS`` are copied to ghosts.
"""

import numpy as np

FIELDS = {
    "tag": (np.int64, ()),
    "type": (np.int32, ()),
    "mask": (np.int64, ()),
    "x": (np.float64, (3,)),
    "v": (np.float64, (3,)),
    "f": (np.float64, (3,)),
    "image": (np.int32, (3,)),
    "mass": (np.float64, ()),
    "phase": (np.int32, ()),
    "status": (np.int32, ()),
    "coord": (np.int32, ()),
    "rsurface": (np.float64, ()),
    "xref": (np.float64, (3,)),
    "xhold": (np.float64, (3,)),
}

BORDER_FIELDS = ("tag", "type", "mask", "x", "v", "mass", "phase", "status", "rsurface", "xref")

MIGRATE_DTYPE = np.dtype([(name, dt, shape) for name, (dt, shape) in FIELDS.items()])
BORDER_DTYPE = np.dtype([(name, FIELDS[name][0], FIELDS[name][1]) for name in BORDER_FIELDS])


class Particles:
    """Owned and ghost particles of one rank (see module docstring for the fields)."""

    def __init__(self, capacity=256):
        self.capacity = 0
        self.nlocal = 0
        self.nghost = 0
        for name, (dt, shape) in FIELDS.items():
            setattr(self, name, np.zeros((0,) + shape, dtype=dt))
        self.ensure_capacity(capacity)

    @property
    def nall(self):
        return self.nlocal + self.nghost

    def ensure_capacity(self, n):
        """Grow every array to hold at least ``n`` rows, keeping rows ``[0, nall)``."""
        if n <= self.capacity:
            return
        new = max(int(n * 1.25) + 64, 2 * self.capacity)
        keep = self.nall
        for name, (dt, shape) in FIELDS.items():
            old = getattr(self, name)
            arr = np.zeros((new,) + shape, dtype=dt)
            arr[:keep] = old[:keep]
            setattr(self, name, arr)
        self.capacity = new

    # ---- owned rows ---------------------------------------------------------------------------------
    def clear_ghosts(self):
        self.nghost = 0

    def pack(self, index, dtype=MIGRATE_DTYPE):
        """Rows ``index`` as a structured array of ``dtype`` (migration or border layout)."""
        rows = np.empty(len(index), dtype=dtype)
        for name in dtype.names:
            rows[name] = getattr(self, name)[index]
        return rows

    def append_local(self, rows):
        """Append structured ``rows`` (any subset of fields; others zero) as owned particles.

        Ghosts are discarded (they are rebuilt after any change of the owned set).
        """
        self.nghost = 0
        n0, n = self.nlocal, len(rows)
        self.ensure_capacity(n0 + n)
        for name in FIELDS:
            arr = getattr(self, name)
            if name in rows.dtype.names:
                arr[n0:n0 + n] = rows[name]
            else:
                arr[n0:n0 + n] = 0
        self.nlocal = n0 + n

    def append_ghosts(self, rows, shift=None):
        """Append border ``rows`` as ghosts; ``shift`` (3,) is added to their positions."""
        n0, n = self.nall, len(rows)
        self.ensure_capacity(n0 + n)
        for name in BORDER_FIELDS:
            getattr(self, name)[n0:n0 + n] = rows[name]
        if shift is not None:
            self.x[n0:n0 + n] += shift
        self.nghost += n
        return n0

    def keep_local(self, keep):
        """Keep only owned rows where the boolean ``keep`` (nlocal,) is true, preserving order."""
        self.nghost = 0
        idx = np.flatnonzero(keep)
        n = len(idx)
        for name in FIELDS:
            arr = getattr(self, name)
            arr[:n] = arr[idx]
        self.nlocal = n

    def sort_local_by_tag(self):
        """Order owned rows by tag (the canonical order that makes runs reproducible); drops ghosts.

        Returns the permutation applied (new row i was old row ``order[i]``).
        """
        self.nghost = 0
        n = self.nlocal
        order = np.argsort(self.tag[:n], kind="stable")
        if np.any(order != np.arange(n)):
            for name in FIELDS:
                arr = getattr(self, name)
                arr[:n] = arr[order]
        return order
