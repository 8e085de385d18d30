"""Independent Python references for the SPH kernel tests (RHEO_SPEC formulas, written plainly; not
imported by pshell).  ``split_lists`` emulates one rank of a two-rank split: owned rows first, then
the ghost copies of the other rank's atoms, with the half list and the owned-ghost complement of
pshell.kernels.sph (each owned-ghost pair in the half list of exactly one of the two ranks)."""

import math

import numpy as np


def w_quintic(r, h, dim):
    s = 3.0 * r / h
    sigma = 7.0 / (478.0 * math.pi) * (3.0 / h) ** 2 if dim == 2 else 1.0 / (120.0 * math.pi) * (3.0 / h) ** 3
    return sigma * (max(3 - s, 0) ** 5 - 6 * max(2 - s, 0) ** 5 + 15 * max(1 - s, 0) ** 5)


def wp_quintic(r, h, dim):
    s = 3.0 * r / h
    sigma = 7.0 / (478.0 * math.pi) * (3.0 / h) ** 2 if dim == 2 else 1.0 / (120.0 * math.pi) * (3.0 / h) ** 3
    return -sigma * (3.0 / h) * 5 * (max(3 - s, 0) ** 4 - 6 * max(2 - s, 0) ** 4 + 15 * max(1 - s, 0) ** 4)


def w_wendland(r, h, dim):
    q = r / h
    pre = 9.0 / (math.pi * h * h) if dim == 2 else 495.0 / (32.0 * math.pi * h ** 3)
    return pre * (1 - q) ** 6 * (1 + 6 * q + 35.0 / 3.0 * q * q) if q < 1 else 0.0


def wp_wendland(r, h, dim):
    q = r / h
    pre = 9.0 / (math.pi * h * h) if dim == 2 else 495.0 / (32.0 * math.pi * h ** 3)
    if q >= 1:
        return 0.0
    return pre / h * (-6 * (1 - q) ** 5 * (1 + 6 * q + 35.0 / 3.0 * q * q) + (1 - q) ** 6 * (6 + 70.0 / 3.0 * q))


def cloud(n_side, dim, seed, jitter=0.25, spacing=1.0):
    """A jittered square/cubic lattice (disordered cloud), z = 0 in 2D; shape (n, 3)."""
    rng = np.random.default_rng(seed)
    axes = [np.arange(n_side) * spacing] * dim
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, dim)
    x = np.zeros((len(grid), 3))
    x[:, :dim] = grid + rng.uniform(-jitter, jitter, grid.shape)
    return x


def pairs(x, h):
    """All pairs i < j with r^2 < h^2 (global indices)."""
    n = len(x)
    out = []
    for i in range(n):
        for j in range(i + 1, n):
            d = x[i] - x[j]
            if d @ d < h * h:
                out.append((i, j))
    return out


def split_lists(x, owned, h, reach):
    """One rank's view: rows = owned ids then every other id (as ghosts); CSR half list and complement
    of the pairs with r < reach (> h, so the kernels' own r < h test is exercised).  Returns
    (rows, nlocal, start, nbr, start2, nbr2)."""
    owned = list(owned)
    oset = set(owned)
    ghosts = [g for g in range(len(x)) if g not in oset]
    rows = owned + ghosts
    nlocal = len(owned)
    half = [[] for _ in range(nlocal)]
    comp = [[] for _ in range(nlocal)]
    for li in range(nlocal):
        for lj in range(len(rows)):
            if lj == li:
                continue
            d = x[rows[li]] - x[rows[lj]]
            if d @ d >= reach * reach:
                continue
            if lj < nlocal:
                if lj > li:
                    half[li].append(lj)
            elif rows[li] < rows[lj]:
                half[li].append(lj)
            else:
                comp[li].append(lj)

    def csr(lists):
        start = np.zeros(nlocal + 1, np.int64)
        start[1:] = np.cumsum([len(v) for v in lists])
        nbr = np.array([j for v in lists for j in v], np.int32)
        return start, nbr

    s1, n1 = csr(half)
    s2, n2 = csr(comp)
    return np.array(rows), nlocal, s1, n1, s2, n2
