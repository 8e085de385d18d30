"""Computes: ``reduce``, ``nbond/atom``, ``rheo/property/atom``, ``bond/local``, ``property/local``.

Per-atom results are rank-local arrays over owned atoms; local results are rank-local rows (one per
bond of type > 0 owned by this rank, in bond-table order, so ``bond/local`` and ``property/local``
rows line up in a ``dump local``); global results are reduced over all ranks.
"""

import math
import re

import numpy as np

from ..deck.args import to_int
from ..deck.context import PERATOM, SimContext, check_column, compute_value
from ..deck.expression import ExpressionError
from ..errors import DeckError, NotImplementedInPshell
from ..state.status import PHASECHECK, SPLASH, SURFACE
from .base import Compute, register

REF = re.compile(r"^([cfv])_([A-Za-z0-9_]+)(?:\[(\d+|\*)\])?$")


def _require_lists(sim, what):
    """Bond partners must be resolved: rebuild the lists now if a command changed the state."""
    if sim.needs_rebuild or sim.restore_from_hold:
        sim.ensure_lists()


def bond_rows(sim, groupbit=1):
    """Indices of the live bonds (type > 0) of this rank with both atoms in the group, in table
    order (rank-local)."""
    b, p = sim.bonds, sim.particles
    live = b.btype[:b.n] > 0
    if groupbit != 1:
        live &= ((p.mask[b.i1[:b.n]] & groupbit) != 0) & ((p.mask[b.i2[:b.n]] & groupbit) != 0)
    return np.flatnonzero(live)


def bonds_per_atom(sim, weights):
    """Per owned atom, the sum of ``weights`` (one per table row) over the bonds it belongs to
    (either end; ghost ends folded back to their owners; the far end of a broken bond whose partner
    is out of reach is not counted).  Collective."""
    p, b = sim.particles, sim.bonds
    nall = p.nall
    counts = np.zeros(nall)
    if b.n:
        counts += np.bincount(b.i1[:b.n], weights=weights, minlength=nall)[:nall]
        reach = b.i2[:b.n] >= 0
        counts += np.bincount(b.i2[:b.n][reach], weights=weights[reach], minlength=nall)[:nall]
    sim.exchange.reverse(counts, "sum")
    return counts[:p.nlocal]


@register("compute", "nbond/atom")
class ComputeNBondAtom(Compute):
    """``compute ID group nbond/atom [bond/type N]``: per owned atom, the bonds of type > 0 (pending
    and enabled) it belongs to, at either end, as LAMMPS's compute_nbond_atom.cpp; with ``bond/type N``
    only bonds of type N (N >= 1; a type no bond has gives 0, as LAMMPS).  0 for atoms outside the
    group.  Rank-local, collective (ghost ends are folded back to their owners)."""

    has_peratom = True

    def __init__(self, sim, cid, group, args):
        super().__init__(sim, cid, group, args)
        self.btype = None
        i = 0
        while i < len(args):
            if args[i] != "bond/type":
                raise DeckError(f"compute nbond/atom: unknown keyword '{args[i]}' (expected bond/type)")
            if i + 1 >= len(args):
                raise DeckError("compute nbond/atom: bond/type needs a bond type")
            self.btype = to_int(args[i + 1], "compute nbond/atom bond/type")
            if self.btype <= 0:
                raise DeckError(f"compute nbond/atom: expected a bond type >= 1 after bond/type, got {args[i + 1]}")
            i += 2

    def peratom(self, sim):
        _require_lists(sim, f"compute {self.id} nbond/atom")
        b = sim.bonds
        types = b.btype[:b.n]
        out = bonds_per_atom(sim, ((types > 0) if self.btype is None else (types == self.btype)).astype(np.float64))
        return np.where(sim.particles.mask[:sim.particles.nlocal] & self.groupbit, out, 0.0)


def _surface_label(p, n):
    st = p.status[:n]
    return np.where(st & SURFACE, 1.0, np.where(st & SPLASH, 2.0, 0.0))


def _column(name, col=None):
    if col is None:
        return lambda p, n: getattr(p, name)[:n].astype(np.float64)
    return lambda p, n: getattr(p, name)[:n, col].astype(np.float64)


