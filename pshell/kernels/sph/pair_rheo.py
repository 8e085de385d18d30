"""``pair_style rheo cut [rho/damp xi] [artificial/visc zeta] [harmonic/means] [conservative yes]``
(RHEO_SPEC 3.7 in its 22Jul2025u4 form, the rho/damp of 3.4, decision P1).  The conduction that LAMMPS
adds in the same pair loop is :func:`pshell.kernels.sph.thermal.conduction`.

Rank-local arrays (package conventions): pairs from the half list add to both ends (a ghost end
collects a partial sum nothing reads), complement pairs to their owned end only, so the owned rows of
``f`` and ``drho`` are complete without reverse communication.  The pairs within h and their kernel
gradients come from the step's :class:`pshell.kernels.sph.pairs.PairTable`.  Every ghost row read
(x, v, rho, mass, type, status, pressure, viscosity, gradv, gradr) must be current.

Per pair (dx = x_i - x_j, r < h; fluid = not ``status & PHASECHECK``; in 2D the velocities' z
components do not enter, as LAMMPS copies only ``v[a]``, ``a < dim``, into zeroed vectors, so
``v_i - v_j`` and ``du`` have no z component and the viscous force none either):

- force if either end is fluid.  ``fp = P_i + P_j``; with artificial/visc, ``du = v_i - v_j - 1/2 (gradv_i +
  gradv_j) dx``, ``mu = min(0, (du.dx)(3/h) / (r^2 (3/h)^2 + 0.01))``, ``fp += zeta (-2 cs_ave mu + mu^2)
  (rho_i + rho_j)`` with ``cs_ave`` the mean of the two sound speeds; ``eta = (eta_i + eta_j)/2`` or
  ``2 eta_i eta_j/(eta_i + eta_j)`` (harmonic/means).
  LAMMPS law (default): ``f_i += -fp V_j dW_ij + 2 eta V_j (v_i - v_j)(dx.dW_ij)/r^2`` and
  ``f_j -= fp V_i dW_ji - 2 eta V_i (v_i - v_j)(dx.dW_ji)/r^2``: the textbook pair force divided by
  the volume of the end it acts on, so not equal and opposite when rho_i != rho_j (section 4 item 1).
  ``conservative yes`` (P1): ``F = -fp V_i V_j g + 2 eta V_i V_j (v_i - v_j)(dx.g)/r^2`` with the
  antisymmetric gradient ``g = (dW_ij - dW_ji)/2`` (= dW_ij for the plain kernels), ``f_i += F``,
  ``f_j -= F``: momentum is conserved to round-off for every kernel.
- rho/damp if both ends are fluid: order 0 (quintic, Wendland, RK0)
  ``D = 2 xi ((rho_j - rho0_j) - (rho_i - rho0_i)) W'/r``, ``drho_i -= D V_j``, ``drho_j += D V_i``;
  order >= 1 (RK1, RK2) ``psi = rho_j - rho_i + 1/2 (gradr_i + gradr_j).dx``,
  ``drho_i += 2 xi psi (-(dx.dW_ij)/r^2) V_j``, ``drho_j += 2 xi (-psi) ((dx.dW_ji)/r^2) V_i``.

Virial (6 components xx, yy, zz, xy, xz, yz; energy units), two forms, both cheap:

- ``virial``: each end adds ``1/2 (x_end - x_other) (x) f_end`` of the pair (owned ends only, so a
  sum over ranks counts every end once and is rank independent).  For equal and opposite forces it is
  the usual ``sum_pairs dx (x) f_i``.
- ``virial_lammps``: what LAMMPS 22Jul2025u4 tallies (two ev_tally_xyz calls, ``(dx, f_i)`` and
  ``(-dx, -f_j)``, newton off): ``dx (x) (f_i + f_j)`` for a pair of two owned atoms, ``1/2 dx (x) f_i``
  for the owned end of an owned-ghost pair.  It is the residual of the non-conservative law and
  changes sign with the pair's orientation (i = the lower LAMMPS local index), so it matches LAMMPS's
  ``thermo press`` only when the half list is oriented as LAMMPS's (1 rank, its atom order; measured
  exact on tests/data/sph_lammps); it is 0 with ``conservative yes``.

On a planar table (:attr:`pshell.kernels.sph.pairs.PairTable.planar`: 2D, every z equal) every dz is
an exact +0, so the z terms of r^2, of the dot products with dx and of mu are left out, and the z
components of the forces are not added (they are sums of +-0; ``fix enforce2d`` zeroes f_z after the
force pass, as it does in LAMMPS).  The values are the same; at most the sign of an exactly zero
term can differ.  The virial keeps its z terms.

With ``interface/reconstruct`` (3.7 step 4, 3.11): for a fluid-solid pair the solid end's velocity,
density and pressure are corrected (:mod:`.interface`; the pressure from the corrected density), there
is no artificial viscosity, both ends get the wall repulsion ``fmag dx`` with
``fmag = (chi_s - 0.9)(h/2 - r) rho0_s cs_ave^2 h / r`` when ``chi_s > 0.9`` and ``r < h/2``, and the
pressure part of each end's force (``-fp V_j dW_ij``, ``-fp V_i dW_ji``) is added to ``fp_store``;
solid-solid pairs have no force.
"""

