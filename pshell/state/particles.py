"""Struct-of-arrays particle store: owned rows first, then ghosts.

Rank-local.  Rows ``[0, nlocal)`` are the particles this rank owns, rows ``[nlocal, nall)`` are
ghost copies of particles owned here or elsewhere (periodic images carry shifted positions).  Arrays
are allocated with spare capacity, so ``p.x`` is longer than ``nall``: always slice with
``p.x[:p.nall]`` or pass ``nall`` to a kernel.

The store holds only the fields of the scene (:mod:`pshell.state.fields`): the core fields of every
atom style, those of the deck's ``atom_style`` (:meth:`Particles.set_style`) and those fixes add
(:meth:`Particles.add_field`).  Each field is an attribute (``p.x``, ``p.rho``); a field the scene
does not have is not allocated (``p.has("rho")`` is False), so a shell-only scene allocates,
migrates and communicates no SPH array.  Every field is carried when a particle migrates;
``border`` fields are copied to ghosts.

Core fields and units:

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
xhold       (n,3)   position at the last neighbour-list build (for the skin check)
========== ======= ====================================================================
"""

import numpy as np

from . import fields as fl


class Particles:
    """Owned and ghost particles of one rank (see module docstring for the fields)."""

    def __init__(self, capacity=256):
        self.capacity = 0
        self.nlocal = 0
        self.nghost = 0
        self.fields = {}                 # name -> Field, in the order fields were added
        self._dtypes = {}
        for name in fl.CORE:
            self.add_field(name)
        self.ensure_capacity(capacity)

    @property
    def nall(self):
        return self.nlocal + self.nghost

    # ---- the fields ---------------------------------------------------------------------------------
    def set_style(self, style):
        """Add the fields of pshell atom style ``style`` (zeros for the rows already present)."""
        for name in fl.style_fields(style):
            self.add_field(name)

    def add_field(self, field, dtype=None, shape=(), **flags):
        """Allocate per-atom field ``field`` (a :class:`~pshell.state.fields.Field`, a name of
        :data:`~pshell.state.fields.KNOWN`, or a scene's own field given by name with ``dtype``,
        ``shape`` and flags, known to this store only) with zeros in every row.  A field already present is kept as it is.  Every rank
        must add the same fields in the same order (border and migration messages carry them)."""
        if isinstance(field, str):
            if dtype is None:
                field = self.fields[field] if field in self.fields else fl.KNOWN[field]
            else:
                # a scene's own field (its layout may depend on the scene, e.g. gradv on the dimension):
                # kept in this store only, so a later scene in the same process may lay it out anew
                field = fl.Field(field, dtype, shape, **flags)
                known = fl.KNOWN.get(field.name)
                if known is not None and known != field:
                    raise ValueError(f"per-atom field '{field.name}' is {known}, not {field}")
        if field.name in self.fields:
            if self.fields[field.name] != field:
                raise ValueError(f"per-atom field '{field.name}' is already allocated as {self.fields[field.name]}")
            return
        self.fields[field.name] = field
        setattr(self, field.name, np.zeros((self.capacity,) + field.shape, dtype=field.dtype))
        self._dtypes = {}
        self._clear = self.names_with("clear")

    def force_clear(self):
        """Zero the fields with the ``clear`` flag (``f``; ``drho``, ``heatflow`` of the rheo styles) on
        owned and ghost rows, as LAMMPS's force_clear before the force passes."""
        n = self.nall
        for name in self._clear:
            getattr(self, name)[:n] = 0

    def has(self, name):
        """True if field ``name`` is allocated."""
        return name in self.fields

    def names_with(self, flag):
        """Names of the allocated fields with ``flag`` set (in store order)."""
        return tuple(n for n, f in self.fields.items() if getattr(f, flag))

    def dtype(self, flag="migrate"):
        """Structured row dtype of the fields with ``flag`` (``migrate``, ``border``, ``restart``)."""
        dt = self._dtypes.get(flag)
        if dt is None:
            dt = self._dtypes[flag] = np.dtype([(f.name, f.dtype, f.shape) for f in self.fields.values()
                                                if getattr(f, flag)])
        return dt

    @property
    def migrate_dtype(self):
        return self.dtype("migrate")

    @property
    def border_dtype(self):
        return self.dtype("border")

    def ensure_capacity(self, n):
        """Grow every array to hold at least ``n`` rows, keeping rows ``[0, nall)``."""
        if n <= self.capacity:
            return
        new = max(int(n * 1.25) + 64, 2 * self.capacity)
        keep = self.nall
        for name, f in self.fields.items():
            old = getattr(self, name)
            arr = np.zeros((new,) + f.shape, dtype=f.dtype)
            arr[:keep] = old[:keep]
            setattr(self, name, arr)
        self.capacity = new

    # ---- owned rows ---------------------------------------------------------------------------------
    def clear_ghosts(self):
        self.nghost = 0

    def pack(self, index, dtype=None):
        """Rows ``index`` as a structured array of ``dtype`` (default: the migration layout)."""
        dtype = self.migrate_dtype if dtype is None else dtype
        rows = np.empty(len(index), dtype=dtype)
        for name in dtype.names:
            rows[name] = getattr(self, name)[index]
        return rows

    def new_rows(self, n):
        """``n`` zero rows of the migration layout (for creating particles)."""
        return np.zeros(n, dtype=self.migrate_dtype)

    def append_local(self, rows):
        """Append structured ``rows`` (any subset of fields; others zero, unknown ones dropped) as owned
        particles.

        Ghosts are discarded (they are rebuilt after any change of the owned set).
        """
        self.nghost = 0
        n0, n = self.nlocal, len(rows)
        self.ensure_capacity(n0 + n)
        for name in self.fields:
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
        for name in rows.dtype.names:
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
        for name in self.fields:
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
            for name in self.fields:
                arr = getattr(self, name)
                arr[:n] = arr[order]
        return order
