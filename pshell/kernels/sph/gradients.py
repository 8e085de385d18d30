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

from ...state.status import PHASECHECK
from ..jit import kernel, uidx
from .pair_sums import pair_sums


def gradients(*, pairs, x, v, rho, mass, nlocal, dim, gradv, gradr, need=None, interface=None):
    """Fill ``gradv`` and ``gradr`` for the owned rows over the pair table ``pairs``
    (:class:`pshell.kernels.sph.pairs.PairTable`, filled at these positions and corrected);
    ``dim`` 2 or 3.  Shapes as in the module doc.  With ``need`` (uint8 (nall,), ghost rows 0) only
    the owned rows with ``need`` are complete (each the same sum, in the same order, as without it)
    and the others are left partial: pairs between two unneeded rows are skipped.  ``interface``:
    None, or the :meth:`pshell.styles.rheo_sph.RheoSPH.interface_args` tuple (status, type, chi, rho0,
    h, wall_max) to apply the corrections of ``interface/reconstruct`` (:mod:`.interface`).  The loop
    is :func:`pshell.kernels.sph.pair_sums.pair_sums`, which also forms them together with the
    shifting velocity and the divergence."""
    pair_sums(pairs=pairs, x=x, v=v, rho=rho, mass=mass, nlocal=nlocal, dim=dim, gradients=(gradv, gradr), need=need,
              interface=interface)


@kernel("void(int32[::1], int64[::1], int64, int64, int64, uint8[::1])")
def fluid_rows(status, mask, groupbit, nlocal, nall, need):
    """need[i] = 1 for the owned rows of the group that are not solid (``status & PHASECHECK`` 0),
    0 for the others and the ghosts: the rows continuity and shifting read."""
    for i in range(nlocal):
        need[i] = 1 if (mask[i] & groupbit) and not (status[i] & PHASECHECK) else 0
    for i in range(nlocal, nall):
        need[i] = 0


@numba.njit(inline="always")
def _mark_fluid_partners(start, nbr, i, fluid_i, status, nlocal, need):
    """The adjacency rule over row i's entries of one list: a fluid row marks its owned partners, a
    solid row is marked by a fluid partner."""
    for kk in range(start[i], start[i + 1]):
        j = nbr[uidx(kk)]
        uj = uidx(j)
        if fluid_i:
            if j < nlocal:
                need[uj] = 1
        elif (status[uj] & PHASECHECK) == 0:
            need[i] = 1


@kernel("int64(int64[::1], int32[::1], int64[::1], int32[::1], int32[::1], int64, int64, uint8[::1], int32[::1])")
def fluid_adjacent_rows(start, nbr, start2, nbr2, status, nlocal, nall, need, phase):
    """need[i] = 1 for the owned rows that are fluid (``status & PHASECHECK`` 0) or have a fluid partner
    in the neighbour lists (the half list ``start``/``nbr``, both ends, and its owned-ghost complement
    ``start2``/``nbr2``), 0 for the other owned rows (solids inside a solid) and the ghosts; returns
    how many owned rows are 0.  Those are the rows whose pre_force sums nothing reads in a scene that
    reads no gradient, divergence or normal of a solid (fix rheo's pre_force).  The lists reach h
    plus the skin, so the mask holds every row with a fluid partner within h at any step until the
    next build, as long as no phase changes: ``phase[i]`` receives ``status[i] & PHASECHECK`` of rows
    [0, nall) for :func:`phases_unchanged`.  With no solid row at all it returns 0 at once (``need``
    then unset)."""
    solid = 0
    for i in range(nall):
        phase[i] = status[i] & PHASECHECK
        if phase[i]:
            solid += 1
    if solid == 0:
        return 0
    for i in range(nlocal):
        need[i] = 0 if status[i] & PHASECHECK else 1
    for i in range(nlocal, nall):
        need[i] = 0
    for i in range(nlocal):
        fluid_i = (status[i] & PHASECHECK) == 0
        _mark_fluid_partners(start, nbr, i, fluid_i, status, nlocal, need)
        _mark_fluid_partners(start2, nbr2, i, fluid_i, status, nlocal, need)
    left = 0
    for i in range(nlocal):
        if need[i] == 0:
            left += 1
    return left


@kernel("boolean(int32[::1], int32[::1], int64)")
def phases_unchanged(status, phase, nall):
    """Whether ``status[i] & PHASECHECK`` of every row [0, nall) is still ``phase[i]``
    (:func:`fluid_adjacent_rows`'s record; ``phase`` at least nall long)."""
    for i in range(nall):
        if (status[i] & PHASECHECK) != phase[i]:
            return False
    return True