import math

import numba
import numpy as np

from ...state.status import PHASECHECK
from ..jit import lazy_kernel, uidx, variants
from .interface import NO_INTERFACE, pair_rho, pair_v, row_volumes
from .pairs import add_virial, pair_gradient
from .smoothing import RK1, RK2

EPSILON = 1e-2


@numba.njit(inline="always", fastmath=False)
def _pair_rheo_body(kernel_id, dim, planar, interface, flags, x, v, rho, mass, type_, status, pressure, viscosity, rho0,
                    cs_type, csq_atom, gradv, gradr, nlocal, nall, pairs, h, av, rho_damp, f, drho, virial, iface, pcorr,
                    fp_store):
    do_av, do_damp, harmonic, conservative, variable_csq, do_virial, do_virial_lammps = flags
    chi = iface[2]
    wall_max = iface[5]
    lap_order = 1 if kernel_id == RK1 or kernel_id == RK2 else 0
    tstart, tmid, pj, tr, tw, twp, twpr, dwi, dwj = pairs
    hinv3 = (1.0 / h) * 3.0
    # the virial in registers (stored into ``virial`` at the end): slots 0-5 pshell's form, 6-11 LAMMPS's
    w0 = w1 = w2 = w3 = w4 = w5 = w6 = w7 = w8 = w9 = w10 = w11 = 0.0
    vol = row_volumes(interface, mass, rho, nall)
    for i in range(nlocal):
        ti = uidx(type_[i])
        fluid_i = (status[i] & PHASECHECK) == 0
        voli = mass[i] / rho[i] if interface else vol[i]
        cs_i = math.sqrt(csq_atom[i]) if variable_csq else cs_type[ti]
        mid = tmid[i]
        for kk in range(tstart[i], tstart[i + 1]):
            uk = uidx(kk)
            j = pj[uk]
            uj = uidx(j)
            both = kk < mid
            tj = uidx(type_[uj])
            fluid_j = (status[uj] & PHASECHECK) == 0
            if not (fluid_i or fluid_j):      # solid-solid: no force, no rho/damp
                continue
            d0, d1, d2, wi0, wi1, wi2, wj0, wj1, wj2 = pair_gradient(kernel_id, x, i, uj, uk, twpr, dwi, dwj)
            r = tr[uk]
            rinv = 1.0 / r
            if planar:
                rsq = d0 * d0 + d1 * d1
                dotij = d0 * wi0 + d1 * wi1
                dotji = d0 * wj0 + d1 * wj1
            else:
                rsq = d0 * d0 + d1 * d1 + d2 * d2
                dotij = d0 * wi0 + d1 * wi1 + d2 * wi2
                dotji = d0 * wj0 + d1 * wj1 + d2 * wj2
            if interface:
                # the solid end's v, rho and p as the fluid end sees them, and the wall repulsion fmag
                vi0, vi1, vi2, vj0, vj1, vj2 = pair_v(i, uj, fluid_i, fluid_j, v, chi, h, wall_max)
                rhoi, rhoj = pair_rho(i, uj, fluid_i, fluid_j, rho, type_, rho0)
                p_i = pressure[i] if fluid_i else pcorr[i]
                p_j = pressure[uj] if fluid_j else pcorr[uj]
                cs_j = math.sqrt(csq_atom[uj]) if variable_csq else cs_type[tj]
                cs_ave = 0.5 * (cs_i + cs_j)
                csq_ave = cs_ave * cs_ave
                fmag = 0.0
                solid = j if fluid_i else i
                if fluid_i != fluid_j and chi[solid] > 0.9 and r < h * 0.5:
                    fmag = (chi[solid] - 0.9) * (h * 0.5 - r) * rho0[type_[solid]] * csq_ave * h * rinv
                fs0 = fmag * d0
                fs1 = fmag * d1
                fs2 = fmag * d2
                volp = mass[i] / rhoi
                volj = mass[uj] / rhoj
                fp = p_i + p_j
                dv0 = vi0 - vj0
                dv1 = vi1 - vj1
                dv2 = vi2 - vj2
            else:
                rhoi = rho[i]
                rhoj = rho[uj]
                volp = voli
                volj = vol[uj]
                fp = pressure[i] + pressure[uj]
                dv0 = v[i, 0] - v[uj, 0]
                dv1 = v[i, 1] - v[uj, 1]
                dv2 = v[i, 2] - v[uj, 2]
            if dim == 2:
                dv2 = 0.0         # LAMMPS's v_i, v_j have no z in 2D (module doc)
            if harmonic:
                eta = 2.0 * viscosity[i] * viscosity[uj] / (viscosity[i] + viscosity[uj])
            else:
                eta = 0.5 * (viscosity[i] + viscosity[uj])
            # with interface/reconstruct no artificial viscosity between a fluid and a solid
            if do_av and (not interface or (fluid_i and fluid_j)):
                cs_j = math.sqrt(csq_atom[uj]) if variable_csq else cs_type[tj]
                cs_ave = 0.5 * (cs_i + cs_j)
                du0 = dv0
                du1 = dv1
                du2 = dv2
                for b in range(dim):
                    db = d0 if b == 0 else (d1 if b == 1 else d2)
                    du0 -= 0.5 * (gradv[i, b] + gradv[uj, b]) * db
                    du1 -= 0.5 * (gradv[i, dim + b] + gradv[uj, dim + b]) * db
                    if dim == 3:
                        du2 -= 0.5 * (gradv[i, 6 + b] + gradv[uj, 6 + b]) * db
                mu = (du0 * d0 + du1 * d1 if planar else du0 * d0 + du1 * d1 + du2 * d2) * hinv3
                # a pair moving apart (numerator >= 0, -0.0 included) has min(0, mu) = 0 whatever the
                # positive denominator: no division then.  The same qav bits, as min(0.0, -0.0) and
                # 0.0 give the same -2 cs mu + mu^2 = +0.0; a NaN numerator takes the full form.
                if mu >= 0.0:
                    mu = 0.0
                else:
                    mu /= rsq * hinv3 * hinv3 + EPSILON
                    mu = min(0.0, mu)
                qav = av * (-2.0 * cs_ave * mu + mu * mu)
                fp += qav * (rhoj + rhoi)
            if conservative:
                g0 = 0.5 * (wi0 - wj0)
                g1 = 0.5 * (wi1 - wj1)
                g2 = 0.5 * (wi2 - wj2)
                dotg = d0 * g0 + d1 * g1 + d2 * g2
                vv = volp * volj
                s1 = -fp * vv
                s2 = 2.0 * eta * vv
                fi0 = s1 * g0 + s2 * dv0 * dotg * rinv * rinv
                fi1 = s1 * g1 + s2 * dv1 * dotg * rinv * rinv
                fi2 = s1 * g2 + s2 * dv2 * dotg * rinv * rinv
                fj0 = -fi0
                fj1 = -fi1
                fj2 = -fi2
            else:
                s1 = -fp * volj
                s2 = 2.0 * eta * volj
                fi0 = s1 * wi0 + s2 * dv0 * dotij * rinv * rinv
                fi1 = s1 * wi1 + s2 * dv1 * dotij * rinv * rinv
                fi2 = s1 * wi2 + s2 * dv2 * dotij * rinv * rinv
                t1 = fp * volp
                t2 = 2.0 * eta * volp
                fj0 = -(t1 * wj0 - t2 * dv0 * dotji * rinv * rinv)
                fj1 = -(t1 * wj1 - t2 * dv1 * dotji * rinv * rinv)
                fj2 = -(t1 * wj2 - t2 * dv2 * dotji * rinv * rinv)
                if interface:
                    # the pressure part of each end's force, for the solid density reconstruction
                    fp_store[i, 0] += s1 * wi0
                    fp_store[i, 1] += s1 * wi1
                    fp_store[i, 2] += s1 * wi2
                    if both:
                        fp_store[uj, 0] -= t1 * wj0
                        fp_store[uj, 1] -= t1 * wj1
                        fp_store[uj, 2] -= t1 * wj2
                    fi0 = fs0 + fi0
                    fi1 = fs1 + fi1
                    fi2 = fs2 + fi2
                    fj0 -= fs0
                    fj1 -= fs1
                    fj2 -= fs2
            f[i, 0] += fi0
            f[i, 1] += fi1
            if not planar:
                f[i, 2] += fi2
            if both:
                f[uj, 0] += fj0
                f[uj, 1] += fj1
                if not planar:
                    f[uj, 2] += fj2
            if do_virial:
                w0 += 0.5 * d0 * fi0
                w1 += 0.5 * d1 * fi1
                w2 += 0.5 * d2 * fi2
                w3 += 0.5 * d0 * fi1
                w4 += 0.5 * d0 * fi2
                w5 += 0.5 * d1 * fi2
                if both and j < nlocal:
                    w0 -= 0.5 * d0 * fj0
                    w1 -= 0.5 * d1 * fj1
                    w2 -= 0.5 * d2 * fj2
                    w3 -= 0.5 * d0 * fj1
                    w4 -= 0.5 * d0 * fj2
                    w5 -= 0.5 * d1 * fj2
            if do_virial_lammps:
                if both and j < nlocal:
                    # LAMMPS (second ev_tally_xyz with -dx and -f_j): dx (x) f_j in slots 6..11
                    w6 += d0 * fi0 + d0 * fj0
                    w7 += d1 * fi1 + d1 * fj1
                    w8 += d2 * fi2 + d2 * fj2
                    w9 += d0 * fi1 + d0 * fj1
                    w10 += d0 * fi2 + d0 * fj2
                    w11 += d1 * fi2 + d1 * fj2
                else:
                    w6 += 0.5 * d0 * fi0
                    w7 += 0.5 * d1 * fi1
                    w8 += 0.5 * d2 * fi2
                    w9 += 0.5 * d0 * fi1
                    w10 += 0.5 * d0 * fi2
                    w11 += 0.5 * d1 * fi2
            if do_damp and fluid_i and fluid_j:
                if lap_order >= 1:
                    gsum = 0.0
                    for a in range(dim):
                        da = d0 if a == 0 else (d1 if a == 1 else d2)
                        gsum += (gradr[i, a] + gradr[uj, a]) * da
                    psi = rhoj - rhoi + 0.5 * gsum
                    fij = -rinv * rinv * dotij
                    drho[i] += 2.0 * rho_damp * psi * fij * volj
                    if both:
                        fji = rinv * rinv * dotji
                        drho[uj] += 2.0 * rho_damp * (-psi) * fji * volp
                else:
                    dd = 2.0 * rho_damp * ((rhoj - rho0[tj]) - (rhoi - rho0[ti])) * rinv * twp[uk]
                    drho[i] -= dd * volj
                    if both:
                        drho[uj] += dd * volp
    if do_virial:
        add_virial(virial, 0, w0, w1, w2, w3, w4, w5)
    if do_virial_lammps:
        add_virial(virial, 6, w6, w7, w8, w9, w10, w11)


