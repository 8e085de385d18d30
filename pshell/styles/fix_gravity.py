"""``fix ID group gravity MAG chute|spherical|vector ...``: a uniform acceleration (LAMMPS
``fix_gravity.cpp``).

Styles and the unit vector g they give (angles in degrees):

* ``vector gx gy gz``: g = (gx, gy, gz) / |(gx, gy, gz)| (in 2D gz is ignored and |.| is over x, y);
* ``spherical phi theta``: 3D (sin theta cos phi, sin theta sin phi, cos theta), 2D (sin theta, cos theta, 0);
* ``chute angle``: ``spherical`` with phi = 0, theta = 180 - angle.

Each step (post_force, and at the run's set-up) every owned atom of the group gets
``f += m * MAG * g`` (force units; MAG is an acceleration, force/mass, as in LAMMPS for lj and si
where ftm2v = 1).  ``f_ID`` is the group's potential energy in the field,
``-sum m MAG g . x`` over the wrapped positions (energy units, global: summed over ranks), as
LAMMPS's compute_scalar; it is not added to thermo ``pe``.  MAG and each value of the style may be
``v_name`` of an equal-style variable: then all are evaluated and g rebuilt at every post_force, as
LAMMPS's post_force; a variable direction that evaluates to zero stops the run (LAMMPS would go on
with NaN forces).
"""

import math

import numpy as np

from ..deck.args import to_float
from ..deck.context import SimContext
from ..deck.variables import evaluate_variable, variable_style
from ..errors import DeckError, NotImplementedInPshell
from ..kernels import external as kext
from .base import Fix, register

NVALUES = {"chute": 1, "spherical": 2, "vector": 3}


def _number(word, what):
    """A finite number for ``what``, or the name of the variable of ``v_name``."""
    if word.startswith("v_"):
        return word[2:]
    return to_float(word, f"fix gravity {what}")


def unit_vector(style, values, dimension):
    """LAMMPS's FixGravity::set_acceleration direction (xgrav, ygrav, zgrav) for ``style``."""
    degree2rad = math.pi / 180.0
    if style in ("chute", "spherical"):
        phi, theta = (0.0, 180.0 - values[0]) if style == "chute" else values
        if dimension == 3:
            return np.array([math.sin(degree2rad * theta) * math.cos(degree2rad * phi),
                             math.sin(degree2rad * theta) * math.sin(degree2rad * phi),
                             math.cos(degree2rad * theta)])
        return np.array([math.sin(degree2rad * theta), math.cos(degree2rad * theta), 0.0])
    x, y, z = values
    if dimension == 3:
        length = math.sqrt(x * x + y * y + z * z)
        return np.array([x / length, y / length, z / length])
    length = math.sqrt(x * x + y * y)
    return np.array([x / length, y / length, 0.0])


def unit_vector_checked(sim, style, values, step=None):
    """:func:`unit_vector` for the simulation's dimension; a zero ``vector`` direction is a DeckError
    (at deck time, or at ``step`` for a variable direction)."""
    if style == "vector":
        planar = values[:2] if sim.dimension == 2 else values
        if not any(planar):
            when = "" if step is None else f" (its variables at step {step})"
            raise DeckError("fix gravity vector: the direction must not be zero"
                            + (" in x, y (2d)" if sim.dimension == 2 else "") + when)
    return unit_vector(style, values, sim.dimension)


@register("fix", "gravity")
class FixGravity(Fix):
    """``fix ID group gravity MAG style args``; see the module docstring."""

    changes_forces = True

    def __init__(self, sim, fid, group, args):
        super().__init__(sim, fid, group, args)
        if len(args) < 2:
            raise DeckError("fix gravity: expected MAG and a style (chute, spherical or vector)")
        magnitude = _number(args[0], "magnitude")
        style = args[1]
        if style not in NVALUES:
            raise DeckError(f"fix gravity: expected style chute, spherical or vector, got '{style}'")
        if "disable" in args[2:]:
            raise NotImplementedInPshell("fix gravity keyword disable")
        if len(args) != 2 + NVALUES[style]:
            raise DeckError(f"fix gravity {style}: expected {NVALUES[style]} values, got {len(args) - 2}")
        values = [_number(a, f"{style} value") for a in args[2:]]
        self.gstyle, self.magnitude, self.values = style, magnitude, values
        self.names = [v for v in [magnitude] + values if isinstance(v, str)]
        if not self.names:
            self.acceleration = magnitude * unit_vector_checked(sim, style, values)

    def init(self, sim):
        for name in self.names:
            variable_style(sim, name, ("equal",), f"fix {self.id} gravity")

    def post_force(self, sim):
        if self.names:
            ctx = SimContext(sim)
            now = {n: float(evaluate_variable(sim, n, ctx, f"fix {self.id} gravity")) for n in self.names}
            current = [now[v] if isinstance(v, str) else v for v in [self.magnitude] + self.values]
            self.acceleration = current[0] * unit_vector_checked(sim, self.gstyle, current[1:], step=sim.step)
        p = sim.particles
        kext.add_mass_times(p.f, p.mass, p.mask, self.groupbit, p.nlocal, self.acceleration)

    def local_energy(self, sim):
        """-sum m a.x over the owned group atoms (energy; rank-local), from the positions of the last
        post_force (positions change only in the next initial_integrate), formed only when asked."""
        p = sim.particles
        n = p.nlocal
        sel = (p.mask[:n] & self.groupbit) != 0
        m = p.mass[:n][sel]
        x = p.x[:n][sel]
        a = self.acceleration
        return -float(np.sum(m * (a[0] * x[:, 0] + a[1] * x[:, 1] + a[2] * x[:, 2])))

    def extensive_value(self, sim, index):
        """The energy are extensive (thermo divides them by N under ``thermo_modify norm yes``)."""
        return True

    def value(self, sim, index):
        if index is not None:
            raise DeckError(f"f_{self.id} (fix gravity) is a scalar: use it without an index")
        return float(sim.par.sum(self.local_energy(sim)))
