"""Viscosity laws of ``fix rheo/viscosity`` (RHEO_SPEC 3.6), as in LAMMPS 22Jul2025u4.

``fix ID all rheo/viscosity <types> constant eta | <types> power eta gd0 K n ...``; LAMMPS has these two
laws.  ``constant``: viscosity = eta[type], written for owned and ghost rows after each neighbour build
(:func:`set_constant`; LAMMPS writes eta[type] for every type, power types included, when any constant
type exists).  ``power``: every pre_force, from the velocity gradient,
``gdot = sqrt(sum_{a<=b} (g_ab + g_ba)^2)`` with the diagonal terms halved; ``eta_i = eta`` when
``gdot <= gd0``, else ``K gdot^(n-1) + tau0/gdot`` with ``tau0 = eta gd0 - K gd0^n``
(:func:`power_update`, owned rows; the fix forward-communicates the result).  Units: eta
mass/(length^(dim-2) time), gd0 and gdot 1/time, K eta time^(1-n), n dimensionless.  Per-type tables
have length ntypes+1 (slot 0 unused).
"""

import numpy as np

from ..jit import kernel
from .binder import by_name

from .laws import CONSTANT, NONE, POWER, ViscosityTable, parse_viscosity  # noqa: F401

@kernel("void(int32[::1], int64, int32[::1], float64[::1], float64[::1])")
def _set_constant(atype, nall, style, eta, viscosity):
    for i in range(nall):
        t = atype[i]
        if style[t] != NONE:
            viscosity[i] = eta[t]


@kernel("void(float64[:, ::1], int32[::1], int64, int64, int32[::1], float64[::1], float64[::1], float64[::1], "
        "float64[::1], float64[::1], float64[::1])")
def _power_update(gradv, atype, n, dim, style, eta, gd0, K, npow, tau0, viscosity):
    for i in range(n):
        t = atype[i]
        if style[t] != POWER:
            continue
        gdot = 0.0
        for a in range(dim):
            for b in range(a, dim):
                tmp = gradv[i, a * dim + b] + gradv[i, b * dim + a]
                tmp = tmp * tmp
                if a == b:
                    tmp *= 0.5
                gdot += tmp
        gdot = np.sqrt(gdot)
        if gdot <= gd0[t]:
            viscosity[i] = eta[t]
        else:
            viscosity[i] = K[t] * gdot ** (npow[t] - 1.0) + tau0[t] / gdot


_set_constant_named = by_name(_set_constant)
_power_named = by_name(_power_update)


def set_constant(*, atype, nall, table, viscosity):
    """viscosity[i] = eta[type_i] for rows [0, nall) (owned and ghost; LAMMPS's post_neighbor)."""
    _set_constant_named(atype=atype, nall=nall, style=table.style, eta=table.eta, viscosity=viscosity)


def power_update(*, gradv, atype, n, dim, table, viscosity):
    """Power-law viscosity of rows [0, n) whose type is ``power``; ``gradv`` (rows, dim*dim) holds
    dv_a/dx_b row-major at ``[i, a*dim + b]`` (1/time).  Other rows are left alone."""
    _power_named(gradv=gradv, atype=atype, n=n, dim=dim, style=table.style, eta=table.eta, gd0=table.gd0,
                 K=table.K, npow=table.npow, tau0=table.tau0, viscosity=viscosity)
