"""The bond table: one row per bond, kept by the rank that owns the bond's lower-tag particle.

Rank-local.  Persistent columns (carried by migration and restarts): the core columns

========= ========================================================================================
tag1,tag2 global particle ids, ``tag1 < tag2``
btype     bond type (1..nbondtypes); 0 = broken (kept until ``delete_bonds ... remove``)
========= ========================================================================================

and the per-bond history of the bond styles (each style declares its columns in
:attr:`pshell.styles.base.BondStyle.history`; the table carries their union).  Every table carries
the columns of ``rheo/shell``, which ``bpm/spring`` shares (r0, fbond), so every scene's table
and restart layout is the same unless a style declares a column beyond them
(:meth:`BondTable.declare`):

========= ========================================================================================
r0        reference length (length); rheo/shell: set when the bond enables, 0 while pending;
          bpm/spring: set at the first force call of the first run, or of the bond if made later
timer     formation timer (time, rheo/shell): sum of the timesteps it has been eligible
enabled   0 pending, 1 enabled (rheo/shell)
fbond     scalar force F applied in the last force evaluation, the force on tag1 being F d / |d|
          with d = x1 - x2 (force; positive = repulsive), 0 if none; part of the force state, so
          kept by restarts
========= ========================================================================================

Derived columns, rebuilt by the engine and not saved:

========= ========================================================================================
i1, i2    local row of tag1 (always owned) and of the nearest copy of tag2 (owned or ghost)
========= ========================================================================================

Row order is part of the state: the order in which bond forces are added to a particle decides the
last bits of the sum, so the table is sorted by (tag1, tag2) at every neighbour rebuild, and bonds made
between rebuilds (``fix rheo/oxidation``) are inserted at their places in that order
(:meth:`BondTable.insert_sorted`), so the table is the one a rebuild would have sorted and a scene's
bond forces do not depend on when the lists are rebuilt.  Commands between runs append (the run's
set-up rebuild sorts).  Restarts keep the order.
"""

import numpy as np

CORE = {"tag1": np.int64, "tag2": np.int64, "btype": np.int32}
SHARED_HISTORY = {"r0": np.float64, "timer": np.float64, "enabled": np.int8, "fbond": np.float64}
PERSISTENT = {**CORE, **SHARED_HISTORY}
DERIVED = {"i1": np.int64, "i2": np.int64}

BOND_DTYPE = np.dtype([(k, v) for k, v in PERSISTENT.items()])   # the layout of every table without extra columns


