"""Kernels of ``fix wall/region`` (LAMMPS ``fix_wall_region.cpp`` and ``region_block.cpp``).

* :func:`block_contacts`: the contacts of points with a block region's surface closer than a cutoff,
  as ``RegBlock::surface_interior`` / ``surface_exterior`` (and ``find_closest_point`` over the closed
  faces of a block with ``open`` faces), in LAMMPS's per-point contact order.
* :func:`apply_law`: the wall force of each contact added to the atoms' forces, with the wall energy
  and the force on the wall summed in LAMMPS's order (per atom, per contact).
* :func:`powint`: LAMMPS's ``MathSpecial::powint``, also used for the laws' coefficients.

Arrays are rank-local; lengths in box units, forces in force units.  Compiled at first use (a scene
without the fix compiles none of them).
"""

import math

import numba
import numpy as np

from .jit import lazy_kernel

HARMONIC, LJ93, LJ126, LJ1043 = 0, 1, 2, 3
BIG = 1.0e20     # LAMMPS's bound of an INF side and the "no closest point yet" distance

# helpers called per atom or contact: inlined (a call with array arguments costs their reference counts)
_inline = numba.njit(inline="always", fastmath=False)


@lazy_kernel
def powint(x, n):
    """x^n for an integer n != 0 by repeated squaring, as MathSpecial::powint (the same products in
    the same order; x = 0 gives 0)."""
    if x == 0.0:
        return 0.0
    nn = n if n > 0 else -n
    ww = x
    yy = 1.0
    while nn != 0:
        if nn & 1:
            yy = yy * ww
        nn >>= 1
        ww = ww * ww
    return yy if n > 0 else 1.0 / yy


@_inline
def law(style, c, cutoff, epsilon, offset, r):
    """(fwall, energy) of one contact at distance r, fix_wall_region.cpp's formulas: ``harmonic``
    ``2 eps (cutoff - r)``, ``eps (cutoff - r)^2``; ``lj93`` / ``lj126`` / ``lj1043`` with the
    coefficients ``c`` and energy offset of :class:`pshell.styles.fix_wall_region._Law`."""
    if style == HARMONIC:
        dr = cutoff - r
        return 2.0 * epsilon * dr, epsilon * dr * dr
    rinv = 1.0 / r
    r2inv = rinv * rinv
    if style == LJ93:
        r4inv = r2inv * r2inv
        r10inv = r4inv * r4inv * r2inv
        return c[0] * r10inv - c[1] * r4inv, c[2] * r4inv * r4inv * rinv - c[3] * r2inv * rinv - offset
    if style == LJ126:
        r6inv = r2inv * r2inv * r2inv
        return r6inv * (c[0] * r6inv - c[1]) * rinv, r6inv * (c[2] * r6inv - c[3]) - offset
    r4inv = r2inv * r2inv
    r10inv = r4inv * r4inv * r2inv
    return (c[4] * r10inv * rinv - c[5] * r4inv * rinv - c[6] * powint(r + c[3], -4),
            c[0] * r10inv - c[1] * r4inv - c[2] * powint(r + c[3], -3) - offset)


@lazy_kernel
def apply_law(sel, idx, r, dl, f, style, c, cutoff, epsilon, offset, tally):
    """Add each contact's wall force ``fwall dl / r`` to ``f[sel[idx[k]]]``; ``tally`` (4,) gets
    += the energy and -= the force components, contact by contact.  A contact at r <= 0 (an atom on
    the surface) is skipped, as LAMMPS does; returns the first such contact's index k, or -1."""
    bad = -1
    for k in range(len(idx)):
        rk = r[k]
        if rk <= 0.0:
            if bad < 0:
                bad = k
            continue
        rinv = 1.0 / rk
        fwall, eng = law(style, c, cutoff, epsilon, offset, rk)
        i = sel[idx[k]]
        for d in range(3):
            fd = fwall * dl[k, d] * rinv
            f[i, d] += fd
            tally[1 + d] -= fd
        tally[0] += eng
    return bad


@_inline
def _segment_point(a0, a1, a2, b0, b1, b2, c0, c1, c2):
    """The point of segment a-b nearest to c (Region::point_on_line_segment)."""
    ba0, ba1, ba2 = b0 - a0, b1 - a1, b2 - a2
    t = ((c0 - a0) * ba0 + (c1 - a1) * ba1 + (c2 - a2) * ba2) / (ba0 * ba0 + ba1 * ba1 + ba2 * ba2)
    if t <= 0.0:
        return a0, a1, a2
    if t >= 1.0:
        return b0, b1, b2
    return a0 + t * ba0, a1 + t * ba1, a2 + t * ba2


