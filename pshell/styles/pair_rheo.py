"""``pair_style rheo cut [rho/damp xi] [artificial/visc zeta] [harmonic/means] [conservative yes|no]``.

The SPH forces of the RHEO fluid (RHEO_SPEC 3.7, :mod:`pshell.kernels.sph.pair_rheo`): pressure,
viscosity, artificial viscosity (``zeta``, dimensionless), delta-SPH density diffusion (``xi``,
length^2/time), on every pair within ``cut`` (length), which must equal fix
rheo's h.  ``pair_coeff * *`` takes no coefficients.  The force law is LAMMPS 22Jul2025u4's (one
volume factor per side: not equal and opposite when densities differ, pshell decision P1);
``conservative yes`` is pshell's option of the V_i V_j form with equal and opposite forces.

The thermo virial is the rank-independent per-end form (each owned end adds 1/2 dx (x) f_end); LAMMPS
tallies an orientation-dependent residual instead, so ``press`` differs from LAMMPS's by that term
(docs/commands.md).  As LAMMPS forms its virial only when vflag asks, the kernel forms it only on the
steps that may read it (:meth:`pshell.simulation.Simulation.virial_due`): 12-15% of the kernel's
time on the other steps.  Forces are complete on the owned rows (half list plus its owned-ghost
complement); the ghost rows the kernel touches are put back as they were, so the reverse pass adds
nothing twice.
"""

import numpy as np

from ..deck.args import need, to_float, yes_no
from ..errors import DeckError
from .base import register
from .pair import Pair


