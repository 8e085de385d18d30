"""``compute rheo/vshift``: the particle-shifting velocity of ``fix rheo ... shift`` (RHEO_SPEC 3.10).

Three passes, in LAMMPS's order:

1. :func:`vshift` (pre_force, in the gradients' walk of the pair table, :mod:`.pair_sums`): over the
   half list and the owned-ghost complement (package conventions), for pairs with ``r^2 < h^2``
   except solid-solid and NO_SHIFT-NO_SHIFT pairs, with ``w = W(r)``, ``wp = W'(r)`` (uncorrected,
   :func:`smoothing.w_of`, :func:`smoothing.wp_of`), ``w0 = W(h/3)``, ``w4 = w^4/w0^4`` and
   ``dr = -2 (h/3) (1 + 0.2 w4) wp / r``: ``vshift_i += |v_i| V_j dr dx`` and
   ``vshift_j -= |v_j| V_i dr dx`` for ends in the group that are fluid; ``V = m/rho``.  Then rows of
   types excluded by ``exclude/type`` are zeroed.  ``|v|`` is taken over the first ``dim`` components
   (LAMMPS copies dim components into a zeroed 3-vector).
2. :func:`cross_type` (``scale/cross/type scale cmin wmin``, after the exclusions, before the surface
   correction): over every pair of the table (any status or group), the colour function
   ``c_i = sum_{t_j != t_i} V_j W``, its gradient ``cgradt_i = -sum_{t_j != t_i} V_j dW_ij`` and
   ``wsame_i = sum_{t_j = t_i} W r`` (W times r, as LAMMPS writes it); then per owned row:
   ``wsame < wmin`` -> vshift = 0, else if ``c >= cmin`` the part of vshift along
   ``n = cgradt/|cgradt|`` is scaled by ``scale`` (``vshift -= (1 - scale) (n . vshift) n``; no
   change where cgradt is 0).  ``dW_ij`` is the pair's own kernel gradient (corrected for the RK
   kernels, :func:`pshell.kernels.sph.pairs.pair_gradient`), as LAMMPS develop since its PR 4861;
   LAMMPS 22Jul2025u4 never calls calc_dw there and reads the gradient its vshift loop left for its
   last pair (issue 4770), so its n is not the atom's own.
3. :func:`correct_surfaces` (after surface detection): fluid SURFACE rows in the group lose the
   outward normal part of vshift (``n . vshift >= 0``; ``n`` from :mod:`.surface`), SPLASH rows lose
   all of it.

vshift has units of velocity (length/time), shape (nall, 3); it is complete on owned rows (ghost rows
hold partial sums nothing reads).  With ``interface/reconstruct`` the volumes of pass 1 use the corrected
densities (:func:`pshell.kernels.sph.interface.pair_rho`); pass 2 is not combined with it.
"""

import math

import numba

from ...state.status import PHASECHECK, SPLASH, SURFACE
from ..jit import kernel, lazy_kernel, uidx, variants
from .binder import by_name
from .pair_sums import pair_sums
from .pairs import pair_gradient


def vshift(*, pairs, x, v, rho, mass, atype, status, mask, groupbit, nlocal, dim, shift_type, vshift, interface=None):
    """Pass 1 of the module docstring over the pair table ``pairs``
    (:class:`pshell.kernels.sph.pairs.PairTable` with the shift factor stored).

    x (nall, 3) length; v (nall, 3) length/time; rho (nall,) mass/length^dim; mass (nall,) per row;
    atype, status int32 (nall,); mask int64 (nall,) group bits; shift_type int32 (ntypes+1,): 1 if the
    type shifts (0 for ``exclude/type`` types); vshift (nall, 3) output.  ``interface``: None, or the
    :meth:`pshell.styles.rheo_sph.RheoSPH.interface_args` tuple of ``interface/reconstruct``: the
    volumes then use the corrected densities of :func:`pshell.kernels.sph.interface.pair_rho`.  The
    loop is :func:`pshell.kernels.sph.pair_sums.pair_sums`, which also forms it together with the
    gradients and the divergence."""
    pair_sums(pairs=pairs, x=x, v=v, rho=rho, mass=mass, nlocal=nlocal, dim=dim,
              vshift=(atype, status, mask, groupbit, shift_type, vshift), interface=interface)