@_inline
def _closest_on_closed_faces(corners, normals, closed, lo, hi, x0, x1, x2):
    """RegBlock::find_closest_point over the closed faces (the first strictly nearer point wins):
    (found, p0, p1, p2) with found False when no face is nearer than BIG (squared)."""
    best = BIG
    n0 = n1 = n2 = 0.0
    for face in range(6):
        if not closed[face]:
            continue
        c = corners[face]
        nx, ny, nz = normals[face, 0], normals[face, 1], normals[face, 2]
        xr0, xr1, xr2 = x0 - c[0, 0], x1 - c[0, 1], x2 - c[0, 2]
        dot = nx * xr0 + ny * xr1 + nz * xr2
        xp0, xp1, xp2 = xr0 - dot * nx, xr1 - dot * ny, xr2 - dot * nz
        d = face // 2
        a = 1 if d == 0 else 0
        b = 1 if d == 2 else 2
        xpa = xp0 if a == 0 else xp1
        xpb = xp1 if b == 1 else xp2
        inface = xpa > 0 and xpa < hi[a] - lo[a] and xpb > 0 and xpb < hi[b] - lo[b]
        q0, q1, q2 = xp0 + c[0, 0], xp1 + c[0, 1], xp2 + c[0, 2]
        if inface:
            d2 = dot * dot
        else:
            d2 = BIG
            for e in range(4):
                e1 = (e + 1) % 4
                s0, s1, s2 = _segment_point(c[e, 0], c[e, 1], c[e, 2], c[e1, 0], c[e1, 1], c[e1, 2], x0, x1, x2)
                dp0, dp1, dp2 = s0 - x0, s1 - x1, s2 - x2
                qq = dp0 * dp0 + dp1 * dp1 + dp2 * dp2
                if qq < d2:
                    q0, q1, q2 = s0, s1, s2
                    d2 = qq
        if d2 < best:
            n0, n1, n2 = q0, q1, q2
            best = d2
    return best < BIG, n0, n1, n2


@lazy_kernel
def block_contacts(x, lo, hi, cutoff, closed, interior, openflag, corners, normals):
    """(idx, r, dl): the contacts of the points x (n, 3) with the block [lo, hi] (INF bounds as
    +-BIG) closer than ``cutoff``, point by point in LAMMPS's contact order (Region::surface: with
    open faces surface_exterior then surface_interior, of which a point has one; the interior faces
    xlo, xhi, ylo, yhi, zlo, zhi).  ``idx`` the point's row in x (a row appears once per contact),
    ``r`` its distance, ``dl`` (m, 3) the vector from the contact point to the point.  ``closed``
    (6,) bool: the faces not named by ``open``; ``corners`` (6, 4, 3) and ``normals`` (6, 3) of the
    faces in RegBlock's order."""
    n = x.shape[0]
    idx = np.empty(7 * n, dtype=np.int64)      # at most one exterior and six interior contacts a point
    r = np.empty(7 * n)
    dl = np.empty((7 * n, 3))
    exterior = openflag or not interior
    interior_faces = openflag or interior
    m = 0
    for i in range(n):
        x0, x1, x2 = x[i, 0], x[i, 1], x[i, 2]
        if exterior:                                        # RegBlock::surface_exterior
            far = False
            strictly_inside = True
            for d in range(3):
                if x[i, d] <= lo[d] - cutoff or x[i, d] >= hi[d] + cutoff:
                    far = True
                if not (x[i, d] > lo[d] and x[i, d] < hi[d]):
                    strictly_inside = False
            if not far and not strictly_inside:
                if openflag:
                    found, p0, p1, p2 = _closest_on_closed_faces(corners, normals, closed, lo, hi, x0, x1, x2)
                else:
                    found = True
                    p0 = min(max(x0, lo[0]), hi[0])
                    p1 = min(max(x1, lo[1]), hi[1])
                    p2 = min(max(x2, lo[2]), hi[2])
                if found:
                    d0, d1, d2 = x0 - p0, x1 - p1, x2 - p2
                    rr = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
                    if rr < cutoff:
                        idx[m] = i
                        r[m] = rr
                        dl[m, 0] = d0
                        dl[m, 1] = d1
                        dl[m, 2] = d2
                        m += 1
        if interior_faces:                                  # RegBlock::surface_interior
            inside = True
            for d in range(3):
                if not (x[i, d] >= lo[d] and x[i, d] <= hi[d]):
                    inside = False
            if inside:
                for face in range(6):
                    if not closed[face]:
                        continue
                    d = face // 2
                    upper = face % 2 == 1
                    delta = hi[d] - x[i, d] if upper else x[i, d] - lo[d]
                    if delta < cutoff:
                        idx[m] = i
                        r[m] = delta
                        dl[m, 0] = 0.0
                        dl[m, 1] = 0.0
                        dl[m, 2] = 0.0
                        dl[m, d] = -delta if upper else delta
                        m += 1
    return idx[:m], r[:m], dl[:m]
