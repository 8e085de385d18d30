"""Surface detection of ``fix rheo ... surface/detection`` beyond the coordination classifier
(RHEO_SPEC 3.9).

:mod:`pshell.kernels.surface` already provides, for the ``coordination zs zsplash`` test: the
coordination count (``coordination``), the class from the coordination (``classify``) and the second
pass that lowers rsurface to the nearest SURFACE neighbour and marks LAYER, symmetrically as the
22Jul2025u4 binary does (``surface_distance``).  This module adds what that one lacks and reuses it
for the rest (the coordination for the splash test, and the LAYER/rsurface pass, which is the same
for both tests):

* :func:`divergence`: ``divr_i = -sum_j (dW_ij . dx) V_j`` (dimensionless, = dim in the bulk) and the
  colour gradient ``gradc_i = sum_j dW_ij V_j`` (1/length), always with the plain quintic
  ``dW = dx W'/r`` (never RK), over the half list and owned-ghost complement, complete on owned rows;
* :func:`classify_divergence`: the class for ``divergence dr zsplash``: a fluid in the group with
  ``divr < dr`` is SPLASH if its coordination is ``< zsplash``, else SURFACE (rsurface 0); every other
  group row is BULK with ``rsurface = h``.  Only the surface-class bits of status change (phase and
  temporary bits are kept);
* :func:`normals`: ``nsurface_i = -gradc_i / (|gradc_i| + 1e-10)`` for owned SURFACE rows in the group,
  0 for all other owned rows (LAMMPS computes it for all, then zeroes non-SURFACE rows; same result).
  Needed by the shifting's ``correct_surfaces`` for either detection test.

Rows ``[0, nlocal)`` are owned; ghost rows of divr/gradc hold partial sums nothing reads (the caller
forward-communicates divr before classifying ghosts, as LAMMPS does).  With ``interface/reconstruct``
the volumes of :func:`divergence` use the corrected densities.
"""

import math

import numba

from ...state.status import BULK, PHASECHECK, SPLASH, SURFACE, SURFACEMASK
from ..jit import kernel, lazy_kernel, variants
from .binder import by_name
from .interface import NO_INTERFACE, pair_volumes
from .smoothing import QUINTIC, WENDLAND_C4, prefactors, wp_quintic


_PAIRS = "int64[::1], int32[::1], int64[::1], int32[::1]"


@numba.njit(inline="always", fastmath=False)
def _divergence_body(kernel_id, interface, x, rho, mass, nlocal, nall, pairs, h, pre_wp_quintic, divr, gradc, status,
                     atype, rho0):
    tstart, tmid, pj, tr, tw, twp, twpr, dwi, dwj = pairs
    for i in range(nall):
        divr[i] = 0.0
        gradc[i, 0] = 0.0
        gradc[i, 1] = 0.0
        gradc[i, 2] = 0.0
    for i in range(nlocal):
        voli = mass[i] / rho[i]
        mid = tmid[i]
        for kk in range(tstart[i], tstart[i + 1]):
            j = pj[kk]
            d0 = x[i, 0] - x[j, 0]
            d1 = x[i, 1] - x[j, 1]
            d2 = x[i, 2] - x[j, 2]
            # the table's W'/r is the quintic's unless the scene's kernel is Wendland
            g = wp_quintic(tr[kk], h, pre_wp_quintic) / tr[kk] if kernel_id == WENDLAND_C4 else twpr[kk]
            w0 = d0 * g
            w1 = d1 * g
            w2 = d2 * g
            dwdx = w0 * d0 + w1 * d1 + w2 * d2
            voli, volj = pair_volumes(interface, i, j, (status[i] & PHASECHECK) == 0, (status[j] & PHASECHECK) == 0,
                                      voli, rho, mass, atype, rho0)
            divr[i] -= dwdx * volj
            gradc[i, 0] += w0 * volj
            gradc[i, 1] += w1 * volj
            gradc[i, 2] += w2 * volj
            if kk < mid:
                # divr_j += (dW_ji . dx) V_i with dW_ji = -dW_ij (dx stays x_i - x_j)
                divr[j] -= dwdx * voli
                gradc[j, 0] -= w0 * voli
                gradc[j, 1] -= w1 * voli
                gradc[j, 2] -= w2 * voli


