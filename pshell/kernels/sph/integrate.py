"""The integration pieces of ``fix rheo`` (RHEO_SPEC 2.1, fix_rheo.cpp initial/final_integrate).

In LAMMPS's order within a step: :func:`half_kick` (initial_integrate), the gradients at the half-kicked
v, :func:`drift`, continuity (``density.py``), :func:`apply_shift`; after the forces
:func:`half_kick` again and continuity.  Rows ``[0, nlocal)`` are owned (rank-local); status bits of
RHEO_SPEC 3.1: PHASECHECK 3 (solid phase), NO_SHIFT 64, NO_INTEGRATION 128.

* Kick: ``v += dtf/m f`` for group rows without NO_INTEGRATION, fluid and solid alike
  (dtf = dt/2 times the force-to-velocity factor, time).
* Drift: ``x += dtv v`` for group rows without NO_INTEGRATION (P8: LAMMPS drifts them anyway).
* Shifting, for fluid group rows without NO_SHIFT, with the previous pre_force's vshift (velocity)
  and the gradients just recomputed: ``x_a += dt vshift_a``; ``v_a += dt vshift_b gradv_ab`` (term by
  term over b); ``rho += dt vshift_a gradr_a`` unless rho/sum.  gradv is (rows, dim*dim), dv_a/dx_b
  at ``[i, a*dim + b]`` (1/time); gradr (rows, dim), density/length.
"""

from ...state.status import NO_INTEGRATION, NO_SHIFT, PHASECHECK
from ..jit import kernel
from .binder import by_name


@kernel("void(float64[:, ::1], float64[:, ::1], float64[::1], int32[::1], int64[::1], int64, int64, float64)")
def _half_kick(v, f, mass, status, mask, groupbit, nlocal, dtf):
    for i in range(nlocal):
        if (mask[i] & groupbit) and not (status[i] & NO_INTEGRATION):
            dtfm = dtf / mass[i]
            v[i, 0] += dtfm * f[i, 0]
            v[i, 1] += dtfm * f[i, 1]
            v[i, 2] += dtfm * f[i, 2]


@kernel("void(float64[:, ::1], float64[:, ::1], int32[::1], int64[::1], int64, int64, float64)")
def _drift(x, v, status, mask, groupbit, nlocal, dtv):
    for i in range(nlocal):
        if (mask[i] & groupbit) and not (status[i] & NO_INTEGRATION):
            x[i, 0] += dtv * v[i, 0]
            x[i, 1] += dtv * v[i, 1]
            x[i, 2] += dtv * v[i, 2]


@kernel("void(float64[:, ::1], float64[:, ::1], float64[::1], float64[:, ::1], float64[:, ::1], float64[:, ::1], "
        "int32[::1], int64[::1], int64, int64, int64, float64, boolean)")
def _apply_shift(x, v, rho, vshift, gradv, gradr, status, mask, groupbit, nlocal, dim, dt, rho_sum):
    for i in range(nlocal):
        if not (mask[i] & groupbit):
            continue
        s = status[i]
        if (s & NO_SHIFT) or (s & PHASECHECK):
            continue
        for a in range(dim):
            x[i, a] += dt * vshift[i, a]
            for b in range(dim):
                v[i, a] += dt * vshift[i, b] * gradv[i, a * dim + b]
        if not rho_sum:
            for a in range(dim):
                rho[i] += dt * vshift[i, a] * gradr[i, a]


half_kick = by_name(_half_kick)
half_kick.__doc__ = """half_kick(*, v, f, mass, status, mask, groupbit, nlocal, dtf): v (nall, 3) length/time,
f (nall, 3) force, mass (nall,) per row, status int32, mask int64; dtf = dt/2 (times ftm2v)."""
drift = by_name(_drift)
drift.__doc__ = """drift(*, x, v, status, mask, groupbit, nlocal, dtv): x += dtv v (length); dtv = dt."""
apply_shift = by_name(_apply_shift)
apply_shift.__doc__ = """apply_shift(*, x, v, rho, vshift, gradv, gradr, status, mask, groupbit, nlocal, dim, dt, rho_sum):
vshift (rows, 3) from :mod:`.shift`; gradv (rows, dim*dim); gradr (rows, dim); dt time; rho_sum
(bool) leaves rho alone."""
