"""pshell's Python interface: drive a simulation from a script, one deck command at a time, and
read or change its state with numpy.

A thin layer over :class:`pshell.session.Session` (the engine ``python -m pshell`` runs): every method
here ends in the same deck commands and state arrays, so a script and a deck give the same results.
Names follow LAMMPS's Python module (``command``, ``commands_list``, ``commands_string``,
``last_thermo``, gathers sorted by atom id) and HOOMD-blue's split between **rank-local** access
(this rank's arrays, zero copy) and **gathered** access (every atom, on rank 0 only).

Under MPI every rank runs the same script: methods marked *collective* must be called on every rank
in the same order; *rank-local* methods may be called on any rank alone.  Gathered results are
returned on rank 0 and ``None`` on the other ranks.

Units are those of the deck's ``units`` command (lj: length sigma, time tau, mass m, force
epsilon/sigma); the docstrings name the kind of unit.  See docs/python.md for a worked example.
"""

import os
import re
from contextlib import contextmanager

import numpy as np

from .errors import DeckError, PshellError

# per-atom fields of pshell.state.particles, with their kind of unit (see that module)
PER_ATOM = {
    "id": ("tag", "-"), "type": ("type", "-"), "mask": ("mask", "-"), "x": ("x", "length"),
    "v": ("v", "length/time"), "f": ("f", "force"), "image": ("image", "box lengths"),
    "mass": ("mass", "mass"), "status": ("status", "-"),
    "coordination": ("coord", "-"), "rsurface": ("rsurface", "length"), "xref": ("xref", "length"),
    "rho": ("rho", "mass/length^dim"), "drho": ("drho", "mass/length^dim/time"), "pressure": ("pressure", "pressure"),
    "viscosity": ("viscosity", "viscosity"), "temperature": ("temperature", "temperature"),
    "esph": ("esph", "energy"), "heatflow": ("heatflow", "energy/time"), "conductivity": ("conductivity", "-"),
}
WRITABLE = ("x", "v", "image", "mass", "status", "rho", "esph")
REFERENCE = re.compile(r"^([cfv])_([A-Za-z0-9_]+)(?:\[(\d+)\])?$")     # c_ID, c_ID[i], f_ID, f_ID[i], v_name

# columns of the gathered bond table: (name, bond-table column, dtype)
BOND_COLUMNS = (("id1", "tag1", np.int64), ("id2", "tag2", np.int64), ("type", "btype", np.int32),
                ("r0", "r0", np.float64), ("timer", "timer", np.float64), ("enabled", "enabled", np.int8),
                ("force", "fbond", np.float64))

PANDAS_MISSING = ("pandas is not installed: 'pip install pandas' for broken_bonds_frame(), "
                  "or use broken_bonds(), which returns a numpy structured array")


