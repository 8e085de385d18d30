"""Broken-bond records of the bond styles (SPEC 6): one buffer and one log per scene, shared by the
sub-styles of ``bond_style hybrid``; each record carries its bond type.

A record is made once, by the rank owning the bond, in the step the bond breaks (never for a deleted
pending bond).  Records gather in a rank-local buffer; at every step that is a multiple of N one
Gatherv brings the interval's records to rank 0, which sorts them by (time, id1, id2) and publishes
them as that interval's block: the block is what ``f_FIXID`` gives to ``dump local`` and
``compute reduce`` *on that step* (on other steps the fix has no rows), and it is appended to the
run's broken-bond log (:mod:`pshell.output.broken_log`).  N and FIXID come from
``store/local FIXID N attrs``; without store/local records are still made and logged, every
``DEFAULT_EVERY`` steps.  Records not yet published travel in restarts; those still unpublished when
the deck ends are written to the log then.  Buffers grow as needed.

Record columns (:data:`pshell.output.broken_log.COLUMNS`, all kept and logged): ``id1 < id2``
(tags), ``type`` (the bond's type before it broke), ``step`` (timestep number of the break), ``time``
(simulation time of the break; time), ``r0`` (length) and ``strain`` = (r - r0) / r0 at the break,
``x y z`` (midpoint of the pair at the break, minimum image, not wrapped; length) and
``x_ref y_ref z_ref`` (midpoint of the two reference positions, minimum image; length).  The
``store/local`` attributes chosen in the deck (LAMMPS's names, :data:`STORE_ATTRS`) select what
``f_FIXID`` shows; its ``time`` is the step, as in LAMMPS.
"""

import numpy as np

from ..deck.args import to_float
from ..errors import DeckError, RunError
from ..output.broken_log import LOG_DTYPE, BrokenBondLog
from .base import Fix

DEFAULT_EVERY = 1000
DEFAULT_LOG = "broken_bonds.h5"

RECORD_DTYPE = LOG_DTYPE
STORE_ATTRS = {"id1": "id1", "id2": "id2", "time": "step", "x": "x", "y": "y", "z": "z",
               "x/ref": "x_ref", "y/ref": "y_ref", "z/ref": "z_ref"}   # store/local attribute -> column
RECORD_ATTRS = tuple(STORE_ATTRS)


class RecordOptions:
    """The ``store/local FIXID N attr ...`` and ``log FILE|none`` keywords of a bond style's line."""

    def __init__(self, style):
        self.style = style
        self.store_id = None
        self.store_every = 0
        self.store_attrs = []
        self.log = DEFAULT_LOG
        self.explicit = False      # store/local or log given

    def parse(self, args, i):
        """Parse the keyword at ``args[i]`` if it is one of these; the index after it, else None."""
        kw = args[i]
        if kw == "store/local":
            if i + 2 >= len(args):
                raise DeckError(f"bond_style {self.style}: store/local expects FIXID N and attributes")
            self.store_id = args[i + 1]
            n = to_float(args[i + 2], "store/local N")
            if n < 1 or not float(n).is_integer():
                raise DeckError(f"bond_style {self.style}: store/local N must be a positive integer, got {args[i + 2]}")
            self.store_every = int(n)
            j = i + 3
            attrs = []
            while j < len(args) and args[j] in RECORD_ATTRS:
                attrs.append(args[j])
                j += 1
            if not attrs:
                got = args[j] if j < len(args) else "nothing"
                raise DeckError(f"bond_style {self.style}: store/local expects attributes from "
                                f"{' '.join(RECORD_ATTRS)}, got {got}")
            self.store_attrs = attrs
            self.explicit = True
            return j
        if kw == "log":
            if i + 1 >= len(args):
                raise DeckError(f"bond_style {self.style}: log expects a file name (.h5 or .csv) or none")
            self.log = args[i + 1]
            if self.log != "none" and not self.log.lower().endswith((".h5", ".hdf5", ".csv")):
                raise DeckError(f"bond_style {self.style}: log file '{self.log}' must end in .h5, .hdf5 or .csv")
            self.explicit = True
            return i + 2
        return None

    def make(self, sim):
        """Claim the log file (collective) and create the record buffer."""
        if self.log != "none":
            sim.out.claims.claim(self.log, f"bond_style {self.style} log")
        return BrokenBondRecords(self.store_attrs or list(RECORD_ATTRS), self.store_every or DEFAULT_EVERY,
                                 self.log, self.store_id)


