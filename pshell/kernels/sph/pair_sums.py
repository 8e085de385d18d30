"""One walk of the pair table for the sums of fix rheo's pre_force: the SPH gradients, the shifting
velocity and the surface divergence.

LAMMPS forms them in three loops over its neighbour list (compute rheo/grad, rheo/vshift and
rheo/surface); pshell's passes read the same pair table (:mod:`.pairs`), and a pass over it is bound
by its loads (positions, partner rows, the table's r and kernel values), so the three sums are formed
in the one loop they share.  The formulas, units and shapes are those of
:func:`pshell.kernels.sph.gradients.gradients` (velocity and density gradients),
:func:`pshell.kernels.sph.shift.vshift` (pass 1 of the shifting velocity) and
:func:`pshell.kernels.sph.surface.divergence` (divr and the colour gradient); those functions run this
loop with only their own part switched on.  Each output array receives the same terms in the same
order as a loop of its own, so a fused call gives the same bits as the three separate ones.

In 2D the z components of vshift and of the colour gradient are not summed (they stay 0), nor is
dz in the divergence's dW.dx: LAMMPS's surface loops run over a < dim, and nothing reads a 2D vshift's
z (fix rheo's drift and the velocity shift take a < dim; correct_surfaces zeroes it).  With every
z equal, as LAMMPS's 2D decks have them, the terms left out are zeros, so the other components keep
their bits.

Rank-local arrays; every output is zeroed on all rows then summed, complete on the owned rows
``[0, nlocal)`` (ghost rows hold partial sums nothing reads).  The divergence reads no temporary
status bit (only the phase, and only with ``interface/reconstruct``), so it is formed here, before
fix rheo clears those bits, with the same result as after.
"""

import math

import numba
import numpy as np

from ...state.status import NO_SHIFT, PHASECHECK
from ..jit import lazy_kernel, uidx, variants
from .interface import NO_INTERFACE, pair_rho, pair_v, row_volumes
from .pairs import pair_gradient
from .smoothing import QUINTIC, WENDLAND_C4, prefactors, wp_quintic

# the divergence part's modes (a switch of the compiled variant): off; divr and gradc of every row; gradc
# of the rows of a mask only (what the surface normals read); and the gradients': off, gradv and gradr,
# gradv alone
DIV_OFF, DIV_ALL, DIV_GRADC_ROWS = 0, 1, 2
GRAD_OFF, GRAD_V_R, GRAD_V = 0, 1, 2


