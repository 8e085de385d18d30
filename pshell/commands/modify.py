"""Commands that change particles: group, set, displace_atoms, velocity."""

import numpy as np

from ..deck.args import need, to_float, to_int, yes_no
from ..deck.context import SimContext
from ..deck.expression import ExpressionError
from ..errors import DeckError, NotImplementedInPshell
from ..state.atom_style import has_phase
from . import command
from .setup import get_region


# ---- group ---------------------------------------------------------------------------------------------
def _id_or_type_selection(values, field, nmax, what):
    """Boolean selection over owned atoms for ``group ... type|id`` value lists (ranges allowed)."""
    if len(values) >= 2 and values[0] in ("<", ">", "<=", ">=", "==", "!=", "<>"):
        op = values[0]
        a = to_int(values[1], what)
        if op == "<>":
            if len(values) != 3:
                raise DeckError(f"group {what} <> needs two values")
            b = to_int(values[2], what)
            return (field >= a) & (field <= b)
        return {"<": field < a, ">": field > a, "<=": field <= a, ">=": field >= a, "==": field == a,
                "!=": field != a}[op]
    sel = np.zeros(len(field), dtype=bool)
    for v in values:
        if "*" in v or ":" in v:
            a, _, b = v.replace(":", "*").partition("*")
            lo = to_int(a, what) if a else 1
            hi = to_int(b, what) if b else nmax
            sel |= (field >= lo) & (field <= hi)
        else:
            sel |= field == to_int(v, what)
    return sel


@command("group")
def group(deck, args):
    need(args, 2, "a group ID and a style")
    sim = deck.sim
    gid, style, rest = args[0], args[1], args[2:]
    groups = sim.groups
    if style == "delete":
        if gid == "all":
            raise DeckError("cannot delete group all")
        bit = groups.bit(gid)
        for f in sim.fixes:
            if f.group == gid:
                raise DeckError(f"cannot delete group {gid}: fix {f.id} uses it")
        p = sim.particles
        p.mask[:p.nall] &= ~bit
        del groups.bits[gid]
        return
    if gid == "all":
        raise DeckError("group all cannot be redefined")
    sim.require_box("group")
    p = sim.particles
    n = p.nlocal
    if style == "region":
        need(rest, 1, "group ID region region-ID")
        sel = get_region(sim, rest[0]).contains(p.x[:n])
    elif style == "type":
        need(rest, 1, "group ID type T ...")
        sel = _id_or_type_selection(rest, p.type[:n], sim.ntypes, "atom type")
    elif style in ("id", "molecule"):
        if style == "molecule":
            raise NotImplementedInPshell("group molecule")
        need(rest, 1, "group ID id I ...")
        sel = _id_or_type_selection(rest, p.tag[:n], max(sim.maxtag, 1), "atom id")
    elif style == "empty":
        sel = np.zeros(n, dtype=bool)
    elif style in ("union", "subtract", "intersect"):
        need(rest, 1 if style == "union" else 2, f"group ID {style} G1 G2 ...")
        bits = [groups.bit(g) for g in rest]
        m = p.mask[:n]
        if style == "union":
            sel = np.zeros(n, dtype=bool)
            for b in bits:
                sel |= (m & b) != 0
        elif style == "intersect":
            sel = np.ones(n, dtype=bool)
            for b in bits:
                sel &= (m & b) != 0
        else:
            sel = (m & bits[0]) != 0
            for b in bits[1:]:
                sel &= (m & b) == 0
    elif style == "clear":
        bit = groups.create(gid)
        if sim.par.any(np.any(p.mask[:n] & bit)):
            p.mask[:n] &= ~bit
            sim.invalidate(rebuild=True, forces=False)
        return
    elif style in ("variable", "include", "dynamic", "static"):
        raise NotImplementedInPshell(f"group {style}")
    else:
        raise DeckError(f"group: unknown style '{style}' (expected region, type, id, empty, union, subtract, "
                        f"intersect, clear or delete)")
    bit = groups.create(gid)
    before = p.mask[:n].copy()
    p.mask[:n][sel] |= bit
    if sim.par.any(np.any(p.mask[:n] != before)):
        sim.invalidate(rebuild=True, forces=False)    # ghosts carry group bits
    count = int(sim.par.sum(int(np.count_nonzero(p.mask[:n] & bit))))
    deck.out.print(f"{count} atoms in group {gid}")


