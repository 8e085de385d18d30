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
  ``dW = dx W'/r`` (never RK), over the half list and owned-ghost complement, complete on owned rows
  (fix rheo forms it in the gradients' walk of the pair table, :mod:`.pair_sums`);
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

from ...state.status import BULK, PHASECHECK, SPLASH, SURFACE, SURFACEMASK
from ..jit import kernel
from .binder import by_name
from .pair_sums import pair_sums


def divergence(*, pairs, x, rho, mass, nlocal, divr, gradc, interface=None):
    """divr (nall,) and gradc (nall, 3) of the module doc over the pair table ``pairs``
    (:class:`pshell.kernels.sph.pairs.PairTable`), complete on owned rows; x (nall, 3) length; rho,
    mass (nall,) per row.  ``interface``: None, or the correction tuple of ``interface/reconstruct``
    (:meth:`pshell.styles.rheo_sph.RheoSPH.interface_args`): the volumes then use the corrected
    densities (:func:`pshell.kernels.sph.interface.pair_rho`).  The loop is
    :func:`pshell.kernels.sph.pair_sums.pair_sums`, which also forms them together with the gradients
    and the shifting velocity."""
    pair_sums(pairs=pairs, x=x, v=x, rho=rho, mass=mass, nlocal=nlocal, dim=pairs.dim, divergence=(divr, gradc),
              interface=interface)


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
