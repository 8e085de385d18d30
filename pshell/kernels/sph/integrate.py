"""The integration pieces of ``fix rheo`` (RHEO_SPEC 2.1, fix_rheo.cpp initial/final_integrate), as one
row pass whose parts are switched on per call.

In LAMMPS's order within a step: the half kick (initial_integrate), the gradients at the half-kicked v,
the drift, continuity, shifting; after the forces the half kick again, continuity and pshell's
density check.  Each part reads and writes only its own row, so the parts LAMMPS runs as consecutive
loops over the atoms give the same bits when one loop runs them in turn on each row: a step calls
it three times (twice with rho/sum and no shift) instead of making seven kernel calls.  The parts and
dim are constants of the compiled variant (:func:`advance_for`): with them tested per row the loop
ran 2x slower than with them decided at compile time (drift, continuity and shift of 100,000 2D rows:
1.56 ms against 0.76 ms; the three separate kernels took 1.35 ms; docs/performance.md).  Rows
``[0, nlocal)`` are owned (rank-local); status bits of RHEO_SPEC 3.1: PHASECHECK 3 (solid phase),
NO_SHIFT 64, NO_INTEGRATION 128.

* Kick: ``v += dtf/m f`` for group rows without NO_INTEGRATION, fluid and solid alike
  (dtf = dt/2 times the force-to-velocity factor, time).
* Drift: ``x += dt v`` for group rows without NO_INTEGRATION (P8: LAMMPS drifts them anyway).
* Both act on the first ``dim`` components only, as LAMMPS's loops ``a < dim``: in 2D, x_z and v_z
  are left as they are and f_z is not applied, with or without ``fix enforce2d``.
* Continuity (RHEO_SPEC 3.4): ``rho += dtf (drho - rho sum_a gradv[a(1+dim)])`` for group rows that
  are neither solid nor NO_INTEGRATION; dtf is half the timestep (time).
* Shifting, for fluid group rows without NO_SHIFT, with the previous pre_force's vshift (velocity)
  and the gradients just recomputed: ``x_a += dt vshift_a``; ``v_a += dt vshift_b gradv_ab`` (term by
  term over b); ``rho += dt vshift_a gradr_a`` unless rho/sum.  gradv is (rows, dim*dim), dv_a/dx_b
  at ``[i, a*dim + b]`` (1/time); gradr (rows, dim), density/length.
* Check: the first owned row (any group) whose density is not > 0 after the other parts, or -1.
"""

import numba

from ...state.status import NO_INTEGRATION, NO_SHIFT, PHASECHECK
from ..jit import lazy_kernel, variants


@numba.njit(inline="always", fastmath=False)
def _advance_body(dim, kick, drift, continuity, shift, rho_sum, check, x, v, f, mass, rho, drho, vshift, gradv,
                  gradr, status, mask, groupbit, nlocal, dtf, dt):
    bad = -1
    for i in range(nlocal):
        if mask[i] & groupbit:
            s = status[i]
            moves = not (s & NO_INTEGRATION)
            if kick and moves:
                dtfm = dtf / mass[i]
                v[i, 0] += dtfm * f[i, 0]
                v[i, 1] += dtfm * f[i, 1]
                if dim == 3:
                    v[i, 2] += dtfm * f[i, 2]
            if drift and moves:
                x[i, 0] += dt * v[i, 0]
                x[i, 1] += dt * v[i, 1]
                if dim == 3:
                    x[i, 2] += dt * v[i, 2]
            if continuity and moves and not (s & PHASECHECK):
                divu = 0.0
                for a in range(dim):
                    divu += gradv[i, a * (1 + dim)]
                rho[i] += dtf * (drho[i] - rho[i] * divu)
            if shift and not (s & NO_SHIFT) and not (s & PHASECHECK):
                for a in range(dim):
                    x[i, a] += dt * vshift[i, a]
                    for b in range(dim):
                        v[i, a] += dt * vshift[i, b] * gradv[i, a * dim + b]
                if not rho_sum:
                    for a in range(dim):
                        rho[i] += dt * vshift[i, a] * gradr[i, a]
        if check and bad < 0 and not rho[i] > 0.0:
            bad = i
    return bad


@variants
def advance_for(dim, kick, drift, continuity, shift, rho_sum, check):
    """The compiled row pass with the given parts (bools) for ``dim`` 2 or 3:
    ``run(x, v, f, mass, rho, drho, vshift, gradv, gradr, status, mask, groupbit, nlocal, dtf, dt) -> int``
    (arguments as :func:`advance`'s).  A caller that calls every step keeps the variant."""
    @lazy_kernel
    def run(x, v, f, mass, rho, drho, vshift, gradv, gradr, status, mask, groupbit, nlocal, dtf, dt):
        return _advance_body(dim, kick, drift, continuity, shift, rho_sum, check, x, v, f, mass, rho, drho, vshift,
                             gradv, gradr, status, mask, groupbit, nlocal, dtf, dt)
    return run


def advance(*, x, v, f, mass, rho, drho, vshift, gradv, gradr, status, mask, groupbit, nlocal, dim, dtf, dt, kick,
            drift, continuity, shift, rho_sum, check):
    """The switched-on parts (module doc) on each owned row in turn; returns the check's row (or -1, also
    when ``check`` is off).

    x, v, f (nall, 3) length, length/time, force; mass, rho, drho (nall,) per row (mass,
    mass/length^dim, its rate); vshift (rows, 3) from :mod:`.shift`, any (1, 3) array when ``shift``
    is off (:data:`.pair_sums.NO_VSHIFT`); gradv (rows, dim*dim), gradr (rows, dim); status int32,
    mask int64; dtf = dt/2 (times ftm2v), dt time; rho_sum (bool) leaves rho alone in the shift."""
    run = advance_for(int(dim), bool(kick), bool(drift), bool(continuity), bool(shift), bool(rho_sum), bool(check))
    return run(x, v, f, mass, rho, drho, vshift, gradv, gradr, status, mask, int(groupbit), int(nlocal), float(dtf),
               float(dt))