# property -> (field it reads, value of the owned rows); LAMMPS's names (compute_rheo_property_atom.cpp)
RHEO_PROPS = {
    "nbond/shell": (None, None),
    "surface/r": ("rsurface", _column("rsurface")),
    "status": ("status", _column("status")),
    "coordination": ("coord", _column("coord")),
    "phase": ("status", lambda p, n: (p.status[:n] & PHASECHECK).astype(np.float64)),
    "surface": ("status", _surface_label),
    "rho": ("rho", _column("rho")),
    "viscosity": ("viscosity", _column("viscosity")),
    "surface/divr": ("divr", _column("divr")),
    "energy": ("esph", _column("esph")),
    "temperature": ("temperature", _column("temperature")),
    "heatflow": ("heatflow", _column("heatflow")),
    "conductivity": ("conductivity", _column("conductivity")),
    "chi": ("chi", _column("chi")),
    "pressure": ("rho", None),
    "cv": ("temperature", None),
}
for _a, _c in enumerate("xyz"):
    RHEO_PROPS[f"surface/n/{_c}"] = ("nsurface", _column("nsurface", _a))
    RHEO_PROPS[f"shift/v/{_c}"] = ("vshift", _column("vshift", _a))
for _a, _c in enumerate("xyz"):
    for _b, _d in enumerate("xyz"):
        RHEO_PROPS[f"grad/v/{_c}{_d}"] = ("gradv", (_a, _b))
RHEO_NEEDS = {"rsurface": "fix rheo", "coord": "fix rheo", "divr": "fix rheo ... surface/detection with pair rheo",
              "nsurface": "fix rheo ... surface/detection with pair rheo", "vshift": "fix rheo ... shift with pair rheo",
              "gradv": "fix rheo with pair rheo", "chi": "fix rheo ... interface/reconstruct with pair rheo",
              "viscosity": "atom_style rheo or rheo/thermal"}
RHEO_NOT_IMPLEMENTED = ("kernel/order",)


@register("compute", "rheo/property/atom")
class ComputeRheoPropertyAtom(Compute):
    """``nbond/shell`` (enabled shell bonds), ``surface/r``, ``status``, ``coordination``, ``phase``."""

    has_peratom = True

    def __init__(self, sim, cid, group, args):
        super().__init__(sim, cid, group, args)
        if not args:
            raise DeckError("compute rheo/property/atom: expected at least one property")
        for a in args:
            if a in RHEO_NOT_IMPLEMENTED or a.startswith("stress/"):
                raise NotImplementedInPshell(f"compute rheo/property/atom {a}")
            if a not in RHEO_PROPS:
                raise DeckError(f"compute rheo/property/atom: unknown property '{a}' "
                                f"(expected {', '.join(RHEO_PROPS)})")
        self.props = list(args)
        self.peratom_cols = 0 if len(args) == 1 else len(args)

    def _pressure(self, sim, n):
        """p(rho) of the owned rows from fix rheo/pressure's law, recomputed as LAMMPS does."""
        fixes = sim.fix_by_style("rheo/pressure")
        if not fixes or not sim.fix_by_style("rheo"):
            raise DeckError(f"compute {self.id} rheo/property/atom pressure needs fix rheo and fix rheo/pressure")
        out = np.zeros(n)
        fixes[0].pressure_of(sim, sim.particles.rho, n, out)
        return out

    def _cv(self, sim, n):
        """The specific heat of the owned rows' types (fix rheo/thermal's table, energy/(mass temperature))."""
        fixes = sim.fix_by_style("rheo/thermal")
        if not fixes:
            raise DeckError(f"compute {self.id} rheo/property/atom cv needs fix rheo/thermal")
        return fixes[0].tables["cv"][sim.particles.type[:n]].astype(np.float64)

    def peratom(self, sim):
        p = sim.particles
        n = p.nlocal
        cols = []
        for a in self.props:
            if a == "nbond/shell":
                _require_lists(sim, f"compute {self.id} nbond/shell")
                b = sim.bonds
                w = ((b.btype[:b.n] > 0) & (b.enabled[:b.n] == 1)).astype(np.float64)
                cols.append(bonds_per_atom(sim, w))
            else:
                field, value = RHEO_PROPS[a]
                if not p.has(field):
                    raise DeckError(f"compute {self.id} rheo/property/atom {a} needs "
                                    + RHEO_NEEDS.get(field, "atom_style rheo or rheo/thermal"))
                if a == "pressure":
                    cols.append(self._pressure(sim, n))
                elif a == "cv":
                    cols.append(self._cv(sim, n))
                elif field == "gradv":
                    ai, bi = value
                    dim = sim.box.dimension
                    if ai >= dim or bi >= dim:
                        raise DeckError(f"compute {self.id} rheo/property/atom {a}: no such component in {dim}d")
                    cols.append(p.gradv[:n, ai * dim + bi].copy())
                else:
                    cols.append(value(p, n))
        mask = (p.mask[:n] & self.groupbit) != 0
        out = np.stack(cols, axis=1) * mask[:, None]
        return out[:, 0] if self.peratom_cols == 0 else out