@variants
def _pair_rheo_for(kernel_id, dim, planar, interface, do_av, do_damp, harmonic, conservative, variable_csq,
                   do_virial, do_virial_lammps):
    """The kernel with every switch a compile-time constant: with the seven optional terms decided at
    compile time pair rheo ran 17-25% faster than with them tested per pair on the dam-break,
    ice-cube and oxidation states (docs/performance.md),
    and a scene uses one combination."""
    @lazy_kernel
    def run(x, v, rho, mass, type_, status, pressure, viscosity, rho0, cs_type, csq_atom, gradv, gradr, nlocal,
            nall, pairs, h, av, rho_damp, f, drho, virial, iface, pcorr, fp_store):
        _pair_rheo_body(kernel_id, dim, planar, interface,
                        (do_av, do_damp, harmonic, conservative, variable_csq, do_virial, do_virial_lammps),
                        x, v, rho, mass, type_, status, pressure, viscosity, rho0, cs_type, csq_atom, gradv, gradr,
                        nlocal, nall, pairs, h, av, rho_damp, f, drho, virial, iface, pcorr, fp_store)
    return run


_NONE1 = np.zeros(1)
_NONE13 = np.zeros((1, 3))


def pair_rheo(*, pairs, x, v, rho, mass, type, status, pressure, viscosity, rho0, csq, gradv, gradr, nlocal, dim, f,
              drho, artificial_visc=None, rho_damp=None, harmonic_means=False, conservative=False, csq_atom=None,
              virial=None, virial_lammps=None, interface=None, pcorr=None, fp_store=None):
    """Add pair rheo's forces to ``f`` (nall, 3) and its rho/damp rates to ``drho`` (nall,), complete for
    the owned rows.

    ``pairs`` the step's :class:`pshell.kernels.sph.pairs.PairTable` (filled at these positions and
    corrected; its kernel id selects the rho/damp order: 1 for RK1 and RK2 (LAMMPS's laplacian_order
    >= 1 branch), 0 otherwise).  ``x``, ``v`` (nall, 3); ``rho`` density, ``mass`` per-atom mass,
    ``pressure``, ``viscosity`` (dynamic) per atom (nall,); ``type``, ``status`` (nall,) int32;
    ``rho0``, ``csq`` per type (indexed by type, so length ntypes+1) reference density and squared
    sound speed; ``csq_atom`` (nall,) per-atom c^2 replacing ``csq`` for the sound speed (rheo/pressure
    ideal/gas); ``gradv`` (nall, dim*dim), ``gradr`` (nall, dim) from
    :func:`pshell.kernels.sph.gradients.gradients`; ``artificial_visc`` zeta and ``rho_damp`` xi (None:
    off); ``virial`` and ``virial_lammps`` (6,) to add this rank's virial of either form (module doc)
    to.  ``dim`` 2 or 3; the cutoff is the table's h.

    ``interface``: None, or the correction tuple of ``interface/reconstruct``
    (:meth:`pshell.styles.rheo_sph.RheoSPH.interface_args`); then ``pcorr`` (nall,) is the pressure
    of each solid row at its corrected density ``max(rho0, rho)`` and the pressure part of each
    owned end's force is added to ``fp_store`` (nall, 3), which the caller zeroed (module doc).
    The law is LAMMPS's (``conservative`` is not combined with it).
    """
    cs_type = np.sqrt(np.asarray(csq, dtype=np.float64))
    vir = np.zeros(12)
    flags = (artificial_visc is not None, rho_damp is not None, bool(harmonic_means), bool(conservative),
             csq_atom is not None, virial is not None, virial_lammps is not None)
    if interface is not None and conservative:
        raise ValueError("pair_rheo: conservative is not combined with interface/reconstruct")
    run = _pair_rheo_for(pairs.kernel_id, dim, pairs.planar, interface is not None, *flags)
    run(x, v, rho, mass, type, status, pressure, viscosity, np.asarray(rho0, dtype=np.float64), cs_type,
        csq_atom if csq_atom is not None else _NONE1, gradv, gradr, nlocal, pairs.nall, pairs.arrays(), pairs.h,
        float(artificial_visc or 0.0), float(rho_damp or 0.0), f, drho, vir, interface or NO_INTERFACE,
        _NONE1 if pcorr is None else pcorr, _NONE13 if fp_store is None else fp_store)
    if virial is not None:
        virial += vir[:6]
    if virial_lammps is not None:
        virial_lammps += vir[6:]
