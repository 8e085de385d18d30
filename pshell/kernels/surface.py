"""Surface classification of ``fix rheo ... surface/detection coordination Zsurf Zsplash``.

Status bits are LAMMPS's (:mod:`pshell.state.status`): these passes set and clear only the surface
class (BULK 4, LAYER 8, SURFACE 16, SPLASH 32, exclusive), and read the phase (bits 0-1).

Three passes over the neighbour lists of the owned particles (the half list plus the owned-ghost
pairs it leaves to the other rank, so no pass needs reverse communication; see
:meth:`pshell.styles.fix_rheo.FixRheo.pre_force`):

1. :func:`coordination` counts, for every owned particle, the other particles closer than ``h``
   (strict).
2. :func:`classify` sets the surface class and the initial ``rsurface`` of owned particles in the
   group (others lose their class and get ``rsurface = 0``): a solid is BULK with ``rsurface = h``; a fluid with ``z < Zsplash`` is SPLASH, with ``z < Zsurf`` SURFACE
   (both ``rsurface = 0``); otherwise BULK with ``rsurface = h``.  The ghosts then get the status.
3. :func:`surface_distance` lowers ``rsurface`` of each owned fluid particle to the distance of its
   nearest SURFACE neighbour within ``h`` and marks BULK fluids with such a neighbour as LAYER; the
   ghosts get the result from the ranks that hold BULK fluids (the only rows this pass changes).
"""

import math

import numba
import numpy as np

from ..state.status import BULK, LAYER, PHASECHECK, SPLASH, SURFACE, SURFACEMASK
from .jit import kernel, uidx


@numba.njit(inline="always")
def _count_within(x, xi0, xi1, xi2, nbr, k0, k1, hsq, coord, count_partner):
    """How many entries [k0, k1) of ``nbr`` lie closer than sqrt(hsq) to (xi0, xi1, xi2), without a
    branch on the distance; with ``count_partner`` (the half list) each partner's count is raised too."""
    c = 0
    for kk in range(k0, k1):
        uj = uidx(nbr[uidx(kk)])
        d0 = xi0 - x[uj, 0]
        d1 = xi1 - x[uj, 1]
        d2 = xi2 - x[uj, 2]
        inside = np.int32(d0 * d0 + d1 * d1 + d2 * d2 < hsq)
        c += inside
        if count_partner:
            coord[uj] += inside
    return c


@kernel("void(float64[:, ::1], int64, int64, int64[::1], int32[::1], int64[::1], int32[::1], float64, int32[::1])")
def coordination(x, nlocal, nall, start, nbr, start2, nbr2, h, coord):
    """coord[i] = number of neighbours with r < h for the owned rows [0, nlocal); ghost rows get
    partial counts that nothing reads.

    The half list gives each pair once (the partner is counted too); the second list holds the
    owned-ghost pairs the half list leaves to the ghost's owner, so every owned count is complete
    without communication.  Branch-free inner loops: which neighbours lie inside h is irregular once
    a lattice has thermal noise, and a mispredicted branch per pair cost twice the arithmetic
    (measured: 250 vs 117 us for 50,000 pairs); counting ghost partners too avoids the test for them.
    """
    hsq = h * h
    for i in range(nall):
        coord[i] = 0
    for i in range(nlocal):
        xi0 = x[i, 0]
        xi1 = x[i, 1]
        xi2 = x[i, 2]
        c = _count_within(x, xi0, xi1, xi2, nbr, start[i], start[i + 1], hsq, coord, True)
        c += _count_within(x, xi0, xi1, xi2, nbr2, start2[i], start2[i + 1], hsq, coord, False)
        coord[i] += c


@numba.njit(inline="always")
def _coordination_class(coord, status, in_group, zsurf, zsplash):
    """The surface-class bit a row's coordination gives it: 0 outside the group, BULK for a solid,
    SPLASH below ``zsplash``, SURFACE below ``zsurf``, else BULK (the rule of :func:`classify`)."""
    if not in_group:
        return 0
    if status & PHASECHECK:
        return BULK
    if coord < zsurf:
        return SPLASH if coord < zsplash else SURFACE
    return BULK


