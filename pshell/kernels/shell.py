"""The rheo/shell bond: formation timer, pending-bond deletion, break test, force and damping.

One call processes every bond of this rank in table order.  For a bond between rows ``a`` (tag1,
owned) and ``b`` (nearest copy of tag2): ``d = x[a] - x[b]``, ``r = |d|``, ``dv = v[a] - v[b]``.

Pending bond (``enabled == 0``), in a timestep (``tick``): deleted (``btype = -1``) if ``r > cut``
or a fluid end (RHEO ``status`` phase bits 0) has ``rsurface > rsurf``, where ``cut[type]`` and
``rsurf[type]`` come from the ``fix rheo/oxidation`` that makes bonds of that type (-1: no such fix, no test),
or, with ``solid_delete`` (``bond_style rheo/shell ... solid/pending delete``, LAMMPS's behaviour), if an
end is solid (phase bits not 0) -- then also in the force evaluation at the start of a run, as LAMMPS
deletes such a bond at every bond compute, set-up included; otherwise
``timer += dt`` and, once ``timer >= tform`` (within 1e-6 dt, so ten ticks of 0.1 reach 1.0),
enabled with ``r0 = r``, its force applied in the same step.

Enabled bond: broken if ``|r - r0| / r0 > eps_c`` (``btype = 0``, no force), else

    F = 2 k (-dr + dr^3 / (r0^2 eps_c^2)) - gamma (d . dv) / r      (law soften; dr = r - r0)
    F = 2 k (-dr - dr^3 / (r0^2 eps_c^2)) - gamma (d . dv) / r      (law stiffen)

with F > 0 repulsive, ``f[a] += F d / r`` and ``f[b] -= F d / r``: the operation order of LAMMPS's
``BondRHEOShell::compute``.  Outside a timestep (``tick == 0``, the force evaluation at the start of a
run) nothing changes state: pending bonds are skipped and an enabled bond beyond its break strain
applies no force (it breaks in the first step).
"""

import math

import numpy as np

from ..state.status import PHASECHECK
from .jit import kernel, uidx

TIMER_TOLERANCE = 1e-6  # fraction of dt by which the timer may fall short of t/form and still enable


@kernel("int64(float64[:, ::1], float64[:, ::1], float64[:, ::1], int32[::1], float64[::1], "
        "int64[::1], int64[::1], int32[::1], float64[::1], float64[::1], int8[::1], float64[::1], "
        "int64, int8[::1], float64[::1], float64[::1], float64[::1], float64, float64, int64, int64, float64[::1], "
        "float64[::1], int64, int64[::1], int32[::1], int64[::1])")
