"""``compute rheo/grad`` (RHEO_SPEC 3.3): SPH gradients of velocity, density and optionally energy and
viscosity, for the owned rows.

Rank-local arrays (package conventions): ``x``, ``v`` (nall, 3); ``rho``, ``mass``, ``energy``,
``viscosity`` (nall,).  Outputs, all rows zeroed then summed, complete for ``[0, nlocal)`` (ghost rows
hold partial sums nothing reads): ``gradv`` (nall, dim*dim) row-major ``gradv[i, a*dim + b] = d v_a / d x_b``
(1/time), ``gradr`` (nall, dim) (mass/length^(dim+1)), ``grade`` and ``gradn`` (nall, dim) (energy or
viscosity per length).  The kernel gradient is :func:`pshell.kernels.sph.rk.pair_dw` (uncorrected
sides plain, P3).  Interface reconstruction (3.11) is not handled here.

    gradv_i[a*dim+b] -= (v_i - v_j)_a V_j dWij_b     gradr_i[a] -= (rho_i - rho_j) V_j dWij_a
    (and the j end with +=, V_i and dWji)
"""

import math

import numba
import numpy as np

from ..jit import lazy_kernel, variants
from .rk import pair_dw
from .smoothing import prefactors


@numba.njit(inline="always", fastmath=False)
def _gradients_body(kernel_id, dim, do_e, do_n, x, v, rho, mass, energy, viscosity, nlocal, nall, start, nbr, start2,
                    nbr2, h, pre_w, pre_wp, cmat, c0, corrected, gradv, gradr, grade, gradn):
    hsq = h * h
    hb = np.zeros(10)
    for i in range(nall):
        for k in range(dim * dim):
            gradv[i, k] = 0.0
        for a in range(dim):
            gradr[i, a] = 0.0
    if do_e:
        for i in range(nall):
            for a in range(dim):
                grade[i, a] = 0.0
    if do_n:
        for i in range(nall):
            for a in range(dim):
                gradn[i, a] = 0.0
    for i in range(nlocal):
        voli = mass[i] / rho[i]
        # the owned row's sums in registers, stored once after its pairs
        g00 = g01 = g02 = g10 = g11 = g12 = g20 = g21 = g22 = 0.0
        r0 = r1 = r2 = e0 = e1 = e2 = n0 = n1 = n2 = 0.0
        for pas in range(2):
            if pas == 0:
                k0 = start[i]
                k1 = start[i + 1]
            else:
                k0 = start2[i]
                k1 = start2[i + 1]
            for kk in range(k0, k1):
                j = nbr[kk] if pas == 0 else nbr2[kk]
                d0 = x[i, 0] - x[j, 0]
                d1 = x[i, 1] - x[j, 1]
                d2 = x[i, 2] - x[j, 2]
                rsq = d0 * d0 + d1 * d1 + d2 * d2
                if rsq >= hsq:
                    continue
                r = math.sqrt(rsq)
                volj = mass[j] / rho[j]
                wp, wi0, wi1, wi2, wj0, wj1, wj2 = pair_dw(kernel_id, i, j, d0, d1, d2, r, h, pre_w, pre_wp, dim,
                                                           cmat, c0, corrected, hb)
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
                if do_e:
                    se = (energy[i] - energy[j]) * volj
                    e0 -= se * wi0
                    e1 -= se * wi1
                    e2 -= se * wi2
                if do_n:
                    sn = (viscosity[i] - viscosity[j]) * volj
                    n0 -= sn * wi0
                    n1 -= sn * wi1
                    n2 -= sn * wi2
                if pas == 1:
                    continue
                t0 = dv0 * voli
                t1 = dv1 * voli
                if dim == 2:
                    gradv[j, 0] += t0 * wj0
                    gradv[j, 1] += t0 * wj1
                    gradv[j, 2] += t1 * wj0
                    gradv[j, 3] += t1 * wj1
                else:
                    t2 = dv2 * voli
                    gradv[j, 0] += t0 * wj0
                    gradv[j, 1] += t0 * wj1
                    gradv[j, 2] += t0 * wj2
                    gradv[j, 3] += t1 * wj0
                    gradv[j, 4] += t1 * wj1
                    gradv[j, 5] += t1 * wj2
                    gradv[j, 6] += t2 * wj0
                    gradv[j, 7] += t2 * wj1
                    gradv[j, 8] += t2 * wj2
                tr = drho * voli
                gradr[j, 0] += tr * wj0
                gradr[j, 1] += tr * wj1
                if dim == 3:
                    gradr[j, 2] += tr * wj2
                if do_e:
                    te = (energy[i] - energy[j]) * voli
                    grade[j, 0] += te * wj0
                    grade[j, 1] += te * wj1
                    if dim == 3:
                        grade[j, 2] += te * wj2
                if do_n:
                    tn = (viscosity[i] - viscosity[j]) * voli
                    gradn[j, 0] += tn * wj0
                    gradn[j, 1] += tn * wj1
                    if dim == 3:
                        gradn[j, 2] += tn * wj2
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
        if do_e:
            grade[i, 0] += e0
            grade[i, 1] += e1
            if dim == 3:
                grade[i, 2] += e2
        if do_n:
            gradn[i, 0] += n0
            gradn[i, 1] += n1
            if dim == 3:
                gradn[i, 2] += n2


@variants
def _gradients_for(kernel_id, dim):
    @lazy_kernel
    def run(do_e, do_n, x, v, rho, mass, energy, viscosity, nlocal, nall, start, nbr, start2, nbr2, h, pre_w, pre_wp,
            cmat, c0, corrected, gradv, gradr, grade, gradn):
        _gradients_body(kernel_id, dim, do_e, do_n, x, v, rho, mass, energy, viscosity, nlocal, nall, start, nbr,
                        start2, nbr2, h, pre_w, pre_wp, cmat, c0, corrected, gradv, gradr, grade, gradn)
    return run


_NONE1 = np.zeros(1)
_NONE2 = np.zeros((1, 1))


def gradients(*, corrections, x, v, rho, mass, nlocal, start, nbr, start2, nbr2, h, dim, gradv, gradr,
              energy=None, grade=None, viscosity=None, gradn=None):
    """Fill ``gradv`` and ``gradr`` (and ``grade`` from ``energy``, ``gradn`` from ``viscosity`` when both
    of a pair are given) for the owned rows.  ``corrections`` is a
    :class:`pshell.kernels.sph.rk.KernelCorrections` (its arrays forwarded to the ghosts); ``h`` the
    kernel cutoff (length), ``dim`` 2 or 3.  Shapes as in the module doc."""
    if (energy is None) != (grade is None) or (viscosity is None) != (gradn is None):
        raise ValueError("gradients: energy/grade and viscosity/gradn come in pairs")
    k = corrections.kernel_id
    pre_w, pre_wp = prefactors(k, h, dim)
    do_e = energy is not None
    do_n = viscosity is not None
    run = _gradients_for(k, dim)
    run(do_e, do_n, x, v, rho, mass, energy if do_e else _NONE1, viscosity if do_n else _NONE1, nlocal, x.shape[0],
        start, nbr, start2, nbr2, float(h), pre_w, pre_wp, corrections.cmat, corrections.c0, corrections.corrected,
        gradv, gradr, grade if do_e else _NONE2, gradn if do_n else _NONE2)
