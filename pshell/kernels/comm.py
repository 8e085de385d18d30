"""Gather/scatter kernels for ghost communication along runs of consecutive self-copy swaps
(a rank that is its own neighbour along a periodic dimension).

A run of swaps is described by the concatenated send lists ``idx``, per-swap ``offsets`` into it
(length nswap + 1), the first ghost row ``first`` of each swap and, for positions, the periodic
``shift`` (nswap, 3) of each swap.  Swaps are processed in order, so a later swap may forward ghosts
an earlier one created, exactly as the swap-by-swap exchange does.
"""

import numba
import numpy as np

from .jit import kernel, lazy_kernel, uidx, variants


@numba.njit(inline="always")
def _fold(old, new, op):
    """The value of a row after folding ``new`` into ``old``: op 0 sum, 1 min, 2 max."""
    if op == 0:
        return old + new
    if op == 1:
        return new if new < old else old
    return new if new > old else old


@kernel("void(float64[:, ::1], int64[::1], int64[::1], int64[::1], float64[:, ::1], int64)")
def forward_f64(arr, idx, offsets, first, shift, use_shift):
    """arr[first[s] + k] = arr[idx[offsets[s] + k]] (+ shift[s]) for every swap s of the run."""
    ncol = arr.shape[1]
    one = np.uint64(1)
    for s in range(len(first)):
        g = uidx(first[s])
        for k in range(offsets[s], offsets[s + 1]):
            src = uidx(idx[uidx(k)])
            if use_shift:
                for c in range(ncol):
                    arr[g, c] = arr[src, c] + shift[s, c]
            else:
                for c in range(ncol):
                    arr[g, c] = arr[src, c]
            g += one


@kernel("void(float64[:, ::1], float64[:, ::1], int64[::1], int64[::1], int64[::1], float64[:, ::1])")
def forward_xv(x, v, idx, offsets, first, shift):
    """Positions (shifted) and velocities of a run in one pass: :func:`forward_f64` on both.  The rows
    are addressed in the flat arrays with unsigned offsets: a third less time than the 2-D loop on
    10,500 ghost rows (docs/performance.md)."""
    X = x.reshape(-1)
    V = v.reshape(-1)
    one = np.uint64(1)
    two = np.uint64(2)
    three = np.uint64(3)
    for s in range(len(first)):
        g = three * np.uint64(first[s])
        s0 = shift[s, 0]
        s1 = shift[s, 1]
        s2 = shift[s, 2]
        for k in range(offsets[s], offsets[s + 1]):
            src = three * np.uint64(idx[k])
            X[g] = X[src] + s0
            X[g + one] = X[src + one] + s1
            X[g + two] = X[src + two] + s2
            V[g] = V[src]
            V[g + one] = V[src + one]
            V[g + two] = V[src + two]
            g += three


@kernel("void(float64[::1], int64[::1], int64[::1], int64[::1])")
def forward_f64_1d(arr, idx, offsets, first):
    """:func:`forward_f64` for a 1-D field (half the time of its 2-D loop over one column)."""
    one = np.uint64(1)
    for s in range(len(first)):
        g = uidx(first[s])
        for k in range(offsets[s], offsets[s + 1]):
            arr[g] = arr[uidx(idx[uidx(k)])]
            g += one


@kernel("void(int32[::1], float64[::1], int64[::1], int64[::1], int64[::1])")
def forward_i32_f64(a, b, idx, offsets, first):
    """A 1-D int32 and a 1-D float64 field of a run in one pass (e.g. a status word with a distance)."""
    one = np.uint64(1)
    for s in range(len(first)):
        g = uidx(first[s])
        for k in range(offsets[s], offsets[s + 1]):
            src = uidx(idx[uidx(k)])
            a[g] = a[src]
            b[g] = b[src]
            g += one


@kernel("void(int32[::1], int64[::1], int64[::1], int64[::1])")
def forward_i32(arr, idx, offsets, first):
    one = np.uint64(1)
    for s in range(len(first)):
        g = uidx(first[s])
        for k in range(offsets[s], offsets[s + 1]):
            arr[g] = arr[uidx(idx[uidx(k)])]
            g += one


def reverse_f64(arr, idx, offsets, first, op):
    """Fold ghost rows back onto their sources, swaps in reverse order; op 0 sum, 1 min, 2 max
    (the compiled variant of the width and op, :func:`_reverse_for`)."""
    _reverse_for(arr.shape[1], op)(arr, idx, offsets, first)


@variants
def _reverse_for(ncol, op):
    """:func:`reverse_f64` with the row width and the op constants, over the flat array: half the time
    of the loop that tested both per element on the forces of 10,500 ghost rows (docs/performance.md)."""
    @lazy_kernel
    def run(arr, idx, offsets, first):
        a = arr.reshape(-1)
        w = np.uint64(ncol)
        for s in range(len(first) - 1, -1, -1):
            g = w * np.uint64(first[s])
            for k in range(offsets[s], offsets[s + 1]):
                src = w * np.uint64(idx[k])
                for c in range(ncol):
                    cc = np.uint64(c)
                    a[src + cc] = _fold(a[src + cc], a[g + cc], op)
                g += w
    return run


