"""The SPH solver behind ``fix rheo`` when the scene has ``pair_style rheo`` (RHEO_SPEC section 2.1).

:class:`RheoSPH` holds the fix's SPH settings and runs its parts of the timestep, in LAMMPS's order:

* ``initial_integrate``: half kick (not NO_INTEGRATION), v and rho to the ghosts, gradients at the old
  positions with the half-kicked v and the previous step's kernel corrections, drift, continuity
  (unless rho/sum), shifting with the previous step's vshift;
* ``pre_force``: coordination, rho/sum, kernel corrections (RK), gradients at the new positions (to
  the ghosts), vshift (with ``scale/cross/type`` its correction at interfaces between atom types),
  clearing the temporary status bits, surface detection and the surface correction of vshift;
* ``final_integrate``: half kick and continuity with the pre_force gradients and the new drho, and
  the density check.

The row updates (kick, drift, continuity, shift, check) are parts of one kernel, a variant of
:func:`pshell.kernels.sph.integrate.advance_for` per group of parts that run back to back.

Per-atom state that lives from one step to the next (kernel corrections ``rk_c``/``rk_c0``/``rk_ok``,
``vshift``) is kept in the particle store, so it migrates with its atoms and is restarted: a run
continued from a restart is bitwise the uninterrupted one.  The gradients (``gradv`` row-major
dv_a/dx_b in 1/time, ``gradr`` in mass/length^(dim+1)) are fields too, so one message carries them to
the ghosts (pre_force forms gradr, and sends it, only for the RK1 and RK2 kernels, whose rho/damp reads
it; the early gradients of initial_integrate always form both).  All arrays are rank-local; sums over
the owned rows are complete without reverse communication (the half list plus its owned-ghost
complement, :mod:`pshell.kernels.sph`).

The SPH kernels are imported here, and this module is imported only when a scene has a RHEO pair
style, so a shell-only scene compiles and allocates none of it.
"""

import numpy as np

from ..kernels import surface as ksurf
from ..kernels.sph import density as kdens
from ..kernels.sph import eos as keos
from ..kernels.sph import gradients as kgrad
from ..kernels.sph import integrate as kint
from ..kernels.sph import interface as kiface
from ..kernels.sph import pair_sums as kpsums
from ..kernels.sph.pairs import PairTable
from ..kernels.sph import rk as krk
from ..kernels.sph import shift as kshift
from ..kernels.sph import surface as ksph_surf
from ..kernels.sph.smoothing import QUINTIC, RK0, RK1, RK2, WENDLAND_C4, prefactors
from ..state.status import OPTIONSMASK
from .fix_rheo import reads_rheo_property

# the parts of the run's timing table (pshell.timing: inside "modify"), as the breakdown asks
KERNEL = "fluid kernel"          # coordination, rho/sum, RK corrections
GRADIENTS = "fluid gradients"
SURFACE = "fluid surface"        # divergence, labels, normals
SHIFT = "fluid shifting"         # scale/cross/type (the shift itself is a part of the integration pass)
INTEGRATE = "fluid integrate"    # half kicks, drift, continuity, shifting, the density check
COMM = "fluid comm"              # fix rheo's own ghost messages (the step's x/v/status/rho message is "comm")


def _row_mask(need, p):
    """``need`` if it has a row for every owned and ghost atom, else a new uint8 mask of the store's
    capacity (kept by the caller, so a mask is allocated only as the store grows)."""
    return need if len(need) >= p.nall else np.zeros(p.capacity, dtype=np.uint8)


