"""Thermal RHEO kernels (``fix rheo/thermal`` and the ``thermal`` keyword of ``fix rheo``; RHEO_SPEC 3.12,
decision P2).

Rank-local arrays (package conventions: rows ``[0, nlocal)`` owned, ``[nlocal, nall)`` ghosts).
``esph`` energy per atom (energy), ``heatflow`` its rate (energy/time; LAMMPS integrates it into the
energy), ``temperature`` temperature, ``conductivity`` kappa per atom, ``mass`` per atom; per-type
tables (indexed by type, length ntypes + 1): ``cv`` specific heat (energy/(mass temperature)),
``tc`` freezing temperature, ``latent`` latent heat per mass, ``has_tc``/``has_l`` (int32 0/1)
whether the type has Tfreeze / latent/heat.

* Temperature (22Jul2025u4): ``T = e/(m cv)``; with Tc and L and ``T > Tc``:
  ``T = max(Tc, (e/m - L)/cv)``.
* Conduction (pair rheo, every pair within h, fluid or solid): ``alpha = kappa/(rho0[type] cv)``,
  ``alpha_ave`` the mean (or harmonic mean), ``q = 2 alpha_ave (T_i - T_j)/r^2``, a rate of T;
  ``heatflow_i += m_i cv_i (dx.dW_ij) q V_j`` and ``heatflow_j += m_j cv_j (dx.dW_ji) q V_i``, so that
  ``de = m cv dT`` (decision P2; LAMMPS adds the rate of T itself, the same where ``m cv = 1``).
* Energy gradient (compute rheo/grad's ``grade``): ``grade_i -= (e_i - e_j) V_j dW_ij`` (j end:
  ``+=`` with V_i and dW_ji).
* Integration: ``e += dt vshift.grade`` (initial_integrate, not NO_SHIFT), ``e += dtf heatflow``
  (post_integrate and final_integrate, not NO_INTEGRATION; dtf = dt/2 times ftm2v).
* Phase change (post_integrate, types with Tc): ``T > Tc`` melts a solid (phase cleared, MELTING),
  ``T < Tc`` freezes a fluid (SOLID | FREEZING); ``T == Tc`` changes nothing.

The two pair passes compile one variant per kernel id and dimension (and conduction's mean), as the
other pair kernels of this package (:func:`pshell.kernels.jit.variants`).  They run over the half list
(both ends updated; a ghost end collects a partial sum nothing reads) and its owned-ghost complement
(owned end only), in the order of the other kernels of this package, so every owned row's sum is
complete without reverse communication.
"""

import numba
import numpy as np

from ...state.status import FREEZING, MELTING, NO_INTEGRATION, NO_SHIFT, PHASECHECK, PHASEMASK, SOLID
from ..jit import kernel, lazy_kernel, uidx, variants
from .binder import by_name
from .interface import NO_INTERFACE, pair_volumes, row_volumes
from .pairs import pair_gradient


_TABLES = "float64[::1], float64[::1], float64[::1], int32[::1], int32[::1]"


@kernel("void(float64[::1], float64[::1], int32[::1], int64, " + _TABLES + ", float64[::1])")
def _temperature(esph, mass, atype, n, cv, tc, latent, has_tc, has_l, temperature):
    for i in range(n):
        t = atype[i]
        cvi = cv[t]
        ti = esph[i] / (mass[i] * cvi)
        if has_tc[t] and has_l[t] and ti > tc[t]:
            lo = (esph[i] / mass[i] - latent[t]) / cvi
            ti = tc[t] if tc[t] > lo else lo
        temperature[i] = ti


@kernel("int64(float64[::1], float64[::1], float64[::1], int32[::1], int32[::1], int64, float64, "
        + _TABLES + ", float64[::1], int64[::1])")