@variants
def _divergence_for(kernel_id, interface):
    @lazy_kernel
    def run(x, rho, mass, nlocal, nall, pairs, h, pre_wp_quintic, divr, gradc, status, atype, rho0):
        _divergence_body(kernel_id, interface, x, rho, mass, nlocal, nall, pairs, h, pre_wp_quintic, divr, gradc,
                         status, atype, rho0)
    return run


def divergence(*, pairs, x, rho, mass, nlocal, divr, gradc, interface=None):
    """divr (nall,) and gradc (nall, 3) of the module doc over the pair table ``pairs``
    (:class:`pshell.kernels.sph.pairs.PairTable`), complete on owned rows; x (nall, 3) length; rho,
    mass (nall,) per row.  ``interface``: None, or the correction tuple of ``interface/reconstruct``
    (:meth:`pshell.styles.rheo_sph.RheoSPH.interface_args`): the volumes then use the corrected
    densities (:func:`pshell.kernels.sph.interface.pair_rho`)."""
    pre_wp = prefactors(QUINTIC, pairs.h, pairs.dim)[1]
    status, atype, _, rho0, _, _ = interface or NO_INTERFACE
    _divergence_for(pairs.kernel_id, interface is not None)(x, rho, mass, nlocal, x.shape[0], pairs.arrays(), pairs.h,
                                                            pre_wp, divr, gradc, status, atype, rho0)


@kernel("void(float64[::1], int32[::1], int64[::1], int64, int64, float64, int64, float64, int32[::1], "
        "float64[::1])")
def _classify_divergence(divr, coord, mask, groupbit, n, dr, zsplash, h, status, rsurface):
    for i in range(n):
        s = status[i] & SURFACEMASK
        if not (mask[i] & groupbit):
            status[i] = s
            rsurface[i] = 0.0
            continue
        if (s & PHASECHECK) == 0 and divr[i] < dr:
            status[i] = s | (SPLASH if coord[i] < zsplash else SURFACE)
            rsurface[i] = 0.0
        else:
            status[i] = s | BULK
            rsurface[i] = h


@kernel("void(float64[:, ::1], int32[::1], int64[::1], int64, int64, int64, float64[:, ::1])")
def _normals(gradc, status, mask, groupbit, nlocal, dim, nsurface):
    for i in range(nlocal):
        nsurface[i, 0] = 0.0
        nsurface[i, 1] = 0.0
        nsurface[i, 2] = 0.0
        if not (mask[i] & groupbit) or not (status[i] & SURFACE):
            continue
        m = 0.0
        for a in range(dim):
            m += gradc[i, a] * gradc[i, a]
        m = math.sqrt(m) + 1e-10
        m = 1.0 / m
        for a in range(dim):
            nsurface[i, a] = -gradc[i, a] * m


classify_divergence = by_name(_classify_divergence)
classify_divergence.__doc__ = """classify_divergence(*, divr, coord, mask, groupbit, n, dr, zsplash, h, status, rsurface)

Rows [0, n) (n = nall once divr is forward-communicated, else nlocal): divr (rows,); coord int32
(rows,) from :func:`pshell.kernels.surface.coordination`; dr the divergence threshold; zsplash the
splash coordination; h the cutoff (length).  Writes the surface class into status (int32) and the
initial rsurface (length).  Then run :func:`pshell.kernels.surface.surface_distance`."""
normals = by_name(_normals)
normals.__doc__ = """normals(*, gradc, status, mask, groupbit, nlocal, dim, nsurface)

gradc (rows, 3) from :func:`divergence`; status after classification; nsurface (rows, 3) output,
unit vectors pointing out of the fluid on owned SURFACE rows, 0 elsewhere."""