BOND_LOCAL = ("dist", "force", "engpot", "engelastic", "b1", "b2")
BOND_LOCAL_LAMMPS = ("dx", "dy", "dz", "fx", "fy", "fz", "velvib", "omega", "engtrans", "engrot", "engvib")


@register("compute", "bond/local")
class ComputeBondLocal(Compute):
    """Per bond of type > 0 with both atoms in the group: ``dist`` (length), ``force`` (the scalar force applied, positive =
    repulsive; 0 while pending), ``engpot`` (0, as LAMMPS: the bond is dissipative), ``engelastic``
    (pshell: elastic energy of the force law), ``b1`` (r0; 0 while pending), ``b2`` (timer)."""

    has_local = True

    def __init__(self, sim, cid, group, args):
        super().__init__(sim, cid, group, args)
        if not args:
            raise DeckError("compute bond/local: expected at least one value")
        for a in args:
            if a in BOND_LOCAL_LAMMPS:
                raise NotImplementedInPshell(f"compute bond/local {a}")
            if a not in BOND_LOCAL:
                raise DeckError(f"compute bond/local: unknown value '{a}' (expected {', '.join(BOND_LOCAL)})")
        self.values = list(args)
        self.local_cols = 0 if len(args) == 1 else len(args)

    def local(self, sim):
        _require_lists(sim, f"compute {self.id} bond/local")
        p, b = sim.particles, sim.bonds
        rows = bond_rows(sim, self.groupbit)
        r = b.lengths(p.x, rows)
        cols = []
        for a in self.values:
            if a == "dist":
                cols.append(r)
            elif a == "force":
                cols.append(b.fbond[rows].copy())
            elif a == "engpot":
                cols.append(np.zeros(len(rows)))
            elif a == "engelastic":
                cols.append(sim.bond_style.elastic_energy(b, rows, r) if sim.bond_style else np.zeros(len(rows)))
            elif a == "b1":
                cols.append(b.r0[rows].copy())
            else:
                cols.append(b.timer[rows].copy())
        out = np.stack(cols, axis=1) if cols else np.zeros((len(rows), 0))
        return out[:, 0] if self.local_cols == 0 else out


PROPERTY_LOCAL = ("btype", "batom1", "batom2")


@register("compute", "property/local")
class ComputePropertyLocal(Compute):
    """Per bond of type > 0 with both atoms in the group: ``btype``, ``batom1`` (tag1), ``batom2`` (tag2)."""

    has_local = True

    def __init__(self, sim, cid, group, args):
        super().__init__(sim, cid, group, args)
        if not args:
            raise DeckError("compute property/local: expected at least one attribute")
        for a in args:
            if a not in PROPERTY_LOCAL:
                if a[0] in "patidn":
                    raise NotImplementedInPshell(f"compute property/local {a}", "bonds only: btype batom1 batom2")
                raise DeckError(f"compute property/local: unknown attribute '{a}'")
        self.attrs = list(args)
        self.local_cols = 0 if len(args) == 1 else len(args)

    def local(self, sim):
        _require_lists(sim, f"compute {self.id} property/local")
        b = sim.bonds
        rows = bond_rows(sim, self.groupbit)
        src = {"btype": b.btype, "batom1": b.tag1, "batom2": b.tag2}
        cols = [src[a][rows].astype(np.float64) for a in self.attrs]
        out = np.stack(cols, axis=1)
        return out[:, 0] if self.local_cols == 0 else out


MODES = ("sum", "min", "max", "ave", "sumsq", "avesq", "sumabs", "aveabs")


