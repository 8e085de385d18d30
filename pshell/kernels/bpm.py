"""The bpm/spring bond (LAMMPS BPM package): reference length, break test, spring, damping, smoothing.

One call processes every bond of this rank in table order.  For a bond between rows ``a`` (tag1, the
lower tag, owned) and ``b`` (nearest copy of tag2): ``d = x[a] - x[b]``, ``r = |d|``,
``dv = v[a] - v[b]``, strain ``e = (r - r0) / r0``.  A bond whose ``r0`` is below 1e-10 (made after
the reference lengths were stored) first takes ``r0 = r`` (LAMMPS's ``store_bond``).

* ``|e| > ecrit``: the bond breaks (``btype = 0``, no force) when breaking is on, else it is reported;
* otherwise, in LAMMPS's operation order (``BondBPMSpring::compute``)::

      F = k (r0 - r)            (or  -k e  with normalize)
      F = (F - gamma (d . dv) / r) / r
      F = F (1 - s^8),  s = (r - r0) / (r0 ecrit)      (with smooth; s^8 as s^2 -> s^4 -> s^8)
      f[a] += F d,  f[b] -= F d

No energy (LAMMPS tallies 0).  Lengths, velocities and forces in the deck's units; ``k`` is
force/length (force with normalize), ``gamma`` force/velocity, ``ecrit`` dimensionless.
"""

import math

from .jit import kernel

R0_UNSET = 1e-10   # r0 below this (or NaN) means "not stored yet" (LAMMPS's EPSILON)


@kernel("int64(float64[:, ::1], float64[:, ::1], float64[:, ::1], int64[::1], int64[::1], int32[::1], "
        "float64[::1], float64[::1], int64, int8[::1], float64[::1], float64[::1], float64[::1], int64, int64, "
        "int64, int64, int64[::1], int32[::1], int64[::1])")
def bpm_spring_bonds(x, v, f, i1, i2, btype, r0, fbond, nb, owns, k, ecrit, gamma, smooth, normalize,
                     breakable, store_all, events, broken_type, counts):
    """Process the bonds in [0, nb) whose type ``t`` has ``owns[t] == 1`` (rank-local).

    ``store_all`` 1 sets ``r0 = r`` for every such bond first (the first force call of the first run,
    LAMMPS's ``store_data``).  Writes ``fbond[n]`` = F r, the scalar force along d / r on tag1 (force;
    positive = repulsive; the column rheo/shell fills the same way).  ``events[j]`` receives the
    table index of the j-th broken bond, ``broken_type[j]`` its type before the break.  ``counts`` =
    [n broken, n over ecrit with breaking off, first such bond, n coincident (r = 0), first such bond].
    Returns 0.
    """
    nbroken = 0
    nover = 0
    first_over = -1
    ncoincident = 0
    first_coincident = -1
    for n in range(nb):
        t = btype[n]
        if t <= 0:
            fbond[n] = 0.0
            continue
        if owns[t] == 0:
            continue
        a = i1[n]
        b = i2[n]
        delx = x[a, 0] - x[b, 0]
        dely = x[a, 1] - x[b, 1]
        delz = x[a, 2] - x[b, 2]
        rsq = delx * delx + dely * dely + delz * delz
        r = math.sqrt(rsq)
        fbond[n] = 0.0
        rr0 = r0[n]
        if store_all or rr0 < R0_UNSET or math.isnan(rr0):
            r0[n] = r
            rr0 = r
        ec = ecrit[t]
        e = (r - rr0) / rr0
        if abs(e) > ec:
            if breakable:
                broken_type[nbroken] = t
                btype[n] = 0
                events[nbroken] = n
                nbroken += 1
            else:
                if nover == 0:
                    first_over = n
                nover += 1
            continue
        if r == 0.0:
            if ncoincident == 0:
                first_coincident = n
            ncoincident += 1
            continue
        rinv = 1.0 / r
        if normalize:
            fb = -k[t] * e
        else:
            fb = k[t] * (rr0 - r)
        delvx = v[a, 0] - v[b, 0]
        delvy = v[a, 1] - v[b, 1]
        delvz = v[a, 2] - v[b, 2]
        dot = delx * delvx + dely * delvy + delz * delvz
        fb -= gamma[t] * dot * rinv
        fb *= rinv
        if smooth:
            s = (r - rr0) / (rr0 * ec)
            s *= s
            s *= s
            s *= s
            fb *= 1 - s
        fbond[n] = fb * r
        f[a, 0] += delx * fb
        f[a, 1] += dely * fb
        f[a, 2] += delz * fb
        f[b, 0] -= delx * fb
        f[b, 1] -= dely * fb
        f[b, 2] -= delz * fb
    counts[0] = nbroken
    counts[1] = nover
    counts[2] = first_over
    counts[3] = ncoincident
    counts[4] = first_coincident
    return 0
