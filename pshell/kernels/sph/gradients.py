"""``compute rheo/grad`` (RHEO_SPEC 3.3): SPH gradients of velocity and density for the owned rows.

Rank-local arrays (package conventions): ``x``, ``v`` (nall, 3); ``rho``, ``mass`` (nall,).  Outputs,
all rows zeroed then summed, complete for ``[0, nlocal)`` (ghost rows hold partial sums nothing reads):
``gradv`` (nall, dim*dim) row-major ``gradv[i, a*dim + b] = d v_a / d x_b`` (1/time), ``gradr``
(nall, dim) (mass/length^(dim+1)).  The pairs and their kernel gradients come from the step's
:class:`pshell.kernels.sph.pairs.PairTable` (uncorrected sides plain, P3); fix rheo/thermal's energy
gradient is :func:`pshell.kernels.sph.thermal.energy_gradient`.  With ``interface/reconstruct`` (3.11)
the velocity and density of a solid end are corrected (:mod:`.interface`).

    gradv_i[a*dim+b] -= (v_i - v_j)_a V_j dWij_b     gradr_i[a] -= (rho_i - rho_j) V_j dWij_a
    (and the j end with +=, V_i and dWji)
"""

import numba
import numpy as np

from ...state.status import PHASECHECK
from ..jit import kernel, lazy_kernel, variants
from .interface import NO_INTERFACE, pair_rho, pair_v
from .pairs import pair_gradient


@numba.njit(inline="always", fastmath=False)
def _gradients_body(kernel_id, dim, masked, interface, x, v, rho, mass, nlocal, nall, pairs, need, gradv, gradr,
                    iface):
    tstart, tmid, tj, tr, tw, twp, twpr, dwi, dwj = pairs
    status, type_, chi, rho0, h, wall_max = iface
    for i in range(nall):
        for k in range(dim * dim):
            gradv[i, k] = 0.0
        for a in range(dim):
            gradr[i, a] = 0.0
    for i in range(nlocal):
        voli = mass[i] / rho[i]
        # the owned row's sums in registers, stored once after its pairs
        g00 = g01 = g02 = g10 = g11 = g12 = g20 = g21 = g22 = 0.0
        r0 = r1 = r2 = 0.0
        mid = tmid[i]
        need_i = need[i] != 0 if masked else True
        for kk in range(tstart[i], tstart[i + 1]):
            j = tj[kk]
            if masked and not (need_i or (kk < mid and need[j] != 0)):
                continue        # a pair adds only to rows nobody reads
            d0, d1, d2, wi0, wi1, wi2, wj0, wj1, wj2 = pair_gradient(kernel_id, x, i, j, kk, twpr, dwi, dwj)
            if interface:
                fluid_i = (status[i] & PHASECHECK) == 0
                fluid_j = (status[j] & PHASECHECK) == 0
                vi0, vi1, vi2, vj0, vj1, vj2 = pair_v(i, j, fluid_i, fluid_j, v, chi, h, wall_max)
                rhoi, rhoj = pair_rho(i, j, fluid_i, fluid_j, rho, type_, rho0)
                volp = mass[i] / rhoi
                volj = mass[j] / rhoj
                dv0 = vi0 - vj0
                dv1 = vi1 - vj1
                dv2 = vi2 - vj2
                drho = rhoi - rhoj
            else:
                volp = voli
                volj = mass[j] / rho[j]
                dv0 = v[i, 0] - v[j, 0]
                dv1 = v[i, 1] - v[j, 1]
                dv2 = v[i, 2] - v[j, 2]
                drho = rho[i] - rho[j]
            s0 = dv0 * volj
            s1 = dv1 * volj
            g00 -= s0 * wi0
            g01 -= s0 * wi1
            g10 -= s1 * wi0
            g11 -= s1 * wi1
            sr = drho * volj
            r0 -= sr * wi0
            r1 -= sr * wi1
            if dim == 3:
                s2 = dv2 * volj
                g02 -= s0 * wi2
                g12 -= s1 * wi2
                g20 -= s2 * wi0
                g21 -= s2 * wi1
                g22 -= s2 * wi2
                r2 -= sr * wi2
            if kk >= mid or (masked and need[j] == 0):
                continue
            t0 = dv0 * volp
            t1 = dv1 * volp
            if dim == 2:
                gradv[j, 0] += t0 * wj0
                gradv[j, 1] += t0 * wj1
                gradv[j, 2] += t1 * wj0
                gradv[j, 3] += t1 * wj1
            else:
                t2 = dv2 * volp
                gradv[j, 0] += t0 * wj0
                gradv[j, 1] += t0 * wj1
                gradv[j, 2] += t0 * wj2
                gradv[j, 3] += t1 * wj0
                gradv[j, 4] += t1 * wj1
                gradv[j, 5] += t1 * wj2
                gradv[j, 6] += t2 * wj0
                gradv[j, 7] += t2 * wj1
                gradv[j, 8] += t2 * wj2
            tr_ = drho * volp
            gradr[j, 0] += tr_ * wj0
            gradr[j, 1] += tr_ * wj1
            if dim == 3:
                gradr[j, 2] += tr_ * wj2
        if not need_i:
            continue
        if dim == 2:
            gradv[i, 0] += g00
            gradv[i, 1] += g01
            gradv[i, 2] += g10
            gradv[i, 3] += g11
        else:
            gradv[i, 0] += g00
            gradv[i, 1] += g01
            gradv[i, 2] += g02
            gradv[i, 3] += g10
            gradv[i, 4] += g11
            gradv[i, 5] += g12
            gradv[i, 6] += g20
            gradv[i, 7] += g21
            gradv[i, 8] += g22
        gradr[i, 0] += r0
        gradr[i, 1] += r1
        if dim == 3:
            gradr[i, 2] += r2


