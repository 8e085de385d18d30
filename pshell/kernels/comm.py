"""Gather/scatter kernels for ghost communication along runs of consecutive self-copy swaps
(a rank that is its own neighbour along a periodic dimension).

A run of swaps is described by the concatenated send lists ``idx``, per-swap ``offsets`` into it
(length nswap + 1), the first ghost row ``first`` of each swap and, for positions, the periodic
``shift`` (nswap, 3) of each swap.  Swaps are processed in order, so a later swap may forward ghosts
an earlier one created, exactly as the swap-by-swap exchange does.
"""

from .jit import kernel


@kernel("void(float64[:, ::1], int64[::1], int64[::1], int64[::1], float64[:, ::1], int64)")
def forward_f64(arr, idx, offsets, first, shift, use_shift):
    """arr[first[s] + k] = arr[idx[offsets[s] + k]] (+ shift[s]) for every swap s of the run."""
    ncol = arr.shape[1]
    for s in range(len(first)):
        g = first[s]
        for k in range(offsets[s], offsets[s + 1]):
            src = idx[k]
            if use_shift:
                for c in range(ncol):
                    arr[g, c] = arr[src, c] + shift[s, c]
            else:
                for c in range(ncol):
                    arr[g, c] = arr[src, c]
            g += 1


@kernel("void(int32[::1], int64[::1], int64[::1], int64[::1])")
def forward_i32(arr, idx, offsets, first):
    for s in range(len(first)):
        g = first[s]
        for k in range(offsets[s], offsets[s + 1]):
            arr[g] = arr[idx[k]]
            g += 1


@kernel("void(float64[:, ::1], int64[::1], int64[::1], int64[::1], int64)")
def reverse_f64(arr, idx, offsets, first, op):
    """Fold ghost rows back onto their sources, swaps in reverse order; op 0 sum, 1 min, 2 max."""
    ncol = arr.shape[1]
    for s in range(len(first) - 1, -1, -1):
        g = first[s]
        for k in range(offsets[s], offsets[s + 1]):
            src = idx[k]
            for c in range(ncol):
                v = arr[g, c]
                if op == 0:
                    arr[src, c] += v
                elif op == 1:
                    if v < arr[src, c]:
                        arr[src, c] = v
                elif v > arr[src, c]:
                    arr[src, c] = v
            g += 1


@kernel("void(int32[::1], int64[::1], int64[::1], int64[::1], int64)")
def reverse_i32(arr, idx, offsets, first, op):
    for s in range(len(first) - 1, -1, -1):
        g = first[s]
        for k in range(offsets[s], offsets[s + 1]):
            src = idx[k]
            v = arr[g]
            if op == 0:
                arr[src] += v
            elif op == 1:
                if v < arr[src]:
                    arr[src] = v
            elif v > arr[src]:
                arr[src] = v
            g += 1