class Simulation:
    """One pshell simulation, driven from Python (collective: create it on every rank).

    ``comm`` is an mpi4py communicator (default ``MPI.COMM_WORLD``); ``log``, ``echo``, ``screen``,
    ``variables`` (``{"name": "value"}``, like ``-var``) and ``check`` are the command-line options
    of ``python -m pshell``.  Use as a context manager, or call :meth:`close` at the end: it logs
    the broken-bond records not yet published and closes the files.

    A failing command raises :class:`pshell.PshellError` (``DeckError`` for bad input, ``RunError``
    when a run cannot go on) on every rank, with the one-line message the command line prints
    (``str(err)`` is ``"<python>:3: create_atoms: expected ..."``).  After a ``RunError`` the state is
    that of the failed step: inspect it, but start a new Simulation to go on.
    """

    def __init__(self, comm=None, log="log.pshell", echo="log", screen=True, variables=None, check=False):
        from mpi4py import MPI

        from .cli import _load_kernels
        from .parallel.comm import Parallel
        from .session import Session
        self.par = Parallel(comm if comm is not None else MPI.COMM_WORLD)
        _load_kernels(self.par)
        variables = {k: [str(v)] for k, v in (variables or {}).items()}
        self.session = Session(self.par, logfile=log, echo=echo, screen=screen, variables=variables, check=check)
        self.engine = self.session.sim          # the engine's state (pshell.simulation.Simulation)
        self._ncommands = 0
        self._closed = False

    # ---- creating ----------------------------------------------------------------------------------
    @classmethod
    def from_file(cls, path, **options):
        """A Simulation that has run the deck file ``path`` (collective)."""
        sim = cls(**options)
        sim.file(path)
        return sim

    @classmethod
    def from_text(cls, text, **options):
        """A Simulation that has run the deck ``text`` (lines as in a deck file; collective)."""
        sim = cls(**options)
        sim.commands_string(text)
        return sim

    @classmethod
    def from_restart(cls, path, **options):
        """A Simulation holding the state of the restart file ``path``, on any number of ranks
        (collective; re-issue ``bond_style`` / ``bond_coeff`` and the fixes as a deck would)."""
        sim = cls(**options)
        sim.command(f"read_restart {path}")
        return sim

    # ---- commands ---------------------------------------------------------------------------------------
    def command(self, line):
        """Execute one deck line (``$`` substitution, comments and quotes as in a deck; collective).
        Raises :class:`pshell.PshellError` with the one-line message if the command fails."""
        self._ncommands += 1
        self.session.deck.execute(line, f"<python>:{self._ncommands}")

    def commands_list(self, lines):
        """Execute deck lines one after the other (collective); stops at the first error."""
        for line in lines:
            self.command(line)

    def commands_string(self, text):
        """Execute a block of deck text: several lines, ``&`` continuations (collective).  Errors name
        the line within the block: ``<python string 2>:5: ...``."""
        self._ncommands += 1
        self.session.run_text(text, f"<python string {self._ncommands}>")

    def file(self, path):
        """Execute the deck file ``path`` (read on rank 0 and broadcast; collective)."""
        self.session.run_file(path)

    def run(self, nsteps):
        """``run nsteps``: advance the simulation with all outputs of the deck (collective)."""
        self.command(f"run {int(nsteps)}")

    # ---- scalars ------------------------------------------------------------------------------------------
    @property
    def step(self):
        """Current timestep number (same on all ranks)."""
        return self.engine.step

    @property
    def time(self):
        """Simulated time (time units; same on all ranks)."""
        return self.engine.time

    @property
    def natoms(self):
        """Number of atoms in the whole system (same on all ranks)."""
        return self.engine.natoms

    @property
    def rank(self):
        return self.par.rank

    @property
    def size(self):
        return self.par.size

    @property
    def box(self):
        """``(lo, hi)``: the box corners as two (3,) arrays (length; same on all ranks), or None
        before the box exists."""
        b = self.engine.box
        return None if b is None else (b.lo.copy(), b.hi.copy())

    # ---- thermo -----------------------------------------------------------------------------------------
    def thermo(self, keyword):
        """Value of thermo keyword ``keyword`` now (``pe``, ``temp``, ``bonds``, ``c_ID[2]``,
        ``v_name`` ...; any keyword ``thermo_style custom`` accepts), normalised as thermo prints it
        (``thermo_modify norm``), in the deck's units.  Collective; same value on all ranks."""
        self.engine.settle()
        return self.engine.thermo.value_of(keyword)

    def last_thermo(self):
        """The last thermo row printed: ``{header: value}`` in column order, keyed by the printed
        column names (``Step``, ``Temp``, ``c_f`` ...) as LAMMPS's ``last_thermo()`` does; empty
        before the first run.  Same on all ranks (rank-local call)."""
        return dict(self.engine.thermo.last_values)

    # ---- per-atom arrays: rank-local ------------------------------------------------------------------------
    @property
    def nlocal(self):
        """Atoms owned by this rank (rank-local)."""
        return self.engine.particles.nlocal

    @property
    def nghost(self):
        """Ghost rows held by this rank after the owned rows (rank-local)."""
        return self.engine.particles.nghost

    def local(self, name, ghosts=False):
        """Read-only view (zero copy, rank-local) of per-atom array ``name`` on this rank.

        Rows ``[0, nlocal)`` are the atoms this rank owns, in its own order (sorted by id at every
        neighbour-list build); with ``ghosts=True`` rows ``[nlocal, nlocal + nghost)`` follow: copies
        of atoms owned by other ranks or of periodic images (positions shifted by a box length),
        as of the last step or list build, stale after a command that changed the state.  The view
        is valid until the next command or run (arrays may be reallocated).  Names: ``id type mask
        x v f image mass status coordination rsurface xref rho drho pressure viscosity temperature esph
        heatflow conductivity`` (those the scene has); ``x v f image xref`` are (n, 3),
        the others (n,)."""
        p = self.engine.particles
        arr = getattr(p, _field(name, p))[:p.nall if ghosts else p.nlocal]
        view = arr.view()
        view.flags.writeable = False
        return view

    @contextmanager
    def local_arrays(self):
        """Writable zero-copy access to this rank's owned atoms (rank-local, but enter it on every
        rank: leaving it marks the state as changed on all of them)::

            with sim.local_arrays() as a:
                a["x"][:, 0] += 0.1            # owned rows only
                a["v"][a["id"] == 7] = 0.0

        ``a[name]`` is the view of rows ``[0, nlocal)``; ``x v image mass status rho esph`` are writable, the
        others read-only (change types with the ``set`` command, which also sets the mass).  On leaving
        the block, ghosts, neighbour lists and forces are marked stale, so the next run rebuilds
        them and recomputes forces from the new state (as after a ``set`` command)."""
        sim = self.engine
        p = sim.particles

        class Owned(dict):
            def __missing__(self, name):
                view = getattr(p, _field(name, p))[:p.nlocal].view()
                view.flags.writeable = name in WRITABLE
                self[name] = view
                return view

        try:
            yield Owned()
        finally:
            sim.invalidate(rebuild=True, forces=True)

    # ---- per-atom arrays: gathered -----------------------------------------------------------------------
    def gather(self, name):
        """Per-atom array ``name`` of every atom, sorted by atom id, on rank 0 (``None`` on the
        others); a copy.  Collective.  Names and shapes as in :meth:`local`, or a per-atom value of
        the deck: ``c_ID`` / ``c_ID[i]`` (a per-atom compute such as ``nbond/atom`` or
        ``rheo/property/atom``), ``f_ID`` / ``f_ID[i]`` (a fix's per-atom values), ``v_name`` (an
        atom-style variable), evaluated now."""
        p = self.engine.particles
        arr = self.peratom(name) if REFERENCE.match(name) else getattr(p, _field(name, p))[:p.nlocal]
        rows = np.zeros(p.nlocal, dtype=[("id", np.int64), ("v", arr.dtype, arr.shape[1:])])
        rows["id"] = p.tag[:p.nlocal]
        rows["v"] = arr
        full = self.par.gather_rows(rows)
        if full is None:
            return None
        return full["v"][np.argsort(full["id"], kind="stable")]

    def peratom(self, ref):
        """This rank's owned-atom values (rows as :meth:`local`) of the deck's per-atom reference
        ``ref``: ``c_ID``, ``c_ID[i]``, ``f_ID``, ``f_ID[i]`` or ``v_name`` (a new array, in the units
        of the quantity).  Collective: computes may reduce ghost contributions."""
        from .deck.context import SimContext, compute_value
        sim = self.engine
        m = REFERENCE.match(ref)
        if m is None:
            raise DeckError(f"'{ref}' is not a per-atom reference (expected c_ID, c_ID[i], f_ID, f_ID[i], v_name)")
        kind, name, idx = m.groups()
        idx = int(idx) if idx else None
        if kind == "c":
            if name not in sim.computes:
                raise DeckError(f"{ref}: no compute with ID '{name}'")
            value = compute_value(sim, sim.computes[name], idx)
        elif kind == "f":
            fix = sim.fix_by_id(name)
            if fix is None:
                raise DeckError(f"{ref}: no fix with ID '{name}'")
            value = fix.peratom(sim)
            if value.ndim == 2:
                value = value[:, (idx or 1) - 1]
        else:
            try:
                value = sim.variables.evaluate(name, SimContext(sim))
            except KeyError:
                raise DeckError(f"{ref}: no variable '{name}'") from None
        if not isinstance(value, np.ndarray) or len(value) != sim.particles.nlocal:
            raise DeckError(f"{ref} is a global value, not a per-atom one: read it with thermo('{ref}')")
        return np.array(value, dtype=np.float64)

    def gather_ids(self):
        """Atom ids of every atom, sorted, on rank 0 (``None`` elsewhere); the rows of :meth:`gather`.
        Collective."""
        return self.gather("id")

    def scatter(self, name, values):
        """Set per-atom array ``name`` (one of ``x v image mass status rho esph`` the scene has) of every atom from ``values``
        given on rank 0 in the order of :meth:`gather` (sorted by atom id; ignored on other ranks).
        Collective; marks the state as changed, as :meth:`local_arrays` does."""
        if name not in WRITABLE:
            raise DeckError(f"scatter: '{name}' cannot be set (settable: {', '.join(WRITABLE)})")
        sim, p = self.engine, self.engine.particles
        field = getattr(p, _field(name, p))
        ids = self.gather("id")
        message = None
        if self.par.is_root:
            values = np.asarray(values, dtype=field.dtype)
            want = (len(ids),) + field.shape[1:]
            if values.shape != want:
                message = f"scatter {name}: expected an array of shape {want}, got {values.shape}"
        self.par.check(message, DeckError)
        ids, values = self.par.bcast((ids, values if self.par.is_root else None))
        rows = np.searchsorted(ids, p.tag[:p.nlocal])
        field[:p.nlocal] = values[rows]
        sim.invalidate(rebuild=True, forces=True)

    # ---- bonds ------------------------------------------------------------------------------------------
    def bonds(self):
        """The bond table of the whole system on rank 0 (``None`` elsewhere), one row per bond sorted
        by (id1, id2), as a numpy structured array with columns ``id1 < id2`` (atom ids), ``type``
        (0 = broken, kept until ``delete_bonds ... remove``), ``r0`` (length; 0 while pending),
        ``timer`` (time), ``enabled`` (0 pending, 1 enabled) and ``force`` (scalar force of the last
        force evaluation, positive = repulsive; force units).  Collective."""
        b = self.engine.bonds
        rows = np.zeros(b.n, dtype=[(name, dt) for name, _, dt in BOND_COLUMNS])
        for name, col, _ in BOND_COLUMNS:
            rows[name] = getattr(b, col)[:b.n]
        full = self.par.gather_rows(rows)
        if full is None:
            return None
        return full[np.lexsort((full["id2"], full["id1"]))]

    def local_bonds(self):
        """This rank's bonds (rank-local, zero copy, read-only): ``{column: view}`` with the columns of
        :meth:`bonds` over the rows of the bond table this rank owns, those whose lower-id atom it
        owns, in table order.  Valid until the next command or run."""
        b = self.engine.bonds
        out = {}
        for name, col, _ in BOND_COLUMNS:
            view = getattr(b, col)[:b.n].view()
            view.flags.writeable = False
            out[name] = view
        return out

    def broken_bonds(self):
        """Every broken-bond record of the run so far, on rank 0 (``None`` elsewhere), as a numpy
        structured array sorted by (step, id1, id2): the records already published to the broken-bond
        log (read back from it, so a run continued from a restart includes the earlier jobs' records)
        followed by those still waiting for the next ``step % N == 0``.  Columns are those of the log
        (``id1 id2 type step time r0 strain x y z x_ref y_ref z_ref``; units in docs/broken-bonds.md).
        Published records live only in the log: with ``bond_style ... log none`` this raises a
        DeckError.  Collective."""
        style = self.engine.bond_style
        if style is None:
            raise DeckError("broken_bonds(): there is no bond style, so there are no broken bonds")
        if style.records.log_path == "none":
            raise DeckError("broken_bonds(): the bond style writes no log ('log none'), and published "
                            "records are kept only there: use bond_style rheo/shell ... log FILE.h5")
        from .output.broken_log import read_log
        waiting = self.par.gather_rows(style.records.unpublished())
        if not self.par.is_root:
            return None
        log = style.records.log
        written = log is not None and (log.started or log.continuing) and os.path.exists(log.path)
        if written:
            published = read_log(log.path)
            out = np.concatenate([published, _log_layout(waiting, published.dtype)])
        else:
            out = _log_layout(waiting, None)
        return out[np.lexsort((out["id2"], out["id1"], out["step"]))]

    def broken_bonds_frame(self):
        """:meth:`broken_bonds` as a pandas DataFrame on rank 0 (``None`` elsewhere), one column per
        record field.  Collective.  Raises ImportError with the install command if pandas is
        missing (checked on every rank before any data moves)."""
        try:
            import pandas
        except ImportError:
            raise ImportError(PANDAS_MISSING) from None
        records = self.broken_bonds()
        return None if records is None else pandas.DataFrame.from_records(records)

    # ---- end -----------------------------------------------------------------------------------------------
    def close(self):
        """End the simulation as a deck's end does (collective): log the broken-bond records not yet
        published, flush and close the log and dump files.  Called by ``with`` and safe to repeat."""
        if self._closed:
            return
        self._closed = True
        self.session.finish()

    def __enter__(self):
        return self

    def __exit__(self, kind, value, tb):
        if kind is None or isinstance(value, PshellError):
            self.close()          # every rank raised a PshellError together: finishing is collective
        else:
            self.session.close()  # an unexpected error may be on one rank only: close files, no MPI
            self._closed = True
        return False


def _field(name, p):
    """Particle-store attribute of per-atom array ``name``; a DeckError naming the choices otherwise
    (also for an array this scene's atom style and fixes do not have)."""
    if name not in PER_ATOM:
        raise DeckError(f"unknown per-atom array '{name}' (expected {', '.join(PER_ATOM)})")
    field = PER_ATOM[name][0]
    if not p.has(field):
        raise DeckError(f"per-atom array '{name}' does not exist in this scene (its atom style or fixes do not "
                        f"have it)")
    return field


def _log_layout(records, dtype):
    """Unpublished records (fields named as in pshell.styles.broken_records, ``x/ref``) in the column
    layout of the log (``x_ref``): ``dtype`` when given, else the records' own fields renamed."""
    names = {n.replace("/", "_"): n for n in records.dtype.names}
    if dtype is None:
        dtype = np.dtype([(k, records.dtype[v]) for k, v in names.items()])
    out = np.zeros(len(records), dtype=dtype)
    for col in dtype.names:
        if col in names:
            out[col] = records[names[col]]
        elif out[col].dtype.kind == "f":
            out[col] = np.nan          # a log column the in-memory records do not carry
    return out
