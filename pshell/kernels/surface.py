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

import numpy as np

from ..state.status import BULK, LAYER, PHASECHECK, SPLASH, SURFACE, SURFACEMASK
from .jit import kernel, uidx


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
        c = 0
        xi0 = x[i, 0]
        xi1 = x[i, 1]
        xi2 = x[i, 2]
        for kk in range(start[i], start[i + 1]):
            uk = uidx(kk)
            j = nbr[uk]
            uj = uidx(j)
            d0 = xi0 - x[uj, 0]
            d1 = xi1 - x[uj, 1]
            d2 = xi2 - x[uj, 2]
            inside = np.int32(d0 * d0 + d1 * d1 + d2 * d2 < hsq)
            c += inside
            coord[uj] += inside
        for kk in range(start2[i], start2[i + 1]):
            uk = uidx(kk)
            j = nbr2[uk]
            uj = uidx(j)
            d0 = xi0 - x[uj, 0]
            d1 = xi1 - x[uj, 1]
            d2 = xi2 - x[uj, 2]
            c += np.int32(d0 * d0 + d1 * d1 + d2 * d2 < hsq)
        coord[i] += c


@kernel("int64(int32[::1], int64[::1], int64, int64, int64, int64, float64, int32[::1], float64[::1])")
def classify(coord, mask, groupbit, nlocal, zsurf, zsplash, h, status, rsurface):
    """Surface class and initial rsurface of owned rows in the group (others: no class, rsurface 0);
    the other status bits are kept.  Returns the number of owned BULK fluids: the rows
    :func:`surface_distance` may change (0: that pass has nothing to do on this rank)."""
    nopen = 0
    for i in range(nlocal):
        keep = status[i] & SURFACEMASK
        if not (mask[i] & groupbit):
            status[i] = keep
            rsurface[i] = 0.0
            continue
        if keep & PHASECHECK:
            status[i] = keep | BULK
            rsurface[i] = h
        elif coord[i] < zsurf:
            status[i] = keep | (SPLASH if coord[i] < zsplash else SURFACE)
            rsurface[i] = 0.0
        else:
            status[i] = keep | BULK
            rsurface[i] = h
            nopen += 1
    return nopen


@kernel("void(int32[::1], int32[::1], int64[::1], int64, int64, int64, int64, int64, uint8[::1])")
def surface_rows(coord, status, mask, groupbit, nlocal, nall, zsurf, zsplash, out):
    """out[i] = 1 for the owned rows :func:`classify` will mark SURFACE from this coordination (in the
    group, not solid, ``zsplash <= coord < zsurf``), 0 for the other owned rows and the ghosts: the
    rows whose colour gradient the surface normals read."""
    for i in range(nlocal):
        c = coord[i]
        out[i] = 1 if (mask[i] & groupbit) and not (status[i] & PHASECHECK) and zsplash <= c < zsurf else 0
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
                j = nbr2[uk]
                uj = uidx(j)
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
