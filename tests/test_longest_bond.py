"""pshell.kernels.neighbor.longest_bond: the longest live bond with the minimum image, which sets the
ghost cutoff at a neighbour build, against the numpy form it replaced (np.argmax over the lengths,
``Box.minimum_image``): the same row and the same length, bit for bit."""

import numpy as np

from pshell.kernels import neighbor as kneigh


def _numpy_longest(x, i1, i2, btype, nb, prd, periodic):
    live = np.flatnonzero(btype[:nb] > 0)
    a, b = i1[live], i2[live]
    ok = (a >= 0) & (b >= 0)
    length = np.zeros(len(live))
    d = x[a[ok]] - x[b[ok]]
    for k in range(3):
        if periodic[k]:
            d[:, k] -= prd[k] * np.round(d[:, k] / prd[k])
    length[ok] = np.sqrt((d * d).sum(axis=1))
    if not len(live):
        return -1, 0.0
    k = int(np.argmax(length))
    return int(live[k]), float(length[k])


def _call(x, i1, i2, btype, nb, prd, periodic):
    out = np.zeros(1)
    n = kneigh.longest_bond(x, i1, i2, btype, nb, prd, periodic, out)
    return n, float(out[0]) if n >= 0 else 0.0


def test_longest_bond_equals_the_numpy_form():
    rng = np.random.default_rng(3)
    prd = np.array([10.0, 8.0, 6.0])
    periodic = np.array([True, False, True])
    x = rng.uniform(0.0, 1.0, (200, 3)) * prd
    nb = 500
    i1 = rng.integers(0, 200, nb).astype(np.int64)
    i2 = rng.integers(0, 200, nb).astype(np.int64)
    i2[rng.random(nb) < 0.05] = -1                         # unresolved partners count 0
    btype = rng.integers(0, 3, nb).astype(np.int32)        # type 0: broken, left out
    want = _numpy_longest(x, i1, i2, btype, nb, prd, periodic)
    assert _call(x, i1, i2, btype, nb, prd, periodic) == want
    assert want[0] >= 0 and want[1] > 0.5 * prd[1]           # a long one across the non-periodic side
    # only the rows below nb count; none live gives -1
    assert _call(x, i1, i2, np.zeros(nb, np.int32), nb, prd, periodic) == (-1, 0.0)
    # equal lengths: the first of them
    same1, same2 = np.zeros(nb, np.int64), np.ones(nb, np.int64)
    assert _call(x, same1, same2, np.ones(nb, np.int32), nb, prd, periodic)[0] == 0
    # a NaN position: the first NaN bond, as np.argmax
    btype[:] = 1
    x2 = x.copy()
    x2[5] = np.nan
    i1[7], i2[7] = 5, 6
    got = _call(x2, i1, i2, btype, nb, prd, periodic)
    ref = _numpy_longest(x2, i1, i2, btype, nb, prd, periodic)
    assert got[0] == ref[0] == 7 and np.isnan(got[1]) and np.isnan(ref[1])