class BondTable:
    """Bonds owned by this rank (see module docstring)."""

    def __init__(self, capacity=64):
        self.n = 0
        self.capacity = 0
        self.persistent = dict(PERSISTENT)
        for name, dt in {**PERSISTENT, **DERIVED}.items():
            setattr(self, name, np.zeros(0, dtype=dt))
        self.ensure_capacity(capacity)

    @property
    def dtype(self):
        """Structured dtype of this table's persistent columns (the migration and restart row)."""
        return np.dtype([(k, v) for k, v in self.persistent.items()])

    def declare(self, history, who):
        """Carry the per-bond columns ``history`` (name -> dtype) of bond style ``who``: a column not
        yet in the table is added (zeros in existing rows); one already there must have the same dtype."""
        for name, dt in history.items():
            have = self.persistent.get(name)
            if have is None:
                self.persistent[name] = dt
                setattr(self, name, np.zeros(self.capacity, dtype=dt))
            elif np.dtype(have) != np.dtype(dt):
                raise ValueError(f"bond style {who}: history column {name} is {np.dtype(dt)}, the bond table "
                                 f"holds it as {np.dtype(have)}")

    def empty_rows(self, n):
        """``n`` zeroed rows of this table's persistent layout (new bonds: pending, r0 0)."""
        return np.zeros(n, dtype=self.dtype)

    def _columns(self):
        return {**self.persistent, **DERIVED}

    def ensure_capacity(self, n):
        if n <= self.capacity:
            return
        new = max(int(n * 1.25) + 64, 2 * self.capacity)
        for name, dt in self._columns().items():
            old = getattr(self, name)
            arr = np.zeros(new, dtype=dt)
            arr[:self.n] = old[:self.n]
            setattr(self, name, arr)
        self.capacity = new

    def rows(self, index=None):
        """Persistent columns of rows ``index`` (default all) as a structured array."""
        sl = slice(0, self.n) if index is None else index
        out = np.empty(self.n if index is None else len(index), dtype=self.dtype)
        for name in self.persistent:
            out[name] = getattr(self, name)[sl]
        return out

    def append(self, rows, i1=None, i2=None):
        """Append structured ``rows`` (any layout holding the core columns; history columns they
        lack are zero); optional resolved local indices."""
        n0, n = self.n, len(rows)
        self.ensure_capacity(n0 + n)
        given = rows.dtype.names
        for name in self.persistent:
            getattr(self, name)[n0:n0 + n] = rows[name] if name in given else 0
        self.i1[n0:n0 + n] = -1 if i1 is None else i1
        self.i2[n0:n0 + n] = -1 if i2 is None else i2
        self.n = n0 + n

    def add_pairs(self, tag, a, c, btype):
        """New bonds of type ``btype`` between the local rows ``a`` and ``c`` (equal-length index arrays,
        ``tag`` the per-row ids), inserted at their sorted places (:meth:`insert_sorted`); two periodic
        images of one partner give one bond.  Returns the number of bonds added (rank-local)."""
        m = len(a)
        if m == 0:
            return 0
        rows = np.zeros(m, dtype=BOND_DTYPE)
        rows["tag1"] = tag[a]
        rows["tag2"] = tag[c]
        if m > 1:
            _, first = np.unique(rows[["tag1", "tag2"]], return_index=True)
            if len(first) < m:
                keep = np.sort(first)
                rows, a, c = rows[keep], a[keep], c[keep]
        rows["btype"] = btype
        self.insert_sorted(rows, a, c)
        return len(rows)

    def insert_sorted(self, rows, i1, i2):
        """Insert structured ``rows`` (layout as for :meth:`append`) with resolved local indices at their
        places in the (tag1, tag2) order, each after the rows of the same pair already there: the
        table a stable :meth:`sort` of ``append(rows)`` gives, in O(n) (the table must be sorted, as
        it is after every rebuild and stays while rows are only removed by :meth:`keep` or inserted here)."""
        n0, m = self.n, len(rows)
        if m == 0:
            return
        t1, t2 = rows["tag1"].astype(np.int64), rows["tag2"].astype(np.int64)
        span = int(max(t2.max(), self.tag2[:n0].max() if n0 else 0)) + 1   # tag1 < tag2 <= span - 1
        if span > 3_000_000_000:     # tag1 * span + tag2 would pass 2^63: sort the whole table instead
            self.append(rows, i1, i2)
            self.sort()
            return
        new_key = t1 * span + t2
        order = np.argsort(new_key, kind="stable")
        pos = np.searchsorted(self.tag1[:n0] * span + self.tag2[:n0], new_key[order], side="right")
        dest = pos + np.arange(m)                     # rows of the new bonds in the merged table
        old = np.ones(n0 + m, dtype=bool)
        old[dest] = False
        self.ensure_capacity(n0 + m)
        given = rows.dtype.names
        new_cols = {name: (rows[name][order] if name in given else 0) for name in self.persistent}
        new_cols["i1"] = np.asarray(i1)[order]
        new_cols["i2"] = np.asarray(i2)[order]
        for name in self._columns():
            arr = getattr(self, name)
            arr[:n0 + m][old] = arr[:n0].copy()
            arr[dest] = new_cols[name]
        self.n = n0 + m

    def keep(self, keep):
        """Keep rows where boolean ``keep`` (n,) is true, preserving order."""
        idx = np.flatnonzero(keep)
        m = len(idx)
        if m == self.n:
            return
        for name in self._columns():
            arr = getattr(self, name)
            arr[:m] = arr[idx]
        self.n = m

    def lengths(self, x, index=None):
        """Current length of each bond (or of rows ``index``) from positions ``x`` (length), between the
        resolved rows (rank-local; the longest with the minimum image is
        :func:`pshell.kernels.neighbor.longest_bond`).  Unresolved rows give 0."""
        rows = np.arange(self.n) if index is None else np.asarray(index)
        a, b = self.i1[rows], self.i2[rows]
        ok = (a >= 0) & (b >= 0)
        out = np.zeros(len(rows))
        d = x[a[ok]] - x[b[ok]]
        out[ok] = np.sqrt((d * d).sum(axis=1))
        return out

    def sort(self):
        """Sort rows by (tag1, tag2): the canonical order."""
        n = self.n
        if n < 2:
            return
        order = np.lexsort((self.tag2[:n], self.tag1[:n]))
        if np.any(order != np.arange(n)):
            for name in self._columns():
                arr = getattr(self, name)
                arr[:n] = arr[order]
