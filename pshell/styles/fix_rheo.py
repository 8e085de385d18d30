"""``fix rheo`` (integration, surface detection and the SPH solver) and ``fix rheo/oxidation``.

``fix ID group rheo h kernel zmin [keyword values ...]`` (RHEO_SPEC 2.1, 3.2-3.4, 3.9, 3.10): ``h`` is
the kernel cutoff (length), ``kernel`` one of quintic, wendland/c4, RK0, RK1, RK2, ``zmin`` the
coordination below which an atom gets no RK corrections.  Keywords: ``shift [exclude/type TYPES]
[scale/cross/type SCALE CMIN WMIN]`` (the sub-keywords in any order), ``rho/sum [self/mass]``,
``density rho0_1 .. rho0_N``, ``speed/sound c_1 .. c_N``, ``thermal`` (the energy equation of ``fix
rheo/thermal``, :mod:`pshell.styles.fix_rheo_thermal`), ``surface/detection coordination Zsurf
Zsplash`` or ``surface/detection divergence divR Zsplash``, ``interface/reconstruct`` (the
fluid-solid interface of RHEO_SPEC 3.11, :mod:`pshell.kernels.sph.interface`; quintic and
wendland/c4 kernels, not with ``shift scale/cross/type``, an invertible equation of state).

With ``pair_style rheo`` in the scene the fix runs the SPH solver (:mod:`pshell.styles.rheo_sph`).
Without it (a scene of shell bonds on particles that feel no fluid forces) the fix integrates its
group like ``fix nve`` and, with surface detection, classifies the surface every step (phase 4; see
:mod:`pshell.kernels.surface`): nothing of the SPH solver is compiled, allocated or run, so rho stays
as set (LAMMPS would evolve it by continuity, with no effect on the motion).  The keywords that only
the solver uses are refused there, naming the missing pair style.

``fix ID group rheo/oxidation cut btype rsurf``: every step (phase 2) pending bonds of type ``btype``
are created between group members closer than ``cut`` (length, ``0 < cut <= h``), not both solid, whose
fluid ends have ``rsurface <= rsurf`` (``0 < rsurf < h``), unless they already share a bond of that type.
Distances use the minimum image, so bonds form across periodic boundaries.
"""

import numpy as np

from ..deck.args import bounds, to_float, to_int
from ..errors import DeckError, NotImplementedInPshell
from ..kernels import shell as kshell
from ..kernels import surface as ksurf
from ..kernels.sph.smoothing import KERNEL_IDS
from ..state.fields import RHEO_SURFACE, has_rheo
from ..state.status import NO_SHIFT
from .base import Fix, register
from .fix_integrate import VerletFix

SURFACE_FIELDS = ("status", "rsurface")      # what surface detection sends to the ghosts
SOLVER_KEYWORDS = ("shift", "rho/sum", "density", "speed/sound", "thermal")


def reads_ghost_layers(sim):
    """Whether something reads a ghost's LAYER bit or rsurface between the surface-distance pass and the
    next step's forward of the status word: rheo/shell bonds (their eligibility test, in the same
    step's force call), fix rheo/oxidation (its candidates at the next step's post_integrate; rsurface
    is not in that forward), and anything at all when the step forwards no status (no SPH solver).
    Otherwise the refresh after the surface-distance pass would send what nobody reads."""
    if not uses_sph(sim) or sim.fix_by_style("rheo/oxidation"):
        return True
    bond = sim.bond_style
    subs = (bond.styles if bond.style == "hybrid" else [bond]) if bond is not None else []
    return any(s.style == "rheo/shell" for s in subs)


def reads_rheo_property(sim, wanted):
    """Whether a compute rheo/property/atom that something reads (:meth:`Simulation.compute_is_read`)
    has a property for which ``wanted(name)`` is true (same verdict on every rank)."""
    return any(getattr(c, "style", None) == "rheo/property/atom" and any(wanted(a) for a in c.props) and
               sim.compute_is_read(c.id) for c in sim.computes.values())


def reads_surface_distance(sim):
    """Whether something reads an owned row's rsurface or LAYER bit, the surface-distance pass's output,
    during a run: the readers of the ghosts' (:func:`reads_ghost_layers`), or a compute
    rheo/property/atom with ``status`` or ``surface/r`` that something reads.  Otherwise the pass runs
    only on the steps whose state can be seen from outside the step (:meth:`FixRheo.surface_distance_due`)."""
    return reads_ghost_layers(sim) or reads_rheo_property(sim, lambda a: a in ("status", "surface/r"))


