"""What deck formulas can see: the bridge between :mod:`pshell.deck.expression` and a Simulation.

Evaluation is collective: every rank evaluates the same formula; global values (thermo keywords,
``x[7]``, group functions, compute scalars) are reduced so all ranks get the same number, and
per-atom values are rank-local arrays over owned atoms.
"""

import numpy as np

from ..errors import DeckError, NotImplementedInPshell
from ..output import thermo_keywords
from . import groupfunc

PERATOM = {
    "id": lambda p, box, n: p.tag[:n].astype(np.float64),
    "type": lambda p, box, n: p.type[:n].astype(np.float64),
    "mass": lambda p, box, n: p.mass[:n].copy(),
    "x": lambda p, box, n: p.x[:n, 0].copy(),
    "y": lambda p, box, n: p.x[:n, 1].copy(),
    "z": lambda p, box, n: p.x[:n, 2].copy(),
    "vx": lambda p, box, n: p.v[:n, 0].copy(),
    "vy": lambda p, box, n: p.v[:n, 1].copy(),
    "vz": lambda p, box, n: p.v[:n, 2].copy(),
    "fx": lambda p, box, n: p.f[:n, 0].copy(),
    "fy": lambda p, box, n: p.f[:n, 1].copy(),
    "fz": lambda p, box, n: p.f[:n, 2].copy(),
    "ix": lambda p, box, n: p.image[:n, 0].astype(np.float64),
    "iy": lambda p, box, n: p.image[:n, 1].astype(np.float64),
    "iz": lambda p, box, n: p.image[:n, 2].astype(np.float64),
    "xu": lambda p, box, n: p.x[:n, 0] + p.image[:n, 0] * box.prd[0],
    "yu": lambda p, box, n: p.x[:n, 1] + p.image[:n, 1] * box.prd[1],
    "zu": lambda p, box, n: p.x[:n, 2] + p.image[:n, 2] * box.prd[2],
}


def peratom_values(sim, name):
    """Per-atom quantity ``name`` over owned atoms (rank-local float64 array)."""
    sim.require_box(f"per-atom value '{name}'")
    return PERATOM[name](sim.particles, sim.box, sim.particles.nlocal)


def local_row_of_tag(sim, tag):
    """Owned row holding ``tag`` on this rank, or -1 (rank-local)."""
    p = sim.particles
    if not sim.needs_rebuild and tag < len(sim.tagmap):
        row = sim.tagmap[tag]
        return int(row) if 0 <= row < p.nlocal else -1
    hits = np.flatnonzero(p.tag[:p.nlocal] == tag)
    return int(hits[0]) if len(hits) else -1


class SimContext:
    """Expression context over a Simulation (see :mod:`pshell.deck.expression` for the protocol)."""

    def __init__(self, sim):
        self.sim = sim

    @property
    def nlocal(self):
        return self.sim.particles.nlocal

    def keyword(self, name):
        if name in PERATOM:
            return peratom_values(self.sim, name)
        return thermo_keywords.value(self.sim, name)

    def atom_by_id(self, name, tag):
        if name not in PERATOM:
            raise KeyError(name)
        sim = self.sim
        row = local_row_of_tag(sim, int(tag))
        val = np.zeros(2)
        if row >= 0:
            val[0] = PERATOM[name](sim.particles, sim.box, sim.particles.nlocal)[row]
            val[1] = 1.0
        val = sim.par.sum(val)
        if val[1] == 0:
            raise ValueError(f"atom id {int(tag)} does not exist")
        return float(val[0])

    def reference(self, kind, name, index):
        sim = self.sim
        if kind == "v":
            if index is not None:
                raise NotImplementedInPshell(f"v_{name}[{index}]", "an indexed variable: LAMMPS's element i of a "
                                             "vector-style variable or value of atom i of an atom-style one")
            return sim.variables.evaluate(name, self)
        if kind == "c":
            if name not in sim.computes:
                raise KeyError(name)
            return compute_value(sim, sim.computes[name], index)
        fix = sim.fix_by_id(name)
        if fix is None:
            raise KeyError(name)
        if index is None:
            try:
                return fix.value(sim, None)
            except DeckError:
                return fix.peratom(sim)
        return fix.value(sim, index)

    def group_function(self, fname, args):
        return groupfunc.evaluate(self.sim, fname, args)


def compute_value(sim, c, index):
    """``c_ID`` / ``c_ID[i]`` for formulas and thermo: global scalar, vector element or per-atom
    column (collective for global values)."""
    if index is None:
        if c.has_scalar:
            return c.scalar(sim)
        if c.has_peratom and c.peratom_cols == 0:
            return c.peratom(sim)
        raise DeckError(f"compute {c.id} ({c.style}) has no global scalar or per-atom vector; use c_{c.id}[i]")
    if c.vector_size:
        if not 1 <= index <= c.vector_size:
            raise DeckError(f"c_{c.id}[{index}]: index out of range 1..{c.vector_size}")
        return float(c.vector(sim)[index - 1])
    if c.has_peratom and c.peratom_cols:
        if not 1 <= index <= c.peratom_cols:
            raise DeckError(f"c_{c.id}[{index}]: index out of range 1..{c.peratom_cols}")
        return c.peratom(sim)[:, index - 1]
    raise DeckError(f"compute {c.id} ({c.style}) has no global vector or per-atom array to index")


def check_column(obj, kind, index, flavor, what):
    """A ``c_ID[i]`` / ``f_ID[i]`` reference to ``obj`` (a compute or fix) with ``index`` (1-based int,
    or None) into its ``flavor`` ("local" or "peratom") output: an index past its columns is a
    DeckError naming ``what`` (e.g. "dump 1"), raised before any value is read.  An output of one
    column takes no index but 1.  Objects that do not declare their column count are not checked."""
    ncol = getattr(obj, f"{flavor}_cols", None)
    if ncol is None or index is None:
        return
    if index < 1:
        raise DeckError(f"{what}: {kind}_{obj.id}[{index}]: column indices start at 1")
    if index > max(ncol, 1):
        noun = "compute" if kind == "c" else "fix"
        shape = f"{ncol} columns" if ncol else "one column (no index)"
        raise DeckError(f"{what}: {kind}_{obj.id}[{index}] is past the end: {noun} {obj.id} ({obj.style}) "
                        f"has {shape} of {flavor} values")
