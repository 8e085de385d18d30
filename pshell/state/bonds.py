"""The bond table: one row per bond, kept by the rank that owns the bond's lower-tag particle.

Rank-local.  Persistent columns (carried by migration and restarts):

========= ========================================================================================
tag1,tag2 global particle ids, ``tag1 < tag2``
btype     bond type (1..nbondtypes); 0 = broken (kept until ``delete_bonds ... remove``)
r0        reference length set when the bond enables (length); 0 while pending
timer     formation timer (time): sum of the timesteps it has been eligible
enabled   0 pending, 1 enabled
fbond     scalar force applied in the last force evaluation (force; positive = repulsive), 0 if none;
          part of the force state, so kept by restarts
========= ========================================================================================

Derived columns, rebuilt by the engine and not saved:

========= ========================================================================================
i1, i2    local row of tag1 (always owned) and of the nearest copy of tag2 (owned or ghost)
========= ========================================================================================

Row order is part of the state: the order in which bond forces are added to a particle decides the
last bits of the sum, so the table is sorted by (tag1, tag2) at every neighbour rebuild and new bonds
are appended in the (deterministic) order they are made.  Restarts keep it.
"""

import numpy as np

PERSISTENT = {
    "tag1": np.int64,
    "tag2": np.int64,
    "btype": np.int32,
    "r0": np.float64,
    "timer": np.float64,
    "enabled": np.int8,
    "fbond": np.float64,
}
DERIVED = {"i1": np.int64, "i2": np.int64}

BOND_DTYPE = np.dtype([(k, v) for k, v in PERSISTENT.items()])


class BondTable:
    """Bonds owned by this rank (see module docstring)."""

    def __init__(self, capacity=64):
        self.n = 0
        self.capacity = 0
        for name, dt in {**PERSISTENT, **DERIVED}.items():
            setattr(self, name, np.zeros(0, dtype=dt))
        self.ensure_capacity(capacity)

    def ensure_capacity(self, n):
        if n <= self.capacity:
            return
        new = max(int(n * 1.25) + 64, 2 * self.capacity)
        for name, dt in {**PERSISTENT, **DERIVED}.items():
            old = getattr(self, name)
            arr = np.zeros(new, dtype=dt)
            arr[:self.n] = old[:self.n]
            setattr(self, name, arr)
        self.capacity = new

    def rows(self, index=None):
        """Persistent columns of rows ``index`` (default all) as a structured array."""
        sl = slice(0, self.n) if index is None else index
        out = np.empty(self.n if index is None else len(index), dtype=BOND_DTYPE)
        for name in PERSISTENT:
            out[name] = getattr(self, name)[sl]
        return out

    def append(self, rows, i1=None, i2=None):
        """Append structured ``rows`` (BOND_DTYPE); optional resolved local indices."""
        n0, n = self.n, len(rows)
        self.ensure_capacity(n0 + n)
        for name in PERSISTENT:
            getattr(self, name)[n0:n0 + n] = rows[name]
        self.i1[n0:n0 + n] = -1 if i1 is None else i1
        self.i2[n0:n0 + n] = -1 if i2 is None else i2
        self.n = n0 + n

    def keep(self, keep):
        """Keep rows where boolean ``keep`` (n,) is true, preserving order."""
        idx = np.flatnonzero(keep)
        m = len(idx)
        if m == self.n:
            return
        for name in {**PERSISTENT, **DERIVED}:
            arr = getattr(self, name)
            arr[:m] = arr[idx]
        self.n = m

    def lengths(self, x, index=None, box=None):
        """Current length of each bond (or of rows ``index``) from positions ``x`` (length); the
        partners must be resolved (rank-local).  With ``box``, the minimum image of the partner
        (the resolved copy may be stale after large moves).  Unresolved rows give 0."""
        rows = np.arange(self.n) if index is None else np.asarray(index)
        a, b = self.i1[rows], self.i2[rows]
        ok = (a >= 0) & (b >= 0)
        out = np.zeros(len(rows))
        d = x[a[ok]] - x[b[ok]]
        if box is not None:
            d = box.minimum_image(d)
        out[ok] = np.sqrt((d * d).sum(axis=1))
        return out

    def sort(self):
        """Sort rows by (tag1, tag2): the canonical order."""
        n = self.n
        if n < 2:
            return
        order = np.lexsort((self.tag2[:n], self.tag1[:n]))
        if np.any(order != np.arange(n)):
            for name in {**PERSISTENT, **DERIVED}:
                arr = getattr(self, name)
                arr[:n] = arr[order]