@numba.njit(inline="always", fastmath=False)
def _pair_sums_body(kernel_id, dim, masked, interface, grad_mode, shift, div_mode, x, v, rho, mass, nlocal, nall,
                    pairs, need, grad_out, shift_in, shift_out, div_out, iface, consts, tds):
    grad = grad_mode != GRAD_OFF
    grad_r = grad_mode == GRAD_V_R
    div = div_mode != DIV_OFF
    div_rows = div_mode == DIV_GRADC_ROWS
    tstart, tmid, tj, tr, tw, twp, twpr, dwi, dwj = pairs
    gradv, gradr = grad_out
    atype, status, mask, groupbit, shift_type = shift_in
    vshift = shift_out
    divr, gradc, drows = div_out
    istatus, itype, chi, rho0, ih, wall_max = iface
    h, pre_wp_quintic = consts
    vmag = np.empty(nall if shift else 0)      # |v| of every row, once per call
    vol = row_volumes(interface, mass, rho, nall)
    for i in range(nall):
        if grad:
            for k in range(dim * dim):
                gradv[i, k] = 0.0
            if grad_r:
                for a in range(dim):
                    gradr[i, a] = 0.0
        if shift:
            vshift[i, 0] = 0.0
            vshift[i, 1] = 0.0
            vshift[i, 2] = 0.0
            vsq = 0.0
            for a in range(dim):
                vsq += v[i, a] * v[i, a]
            vmag[i] = math.sqrt(vsq)
        if div:
            divr[i] = 0.0
            gradc[i, 0] = 0.0
            gradc[i, 1] = 0.0
            gradc[i, 2] = 0.0
    for i in range(nlocal):
        voli = mass[i] / rho[i] if interface else vol[i]
        # the owned row's gradient sums in registers, stored once after its pairs
        g00 = g01 = g02 = g10 = g11 = g12 = g20 = g21 = g22 = 0.0
        r0 = r1 = r2 = 0.0
        mid = tmid[i]
        need_i = need[i] != 0 if masked else True
        div_i = div and (not div_rows or drows[i] != 0)
        si = status[i] if shift else 0
        fluidi = (si & PHASECHECK) == 0
        ini = shift and (mask[i] & groupbit) != 0 and fluidi
        vmi = vmag[i] if shift else 0.0
        # the owned row's vshift and divergence sums also in registers, but starting from what earlier
        # rows added to it and stored after its pairs: no other term reaches row i meanwhile (j != i),
        # so the additions are those of summing in memory, in the same order
        vs0 = vs1 = vs2 = 0.0
        if shift:
            vs0 = vshift[i, 0]
            vs1 = vshift[i, 1]
            vs2 = vshift[i, 2]
        dv = gc0 = gc1 = gc2 = 0.0
        if div:
            dv = divr[i]
            gc0 = gradc[i, 0]
            gc1 = gradc[i, 1]
            gc2 = gradc[i, 2]
        for kk in range(tstart[i], tstart[i + 1]):
            uk = uidx(kk)
            uj = uidx(tj[uk])
            both = kk < mid
            if masked and not (need_i or (both and need[uj] != 0)):
                continue        # a pair of two unneeded rows adds only to sums nobody reads
            d0, d1, d2, wi0, wi1, wi2, wj0, wj1, wj2 = pair_gradient(kernel_id, x, i, uj, uk, twpr, dwi, dwj)
            if interface:
                fluid_i = (istatus[i] & PHASECHECK) == 0
                fluid_j = (istatus[uj] & PHASECHECK) == 0
                rhoi, rhoj = pair_rho(i, uj, fluid_i, fluid_j, rho, itype, rho0)
                volp = mass[i] / rhoi
                volj = mass[uj] / rhoj
            else:
                volp = voli
                volj = vol[uj]
            if grad:
                if interface:
                    vi0, vi1, vi2, vj0, vj1, vj2 = pair_v(i, uj, fluid_i, fluid_j, v, chi, ih, wall_max)
                    dv0 = vi0 - vj0
                    dv1 = vi1 - vj1
                    dv2 = vi2 - vj2
                    drho = rhoi - rhoj
                else:
                    dv0 = v[i, 0] - v[uj, 0]
                    dv1 = v[i, 1] - v[uj, 1]
                    dv2 = v[i, 2] - v[uj, 2]
                    drho = rho[i] - rho[uj] if grad_r else 0.0
                s0 = dv0 * volj
                s1 = dv1 * volj
                g00 -= s0 * wi0
                g01 -= s0 * wi1
                g10 -= s1 * wi0
                g11 -= s1 * wi1
                if grad_r:
                    sr = drho * volj
                    r0 -= sr * wi0
                    r1 -= sr * wi1
                    if dim == 3:
                        r2 -= sr * wi2
                if dim == 3:
                    s2 = dv2 * volj
                    g02 -= s0 * wi2
                    g12 -= s1 * wi2
                    g20 -= s2 * wi0
                    g21 -= s2 * wi1
                    g22 -= s2 * wi2
                if both and not (masked and need[uj] == 0):
                    t0 = dv0 * volp
                    t1 = dv1 * volp
                    if dim == 2:
                        gradv[uj, 0] += t0 * wj0
                        gradv[uj, 1] += t0 * wj1
                        gradv[uj, 2] += t1 * wj0
                        gradv[uj, 3] += t1 * wj1
                    else:
                        t2 = dv2 * volp
                        gradv[uj, 0] += t0 * wj0
                        gradv[uj, 1] += t0 * wj1
                        gradv[uj, 2] += t0 * wj2
                        gradv[uj, 3] += t1 * wj0
                        gradv[uj, 4] += t1 * wj1
                        gradv[uj, 5] += t1 * wj2
                        gradv[uj, 6] += t2 * wj0
                        gradv[uj, 7] += t2 * wj1
                        gradv[uj, 8] += t2 * wj2
                    if grad_r:
                        tr_ = drho * volp
                        gradr[uj, 0] += tr_ * wj0
                        gradr[uj, 1] += tr_ * wj1
                        if dim == 3:
                            gradr[uj, 2] += tr_ * wj2
            # with div_rows only the colour gradient of the rows in drows: no divr, no other row's terms
            div_j = both and (not div_rows or drows[uj] != 0)
            if div and (div_i or div_j):
                # always the plain quintic dW = dx W'/r, never RK: the table's W'/r unless it is Wendland's
                g = wp_quintic(tr[uk], h, pre_wp_quintic) / tr[uk] if kernel_id == WENDLAND_C4 else twpr[uk]
                c0 = d0 * g
                c1 = d1 * g
                if dim == 3:
                    c2 = d2 * g
                if not div_rows:
                    dwdx = c0 * d0 + c1 * d1
                    if dim == 3:
                        dwdx += c2 * d2
                    dv -= dwdx * volj
                if div_i:
                    gc0 += c0 * volj
                    gc1 += c1 * volj
                    if dim == 3:
                        gc2 += c2 * volj
                if div_j:
                    # divr_j += (dW_ji . dx) V_i with dW_ji = -dW_ij (dx stays x_i - x_j)
                    if not div_rows:
                        divr[uj] -= dwdx * volp
                    gradc[uj, 0] -= c0 * volp
                    gradc[uj, 1] -= c1 * volp
                    if dim == 3:
                        gradc[uj, 2] -= c2 * volp
            if shift:
                sj = status[uj]
                fluidj = (sj & PHASECHECK) == 0
                # no shifting between two solids, nor between two NO_SHIFT atoms
                if (fluidi or fluidj) and not ((si & NO_SHIFT) and (sj & NO_SHIFT)):
                    dr = tds[uk]
                    if ini:
                        pre = vmi * volj * dr
                        vs0 += pre * d0
                        vs1 += pre * d1
                        if dim == 3:
                            vs2 += pre * d2
                    if both and fluidj and (mask[uj] & groupbit):
                        pre = vmag[uj] * volp * dr
                        vshift[uj, 0] -= pre * d0
                        vshift[uj, 1] -= pre * d1
                        if dim == 3:
                            vshift[uj, 2] -= pre * d2
        if shift:
            vshift[i, 0] = vs0
            vshift[i, 1] = vs1
            vshift[i, 2] = vs2
        if div:
            divr[i] = dv
            gradc[i, 0] = gc0
            gradc[i, 1] = gc1
            gradc[i, 2] = gc2
        if not grad or not need_i:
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
        if grad_r:
            gradr[i, 0] += r0
            gradr[i, 1] += r1
            if dim == 3:
                gradr[i, 2] += r2
    if shift:
        # the rows of types left out by exclude/type do not shift
        for i in range(nlocal):
            if shift_type[atype[i]] == 0:
                for a in range(dim):
                    vshift[i, a] = 0.0