@variants
def _gradients_for(kernel_id, dim, masked, interface):
    @lazy_kernel
    def run(x, v, rho, mass, nlocal, nall, pairs, need, gradv, gradr, iface):
        _gradients_body(kernel_id, dim, masked, interface, x, v, rho, mass, nlocal, nall, pairs, need, gradv, gradr,
                        iface)
    return run


_ALL_ROWS = np.zeros(0, dtype=np.uint8)


def gradients(*, pairs, x, v, rho, mass, nlocal, dim, gradv, gradr, need=None, interface=None):
    """Fill ``gradv`` and ``gradr`` for the owned rows over the pair table ``pairs``
    (:class:`pshell.kernels.sph.pairs.PairTable`, filled at these positions and corrected);
    ``dim`` 2 or 3.  Shapes as in the module doc.  With ``need`` (uint8 (nall,), ghost rows 0) only
    the owned rows with ``need`` are complete (each the same sum, in the same order, as without it)
    and the others are left partial: pairs between two unneeded rows are skipped.  ``interface``:
    None, or the :meth:`pshell.styles.rheo_sph.RheoSPH.interface_args` tuple (status, type, chi, rho0,
    h, wall_max) to apply the corrections of ``interface/reconstruct`` (:mod:`.interface`)."""
    masked = need is not None
    run = _gradients_for(pairs.kernel_id, dim, masked, interface is not None)
    run(x, v, rho, mass, nlocal, x.shape[0], pairs.arrays(), need if masked else _ALL_ROWS, gradv, gradr,
        interface or NO_INTERFACE)


@kernel("void(int32[::1], int64[::1], int64, int64, int64, uint8[::1])")
def fluid_rows(status, mask, groupbit, nlocal, nall, need):
    """need[i] = 1 for the owned rows of the group that are not solid (``status & PHASECHECK`` 0),
    0 for the others and the ghosts: the rows continuity and shifting read."""
    for i in range(nlocal):
        need[i] = 1 if (mask[i] & groupbit) and not (status[i] & PHASECHECK) else 0
    for i in range(nlocal, nall):
        need[i] = 0
