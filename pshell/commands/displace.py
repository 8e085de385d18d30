"""The ``displace_atoms`` command: styles ``move`` and ``random`` (LAMMPS's ``displace_atoms.cpp``).

Displacements are in box units after ``units lattice`` (the default) has multiplied dx, dy, dz by
the lattice spacings.  ``random`` reseeds LAMMPS's RanPark generator from the seed and each atom's
current position (``RanPark::reset(seed, x)``, :func:`pshell.random_park.triples_by_coordinate`) and
moves the atom by ``d * 2 * (u - 0.5)`` per dimension with three successive uniforms u, so every
atom gets LAMMPS's displacement bit for bit, whatever the rank count.  Afterwards, as in LAMMPS,
positions are remapped into the periodic box (image flags updated) and shrink-wrapped boundaries
are reset; an atom pushed through a fixed boundary is an error.  Works on rank-local atoms; the
remap is collective.
"""

import numpy as np

from ..deck.args import to_float, to_int
from ..errors import DeckError, NotImplementedInPshell
from ..random_park import UNIFORM, check_seed, triples_by_coordinate
from . import command

USAGE = "displace_atoms GROUP move dx dy dz | random dx dy dz SEED [units box|lattice]"
NVALUES = {"move": 3, "random": 4}


def _units_keyword(rest):
    """'box' or 'lattice' from the optional trailing ``units`` keyword."""
    if not rest:
        return "lattice"
    if len(rest) != 2 or rest[0] != "units" or rest[1] not in ("box", "lattice"):
        raise DeckError(f"displace_atoms: expected 'units box' or 'units lattice' after the values, "
                        f"got '{' '.join(rest)}'")
    return rest[1]


@command("displace_atoms")
def displace_atoms(deck, args):
    sim = deck.sim
    sim.require_box("displace_atoms")
    if len(args) < 2:
        raise DeckError(f"expected {USAGE}")
    style = args[1]
    if style in ("ramp", "rotate"):
        raise NotImplementedInPshell(f"displace_atoms {style}", "supported: move, random")
    if style not in NVALUES:
        raise DeckError(f"displace_atoms: expected style move or random, got '{style}'")
    nval = NVALUES[style]
    if len(args) < 2 + nval:
        raise DeckError(f"displace_atoms {style}: expected {nval} values, got {len(args) - 2}")
    groupbit = sim.groups.bit(args[0])
    d = np.array([to_float(a, f"displacement d{c}") for a, c in zip(args[2:5], "xyz")])
    if _units_keyword(args[2 + nval:]) == "lattice":
        d = d * sim.lattice.spacing()
    if sim.dimension == 2 and d[2] != 0.0:
        raise DeckError(f"displace_atoms {style}: a 2d simulation needs dz = 0, got {args[4]}")
    p = sim.particles
    n = p.nlocal
    sel = (p.mask[:n] & groupbit) != 0
    if style == "move":
        p.x[:n][sel] += d
    else:
        seed = to_int(args[5], "random seed")
        check_seed(seed, "displace_atoms random")
        x = p.x[:n]
        u = triples_by_coordinate(seed, x[sel], UNIFORM)       # each row u - 0.5, LAMMPS's draw order
        x[sel] += (d * 2.0) * u                                 # LAMMPS: dx * 2.0 * (u - 0.5)
    sim._apply_boundaries()      # LAMMPS remaps and resets the box right away: later commands see it
    sim.invalidate()
