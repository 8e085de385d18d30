"""``compute rheo/interface``: the fluid-solid interface reconstruction of ``fix rheo ...
interface/reconstruct`` (RHEO_SPEC 3.11, LAMMPS 22Jul2025u4 ``compute_rheo_interface.cpp``).

Per-atom quantities (rank-local, rows ``[0, nlocal)`` owned, ``[nlocal, nall)`` ghosts):

* ``fp_store`` (nall, 3): between pair rheo and the next initial_integrate the pressure (and
  artificial-viscosity) part of pair rheo's force on the atom (force units); after
  :func:`store_forces` the atom's acceleration without it, ``(f - fp_store)/m`` (length/time^2), or
  ``f/m`` for an atom in the group of any ``fix setforce``.
* ``chi`` (nall,): the share of an atom's kernel weight that comes from neighbours of its own phase
  (dimensionless, 1 deep inside the fluid or inside a wall, about 1/2 at the interface).
* ``rho`` of the solid rows is overwritten by the reconstructed density (Adami et al. 2012):
  ``rho_s = max(0.1, rho(p_s))`` with ``p_s = sum_f W (p_f - rho_f (a_s - a_f).dx) / sum_f W`` over its
  fluid neighbours f (``dx = x_s - x_f``, ``a = fp_store``, ``W`` the plain quintic), the inverse
  equation of state :func:`pshell.kernels.sph.eos.density`; ``rho0`` of its type without fluid
  neighbours.

:func:`reconstruct` sums over the step's pair table (half-list pairs to both ends, complement pairs to
the owned end), so the owned rows are complete without reverse communication; the caller then sends
chi and rho to the ghosts.

The corrections the pair passes apply with ``interface/reconstruct`` (RHEO_SPEC 3.3), as device
functions: for a fluid i and a solid j the solid's velocity is replaced by :func:`correct_v` and its
density by ``max(rho0_j, rho_j)`` (``correct_rho``); for two solids both densities are their rho0.
"""

import numba
import numpy as np

from ...state.status import PHASECHECK
from ..jit import kernel, lazy_kernel, uidx
from .binder import by_name
from .smoothing import w_quintic

RHO_FLOOR = 0.1        # LAMMPS's EPSILON of compute_rheo_interface.cpp: the smallest reconstructed rho

# the correction arguments of a pass without interface/reconstruct (status, type, chi, rho0, h, wall_max):
# never read, they only give the compiled variant its argument types
NO_INTERFACE = (np.zeros(1, dtype=np.int32), np.zeros(1, dtype=np.int32), np.zeros(1), np.zeros(1), 0.0, 0.0)


@numba.njit(inline="always", fastmath=False)
def pair_rho(i, j, fluid_i, fluid_j, rho, type_, rho0):
    """(rho_i, rho_j) of one pair with the interface corrections (mass/length^dim)."""
    ri = rho[i]
    rj = rho[j]
    if fluid_i and not fluid_j:
        r0 = rho0[type_[j]]
        rj = r0 if r0 > rj else rj
    elif fluid_j and not fluid_i:
        r0 = rho0[type_[i]]
        ri = r0 if r0 > ri else ri
    elif not fluid_i and not fluid_j:
        ri = rho0[type_[i]]
        rj = rho0[type_[j]]
    return ri, rj


@numba.njit(inline="always", fastmath=False)
def row_volumes(interface, mass, rho, nall):
    """V = m / rho of rows [0, nall) (length^dim), formed once per call of a pair pass instead of once
    per pair: the same division of the same operands, so the same bits.  Empty with
    interface/reconstruct (``interface``, a compile-time switch), where a pair's volumes come from its
    own corrected densities (:func:`pair_volumes`)."""
    vol = np.empty(0 if interface else nall)
    if not interface:
        for i in range(nall):
            vol[i] = mass[i] / rho[i]
    return vol


@numba.njit(inline="always", fastmath=False)
def pair_volumes(interface, i, j, fluid_i, fluid_j, vol, rho, mass, type_, rho0):
    """(V_i, V_j) = m / rho of one pair's ends (length^dim): from ``vol`` (:func:`row_volumes`), or
    with interface/reconstruct both from :func:`pair_rho`'s corrected densities."""
    if interface:
        rhoi, rhoj = pair_rho(i, j, fluid_i, fluid_j, rho, type_, rho0)
        return mass[i] / rhoi, mass[j] / rhoj
    return vol[i], vol[j]


@numba.njit(inline="always", fastmath=False)
def correct_v(vs0, vs1, vs2, vf0, vf1, vf2, chi_s, chi_f, h, wall_max):
    """The velocity a fluid atom sees for a solid neighbour (length/time): the solid's velocity
    relative to the fluid's, scaled by the ratio of their distances from the interface,
    ``(v_s - v_f) max(2h(chi_s - 1/2), 0) / max(2h(chi_f - 1/2), wall_max)``."""
    numer = 2.0 * h * (chi_s - 0.5)
    if not numer > 0.0:
        numer = 0.0
    denom = 2.0 * h * (chi_f - 0.5)
    if not denom > wall_max:
        denom = wall_max
    p = numer / denom
    return (vs0 - vf0) * p, (vs1 - vf1) * p, (vs2 - vf2) * p


