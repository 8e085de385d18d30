"""Broken-bond records of ``bond_style rheo/shell ... store/local FIXID N attrs`` (SPEC 6).

A record is made once, by the rank owning the bond, in the step the bond breaks.  Records gather in
a rank-local buffer; at every step that is a multiple of N one Gatherv brings the interval's records
to rank 0, which sorts them by (time, id1, id2) and publishes them as that interval's block: the
block is what ``f_FIXID`` gives to ``dump local`` and ``compute reduce`` *on that step* (on other
steps the fix has no rows), and it is appended to the run's broken-bond log.  Buffers grow as
needed; unpublished records travel in restarts.

Record columns (all kept; the attributes chosen in the deck select what ``f_FIXID`` shows):
``id1 < id2`` (tags), ``time`` (the timestep number of the break), ``x y z`` (midpoint of the pair at
the break, minimum image, not wrapped; length) and ``x/ref y/ref z/ref`` (midpoint of the two
reference positions, minimum image; length).
"""

import numpy as np

from ..errors import DeckError
from .base import Fix

RECORD_ATTRS = ("id1", "id2", "time", "x", "y", "z", "x/ref", "y/ref", "z/ref")
RECORD_DTYPE = np.dtype([("id1", np.int64), ("id2", np.int64), ("time", np.int64),
                         ("x", np.float64), ("y", np.float64), ("z", np.float64),
                         ("x/ref", np.float64), ("y/ref", np.float64), ("z/ref", np.float64)])


class BrokenBondRecords:
    """The record buffer of one bond style (rank-local), its publication and the fix exposing it."""

    def __init__(self, attrs):
        self.attrs = list(attrs)
        self.buffer = np.zeros(64, dtype=RECORD_DTYPE)
        self.n = 0
        self.block = np.zeros(0, dtype=RECORD_DTYPE)   # last published block (rank 0 only)
        self.block_step = -1
        self.total_published = 0                      # global count, all ranks
        self.fix = None
        self.sinks = []

    def adopt(self, old):
        """Take over the unpublished records of a previous definition (re-issued bond_style)."""
        self.append(old.buffer[:old.n])
        self.total_published = old.total_published
        self.sinks = old.sinks

    def init(self, sim, fid, every):
        """Install (or refresh) the STORE/LOCAL fix that exposes the published block."""
        existing = sim.fix_by_id(fid)
        if existing is not None and not isinstance(existing, StoreLocalFix):
            raise DeckError(f"store/local fix ID '{fid}' is already used by fix {existing.style}")
        if existing is None:
            existing = StoreLocalFix(sim, fid, "all", [])
            sim.fixes.append(existing)
        existing.records = self
        self.fix = existing
        self.every = every

    def append(self, rows):
        need = self.n + len(rows)
        if need > len(self.buffer):
            grown = np.zeros(max(need, 2 * len(self.buffer)), dtype=RECORD_DTYPE)
            grown[:self.n] = self.buffer[:self.n]
            self.buffer = grown
        self.buffer[self.n:need] = rows
        self.n = need

    def record(self, sim, idx):
        """Make records for bonds ``idx`` of the table that broke in this step (vectorised)."""
        p, b, box = sim.particles, sim.bonds, sim.box
        a, c = b.i1[idx], b.i2[idx]
        rows = np.zeros(len(idx), dtype=RECORD_DTYPE)
        rows["id1"] = b.tag1[idx]
        rows["id2"] = b.tag2[idx]
        rows["time"] = sim.step
        mid = 0.5 * (p.x[a] + p.x[c])
        ref = p.xref[a] + 0.5 * box.minimum_image(p.xref[c] - p.xref[a])
        for k, name in enumerate("xyz"):
            rows[name] = mid[:, k]
            rows[name + "/ref"] = ref[:, k]
        self.append(rows)

    def publish(self, sim):
        """Gather the interval's records to rank 0 as one sorted block; clear every buffer (collective)."""
        rows = sim.par.gather_rows(self.buffer[:self.n])
        self.n = 0
        if rows is not None:
            rows = rows[np.lexsort((rows["id2"], rows["id1"], rows["time"]))]
            self.block = rows
        count = sim.par.bcast(len(rows) if rows is not None else 0)
        self.block_step = sim.step
        self.total_published += count
        for sink in self.sinks:
            sink.write(sim, self.block if sim.par.is_root else None)

    def current_block(self, sim):
        """Rows visible through ``f_FIXID`` now: the block if published this step (rank 0), else none."""
        if self.block_step == sim.step and sim.par.is_root:
            return self.block
        return np.zeros(0, dtype=RECORD_DTYPE)

    def unpublished(self):
        return self.buffer[:self.n]


class StoreLocalFix(Fix):
    """The fix ``FIXID`` created by ``store/local``: local rows = the published block (rank 0)."""

    style = "STORE/LOCAL"
    records = None

    def local(self, sim):
        block = self.records.current_block(sim)
        cols = [block[a].astype(np.float64) for a in self.records.attrs]
        if len(cols) == 1:
            return cols[0]
        return np.stack(cols, axis=1) if len(block) else np.zeros((0, len(cols)))

    @property
    def local_cols(self):
        n = len(self.records.attrs)
        return 0 if n == 1 else n
