"""``fix ID group wall/harmonic FACE COORD EPS SIGMA CUTOFF [FACE ...] [units lattice|box] [pbc yes|no]``
(LAMMPS ``fix_wall.cpp`` + ``fix_wall_harmonic.cpp``).

FACE is ``xlo``, ``xhi``, ``ylo``, ``yhi``, ``zlo`` or ``zhi`` (not z in 2D), each at most once.
COORD is a number (times the lattice spacing of that dimension under the default ``units
lattice``) or ``EDGE``: the box bound **when the fix is defined**, kept even if a shrink-wrapped
box moves later, as LAMMPS.  For each owned group atom at distance ``delta`` from the wall
(``x - coord`` for a lo wall, ``coord - x`` for a hi wall) with ``0 < delta < CUTOFF``, and
``dr = CUTOFF - delta``:

    f_dim += 2 EPS dr   (lo wall, pushes to +)      f_dim -= 2 EPS dr   (hi wall)
    energy += EPS dr^2

COORD, EPS and SIGMA may each be ``v_name`` of an equal-style variable, evaluated at every post_force
(a variable COORD is multiplied by the lattice spacing under ``units lattice``, as LAMMPS; a variable
EPS or SIGMA below 0 stops the run, LAMMPS's "bad value").
SIGMA is read and unused, as in LAMMPS's harmonic wall.  An atom with ``delta <= 0`` stops the run
("on or inside the wall surface").  Applied at post_force and at the run's set-up.  ``f_ID`` is the
total wall energy, ``f_ID[k]`` the force on wall k (the sum of ``side * 2 EPS dr``, LAMMPS's sign),
both global.  A wall on a periodic dimension needs ``pbc yes``.  No virial is tallied (LAMMPS
adds the wall virial only with ``fix_modify virial yes``, which pshell does not implement).  Not
implemented: the ``fld`` keyword.
"""

import numpy as np

from ..deck.args import to_float, yes_no
from ..deck.context import SimContext
from ..deck.variables import evaluate_variable, variable_style
from ..errors import DeckError, NotImplementedInPshell
from ..kernels import external as kext
from .base import Fix, register

FACES = ("xlo", "xhi", "ylo", "yhi", "zlo", "zhi")


