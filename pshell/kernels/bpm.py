"""The bpm/spring bond (LAMMPS BPM package): reference length, break test, spring, volume term, damping,
smoothing.

One call processes every bond of this rank in table order.  For a bond between rows ``a`` (tag1, the
lower tag, owned) and ``b`` (nearest copy of tag2): ``d = x[a] - x[b]``, ``r = |d|``,
``dv = v[a] - v[b]``, strain ``e = (r - r0) / r0``.  A bond whose ``r0`` is below 1e-10 (made after
the reference lengths were stored) first takes ``r0 = r`` (LAMMPS's ``store_bond``).

* ``|e| > ecrit`` with breaking on: the bond breaks (``btype = 0``, no force); with ``break no`` it
  keeps acting at any strain, as in LAMMPS;
* otherwise, in LAMMPS's operation order (``BondBPMSpring::compute``)::

      F = k (r0 - r)            (or  -k e  with normalize)
      F = F + av ((V / V0)^(1/dim) - 1 - e)               (with volume/factor)
      F = (F - gamma (d . dv) / r) / r
      F = F (1 - s^8),  s = (r - r0) / (r0 ecrit)      (with smooth; s^8 as s^2 -> s^4 -> s^8)
      f[a] += F d,  f[b] -= F d

  where ``V = vol[a] + vol[b]`` and ``V0 = vol0[a] + vol0[b]``, ``vol[i]`` being the sum of ``r^dim``
  over the bonds of particle i now (:func:`bpm_bond_volumes`) and ``vol0[i]`` the same sum when the
  reference lengths were stored, corrected as bonds are added (``+ r^dim`` at their first call) or
  break (``- r0^dim``).

No energy (LAMMPS tallies 0).  Lengths, velocities and forces in the deck's units; ``k`` is
force/length (force with normalize), ``av`` force/length, ``gamma`` force/velocity, ``ecrit``
dimensionless, volumes length^dim.

Speed (docs/performance.md, "bpm/spring"): the rows are addressed in flat arrays with unsigned
indices (no negative-index wrap-around per access), and the force on ``a`` is kept in registers over
the run of consecutive bonds that share it (the table is sorted by tag1) and stored once; each
addition is the same as adding to ``f[a]`` directly, in the same order, so the result is bitwise
that of the plain loop.  The break test divides only for bonds near their critical strain
(:data:`SURELY_BELOW`), with the same decision.
"""

import math

import numpy as np

from .jit import kernel

R0_UNSET = 1e-10   # r0 below this (or NaN) means "not stored yet" (LAMMPS's EPSILON)
# |r - r0| <= (ecrit r0) SURELY_BELOW, both products rounded (2^-53 each, far inside the 2^-50 margin),
# implies |r - r0| / r0 < ecrit exactly, so the rounded quotient is <= ecrit and the bond does not break:
# the division of the break test is needed only above this bound, and the decision stays bitwise LAMMPS's
SURELY_BELOW = 1.0 - 2.0 ** -50


@kernel("int64(float64[:, ::1], float64[:, ::1], float64[:, ::1], int64[::1], int64[::1], int32[::1], "
        "float64[::1], float64[::1], int64, int8[::1], float64[::1], float64[::1], float64[::1], float64[::1], "
        "float64[::1], float64[::1], float64[::1], int64, int64, int64, int64, int64, int64, "
        "int64[::1], int32[::1], int64[::1])")
