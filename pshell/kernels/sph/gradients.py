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

import numpy as np

from ..jit import kernel
from .rk import pair_dw
from .smoothing import prefactors


@kernel("void(int64, float64[:, ::1], float64[:, ::1], float64[::1], float64[::1], float64[::1], float64[::1], "
        "int64, int64, int64[::1], int32[::1], int64[::1], int32[::1], float64, float64, float64, int64, "
        "float64[:, :, ::1], float64[::1], int32[::1], boolean, boolean, "
        "float64[:, ::1], float64[:, ::1], float64[:, ::1], float64[:, ::1])")
def _gradients(kernel_id, x, v, rho, mass, energy, viscosity, nlocal, nall, start, nbr, start2, nbr2, h, pre_w,
               pre_wp, dim, cmat, c0, corrected, do_e, do_n, gradv, gradr, grade, gradn):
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
                for a in range(dim):
                    dva = dv0 if a == 0 else (dv1 if a == 1 else dv2)
                    gradv[i, a * dim + 0] -= dva * volj * wi0
                    gradv[i, a * dim + 1] -= dva * volj * wi1
                    if dim == 3:
                        gradv[i, a * dim + 2] -= dva * volj * wi2
                gradr[i, 0] -= drho * volj * wi0
                gradr[i, 1] -= drho * volj * wi1
                if dim == 3:
                    gradr[i, 2] -= drho * volj * wi2
                if do_e:
                    de = energy[i] - energy[j]
                    grade[i, 0] -= de * volj * wi0
                    grade[i, 1] -= de * volj * wi1
                    if dim == 3:
                        grade[i, 2] -= de * volj * wi2
                if do_n:
                    dn = viscosity[i] - viscosity[j]
                    gradn[i, 0] -= dn * volj * wi0
                    gradn[i, 1] -= dn * volj * wi1
                    if dim == 3:
                        gradn[i, 2] -= dn * volj * wi2
                if pas == 1:
                    continue
                for a in range(dim):
                    dva = dv0 if a == 0 else (dv1 if a == 1 else dv2)
                    gradv[j, a * dim + 0] += dva * voli * wj0
                    gradv[j, a * dim + 1] += dva * voli * wj1
                    if dim == 3:
                        gradv[j, a * dim + 2] += dva * voli * wj2
                gradr[j, 0] += drho * voli * wj0
                gradr[j, 1] += drho * voli * wj1
                if dim == 3:
                    gradr[j, 2] += drho * voli * wj2
                if do_e:
                    de = energy[i] - energy[j]
                    grade[j, 0] += de * voli * wj0
                    grade[j, 1] += de * voli * wj1
                    if dim == 3:
                        grade[j, 2] += de * voli * wj2
                if do_n:
                    dn = viscosity[i] - viscosity[j]
                    gradn[j, 0] += dn * voli * wj0
                    gradn[j, 1] += dn * voli * wj1
                    if dim == 3:
                        gradn[j, 2] += dn * voli * wj2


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
    _gradients(k, x, v, rho, mass, energy if do_e else _NONE1, viscosity if do_n else _NONE1, nlocal,
               x.shape[0], start, nbr, start2, nbr2, float(h), pre_w, pre_wp, dim, corrections.cmat,
               corrections.c0, corrections.corrected, do_e, do_n, gradv, gradr,
               grade if do_e else _NONE2, gradn if do_n else _NONE2)
