"""Surface classification of ``fix rheo ... surface/detection coordination Zsurf Zsplash``.

Status bits follow LAMMPS's RHEO package (``fix_rheo.h``) so that ``status`` values compare
directly: bit 0 (1) solid phase; surface class BULK 4, LAYER 8, SURFACE 16, SPLASH 32 (exclusive).

Three passes over the half neighbour list, with communication in between (see
:meth:`pshell.styles.fix_rheo.FixRheo.classify`):

1. :func:`coordination` counts, for every row, the other particles closer than ``h`` (strict);
   ghost counts are summed back to their owners.
2. :func:`classify` sets status and the initial ``rsurface`` of owned particles in the group: a solid
   is BULK with ``rsurface = h``; a fluid with ``z < Zsplash`` is SPLASH, with ``z < Zsurf`` SURFACE
   (both ``rsurface = 0``); otherwise BULK with ``rsurface = h``.
3. :func:`surface_distance` lowers ``rsurface`` of each fluid particle to the distance of its nearest
   SURFACE neighbour within ``h`` and marks BULK fluids with such a neighbour as LAYER; ghost values
   are folded back with min (distance) and max (LAYER > BULK).
"""

import math

import numpy as np

from .jit import kernel

SOLID = 1
BULK = 4
LAYER = 8
SURFACE = 16
SPLASH = 32


@kernel("void(float64[:, ::1], int64, int64, int64[::1], int32[::1], float64, int32[::1])")
def coordination(x, nlocal, nall, start, nbr, h, coord):
    """coord[i] = number of neighbours with r < h for rows [0, nall) (ghost rows: partial counts).

    Branch-free inner loop: which neighbours lie inside h is irregular once a lattice has thermal
    noise, and a mispredicted branch per pair cost twice the arithmetic (measured: 250 vs 117 us for
    50,000 pairs).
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
            j = nbr[kk]
            d0 = xi0 - x[j, 0]
            d1 = xi1 - x[j, 1]
            d2 = xi2 - x[j, 2]
            inside = np.int32(d0 * d0 + d1 * d1 + d2 * d2 < hsq)
            c += inside
            coord[j] += inside
        coord[i] += c


@kernel("void(int32[::1], int32[::1], int64[::1], int64, int64, int64, int64, float64, int32[::1], "
        "float64[::1])")
def classify(coord, phase, mask, groupbit, nlocal, zsurf, zsplash, h, status, rsurface):
    """Status and initial rsurface of owned rows in the group (others: status 0, rsurface 0)."""
    for i in range(nlocal):
        if not (mask[i] & groupbit):
            status[i] = phase[i] & SOLID
            rsurface[i] = 0.0
            continue
        if phase[i] != 0:
            status[i] = SOLID | BULK
            rsurface[i] = h
        elif coord[i] < zsurf:
            status[i] = SPLASH if coord[i] < zsplash else SURFACE
            rsurface[i] = 0.0
        else:
            status[i] = BULK
            rsurface[i] = h


@kernel("void(float64[:, ::1], int64, int64[::1], int32[::1], float64, int32[::1], int32[::1], float64[::1])")
def surface_distance(x, nlocal, start, nbr, h, phase, status, rsurface):
    """Lower rsurface of fluid rows to the nearest SURFACE neighbour within h; mark LAYER.

    Only a BULK or LAYER fluid can change (SURFACE and SPLASH particles already have rsurface 0),
    so pairs without such an end next to a SURFACE particle are skipped before any arithmetic.
    """
    hsq = h * h
    for i in range(nlocal):
        si = status[i]
        open_i = phase[i] == 0 and (si & (BULK | LAYER)) != 0
        surf_i = (si & SURFACE) != 0
        for kk in range(start[i], start[i + 1]):
            j = nbr[kk]
            sj = status[j]
            upd_i = open_i and (sj & SURFACE) != 0
            upd_j = surf_i and phase[j] == 0 and (sj & (BULK | LAYER)) != 0
            if not (upd_i or upd_j):
                continue
            d0 = x[i, 0] - x[j, 0]
            d1 = x[i, 1] - x[j, 1]
            d2 = x[i, 2] - x[j, 2]
            rsq = d0 * d0 + d1 * d1 + d2 * d2
            if rsq >= hsq:
                continue
            r = math.sqrt(rsq)
            if upd_i:
                si = LAYER
                if r < rsurface[i]:
                    rsurface[i] = r
            if upd_j:
                status[j] = LAYER
                if r < rsurface[j]:
                    rsurface[j] = r
        status[i] = si
