"""Equations of state of ``fix rheo/pressure`` (RHEO_SPEC 3.5), as in LAMMPS 22Jul2025u4.

``fix ID all rheo/pressure <types> <style> [args] <types> <style> [args] ...`` with styles

=================  =========  =============================================  ==========================
style              args       p(rho) for type t (rho0, csq from fix rheo)    inverse rho(p)
=================  =========  =============================================  ==========================
``linear``         --         ``csq (rho - rho0)``                           ``p/csq + rho0``
``tait/water``     --         ``csq rho0/7 ((rho/rho0)^7 - 1)``              ``(7p + csq rho0)^(1/7) ...``
``tait/general``   gamma      ``csq rho0 ((rho/rho0)^gamma - 1)/gamma``      analogous
``cubic``          c3         ``csq (dr + c3 dr^3)``, ``dr = rho - rho0``    none (LAMMPS refuses)
``ideal/gas``      gamma      ``(gamma - 1) rho e / m``                      ``p m / ((gamma - 1) e)``
``background``     p_b        adds ``p_b`` to the type's law                 subtracts p_b first
=================  =========  =============================================  ==========================

The squared sound speed each law hands ``pair rheo`` is ``csq[t]``, except ``ideal/gas``:
``(gamma - 1) e_i / m_i`` per atom.  Units: rho mass/length^dim, p pressure (force/length^(dim-1)),
csq length^2/time^2, e energy, m mass.  Per-type tables are indexed by type 1..ntypes (slot 0
unused); the kernels loop over rows ``[0, n)`` of rank-local arrays (the fix passes n = nlocal and
forward-communicates pressure).  LAMMPS's ideal/gas uses ``atom->mass[type]``; pshell passes the
per-row mass, which is the same for the per-type-mass RHEO atom styles.
"""

import numba
import numpy as np

from ...errors import DeckError
from ..jit import lazy_kernel, variants
from .binder import by_name

from .laws import (CUBIC, IDEAL_GAS, LINEAR, NONE, STYLES, TAIT_GENERAL, TAIT_WATER,  # noqa: F401
                   EosTable, parse_pressure)

SEVENTH = 1.0 / 7.0

@numba.njit(inline="always", fastmath=False)
def calc_pressure(rho, e, m, t, law, style, rho0, csq, c_cubic, tpower, gamma, pbackground, background):
    """p(rho) of one atom of type ``t`` with energy ``e`` and mass ``m`` (LAMMPS operation order).
    ``law``: the law id when every type has it (a compile-time constant: the other laws are not
    compiled), or -1 to read ``style[t]``."""
    s = law if law >= 0 else style[t]
    p = 0.0
    if s == LINEAR:
        p = csq[t] * (rho - rho0[t])
    elif s == CUBIC:
        dr = rho - rho0[t]
        p = csq[t] * (dr + c_cubic[t] * dr * dr * dr)
    elif s == TAIT_WATER:
        ratio = rho * (1.0 / rho0[t])
        rr3 = ratio * ratio * ratio
        p = csq[t] * rho0[t] * SEVENTH * (rr3 * rr3 * ratio - 1.0)
    elif s == TAIT_GENERAL:
        ratio = rho * (1.0 / rho0[t])
        p = csq[t] * rho0[t] * (ratio ** tpower[t] - 1.0) / tpower[t]
    elif s == IDEAL_GAS:
        p = (gamma[t] - 1.0) * rho * e / m
    if background:
        p += pbackground[t]
    return p


@numba.njit(inline="always", fastmath=False)
def calc_csq(e, m, t, law, style, csq, gamma):
    """The squared sound speed pair rheo uses for an atom of type ``t`` (length^2/time^2); ``law`` as
    in :func:`calc_pressure`."""
    s = law if law >= 0 else style[t]
    if s == IDEAL_GAS:
        return (gamma[t] - 1.0) * e / m
    return csq[t]