class RheoSPH:
    """SPH passes of one ``fix rheo`` (settings from the fix, arrays in ``sim.particles``)."""

    def __init__(self, sim, fix):
        self.fix = fix
        self.dim = sim.box.dimension
        self.kernel_id = fix.kernel_id
        p = sim.particles
        dim = self.dim
        p.add_field("gradv", np.float64, (dim * dim,), migrate=False, restart=False)
        p.add_field("gradr", np.float64, (dim,), migrate=False, restart=False)
        if self.kernel_id in (RK0, RK1, RK2):
            shape = (1, 1) if self.kernel_id == RK0 else krk.rk_shape(self.kernel_id, dim)
            p.add_field("rk_c", np.float64, shape, border=True)
            p.add_field("rk_c0", np.float64, border=True)
            p.add_field("rk_ok", np.int32, border=True)
        if fix.shift:
            p.add_field("vshift", np.float64, (3,))
        if fix.cross_type is not None:
            # scratch sums of scale/cross/type, complete on owned rows (nothing sent, nothing kept)
            p.add_field("ct", np.float64, migrate=False, restart=False)
            p.add_field("cgradt", np.float64, (3,), migrate=False, restart=False)
            p.add_field("wsame", np.float64, migrate=False, restart=False)
        if fix.detect:
            p.add_field("divr", np.float64)
            p.add_field("gradc", np.float64, (3,), migrate=False, restart=False)
            p.add_field("nsurface", np.float64, (3,))
        self.iface = None
        if fix.interface:
            # fp_store lives from pair rheo to the next step's reconstruction: it migrates, is restarted
            # and goes to new ghosts with their atoms; chi and the two weight sums are recomputed before use
            p.add_field("fp_store", np.float64, (3,), border=True)
            for name in ("chi", "iface_norm", "iface_normwf"):
                p.add_field(name, np.float64, migrate=False, restart=False)
        # W is read by rho/sum, the RK corrections and scale/cross/type; the shift itself reads its own
        # radial factor, which the fill takes in its vectorised pass
        self.pairs = PairTable(self.kernel_id, fix.h, dim,
                               need_w=(fix.rho_sum or self.kernel_id in (RK0, RK1, RK2)
                                       or fix.cross_type is not None),
                               need_shift=fix.shift)
        self._shift_type = np.ones(sim.ntypes + 1, dtype=np.int32)
        for t in fix.shift_exclude:
            self._shift_type[t] = 0
        self._rk_warned = False
        # the gradients at the old positions feed only continuity and shifting (RHEO_SPEC 2.1 step 1)
        self.early_gradients = fix.shift or not fix.rho_sum
        self.want_normals = fix.shift
        # the integration's row passes: the kick alone when the early gradients (or the reconstruction)
        # must see the kicked v, then drift, continuity and shift; after the forces kick, continuity, check
        kick_first = bool(self.early_gradients or fix.interface)
        shift, rho_sum = bool(fix.shift), bool(fix.rho_sum)
        self._kick = kint.advance_for(dim, True, False, False, False, False, False) if kick_first else None
        self._move = kint.advance_for(dim, not kick_first, True, not rho_sum, shift, shift and rho_sum, False)
        self._final = kint.advance_for(dim, True, False, not rho_sum, False, False, True)
        self.early_fields = ("v", "rho")   # to the ghosts before the early gradients
        # pre_force's density gradient is read only by pair rheo's rho/damp of order 1 (the RK1 and RK2
        # kernels); the continuity and shift of the next step read the early gradients' own
        self.late_gradr = self.kernel_id in (RK1, RK2)
        # to the ghosts after pre_force's gradients (+ esph, thermal)
        self.gradient_fields = ("gradv", "gradr") if self.late_gradr else ("gradv",)
        self.energy_gradient = None        # fix rheo/thermal's grade pass, run with the early gradients
        self.early_all_rows = True         # set by init
        self._early_need = np.zeros(0, dtype=np.uint8)
        self.late_all_rows = True          # set by init
        self._late_need = np.zeros(0, dtype=np.uint8)
        self._late_key = None              # (build, nlocal, nall) the mask was made for
        self._late_phase = np.zeros(0, dtype=np.int32)
        self._late_left = 0
        self.surface_gradc_only = False    # set by init
        self._surface_need = np.zeros(0, dtype=np.uint8)

    def init(self, sim):
        """Which optional sums this scene reads: the divergence and normals of surface detection feed
        the shifting correction and ``compute rheo/property/atom surface/divr|surface/n/*`` only, and
        only a compute that something reads counts (the official dam-break deck defines one and
        never reads it)."""
        fix = self.fix
        asked = reads_rheo_property(sim, lambda a: a == "surface/divr" or a.startswith("surface/n/"))
        self.want_normals = fix.shift or asked or fix.detect == "divergence"
        # with coordination labels and no reader of divr or of every normal, the normals of the
        # SURFACE rows (shifting's correction) are all the divergence part is for: only their colour
        # gradient is summed (ksurf.surface_rows, from the coordination of the same pre_force)
        self.surface_gradc_only = fix.detect == "coordination" and not asked
        self.early_all_rows = reads_rheo_property(sim, lambda a: a.startswith("grad/v"))
        # pre_force's sums may leave out the solids with no fluid partner (_late_rows) unless something
        # reads their gradients (a read grad/v, the power-law viscosity of every row), their divergence
        # (divergence labels, a read surface/divr) or their normals (a read surface/n/*), or the
        # reconstruction of interface/reconstruct needs the solid rows
        visc = sim.fix_by_style("rheo/viscosity")
        self.late_all_rows = (self.early_all_rows or asked or fix.detect == "divergence" or bool(fix.interface)
                              or any(f.table.evolve for f in visc))
        if fix.interface:
            self.pressure_fix = sim.fix_by_style("rheo/pressure")[0]
            self.setforce_bits = 0
            for f in sim.fix_by_style("setforce"):
                self.setforce_bits |= f.groupbit
            self.wall_max = np.sqrt(3.0) / 12.0 * fix.h
            self.pre_w_quintic = prefactors(QUINTIC, fix.h, self.dim)[0]

    def interface_args(self, p):
        """The correction arguments of the pair passes with ``interface/reconstruct`` (status, type,
        chi, rho0 per type, h, wall_max = sqrt(3)/12 h), or None without it
        (:mod:`pshell.kernels.sph.interface`)."""
        if not self.fix.interface:
            return None
        return (p.status, p.type, p.chi, self.fix.rho0, self.fix.h, self.wall_max)

    def solid_pressure(self, sim):
        """(nall,) the pressure of each row at the density a fluid neighbour sees, ``max(rho0, rho)``
        (read for the solid rows only; pair rheo's p_j of a solid j with interface/reconstruct)."""
        p = sim.particles
        t = p.type[:p.nall]
        r0 = self.fix.rho0[t]
        rho = p.rho[:p.nall]
        out = np.empty(p.nall)
        self.pressure_fix.pressure_of(sim, np.where(r0 > rho, r0, rho), p.nall, out)
        return out

    def _store_forces(self, sim):
        p = sim.particles
        kiface.store_forces(f=p.f, fp_store=p.fp_store, mass=p.mass, mask=p.mask, setforce_bits=self.setforce_bits,
                            nlocal=p.nlocal)
        sim.exchange.forward("fp_store")

    def _reconstruct(self, sim):
        """chi of every row and the reconstructed density of the solid rows (RHEO_SPEC 3.11), to the
        ghosts."""
        p, fix = sim.particles, self.fix
        table = self.pressure_fix.table
        pnow = np.empty(p.nall)
        self.pressure_fix.pressure_of(sim, p.rho, p.nall, pnow)
        kiface.reconstruct(pairs=self.current_pairs(sim), x=p.x, status=p.status, rho=p.rho, pnow=pnow,
                           fp_store=p.fp_store, nlocal=p.nlocal, pre_w=self.pre_w_quintic, chi=p.chi,
                           norm=p.iface_norm, normwf=p.iface_normwf)

        def density_of(pressure, rows, out):
            esph = p.esph[rows] if p.has("esph") else pressure[:0]
            keos.density(pressure=pressure, esph=esph, mass=p.mass[rows], atype=p.type[rows], n=rows.size,
                         table=table, rho0=fix.rho0, csq=fix.csq, out=out)

        kiface.finish(rho=p.rho, normwf=p.iface_normwf, status=p.status, atype=p.type, nlocal=p.nlocal,
                      rho0=fix.rho0, density_of=density_of)
        sim.exchange.forward(("chi", "rho"))

    # ---- helpers ---------------------------------------------------------------------------------------
    def corrections(self, p):
        """The kernel corrections as the kernels read them (views of the particle store)."""
        k = self.kernel_id
        if k in (QUINTIC, WENDLAND_C4):
            return krk.KernelCorrections.none(k)
        return krk.KernelCorrections(kernel_id=k, cmat=p.rk_c, c0=p.rk_c0, corrected=p.rk_ok)

    def _lists(self, sim):
        start, nbr = sim.neighbor_pairs()
        start2, nbr2 = sim.ghost_pairs()
        return dict(start=start, nbr=nbr, start2=start2, nbr2=nbr2)

    def _fill_pairs(self, sim, coord):
        """The step's pair table at the current positions (coordination into ``coord``)."""
        p = sim.particles
        self.pairs.fill(x=p.x, nlocal=p.nlocal, nall=p.nall, coord=coord, token=(sim.nbuilds, sim.step),
                        **self._lists(sim))

    def current_pairs(self, sim):
        """The pair table, refilled if the positions changed since pre_force filled it (the early
        gradients normally read the previous pre_force's table: same x, same corrections)."""
        if self.pairs.token != (sim.nbuilds, sim.step - 1) and self.pairs.token != (sim.nbuilds, sim.step):
            p = sim.particles
            self._fill_pairs(sim, np.zeros(p.nall, dtype=np.int32))
            self.pairs.correct(x=p.x, corrections=self.corrections(p))
        return self.pairs

    def _gradients(self, sim, need=None):
        p = sim.particles
        kgrad.gradients(pairs=self.current_pairs(sim), x=p.x, v=p.v, rho=p.rho, mass=p.mass, nlocal=p.nlocal,
                        dim=self.dim, gradv=p.gradv, gradr=p.gradr, need=need, interface=self.interface_args(p))

    def _early_rows(self, sim):
        """The rows the early gradients must complete: all, if a gradient is read in mid-step (a
        ``grad/v`` property of compute rheo/property/atom that something reads); else the group's
        fluid rows, which continuity and shifting read before pre_force recomputes every row."""
        if self.early_all_rows:
            return None
        p = sim.particles
        self._early_need = need = _row_mask(self._early_need, p)
        kgrad.fluid_rows(p.status, p.mask, self.fix.groupbit, p.nlocal, p.nall, need)
        return need

    def _late_rows(self, sim):
        """The rows pre_force's sums must complete: all (None) if init found a reader of a solid's sums
        or no row can be left out; else every fluid row and every solid with a fluid partner in the
        neighbour lists (:func:`pshell.kernels.sph.gradients.fluid_adjacent_rows`).  A pair of two
        solids left out adds nothing to vshift, and nothing reads the gradients, divergence or normal
        of those rows, so every value read is bitwise that of the full sums.  The lists reach h plus
        the skin, so the mask is made once per neighbour build and kept while no row changes phase."""
        if self.late_all_rows:
            return None
        p = sim.particles
        key = (sim.nbuilds, p.nlocal, p.nall)
        if key != self._late_key or not kgrad.phases_unchanged(p.status, self._late_phase, p.nall):
            self._late_need = need = _row_mask(self._late_need, p)
            if len(self._late_phase) < p.nall:
                self._late_phase = np.zeros(p.capacity, dtype=np.int32)
            start, nbr = sim.neighbor_pairs()
            start2, nbr2 = sim.ghost_pairs()
            self._late_left = kgrad.fluid_adjacent_rows(start, nbr, start2, nbr2, p.status, p.nlocal, p.nall, need,
                                                        self._late_phase)
            self._late_key = key
        return self._late_need if self._late_left else None

    def _surface_rows(self, sim):
        """The owned rows the coordination labels will make SURFACE (:func:`pshell.kernels.surface.surface_rows`):
        the rows whose normal, and so colour gradient, the shifting's surface correction reads."""
        fix, p = self.fix, sim.particles
        self._surface_need = need = _row_mask(self._surface_need, p)
        ksurf.surface_rows(p.coord, p.status, p.mask, fix.groupbit, p.nlocal, p.nall, fix.zsurf, fix.zsplash, need)
        return need

    # ---- passes ----------------------------------------------------------------------------------------
    def setup(self, sim):
        """LAMMPS's FixRHEO::setup sums rho once more after the set-up forces (RHEO_SPEC 2.2); at the
        same positions that repeats the pre_force sum, except for the solids, whose reconstructed
        density of interface/reconstruct it replaces until the next reconstruction: step-0 output
        shows the sums, as LAMMPS's does.  Without interface/reconstruct nothing is run."""
        fix, p = self.fix, sim.particles
        if fix.interface and fix.rho_sum:
            kdens.rho_sum(pairs=self.current_pairs(sim), mass=p.mass, nlocal=p.nlocal, nall=p.nall,
                          self_mass=fix.self_mass, rho=p.rho)
            sim.exchange.forward("rho")

    def _advance(self, sim, run, dtf):
        """One of the integration's row passes (``run``, a variant of
        :func:`pshell.kernels.sph.integrate.advance_for`) on the owned rows."""
        fix, p = self.fix, sim.particles
        return run(p.x, p.v, p.f, p.mass, p.rho, p.drho, p.vshift if fix.shift else kpsums.NO_VSHIFT, p.gradv, p.gradr,
                   p.status, p.mask, fix.groupbit, p.nlocal, dtf, float(sim.dt))

    def initial_integrate(self, sim):
        """Half kick, the early gradients and reconstruction, then drift, continuity and shifting in one
        row pass (with the kick too when nothing runs between them).  Shifting is timed with the
        integration: it is part of that pass."""
        fix, t = self.fix, sim.timers
        dtf = 0.5 * sim.dt * sim.units.ftm2v
        if self._kick is not None:
            t.start(INTEGRATE)
            self._advance(sim, self._kick, dtf)
            t.stop(INTEGRATE)
            t.start(COMM)
            sim.exchange.forward(self.early_fields)
            t.stop(COMM)
        if fix.interface:
            t.start(KERNEL)
            self._store_forces(sim)
            self._reconstruct(sim)
            t.stop(KERNEL)
        if self.early_gradients:
            t.start(GRADIENTS)
            self._gradients(sim, self._early_rows(sim))
            if self.energy_gradient is not None:
                self.energy_gradient(sim)
            t.stop(GRADIENTS)
        t.start(INTEGRATE)
        self._advance(sim, self._move, dtf)
        t.stop(INTEGRATE)

    def pre_force(self, sim):
        fix, p, ex, t = self.fix, sim.particles, sim.exchange, sim.timers
        n, nall, dim = p.nlocal, p.nall, self.dim
        t.start(KERNEL)
        self._fill_pairs(sim, p.coord)
        if fix.rho_sum:
            kdens.rho_sum(pairs=self.pairs, mass=p.mass, nlocal=n, nall=nall, self_mass=fix.self_mass, rho=p.rho)
            t.stop(KERNEL)
            t.start(COMM)
            ex.forward("rho")
            t.stop(COMM)
            t.start(KERNEL)
        if self.kernel_id in (RK0, RK1, RK2):
            nfail = krk.rk_coefficients(pairs=self.pairs, x=p.x, rho=p.rho, mass=p.mass, nlocal=n, dim=dim,
                                        zmin=fix.zmin, coord=p.coord, cmat=p.rk_c, c0=p.rk_c0, corrected=p.rk_ok)
            if nfail and not self._rk_warned:
                self._rk_warned = True
                sim.warn_once("rk failure", f"fix {fix.id} rheo: the RK moment matrix of {nfail} atom(s) on a "
                              f"rank could not be factorised at step {sim.step}; they use the plain kernel "
                              f"gradient (pshell decision P3)")
            t.stop(KERNEL)
            t.start(COMM)
            ex.forward(("rk_c", "rk_c0", "rk_ok"))
            t.stop(COMM)
            t.start(KERNEL)
            self.pairs.correct(x=p.x, corrections=self.corrections(p))
        if fix.interface:
            self._reconstruct(sim)
        t.stop(KERNEL)
        # the gradients, vshift and the divergence in one walk of the pair table (pair_sums); the
        # divergence reads no temporary status bit, so it is formed before they are cleared
        t.start(GRADIENTS)
        shift = (p.type, p.status, p.mask, fix.groupbit, self._shift_type, p.vshift) if fix.shift else None
        div = (p.divr, p.gradc) if fix.detect and self.want_normals else None
        kpsums.pair_sums(pairs=self.pairs, x=p.x, v=p.v, rho=p.rho, mass=p.mass, nlocal=n, dim=dim,
                         gradients=(p.gradv, p.gradr), density_gradient=self.late_gradr, need=self._late_rows(sim),
                         vshift=shift, divergence=div,
                         divergence_rows=self._surface_rows(sim) if div and self.surface_gradc_only else None,
                         interface=self.interface_args(p))
        t.stop(GRADIENTS)
        if not fix.detect:
            t.start(COMM)
            ex.forward(self.gradient_fields)
            t.stop(COMM)
        # with surface detection the gradients ride its status message: nothing reads a ghost's
        # gradients (or esph) before fix rheo's pre_force ends (vshift and the divergence do not)
        if fix.cross_type is not None:
            t.start(SHIFT)
            scale, cmin, wmin = fix.cross_type
            kshift.cross_type(pairs=self.pairs, x=p.x, rho=p.rho, mass=p.mass, atype=p.type, nlocal=n, dim=dim,
                              scale=scale, cmin=cmin, wmin=wmin, ct=p.ct, cgradt=p.cgradt, wsame=p.wsame,
                              vshift=p.vshift)
            t.stop(SHIFT)
        st = p.status[:nall]
        st &= OPTIONSMASK
        if fix.detect:
            t.start(SURFACE)
            self._surface(sim)
            t.stop(SURFACE)

    def _surface(self, sim):
        """Labels from the coordination or from pair_sums' divergence, then the normals and the
        surface correction of vshift."""
        fix, p = self.fix, sim.particles
        n = p.nlocal
        if not self.want_normals:
            fix.classify_surface(sim, also=self.gradient_fields)
            return
        fix.classify_surface(sim, divr=p.divr, also=self.gradient_fields)
        # -gradC/|gradC| on the SURFACE atoms of the new labels, zero elsewhere (RHEO_SPEC 3.9 steps 4, 7)
        ksph_surf.normals(gradc=p.gradc, status=p.status, mask=p.mask, groupbit=fix.groupbit, nlocal=n,
                          dim=self.dim, nsurface=p.nsurface)
        if fix.shift:
            kshift.correct_surfaces(nsurface=p.nsurface, status=p.status, mask=p.mask, groupbit=fix.groupbit,
                                    nlocal=n, dim=self.dim, vshift=p.vshift)

    def final_integrate(self, sim):
        """Half kick, continuity and the density check in one row pass."""
        fix, p = self.fix, sim.particles
        sim.timers.start(INTEGRATE)
        bad = self._advance(sim, self._final, 0.5 * sim.dt * sim.units.ftm2v)
        sim.timers.stop(INTEGRATE)
        if bad >= 0 and sim.local_error is None:
            # raised on every rank with the step's flags: no extra collective
            sim.local_error = (f"fix {fix.id} rheo: density {p.rho[bad]:g} of atom {int(p.tag[bad])} at step "
                               f"{sim.step} is not positive; the fluid is unstable (reduce the timestep or check the "
                               f"equation of state and viscosity)")

    def check_timestep(self, sim, csq, eta):
        """Warn (rank 0, once per run) when dt exceeds the sound-speed (CFL) or viscous limit of the
        scene: ``c dt / l > 0.25`` or ``eta dt / (rho0 l^2) > 0.125`` with l = h/3 the quintic
        smoothing length (Monaghan's SPH limits).  ``csq``, ``eta``: the largest squared sound speed
        and dynamic viscosity over the types; ``rho0`` the smallest reference density."""
        l = self.fix.h / 3.0
        dt = sim.dt
        cfl = np.sqrt(csq) * dt / l
        if cfl > 0.25:
            sim.out.warning(f"fix {self.fix.id} rheo: timestep {dt:g} is beyond the sound-speed limit: "
                            f"c dt / (h/3) = {cfl:.3g} > 0.25 (c = {np.sqrt(csq):g}, h = {self.fix.h:g})")
        rho0 = float(np.min(self.fix.rho0[1:]))
        visc = eta * dt / (rho0 * l * l)
        if visc > 0.125:
            sim.out.warning(f"fix {self.fix.id} rheo: timestep {dt:g} is beyond the viscous limit: "
                            f"eta dt / (rho0 (h/3)^2) = {visc:.3g} > 0.125 (eta = {eta:g}, rho0 = {rho0:g})")
