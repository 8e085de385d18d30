"""Particle migration and ghost exchange (forward and reverse communication).

All functions here are collective.  The ghost layer is built LAMMPS-style ("borders"): dimension by
dimension, each rank sends to its lower and upper neighbour the particles (owned, or ghosts acquired
in earlier dimensions) lying within ``cutghost`` of that face; if ``cutghost`` exceeds the brick width,
several hops relay them further.  Each hop is a :class:`Swap` that records which rows were sent and
the periodic shift applied, so later forward communication re-sends just positions (and whatever
field is asked for) along the same path, and reverse communication sums ghost contributions back
along it in reverse order.

A swap whose partner is this rank itself (one rank along a periodic dimension) is a memory copy.
"""

import math

import numpy as np
from mpi4py import MPI

from ..kernels import comm as kcomm


class Swap:
    """One hop of the ghost exchange: rows ``sendlist`` go to ``send_rank`` shifted by ``shift``;
    ``nrecv`` ghosts arrive from ``recv_rank`` into rows ``[first, first + nrecv)``."""

    __slots__ = ("send_rank", "recv_rank", "sendlist", "shift", "first", "nrecv", "self_copy", "zeros",
                 "dim", "single_hop")

    def __init__(self, send_rank, recv_rank, sendlist, shift, first, nrecv, self_copy, dim, single_hop):
        self.send_rank = send_rank
        self.recv_rank = recv_rank
        self.sendlist = np.ascontiguousarray(sendlist, dtype=np.int64)
        self.shift = shift
        self.first = first
        self.nrecv = nrecv
        self.self_copy = self_copy
        self.zeros = np.zeros(6)
        self.dim = dim
        self.single_hop = single_hop


class Channel:
    """Buffers and persistent MPI requests for one shape of communication over the current swaps:
    ``k`` float64 columns plus ``extra`` rows per message, forward (owners to ghosts) or reverse.
    Built on first use after :meth:`Exchange.borders` and freed at the next, so a timestep sets up no
    MPI request.

    ``steps`` follows :meth:`Exchange._segments`: a :class:`SelfRun` gives ``(run, None, None, None,
    None)``, a tuple of MPI swaps ``(swaps, sbufs, rbufs, requests, rows)`` with the tuples ``sbufs[i]``
    (len(sendlist) + extra, k) and ``rbufs[i]`` (nrecv + extra, k) for swap i, ``requests`` the
    receives then the sends (for a reverse channel the roles swap: ``rbufs`` go out, ``sbufs`` come
    in) and ``rows`` the swaps' :class:`SegmentRows`."""

    def __init__(self, par, segments, k, extra, reverse):
        self.par = par
        self.steps = []
        for seg in segments:
            if isinstance(seg, SelfRun):
                self.steps.append((seg, None, None, None, None))
                continue
            sbufs = tuple(np.zeros((len(sw.sendlist) + extra, k)) for sw in seg)
            rbufs = tuple(np.zeros((sw.nrecv + extra, k)) for sw in seg)
            if reverse:
                pairs = [(rb, sw.recv_rank, sb, sw.send_rank) for sw, sb, rb in zip(seg, sbufs, rbufs)]
            else:
                pairs = [(sb, sw.send_rank, rb, sw.recv_rank) for sw, sb, rb in zip(seg, sbufs, rbufs)]
            self.steps.append((seg, sbufs, rbufs, par.persistent(pairs), SegmentRows(seg)))

    def free(self):
        for _, _, _, reqs, _ in self.steps:
            if reqs is not None:
                self.par.free(reqs)
        self.steps = []


class SegmentRows:
    """The rows of the MPI swaps of one segment as :func:`pshell.kernels.comm.pack_segment` and
    :func:`~pshell.kernels.comm.unpack_segment` take them: the send lists (a tuple), the periodic
    shifts (nswap, 3), and the first ghost row and count of each swap's received rows."""

    __slots__ = ("sendlists", "shifts", "firsts", "counts")

    def __init__(self, seg):
        self.sendlists = tuple(sw.sendlist for sw in seg)
        self.shifts = np.array([sw.shift for sw in seg], dtype=np.float64).reshape(len(seg), 3)
        self.firsts = np.array([sw.first for sw in seg], dtype=np.int64)
        self.counts = np.array([sw.nrecv for sw in seg], dtype=np.int64)