@numba.njit(inline="always", fastmath=False)
def calc_rho(p, e, m, t, law, style, rho0, csq, tpower, gamma, pbackground, background):
    """rho(p), the inverse of :func:`calc_pressure` (cubic has none: NaN; callers refuse cubic first);
    ``law`` as there."""
    if background:
        p -= pbackground[t]
    s = law if law >= 0 else style[t]
    if s == LINEAR:
        return (1.0 / csq[t]) * p + rho0[t]
    if s == TAIT_WATER:
        rho = max(0.0, 7.0 * p + csq[t] * rho0[t]) ** SEVENTH
        rho *= rho0[t] ** (6.0 * SEVENTH)
        rho *= csq[t] ** (-SEVENTH)
        return rho
    if s == TAIT_GENERAL:
        rho = max(0.0, tpower[t] * p + csq[t] * rho0[t]) ** (1.0 / tpower[t])
        rho *= rho0[t] ** (1.0 - 1.0 / tpower[t])
        rho *= csq[t] ** (-1.0 / tpower[t])
        return rho
    if s == IDEAL_GAS:
        return p * m / ((gamma[t] - 1.0) * e)
    return np.nan


# One compiled variant per law (the table's ``law``; -1 for types with different laws), called by name
# (:func:`.binder.by_name`).  A loop that reads the law per atom also runs the laws it does not take:
# the compiler evaluates the tait/general power and the divisions of every branch and selects one
# result, 34 ns per atom for the linear law where the linear law alone takes 1.5 ns (dam-break state,
# 3046 atoms: 105 against 5 us).
@variants
def _pressure_for(law):
    @lazy_kernel
    def run(rho, esph, mass, atype, n, style, rho0, csq, c_cubic, tpower, gamma, pbackground, background,
            pressure):
        for i in range(n):
            e = esph[i] if esph.shape[0] > 0 else 0.0
            pressure[i] = calc_pressure(rho[i], e, mass[i], atype[i], law, style, rho0, csq, c_cubic, tpower, gamma,
                                        pbackground, background)
    return by_name(run)


@variants
def _density_for(law):
    @lazy_kernel
    def run(pressure, esph, mass, atype, n, style, rho0, csq, tpower, gamma, pbackground, background, rho):
        for i in range(n):
            e = esph[i] if esph.shape[0] > 0 else 0.0
            rho[i] = calc_rho(pressure[i], e, mass[i], atype[i], law, style, rho0, csq, tpower, gamma, pbackground,
                              background)
    return by_name(run)


@variants
def _sound_speed_sq_for(law):
    @lazy_kernel
    def run(esph, mass, atype, n, style, csq, gamma, out):
        for i in range(n):
            e = esph[i] if esph.shape[0] > 0 else 0.0
            out[i] = calc_csq(e, mass[i], atype[i], law, style, csq, gamma)
    return by_name(run)


def _unpack(table, names):
    return {k: getattr(table, k) for k in names}


def pressure(*, rho, esph, mass, atype, n, table, rho0, csq, out):
    """out[i] = p(rho[i]) for rows [0, n) (rank-local; pressure units).  ``esph`` (energy) may be an
    empty array when no type uses ideal/gas; ``mass`` per row; ``rho0``/``csq`` per type (fix rheo's
    ``density`` and squared ``speed/sound``)."""
    _pressure_for(table.law)(
        rho=rho, esph=esph, mass=mass, atype=atype, n=n, rho0=rho0, csq=csq, pressure=out,
        **_unpack(table, ("style", "c_cubic", "tpower", "gamma", "pbackground", "background")))


def density(*, pressure, esph, mass, atype, n, table, rho0, csq, out):
    """out[i] = rho(pressure[i]) for rows [0, n), the inverse law (``interface/reconstruct`` uses it).
    Raises DeckError when a type uses cubic, as LAMMPS does."""
    if not table.invertible:
        raise DeckError("pressure style cubic has no inverse rho(p) (needed by interface/reconstruct)")
    _density_for(table.law)(
        pressure=pressure, esph=esph, mass=mass, atype=atype, n=n, rho0=rho0, csq=csq, rho=out,
        **_unpack(table, ("style", "tpower", "gamma", "pbackground", "background")))


def sound_speed_sq(*, esph, mass, atype, n, table, csq, out):
    """out[i] = the c^2 (length^2/time^2) pair rheo uses for row i, rows [0, n)."""
    _sound_speed_sq_for(table.law)(esph=esph, mass=mass, atype=atype, n=n, csq=csq, out=out, style=table.style,
                                   gamma=table.gamma)
