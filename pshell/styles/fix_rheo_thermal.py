"""``fix ID all rheo/thermal KEYWORD TYPES constant VALUE ... [react cut btype]``: heat, temperature and
phase change of the RHEO fluid (RHEO_SPEC 3.12, 2.1; :mod:`pshell.kernels.sph.thermal`).

Keywords, each for a type range (``n``, ``*``, ``n*``, ``*n``, ``m*n``) with the one style ``constant``:
``conductivity`` kappa (>= 0; energy/(time length temperature)), ``specific/heat`` cv (> 0;
energy/(mass temperature)), ``Tfreeze`` Tc (temperature), ``latent/heat`` L (>= 0; energy/mass).
Every type needs conductivity and specific/heat; latent/heat needs Tfreeze.  ``react cut btype``: on
freezing, bonds of type ``btype`` are made between SOLID pairs closer than ``cut`` (length,
``0 < cut <= h``) with at least one end freezing (an atom that already holds a ``btype`` bond freezes
without making new ones); on melting, the ``btype`` bonds of the melted atoms are deleted.  Needs
``fix rheo ... thermal`` before it and an atom style with the thermal fields (rheo/thermal).

Per step (LAMMPS's hooks): initial_integrate ``e += dt vshift.grade`` (with shifting; the energy
gradient is taken by fix rheo's early gradient pass); post_integrate ``e += dt/2 heatflow``, the
temperature, the phase change (one reduction of the melt and freeze counts), status to the ghosts,
the react bonds and a neighbour rebuild when any atom changed phase; pre_force the energy to the
ghosts, then temperature and conductivity of owned and ghost rows; the conduction is summed by pair
rheo (:meth:`conduction`); final_integrate ``e += dt/2 heatflow``.  Rank-local except the
reduction in post_integrate.
"""

import numpy as np

from ..deck.args import bounds, to_float, to_int
from ..errors import DeckError
from ..kernels import shell as kshell
from ..state.fields import has_bonds, has_thermal
from ..state.status import FREEZING, MELTING
from .base import Fix, register

KEYWORDS = {"conductivity": "kappa", "specific/heat": "cv", "Tfreeze": "tc", "latent/heat": "latent"}


