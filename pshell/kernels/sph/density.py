"""Density of the RHEO fluid (RHEO_SPEC 3.4): ``rho/sum`` and the continuity update of ``fix rheo``.

Rank-local arrays (package conventions).  Densities are mass/length^dim, ``drho`` mass/length^dim/time.

- :func:`rho_sum`: ``rho_i = W(0) m_i + sum_j W_ij m_j`` for the owned rows (W the uncorrected quintic
  or Wendland for every kernel id, as LAMMPS's calc_w, section 4 item 5).  With ``self_mass`` (P5, the
  documented ``rho/sum self/mass``, unreachable in LAMMPS 22Jul2025u4, item 6) every term uses the
  atom's own mass: ``rho_i = m_i (W(0) + sum_j W_ij)``.  Ghost rows are zeroed and collect partial sums
  nothing reads; the caller forwards rho.
- :func:`continuity`: ``rho_i += dtf (drho_i - rho_i sum_a gradv_i[a(1+dim)])`` for owned rows in the
  group, skipping solid (``status & PHASECHECK``) and NO_INTEGRATION atoms.
"""

import math

from ..jit import kernel
from .smoothing import prefactors, w_of

PHASECHECK = 0x3
NO_INTEGRATION = 128


@kernel("void(int64, float64[:, ::1], float64[::1], int64, int64, int64[::1], int32[::1], int64[::1], "
        "int32[::1], float64, float64, boolean, float64[::1])")
def _rho_sum(kernel_id, x, mass, nlocal, nall, start, nbr, start2, nbr2, h, pre_w, self_mass, rho):
    hsq = h * h
    w0 = w_of(kernel_id, 0.0, h, pre_w)
    for i in range(nlocal):
        rho[i] = w0 * mass[i]
    for i in range(nlocal, nall):
        rho[i] = 0.0
    for i in range(nlocal):
        mi = mass[i]
        for kk in range(start[i], start[i + 1]):
            j = nbr[kk]
            d0 = x[i, 0] - x[j, 0]
            d1 = x[i, 1] - x[j, 1]
            d2 = x[i, 2] - x[j, 2]
            rsq = d0 * d0 + d1 * d1 + d2 * d2
            if rsq < hsq:
                w = w_of(kernel_id, math.sqrt(rsq), h, pre_w)
                if self_mass:
                    rho[i] += w * mi
                    rho[j] += w * mass[j]
                else:
                    rho[i] += w * mass[j]
                    rho[j] += w * mi
        for kk in range(start2[i], start2[i + 1]):
            j = nbr2[kk]
            d0 = x[i, 0] - x[j, 0]
            d1 = x[i, 1] - x[j, 1]
            d2 = x[i, 2] - x[j, 2]
            rsq = d0 * d0 + d1 * d1 + d2 * d2
            if rsq < hsq:
                w = w_of(kernel_id, math.sqrt(rsq), h, pre_w)
                rho[i] += w * (mi if self_mass else mass[j])


def rho_sum(*, kernel_id, x, mass, nlocal, start, nbr, start2, nbr2, h, dim, self_mass, rho):
    """Overwrite ``rho`` (nall,) with the kernel sum for the owned rows (module doc).  ``x`` (nall, 3),
    ``mass`` (nall,) per-atom mass, ``h`` the kernel cutoff, ``dim`` 2 or 3."""
    pre_w = prefactors(kernel_id, h, dim)[0]
    _rho_sum(kernel_id, x, mass, nlocal, x.shape[0], start, nbr, start2, nbr2, float(h), pre_w, bool(self_mass), rho)


@kernel("void(float64[::1], float64[::1], float64[:, ::1], int32[::1], int64[::1], int64, int64, int64, float64)")
def _continuity(rho, drho, gradv, status, mask, groupbit, nlocal, dim, dtf):
    for i in range(nlocal):
        if not (mask[i] & groupbit):
            continue
        if status[i] & (PHASECHECK | NO_INTEGRATION):
            continue
        divu = 0.0
        for a in range(dim):
            divu += gradv[i, a * (1 + dim)]
        rho[i] += dtf * (drho[i] - rho[i] * divu)


def continuity(*, rho, drho, gradv, status, mask, groupbit, nlocal, dim, dtf):
    """One continuity half-update of the owned rows: ``dtf`` is half the timestep (time), ``gradv``
    (nall, dim*dim) from :func:`pshell.kernels.sph.gradients.gradients`, ``drho`` (nall,) from pair
    rheo's rho/damp, ``status`` (nall,) int32 RHEO status bits, ``mask``/``groupbit`` the fix group."""
    _continuity(rho, drho, gradv, status, mask, groupbit, nlocal, dim, float(dtf))