class Exchange:
    """Migration and ghost communication for one rank's :class:`~pshell.state.particles.Particles`."""

    def __init__(self, par, decomp, particles):
        self.par = par
        self.decomp = decomp
        self.p = particles
        self.swaps = []
        self._segs = None
        self._channels = {}
        self._cols = {}
        self.cutghost = 0.0

    # ---- migration ------------------------------------------------------------------------------------
    def migrate(self, bonds):
        """Send every owned particle (and the bonds it owns as lower tag) to the rank owning its brick.

        Positions must already be wrapped.  Ghosts are dropped.  Works for any distance travelled (used
        also to distribute freshly created or read particles), at the cost of one Alltoallv for particles
        and one for bonds.
        """
        p, par = self.p, self.par
        p.clear_ghosts()
        if par.size == 1:
            return
        n = p.nlocal
        dest = self.decomp.owner_rank(p.x[:n])
        moving = dest != par.rank
        nmove = int(np.count_nonzero(moving))
        if not par.any(nmove > 0):
            return
        idx = np.flatnonzero(moving)
        rows = p.pack(idx, p.migrate_dtype)
        # bonds follow their lower-tag particle: find the owner row of each bond by tag
        brows = bonds.empty_rows(0)
        bdest = np.zeros(0, dtype=np.int64)
        if bonds.n:
            row_of = _owned_row_of_tags(p.tag[:n], bonds.tag1[:bonds.n])
            bmove = moving[row_of]
            if np.any(bmove):
                bidx = np.flatnonzero(bmove)
                brows = bonds.rows(bidx)
                bdest = dest[row_of[bidx]]
                bonds.keep(~bmove)
        p.keep_local(~moving)
        incoming = par.alltoall_rows(rows, dest[idx])
        p.append_local(incoming)
        bin_ = par.alltoall_rows(brows, bdest)
        if len(bin_):
            bonds.append(bin_)

    def distribute(self, rows, brows, where=None):
        """Place structured particle ``rows`` and bond ``brows`` held anywhere onto their owners
        (the ranks owning positions ``where``, default ``rows["x"]``).

        Used by ``read_restart`` / ``read_data``: each rank passes the slab it read; the rows go to
        the rank owning their position, the bonds to the owner of their tag1 (found by an exchange of
        tag owners).  Appends the particles to the local store and returns this rank's bonds.
        """
        par = self.par
        where = rows["x"] if where is None else where
        dest = self.decomp.owner_rank(where) if len(rows) else np.zeros(0, dtype=np.int64)
        mine = par.alltoall_rows(rows, dest)
        self.p.append_local(mine)
        if par.size == 1:
            missing = np.setdiff1d(brows["tag1"], mine["tag"])
            par.check(f"bond refers to atom {int(missing[0])}, which does not exist" if len(missing) else None)
            return brows
        # owner of each tag: every rank publishes (tag, rank) for its new rows
        owners = np.zeros(len(mine), dtype=[("tag", np.int64), ("rank", np.int64)])
        owners["tag"] = mine["tag"]
        owners["rank"] = par.rank
        allown = par.allgather_rows(owners)
        order = np.argsort(allown["tag"])
        tags_sorted = allown["tag"][order]
        pos = np.clip(np.searchsorted(tags_sorted, brows["tag1"]), 0, max(len(tags_sorted) - 1, 0))
        found = tags_sorted[pos] == brows["tag1"] if len(tags_sorted) else np.zeros(len(brows), dtype=bool)
        missing = None
        if not np.all(found):
            b = brows[~found][0]
            missing = f"bond {int(b['tag1'])}-{int(b['tag2'])} refers to atom {int(b['tag1'])}, which does not exist"
        par.check(missing)
        bdest = allown["rank"][order][pos]
        return par.alltoall_rows(brows, bdest)

    # ---- ghosts ------------------------------------------------------------------------------------------
    def borders(self, cutghost):
        """Rebuild the ghost layer so every particle within ``cutghost`` of this brick is present."""
        p, dec, box = self.p, self.decomp, self.decomp.box
        p.clear_ghosts()
        self.swaps = []
        self._segs = None
        self.release()
        self.cutghost = cutghost
        sublo, subhi = dec.sublo, dec.subhi
        width = dec.brick_width()
        for d in range(box.dimension):
            if dec.grid[d] == 1 and not box.periodic[d]:
                continue
            nhop = max(1, int(np.ceil(cutghost / width[d])))
            nbase = p.nall
            for direction in (0, 1):  # 0: send to lower neighbour, 1: send to upper
                send_rank = dec.neighbors[d][direction]
                recv_rank = dec.neighbors[d][1 - direction]
                shift = np.zeros(3)
                if box.periodic[d]:
                    if direction == 0 and dec.coords[d] == 0:
                        shift[d] = box.prd[d]
                    elif direction == 1 and dec.coords[d] == dec.grid[d] - 1:
                        shift[d] = -box.prd[d]
                cand_lo, cand_hi = 0, nbase
                for _ in range(nhop):
                    xs = p.x[cand_lo:cand_hi, d]
                    if send_rank == MPI.PROC_NULL:
                        sel = np.zeros(0, dtype=np.int64)
                    elif direction == 0:
                        sel = cand_lo + np.flatnonzero(xs < sublo[d] + cutghost)
                    else:
                        sel = cand_lo + np.flatnonzero(xs >= subhi[d] - cutghost)
                    first = p.nall
                    nrecv = self._exchange_border_rows(sel, send_rank, recv_rank, shift)
                    self.swaps.append(Swap(send_rank, recv_rank, sel, shift, first, nrecv,
                                           send_rank == self.par.rank, d, nhop == 1))
                    cand_lo, cand_hi = first, first + nrecv

    def release(self):
        """Free the persistent requests of the channels (rank-local); they are made again when next
        needed."""
        for ch in self._channels.values():
            ch.free()
        self._channels = {}

    def _exchange_border_rows(self, sel, send_rank, recv_rank, shift):
        p = self.p
        dtype = p.border_dtype
        rows = p.pack(sel, dtype)
        rows["x"] += shift
        if send_rank == self.par.rank:
            p.append_ghosts(rows)
            return len(rows)
        par = self.par
        cnt = np.array([len(rows)], dtype=np.int64)
        rcnt = np.zeros(1, dtype=np.int64)
        par.sendrecv(cnt, send_rank, rcnt, recv_rank)
        recv = np.empty(int(rcnt[0]), dtype=dtype)
        par.sendrecv(rows.view(np.uint8), send_rank, recv.view(np.uint8), recv_rank)
        p.append_ghosts(recv)
        return len(recv)

    # ---- forward / reverse ----------------------------------------------------------------------------------
    def _segments(self):
        """The swaps grouped for communication, cached until the next :meth:`borders`: runs of
        self-copies become one :class:`SelfRun` (one kernel call); MPI swaps go in tuples, the two
        directions of a single-hop dimension together (they read the same rows, so their messages can
        be in flight at once)."""
        if self._segs is None:
            segs, run = [], []
            for s in self.swaps:
                if s.self_copy:
                    run.append(s)
                    continue
                if run:
                    segs.append(SelfRun(run))
                    run = []
                last = segs[-1] if segs else None
                if (isinstance(last, tuple) and len(last) == 1 and last[0].single_hop and s.single_hop
                        and last[0].dim == s.dim):
                    segs[-1] = (last[0], s)
                else:
                    segs.append((s,))
            if run:
                segs.append(SelfRun(run))
            self._segs = segs
        return self._segs

    def _channel(self, k, extra=0, reverse=False):
        """The :class:`Channel` for this shape of message over the current swaps."""
        key = (k, extra, reverse)
        ch = self._channels.get(key)
        if ch is None:
            ch = self._channels[key] = Channel(self.par, self._segments(), k, extra, reverse)
        return ch

    def _forward(self, k, pack, unpack, self_run):
        """Drive a forward communication of width ``k``, segment by segment: ``pack(swaps, sbufs,
        rows)`` fills the send buffers of a segment's MPI swaps from owned (or earlier ghost) rows,
        ``unpack(swaps, rbufs, rows)`` stores their received rows as ghosts (``rows`` the segment's
        :class:`SegmentRows`), ``self_run(run)`` handles a run of self-copies."""
        for seg, sbufs, rbufs, reqs, rows in self._channel(k).steps:
            if reqs is None:
                self_run(seg)
                continue
            pack(seg, sbufs, rows)
            self.par.start(reqs)
            unpack(seg, rbufs, rows)

    def _reverse(self, k, pack, scatter, self_run):
        """Drive a reverse communication: ``pack(swap, buf)`` fills ``buf`` from the swap's ghost rows,
        ``scatter(swap, buf)`` folds the returned values into the sent rows; swaps in reverse order."""
        for seg, sbufs, rbufs, reqs, _ in reversed(self._channel(k, reverse=True).steps):
            if reqs is None:
                self_run(seg)
                continue
            for s, buf in zip(seg, rbufs):
                pack(s, buf)
            self.par.start(reqs)
            for s, buf in zip(reversed(seg), reversed(sbufs)):
                scatter(s, buf)

    def forward(self, names):
        """Copy fields of the owners onto their ghosts, one message per MPI swap: ``names`` is a field
        name, a tuple of names (int32 and float64 fields; e.g. ``("x", "v", "status", "rho")``) or an
        array of per-row values.  Positions (``"x"``) get the periodic shift."""
        if isinstance(names, tuple):
            if names == ("x", "v"):
                return self._forward_xv()
            if len(names) > 1:
                cols = self._columns(names)
                fc = cols[3]
                self._forward(cols[1], lambda seg, bufs, rows: _pack_segment(fc, rows, bufs),
                              lambda seg, bufs, rows: _unpack_segment(fc, rows, rows.counts, bufs),
                              lambda run: _self_forward(cols, run))
                return
            names = names[0]
        arr = getattr(self.p, names) if isinstance(names, str) else names
        is_x = isinstance(names, str) and names == "x"
        a = _rows(arr)
        k = a.shape[1]

        if arr.dtype == np.float64:
            def pack(seg, bufs, rows):
                for s, buf in zip(seg, bufs):
                    kcomm.pack_rows(a, s.sendlist, s.shift if is_x else s.zeros[:k], buf)
        else:
            def pack(seg, bufs, rows):
                for s, buf in zip(seg, bufs):
                    buf[:] = a[s.sendlist]

        def unpack(seg, bufs, rows):
            for s, buf in zip(seg, bufs):
                a[s.first:s.first + s.nrecv] = buf

        self._forward(k, pack, unpack, lambda run: run.forward(arr, is_x))

    def _forward_xv(self):
        """Positions and velocities to the ghosts in one message per MPI swap (the every-step case,
        one kernel per swap)."""
        x, v = self.p.x, self.p.v

        def pack(seg, bufs, rows):
            for s, buf in zip(seg, bufs):
                kcomm.pack_xv(x, v, s.sendlist, s.shift, buf)

        def unpack(seg, bufs, rows):
            for s, buf in zip(seg, bufs):
                kcomm.unpack_xv(x, v, s.first, buf)

        self._forward(6, pack, unpack, lambda run: kcomm.forward_xv(x, v, run.idx, run.offsets, run.first, run.shift))

    def _columns(self, names):
        """[(name, array, 2-D view or None for int32, first column)] of a multi-field message, its
        width and whether it is the (1-D int32, 1-D float64) pair that has a one-pass self-copy kernel; cached
        while the store keeps the same arrays (it reallocates them as it grows, and swaps ``x``)."""
        got = self._cols.get(names)
        if got is None or any(getattr(self.p, c[0]) is not c[1] for c in got[0]):
            got = self._cols[names] = self._make_columns(names)
        return got

    def _make_columns(self, names):
        cols, k = [], 0
        for name in names:
            arr = getattr(self.p, name)
            if arr.dtype == np.float64:
                a = _rows(arr)
                cols.append((name, arr, a, k))
                k += a.shape[1]
            elif arr.dtype == np.int32 and arr.ndim == 1:
                cols.append((name, arr, None, k))
                k += 1
            else:
                raise TypeError(f"forward communication of field '{name}' ({arr.dtype}, {arr.ndim}-D) is not "
                                f"supported (float64 fields and 1-D int32 fields)")
        pair = len(cols) == 2 and cols[0][2] is None and cols[1][1].ndim == 1
        f64 = [c for c in cols if c[2] is not None]
        fields = FieldColumns(tuple(c[2] for c in f64), np.array([c[3] for c in f64], dtype=np.int64),
                              next((m for m, c in enumerate(f64) if c[0] == "x"), -1),
                              [(c[1], c[3]) for c in cols if c[2] is None])
        return cols, k, pair, fields

    def forward_changing(self, names, may_change):
        """Forward fields ``names`` (a tuple, as :meth:`forward`) and make the plan for :meth:`refresh`,
        which sends them again after a pass that may change some owners' rows.

        ``may_change`` says whether this rank may still change its owned rows.  Each message carries,
        in one extra row, whether any row it holds may change: this rank's flag or-ed with the flags
        received on earlier swaps, so the flag follows relayed ghosts exactly as the rows do.  The plan
        lists, per segment, whether this rank will re-send and, per swap, whether it will receive
        again; both ends of every swap hold the same answer, so the refresh needs no collective."""
        cols = self._columns(names)
        k = cols[1]
        plan = []
        running = bool(may_change)
        fc = cols[3]
        for seg, sbufs, rbufs, reqs, rows in self._channel(k, extra=1).steps:
            if reqs is None:
                _self_forward(cols, seg)
                plan.append(running)
                continue
            _pack_segment(fc, rows, sbufs)
            for buf in sbufs:
                buf[-1, 0] = 1.0 if running else 0.0
            self.par.start(reqs)
            _unpack_segment(fc, rows, rows.counts, rbufs)
            again = [s.recv_rank != MPI.PROC_NULL and buf[-1, 0] != 0.0 for s, buf in zip(seg, rbufs)]
            plan.append((running, again))
            running = running or any(again)
        return plan

    def refresh(self, names, plan):
        """Re-send fields ``names`` along the swaps of ``plan`` (from :meth:`forward_changing` with the
        same names) whose sender said its rows may have changed; the others are skipped at both ends."""
        cols = self._columns(names)
        fc = cols[3]
        for (seg, sbufs, rbufs, reqs, rows), step in zip(self._channel(cols[1]).steps, plan):
            if reqs is None:
                if step:
                    _self_forward(cols, seg)
                continue
            send, again = step
            nseg = len(seg)
            # requests are the receives of the segment's swaps, then their sends
            active = [reqs[i] for i in range(nseg) if again[i]] + (reqs[nseg:] if send else [])
            if not active:
                continue
            if send:
                _pack_segment(fc, rows, sbufs)
            self.par.start(active)
            if any(again):
                _unpack_segment(fc, rows, np.where(np.array(again), rows.counts, 0), rbufs)

    def reverse(self, names, op="sum"):
        """Fold ghost values back into their owners, walking the swaps in reverse, one message per MPI
        swap: ``names`` is a float64 field name, a tuple of them (e.g. ``("f", "drho")``) or an array;
        ``op`` is ``sum`` (forces, counts), ``min`` (distances) or ``max`` (flags)."""
        if not isinstance(names, tuple):
            names = (names,)
        arrs = [getattr(self.p, n) if isinstance(n, str) else n for n in names]
        for arr in arrs:
            if arr.dtype != np.float64:
                raise TypeError(f"reverse communication of {arr.dtype} is not supported (float64 only)")
        views = [_rows(arr) for arr in arrs]
        offsets = [0]
        for a in views:
            offsets.append(offsets[-1] + a.shape[1])
        k = offsets[-1]
        fold = OPS[op]
        if len(views) == 1:
            a = views[0]

            def pack(s, buf):
                buf[:] = a[s.first:s.first + s.nrecv]

            def scatter(s, buf):
                kcomm.scatter_rows(a, s.sendlist, buf, 0, fold)

            self._reverse(k, pack, scatter, lambda run: run.reverse(arrs[0], op))
            return

        def pack(s, buf):
            for a, c0, c1 in zip(views, offsets, offsets[1:]):
                buf[:, c0:c1] = a[s.first:s.first + s.nrecv]

        def scatter(s, buf):
            for a, c0 in zip(views, offsets):
                kcomm.scatter_rows(a, s.sendlist, buf, c0, fold)

        def self_run(run):
            for arr in arrs:
                run.reverse(arr, op)

        self._reverse(k, pack, scatter, self_run)


