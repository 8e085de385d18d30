"""Kernels of ``fix deposit`` (the overlap test and the highest atom, over rank-local owned rows) and
of ``create_atoms random`` (LAMMPS's stream of candidate points).

Distances use LAMMPS's ``Domain::minimum_image`` for an orthogonal box: along a periodic
dimension a separation longer than half the box is shifted by one box length (once), so the
test is the same as LAMMPS's for atoms not yet wrapped back into the box (the deposit runs before
the rebuild wraps them).  Lengths in box units; no communication.
"""

import numpy as np

from ..random_park import _uniform
from .jit import kernel


@kernel("float64(float64, int64, float64, float64)")
def _image(d, periodic, prd, half):
    if periodic and abs(d) > half:
        if d < 0.0:
            d += prd
        else:
            d -= prd
    return d


@kernel("int64(float64[:, ::1], float64[:, ::1], int64, float64, int64[::1], float64[::1])")
def any_closer(xnew, x, n, nearsq, periodic, prd):
    """1 if any row of ``xnew`` (m, 3) lies closer than sqrt(nearsq) to any of rows [0, n) of ``x``
    (strictly: rsq < nearsq, as LAMMPS), else 0."""
    for m in range(xnew.shape[0]):
        for i in range(n):
            dx = _image(xnew[m, 0] - x[i, 0], periodic[0], prd[0], 0.5 * prd[0])
            dy = _image(xnew[m, 1] - x[i, 1], periodic[1], prd[1], 0.5 * prd[1])
            dz = _image(xnew[m, 2] - x[i, 2], periodic[2], prd[2], 0.5 * prd[2])
            if dx * dx + dy * dy + dz * dz < nearsq:
                return 1
    return 0


@kernel("float64(float64[:, ::1], int64, int64, float64, float64[::1], int64, float64, int64[::1], float64[::1])")
def highest(x, n, dim, floor, coord, local, deltasq, periodic, prd):
    """Largest ``x[i, dim]`` over rows [0, n), starting from ``floor`` (LAMMPS starts at boxlo).  With
    ``local``, only rows whose lateral separation from ``coord`` (x in 2d, x and y in 3d; minimum
    image) has a square <= ``deltasq`` count (fix deposit ``local``)."""
    top = floor
    for i in range(n):
        if local:
            dx = _image(coord[0] - x[i, 0], periodic[0], prd[0], 0.5 * prd[0])
            dy = _image(coord[1] - x[i, 1], periodic[1], prd[1], 0.5 * prd[1])
            rsq = dx * dx if dim == 1 else dx * dx + dy * dy
            if rsq > deltasq:
                continue
        if x[i, dim] > top:
            top = x[i, dim]
    return top


def periodic_flags(box):
    """(3,) int64 periodic flags of ``box`` for the kernels."""
    return np.array([1 if p else 0 for p in box.periodic], dtype=np.int64)


@kernel("void(int64[::1], float64[::1], float64[::1], float64[:, ::1])")
def draw_points(state, lo, hi, out):
    """Rows ``lo + u (hi - lo)``, three successive RanPark uniforms per row (x, y, z), from the
    generator state ``state[0]`` (advanced), as LAMMPS's create_atoms random draws its points."""
    for i in range(out.shape[0]):
        for d in range(3):
            out[i, d] = lo[d] + _uniform(state) * (hi[d] - lo[d])


@kernel("int64(boolean[::1], int64, int64[::1], int64[::1])")
def walk_tries(accepted, maxtry, carry, picked):
    """LAMMPS's create_atoms random loop over candidates: each atom takes candidates until one is
    ``accepted`` (its index goes to ``picked``) or ``maxtry`` fail (the atom is skipped).  ``carry``
    = [tries of the current atom, atoms left, atoms skipped] carries over batches.  Returns the
    number picked from this batch."""
    npick = 0
    for i in range(accepted.shape[0]):
        if carry[1] == 0:
            break
        carry[0] += 1
        if accepted[i]:
            picked[npick] = i
            npick += 1
            carry[0] = 0
            carry[1] -= 1
        elif carry[0] == maxtry:
            carry[0] = 0
            carry[1] -= 1
            carry[2] += 1
    return npick