def uses_sph(sim):
    """True when the scene's pair style is ``rheo`` or a hybrid with it: the fluid is simulated."""
    pair = sim.pair
    if pair is None:
        return False
    subs = getattr(pair, "styles", None)
    names = [s.style for s in subs] if subs is not None else [pair.style]
    return "rheo" in names


@register("fix", "rheo")
class FixRheo(VerletFix):
    """``fix rheo``: the RHEO integrator, surface detection and (with pair rheo) the SPH solver."""

    def __init__(self, sim, fid, group, args):
        super().__init__(sim, fid, group, args)
        if len(args) < 3:
            raise DeckError("fix rheo: expected h kernel zmin [keyword values ...]")
        self.h = to_float(args[0], "kernel cutoff h")
        if not self.h > 0:
            raise DeckError(f"fix rheo: kernel cutoff h must be > 0, got {self.h:g}")
        if args[1] not in KERNEL_IDS:
            raise DeckError(f"fix rheo: expected a kernel ({', '.join(KERNEL_IDS)}), got '{args[1]}'")
        self.kernel = args[1]
        self.kernel_id = KERNEL_IDS[args[1]]
        self.zmin = to_int(args[2], "zmin")
        if self.zmin < 0:
            raise DeckError(f"fix rheo: zmin must be >= 0, got {self.zmin}")
        nt = sim.ntypes
        self.detect = None            # None, "coordination" or "divergence"
        self.refresh_layers = True     # ghosts get the surface-distance pass's LAYER and rsurface (init)
        self.distance_every_step = True   # something reads rsurface or LAYER at any step (init)
        self.shift = False
        self.shift_exclude = []
        self.cross_type = None        # (scale, cmin, wmin) of shift scale/cross/type
        self.rho_sum = False
        self.self_mass = False
        self.rho0 = np.ones(nt + 1)
        self.csq = np.ones(nt + 1)
        self.given = []               # solver keywords present, for the check at init
        self.thermal = False          # thermal keyword: the energy equation of fix rheo/thermal
        self.thermal_fix = None       # that fix, set by its init (pair rheo adds its conduction)
        self.interface = False        # interface/reconstruct (RHEO_SPEC 3.11)
        i = 3
        while i < len(args):
            kw = args[i]
            if kw == "surface/detection":
                if i + 3 >= len(args) or args[i + 1] not in ("coordination", "divergence"):
                    raise DeckError("fix rheo: expected surface/detection coordination Zsurf Zsplash or "
                                    "surface/detection divergence divR Zsplash")
                self.detect = args[i + 1]
                if self.detect == "coordination":
                    self.zsurf = to_int(args[i + 2], "Zsurf")
                    if self.zsurf < 0:
                        raise DeckError("fix rheo: Zsurf must be >= 0")
                else:
                    self.divr_limit = to_float(args[i + 2], "divergence limit divR")
                self.zsplash = to_int(args[i + 3], "Zsplash")
                if self.zsplash < 0:
                    raise DeckError("fix rheo: Zsplash must be >= 0")
                i += 4
            elif kw == "shift":
                self.shift = True
                self.given.append(kw)
                i += 1
                while i < len(args) and args[i] in ("exclude/type", "scale/cross/type"):
                    if args[i] == "scale/cross/type":
                        # LAMMPS's checks: three numbers, any values (fix_rheo.cpp L123-129)
                        if i + 3 >= len(args):
                            raise DeckError("fix rheo: expected shift scale/cross/type SCALE CMIN WMIN (3 numbers)")
                        self.cross_type = tuple(to_float(args[i + k], f"fix rheo shift scale/cross/type {name}")
                                                for k, name in ((1, "scale"), (2, "cmin"), (3, "wmin")))
                        i += 4
                    else:
                        if i + 1 >= len(args):
                            raise DeckError("fix rheo: expected shift exclude/type TYPES")
                        lo, hi = bounds(args[i + 1], nt, "shift exclude/type")
                        self.shift_exclude.extend(range(lo, hi + 1))
                        i += 2
            elif kw == "rho/sum":
                self.rho_sum = True
                self.given.append(kw)
                i += 1
                if i < len(args) and args[i] == "self/mass":
                    self.self_mass = True
                    i += 1
            elif kw in ("density", "speed/sound"):
                if i + nt >= len(args):
                    raise DeckError(f"fix rheo: expected {kw} followed by {nt} values (one per atom type)")
                vals = [to_float(a, f"{kw} value") for a in args[i + 1:i + 1 + nt]]
                for t, v in enumerate(vals, 1):
                    if not (v > 0 and np.isfinite(v)):
                        raise DeckError(f"fix rheo: {kw} of type {t} must be a finite number > 0, got {v:g}")
                if kw == "density":
                    self.rho0[1:] = vals
                else:
                    self.csq[1:] = np.square(vals)
                self.given.append(kw)
                i += 1 + nt
            elif kw == "thermal":
                self.thermal = True
                self.given.append(kw)
                i += 1
            elif kw == "interface/reconstruct":
                self.interface = True
                self.given.append(kw)
                i += 1
            else:
                raise DeckError(f"fix rheo: unknown keyword '{kw}'")
        if not has_rheo(sim.atom_style):
            raise DeckError("fix rheo needs atom_style rheo, rheo/thermal or a hybrid with one of them")
        if self.interface:
            if self.kernel_id not in (KERNEL_IDS["quintic"], KERNEL_IDS["wendland/c4"]):
                raise NotImplementedInPshell(f"fix rheo interface/reconstruct with kernel {self.kernel}")
            if self.cross_type is not None:
                raise NotImplementedInPshell("fix rheo interface/reconstruct with shift scale/cross/type")
        for field in RHEO_SURFACE:
            sim.particles.add_field(field)
        self.sph = None

    def init(self, sim):
        self.refresh_layers = reads_ghost_layers(sim)
        self.distance_every_step = reads_surface_distance(sim)
        if not uses_sph(sim):
            if self.given:
                raise DeckError(f"fix {self.id} rheo {self.given[0]} needs pair_style rheo: without it pshell's "
                                f"fix rheo only integrates and detects surfaces")
            if self.detect == "divergence":
                raise DeckError(f"fix {self.id} rheo surface/detection divergence needs pair_style rheo "
                                f"(the divergence is an SPH sum)")
            self.sph = None
            return
        for style in ("rheo/viscosity", "rheo/pressure") + (("rheo/thermal",) if self.thermal else ()):
            if not sim.fix_by_style(style):
                raise DeckError(f"fix {self.id} rheo with pair_style rheo needs a fix {style}")
        if self.interface:
            pressure = sim.fix_by_style("rheo/pressure")[0]
            if not pressure.table.invertible:
                raise DeckError(f"fix {self.id} rheo interface/reconstruct needs an invertible equation of state: "
                                f"fix {pressure.id} rheo/pressure uses cubic (as LAMMPS, which refuses it)")
        if self.sph is None:
            from .rheo_sph import RheoSPH
            self.sph = RheoSPH(sim, self)
        self.sph.init(sim)

    def setup(self, sim):
        if self.sph is not None:
            visc = sim.fix_by_style("rheo/viscosity")[0].table
            eta = float(np.max(visc.eta[1:] + visc.K[1:]))
            self.sph.check_timestep(sim, float(np.max(self.csq[1:])), eta)
            self.sph.setup(sim)

    def neighbor_cutoff(self):
        return self.h if (self.detect or self.sph is not None) else 0.0

    def ghost_fields(self, sim):
        """Fields the ghosts need fresh at every step besides x and v (LAMMPS's atom-style forward
        fields of the rheo styles): the status word and rho, when the solver runs."""
        return ("status", "rho") if uses_sph(sim) else ()

    def initial_integrate(self, sim):
        if self.sph is not None:
            self.sph.initial_integrate(sim)
        else:
            VerletFix.initial_integrate(self, sim)

    def final_integrate(self, sim):
        if self.sph is not None:
            self.sph.final_integrate(sim)
        else:
            VerletFix.final_integrate(self, sim)

    def pre_force(self, sim):
        """Phase 4: the SPH fields at the new positions and the surface classification (point-to-point
        messages with the neighbour ranks; no collective)."""
        if self.sph is not None:
            self.sph.pre_force(sim)
            return
        if not self.detect:
            return
        p = sim.particles
        start, nbr = sim.neighbor_pairs()
        start2, nbr2 = sim.ghost_pairs()
        ksurf.coordination(p.x, p.nlocal, p.nall, start, nbr, start2, nbr2, self.h, p.coord)
        self.classify_surface(sim)

    def classify_surface(self, sim, divr=None, also=()):
        """Surface class, rsurface and LAYER of the owned group atoms from the coordination (or, in
        divergence mode, ``divr``) just computed, and both to the ghosts (RHEO_SPEC 3.9 steps 5-8),
        with the fields ``also`` (the SPH gradients) in the same message."""
        p, ex = sim.particles, sim.exchange
        if self.detect == "coordination":
            nopen = ksurf.classify(p.coord, p.mask, self.groupbit, p.nlocal, self.zsurf, self.zsplash,
                                   self.h, p.status, p.rsurface)
        else:
            from ..kernels.sph import surface as ksph_surf
            ksph_surf.classify_divergence(divr=divr, coord=p.coord, mask=p.mask, groupbit=self.groupbit,
                                          n=p.nlocal, dr=self.divr_limit, zsplash=self.zsplash, h=self.h,
                                          status=p.status, rsurface=p.rsurface)
            nopen = 1
        plan = ex.forward_changing(SURFACE_FIELDS + tuple(also), may_change=nopen > 0)
        if nopen and self.surface_distance_due(sim) and ksurf.count_with_bits(p.status, p.nall, ksurf.SURFACE):
            start, nbr = sim.neighbor_pairs()
            start2, nbr2 = sim.ghost_pairs()
            ksurf.surface_distance(p.x, p.nlocal, start, nbr, start2, nbr2, self.h, p.status, p.rsurface)
        # only ranks with bulk fluid can have changed rows: their ghosts are refreshed, without a collective,
        # when something reads them before the next step's forward (reads_ghost_layers)
        if self.refresh_layers:
            ex.refresh(SURFACE_FIELDS, plan)

    def surface_distance_due(self, sim):
        """Whether this step's surface detection must lower rsurface to the nearest surface and mark
        LAYER (same verdict on every rank): at every step when something reads them
        (:func:`reads_surface_distance`); else only where the state can be seen from outside the step:
        the last step of a run (the API, write_restart and write_data after it), the steps of restart
        files and of dumps.  Nothing in the step reads either, so the skipped steps change nothing
        else, and the labels of the next step are made from the coordination afresh."""
        if self.distance_every_step:
            return True
        s = sim.step
        w = sim.restart_writer
        return s == sim.run_last or (w is not None and s % w.every == 0) or any(d.due(sim) for d in sim.dumps)


