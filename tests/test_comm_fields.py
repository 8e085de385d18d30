"""The one-call kernels of a multi-field ghost message (pshell.kernels.comm: pack_segment,
unpack_segment, forward_f64_fields) against numpy's fancy indexing: every field's rows land in
their columns (int32 fields exactly), only the positions get each swap's periodic shift, and a later
self-copy swap forwards rows an earlier swap created, as the swap-by-swap exchange does."""

import numpy as np

from pshell.kernels import comm


def _fields(rng, nrows):
    x = rng.uniform(-5, 5, (nrows, 3))
    v = rng.uniform(-1, 1, (nrows, 3))
    rho = rng.uniform(0.9, 1.1, nrows)
    gradv = rng.uniform(-1, 1, (nrows, 4))
    return x, v, rho, gradv


def test_pack_and_unpack_put_each_field_in_its_columns():
    rng = np.random.default_rng(4)
    x, v, rho, gradv = _fields(rng, 60)
    status = rng.integers(0, 1 << 20, 60).astype(np.int32)
    views = (x, v, rho.reshape(-1, 1), gradv)
    offs = np.array([0, 3, 6, 7], dtype=np.int64)
    icols = np.array([11], dtype=np.int64)
    # a segment of two swaps (both directions of one dimension), each with its own shift
    idx = (rng.choice(30, 12, replace=False).astype(np.int64), rng.choice(30, 9, replace=False).astype(np.int64))
    shifts = np.array([[20.0, -10.0, 0.5], [-20.0, 0.0, 0.0]])
    bufs = (np.full((13, 12), np.nan), np.full((10, 12), np.nan))   # a spare row each (the refresh flag)
    comm.pack_segment(views, offs, 0, (status,), icols, idx, shifts, bufs)
    for s in range(2):
        want = np.hstack([x[idx[s]] + shifts[s], v[idx[s]], rho[idx[s], None], gradv[idx[s]], status[idx[s], None]])
        assert np.array_equal(bufs[s][:len(idx[s])], want)
        assert np.isnan(bufs[s][len(idx[s]):]).all()          # rows past the send list untouched

    # unpack into ghost rows 30..41 and 42..50 of fresh copies; the owned rows stay as they were; a
    # count of 0 skips its swap
    for counts in (np.array([12, 9]), np.array([0, 9])):
        got = [a.copy() for a in (x, v, rho, gradv)]
        got_status = status.copy()
        got_views = (got[0], got[1], got[2].reshape(-1, 1), got[3])
        firsts = np.array([30, 42], dtype=np.int64)
        comm.unpack_segment(got_views, offs, (got_status,), icols, firsts, counts.astype(np.int64), bufs)
        for mine, orig, cols in zip(got, (x, v, rho, gradv), ((0, 3), (3, 6), (6, 7), (7, 11))):
            mine2 = mine.reshape(len(mine), -1)
            orig2 = orig.reshape(len(orig), -1)
            for s in range(2):
                rows = slice(firsts[s], firsts[s] + len(idx[s]))
                want = bufs[s][:len(idx[s]), cols[0]:cols[1]] if counts[s] else orig2[rows]
                assert np.array_equal(mine2[rows], want)
            assert np.array_equal(mine2[:30], orig2[:30])
        assert np.array_equal(got_status[42:51], status[idx[1]])
        assert np.array_equal(got_status[30:42], status[idx[0]] if counts[0] else status[30:42])
        assert got_status.dtype == np.int32

    # int32 fields only, and float64 fields only (the other kind's placeholder is never touched)
    buf = (np.zeros((12, 1)),)
    comm.pack_segment((np.zeros((0, 0)),), np.zeros(1, dtype=np.int64), -1, (status,), np.array([0]), idx[:1],
                      shifts[:1], buf)
    assert np.array_equal(buf[0][:, 0], status[idx[0]])
    buf = (np.zeros((12, 3)),)
    comm.pack_segment((v,), np.array([0]), -1, (np.zeros(0, dtype=np.int32),), np.zeros(0, dtype=np.int64),
                      idx[:1], shifts[:1], buf)
    assert np.array_equal(buf[0], v[idx[0]])


def test_self_copy_shifts_only_the_positions_and_relays_earlier_ghosts():
    rng = np.random.default_rng(5)
    x, v, rho, gradv = _fields(rng, 40)
    # two swaps: the first copies owned rows 0..4 to ghost rows 20..24, the second copies ghost
    # rows 20, 21 (made by the first) and owned row 7 to rows 25..27
    idx = np.array([0, 1, 2, 3, 4, 20, 21, 7], dtype=np.int64)
    offsets = np.array([0, 5, 8], dtype=np.int64)
    first = np.array([20, 25], dtype=np.int64)
    shift = np.array([[10.0, 0.0, 0.0], [0.0, -3.0, 0.0]])
    want = [a.copy() for a in (x, v, rho, gradv)]
    for s in range(2):
        rows = idx[offsets[s]:offsets[s + 1]]
        dest = slice(first[s], first[s] + len(rows))
        want[0][dest] = want[0][rows] + shift[s]
        for a in want[1:]:
            a[dest] = a[rows]
    got = [a.copy() for a in (x, v, rho, gradv)]
    comm.forward_f64_fields((got[0], got[1], got[2].reshape(-1, 1), got[3]), 0, idx, offsets, first, shift)
    for g, w in zip(got, want):
        assert np.array_equal(g, w)
    # the relayed rows carry both swaps' shifts
    assert np.array_equal(got[0][25], x[0] + shift[0] + shift[1])
    # without positions in the message (xcol -1) nothing is shifted
    got2 = v.copy()
    comm.forward_f64_fields((got2,), -1, idx, offsets, first, shift)
    assert np.array_equal(got2, want[1])