@kernel("int64(int32[::1], int64[::1], int64, int64, int64, int64, float64, int32[::1], float64[::1])")
def classify(coord, mask, groupbit, nlocal, zsurf, zsplash, h, status, rsurface):
    """Surface class and initial rsurface of owned rows in the group (others: no class, rsurface 0);
    the other status bits are kept.  Returns the number of owned BULK fluids: the rows
    :func:`surface_distance` may change (0: that pass has nothing to do on this rank)."""
    nopen = 0
    for i in range(nlocal):
        keep = status[i] & SURFACEMASK
        cls = _coordination_class(coord[i], keep, (mask[i] & groupbit) != 0, zsurf, zsplash)
        status[i] = keep | cls
        rsurface[i] = h if cls == BULK else 0.0
        if cls == BULK and not (keep & PHASECHECK):
            nopen += 1
    return nopen


@kernel("void(int32[::1], int32[::1], int64[::1], int64, int64, int64, int64, int64, uint8[::1])")
def surface_rows(coord, status, mask, groupbit, nlocal, nall, zsurf, zsplash, out):
    """out[i] = 1 for the owned rows :func:`classify` will mark SURFACE from this coordination (its rule,
    :func:`_coordination_class`), 0 for the other owned rows and the ghosts: the rows whose colour
    gradient the surface normals read."""
    for i in range(nlocal):
        cls = _coordination_class(coord[i], status[i], (mask[i] & groupbit) != 0, zsurf, zsplash)
        out[i] = 1 if cls == SURFACE else 0
    for i in range(nlocal, nall):
        out[i] = 0


@kernel("int64(int32[::1], int64, int32)")
def count_with_bits(status, n, bits):
    """Number of rows [0, n) whose status has any of ``bits``."""
    m = 0
    for i in range(n):
        if status[i] & bits:
            m += 1
    return m


@kernel("void(float64[:, ::1], int64, int64[::1], int32[::1], int64[::1], int32[::1], float64, int32[::1], "
        "float64[::1])")
def surface_distance(x, nlocal, start, nbr, start2, nbr2, h, status, rsurface):
    """Lower rsurface of owned fluid rows to the nearest SURFACE neighbour within h; mark LAYER.

    Needs the ghosts' status.  Over the half list an owned partner is updated too, a ghost partner is
    left to its owner (whose second list holds the pair).  Only a BULK or LAYER fluid can change
    (SURFACE and SPLASH particles already have rsurface 0), so pairs without such an end next to a
    SURFACE particle are skipped before any arithmetic.
    """
    hsq = h * h
    for i in range(nlocal):
        si = status[i]
        open_i = (si & PHASECHECK) == 0 and (si & (BULK | LAYER)) != 0
        surf_i = (si & SURFACE) != 0
        for kk in range(start[i], start[i + 1]):
            uk = uidx(kk)
            j = nbr[uk]
            uj = uidx(j)
            sj = status[uj]
            upd_i = open_i and (sj & SURFACE) != 0
            upd_j = j < nlocal and surf_i and (sj & PHASECHECK) == 0 and (sj & (BULK | LAYER)) != 0
            if not (upd_i or upd_j):
                continue
            d0 = x[i, 0] - x[uj, 0]
            d1 = x[i, 1] - x[uj, 1]
            d2 = x[i, 2] - x[uj, 2]
            rsq = d0 * d0 + d1 * d1 + d2 * d2
            if rsq >= hsq:
                continue
            r = math.sqrt(rsq)
            if upd_i:
                si = (si & SURFACEMASK) | LAYER
                if r < rsurface[i]:
                    rsurface[i] = r
            if upd_j:
                status[uj] = (sj & SURFACEMASK) | LAYER
                if r < rsurface[uj]:
                    rsurface[uj] = r
        if open_i:
            for kk in range(start2[i], start2[i + 1]):
                uk = uidx(kk)
                uj = uidx(nbr2[uk])
                if not (status[uj] & SURFACE):
                    continue
                d0 = x[i, 0] - x[uj, 0]
                d1 = x[i, 1] - x[uj, 1]
                d2 = x[i, 2] - x[uj, 2]
                rsq = d0 * d0 + d1 * d1 + d2 * d2
                if rsq >= hsq:
                    continue
                r = math.sqrt(rsq)
                si = (si & SURFACEMASK) | LAYER
                if r < rsurface[i]:
                    rsurface[i] = r
        status[i] = si