@variants
def _pair_sums_for(kernel_id, dim, masked, interface, grad_mode, shift, div_mode):
    @lazy_kernel
    def run(x, v, rho, mass, nlocal, nall, pairs, need, grad_out, shift_in, shift_out, div_out, iface, consts, tds):
        _pair_sums_body(kernel_id, dim, masked, interface, grad_mode, shift, div_mode, x, v, rho, mass, nlocal, nall,
                        pairs, need, grad_out, shift_in, shift_out, div_out, iface, consts, tds)
    return run


# the arguments of a part that is switched off: never read, they only give the variant its types
_ALL_ROWS = np.zeros(0, dtype=np.uint8)
_NO_GRAD = (np.zeros((1, 1)), np.zeros((1, 1)))
_NO_SHIFT_IN = (np.zeros(1, dtype=np.int32), np.zeros(1, dtype=np.int32), np.zeros(1, dtype=np.int64), 0,
                np.zeros(1, dtype=np.int32))
NO_VSHIFT = np.zeros((1, 3))   # the vshift argument of a scene without shifting (never read)
_NO_DIV = (np.zeros(1), np.zeros((1, 3)), _ALL_ROWS)


def pair_sums(*, pairs, x, v, rho, mass, nlocal, dim, gradients=None, density_gradient=True, need=None, vshift=None,
              divergence=None, divergence_rows=None, interface=None):
    """The sums of the module doc over the pair table ``pairs`` (:class:`.pairs.PairTable`, filled at
    these positions and corrected), each part only if its outputs are given:

    * ``gradients``: (gradv (nall, dim*dim), gradr (nall, dim)); gradr only with ``density_gradient``
      (without, it is not touched); with ``need`` (uint8 (nall,), ghost
      rows 0) only the owned rows with ``need`` are complete, and pairs between two unneeded rows are
      skipped by every part: the vshift and divergence sums of the needed rows are complete too,
      those of the others lack those pairs (fix rheo's mask, :func:`.gradients.fluid_adjacent_rows`,
      leaves out only solids with no fluid partner: a pair of two solids adds nothing to vshift);
    * ``vshift``: (atype int32, status int32, mask int64 group bits, groupbit, shift_type int32
      (ntypes+1,) 1 if the type shifts, vshift (nall, 3) output); the table must hold the shift factor;
    * ``divergence``: (divr (nall,), gradc (nall, 3)); with ``divergence_rows`` (uint8 (nall,), ghost
      rows 0) only gradc, and only on the owned rows with ``divergence_rows`` (those rows' sums
      complete, in the same order; the other rows 0 or partial), and divr is left 0: the part the
      surface normals read (:func:`pshell.kernels.surface.surface_rows`).

    x (nall, 3) length; v (nall, 3) length/time; rho (nall,) mass/length^dim; mass (nall,) per row;
    ``dim`` 2 or 3.  ``interface``: None, or the :meth:`pshell.styles.rheo_sph.RheoSPH.interface_args`
    tuple (status, type, chi, rho0, h, wall_max): every part then uses the corrected densities, and
    the gradients the corrected velocities, of ``interface/reconstruct`` (:mod:`.interface`)."""
    masked = need is not None
    if vshift is not None:
        pairs.require_shift("vshift")
        shift_in, shift_out = vshift[:5], vshift[5]
    else:
        shift_in, shift_out = _NO_SHIFT_IN, NO_VSHIFT
    # the divergence's plain quintic W'/r is the table's own unless the table is Wendland's
    wendland_div = divergence is not None and pairs.kernel_id == WENDLAND_C4
    pre_wp_quintic = prefactors(QUINTIC, pairs.h, pairs.dim)[1] if wendland_div else 0.0
    if divergence is None:
        div_mode, div_out = DIV_OFF, _NO_DIV
    elif divergence_rows is None:
        div_mode, div_out = DIV_ALL, (divergence[0], divergence[1], _ALL_ROWS)
    else:
        div_mode, div_out = DIV_GRADC_ROWS, (divergence[0], divergence[1], divergence_rows)
    grad_mode = GRAD_OFF if gradients is None else (GRAD_V_R if density_gradient else GRAD_V)
    run = _pair_sums_for(pairs.kernel_id, dim, masked, interface is not None, grad_mode, vshift is not None, div_mode)
    run(x, v, rho, mass, nlocal, x.shape[0], pairs.arrays(), need if masked else _ALL_ROWS, gradients or _NO_GRAD,
        shift_in, shift_out, div_out, interface or NO_INTERFACE, (pairs.h, pre_wp_quintic), pairs.ds)
