"""Spatial decomposition: a Cartesian grid of ranks over the box, each rank owning one brick.

Same on all ranks.  The grid is chosen once per box (``create_box``, ``read_data``,
``read_restart``) to minimise the total brick surface, as LAMMPS's ``processors *`` does; in 2D
the z extent is never split.  A rank owns the particles whose position falls in its brick by the
formula of :meth:`Decomposition.owner_coords`, which is the single definition of ownership.
"""

import itertools

import numpy as np
from mpi4py import MPI


def choose_grid(nprocs, prd, dimension, user=None):
    """Factor ``nprocs`` into (px, py, pz) minimising brick surface for box lengths ``prd``.

    ``user`` may fix some factors (``processors 2 * *``: None for free dims).
    """
    best, best_area = None, None
    for px in range(1, nprocs + 1):
        if nprocs % px:
            continue
        for py in range(1, nprocs // px + 1):
            if (nprocs // px) % py:
                continue
            pz = nprocs // px // py
            grid = (px, py, pz)
            if dimension == 2 and pz != 1:
                continue
            if user is not None and any(u is not None and u != g for u, g in zip(user, grid)):
                continue
            a = prd[0] / px, prd[1] / py, prd[2] / pz
            area = a[0] * a[1] + a[1] * a[2] + a[0] * a[2] if dimension == 3 else a[0] + a[1]
            # ties: prefer splitting x first (deterministic)
            key = (round(area, 12), -px, -py)
            if best is None or key < best_area:
                best, best_area = grid, key
    if best is None:
        raise ValueError(f"cannot arrange {nprocs} ranks as {user}")
    return best


class Decomposition:
    """The rank grid, this rank's grid coordinates, neighbours and brick bounds."""

    def __init__(self, par, box, user_grid=None):
        self.par = par
        self.box = box
        self.grid = np.array(choose_grid(par.size, box.prd, box.dimension, user_grid), dtype=np.int64)
        cart = par.comm.Create_cart(list(map(int, self.grid)), periods=[True, True, True], reorder=False)
        self.coords = np.array(cart.Get_coords(par.rank), dtype=np.int64)
        # neighbours[d] = (lower, upper) ranks; PROC_NULL at a non-periodic box edge
        self.neighbors = []
        for d in range(3):
            lo, hi = cart.Shift(d, 1)
            if not box.periodic[d]:
                if self.coords[d] == 0:
                    lo = MPI.PROC_NULL
                if self.coords[d] == self.grid[d] - 1:
                    hi = MPI.PROC_NULL
            self.neighbors.append((lo, hi))
        self._coord_to_rank = np.zeros(tuple(self.grid), dtype=np.int64)
        for c in itertools.product(*[range(g) for g in self.grid]):
            self._coord_to_rank[c] = cart.Get_cart_rank(list(c))
        cart.Free()      # everything needed is extracted; MPICH has a limited number of communicators

    @property
    def sublo(self):
        """Lower corner of this rank's brick (length), from the current box."""
        return self.box.lo + self.box.prd * self.coords / self.grid

    @property
    def subhi(self):
        """Upper corner of this rank's brick (length)."""
        return self.box.lo + self.box.prd * (self.coords + 1) / self.grid

    def owner_coords(self, x):
        """Grid coordinates (n,3) of the brick owning each position in ``x`` (n,3)."""
        c = np.floor((x - self.box.lo) / self.box.prd * self.grid).astype(np.int64)
        return np.clip(c, 0, self.grid - 1)

    def owner_rank(self, x):
        """Rank owning each position in ``x`` (n,3)."""
        c = self.owner_coords(x)
        return self._coord_to_rank[c[:, 0], c[:, 1], c[:, 2]]

    def brick_width(self):
        return self.box.prd / self.grid
