"""The MPI world as pshell sees it: reductions, gathers and the collective error check.

This module and the rest of :mod:`pshell.parallel` are the only places that call MPI.  Every method
here is *collective*: all ranks of the world must call it, in the same order, with the same
arguments where the docstring says "same on all ranks".
"""

import os
import time

import numpy as np
from mpi4py import MPI

from ..errors import RunError

POLL_SLEEP = 2e-5   # seconds between tests of a pending request when ranks outnumber cores


class Parallel:
    """Rank, size and collective helpers for one MPI communicator (``MPI.COMM_WORLD`` by default)."""

    def __init__(self, comm=None):
        self.comm = comm if comm is not None else MPI.COMM_WORLD
        self.rank = self.comm.Get_rank()
        self.size = self.comm.Get_size()
        self.is_root = self.rank == 0
        self.node_size = self._node_size()
        self.polite = self._oversubscribed()

    def _node_size(self):
        """Ranks of this communicator on this rank's node (sharing its memory and cores)."""
        if self.size == 1:
            return 1
        local = self.comm.Split_type(MPI.COMM_TYPE_SHARED)
        nlocal = local.Get_size()
        local.Free()
        return nlocal

    def nodes(self):
        """Number of nodes the ranks run on (collective)."""
        return int(round(self.sum(1.0 / self.node_size)))

    def _oversubscribed(self):
        """True when more ranks share this node than it has cores.  Blocking MPI calls then spin and
        a waiting rank steals the core of the rank it waits for (measured here: 8-10 ms per collective
        at 3-4 ranks on 2 cores); pshell then waits with non-blocking calls and short sleeps instead
        (0.2-0.6 ms).  ``PSHELL_POLITE_WAIT=1/0`` forces the choice."""
        forced = os.environ.get("PSHELL_POLITE_WAIT")
        if forced in ("0", "1"):
            return forced == "1"
        return self.node_size > (os.cpu_count() or 1)

    def wait(self, requests):
        """Complete ``requests`` (a list), sleeping between tests when oversubscribed."""
        if not self.polite:
            MPI.Request.Waitall(requests)
            return
        while not MPI.Request.Testall(requests):
            time.sleep(POLL_SLEEP)

    def persistent(self, pairs):
        """Persistent requests for an exchange repeated with the same buffers: ``pairs`` is a list of
        (sendbuf, dest, recvbuf, source), each pair with its own tag, all in flight together when
        started (the buffers must stay alive and in place).  Run with :meth:`start`, release
        with :meth:`free`.  Rank-local (no message is sent until started)."""
        reqs = [self.comm.Recv_init(recvbuf, source=source, tag=k) for k, (_, _, recvbuf, source) in enumerate(pairs)]
        reqs += [self.comm.Send_init(sendbuf, dest=dest, tag=k) for k, (sendbuf, dest, _, _) in enumerate(pairs)]
        return reqs

    def start(self, requests):
        """Start persistent ``requests`` (receives first) and wait for all of them."""
        MPI.Prequest.Startall(requests)
        self.wait(requests)

    @staticmethod
    def free(requests):
        """Release persistent requests that are not active."""
        for r in requests:
            r.Free()

    def sendrecv(self, sendbuf, dest, recvbuf, source):
        """Point-to-point exchange (numpy buffers); PROC_NULL partners send/receive nothing."""
        if not self.polite:
            self.comm.Sendrecv(sendbuf, dest=dest, recvbuf=recvbuf, source=source)
            return
        reqs = [self.comm.Irecv(recvbuf, source=source), self.comm.Isend(sendbuf, dest=dest)]
        self.wait(reqs)

    # ---- reductions ----------------------------------------------------------------------------
    def sum(self, value):
        """Global sum of a scalar or a numpy array (returned with the same shape)."""
        return self._reduce(value, MPI.SUM)

    def max(self, value):
        """Global maximum of a scalar or an array (element-wise)."""
        return self._reduce(value, MPI.MAX)

    def min(self, value):
        """Global minimum of a scalar or an array (element-wise)."""
        return self._reduce(value, MPI.MIN)

    def _reduce(self, value, op):
        if self.size == 1:
            return value.copy() if isinstance(value, np.ndarray) else value
        if isinstance(value, np.ndarray):
            out = np.empty_like(value)
            self._allreduce(np.ascontiguousarray(value), out, op)
            return out
        arr = np.array([value])
        out = np.empty_like(arr)
        self._allreduce(arr, out, op)
        return out[0].item()

    def _allreduce(self, send, recv, op):
        if self.polite:
            self.wait([self.comm.Iallreduce(send, recv, op=op)])
        else:
            self.comm.Allreduce(send, recv, op=op)

    def any(self, flag):
        """True on every rank if ``flag`` is true on any rank."""
        return bool(self.max(1 if flag else 0))

    def exscan(self, n):
        """Exclusive prefix sum of an integer over ranks (0 on rank 0): this rank's slab offset."""
        if self.size == 1:
            return 0
        out = self.comm.exscan(int(n), op=MPI.SUM)
        return 0 if out is None else int(out)

    def bcast(self, obj, root=0):
        """Broadcast a picklable object from ``root`` (small data only: deck text, settings)."""
        if self.size == 1:
            return obj
        return self.comm.bcast(obj, root=root)

    def allgather(self, obj):
        """Gather a small picklable object from every rank to every rank (list indexed by rank)."""
        if self.size == 1:
            return [obj]
        return self.comm.allgather(obj)

    def barrier(self):
        if self.size > 1:
            self.wait([self.comm.Ibarrier()])

    # ---- structured-array gathers ------------------------------------------------------------------
    def gather_rows(self, rows, root=0):
        """Gather a 1-D numpy array (any dtype, typically structured) to ``root`` with one Gatherv.

        Returns the concatenation in rank order on ``root`` and ``None`` elsewhere.  The dtype must be
        the same on all ranks.
        """
        rows = np.ascontiguousarray(rows)
        if self.size == 1:
            return rows.copy()
        counts = np.array(self.comm.gather(rows.nbytes, root=root) or [0], dtype=np.int64)
        if self.rank == root:
            out = np.empty(int(counts.sum()) // max(rows.dtype.itemsize, 1), dtype=rows.dtype)
            displs = np.concatenate(([0], np.cumsum(counts)[:-1]))
            self.comm.Gatherv(rows.view(np.uint8), [out.view(np.uint8), counts, displs, MPI.BYTE], root=root)
            return out
        self.comm.Gatherv(rows.view(np.uint8), None, root=root)
        return None

    def allgather_rows(self, rows):
        """Every rank receives the concatenation (in rank order) of all ranks' rows (one Allgatherv)."""
        rows = np.ascontiguousarray(rows)
        if self.size == 1:
            return rows.copy()
        counts = np.array(self.comm.allgather(rows.nbytes), dtype=np.int64)
        out = np.empty(int(counts.sum()) // max(rows.dtype.itemsize, 1), dtype=rows.dtype)
        displs = np.concatenate(([0], np.cumsum(counts)[:-1]))
        self.comm.Allgatherv(rows.view(np.uint8), [out.view(np.uint8), counts, displs, MPI.BYTE])
        return out

    def alltoall_rows(self, rows, dest):
        """Send each row of ``rows`` to rank ``dest[row]``; return the rows this rank receives.

        Received rows are ordered by source rank, and within a source in their original order, so the
        result is deterministic.  One Alltoall of counts plus one Alltoallv of bytes.
        """
        rows = np.ascontiguousarray(rows)
        if self.size == 1:
            return rows.copy()
        order = np.argsort(dest, kind="stable")
        send = np.ascontiguousarray(rows[order])
        scount = np.bincount(dest, minlength=self.size).astype(np.int64) * rows.dtype.itemsize
        rcount = np.empty(self.size, dtype=np.int64)
        self.comm.Alltoall(scount, rcount)
        sdispl = np.concatenate(([0], np.cumsum(scount)[:-1]))
        rdispl = np.concatenate(([0], np.cumsum(rcount)[:-1]))
        out = np.empty(int(rcount.sum()) // max(rows.dtype.itemsize, 1), dtype=rows.dtype)
        self.comm.Alltoallv([send.view(np.uint8), scount, sdispl, MPI.BYTE],
                            [out.view(np.uint8), rcount, rdispl, MPI.BYTE])
        return out

    def root_io(self, fn, what, cls=None):
        """Run the file operation ``fn()`` on rank 0 only; its result is returned on rank 0 (None
        elsewhere).  An OSError or decoding error there becomes ``cls`` (default DeckError) on every
        rank, with a one-line message starting with ``what`` (collective: one broadcast)."""
        from ..errors import DeckError
        result, message = None, None
        if self.is_root:
            try:
                result = fn()
            except (OSError, UnicodeError) as e:
                reason = e.strerror if isinstance(e, OSError) and e.strerror else str(e)
                name = e.filename if isinstance(e, OSError) and e.filename else None
                if isinstance(e, UnicodeError):
                    reason = "not a text file (not UTF-8)"
                if name and str(name) not in what:
                    message = f"{what}: cannot open '{name}': {reason}"
                else:
                    message = f"{what}: {reason}"
                message = " ".join(message.split())
        message = self.bcast(message)
        if message:
            raise (cls or DeckError)(message)
        return result

    # ---- collective errors -------------------------------------------------------------------------------
    def check(self, message=None, cls=RunError):
        """Collective error check.

        Each rank passes ``None`` or a one-line message describing a problem it found locally.  If any
        rank has a message, every rank raises ``cls`` with the message of the lowest such rank, so
        all ranks stop together with the same text.  Costs one small allreduce when nothing is wrong.
        """
        if self.size == 1:
            if message:
                raise cls(message)
            return
        if not self.any(message is not None):
            return
        messages = self.comm.allgather(message)
        first = next(m for m in messages if m is not None)
        raise cls(first)