def _integrate_phase(esph, heatflow, mass, atype, status, n, dtf, cv, tc, latent, has_tc, has_l, temperature,
                     counts):
    counts[0] = 0
    counts[1] = 0
    for i in range(n):
        s = status[i]
        if s & NO_INTEGRATION:
            continue
        t = atype[i]
        cvi = cv[t]
        esph[i] += dtf * heatflow[i]
        ti = esph[i] / (mass[i] * cvi)
        if has_tc[t]:
            if has_l[t] and ti > tc[t]:
                lo = (esph[i] / mass[i] - latent[t]) / cvi
                ti = tc[t] if tc[t] > lo else lo
            if ti > tc[t]:
                if s & SOLID:
                    status[i] = (s & PHASEMASK) | MELTING
                    counts[0] += 1
            elif ti < tc[t]:
                if not (s & SOLID):
                    status[i] = (s & PHASEMASK) | SOLID | FREEZING
                    counts[1] += 1
        temperature[i] = ti
    return counts[0] + counts[1]


@kernel("void(float64[::1], float64[::1], int32[::1], int64, float64)")
def _half_step(esph, heatflow, status, n, dtf):
    for i in range(n):
        if not (status[i] & NO_INTEGRATION):
            esph[i] += dtf * heatflow[i]


@kernel("void(float64[:, ::1], int32[::1], int64, uint8[::1])")
def shifted_rows(vshift, status, n, need):
    """need[i] = 1 for the owned rows [0, n) the shifting term of the energy reads (a shift velocity
    with a nonzero component, no NO_SHIFT), else 0: the rows whose energy gradient is wanted."""
    for i in range(n):
        moving = vshift[i, 0] != 0.0 or vshift[i, 1] != 0.0 or vshift[i, 2] != 0.0
        need[i] = 1 if moving and not (status[i] & NO_SHIFT) else 0


@kernel("void(float64[::1], float64[:, ::1], float64[:, ::1], int32[::1], int64, int64, float64)")
def _shift_energy(esph, vshift, grade, status, n, dim, dt):
    for i in range(n):
        if status[i] & NO_SHIFT:
            continue
        for a in range(dim):
            esph[i] += dt * vshift[i, a] * grade[i, a]


@numba.njit(inline="always", fastmath=False)
def _energy_gradient_body(kernel_id, dim, interface, x, esph, rho, mass, nlocal, nall, pairs, need, grade, status,
                          atype, rho0):
    tstart, tmid, pj, tr, tw, twp, twpr, dwi, dwj = pairs
    for i in range(nall):
        for a in range(dim):
            grade[i, a] = 0.0
    vol = row_volumes(interface, mass, rho, nall)
    for i in range(nlocal):
        mid = tmid[i]
        for kk in range(tstart[i], tstart[i + 1]):
            uk = uidx(kk)
            uj = uidx(pj[uk])
            both = kk < mid
            # a pair adds nothing to rows nobody reads, nor where the energies are equal
            if not (need[i] or (both and need[uj])) or esph[i] == esph[uj]:
                continue
            d0, d1, d2, wi0, wi1, wi2, wj0, wj1, wj2 = pair_gradient(kernel_id, x, i, uj, uk, twpr, dwi, dwj)
            voli, volj = pair_volumes(interface, i, uj, (status[i] & PHASECHECK) == 0, (status[uj] & PHASECHECK) == 0,
                                      vol, rho, mass, atype, rho0)
            de = esph[i] - esph[uj]
            se = de * volj
            grade[i, 0] -= se * wi0
            grade[i, 1] -= se * wi1
            if dim == 3:
                grade[i, 2] -= se * wi2
            if not both:
                continue
            te = de * voli
            grade[uj, 0] += te * wj0
            grade[uj, 1] += te * wj1
            if dim == 3:
                grade[uj, 2] += te * wj2