class BrokenBondRecords:
    """The record buffer of the bond style (rank-local), its publication, log and summary counts."""

    def __init__(self, attrs, every, log_path, store_id=None):
        self.attrs = list(attrs)
        self.store_id = store_id
        self.every = every
        self.log_path = log_path
        self.log = None
        self.buffer = np.zeros(64, dtype=RECORD_DTYPE)
        self.n = 0
        self.block = np.zeros(0, dtype=RECORD_DTYPE)   # last published block (rank 0 only)
        self.block_step = -1
        self.total_published = 0                      # global count, all ranks
        self.made_this_run = 0                        # rank-local count, for the run summary
        self.fix = None

    def adopt(self, old):
        """Take over the unpublished records and counts of a previous definition (re-issued bond_style)."""
        self.append(old.buffer[:old.n])
        self.total_published = old.total_published
        self.made_this_run = old.made_this_run
        if old.log_path == self.log_path:
            self.log = old.log

    def init(self, sim):
        """At run set-up: install (or refresh) the STORE/LOCAL fix of ``store/local`` and the log."""
        fid = self.store_id
        if fid is not None:
            existing = sim.fix_by_id(fid)
            if existing is not None and not isinstance(existing, StoreLocalFix):
                raise DeckError(f"store/local fix ID '{fid}' is already used by fix {existing.style}")
            if existing is None:
                existing = StoreLocalFix(sim, fid, "all", [])
                sim.fixes.append(existing)
            existing.records = self
            self.fix = existing
        if self.log is None and self.log_path != "none" and sim.par.is_root:
            self.log = BrokenBondLog(self.log_path, sim.units.style, continuing=sim.from_restart, dt=sim.dt,
                                     deck=sim.deck_name)
        log = self.log
        sim.par.root_io(lambda: log.check_appendable() if log is not None else None, "broken-bond log")
        self.made_this_run = 0

    def append(self, rows):
        need = self.n + len(rows)
        if need > len(self.buffer):
            grown = np.zeros(max(need, 2 * len(self.buffer)), dtype=RECORD_DTYPE)
            grown[:self.n] = self.buffer[:self.n]
            self.buffer = grown
        self.buffer[self.n:need] = rows
        self.n = need

    def record(self, sim, idx, types):
        """Make records for bonds ``idx`` of the table that broke in this step, of types ``types``
        (their type before the break; vectorised, rank-local)."""
        p, b, box = sim.particles, sim.bonds, sim.box
        a, c = b.i1[idx], b.i2[idx]
        rows = np.zeros(len(idx), dtype=RECORD_DTYPE)
        rows["id1"] = b.tag1[idx]
        rows["id2"] = b.tag2[idx]
        rows["type"] = types
        rows["step"] = sim.step
        rows["time"] = sim.time
        d = p.x[a] - p.x[c]
        r = np.sqrt(d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1] + d[:, 2] * d[:, 2])   # the kernel's operation order
        rows["r0"] = b.r0[idx]
        rows["strain"] = (r - b.r0[idx]) / b.r0[idx]
        mid = 0.5 * (p.x[a] + p.x[c])
        ref = p.xref[a] + 0.5 * box.minimum_image(p.xref[c] - p.xref[a])
        for k, name in enumerate("xyz"):
            rows[name] = mid[:, k]
            rows[name + "_ref"] = ref[:, k]
        self.append(rows)
        self.made_this_run += len(rows)

    def publish(self, sim, visible=True):
        """Gather the interval's records to rank 0 as one sorted block, append it to the log and
        clear every buffer (collective).  ``visible=False`` (the end of the deck) logs them without
        showing them through ``f_FIXID``."""
        rows = sim.par.gather_rows(self.buffer[:self.n])
        self.n = 0
        if rows is not None:
            rows = rows[np.lexsort((rows["id2"], rows["id1"], rows["step"]))]
            if visible:
                self.block = rows
        log = self.log
        if log is not None:
            log.dt = sim.dt
        sim.par.root_io(lambda: log.write(rows, sim.step) if log is not None else None, "broken-bond log", RunError)
        count = sim.par.bcast(len(rows) if rows is not None else 0)
        if visible:
            self.block_step = sim.step
        self.total_published += count

    def current_block(self, sim):
        """Rows visible through ``f_FIXID`` now: the block if published this step (rank 0), else none."""
        if self.block_step == sim.step and sim.par.is_root:
            return self.block
        return np.zeros(0, dtype=RECORD_DTYPE)

    def unpublished(self):
        return self.buffer[:self.n]

    def summary(self, sim):
        """One line for the end of a run (collective)."""
        made = int(sim.par.sum(self.made_this_run))
        waiting = int(sim.par.sum(self.n))
        where = f"; log {self.log_path}" if self.log_path != "none" else ""
        return (f"Broken bonds: {made} this run, {self.total_published + waiting} in total "
                f"({waiting} awaiting publication at step % {self.every} == 0){where}")


class StoreLocalFix(Fix):
    """The fix ``FIXID`` created by ``store/local``: local rows = the published block (rank 0)."""

    style = "STORE/LOCAL"
    records = None

    def local(self, sim):
        block = self.records.current_block(sim)
        cols = [block[STORE_ATTRS[a]].astype(np.float64) for a in self.records.attrs]
        if len(cols) == 1:
            return cols[0]
        return np.stack(cols, axis=1) if len(block) else np.zeros((0, len(cols)))

    @property
    def local_cols(self):
        n = len(self.records.attrs)
        return 0 if n == 1 else n