@numba.njit(inline="always", fastmath=False)
def pair_v(i, j, fluid_i, fluid_j, v, chi, h, wall_max):
    """(v_i, v_j) of one pair, six floats, with the solid end corrected by :func:`correct_v`."""
    vi0 = v[i, 0]
    vi1 = v[i, 1]
    vi2 = v[i, 2]
    vj0 = v[j, 0]
    vj1 = v[j, 1]
    vj2 = v[j, 2]
    if fluid_i and not fluid_j:
        vj0, vj1, vj2 = correct_v(vj0, vj1, vj2, vi0, vi1, vi2, chi[j], chi[i], h, wall_max)
    elif fluid_j and not fluid_i:
        vi0, vi1, vi2 = correct_v(vi0, vi1, vi2, vj0, vj1, vj2, chi[i], chi[j], h, wall_max)
    return vi0, vi1, vi2, vj0, vj1, vj2


@kernel("void(float64[:, ::1], float64[:, ::1], float64[::1], int64[::1], int64, int64)")
def _store_forces(f, fp_store, mass, mask, setforce_bits, nlocal):
    for i in range(nlocal):
        minv = 1.0 / mass[i]
        if mask[i] & setforce_bits:
            for a in range(3):
                fp_store[i, a] = f[i, a] * minv
        else:
            for a in range(3):
                fp_store[i, a] = (f[i, a] - fp_store[i, a]) * minv


store_forces = by_name(_store_forces)
store_forces.__doc__ = """store_forces(*, f, fp_store, mass, mask, setforce_bits, nlocal)

Owned rows: ``fp_store = (f - fp_store)/m``, or ``f/m`` for rows in any group of ``setforce_bits``
(the OR of the group bits of the scene's ``fix setforce`` commands).  f (nall, 3) force, mass (nall,)
per row, mask int64 (nall,).  Then send fp_store to the ghosts."""


@lazy_kernel
def _reconstruct(x, status, rho, pnow, fp_store, nlocal, nall, pairs, h, pre_w, chi, norm, normwf):
    tstart, tmid, pj, tr, tw, twp, twpr, dwi, dwj = pairs
    for i in range(nall):
        if status[i] & PHASECHECK:
            rho[i] = 0.0
        normwf[i] = 0.0
        norm[i] = 0.0
        chi[i] = 0.0
    for i in range(nlocal):
        fluidi = (status[i] & PHASECHECK) == 0
        mid = tmid[i]
        for kk in range(tstart[i], tstart[i + 1]):
            uk = uidx(kk)
            uj = uidx(pj[uk])
            fluidj = (status[uj] & PHASECHECK) == 0
            d0 = x[i, 0] - x[uj, 0]
            d1 = x[i, 1] - x[uj, 1]
            d2 = x[i, 2] - x[uj, 2]
            w = w_quintic(tr[uk], h, pre_w)
            norm[i] += w
            match = fluidi == fluidj
            if match:
                chi[i] += w
            elif not fluidi:
                dot = (-fp_store[uj, 0] + fp_store[i, 0]) * d0
                dot += (-fp_store[uj, 1] + fp_store[i, 1]) * d1
                dot += (-fp_store[uj, 2] + fp_store[i, 2]) * d2
                rho[i] += w * (pnow[uj] - rho[uj] * dot)
                normwf[i] += w
            if kk < mid:
                norm[uj] += w
                if match:
                    chi[uj] += w
                elif not fluidj:
                    dot = (-fp_store[i, 0] + fp_store[uj, 0]) * d0
                    dot += (-fp_store[i, 1] + fp_store[uj, 1]) * d1
                    dot += (-fp_store[i, 2] + fp_store[uj, 2]) * d2
                    rho[uj] += w * (pnow[i] + rho[i] * dot)
                    normwf[uj] += w
    for i in range(nlocal):
        if norm[i] != 0.0:
            chi[i] /= norm[i]


def reconstruct(*, pairs, x, status, rho, pnow, fp_store, nlocal, pre_w, chi, norm, normwf):
    """chi of the owned rows and the weighted pressure sums of the solid rows (module doc), over the
    pair table ``pairs`` (:class:`pshell.kernels.sph.pairs.PairTable` at these positions).

    ``pnow`` (nall,) the pressure of every row at its current rho (only fluid rows are read);
    ``pre_w`` the quintic's W prefactor for the table's h and dimension.  On return a solid owned
    row holds ``sum_f W (p_f - ...)`` in ``rho`` and ``sum_f W`` in ``normwf``; the caller turns them
    into densities (:func:`finish`).  ``norm``, ``normwf`` (nall,) are work arrays."""
    _reconstruct(x, status, rho, pnow, fp_store, nlocal, x.shape[0], pairs.arrays(), pairs.h, pre_w, chi, norm,
                 normwf)


def finish(*, rho, normwf, status, atype, nlocal, rho0, density_of):
    """Solid owned rows: ``rho = max(0.1, rho(rho/normwf))`` where normwf != 0, else ``rho0`` of the
    type (rho0 per type, atype int32 per row).  ``density_of(pressure, rows, out)`` evaluates the
    inverse equation of state of the given rows (fix rheo/pressure's law)."""
    solid = np.flatnonzero((status[:nlocal] & PHASECHECK) != 0)
    if solid.size == 0:
        return
    wf = normwf[solid]
    some = wf != 0.0
    rows = solid[some]
    if rows.size:
        pw = rho[rows] / wf[some]
        out = np.empty(rows.size)
        density_of(pw, rows, out)
        rho[rows] = np.where(RHO_FLOOR > out, RHO_FLOOR, out)
    none = solid[~some]
    rho[none] = rho0[atype[none]]