# ---- set -------------------------------------------------------------------------------------------------------
SET_FIELDS = {"x": ("x", 0), "y": ("x", 1), "z": ("x", 2), "vx": ("v", 0), "vy": ("v", 1), "vz": ("v", 2)}


def _select(sim, kind, ident):
    p = sim.particles
    n = p.nlocal
    if kind == "atom":
        return _id_or_type_selection([ident], p.tag[:n], max(sim.maxtag, 1), "atom id")
    if kind == "type":
        return _id_or_type_selection([ident], p.type[:n], sim.ntypes, "atom type")
    if kind == "group":
        return (p.mask[:n] & sim.groups.bit(ident)) != 0
    if kind == "region":
        return get_region(sim, ident).contains(p.x[:n])
    raise DeckError(f"set: expected atom, type, group or region, got '{kind}'")


def _values(deck, word, sel, what):
    """A set value: a number or ``v_name`` (an atom-style variable, per selected atom)."""
    if word.startswith("v_"):
        try:
            vals = deck.sim.variables.evaluate(word[2:], SimContext(deck.sim))
        except KeyError:
            raise DeckError(f"set {what}: unknown variable '{word[2:]}'") from None
        except ExpressionError as e:
            raise DeckError(f"set {what}: {e}") from None
        return np.broadcast_to(vals, sel.shape)[sel]
    return to_float(word, what)


@command("set")
def set_(deck, args):
    need(args, 4, "set atom|type|group|region ID keyword value ...")
    sim = deck.sim
    sim.require_box("set")
    p = sim.particles
    sel = _select(sim, args[0], args[1])
    count = int(sim.par.sum(int(np.count_nonzero(sel))))
    i = 2
    while i < len(args):
        kw = args[i]
        if i + 1 >= len(args):
            raise DeckError(f"set: keyword '{kw}' needs a value")
        val = args[i + 1]
        n = p.nlocal
        if kw in SET_FIELDS:
            name, col = SET_FIELDS[kw]
            getattr(p, name)[:n, col][sel] = _values(deck, val, sel, kw)
        elif kw == "type":
            t = to_int(val, "atom type")
            if not 1 <= t <= sim.ntypes:
                raise DeckError(f"set type: atom type {t} is out of range 1..{sim.ntypes}")
            p.type[:n][sel] = t
            p.mass[:n][sel] = sim.type_mass[t]
        elif kw == "mass":
            m = _values(deck, val, sel, "mass")
            if np.any(np.asarray(m) <= 0):
                raise DeckError("set mass: mass must be > 0")
            p.mass[:n][sel] = m
        elif kw == "rheo/status":
            s = to_int(val, "rheo/status")
            if s not in (0, 1):
                raise DeckError(f"set rheo/status: expected 0 (fluid) or 1 (solid), got {s}")
            if not has_phase(sim.atom_style):
                raise DeckError("set rheo/status needs atom_style rheo or hybrid rheo bond")
            p.phase[:n][sel] = s
        elif kw in ("image",):
            raise NotImplementedInPshell(f"set {kw}")
        else:
            raise NotImplementedInPshell(f"set keyword {kw}", "supported: type mass x y z vx vy vz rheo/status")
        deck.out.print(f"Setting atom values ...\n  {count} settings made for {kw}")
        i += 2
    sim.invalidate(rebuild=True, forces=True)     # ghosts carry positions, types, masses and phases