@register("compute", "reduce")
class ComputeReduce(Compute):
    """``compute ID group reduce MODE input ... [inputs peratom|local]``: one input gives a scalar,
    several a vector.  Inputs: x y z vx vy vz fx fy fz, c_ID, c_ID[i], c_ID[*], f_ID, f_ID[i], v_name."""

    def __init__(self, sim, cid, group, args):
        super().__init__(sim, cid, group, args)
        if len(args) < 2:
            raise DeckError("compute reduce: expected a mode and at least one input")
        self.mode = args[0]
        if self.mode not in MODES:
            raise DeckError(f"compute reduce: unknown mode '{self.mode}' (expected {', '.join(MODES)})")
        self.flavor = "peratom"
        inputs = []
        i = 1
        while i < len(args):
            a = args[i]
            if a == "inputs":
                if i + 1 >= len(args) or args[i + 1] not in ("peratom", "local"):
                    raise DeckError("compute reduce: 'inputs' expects peratom or local")
                self.flavor = args[i + 1]
                i += 2
                continue
            if a == "replace":
                raise NotImplementedInPshell("compute reduce replace")
            if a in PERATOM or REF.match(a):
                inputs.append(a)
            else:
                raise DeckError(f"compute reduce: unknown input '{a}'")
            i += 1
        if not inputs:
            raise DeckError("compute reduce: expected at least one input")
        self.inputs = inputs
        self.extensive = self.mode in ("sum", "sumsq", "sumabs")
        self.has_scalar = len(inputs) == 1 and "*" not in inputs[0]
        self.vector_size = 0 if self.has_scalar else len(inputs)
        self._expanded = None

    def init(self, sim):
        self._expanded = None
        self._expand(sim)

    def _expand(self, sim):
        """Resolve wildcards and validate references (needs the computes/fixes to exist)."""
        if self._expanded is not None:
            return self._expanded
        out = []
        for a in self.inputs:
            m = REF.match(a)
            if m is None:
                out.append(("atom", a, None))
                continue
            kind, name, idx = m.groups()
            if kind == "c":
                if name not in sim.computes:
                    raise DeckError(f"compute {self.id} reduce: no compute with ID '{name}'")
                c = sim.computes[name]
                if not (c.has_local if self.flavor == "local" else c.has_peratom):
                    raise DeckError(f"compute {self.id} reduce: compute {name} ({c.style}) has no {self.flavor} "
                                    f"values (inputs {self.flavor})")
                if idx == "*":
                    ncol = c.local_cols if self.flavor == "local" else c.peratom_cols
                    out.extend(("c", name, k) for k in range(1, max(ncol, 1) + 1))
                else:
                    check_column(c, kind, int(idx) if idx else None, self.flavor, f"compute {self.id} reduce")
                    out.append(("c", name, int(idx) if idx else None))
            elif kind == "f":
                fix = sim.fix_by_id(name)
                if fix is None:
                    raise DeckError(f"compute {self.id} reduce: no fix with ID '{name}'")
                index = int(idx) if idx and idx != "*" else None
                check_column(fix, kind, index, self.flavor, f"compute {self.id} reduce")
                out.append(("f", name, index))
            else:
                out.append(("v", name, None))
        self._expanded = out
        self.vector_size = len(out) if len(out) > 1 else 0
        self.has_scalar = len(out) == 1
        return out

    def _column(self, sim, item):
        kind, name, idx = item
        if self.flavor == "local":
            if kind == "c":
                data = sim.computes[name].local(sim)
            elif kind == "f":
                data = sim.fix_by_id(name).local(sim)
            else:
                raise DeckError(f"compute {self.id} reduce: variables are not local inputs")
            if data.ndim == 2:
                return data[:, (idx or 1) - 1]
            return data
        p = sim.particles
        n = p.nlocal
        if kind == "atom":
            data = PERATOM[name](p, sim.box, n)
        elif kind == "c":
            data = compute_value(sim, sim.computes[name], idx)
        elif kind == "f":
            fix = sim.fix_by_id(name)
            data = fix.peratom(sim)
            if data.ndim == 2:
                data = data[:, (idx or 1) - 1]
        else:
            try:
                data = sim.variables.evaluate(name, SimContext(sim))
            except ExpressionError as e:
                raise DeckError(f"compute {self.id} reduce: {e}") from None
        if not isinstance(data, np.ndarray):
            raise DeckError(f"compute {self.id} reduce: input '{name}' is not per-atom")
        return data[(p.mask[:n] & self.groupbit) != 0]

    def _reduce(self, sim, col):
        mode = self.mode
        if mode in ("sum", "ave"):
            s, n = sim.par.sum(np.array([col.sum(), float(len(col))]))
            return s if mode == "sum" else (s / n if n else 0.0)
        if mode in ("sumsq", "avesq"):
            s, n = sim.par.sum(np.array([(col * col).sum(), float(len(col))]))
            return s if mode == "sumsq" else (s / n if n else 0.0)
        if mode in ("sumabs", "aveabs"):
            s, n = sim.par.sum(np.array([np.abs(col).sum(), float(len(col))]))
            return s if mode == "sumabs" else (s / n if n else 0.0)
        if mode == "min":
            v = sim.par.min(float(col.min()) if len(col) else math.inf)
        else:
            v = sim.par.max(float(col.max()) if len(col) else -math.inf)
        return v if math.isfinite(v) else 0.0

    def scalar(self, sim):
        items = self._expand(sim)
        return float(self._reduce(sim, self._column(sim, items[0])))

    def vector(self, sim):
        return np.array([self._reduce(sim, self._column(sim, it)) for it in self._expand(sim)])
