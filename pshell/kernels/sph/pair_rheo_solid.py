"""``pair_style rheo/solid`` (RHEO_SPEC 3.8): a repulsive, damped contact between two SOLID particles.

``pair_coeff I J k sigma gamma``: for ``r < sigma`` (sigma is the cutoff)
``fpair = [k (sigma - r) - gamma (dx . dv) s(r) / r] factor_lj / r`` with the smoothing
``s = 1 - (r^2/sigma^2)^4``, ``f_i += dx fpair``, ``f_j -= dx fpair``; ``dx = x_i - x_j``,
``dv = v_i - v_j``.  Only pairs whose ends both have the SOLID status bit count, and pairs whose
special lj weight is 0 are skipped (P14).  No energy.  Mixing (:func:`mix`): k and gamma geometric,
sigma arithmetic.  :func:`single` returns the same fpair as the force kernel (P6; LAMMPS's single()
squares the smoothing once only).

Units: k force/length, sigma length, gamma force time/length^2 (a damping per unit length), forces in
force units.  Per-type-pair tables are flattened ``[ti * (ntypes+1) + tj]`` like :mod:`pshell.kernels.pair`.
"""

import math

import numba
import numpy as np

from ...state.status import SOLID
from ..jit import kernel, lazy_kernel, uidx, variants
from .pairs import add_virial


def mix(k_i, sigma_i, gamma_i, k_j, sigma_j, gamma_j):
    """(k, sigma, gamma) of a type pair from the two types' own coefficients (pair_coeff I I, J J)."""
    return math.sqrt(k_i * k_j), 0.5 * (sigma_i + sigma_j), math.sqrt(gamma_i * gamma_j)


def tables(coeffs, ntypes):
    """Flattened (k, cutsq, cut, gamma) tables from ``coeffs[(i, j)] = (k, sigma, gamma)`` given for
    i <= j; pairs not given are mixed from (i, i) and (j, j).  Raises KeyError naming a missing pair
    whose mixing inputs are absent (the pair style turns it into a DeckError)."""
    nt = ntypes + 1
    k = np.zeros(nt * nt)
    cut = np.zeros(nt * nt)
    gamma = np.zeros(nt * nt)
    for i in range(1, nt):
        for j in range(i, nt):
            if (i, j) in coeffs:
                c = coeffs[(i, j)]
            else:
                if (i, i) not in coeffs or (j, j) not in coeffs:
                    raise KeyError((i, j))
                c = mix(*coeffs[(i, i)], *coeffs[(j, j)])
            for a, b in ((i, j), (j, i)):
                k[a * nt + b], cut[a * nt + b], gamma[a * nt + b] = c
    return k, cut * cut, cut, gamma


@numba.njit(inline="always", fastmath=False)
def fpair_of(rsq, dxdv, k, cut, gamma, factor_lj):
    """fpair (force/length) for one pair inside the cutoff: f_i = dx fpair."""
    r = math.sqrt(rsq)
    rinv = 1.0 / r
    fpair = k * (cut - r)
    smooth = rsq / (cut * cut)
    smooth *= smooth
    smooth *= smooth
    smooth = 1.0 - smooth
    fpair -= gamma * dxdv * smooth * rinv
    fpair *= factor_lj * rinv
    return fpair


@numba.njit(inline="always", fastmath=False)
def _compute_body(do_virial, near, x, v, atype, status, nlocal, start, nbr, start2, nbr2, special_lj, special_lj2,
                  ntypes, k, cutsq, cut, gamma, f, virial, sel):
    nt = ntypes + 1
    sstart, sidx, sstart2, sidx2 = sel
    # the virial in registers, added to ``virial`` at the end (the same additions in the same order)
    w0 = w1 = w2 = w3 = w4 = w5 = 0.0
    for i in range(nlocal):
        if not (status[i] & SOLID):
            continue
        ti = atype[i] * nt
        for half in range(2):
            if near:
                lo = sstart[i] if half == 0 else sstart2[i]
                hi = sstart[i + 1] if half == 0 else sstart2[i + 1]
            else:
                lo = start[i] if half == 0 else start2[i]
                hi = start[i + 1] if half == 0 else start2[i + 1]
            for q in range(lo, hi):
                # with ``near`` the loop runs over the selected entries of the lists, in their order
                uk = uidx(q)
                if near:
                    uk = uidx(sidx[uk] if half == 0 else sidx2[uk])
                uj = uidx(nbr[uk] if half == 0 else nbr2[uk])
                if not (status[uj] & SOLID):
                    continue
                factor = 1.0
                if half == 0 and special_lj.shape[0] > 0:
                    factor = special_lj[uk]
                elif half == 1 and special_lj2.shape[0] > 0:
                    factor = special_lj2[uk]
                if factor == 0.0:
                    continue
                d0 = x[i, 0] - x[uj, 0]
                d1 = x[i, 1] - x[uj, 1]
                d2 = x[i, 2] - x[uj, 2]
                rsq = d0 * d0 + d1 * d1 + d2 * d2
                tij = uidx(ti + atype[uj])
                if rsq >= cutsq[tij]:
                    continue
                dxdv = d0 * (v[i, 0] - v[uj, 0]) + d1 * (v[i, 1] - v[uj, 1]) + d2 * (v[i, 2] - v[uj, 2])
                fp = fpair_of(rsq, dxdv, k[tij], cut[tij], gamma[tij], factor)
                f[i, 0] += d0 * fp
                f[i, 1] += d1 * fp
                f[i, 2] += d2 * fp
                if half == 0:
                    f[uj, 0] -= d0 * fp
                    f[uj, 1] -= d1 * fp
                    f[uj, 2] -= d2 * fp
                    if do_virial:
                        w0 += d0 * d0 * fp
                        w1 += d1 * d1 * fp
                        w2 += d2 * d2 * fp
                        w3 += d0 * d1 * fp
                        w4 += d0 * d2 * fp
                        w5 += d1 * d2 * fp
    if do_virial:
        add_virial(virial, 0, w0, w1, w2, w3, w4, w5)