class RheoSolverFix(Fix):
    """Base of ``fix rheo/pressure`` and ``fix rheo/viscosity``: fixes that fill a field only the
    SPH solver reads.  They must follow ``fix rheo`` (as LAMMPS requires), and in a scene without a
    RHEO pair style their pre_force is no pass of the step and a note says they compute nothing."""

    def __init__(self, sim, fid, group, args):
        super().__init__(sim, fid, group, args)
        self._sim = sim
        self.rheo = None

    def implements(self, hook):
        return super().implements(hook) and uses_sph(self._sim)

    def init(self, sim):
        rheo = sim.fix_by_style("rheo")
        if not rheo:
            raise DeckError(f"fix {self.id} {self.style} needs a fix rheo")
        if sim.fixes.index(rheo[0]) > sim.fixes.index(self):
            raise DeckError(f"fix {self.id} {self.style} must come after fix {rheo[0].id} rheo "
                            f"(as LAMMPS requires)")
        self.rheo = rheo[0]
        if not uses_sph(sim):
            sim.warn_once(f"{self.style} idle", f"fix {self.id} {self.style}: no pair_style rheo in this scene, "
                          f"so nothing reads the {self.field} and pshell does not compute it")


@register("fix", "rheo/oxidation")
class FixRheoOxidation(Fix):
    """``fix rheo/oxidation cut btype rsurf``: creates pending shell bonds in phase 2."""

    def __init__(self, sim, fid, group, args):
        super().__init__(sim, fid, group, args)
        if len(args) != 3:
            raise DeckError(f"fix rheo/oxidation: expected cut btype rsurf, got {len(args)} values")
        self.cut = to_float(args[0], "cut")
        if not self.cut > 0:
            raise DeckError(f"fix rheo/oxidation: cut must be > 0, got {self.cut:g}")
        self.btype = to_int(args[1], "bond type")
        if not 1 <= self.btype <= sim.nbondtypes:
            raise DeckError(f"fix rheo/oxidation: bond type {self.btype} is out of range 1..{sim.nbondtypes}")
        self.rsurf = to_float(args[2], "rsurf")
        if not self.rsurf > 0:
            raise DeckError(f"fix rheo/oxidation: rsurf must be > 0, got {self.rsurf:g}")
        self._a = np.zeros(256, dtype=np.int64)
        self._b = np.zeros(256, dtype=np.int64)
        self._sim = sim
        self.created = 0
        self.rheo = None
        self._members_at_build = -1
        self._has_members = True
        self._held = np.zeros(0)

    def init(self, sim):
        fixes = sim.fix_by_style("rheo")
        rheo = fixes[0] if fixes else None
        if rheo is None:
            raise DeckError(f"fix {self.id} rheo/oxidation needs a fix rheo")
        if self.cut > rheo.h:
            raise DeckError(f"fix {self.id} rheo/oxidation: cut {self.cut:g} exceeds the kernel cutoff h = {rheo.h:g}")
        if not self.rsurf < rheo.h:
            raise DeckError(f"fix {self.id} rheo/oxidation: rsurf {self.rsurf:g} must be < h = {rheo.h:g}")
        if not rheo.detect:
            raise DeckError(f"fix {self.id} rheo/oxidation needs fix rheo ... surface/detection coordination")
        sub = sim.bond_style.style_of_type(self.btype) if sim.bond_style is not None else None
        if sub is None or sub.style != "rheo/shell":
            got = ("there is no bond_style" if sim.bond_style is None else
                   f"it is {sub.style}" if sub is not None else "bond_coeff gave it no sub-style")
            raise DeckError(f"fix {self.id} rheo/oxidation needs bond_style rheo/shell for its bond type "
                            f"{self.btype} ({got})")
        if not sub.setflag[self.btype]:
            raise DeckError(f"fix {self.id} rheo/oxidation creates bonds of type {self.btype}, which has no "
                            f"bond_coeff")
        self.rheo = rheo

    def neighbor_cutoff(self):
        return self.cut

    def implements(self, hook):
        """post_force only where a fix rheo shifts particles: it marks bonded atoms NO_SHIFT, which
        nothing else reads."""
        if hook == "post_force":
            rheo = self._sim.fix_by_style("rheo")
            return bool(rheo) and rheo[0].shift and uses_sph(self._sim)
        return super().implements(hook)

    def _bond_ends(self, sim):
        """(nall,) 1 on both ends of every live bond of this rank's table (any style and type, pending
        or enabled), 0 elsewhere: the bonds as the force call left them."""
        p, b = sim.particles, sim.bonds
        if len(self._held) < p.nall:
            self._held = np.zeros(p.capacity)
        held = self._held[:p.nall]
        kshell.bond_ends(held, b.i1, b.i2, b.btype, b.n, 0)
        return held

    def force_reverse_rider(self, sim):
        """The bond ends of :meth:`post_force`, filled after the force styles and folded (summed) onto
        their owners by the forces' own reverse message (:meth:`Simulation.reverse_forces`), so the
        step sends no message of its own for them; post_force, which always follows that message in
        a force call (Step, Simulation.setup), reads them."""
        return self._bond_ends(sim)

    def post_force(self, sim):
        """LAMMPS's FixRHEOOxidation::post_force: every owned atom holding a bond (of any style and
        type, pending or enabled; newton-off semantics, both ends) gets the temporary NO_SHIFT bit,
        so the next step's shifting leaves bonded atoms in place.  The ends held by another rank's
        bonds came back with the forces' reverse message (:meth:`force_reverse_rider`)."""
        p = sim.particles
        kshell.set_bits_where(p.status, self._held[:p.nall], p.nlocal, NO_SHIFT)

    def post_integrate(self, sim):
        """Phase 2: create pending bonds from the previous step's classification (rank-local)."""
        p, b = sim.particles, sim.bonds
        if self._members_at_build != sim.nbuilds:
            self._members_at_build = sim.nbuilds
            self._has_members = bool(np.any(p.mask[:p.nall] & self.groupbit))
        if not self._has_members:
            return
        start, nbr = sim.neighbor_pairs()
        while True:
            m = kshell.oxidation_candidates(p.x, p.tag, p.mask, p.status, p.rsurface, p.nlocal, start, nbr,
                                            b.i1, b.tag2, b.btype, b.n, self.groupbit, self.cut, self.rsurf,
                                            self.btype, self._a, self._b)
            if m <= len(self._a):
                break
            self._a = np.zeros(2 * m, dtype=np.int64)
            self._b = np.zeros(2 * m, dtype=np.int64)
        if m == 0:
            return
        # in the order a rebuild gives, so the forces do not depend on rebuilds
        added = b.add_pairs(p.tag, self._a[:m], self._b[:m], self.btype)
        self.created += added
        if sim.checks is not None:
            sim.checks.bonds_created(added)

    def state(self):
        return {"created": self.created}

    def load_state(self, s):
        self.created = int(s.get("created", 0))