def shell_bonds(x, v, f, status, rsurface, i1, i2, btype, r0, timer, enabled, fbond,
                nb, owns, k, ecrit, gamma, dt, tform, tick, law, cut, rsurf, solid_delete,
                events, broken_type, counts):
    """Process the bonds in [0, nb) whose type ``t`` has ``owns[t] == 1`` (the others belong to
    another sub-style of ``bond_style hybrid`` and are left untouched).  Writes ``fbond`` (scalar
    F) per bond.  ``status`` may be empty (an atom style without phases: no end is solid);
    ``rsurface`` is read only for types with ``rsurf[t] >= 0``.

    ``events`` (>= 2 nb) receives bond indices: broken ones from the front, newly enabled ones from
    the back; ``broken_type[j]`` is the type the j-th broken bond had before it became 0 (the
    broken-bond record needs it).  ``counts`` = [n broken, n enabled, n deleted, n coincident, first coincident bond]: a
    bond whose atoms coincide (r = 0) when it would enable, or while enabled, applies no force and
    is reported (the caller stops the run: the direction of the force is undefined).  The virial is
    left to :func:`bond_virial`, called only when a pressure is asked for.  Returns 0.
    """
    nbroken = 0
    nenabled = 0
    ndeleted = 0
    ncoincident = 0
    first_coincident = -1
    cap = events.shape[0]
    phases = status.shape[0] > 0
    for n in range(nb):
        t = btype[n]
        if t <= 0:
            fbond[n] = 0.0
            continue
        ut = uidx(t)
        if owns[ut] == 0:
            continue
        a = uidx(i1[n])
        b = uidx(i2[n])
        delx = x[a, 0] - x[b, 0]
        dely = x[a, 1] - x[b, 1]
        delz = x[a, 2] - x[b, 2]
        rsq = delx * delx + dely * dely + delz * delz
        r = math.sqrt(rsq)
        fbond[n] = 0.0
        rr0 = r0[n]
        if enabled[n] == 0:
            solid_end = solid_delete != 0 and phases and (
                (status[a] & PHASECHECK) != 0 or (status[b] & PHASECHECK) != 0)
            if tick == 0 and not solid_end:
                continue
            ct = cut[ut]
            rs = rsurf[ut]
            if solid_end or (ct >= 0.0 and r > ct) or (rs >= 0.0 and (
                    ((status[a] & PHASECHECK) == 0 and rsurface[a] > rs)
                    or ((status[b] & PHASECHECK) == 0 and rsurface[b] > rs))):
                btype[n] = -1
                ndeleted += 1
                continue
            timer[n] += dt
            if timer[n] < tform - TIMER_TOLERANCE * dt:
                continue
            if r == 0.0:
                if ncoincident == 0:
                    first_coincident = n
                ncoincident += 1
                continue
            enabled[n] = 1
            r0[n] = r
            rr0 = r
            nenabled += 1
            events[cap - nenabled] = n
        if r == 0.0:
            if ncoincident == 0:
                first_coincident = n
            ncoincident += 1
            continue
        ec = ecrit[ut]
        e = (r - rr0) / rr0
        if abs(e) > ec:
            if tick:
                broken_type[nbroken] = t
                btype[n] = 0
                events[nbroken] = n
                nbroken += 1
            continue
        rinv = 1.0 / r
        dr = r - rr0
        if law == 0:
            fb = 2 * k[ut] * (-dr + dr * dr * dr / (rr0 * rr0 * ec * ec))
        else:
            fb = 2 * k[ut] * (-dr - dr * dr * dr / (rr0 * rr0 * ec * ec))
        delvx = v[a, 0] - v[b, 0]
        delvy = v[a, 1] - v[b, 1]
        delvz = v[a, 2] - v[b, 2]
        dot = delx * delvx + dely * delvy + delz * delvz
        fb -= gamma[ut] * dot * rinv
        fbond[n] = fb
        fb *= rinv
        f[a, 0] += delx * fb
        f[a, 1] += dely * fb
        f[a, 2] += delz * fb
        f[b, 0] -= delx * fb
        f[b, 1] -= dely * fb
        f[b, 2] -= delz * fb
    counts[0] = nbroken
    counts[1] = nenabled
    counts[2] = ndeleted
    counts[3] = ncoincident
    counts[4] = first_coincident
    return 0


@kernel("void(float64[:, ::1], int64[::1], int64[::1], float64[::1], int64, float64[::1])")
def bond_virial(x, i1, i2, fbond, nb, tally):
    """Add the virial of the forces :func:`shell_bonds` applied to ``tally`` [1:7] (xx yy zz xy xz yz).

    Valid while the positions and the bond table are those of that force call (rows deleted or
    appended since carry no force): the products are formed from the same numbers in the same
    order as inside the force loop, so the result is bitwise what an inline tally gives.  Kept out
    of the force loop because it costs a quarter of it and is needed only when a pressure is printed.
    """
    vxx = 0.0
    vyy = 0.0
    vzz = 0.0
    vxy = 0.0
    vxz = 0.0
    vyz = 0.0
    for n in range(nb):
        fb = fbond[n]
        if fb == 0.0:
            continue
        a = i1[n]
        b = i2[n]
        delx = x[a, 0] - x[b, 0]
        dely = x[a, 1] - x[b, 1]
        delz = x[a, 2] - x[b, 2]
        r = math.sqrt(delx * delx + dely * dely + delz * delz)
        fb *= 1.0 / r
        vxx += delx * delx * fb
        vyy += dely * dely * fb
        vzz += delz * delz * fb
        vxy += delx * dely * fb
        vxz += delx * delz * fb
        vyz += dely * delz * fb
    tally[1] += vxx
    tally[2] += vyy
    tally[3] += vzz
    tally[4] += vxy
    tally[5] += vxz
    tally[6] += vyz


@kernel("int64(float64[:, ::1], int64[::1], int64[::1], int32[::1], float64[::1], int64, int64[::1], "
        "int32[::1], int64[::1], int64[::1], int32[::1], int64, int64, float64, float64, int64, "
        "int64[::1], int64[::1])")