class FieldColumns:
    """The fields of a multi-field message as its kernels take them: ``f64`` a tuple of the float64
    fields' 2-D views and ``offs`` their first columns (one kernel call packs, unpacks or self-copies
    them all), ``xcol`` which of them is ``x`` (shifted; -1: none), ``ints`` the 1-D int32 fields (a
    tuple; a placeholder when there are none) and ``icols`` their columns, ``i32`` [(int32 field,
    column)] for the self-copies."""

    __slots__ = ("f64", "has_f64", "offs", "xcol", "ints", "icols", "i32")

    def __init__(self, f64, offs, xcol, i32):
        self.has_f64 = bool(f64)
        self.f64 = f64 if f64 else (_NO_F64,)
        self.offs = offs if f64 else np.zeros(1, dtype=np.int64)
        self.xcol, self.i32 = xcol, i32
        self.ints = tuple(arr for arr, _ in i32) or (_NO_I32,)
        self.icols = np.array([c for _, c in i32], dtype=np.int64)


_NO_F64 = np.zeros((0, 0))                 # a message without float64 fields: no columns to copy
_NO_I32 = np.zeros(0, dtype=np.int32)      # without int32 fields (icols is empty: never read)


def _pack_segment(fc, rows, bufs):
    """The send buffers ``bufs`` of a segment's MPI swaps (``rows``, :class:`SegmentRows`) from the
    message's fields (``fc``, :class:`FieldColumns`), in one kernel call."""
    kcomm.pack_segment(fc.f64, fc.offs, fc.xcol, fc.ints, fc.icols, rows.sendlists, rows.shifts, bufs)