@kernel("void(float64[:, ::1], float64[:, ::1], int64[::1], float64[::1], float64[:, ::1])")
def pack_xv(x, v, idx, shift, buf):
    """buf[i] = (x[idx[i]] + shift, v[idx[i]]) (6 columns)."""
    for i in range(len(idx)):
        j = uidx(idx[i])
        buf[i, 0] = x[j, 0] + shift[0]
        buf[i, 1] = x[j, 1] + shift[1]
        buf[i, 2] = x[j, 2] + shift[2]
        buf[i, 3] = v[j, 0]
        buf[i, 4] = v[j, 1]
        buf[i, 5] = v[j, 2]


@kernel("void(float64[:, ::1], float64[:, ::1], int64, float64[:, ::1])")
def unpack_xv(x, v, first, buf):
    for i in range(buf.shape[0]):
        g = uidx(first + i)
        x[g, 0] = buf[i, 0]
        x[g, 1] = buf[i, 1]
        x[g, 2] = buf[i, 2]
        v[g, 0] = buf[i, 3]
        v[g, 1] = buf[i, 4]
        v[g, 2] = buf[i, 5]


@kernel("void(float64[:, ::1], int64[::1], float64[::1], float64[:, ::1])")
def pack_rows(arr, idx, shift, buf):
    """buf[i] = arr[idx[i]] + shift (shift has arr's width; zeros for no shift)."""
    k = arr.shape[1]
    for i in range(len(idx)):
        j = uidx(idx[i])
        for c in range(k):
            buf[i, c] = arr[j, c] + shift[c]


def scatter_rows(arr, idx, buf, c0, op):
    """arr[idx[i]] (op)= buf[i, c0:c0 + k] (k = arr's width): op 0 sum, 1 min, 2 max (the compiled
    variant of the width and op, as :func:`reverse_f64`)."""
    _scatter_for(arr.shape[1], op)(arr, idx, buf, c0)


@variants
def _scatter_for(ncol, op):
    @lazy_kernel
    def run(arr, idx, buf, c0):
        a = arr.reshape(-1)
        w = np.uint64(ncol)
        for i in range(len(idx)):
            j = w * np.uint64(idx[i])
            for c in range(ncol):
                a[j + np.uint64(c)] = _fold(a[j + np.uint64(c)], buf[i, c0 + c], op)
    return run


@lazy_kernel
def pack_segment(fields, offs, xcol, ints, icols, sendlists, shifts, bufs):
    """Fill the send buffer of every MPI swap of a segment, all fields of the message in one call:
    ``bufs[s][i, offs[c]:offs[c] + k_c] = fields[c][sendlists[s][i]]`` for the float64 fields
    (``fields`` a tuple of 2-D views; field ``xcol``, the positions, plus ``shifts[s]``; -1: none) and
    ``bufs[s][i, icols[m]] = ints[m][sendlists[s][i]]`` for the int32 fields (exact in a float64;
    ``icols`` may be empty, ``ints`` then holds a placeholder).  Rows of a buffer past its send list
    (the refresh flag row) are left alone."""
    for s in range(len(bufs)):
        idx = sendlists[s]
        buf = bufs[s]
        n = len(idx)
        c = 0
        for a in fields:
            c0 = offs[c]
            k = a.shape[1]
            if c == xcol:
                for i in range(n):
                    j = uidx(idx[i])
                    for q in range(k):
                        buf[i, c0 + q] = a[j, q] + shifts[s, q]
            else:
                for i in range(n):
                    j = uidx(idx[i])
                    for q in range(k):
                        buf[i, c0 + q] = a[j, q]
            c += 1
        for m in range(len(icols)):
            arr = ints[m]
            cm = icols[m]
            for i in range(n):
                buf[i, cm] = arr[uidx(idx[i])]


@lazy_kernel
def unpack_segment(fields, offs, ints, icols, firsts, counts, bufs):
    """The ghost rows ``firsts[s] .. firsts[s] + counts[s]`` of every field from the received buffer
    of swap s of a segment (the inverse of :func:`pack_segment`; a count of 0 skips a swap)."""
    for s in range(len(bufs)):
        buf = bufs[s]
        g0 = firsts[s]
        n = counts[s]
        c = 0
        for a in fields:
            c0 = offs[c]
            k = a.shape[1]
            for i in range(n):
                g = uidx(g0 + i)
                for q in range(k):
                    a[g, q] = buf[i, c0 + q]
            c += 1
        for m in range(len(icols)):
            arr = ints[m]
            cm = icols[m]
            for i in range(n):
                arr[uidx(g0 + i)] = np.int32(buf[i, cm])


@lazy_kernel
def forward_f64_fields(fields, xcol, idx, offsets, first, shift):
    """:func:`forward_f64` for every float64 field of a message in one call (field ``xcol`` shifted by
    ``shift[s]``; -1: none).  Each field reads only its own rows, so copying them field by field in
    one call gives what one call per field gave."""
    c = 0
    for a in fields:
        forward_f64(a, idx, offsets, first, shift, 1 if c == xcol else 0)
        c += 1