@register("fix", "wall/harmonic")
class FixWallHarmonic(Fix):
    """See the module docstring.  ``walls``: list of (dim, side, coord, eps, cutoff), side -1 lo, +1 hi."""

    changes_forces = True

    def __init__(self, sim, fid, group, args):
        super().__init__(sim, fid, group, args)
        sim.require_box("fix wall/harmonic")
        raw, lattice_units, pbc = [], True, False
        i = 0
        while i < len(args):
            word = args[i]
            if word in FACES:
                if i + 5 > len(args):
                    raise DeckError(f"fix wall/harmonic {word}: expected COORD EPS SIGMA CUTOFF")
                raw.append((word, args[i + 1:i + 5]))
                i += 5
            elif word in ("units", "pbc", "fld"):
                if i + 1 >= len(args):
                    raise DeckError(f"fix wall/harmonic: keyword '{word}' needs a value")
                if word == "units":
                    if args[i + 1] not in ("box", "lattice"):
                        raise DeckError(f"fix wall/harmonic: expected units box or lattice, got '{args[i + 1]}'")
                    lattice_units = args[i + 1] == "lattice"
                elif word == "pbc":
                    pbc = yes_no(args[i + 1], "pbc")
                else:
                    raise NotImplementedInPshell("fix wall/harmonic keyword fld")
                i += 2
            else:
                raise DeckError(f"fix wall/harmonic: expected a face (xlo ... zhi) or keyword units/pbc, got '{word}'")
        if not raw:
            raise DeckError("fix wall/harmonic: expected at least one wall (FACE COORD EPS SIGMA CUTOFF)")
        faces = [face for face, _ in raw]
        if len(set(faces)) != len(faces):
            raise DeckError(f"fix wall/harmonic: a face is given twice ({' '.join(faces)})")
        spacing = sim.lattice.spacing()
        self.walls = []
        self.variables = []      # per wall: (sigma variable or None, scale of a variable coordinate)
        for face, (coord, eps, sigma, cutoff) in raw:
            dim, side = FACES.index(face) // 2, (-1 if face.endswith("lo") else 1)
            if sim.dimension == 2 and dim == 2:
                raise DeckError(f"fix wall/harmonic: no {face} wall in a 2d simulation")
            if sim.box.periodic[dim] and not pbc:
                raise DeckError(f"fix wall/harmonic: {face} wall on a periodic dimension needs pbc yes")
            if coord == "EDGE":
                value = float(sim.box.lo[dim] if side < 0 else sim.box.hi[dim])
            elif coord.startswith("v_"):
                value = coord[2:]
            else:
                value = to_float(coord, f"{face} position")
                if lattice_units:
                    value *= spacing[dim]
            epsilon = eps[2:] if eps.startswith("v_") else to_float(eps, f"{face} epsilon")
            if not sigma.startswith("v_"):
                to_float(sigma, f"{face} sigma")
            cut = to_float(cutoff, f"{face} cutoff")
            if cut <= 0.0:
                raise DeckError(f"fix wall/harmonic: {face} cutoff must be > 0, got {cutoff}")
            self.walls.append((dim, side, value, epsilon, cut))
            self.variables.append((sigma[2:] if sigma.startswith("v_") else None,
                                   spacing[dim] if lattice_units else 1.0))
        self.tally = np.zeros(1 + len(self.walls))     # rank-local: energy, then the force on each wall
        self.has_variables = any(isinstance(v, str) for w in self.walls for v in w[2:4]) or any(
            s is not None for s, _ in self.variables)

    def init(self, sim):
        for k, (dim, side, coord, epsilon, cutoff) in enumerate(self.walls):
            for v in (coord, epsilon, self.variables[k][0]):
                if isinstance(v, str):
                    variable_style(sim, v, ("equal",), f"fix {self.id} wall/harmonic")

    def _current(self, sim, k, ctx):
        """Wall k's (coord, epsilon) now: variables evaluated (coord scaled as LAMMPS)."""
        dim, side, coord, epsilon, cutoff = self.walls[k]
        sigma, scale = self.variables[k]
        what = f"fix {self.id} wall/harmonic"
        if isinstance(coord, str):
            coord = float(evaluate_variable(sim, coord, ctx, what)) * scale
        for name, v in (("epsilon", epsilon), ("sigma", sigma)):
            if isinstance(v, str):
                value = float(evaluate_variable(sim, v, ctx, what))
                if value < 0.0:
                    raise DeckError(f"{what}: variable '{v}' gave {name} {value:g}, below 0, at step {sim.step}")
                if name == "epsilon":
                    epsilon = value
        return coord, epsilon

    def post_force(self, sim):
        p = sim.particles
        self.tally[:] = 0.0
        message = None
        ctx = SimContext(sim) if self.has_variables else None
        for k, (dim, side, coord, epsilon, cutoff) in enumerate(self.walls):
            if ctx is not None:
                coord, epsilon = self._current(sim, k, ctx)
            bad = kext.harmonic_wall(p.f, p.x, p.mask, self.groupbit, p.nlocal, dim, side, float(coord),
                                     float(epsilon), float(cutoff), self.tally, k + 1)
            if message is None and bad >= 0:
                message = (f"fix {self.id} wall/harmonic: particle {int(p.tag[bad])} is on or inside the "
                           f"{FACES[2 * dim + (side > 0)]} wall surface at step {sim.step}")
        if message is not None and sim.local_error is None:
            sim.local_error = message   # raised on every rank with the step's flags: no extra collective

    def extensive_value(self, sim, index):
        """The energy and the wall forces are extensive (thermo divides them by N under ``thermo_modify norm yes``)."""
        return True

    def value(self, sim, index):
        total = sim.par.sum(self.tally)
        if index is None:
            return float(total[0])
        if not 1 <= index <= len(self.walls):
            raise DeckError(f"f_{self.id}[{index}]: fix wall/harmonic has walls 1..{len(self.walls)}")
        return float(total[index])
