"""Density of the RHEO fluid (RHEO_SPEC 3.4): ``rho/sum`` (the continuity update of ``fix rheo`` and
the density check are parts of :func:`pshell.kernels.sph.integrate.advance`).

Rank-local arrays (package conventions).  Densities are mass/length^dim, ``drho`` mass/length^dim/time.

- :func:`rho_sum`: ``rho_i = W(0) m_i + sum_j W_ij m_j`` for the owned rows (W the uncorrected quintic
  or Wendland for every kernel id, as LAMMPS's calc_w, section 4 item 5).  With ``self_mass`` (P5, the
  documented ``rho/sum self/mass``, unreachable in LAMMPS 22Jul2025u4, item 6) every term uses the
  atom's own mass: ``rho_i = m_i (W(0) + sum_j W_ij)``.  Ghost rows are zeroed and collect partial sums
  nothing reads; the caller forwards rho.
"""

import numba

from ..jit import lazy_kernel, uidx, variants
from .smoothing import w_of


@numba.njit(inline="always", fastmath=False)
def _rho_sum_body(kernel_id, self_mass, mass, nlocal, nall, pairs, h, pre_w, rho):
    tstart, tmid, pj, tr, tw, twp, twpr, dwi, dwj = pairs
    w0 = w_of(kernel_id, 0.0, h, pre_w)
    for i in range(nlocal):
        rho[i] = w0 * mass[i]
    for i in range(nlocal, nall):
        rho[i] = 0.0
    for i in range(nlocal):
        mi = mass[i]
        mid = tmid[i]
        # row i's sum in a register from what earlier rows added to it, stored after its pairs: no
        # other term reaches row i meanwhile (j != i), so the additions are those of summing in memory
        # in the same order, without a store and reload of rho[i] between consecutive pairs
        ri = rho[i]
        for kk in range(tstart[i], mid):
            uk = uidx(kk)
            j = uidx(pj[uk])
            w = tw[uk]
            if self_mass:
                ri += w * mi
                rho[j] += w * mass[j]
            else:
                ri += w * mass[j]
                rho[j] += w * mi
        for kk in range(mid, tstart[i + 1]):
            uk = uidx(kk)
            ri += tw[uk] * (mi if self_mass else mass[uidx(pj[uk])])
        rho[i] = ri


@variants
def _rho_sum_for(kernel_id, self_mass):
    @lazy_kernel
    def run(mass, nlocal, nall, pairs, h, pre_w, rho):
        _rho_sum_body(kernel_id, self_mass, mass, nlocal, nall, pairs, h, pre_w, rho)
    return run


def rho_sum(*, pairs, mass, nlocal, nall, self_mass, rho):
    """Overwrite ``rho`` with the kernel sum for the owned rows [0, nlocal) and zero on the ghost rows
    [nlocal, nall) (module doc), over the pair table ``pairs`` (:class:`pshell.kernels.sph.pairs.PairTable`
    with W); ``mass`` (nall,) per-atom mass."""
    pairs.require_w("rho_sum")
    _rho_sum_for(pairs.kernel_id, bool(self_mass))(mass, nlocal, nall, pairs.arrays(), pairs.h, pairs.pre_w, rho)