@numba.njit(inline="always", fastmath=False)
def _conduction_body(kernel_id, dim, harmonic, interface, x, rho, mass, temperature, alpha, atype, cv, nlocal, nall,
                     pairs, heatflow, status, rho0):
    tstart, tmid, pj, tr, tw, twp, twpr, dwi, dwj = pairs
    vol = row_volumes(interface, mass, rho, nall)
    for i in range(nlocal):
        ti = uidx(atype[i])
        mcvi = mass[i] * cv[ti]
        ai = alpha[i]
        mid = tmid[i]
        # row i's sum in a register, from what earlier rows added to it, stored after its pairs: no other
        # term reaches row i meanwhile (j != i), so these are the additions of summing in memory
        hi = heatflow[i]
        for kk in range(tstart[i], tstart[i + 1]):
            uk = uidx(kk)
            uj = uidx(pj[uk])
            if temperature[i] == temperature[uj]:      # q = 0: both ends gain exactly nothing
                continue
            d0, d1, d2, wi0, wi1, wi2, wj0, wj1, wj2 = pair_gradient(kernel_id, x, i, uj, uk, twpr, dwi, dwj)
            rinv = 1.0 / tr[uk]
            tj = uidx(atype[uj])
            voli, volj = pair_volumes(interface, i, uj, (status[i] & PHASECHECK) == 0, (status[uj] & PHASECHECK) == 0,
                                      vol, rho, mass, atype, rho0)
            dotij = d0 * wi0 + d1 * wi1 + d2 * wi2
            aj = alpha[uj]
            if harmonic:
                aave = 2.0 * ai * aj / (ai + aj)
            else:
                aave = 0.5 * (ai + aj)
            q = 2.0 * aave * (temperature[i] - temperature[uj]) * rinv * rinv
            hi += dotij * q * volj * mcvi
            if kk < mid:
                dotji = d0 * wj0 + d1 * wj1 + d2 * wj2
                heatflow[uj] += dotji * q * voli * (mass[uj] * cv[tj])
        heatflow[i] = hi


@variants
def _energy_gradient_for(kernel_id, dim, interface):
    @lazy_kernel
    def run(x, esph, rho, mass, nlocal, nall, pairs, need, grade, status, atype, rho0):
        _energy_gradient_body(kernel_id, dim, interface, x, esph, rho, mass, nlocal, nall, pairs, need, grade, status,
                              atype, rho0)
    return run


@variants
def _conduction_for(kernel_id, dim, harmonic, interface):
    @lazy_kernel
    def run(x, rho, mass, temperature, alpha, atype, cv, nlocal, nall, pairs, heatflow, status, rho0):
        _conduction_body(kernel_id, dim, harmonic, interface, x, rho, mass, temperature, alpha, atype, cv, nlocal,
                         nall, pairs, heatflow, status, rho0)
    return run


@kernel("int64(float64[:, ::1], int64[::1], int32[::1], int64, int64[::1], int32[::1], int64[::1], int32[::1], "
        "float64, int64[::1], int64[::1])")
def _freeze_pairs(x, tag, status, nlocal, start, nbr, start2, nbr2, cutsq, a_out, b_out):
    m = 0
    cap = a_out.shape[0]
    for i in range(nlocal):
        si = status[i]
        if not (si & SOLID):
            continue
        for pas in range(2):
            if pas == 0:
                k0 = start[i]
                k1 = start[i + 1]
            else:
                k0 = start2[i]
                k1 = start2[i + 1]
            for kk in range(k0, k1):
                j = nbr[kk] if pas == 0 else nbr2[kk]
                sj = status[j]
                if not (sj & SOLID):
                    continue
                if not ((si | sj) & FREEZING):
                    continue
                lower_i = tag[i] < tag[j]
                # an owned-ghost pair is made by the owner of its lower tag; an owned pair once
                if not (lower_i or (pas == 0 and j < nlocal)):
                    continue
                lo = i if lower_i else j
                hi = j if lower_i else i
                d0 = x[lo, 0] - x[hi, 0]
                d1 = x[lo, 1] - x[hi, 1]
                d2 = x[lo, 2] - x[hi, 2]
                if d0 * d0 + d1 * d1 + d2 * d2 > cutsq:
                    continue
                if m < cap:
                    a_out[m] = lo
                    b_out[m] = hi
                m += 1
    return m


@kernel("void(float64[::1], float64[::1], float64[::1], int32[::1], int64, float64[::1])")
def _diffusivity(conductivity, rho0, cv, atype, n, alpha):
    """alpha = kappa / (rho0 cv) of rows [0, n), rho0 and cv of each row's type (length^2/time)."""
    for i in range(n):
        t = atype[i]
        alpha[i] = conductivity[i] / (rho0[t] * cv[t])