@variants
def _compute_for(do_virial, near):
    @lazy_kernel
    def run(x, v, atype, status, nlocal, start, nbr, start2, nbr2, special_lj, special_lj2, ntypes, k, cutsq, cut,
            gamma, f, virial, sel):
        _compute_body(do_virial, near, x, v, atype, status, nlocal, start, nbr, start2, nbr2, special_lj, special_lj2,
                      ntypes, k, cutsq, cut, gamma, f, virial, sel)
    return run


@kernel("int64(float64[:, ::1], int64, int64[::1], int32[::1], float64, int64[::1], int64[::1])")
def _near_entries(x, nlocal, start, nbr, cutsq, out_start, out_idx):
    """out_idx receives, row by row in list order, the index of every entry of (start, nbr) closer
    than sqrt(cutsq) at positions x, out_start[i] where row i's begin; returns their number."""
    m = 0
    for i in range(nlocal):
        out_start[i] = m
        for kk in range(start[i], start[i + 1]):
            uj = uidx(nbr[uidx(kk)])
            d0 = x[i, 0] - x[uj, 0]
            d1 = x[i, 1] - x[uj, 1]
            d2 = x[i, 2] - x[uj, 2]
            if d0 * d0 + d1 * d1 + d2 * d2 < cutsq:
                out_idx[m] = kk
                m += 1
    out_start[nlocal] = m
    return m


def near_entries(*, x, nlocal, start, nbr, reach):
    """(start, idx) of the entries of the list (start, nbr) closer than ``reach`` (length) at x, in the
    list's order: made at a neighbour build with reach = the largest sigma plus the skin, it holds
    every pair that can come within sigma before the next build (every atom moves less than half the
    skin), so the force loop over it adds the same terms in the same order as over the whole list."""
    out_start = np.zeros(nlocal + 1, dtype=np.int64)
    out_idx = np.zeros(max(int(start[nlocal]), 1), dtype=np.int64)
    m = _near_entries(x, nlocal, start, nbr, float(reach) * float(reach), out_start, out_idx)
    return out_start, out_idx[:max(m, 1)]


_NO_SELECTION = (np.zeros(1, dtype=np.int64),) * 4
_NO_VIRIAL = np.zeros(6)


def compute(*, x, v, atype, status, nlocal, start, nbr, start2, nbr2, special_lj, special_lj2, ntypes, k, cutsq, cut,
            gamma, f, virial=None, near=None):
    """Adds the rheo/solid forces to f (nall, 3) (owned rows complete; a half-list pair also adds to its
    ghost end, which nothing reads).  x (nall, 3) length, v (nall, 3) length/time; status int32 (SOLID
    bit 1); special_lj / special_lj2: the lj weight of each entry of nbr / nbr2 (empty: all 1); k,
    cutsq, cut, gamma: flattened tables from :func:`tables`.  virial (6,) += [xx, yy, zz, xy, xz, yz] of
    the half-list pairs (each physical pair is in exactly one rank's half list; energy units); None:
    not formed (the steps on which nothing reads it, :meth:`pshell.simulation.Simulation.virial_due`).
    ``near``: None (every entry of both lists), or (start, idx, start2, idx2) from :func:`near_entries`
    of the half list and the complement: only those entries are visited, in the same order."""
    _compute_for(virial is not None, near is not None)(
        x, v, atype, status, nlocal, start, nbr, start2, nbr2, special_lj, special_lj2, ntypes, k, cutsq, cut, gamma,
        f, _NO_VIRIAL if virial is None else virial, _NO_SELECTION if near is None else near)


@kernel("float64(float64, float64, float64, float64, float64, float64, float64)")
def _single(rsq, dxdv, k, cutsq, cut, gamma, factor_lj):
    if rsq >= cutsq or factor_lj == 0.0:
        return 0.0
    return fpair_of(rsq, dxdv, k, cut, gamma, factor_lj)


def single(*, rsq, dxdv, itype, jtype, factor_lj, ntypes, k, cutsq, cut, gamma):
    """(energy, fforce) of one pair, as LAMMPS's single(): energy 0, fforce = fpair of the force kernel
    (force/length; f_i = dx fforce).  ``dxdv = (x_i - x_j) . (v_i - v_j)`` (length^2/time), needed
    because the damping depends on velocities; rsq length^2."""
    t = itype * (ntypes + 1) + jtype
    return 0.0, _single(rsq, dxdv, k[t], cutsq[t], cut[t], gamma[t], factor_lj)
