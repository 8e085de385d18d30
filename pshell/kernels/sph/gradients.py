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


@kernel("int64(int64[::1], int32[::1], int32[::1], int64, int64, uint8[::1])")
def fluid_adjacent_rows(start, partner, status, nlocal, nall, need):
    """need[i] = 1 for the owned rows that are fluid (``status & PHASECHECK`` 0) or have a fluid partner
    in the pair table (``start``, ``partner``: :class:`pshell.kernels.sph.pairs.PairTable`'s ``start``
    and ``j``, every pair of an owned row), 0 for the other owned rows (solids inside a solid) and the
    ghosts; returns how many owned rows are 0.  Those are the rows whose pre_force sums nothing reads
    in a scene that reads no gradient, divergence or normal of a solid (fix rheo's pre_force).  With
    no solid row at all it returns 0 at once (``need`` then unset)."""
    solid = 0
    for i in range(nall):
        if status[i] & PHASECHECK:
            solid += 1
            break
    if solid == 0:
        return 0
    for i in range(nlocal):
        need[i] = 0 if status[i] & PHASECHECK else 1
    for i in range(nlocal, nall):
        need[i] = 0
    for i in range(nlocal):
        fluid_i = (status[i] & PHASECHECK) == 0
        for kk in range(start[i], start[i + 1]):
            j = partner[uidx(kk)]
            uj = uidx(j)
            if fluid_i:
                if j < nlocal:
                    need[uj] = 1
            elif (status[uj] & PHASECHECK) == 0:
                need[i] = 1
    left = 0
    for i in range(nlocal):
        if need[i] == 0:
            left += 1
    return left