@numba.njit(inline="always", fastmath=False)
def _cross_type_body(kernel_id, dim, x, rho, mass, atype, nlocal, nall, pairs, scale, cmin, wmin, ct, cgradt, wsame,
                     vshift):
    tstart, tmid, pj, tr, tw, twp, twpr, dwi, dwj = pairs
    for i in range(nall):
        ct[i] = 0.0
        wsame[i] = 0.0
        cgradt[i, 0] = 0.0
        cgradt[i, 1] = 0.0
        cgradt[i, 2] = 0.0
    for i in range(nlocal):
        ti = atype[i]
        voli = mass[i] / rho[i]
        mid = tmid[i]
        for kk in range(tstart[i], tstart[i + 1]):
            uk = uidx(kk)
            uj = uidx(pj[uk])
            w = tw[uk]
            if atype[uj] != ti:
                volj = mass[uj] / rho[uj]
                d0, d1, d2, wi0, wi1, wi2, wj0, wj1, wj2 = pair_gradient(kernel_id, x, i, uj, uk, twpr, dwi, dwj)
                ct[i] += volj * w
                cgradt[i, 0] -= volj * wi0
                cgradt[i, 1] -= volj * wi1
                if dim == 3:
                    cgradt[i, 2] -= volj * wi2
                if kk < mid:
                    ct[uj] += voli * w
                    cgradt[uj, 0] -= voli * wj0
                    cgradt[uj, 1] -= voli * wj1
                    if dim == 3:
                        cgradt[uj, 2] -= voli * wj2
            else:
                wsame[i] += w * tr[uk]
                if kk < mid:
                    wsame[uj] += w * tr[uk]
    for i in range(nlocal):
        if wsame[i] < wmin:
            for a in range(dim):
                vshift[i, a] = 0.0
            continue
        if ct[i] < cmin:
            continue
        minv = 0.0
        for a in range(dim):
            minv += cgradt[i, a] * cgradt[i, a]
        if minv != 0:
            minv = 1 / math.sqrt(minv)
        dot = 0.0
        for a in range(dim):
            dot += cgradt[i, a] * minv * vshift[i, a]
        for a in range(dim):
            vshift[i, a] -= (1.0 - scale) * (cgradt[i, a] * minv) * dot


@variants
def _cross_type_for(kernel_id, dim):
    @lazy_kernel
    def run(x, rho, mass, atype, nlocal, nall, pairs, scale, cmin, wmin, ct, cgradt, wsame, vshift):
        _cross_type_body(kernel_id, dim, x, rho, mass, atype, nlocal, nall, pairs, scale, cmin, wmin, ct, cgradt,
                         wsame, vshift)
    return run


def cross_type(*, pairs, x, rho, mass, atype, nlocal, dim, scale, cmin, wmin, ct, cgradt, wsame, vshift):
    """Pass 2 of the module docstring (``scale/cross/type scale cmin wmin``), after :func:`vshift`, over
    the pair table ``pairs`` (:class:`pshell.kernels.sph.pairs.PairTable` with W stored; every pair
    within h, whatever its status or group, as LAMMPS).

    x (nall, 3) length; rho (nall,) mass/length^dim; mass (nall,) per row; atype int32 (nall,); scale,
    cmin (dimensionless) and wmin (length^(1-dim), compared with wsame) the keyword's values.  Scratch
    outputs, complete on owned rows (ghost rows hold partial sums nothing reads, so nothing is sent):
    ct (nall,) dimensionless, cgradt (nall, 3) 1/length, wsame (nall,) length^(1-dim).  vshift (nall, 3)
    length/time is corrected in place on owned rows."""
    pairs.require_w("cross_type")
    _cross_type_for(pairs.kernel_id, dim)(x, rho, mass, atype, nlocal, x.shape[0], pairs.arrays(), float(scale),
                                          float(cmin), float(wmin), ct, cgradt, wsame, vshift)


@kernel("void(float64[:, ::1], int32[::1], int64[::1], int64, int64, int64, float64[:, ::1])")
def _correct_surfaces(nsurface, status, mask, groupbit, nlocal, dim, vshift):
    for i in range(nlocal):
        if not (mask[i] & groupbit):
            continue
        s = status[i]
        if s & PHASECHECK:
            continue
        if s & SURFACE:
            nx = nsurface[i, 0]
            ny = nsurface[i, 1]
            vx = vshift[i, 0]
            vy = vshift[i, 1]
            dot = nx * vx + ny * vy
            nz = 0.0
            vz = 0.0
            if dim == 3:
                nz = nsurface[i, 2]
                vz = vshift[i, 2]
                dot += nz * vz
            if dot < 0.0:
                continue
            vshift[i, 0] = (1 - nx * nx) * vx - nx * ny * vy
            vshift[i, 1] = (1 - ny * ny) * vy - nx * ny * vx
            if dim == 3:
                vshift[i, 0] -= nx * nz * vz
                vshift[i, 1] -= ny * nz * vz
                vshift[i, 2] = (1 - nz * nz) * vz - nz * ny * vy - nx * nz * vx
            else:
                vshift[i, 2] = 0.0
        elif s & SPLASH:
            vshift[i, 0] = 0.0
            vshift[i, 1] = 0.0
            vshift[i, 2] = 0.0


correct_surfaces = by_name(_correct_surfaces)
correct_surfaces.__doc__ = """correct_surfaces(*, nsurface, status, mask, groupbit, nlocal, dim, vshift) -- pass 3, after
surface detection: nsurface (nall or nlocal, 3) unit outward normals; vshift corrected on owned rows."""
