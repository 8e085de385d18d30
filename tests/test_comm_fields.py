"""The one-call kernels of a multi-field ghost message (pshell.kernels.comm: pack_f64_fields,
unpack_f64_fields, forward_f64_fields) against numpy's fancy indexing: every field's rows land in
their columns, only the positions get the periodic shift, and a later self-copy swap forwards rows
an earlier swap created, as the swap-by-swap exchange does."""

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
    x, v, rho, gradv = _fields(rng, 50)
    views = (x, v, rho.reshape(-1, 1), gradv)
    offs = np.array([0, 3, 6, 7], dtype=np.int64)
    idx = rng.choice(30, 12, replace=False).astype(np.int64)
    shift = np.array([20.0, -10.0, 0.5])
    buf = np.full((15, 11), np.nan)          # a message buffer has spare rows (the refresh flag row)
    comm.pack_f64_fields(views, offs, 0, idx, shift, buf)
    want = np.hstack([x[idx] + shift, v[idx], rho[idx, None], gradv[idx]])
    assert np.array_equal(buf[:12], want)
    assert np.isnan(buf[12:]).all()          # rows past the send list untouched

    # unpack into ghost rows 40..51 of fresh copies; the owned rows stay as they were
    got = [a.copy() for a in (x, v, rho, gradv)]
    got_views = (got[0], got[1], got[2].reshape(-1, 1), got[3])
    comm.unpack_f64_fields(got_views, offs, 38, 12, buf)
    for mine, orig, cols in zip(got, (x, v, rho, gradv), ((0, 3), (3, 6), (6, 7), (7, 11))):
        mine2 = mine.reshape(len(mine), -1)
        assert np.array_equal(mine2[38:50], buf[:12, cols[0]:cols[1]])
        assert np.array_equal(mine2[:38], orig.reshape(len(orig), -1)[:38])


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