def _unpack_segment(fc, rows, counts, bufs):
    """The ghost rows of a segment's swaps from their received ``bufs``, ``counts[s]`` rows of swap s
    (0: not received), in one kernel call."""
    kcomm.unpack_segment(fc.f64, fc.offs, fc.ints, fc.icols, rows.firsts, counts, bufs)


def _self_forward(columns, run):
    cols, _, pair, fc = columns
    if pair:
        kcomm.forward_i32_f64(cols[0][1], cols[1][1], run.idx, run.offsets, run.first)
        return
    if fc.has_f64:
        kcomm.forward_f64_fields(fc.f64, fc.xcol, run.idx, run.offsets, run.first, run.shift)
    for arr, _ in fc.i32:
        run.forward(arr, False)


OPS = {"sum": 0, "min": 1, "max": 2}


class SelfRun:
    """Consecutive self-copy swaps, communicated by one kernel call (see :mod:`pshell.kernels.comm`)."""

    def __init__(self, swaps):
        self.idx = np.ascontiguousarray(np.concatenate([s.sendlist for s in swaps]).astype(np.int64))
        self.offsets = np.concatenate(([0], np.cumsum([len(s.sendlist) for s in swaps]))).astype(np.int64)
        self.first = np.array([s.first for s in swaps], dtype=np.int64)
        self.shift = np.ascontiguousarray(np.array([s.shift for s in swaps], dtype=np.float64))
        self.noshift = np.zeros((len(swaps), 1))

    @staticmethod
    def _view(arr):
        return _rows(arr) if arr.dtype == np.float64 else arr

    def forward(self, arr, shifted):
        if arr.dtype == np.int32:
            kcomm.forward_i32(arr, self.idx, self.offsets, self.first)
        elif arr.ndim == 1:
            kcomm.forward_f64_1d(arr, self.idx, self.offsets, self.first)
        else:
            a = self._view(arr)
            kcomm.forward_f64(a, self.idx, self.offsets, self.first, self.shift if shifted else self.noshift,
                              1 if shifted else 0)

    def reverse(self, arr, op):
        kcomm.reverse_f64(self._view(arr), self.idx, self.offsets, self.first, OPS[op])


def _rows(arr):
    """``arr`` as a 2-D (rows, columns) view; a 1-D field has one column (works for zero rows too)."""
    if arr.ndim == 2:
        return arr
    return arr.reshape(len(arr), math.prod(arr.shape[1:]))


def _owned_row_of_tags(owned_tags, tags):
    """Row in ``owned_tags`` of each entry of ``tags`` (all must be present)."""
    order = np.argsort(owned_tags, kind="stable")
    pos = np.searchsorted(owned_tags[order], tags)
    return order[pos]