@command("displace_atoms")
def displace_atoms(deck, args):
    need(args, 5, "displace_atoms group move dx dy dz [units box|lattice]")
    sim = deck.sim
    sim.require_box("displace_atoms")
    if args[1] != "move":
        raise NotImplementedInPshell(f"displace_atoms {args[1]}", "supported: move")
    units = "lattice"
    rest = args[5:]
    if rest:
        if len(rest) != 2 or rest[0] != "units" or rest[1] not in ("box", "lattice"):
            raise DeckError("displace_atoms: expected 'units box' or 'units lattice' after dx dy dz")
        units = rest[1]
    d = np.array([to_float(a, "displacement") for a in args[2:5]])
    if units == "lattice":
        d *= sim.lattice.spacing()
    p = sim.particles
    sel = (p.mask[:p.nlocal] & sim.groups.bit(args[0])) != 0
    p.x[:p.nlocal][sel] += d
    sim.invalidate()


# ---- velocity ------------------------------------------------------------------------------------------------
def _splitmix(z):
    """Counter-based 64-bit hash (splitmix64), vectorised over a uint64 array."""
    z = z + np.uint64(0x9E3779B97F4A7C15)
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


def _uniform(keys, seed, stream):
    """Uniform [0, 1) numbers from keys (uint64 array): the same key gives the same number on any rank."""
    with np.errstate(over="ignore"):
        h = _splitmix(keys ^ _splitmix(np.array([seed * 7919 + stream], dtype=np.uint64)))
    return (h >> np.uint64(11)).astype(np.float64) * (1.0 / 9007199254740992.0)


def _group_temperature(sim, sel):
    p = sim.particles
    v = p.v[:p.nlocal][sel]
    mv2 = float(sim.par.sum(float((p.mass[:p.nlocal][sel] * (v * v).sum(axis=1)).sum())))
    ngroup = int(sim.par.sum(int(np.count_nonzero(sel))))
    dof = sim.dimension * ngroup - sim.dimension
    return (sim.units.mvv2e * mv2 / (dof * sim.units.boltz) if dof > 0 else 0.0), ngroup


def _zero_momentum(sim, sel):
    p = sim.particles
    n = p.nlocal
    m = p.mass[:n][sel]
    acc = np.zeros(4)
    acc[0] = m.sum()
    acc[1:] = (m[:, None] * p.v[:n][sel]).sum(axis=0)
    acc = sim.par.sum(acc)
    if acc[0] > 0:
        p.v[:n][sel] -= acc[1:] / acc[0]