@register("fix", "rheo/thermal")
class FixRheoThermal(Fix):
    """Thermal settings (per-type tables) and the passes of the module docstring."""

    def __init__(self, sim, fid, group, args):
        super().__init__(sim, fid, group, args)
        if group != "all":
            raise DeckError(f"fix rheo/thermal: the group must be all (as LAMMPS), got '{group}'")
        if not args:
            raise DeckError("fix rheo/thermal: expected conductivity/specific/heat/Tfreeze/latent/heat TYPES "
                            "constant VALUE ... [react cut btype]")
        if not has_thermal(sim.atom_style):
            raise DeckError("fix rheo/thermal needs atom_style rheo/thermal or a hybrid with it (esph, "
                            "temperature, heatflow, conductivity)")
        nt = sim.ntypes
        self.tables = {name: np.zeros(nt + 1) for name in KEYWORDS.values()}
        self.given = {name: np.zeros(nt + 1, dtype=np.int32) for name in KEYWORDS.values()}
        self.cut = 0.0
        self.btype = 0
        i = 0
        while i < len(args):
            kw = args[i]
            if kw in KEYWORDS:
                if i + 3 >= len(args):
                    raise DeckError(f"fix rheo/thermal: expected {kw} TYPES constant VALUE")
                lo, hi = bounds(args[i + 1], nt, f"fix rheo/thermal {kw} types")
                if args[i + 2] != "constant":
                    raise DeckError(f"fix rheo/thermal: {kw} style must be constant (the only one LAMMPS has), "
                                    f"got '{args[i + 2]}'")
                val = to_float(args[i + 3], f"{kw} value")
                if not np.isfinite(val):
                    raise DeckError(f"fix rheo/thermal: {kw} must be a finite number, got {args[i + 3]}")
                if kw == "conductivity" and val < 0:
                    raise DeckError(f"fix rheo/thermal: conductivity must be >= 0, got {val:g}")
                if kw == "specific/heat" and not val > 0:
                    raise DeckError(f"fix rheo/thermal: specific/heat must be > 0, got {val:g}")
                if kw == "latent/heat" and val < 0:
                    raise DeckError(f"fix rheo/thermal: latent/heat must be >= 0, got {val:g}")
                name = KEYWORDS[kw]
                self.tables[name][lo:hi + 1] = val
                self.given[name][lo:hi + 1] = 1
                i += 4
            elif kw == "react":
                if i + 2 >= len(args):
                    raise DeckError("fix rheo/thermal: expected react cut btype")
                self.cut = to_float(args[i + 1], "react cut")
                if not (self.cut > 0 and np.isfinite(self.cut)):
                    raise DeckError(f"fix rheo/thermal: react cut must be > 0, got {args[i + 1]}")
                self.btype = to_int(args[i + 2], "react bond type")
                if not 1 <= self.btype <= sim.nbondtypes:
                    raise DeckError(f"fix rheo/thermal: react bond type {self.btype} is out of range "
                                    f"1..{sim.nbondtypes}")
                if not has_bonds(sim.atom_style):
                    raise DeckError("fix rheo/thermal react needs an atom style with bonds (e.g. atom_style "
                                    "hybrid rheo/thermal bond)")
                i += 3
            else:
                raise DeckError(f"fix rheo/thermal: unknown keyword '{kw}' (expected conductivity, specific/heat, "
                                f"Tfreeze, latent/heat or react)")
        for t in range(1, nt + 1):
            for kw in ("specific/heat", "conductivity"):
                if not self.given[KEYWORDS[kw]][t]:
                    raise DeckError(f"fix rheo/thermal: no {kw} for atom type {t} (every type needs one)")
            if self.given["latent"][t] and not self.given["tc"][t]:
                raise DeckError(f"fix rheo/thermal: latent/heat of atom type {t} needs a Tfreeze for that type")
        self.phase_change = bool(self.given["tc"][1:].any())
        self._counts = np.zeros(2, dtype=np.int64)
        self._need = np.zeros(0, dtype=np.uint8)
        self._a = np.zeros(64, dtype=np.int64)
        self._b = np.zeros(64, dtype=np.int64)
        self.rheo = None
        self.kt = None
        self.melted = 0          # atoms melted / frozen since the fix was defined (global)
        self.frozen = 0

    def _table_args(self):
        t, g = self.tables, self.given
        return dict(cv=t["cv"], tc=t["tc"], latent=t["latent"], has_tc=g["tc"], has_l=g["latent"])

    def init(self, sim):
        if len(sim.fix_by_style("rheo/thermal")) > 1:
            raise DeckError(f"fix {self.id} rheo/thermal: only one fix rheo/thermal may be defined")
        rheo = sim.fix_by_style("rheo")
        if not rheo:
            raise DeckError(f"fix {self.id} rheo/thermal needs a fix rheo")
        rheo = rheo[0]
        if sim.fixes.index(rheo) > sim.fixes.index(self):
            raise DeckError(f"fix {self.id} rheo/thermal must come after fix {rheo.id} rheo (as LAMMPS requires)")
        if not rheo.thermal:
            raise DeckError(f"fix {self.id} rheo/thermal needs the thermal keyword of fix {rheo.id} rheo")
        if self.cut > rheo.h:
            raise DeckError(f"fix {self.id} rheo/thermal: react cut {self.cut:g} exceeds the kernel cutoff "
                            f"h = {rheo.h:g}")
        if self.btype:
            if sim.bond_style is None:
                raise DeckError(f"fix {self.id} rheo/thermal react needs a bond_style")
            sub = sim.bond_style.style_of_type(self.btype)
            if sub is None or not sub.setflag[self.btype]:
                raise DeckError(f"fix {self.id} rheo/thermal react makes bonds of type {self.btype}, which has no "
                                f"bond_coeff")
            sim.max_bond_created = max(sim.max_bond_created, self.cut)
        mcv = sim.type_mass[1:] * self.tables["cv"][1:]
        if np.any(mcv != 1.0):
            t = int(np.flatnonzero(mcv != 1.0)[0]) + 1
            sim.warn_once("rheo/thermal units", f"fix {self.id} rheo/thermal: mass * specific/heat of atom type {t} "
                          f"is {mcv[t - 1]:g}, not 1: pshell adds m cv times the conduction rate of T to the energy "
                          f"(de = m cv dT, decision P2), LAMMPS adds the rate itself, so the energies differ")
        from ..kernels.sph import thermal as kt
        self.kt = kt
        self.rheo = rheo
        rheo.thermal_fix = self
        # fix rheo (before this fix, checked above) sends the ghosts' esph with its gradients
        if rheo.sph is not None and "esph" not in rheo.sph.gradient_fields:
            rheo.sph.gradient_fields += ("esph",)
        if rheo.shift:
            # the energy gradient of the shifting term, taken in fix rheo's early gradient pass
            sim.particles.add_field("grade", np.float64, (sim.box.dimension,), migrate=False, restart=False)
            rheo.sph.energy_gradient = self.energy_gradient
            if "esph" not in rheo.sph.early_fields:
                rheo.sph.early_fields += ("esph",)

    def implements(self, hook):
        if hook == "initial_integrate":     # the shifting term only (before init: as if shifting)
            return self.rheo is None or bool(self.rheo.shift)
        return super().implements(hook)

    # ---- passes --------------------------------------------------------------------------------------------
    def energy_gradient(self, sim):
        """grade at fix rheo's early gradient pass (old x, half-kicked v, current e), for the owned rows
        the shifting term reads (a shift velocity, no NO_SHIFT); 0 elsewhere, which adds nothing."""
        p, sph = sim.particles, self.rheo.sph
        n, nall = p.nlocal, p.nall
        if len(self._need) < nall:
            self._need = np.zeros(p.capacity, dtype=np.uint8)
        need = self._need[:nall]
        need[n:] = 0
        self.kt.shifted_rows(p.vshift, p.status, n, need)
        self.kt.energy_gradient(pairs=sph.current_pairs(sim), x=p.x, esph=p.esph, rho=p.rho, mass=p.mass, nlocal=n,
                                dim=sim.box.dimension, need=self._need, grade=p.grade,
                                interface=sph.interface_args(p))

    def initial_integrate(self, sim):
        p = sim.particles
        self.kt.shift_energy(esph=p.esph, vshift=p.vshift, grade=p.grade, status=p.status, n=p.nlocal,
                             dim=sim.box.dimension, dt=sim.dt)

    def post_integrate(self, sim):
        p = sim.particles
        dtf = 0.5 * sim.dt * sim.units.ftm2v
        self.kt.integrate_phase(esph=p.esph, heatflow=p.heatflow, mass=p.mass, atype=p.type, status=p.status,
                                n=p.nlocal, dtf=dtf, temperature=p.temperature, counts=self._counts,
                                **self._table_args())
        if not self.phase_change:
            return
        nmelt, nfreeze = (int(c) for c in sim.par.sum(self._counts))
        if nmelt + nfreeze == 0:
            return
        self.melted += nmelt
        self.frozen += nfreeze
        if self.btype and nfreeze:
            self._clear_freezing_of_bonded(sim)
        sim.exchange.forward("status")
        if not self.btype:
            return
        if nfreeze:
            self._create_bonds(sim)
        if nmelt:
            self._break_bonds(sim)
        sim.request_rebuild()

    def _clear_freezing_of_bonded(self, sim):
        """An atom freezing while it holds a ``btype`` bond (e.g. inserted with its molecule's bonds)
        makes no new bonds: its FREEZING bit is cleared (bonds held by other ranks counted with one
        reverse message)."""
        p, b = sim.particles, sim.bonds
        held = np.empty(p.nall)
        kshell.bond_ends(held, b.i1, b.i2, b.btype, b.n, self.btype)
        sim.exchange.reverse(held, "max")
        st = p.status[:p.nlocal]
        st[(held[:p.nlocal] > 0.0) & ((st & FREEZING) != 0)] &= ~FREEZING

    def _create_bonds(self, sim):
        p, b = sim.particles, sim.bonds
        start, nbr = sim.neighbor_pairs()
        start2, nbr2 = sim.ghost_pairs()
        while True:
            m = self.kt.freeze_pairs(x=p.x, tag=p.tag, status=p.status, nlocal=p.nlocal, start=start, nbr=nbr,
                                     start2=start2, nbr2=nbr2, cut=self.cut, a=self._a, b=self._b)
            if m <= len(self._a):
                break
            self._a = np.zeros(2 * m, dtype=np.int64)
            self._b = np.zeros(2 * m, dtype=np.int64)
        if m == 0:
            return
        added = b.add_pairs(p.tag, self._a[:m], self._b[:m], self.btype)
        if sim.checks is not None:
            sim.checks.bonds_created(added)

    def _break_bonds(self, sim):
        """Delete every ``btype`` bond with a melting end (the ghost ends' status is current)."""
        p, b = sim.particles, sim.bonds
        n = b.n
        i1, i2 = b.i1[:n], b.i2[:n]
        melting = (p.status[i1] & MELTING) != 0
        ok = i2 >= 0
        melting[ok] |= (p.status[i2[ok]] & MELTING) != 0
        gone = (b.btype[:n] == self.btype) & melting
        b.keep(~gone)
        if sim.checks is not None:
            sim.checks.bonds_deleted(int(np.count_nonzero(gone)))

    def pre_force(self, sim):
        """Temperature of the owned and ghost rows from esph, and the conductivity of each row's
        type.  The ghosts' esph changed at post_integrate, after the positions' forward: it travels
        with fix rheo's gradients in its pre_force, which runs first (:meth:`init`), else here."""
        p = sim.particles
        if self.rheo.sph is None:
            sim.exchange.forward("esph")
        self.kt.temperature(esph=p.esph, mass=p.mass, atype=p.type, n=p.nall, temperature=p.temperature,
                            **self._table_args())
        self.kt.rows_of_type(self.tables["kappa"], p.type, p.nall, p.conductivity)

    def conduction(self, sim, harmonic_means):
        """Pair rheo's conduction into heatflow (owned rows complete; ghost rows left as they were)."""
        p = sim.particles
        ghosts = p.heatflow[p.nlocal:p.nall].copy()
        self.kt.conduction(pairs=self.rheo.sph.current_pairs(sim), x=p.x, rho=p.rho, mass=p.mass,
                           temperature=p.temperature, conductivity=p.conductivity, atype=p.type, rho0=self.rheo.rho0,
                           cv=self.tables["cv"], nlocal=p.nlocal, dim=sim.box.dimension,
                           harmonic_means=harmonic_means, heatflow=p.heatflow,
                           status=p.status if self.rheo.interface else None)
        p.heatflow[p.nlocal:p.nall] = ghosts

    def final_integrate(self, sim):
        p = sim.particles
        self.kt.half_step(esph=p.esph, heatflow=p.heatflow, status=p.status, n=p.nlocal,
                          dtf=0.5 * sim.dt * sim.units.ftm2v)

    def state(self):
        return {"melted": self.melted, "frozen": self.frozen}

    def load_state(self, s):
        self.melted = int(s.get("melted", 0))
        self.frozen = int(s.get("frozen", 0))
