"""Integrating and force-editing fixes: ``nve``, ``setforce``, ``enforce2d``."""

import math

import numpy as np

from ..deck.context import SimContext
from ..deck.variables import evaluate_variable, variable_style
from ..errors import DeckError
from ..kernels import external as kext
from ..kernels import integrate as kint
from .base import Fix, register

ALL_BIT = 1      # the mask bit of group all, which every particle has and no command removes


class VerletFix(Fix):
    """Velocity Verlet over the fix group (owned particles), LAMMPS ``fix nve`` arithmetic."""

    def initial_integrate(self, sim):
        p = sim.particles
        dtf = 0.5 * sim.dt * sim.units.ftm2v
        if self.groupbit == ALL_BIT:
            kint.initial_integrate_all(p.x, p.v, p.f, p.mass, p.nlocal, dtf, sim.dt)
        else:
            kint.initial_integrate(p.x, p.v, p.f, p.mass, p.mask, self.groupbit, p.nlocal, dtf, sim.dt)

    def final_integrate(self, sim):
        p = sim.particles
        dtf = 0.5 * sim.dt * sim.units.ftm2v
        if self.groupbit == ALL_BIT:
            kint.final_integrate_all(p.v, p.f, p.mass, p.nlocal, dtf)
        else:
            kint.final_integrate(p.v, p.f, p.mass, p.mask, self.groupbit, p.nlocal, dtf)


@register("fix", "nve")
class FixNVE(VerletFix):
    """``fix ID group nve``."""

    def __init__(self, sim, fid, group, args):
        super().__init__(sim, fid, group, args)
        if args:
            raise DeckError(f"fix nve takes no arguments, got '{' '.join(args)}'")


@register("fix", "setforce")
class FixSetForce(Fix):
    """``fix ID group setforce fx fy fz [region R]`` (LAMMPS ``fix_setforce.cpp``): at post_force (and
    the run's set-up) each component of the force on the owned group atoms (inside region R if given)
    is set to a number, left alone (NULL), or set to ``v_name`` of an equal-style (one value) or
    atom-style (per atom) variable, evaluated then.  The velocity is left alone.  ``f_ID[1..3]`` is the
    total force on those atoms before it was reset (global, summed over ranks when asked for)."""

    changes_forces = True

    def __init__(self, sim, fid, group, args):
        super().__init__(sim, fid, group, args)
        if len(args) not in (3, 5):
            raise DeckError(f"fix setforce: expected fx fy fz (numbers, NULL or v_name) [region R], "
                            f"got {len(args)} values")
        self.values = []
        for a in args[:3]:
            if a == "NULL":
                self.values.append(None)
            elif a.startswith("v_"):
                self.values.append(a[2:])
            else:
                try:
                    value = float(a)
                except ValueError:
                    raise DeckError(f"fix setforce: expected a number, NULL or v_name, got '{a}'") from None
                if not math.isfinite(value):
                    raise DeckError(f"fix setforce: expected a finite number, NULL or v_name, got '{a}'")
                self.values.append(value)
        self.region_id = None
        if len(args) == 5:
            if args[3] != "region":
                raise DeckError(f"fix setforce: unknown keyword '{args[3]}' (expected region)")
            if args[4] not in sim.regions:
                raise DeckError(f"fix setforce: region '{args[4]}' does not exist")
            self.region_id = args[4]
        self.original = np.zeros(3)      # rank-local
        self._use = np.array([v is not None for v in self.values])
        self._values = np.array([v if isinstance(v, float) else 0.0 for v in self.values])

    def init(self, sim):
        for v in self.values:
            if isinstance(v, str):
                variable_style(sim, v, ("equal", "atom"), f"fix {self.id} setforce")
        if self.region_id is not None and self.region_id not in sim.regions:
            raise DeckError(f"fix {self.id} setforce: region '{self.region_id}' does not exist")

    def post_force(self, sim):
        p = sim.particles
        n = p.nlocal
        if self.region_id is None and not any(isinstance(v, str) for v in self.values):
            # constant values: one pass of a kernel instead of several numpy passes
            self.original = np.zeros(3)
            kext.set_force(p.f, p.mask, self.groupbit, n, self._values, self._use, self.original)
            return
        sel = (p.mask[:n] & self.groupbit) != 0
        if self.region_id is not None:
            sel &= sim.regions[self.region_id].contains(p.x[:n])
        f = p.f[:n]
        self.original = f[sel].sum(axis=0)
        ctx = None
        for d, v in enumerate(self.values):
            if v is None:
                continue
            if isinstance(v, str):
                ctx = ctx or SimContext(sim)
                val = evaluate_variable(sim, v, ctx, f"fix {self.id} setforce")
                f[sel, d] = val[sel] if isinstance(val, np.ndarray) else val
            else:
                f[sel, d] = v

    def extensive_value(self, sim, index):
        """The group force is extensive (thermo divides it by N under ``thermo_modify norm yes``, as LAMMPS)."""
        return True

    def value(self, sim, index):
        if index is None or not 1 <= index <= 3:
            raise DeckError(f"f_{self.id} needs an index 1..3 (the group force before reset)")
        return float(sim.par.sum(self.original)[index - 1])


@register("fix", "enforce2d")
class FixEnforce2D(Fix):
    """``fix ID group enforce2d``: zero the z components of velocity and force."""

    changes_forces = True

    def __init__(self, sim, fid, group, args):
        super().__init__(sim, fid, group, args)
        if args:
            raise DeckError("fix enforce2d takes no arguments")
        if sim.dimension != 2:
            raise DeckError("fix enforce2d needs dimension 2")

    def post_force(self, sim):
        p = sim.particles
        kext.zero_z(p.v, p.f, p.mask, self.groupbit, p.nlocal)