@command("velocity")
def velocity(deck, args):
    need(args, 2, "velocity group style args")
    sim = deck.sim
    sim.require_box("velocity")
    p = sim.particles
    n = p.nlocal
    sel = (p.mask[:n] & sim.groups.bit(args[0])) != 0
    style = args[1]
    nfixed = {"set": 3, "create": 2, "ramp": 6, "zero": 1, "scale": 1}.get(style)
    if nfixed is None:
        raise DeckError(f"velocity: expected set, create, ramp, zero or scale, got '{style}'")
    need(args, 2 + nfixed, f"velocity group {style} with {nfixed} values")
    pos, opts = args[2:2 + nfixed], args[2 + nfixed:]
    o = {"dist": "uniform", "sum": False, "mom": True, "rot": False, "loop": "all", "units": "lattice"}
    i = 0
    while i < len(opts):
        kw = opts[i]
        if i + 1 >= len(opts):
            raise DeckError(f"velocity: keyword '{kw}' needs a value")
        val = opts[i + 1]
        if kw == "dist" and val in ("uniform", "gaussian"):
            o["dist"] = val
        elif kw in ("sum", "mom", "rot"):
            o[kw] = yes_no(val, kw)
        elif kw == "loop" and val in ("all", "local", "geom"):
            o["loop"] = val
        elif kw == "units" and val in ("box", "lattice"):
            o["units"] = val
        elif kw in ("temp", "bias", "rigid"):
            raise NotImplementedInPshell(f"velocity keyword {kw}")
        else:
            raise DeckError(f"velocity: bad keyword or value '{kw} {val}'")
        i += 2
    if o["rot"]:
        raise NotImplementedInPshell("velocity rot yes")
    scale = sim.lattice.spacing() if o["units"] == "lattice" else np.ones(3)
    v = p.v[:n]
    if style == "set":
        for d in range(3):
            if pos[d] == "NULL":
                continue
            val = to_float(pos[d], "velocity component") * scale[d]
            if o["sum"]:
                v[sel, d] += val
            else:
                v[sel, d] = val
    elif style == "ramp":
        dims = {"vx": 0, "vy": 1, "vz": 2}
        if pos[0] not in dims or pos[3] not in ("x", "y", "z"):
            raise DeckError("velocity ramp: expected vx|vy|vz vlo vhi x|y|z clo chi")
        vd, cd = dims[pos[0]], "xyz".index(pos[3])
        vlo, vhi = to_float(pos[1], "vlo") * scale[vd], to_float(pos[2], "vhi") * scale[vd]
        clo, chi = to_float(pos[4], "clo") * scale[cd], to_float(pos[5], "chi") * scale[cd]
        if chi == clo:
            raise DeckError(f"velocity ramp: the coordinate range {pos[4]}..{pos[5]} is empty (expected clo < chi)")
        frac = np.clip((p.x[:n, cd] - clo) / (chi - clo), 0.0, 1.0)
        ramp = vlo + frac * (vhi - vlo)
        if o["sum"]:
            v[sel, vd] += ramp[sel]
        else:
            v[sel, vd] = ramp[sel]
    elif style == "zero":
        if pos[0] == "linear":
            _zero_momentum(sim, sel)
        elif pos[0] == "angular":
            raise NotImplementedInPshell("velocity zero angular")
        else:
            raise DeckError(f"velocity zero: expected linear or angular, got '{pos[0]}'")
    elif style in ("create", "scale"):
        t_target = to_float(pos[0], "temperature")
        if t_target < 0:
            raise DeckError(f"velocity {style}: temperature must be >= 0, got {t_target:g}")
        if style == "create":
            seed = to_int(pos[1], "random seed")
            if seed <= 0:
                raise DeckError(f"velocity create: seed must be a positive integer, got {seed}")
            if o["loop"] == "geom":
                keys = (np.ascontiguousarray(p.x[:n]).view(np.uint64) * np.uint64(0x100000001B3)).sum(axis=1) \
                    if n else np.zeros(0, dtype=np.uint64)
            elif o["loop"] == "all":
                keys = p.tag[:n].astype(np.uint64)
            else:
                keys = (p.tag[:n].astype(np.uint64) + np.uint64(sim.par.rank) * np.uint64(1 << 40))
            comps = []
            for d in range(3):
                if o["dist"] == "uniform":
                    comps.append(_uniform(keys, seed, d) - 0.5)
                else:
                    u1 = np.maximum(_uniform(keys, seed, 10 + d), 1e-300)
                    u2 = _uniform(keys, seed, 20 + d)
                    comps.append(np.sqrt(-2.0 * np.log(u1)) * np.cos(2.0 * np.pi * u2))
            new = np.stack(comps, axis=1) / np.sqrt(p.mass[:n])[:, None]
            if sim.dimension == 2:
                new[:, 2] = 0.0
            if o["sum"]:
                v[sel] += new[sel]
            else:
                v[sel] = new[sel]
            if o["mom"]:
                _zero_momentum(sim, sel)
        t_now, _ = _group_temperature(sim, sel)
        if t_now > 0:
            v[sel] *= np.sqrt(t_target / t_now)
    sim.invalidate(rebuild=False, forces=True)

