"""pshell.kernels.sph.pairs.PairTable.fill: the pairs within h of one rank, against a plain Python walk of
the same lists (which pairs, in which order, where the half-list part ends, the coordination counts)
and the per-pair values against the reference formulas.  The lists reach beyond h (a skin), so the fill
must drop candidates, as it does at every step of a run; the rows are one rank of a two-rank split
(half list, owned-ghost complement, ghost rows)."""

import math

import numpy as np
import pytest

from pshell.kernels.sph import pairs as sph_pairs, smoothing
from sph_reference import cloud, split_lists, w_quintic, w_wendland, wp_quintic, wp_wendland

H = 2.6
REFERENCE = {smoothing.QUINTIC: (w_quintic, wp_quintic), smoothing.WENDLAND_C4: (w_wendland, wp_wendland)}


def _split(dim, seed):
    rng = np.random.default_rng(seed)
    x = cloud(9 if dim == 2 else 5, dim, seed, jitter=0.3)
    owned = np.sort(rng.choice(len(x), len(x) // 2, replace=False))
    rows, nlocal, s1, n1, s2, n2 = split_lists(x, owned, H, 1.4 * H)
    return np.ascontiguousarray(x[rows]), nlocal, s1, n1, s2, n2


def _expected(x, nlocal, s1, n1, s2, n2):
    """(start, mid, j, coord) of a walk that keeps a candidate unless r^2 >= h^2."""
    start, mid, j = [0], [], []
    coord = np.zeros(len(x), np.int64)
    for i in range(nlocal):
        for part, (s, nbr) in enumerate(((s1, n1), (s2, n2))):
            for kk in range(s[i], s[i + 1]):
                d = x[i] - x[nbr[kk]]
                if not float(d @ d) >= H * H:
                    j.append(int(nbr[kk]))
                    coord[i] += 1
                    if part == 0:
                        coord[nbr[kk]] += 1
            if part == 0:
                mid.append(len(j))
        start.append(len(j))
    return np.array(start), np.array(mid), np.array(j), coord


@pytest.mark.parametrize("dim, kernel_id", [(2, smoothing.QUINTIC), (3, smoothing.QUINTIC),
                                            (2, smoothing.WENDLAND_C4)])
def test_fill_keeps_the_pairs_within_h_in_list_order_with_their_kernel_values(dim, kernel_id):
    x, nlocal, s1, n1, s2, n2 = _split(dim, seed=3 + dim)
    ncand = len(n1) + len(n2)
    table = sph_pairs.from_lists(kernel_id=kernel_id, x=x, nlocal=nlocal, start=s1, nbr=n1, start2=s2, nbr2=n2,
                                 h=H, dim=dim)
    start, mid, j, coord = _expected(x, nlocal, s1, n1, s2, n2)
    n = table.n
    assert 0.3 * ncand < ncand - n < 0.8 * ncand       # the skin brought in candidates to drop
    assert np.array_equal(table.start[:nlocal + 1], start)
    assert np.array_equal(table.mid[:nlocal], mid)
    assert np.array_equal(table.j[:n], j)
    coord_table = np.zeros(len(x), np.int32)
    table.fill(x=x, nlocal=nlocal, nall=len(x), start=s1, nbr=n1, start2=s2, nbr2=n2, coord=coord_table, token=None)
    assert np.array_equal(coord_table[:nlocal], coord[:nlocal])   # ghost rows' counts are partial, unread
    assert table.n == n and np.array_equal(table.j[:n], j)      # a refill of the same table gives the same
    i_of = np.repeat(np.arange(nlocal), np.diff(start))
    d = x[i_of] - x[j]
    r = np.sqrt(d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1] + d[:, 2] * d[:, 2])
    assert np.array_equal(table.r[:n], r)           # the kernel's sum in its order, one correctly rounded sqrt
    assert np.array_equal(table.wpr[:n], table.wp[:n] / r)
    w_ref, wp_ref = REFERENCE[kernel_id]
    # the reference sums the terms in another order and takes powers: agreement to a few ulps of the
    # largest term (the terms cancel near the kernel's edge, so relative to W itself it can be looser)
    scale_w, scale_wp = w_ref(0.0, H, dim), abs(wp_ref(H / 3.0, H, dim))
    w0 = w_ref(H / 3.0, H, dim)
    for m in range(n):
        assert abs(table.w[m] - w_ref(r[m], H, dim)) <= 1e-13 * scale_w
        assert abs(table.wp[m] - wp_ref(r[m], H, dim)) <= 1e-13 * scale_wp
        # the shifting velocity's radial factor (RHEO_SPEC 3.9): the same tolerance through W and W'
        ds = -2.0 * (H / 3.0) * (1.0 + 0.2 * (w_ref(r[m], H, dim) / w0) ** 4) * wp_ref(r[m], H, dim) / r[m]
        assert abs(table.ds[m] - ds) <= 1e-12 * scale_wp / r[m]


def test_a_pass_that_reads_a_column_the_table_left_out_is_stopped():
    x, nlocal, s1, n1, s2, n2 = _split(2, seed=5)
    table = sph_pairs.from_lists(kernel_id=smoothing.QUINTIC, x=x, nlocal=nlocal, start=s1, nbr=n1, start2=s2,
                                 nbr2=n2, h=H, dim=2, need_w=False, need_shift=False)
    with pytest.raises(ValueError, match="no W"):
        table.require_w("rho_sum")
    with pytest.raises(ValueError, match="no shift factor"):
        table.require_shift("vshift")


def test_fill_keeps_a_pair_whose_distance_is_nan():
    """A NaN position is not silently dropped from its neighbours' sums (``not r^2 >= h^2`` keeps it),
    so the NaN reaches the density and stops the run there (fix rheo's check)."""
    x, nlocal, s1, n1, s2, n2 = _split(2, seed=11)
    i = 0
    assert s1[i + 1] > s1[i]
    bad = int(n1[s1[i]])
    x[bad, 0] = math.nan
    table = sph_pairs.from_lists(kernel_id=smoothing.QUINTIC, x=x, nlocal=nlocal, start=s1, nbr=n1, start2=s2,
                                 nbr2=n2, h=H, dim=2)
    start, mid, j, _ = _expected(x, nlocal, s1, n1, s2, n2)
    assert np.array_equal(table.j[:table.n], j)
    row = table.j[table.start[i]:table.start[i + 1]]
    assert bad in row and np.isnan(table.r[table.start[i] + list(row).index(bad)])