def oxidation_candidates(x, tag, mask, status, rsurface, nlocal, start, nbr,
                         bond_i1, bond_tag2, bond_type, nb, groupbit, cut, rsurf, btype,
                         out_a, out_b):
    """Pairs that ``fix rheo/oxidation`` bonds this step (SPEC 5), in neighbour-list order.

    A pair qualifies if both ends are in the group, ``r <= cut``, it is not solid-solid, every fluid end
    has ``rsurface <= rsurf``, and the lower-tag end has no bond of type ``btype`` to the other yet.
    Writes (lower-tag row, other row) to ``out_a``/``out_b``; returns the count (may exceed their length:
    then the caller grows them and calls again).
    """
    # bonds by owner row (CSR over i1), to test "already bonded"
    head = np.zeros(nlocal + 1, dtype=np.int64)
    for n in range(nb):
        if bond_i1[n] >= 0:
            head[bond_i1[n] + 1] += 1
    for i in range(nlocal):
        head[i + 1] += head[i]
    fill = head[:nlocal].copy()
    members = np.zeros(max(head[nlocal], 1), dtype=np.int64)
    for n in range(nb):
        a = bond_i1[n]
        if a >= 0:
            members[fill[a]] = n
            fill[a] += 1
    cutsq = cut * cut
    cap = out_a.shape[0]
    m = 0
    for i in range(nlocal):
        if not (mask[i] & groupbit):
            continue
        fluid_i = (status[i] & PHASECHECK) == 0
        if fluid_i and rsurface[i] > rsurf:
            continue
        for kk in range(start[i], start[i + 1]):
            uk = uidx(kk)
            j = nbr[uk]
            uj = uidx(j)
            # the phase first: from a solid row (most of them in a solid body) most partners are solid
            fluid_j = (status[uj] & PHASECHECK) == 0
            if not fluid_i and not fluid_j:
                continue
            if not (mask[uj] & groupbit):
                continue
            if fluid_j and rsurface[uj] > rsurf:
                continue
            if tag[i] == tag[uj]:
                continue
            d0 = x[i, 0] - x[uj, 0]
            d1 = x[i, 1] - x[uj, 1]
            d2 = x[i, 2] - x[uj, 2]
            if d0 * d0 + d1 * d1 + d2 * d2 > cutsq:
                continue
            if tag[i] < tag[uj]:
                a = i
                b = j
            else:
                a = j
                b = i
            tb = tag[b]
            have = False
            for q in range(head[a], head[a + 1]):
                n = members[q]
                if bond_type[n] == btype and bond_tag2[n] == tb:
                    have = True
                    break
            if have:
                continue
            if m < cap:
                out_a[m] = a
                out_b[m] = b
            m += 1
    return m


@kernel("int64(float64[:, ::1], int64[::1], int64[::1], int64, int64[::1], int32[::1], int64, int64, "
        "float64, float64, int64[::1], int64[::1])")
def pairs_in_shell(x, tag, mask, nlocal, start, nbr, bit1, bit2, rmin, rmax, out_a, out_b):
    """Pairs for ``create_bonds many``: one end in group 1 and the other in group 2, with
    rmin <= r <= rmax (inclusive, as LAMMPS).  Output as in :func:`oxidation_candidates`."""
    rminsq = rmin * rmin
    rmaxsq = rmax * rmax
    cap = out_a.shape[0]
    m = 0
    for i in range(nlocal):
        for kk in range(start[i], start[i + 1]):
            j = nbr[kk]
            if tag[i] == tag[j]:
                continue
            if not ((mask[i] & bit1 and mask[j] & bit2) or (mask[i] & bit2 and mask[j] & bit1)):
                continue
            d0 = x[i, 0] - x[j, 0]
            d1 = x[i, 1] - x[j, 1]
            d2 = x[i, 2] - x[j, 2]
            rsq = d0 * d0 + d1 * d1 + d2 * d2
            if rsq < rminsq or rsq > rmaxsq:
                continue
            if m < cap:
                if tag[i] < tag[j]:
                    out_a[m] = i
                    out_b[m] = j
                else:
                    out_a[m] = j
                    out_b[m] = i
            m += 1
    return m


@kernel("void(float64[::1], int64[::1], int64[::1], int32[::1], int64, int32)")
def bond_ends(held, i1, i2, btype, n, only_type):
    """held[row] = 1 for both ends (owned or ghost rows) of the live bonds [0, n) of type
    ``only_type`` (0: every type), 0 for the other rows of ``held`` (rank-local)."""
    held[:] = 0.0
    for k in range(n):
        t = btype[k]
        if t <= 0 or (only_type and t != only_type):
            continue
        held[i1[k]] = 1.0
        if i2[k] >= 0:
            held[i2[k]] = 1.0


@kernel("void(int32[::1], float64[::1], int64, int32)")
def set_bits_where(status, flag, n, bits):
    """status[i] |= bits for rows [0, n) with flag[i] > 0."""
    for i in range(n):
        if flag[i] > 0.0:
            status[i] |= bits
