"""The bpm/spring bond (LAMMPS BPM package): reference length, break test, spring, volume term, damping,
smoothing; its energy; and the bpm/spring pair force (:func:`bpm_spring_pairs`).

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

The bond energy is :func:`bpm_spring_energy`'s (computed only when a thermo value needs it).
Lengths, velocities and forces in the deck's units; ``k`` is force/length (force with normalize),
``av`` force/length, ``gamma`` force/velocity, ``ecrit`` dimensionless, volumes length^dim.

Speed (docs/performance.md, "bpm/spring"): the rows are addressed in flat arrays with unsigned
indices (no negative-index wrap-around per access), and the force on ``a`` is kept in registers over
the run of consecutive bonds that share it (the table is sorted by tag1) and stored once; each
addition is the same as adding to ``f[a]`` directly, in the same order, so the result is bitwise
that of the plain loop.  The break test divides only for bonds near their critical strain
(:data:`SURELY_BELOW`), with the same decision.  The style's switches are constants of the compiled
variant (:func:`spring_bonds_for`).
"""

import math

import numba
import numpy as np

from .jit import kernel, lazy_kernel, uidx, variants

R0_UNSET = 1e-10   # r0 below this (or NaN) means "not stored yet" (LAMMPS's EPSILON)
# |r - r0| <= (ecrit r0) SURELY_BELOW, both products rounded (2^-53 each, far inside the 2^-50 margin),
# implies |r - r0| / r0 < ecrit exactly, so the rounded quotient is <= ecrit and the bond does not break:
# the division of the break test is needed only above this bound, and the decision stays bitwise LAMMPS's
SURELY_BELOW = 1.0 - 2.0 ** -50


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

    The switches (``smooth``, ``normalize``, ``breakable``, ``volume``, ``dim``, and whether ``owns``
    holds every type) select a compiled variant (:func:`spring_bonds_for`); a caller that calls every
    step keeps the variant instead of calling this.
    """
    owns_all = bool(np.all(owns[1:] == 1))
    run = spring_bonds_for(int(smooth), int(normalize), int(breakable), int(volume), int(dim), owns_all)
    run(x, v, f, i1, i2, btype, r0, fbond, nb, owns, k, ecrit, gamma, av, vol, vol0, dvol0, int(store_all), events,
        broken_type, counts)


@variants
def spring_bonds_for(smooth, normalize, breakable, volume, dim, owns_all):
    """:func:`bpm_spring_bonds` with its switches compile-time constants (``owns_all``: every bond type
    belongs to this style, so ``owns`` is not read): 4-8% faster on the perf_bpm lattice than the
    switches tested per bond, the same bits (docs/performance.md)."""
    @lazy_kernel
    def run(x, v, f, i1, i2, btype, r0, fbond, nb, owns, k, ecrit, gamma, av, vol, vol0, dvol0, store_all, events,
            broken_type, counts):
        _spring_bonds_body(smooth, normalize, breakable, volume, dim, owns_all, x, v, f, i1, i2, btype, r0, fbond,
                           nb, owns, k, ecrit, gamma, av, vol, vol0, dvol0, store_all, events, broken_type, counts)
    return run


@numba.njit(inline="always", fastmath=False)
def _spring_bonds_body(smooth, normalize, breakable, volume, dim, owns_all, x, v, f, i1, i2, btype, r0, fbond, nb,
                       owns, k, ecrit, gamma, av, vol, vol0, dvol0, store_all, events, broken_type, counts):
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
        ut = uidx(t)
        if not owns_all:
            if owns[ut] == 0:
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
        if store_all or not rr0 >= R0_UNSET:      # below R0_UNSET or NaN: not stored yet
            r0[n] = r
            rr0 = r
        ec = ecrit[ut]
        dr = r - rr0
        # LAMMPS's test |(r - r0) / r0| > ecrit, without the division for the bonds surely below it
        if breakable and abs(dr) > (ec * rr0) * SURELY_BELOW and abs(dr / rr0) > ec:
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
            fb = -k[ut] * (dr / rr0)
        else:
            fb = k[ut] * (rr0 - r)
        if volume:
            fb += av[ut] * (((vol[ia] + vol[ib]) / (vol0[ia] + vol0[ib])) ** invdim - 1.0 - dr / rr0)
        delvx = V[a] - V[b]
        delvy = V[a + one] - V[b + one]
        delvz = V[a + two] - V[b + two]
        dot = delx * delvx + dely * delvy + delz * delvz
        fb -= gamma[ut] * dot * rinv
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


@kernel("void(float64[:, ::1], float64[:, ::1], float64[:, ::1], int32[::1], int64, int64[::1], int32[::1], "
        "float64[::1], int64, int64, float64[::1], float64[::1], float64[::1], float64[::1], float64[::1], "
        "float64[::1])")
def bpm_spring_pairs(x, v, f, atype, nlocal, start, nbr, weight, use_weight, ntypes, k, ka, cut, cutsq, gamma,
                     tally):
    """``pair_style bpm/spring`` over the half list (start, nbr) of the owned rows (rank-local; forces
    on ghost rows are left for the reverse fold).

    For a pair closer than its cutoff ``rc`` (``d = x[i] - x[j]``, ``dr = r - rc``), in LAMMPS's
    operation order (``PairBPMSpring::compute``)::

        F = -k dr  [- ka dr^3]                         E = k dr^2 / 2  [+ ka dr^4 / 4]
        F = F - gamma (d . dv) (1 - (r^2/rc^2)^4) / r
        F = F w / r,  f[i] += F d,  f[j] -= F d          E = E w

    ``w`` is the entry's special-bond weight ``weight[kk]`` with ``use_weight`` 1 (entries of weight 0,
    the bonded pairs, are skipped as LAMMPS skips them), else 1.  ``ka`` is 0 without ``anharmonic``.
    Per-type-pair tables are flattened ``[ti * (ntypes+1) + tj]``: ``k`` force/length, ``ka``
    force/length^3, ``cut`` and ``cutsq`` length and length^2, ``gamma`` force/velocity.  ``tally``
    (7,) accumulates [energy, virial xx, yy, zz, xy, xz, yz] (energy units).
    """
    nt = ntypes + 1
    eng = 0.0
    vxx = 0.0
    vyy = 0.0
    vzz = 0.0
    vxy = 0.0
    vxz = 0.0
    vyz = 0.0
    for i in range(nlocal):
        xi0 = x[i, 0]
        xi1 = x[i, 1]
        xi2 = x[i, 2]
        vi0 = v[i, 0]
        vi1 = v[i, 1]
        vi2 = v[i, 2]
        ti = atype[i] * nt
        fi0 = f[i, 0]
        fi1 = f[i, 1]
        fi2 = f[i, 2]
        for kk in range(start[i], start[i + 1]):
            uk = uidx(kk)
            w = weight[uk] if use_weight else 1.0
            if w == 0.0:
                continue
            uj = uidx(nbr[uk])
            delx = xi0 - x[uj, 0]
            dely = xi1 - x[uj, 1]
            delz = xi2 - x[uj, 2]
            rsq = delx * delx + dely * dely + delz * delz
            t = uidx(ti + atype[uj])
            if rsq >= cutsq[t]:
                continue
            r = math.sqrt(rsq)
            rinv = 1.0 / r
            dr = r - cut[t]
            fpair = -k[t] * dr
            evdwl = -0.5 * fpair * dr
            if ka[t] != 0.0:
                fa = -ka[t] * dr * dr * dr
                fpair += fa
                evdwl += -0.25 * fa * dr
            smooth = rsq / cutsq[t]
            smooth *= smooth
            smooth *= smooth
            smooth = 1.0 - smooth
            dot = delx * (vi0 - v[uj, 0]) + dely * (vi1 - v[uj, 1]) + delz * (vi2 - v[uj, 2])
            fpair -= gamma[t] * dot * smooth * rinv
            fpair *= w * rinv
            fi0 += delx * fpair
            fi1 += dely * fpair
            fi2 += delz * fpair
            f[uj, 0] -= delx * fpair
            f[uj, 1] -= dely * fpair
            f[uj, 2] -= delz * fpair
            eng += evdwl * w
            vxx += delx * delx * fpair
            vyy += dely * dely * fpair
            vzz += delz * delz * fpair
            vxy += delx * dely * fpair
            vxz += delx * delz * fpair
            vyz += dely * delz * fpair
        f[i, 0] = fi0
        f[i, 1] = fi1
        f[i, 2] = fi2
    tally[0] += eng
    tally[1] += vxx
    tally[2] += vyy
    tally[3] += vzz
    tally[4] += vxy
    tally[5] += vxz
    tally[6] += vyz


@kernel("float64(float64[:, ::1], int64[::1], int64[::1], int32[::1], float64[::1], int64, int8[::1], "
        "float64[::1], int64)")
def bpm_spring_energy(x, i1, i2, btype, r0, nb, owns, k, normalize):
    """Energy of the live bonds of this style in [0, nb) (rank-local; energy units):
    ``k (r - r0)^2 / 2``, or ``k e^2 r0 / 2`` with ``normalize`` (``e = (r - r0) / r0``), without the
    smoothing, volume and damping terms: what LAMMPS 22Jul2025u4 tallies as E_bond (measured on its
    binary, tests/data/lammps_bpm_examples/README.md; the sources in the search index tally 0)."""
    eng = 0.0
    for n in range(nb):
        t = btype[n]
        if t <= 0 or owns[t] == 0:
            continue
        a = i1[n]
        b = i2[n]
        delx = x[a, 0] - x[b, 0]
        dely = x[a, 1] - x[b, 1]
        delz = x[a, 2] - x[b, 2]
        r = math.sqrt(delx * delx + dely * dely + delz * delz)
        rr0 = r0[n]
        dr = r - rr0
        if normalize:
            e = dr / rr0
            eng += 0.5 * k[t] * e * e * rr0
        else:
            eng += 0.5 * k[t] * dr * dr
    return eng