@register("pair", "rheo")
class PairRheo(Pair):
    """SPH pair forces of ``fix rheo``'s fluid (rank-local; no reverse communication needed)."""

    def __init__(self, sim, args):
        super().__init__(sim, args)
        need(args, 1, "pair_style rheo CUTOFF [rho/damp XI] [artificial/visc ZETA] [harmonic/means] "
                      "[conservative yes|no]")
        self.cut = to_float(args[0], "pair rheo cutoff")
        if not self.cut > 0:
            raise DeckError(f"pair_style rheo: cutoff must be > 0, got {self.cut:g}")
        self.rho_damp = None
        self.artificial_visc = None
        self.harmonic_means = False
        self.conservative = False
        i = 1
        while i < len(args):
            kw = args[i]
            if kw in ("rho/damp", "artificial/visc"):
                if i + 1 >= len(args):
                    raise DeckError(f"pair_style rheo: expected a value after {kw}")
                val = to_float(args[i + 1], kw)
                if not (val >= 0 and np.isfinite(val)):
                    raise DeckError(f"pair_style rheo: {kw} must be a finite number >= 0, got {val:g}")
                if kw == "rho/damp":
                    self.rho_damp = val
                else:
                    self.artificial_visc = val
                i += 2
            elif kw == "harmonic/means":
                self.harmonic_means = True
                i += 1
            elif kw == "conservative":
                if i + 1 >= len(args):
                    raise DeckError("pair_style rheo: expected yes or no after conservative")
                self.conservative = yes_no(args[i + 1], "conservative")
                i += 2
            else:
                raise DeckError(f"pair_style rheo: unknown keyword '{kw}' (expected rho/damp, artificial/visc, "
                                f"harmonic/means or conservative)")
        self.rheo = None
        self.pressure_fix = None

    def coeff(self, sim, args):
        if len(args) != 2 or args[0] != "*" or args[1] != "*":
            raise DeckError("pair_coeff for pair rheo: expected '* *' and no coefficients")
        for i in range(1, sim.ntypes + 1):
            for j in range(i, sim.ntypes + 1):
                self.coeffs[(i, j)] = []

    def conserves_momentum(self):
        """LAMMPS's form (V_j on i's force, V_i on j's) is not antisymmetric; ``conservative yes`` is."""
        return self.conservative

    def ghost_forces(self):
        """The owned rows are complete (the pair table's complement pairs) and the ghost rows are put
        back as they were when another style's ghost forces are reversed (:class:`GhostRows`):
        nothing for the reverse pass."""
        return False

    def cutoff(self):
        return self.cut

    def init(self, sim):
        if not self.coeffs:
            raise DeckError("pair rheo: no pair_coeff (use pair_coeff * *)")
        rheo = sim.fix_by_style("rheo")
        if not rheo:
            raise DeckError("pair rheo needs a fix rheo")
        pressure = sim.fix_by_style("rheo/pressure")
        if not pressure:
            raise DeckError("pair rheo needs a fix rheo/pressure")
        if rheo[0].h != self.cut:
            raise DeckError(f"pair rheo: cutoff {self.cut:g} differs from fix {rheo[0].id} rheo's h = "
                            f"{rheo[0].h:g} (they must be equal)")
        if not sim.comm_vel:
            raise DeckError("pair rheo needs ghost velocities: use comm_modify vel yes")
        if rheo[0].interface and self.conservative:
            raise DeckError(f"pair rheo conservative yes cannot be combined with fix {rheo[0].id} rheo "
                            f"interface/reconstruct (LAMMPS's force law only)")
        self.rheo, self.pressure_fix = rheo[0], pressure[0]
        self._vir = np.zeros(6)
        from ..kernels.sph.pair_rheo import pair_rheo     # compiled only by scenes with this style
        self._kernel = pair_rheo

    def compute(self, sim):
        pair_rheo = self._kernel
        fix, p = self.rheo, sim.particles
        vir = self._vir
        vir[:] = 0.0
        csq_atom = None
        if self.pressure_fix.table.variable_csq:
            from ..kernels.sph import eos
            csq_atom = np.zeros(p.nall)
            eos.sound_speed_sq(esph=p.esph, mass=p.mass, atype=p.type, n=p.nall, table=self.pressure_fix.table,
                               csq=fix.csq, out=csq_atom)
        iface = fix.sph.interface_args(p)
        pcorr = fp_store = None
        if iface is not None:
            pcorr = fix.sph.solid_pressure(sim)
            fp_store = p.fp_store
            fp_store[:p.nall] = 0.0
        keep = GhostRows(sim, ("f", "drho"))
        pair_rheo(pairs=fix.sph.current_pairs(sim), x=p.x, v=p.v, rho=p.rho, mass=p.mass, type=p.type,
                  status=p.status, pressure=p.pressure, viscosity=p.viscosity, rho0=fix.rho0, csq=fix.csq,
                  gradv=p.gradv, gradr=p.gradr, nlocal=p.nlocal, dim=sim.box.dimension, f=p.f, drho=p.drho,
                  artificial_visc=self.artificial_visc,
                  rho_damp=self.rho_damp, harmonic_means=self.harmonic_means, conservative=self.conservative,
                  csq_atom=csq_atom, virial=vir if sim.virial_wanted else None, interface=iface, pcorr=pcorr,
                  fp_store=fp_store)
        keep.restore()
        if fix.thermal_fix is not None:
            fix.thermal_fix.conduction(sim, self.harmonic_means)
        sim.tally_pair_virial(vir)


class GhostRows:
    """The ghost rows of some fields, saved before a style whose owned sums are complete writes partial
    sums there, and put back after it, so the reverse pass adds only what other styles left.  When no
    force style leaves forces on ghosts (``sim.ghost_forces()`` false) there is no reverse pass and
    nothing reads those rows before the next force_clear: nothing is saved (the rows keep the partial
    sums)."""

    def __init__(self, sim, names):
        p = sim.particles
        n, nall = p.nlocal, p.nall
        self.saved = ([(getattr(p, name), getattr(p, name)[n:nall].copy()) for name in names]
                      if sim.ghost_forces() else ())
        self.n, self.nall = n, nall

    def restore(self):
        for arr, rows in self.saved:
            arr[self.n:self.nall] = rows