def bpm_spring_bonds(x, v, f, i1, i2, btype, r0, fbond, nb, owns, k, ecrit, gamma, av, vol, vol0, dvol0,
                     smooth, normalize, breakable, volume, dim, store_all, events, broken_type, counts):
    """Process the bonds in [0, nb) whose type ``t`` has ``owns[t] == 1`` (rank-local).

    ``store_all`` 1 sets ``r0 = r`` for every such bond first (the first force call of the first run,
    LAMMPS's ``store_data``).  Writes ``fbond[n]`` = F r, the scalar force along d / r on tag1 (force;
    positive = repulsive; the column rheo/shell fills the same way).  ``events[j]`` receives the
    table index of the j-th broken bond, ``broken_type[j]`` its type before the break.  With
    ``volume`` 1, ``vol``/``vol0`` (owned and ghost rows, length^dim) enter the force and a break
    subtracts ``r0^dim`` from ``dvol0`` at both ends (ghost rows included: the caller folds them back);
    without it those three arrays are not read (any length).  ``counts`` = [n broken, n coincident
    (r = 0), first such bond].  Every bond processed must have resolved rows ``i1``, ``i2`` (>= 0).
    Returns 0.
    """
    X = x.reshape(-1)
    V = v.reshape(-1)
    F = f.reshape(-1)
    one = np.uint64(1)
    two = np.uint64(2)
    three = np.uint64(3)
    invdim = 1.0 / dim
    nbroken = 0
    ncoincident = 0
    first_coincident = -1
    cur = np.uint64(0)        # flat offset of the row whose force is held in fax, fay, faz
    held = False
    fax = 0.0
    fay = 0.0
    faz = 0.0
    for n in range(nb):
        t = btype[n]
        if t <= 0:
            fbond[n] = 0.0
            continue
        if owns[t] == 0:
            continue
        ia = i1[n]
        ib = i2[n]
        a = three * np.uint64(ia)
        b = three * np.uint64(ib)
        if not held or a != cur:
            if held:
                F[cur] = fax
                F[cur + one] = fay
                F[cur + two] = faz
            cur = a
            held = True
            fax = F[a]
            fay = F[a + one]
            faz = F[a + two]
        delx = X[a] - X[b]
        dely = X[a + one] - X[b + one]
        delz = X[a + two] - X[b + two]
        rsq = delx * delx + dely * dely + delz * delz
        r = math.sqrt(rsq)
        rr0 = r0[n]
        if store_all or rr0 < R0_UNSET or math.isnan(rr0):
            r0[n] = r
            rr0 = r
        ec = ecrit[t]
        dr = r - rr0
        # LAMMPS's test |(r - r0) / r0| > ecrit, without the division for the bonds surely below it
        broken = False
        if breakable and abs(dr) > (ec * rr0) * SURELY_BELOW:
            broken = abs(dr / rr0) > ec
        if broken:
            fbond[n] = 0.0
            broken_type[nbroken] = t
            btype[n] = 0
            events[nbroken] = n
            nbroken += 1
            if volume:
                vt = rr0 * rr0
                if dim == 3:
                    vt *= rr0
                dvol0[ia] -= vt
                dvol0[ib] -= vt
            continue
        if r == 0.0:
            fbond[n] = 0.0
            if ncoincident == 0:
                first_coincident = n
            ncoincident += 1
            continue
        rinv = 1.0 / r
        if normalize:
            fb = -k[t] * (dr / rr0)
        else:
            fb = k[t] * (rr0 - r)
        if volume:
            fb += av[t] * (((vol[ia] + vol[ib]) / (vol0[ia] + vol0[ib])) ** invdim - 1.0 - dr / rr0)
        delvx = V[a] - V[b]
        delvy = V[a + one] - V[b + one]
        delvz = V[a + two] - V[b + two]
        dot = delx * delvx + dely * delvy + delz * delvz
        fb -= gamma[t] * dot * rinv
        fb *= rinv
        if smooth:
            s = dr / (rr0 * ec)
            s *= s
            s *= s
            s *= s
            fb *= 1 - s
        fbond[n] = fb * r
        fax += delx * fb
        fay += dely * fb
        faz += delz * fb
        F[b] -= delx * fb
        F[b + one] -= dely * fb
        F[b + two] -= delz * fb
    if held:
        F[cur] = fax
        F[cur + one] = fay
        F[cur + two] = faz
    counts[0] = nbroken
    counts[1] = ncoincident
    counts[2] = first_coincident
    return 0


@kernel("void(float64[:, ::1], int64[::1], int64[::1], int32[::1], float64[::1], int64, int8[::1], int64, "
        "int64, float64[::1], float64[::1])")
def bpm_bond_volumes(x, i1, i2, btype, r0, nb, owns, dim, store_all, vol, dvol0):
    """Add ``r^dim`` (``rsq * sqrt(rsq)`` in 3D, ``rsq`` in 2D: LAMMPS's ``calculate_vol``) of every live
    bond of this style in [0, nb) to ``vol`` at both ends (owned and ghost rows; rank-local, the
    caller folds the ghosts back), and, for a bond whose ``r0`` is not stored yet (made since the
    last call; not with ``store_all``), the same to ``dvol0`` (length^dim)."""
    for n in range(nb):
        t = btype[n]
        if t <= 0 or owns[t] == 0:
            continue
        a = i1[n]
        b = i2[n]
        delx = x[a, 0] - x[b, 0]
        dely = x[a, 1] - x[b, 1]
        delz = x[a, 2] - x[b, 2]
        rsq = delx * delx + dely * dely + delz * delz
        vt = rsq
        if dim == 3:
            vt *= math.sqrt(rsq)
        vol[a] += vt
        vol[b] += vt
        rr0 = r0[n]
        if not store_all and (rr0 < R0_UNSET or math.isnan(rr0)):
            dvol0[a] += vt
            dvol0[b] += vt