@kernel("void(float64[::1], int32[::1], int64, float64[::1])")
def rows_of_type(table, atype, n, out):
    """out[i] = table[atype[i]] for rows [0, n) (a per-type constant as a per-atom field)."""
    for i in range(n):
        out[i] = table[atype[i]]


temperature = by_name(_temperature)
temperature.__doc__ = """temperature(*, esph, mass, atype, n, cv, tc, latent, has_tc, has_l, temperature): T of rows
[0, n) (module doc)."""
integrate_phase = by_name(_integrate_phase)
integrate_phase.__doc__ = """integrate_phase(*, esph, heatflow, mass, atype, status, n, dtf, cv, tc, latent, has_tc,
has_l, temperature, counts): post_integrate of rows [0, n): e += dtf heatflow, T, phase change;
counts[0] = atoms melted, counts[1] = frozen (int64 (2,)); returns their sum."""
half_step = by_name(_half_step)
half_step.__doc__ = """half_step(*, esph, heatflow, status, n, dtf): e += dtf heatflow (not NO_INTEGRATION)."""
shift_energy = by_name(_shift_energy)
shift_energy.__doc__ = """shift_energy(*, esph, vshift, grade, status, n, dim, dt): e += dt vshift.grade
(not NO_SHIFT)."""


def energy_gradient(*, pairs, x, esph, rho, mass, nlocal, dim, need, grade, interface=None):
    """grade (nall, dim) of the owned rows with ``need`` (uint8 (nall,), ghost rows 0), zero elsewhere
    (energy/length), over the pair table ``pairs`` (:class:`pshell.kernels.sph.pairs.PairTable`,
    filled at these positions and corrected).  A needed row's sum is that of all its pairs, in the
    same order.  ``interface``: None, or the correction tuple of ``interface/reconstruct``
    (:meth:`pshell.styles.rheo_sph.RheoSPH.interface_args`): the volumes use the corrected densities."""
    status, atype, _, rho0, _, _ = interface or NO_INTERFACE
    _energy_gradient_for(pairs.kernel_id, dim, interface is not None)(x, esph, rho, mass, nlocal, x.shape[0],
                                                                      pairs.arrays(), need, grade, status, atype, rho0)


def conduction(*, pairs, x, rho, mass, temperature, conductivity, atype, rho0, cv, nlocal, dim, harmonic_means,
               heatflow, status=None):
    """Add the conduction of every pair of the table ``pairs`` (the pairs within h) to ``heatflow``
    (nall,), complete for the owned rows.  ``rho0``, ``cv`` per type; every other array (at least
    nall rows) with current ghost rows.  ``status`` (nall,) given: ``interface/reconstruct``, the
    volumes use the corrected densities (:func:`pshell.kernels.sph.interface.pair_rho`)."""
    rho0 = np.asarray(rho0, dtype=np.float64)
    # the diffusivity of each row once, not at each of its pairs (the same division)
    alpha = np.empty(pairs.nall)
    _diffusivity(conductivity, rho0, cv, atype, pairs.nall, alpha)
    interface = status is not None
    _conduction_for(pairs.kernel_id, dim, bool(harmonic_means), interface)(
        x, rho, mass, temperature, alpha, atype, cv, nlocal, pairs.nall, pairs.arrays(), heatflow,
        status if interface else NO_INTERFACE[0], rho0)


def freeze_pairs(*, x, tag, status, nlocal, start, nbr, start2, nbr2, cut, a, b):
    """Pairs to bond on freezing: both SOLID, at least one FREEZING, distance (lower tag minus higher)
    ``<= cut``; each pair once over all ranks (the rank owning the lower tag).  Fills ``a`` (lower tag's
    row, owned) and ``b`` (the partner's row) up to their length; returns the number of pairs (call
    again with larger arrays when it exceeds it)."""
    return _freeze_pairs(x, tag, status, nlocal, start, nbr, start2, nbr2, float(cut) * float(cut), a, b)
