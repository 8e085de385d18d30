"""Commands that change particles: group, set, velocity."""

import numpy as np

from ..deck.args import need, to_float, to_int, yes_no
from ..deck.context import SimContext
from ..deck.expression import ExpressionError
from ..deck.variables import evaluate_variable, variable_style
from ..errors import DeckError, NotImplementedInPshell
from ..random_park import (GAUSSIAN, LARGEST_SEED, UNIFORM, check_seed, triples_by_coordinate, triples_by_tag,
                           triples_in_sequence)
from ..state.fields import LAMMPS_NAME, has_rheo, has_thermal
from ..styles.compute_temp import ComputeTemp, group_temperature
from ..styles.fix_group import FixGroup, dynamic_fix_id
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
        dynamic = sim.fix_by_id(dynamic_fix_id(gid))
        if dynamic is not None:
            sim.fixes.remove(dynamic)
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
        for g in rest:
            if sim.fix_by_id(dynamic_fix_id(g)) is not None:
                raise DeckError(f"group {gid} {style}: cannot use the dynamic group {g} (LAMMPS's rule)")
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
    elif style == "dynamic":
        _dynamic(deck, gid, rest)
        return
    elif style == "static":
        if rest:
            raise DeckError(f"group {gid} static takes no arguments")
        groups.bit(gid)
        old = sim.fix_by_id(dynamic_fix_id(gid))
        if old is not None:
            sim.fixes.remove(old)
        count = int(sim.par.sum(int(np.count_nonzero(p.mask[:n] & groups.bit(gid)))))
        deck.out.print(f"{count} atoms in group {gid}")
        return
    elif style in ("variable", "include"):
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


def _dynamic(deck, gid, rest):
    """``group ID dynamic PARENT [region R] [var V] [every N]``: the fix GROUP_ID (see
    :mod:`pshell.styles.fix_group`) at the end of the fix list, replacing an earlier one, as LAMMPS."""
    sim = deck.sim
    need(rest, 2, f"group {gid} dynamic PARENT keyword value ...")
    parent = rest[0]
    if parent == gid:
        raise DeckError(f"group {gid} dynamic: a dynamic group cannot be its own parent")
    sim.groups.bit(parent)
    new = FixGroup(sim, gid, parent, rest[1:])
    sim.groups.create(gid)
    old = sim.fix_by_id(new.id)
    if old is not None:
        sim.fixes.remove(old)
    sim.fixes.append(new)      # the run's set-up assigns the group (and recomputes forces if it changed)
    deck.out.print(f"dynamic group {gid} defined")


# ---- set -------------------------------------------------------------------------------------------------------
SET_FIELDS = {"x": ("x", 0), "y": ("x", 1), "z": ("x", 2), "vx": ("v", 0), "vy": ("v", 1), "vz": ("v", 2)}


SET_SCALARS = {"rheo/rho": "rho", "sph/e": "esph"}     # set keyword -> per-atom float64 field


def _need_field(sim, kw, test):
    """Refuse ``set KW`` (as LAMMPS does) when the atom style lacks its field."""
    if not test(sim.atom_style):
        raise DeckError(f"set {kw}: atom_style {LAMMPS_NAME[sim.atom_style or 'atomic']} has no such attribute "
                        f"(use {'rheo/thermal' if kw == 'sph/e' else 'rheo or rheo/thermal'}, or a hybrid with it)")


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
            _need_field(sim, kw, has_rheo)
            p.status[:n][sel] = s        # the whole word, as LAMMPS's set.cpp: surface bits too are cleared
        elif kw in SET_SCALARS:
            _need_field(sim, kw, has_thermal if kw == "sph/e" else has_rheo)
            getattr(p, SET_SCALARS[kw])[:n][sel] = _values(deck, val, sel, kw)
        elif kw in ("image",):
            raise NotImplementedInPshell(f"set {kw}")
        else:
            raise NotImplementedInPshell(f"set keyword {kw}", "supported: type mass x y z vx vy vz rheo/status "
                                         "rheo/rho sph/e")
        deck.out.print(f"Setting atom values ...\n  {count} settings made for {kw}")
        i += 2
    sim.invalidate(rebuild=True, forces=True)     # ghosts carry positions, types, masses, status and rho


# ---- velocity ------------------------------------------------------------------------------------------------
# LAMMPS's velocity.cpp: loop local discards WARMUP draws; group.cpp: EPSILON decides whether the
# inertia tensor is inverted or diagonalised in zero_rotation.
LOCAL_WARMUP = 100
INERTIA_EPSILON = 1.0e-6
MAX_LOOP_ALL_ATOMS = 2**31 - 1
VELOCITY_ARGS = {"set": 3, "create": 2, "ramp": 6, "zero": 1, "scale": 1}


def _velocity_options(deck, opts):
    """The keyword/value pairs after the style's arguments, with LAMMPS's defaults and checks."""
    o = {"dist": "uniform", "sum": False, "mom": True, "rot": False, "loop": "all", "units": "lattice",
         "temp": None, "bias": False}
    choices = {"dist": ("uniform", "gaussian"), "loop": ("all", "local", "geom"), "units": ("box", "lattice")}
    for i in range(0, len(opts), 2):
        kw = opts[i]
        if i + 1 >= len(opts):
            raise DeckError(f"velocity: keyword '{kw}' needs a value")
        val = opts[i + 1]
        if kw in choices:
            if val not in choices[kw]:
                raise DeckError(f"velocity: expected {' or '.join(choices[kw])} after {kw}, got '{val}'")
            o[kw] = val
        elif kw in ("sum", "mom", "rot", "bias"):
            o[kw] = yes_no(val, f"velocity {kw}")
        elif kw == "temp":
            o["temp"] = _temperature_compute(deck.sim, val)
        elif kw == "rigid":
            raise NotImplementedInPshell("velocity keyword rigid")
        else:
            raise DeckError(f"velocity: unknown keyword '{kw}' (expected dist, sum, mom, rot, temp, bias, loop, "
                            f"rigid or units)")
    if o["bias"]:
        if o["temp"] is None:
            raise DeckError("velocity: bias yes needs a temperature compute given by the temp keyword")
        raise DeckError(f"velocity: compute {o['temp'].id} ({o['temp'].style}) does not calculate a velocity bias "
                        f"(pshell has no biased temperature computes)")
    return o


def _temperature_compute(sim, cid):
    """The compute named by ``velocity ... temp ID``; it must compute a temperature."""
    c = sim.computes.get(cid)
    if c is None:
        raise DeckError(f"velocity temp: no compute with ID '{cid}'")
    if not isinstance(c, ComputeTemp):
        raise DeckError(f"velocity temp: compute {cid} ({c.style}) does not compute a temperature")
    return c


def _temperature(deck, o, group, groupbit):
    """Temperature for rescaling: the ``temp`` compute's, or the velocity group's (collective)."""
    c = o["temp"]
    if c is None:
        return group_temperature(deck.sim, groupbit)[0]
    if c.group != group:
        deck.out.warning("Mismatch between velocity and compute groups")
    return c.scalar(deck.sim)


def _rescale(sim, sel, t_old, t_new, what):
    """Scale the selected velocities by sqrt(t_new / t_old), as LAMMPS (which refuses t_old = 0)."""
    if t_old == 0.0:
        raise DeckError(f"velocity {what}: cannot rescale a temperature of 0 (the group has no kinetic energy "
                        f"or fewer than 2 atoms)")
    sim.particles.v[:sim.particles.nlocal][sel] *= np.sqrt(t_new / t_old)


def _group_count(sim, sel):
    return int(sim.par.sum(int(np.count_nonzero(sel))))


def _zero_momentum(sim, sel):
    """Subtract the group's centre-of-mass velocity (collective)."""
    p = sim.particles
    n = p.nlocal
    m = p.mass[:n][sel]
    acc = np.zeros(4)
    acc[0] = m.sum()
    acc[1:] = (m[:, None] * p.v[:n][sel]).sum(axis=0)
    acc = sim.par.sum(acc)
    if acc[0] <= 0:
        raise DeckError("velocity: cannot zero the momentum of a group with no atoms")
    p.v[:n][sel] -= acc[1:] / acc[0]


def _omega(angmom, inertia):
    """Angular velocity from L = I w, as LAMMPS's Group::omega: I inverted when its determinant
    exceeds INERTIA_EPSILON, otherwise w from the principal axes, ignoring moments below
    INERTIA_EPSILON times the largest (a line of atoms)."""
    det = np.linalg.det(inertia)
    if det > INERTIA_EPSILON:
        return np.linalg.solve(inertia, angmom)
    moments, axes = np.linalg.eigh(inertia)
    keep = moments >= INERTIA_EPSILON * moments.max()
    w = np.zeros(3)
    for k in np.flatnonzero(keep):
        w += (angmom @ axes[:, k]) / moments[k] * axes[:, k]
    return w


def _zero_rotation(sim, sel):
    """Subtract the group's rigid rotation w x (r - r_cm), with unwrapped positions (collective)."""
    p = sim.particles
    n = p.nlocal
    m = p.mass[:n][sel]
    xu = p.x[:n][sel] + p.image[:n][sel] * sim.box.prd
    v = p.v[:n][sel]
    acc = sim.par.sum(np.concatenate(([m.sum()], (m[:, None] * xu).sum(axis=0))))
    if acc[0] <= 0:
        raise DeckError("velocity: cannot zero the angular momentum of a group with no atoms")
    d = xu - acc[1:] / acc[0]
    md = m[:, None] * d
    inertia_local = -(md[:, :, None] * d[:, None, :]).sum(axis=0)
    inertia_local[np.diag_indices(3)] += (md * d).sum()
    sums = sim.par.sum(np.concatenate((np.cross(md, v).sum(axis=0), inertia_local.ravel())))
    w = _omega(sums[:3], sums[3:].reshape(3, 3))
    p.v[:n][sel] -= np.cross(w, d)


def _random_triples(sim, sel, seed, o):
    """(count of sel, 3) LAMMPS random numbers for the selected owned atoms, in owned-row order."""
    p = sim.particles
    n = p.nlocal
    dist = GAUSSIAN if o["dist"] == "gaussian" else UNIFORM
    if o["loop"] == "all":
        sim.update_natoms()
        if sim.natoms > MAX_LOOP_ALL_ATOMS:
            raise DeckError(f"velocity create loop all: {sim.natoms} atoms are more than {MAX_LOOP_ALL_ATOMS} "
                            f"(use loop geom)")
        if sim.maxtag != sim.natoms:
            raise DeckError(f"velocity create loop all: atom IDs must be consecutive 1..N (largest ID {sim.maxtag}, "
                            f"{sim.natoms} atoms); use loop geom")
        return triples_by_tag(seed, sim.natoms, p.tag[:n], dist)[sel]
    if o["loop"] == "geom":
        return triples_by_coordinate(seed, p.x[:n][sel], dist)
    rows = np.flatnonzero(sel)
    by_tag = np.argsort(p.tag[:n][rows], kind="stable")
    # LAMMPS seeds rank r with SEED + r; wrapping past the largest seed keeps every seed valid at any rank count
    rank_seed = (seed + sim.par.rank - 1) % LARGEST_SEED + 1
    out = np.empty((len(rows), 3))
    out[by_tag] = triples_in_sequence(rank_seed, len(rows), dist, warmup=LOCAL_WARMUP)
    return out


def _create(deck, group, sel, pos, o):
    """``velocity GROUP create T SEED``: LAMMPS's Velocity::create step by step (collective)."""
    sim = deck.sim
    p = sim.particles
    n = p.nlocal
    t_target = to_float(pos[0], "temperature")
    if t_target < 0:
        raise DeckError(f"velocity create: temperature must be >= 0, got {t_target:g}")
    seed = to_int(pos[1], "random seed")
    check_seed(seed, "velocity create")
    if _group_count(sim, sel) == 0:
        raise DeckError(f"velocity create: group {group} has no atoms")
    vhold = p.v[:n].copy() if o["sum"] else None
    new = _random_triples(sim, sel, seed, o) / np.sqrt(p.mass[:n][sel])[:, None]
    if sim.dimension == 2:
        new[:, 2] = 0.0
    p.v[:n][sel] = new
    if o["mom"]:
        _zero_momentum(sim, sel)
    if o["rot"]:
        _zero_rotation(sim, sel)
    _rescale(sim, sel, _temperature(deck, o, group, sim.groups.bit(group)), t_target, "create")
    if vhold is not None:
        p.v[:n][sel] += vhold[sel]


def _set(sim, sel, pos, scale, add):
    """``velocity GROUP set vx vy vz``, as LAMMPS's Velocity::set: each component a number (times the
    lattice spacing under ``units lattice``), NULL (left alone) or ``v_name`` of an equal-style
    (one value) or atom-style (per atom) variable, whose values are never scaled; all variables are
    evaluated before any velocity changes; ``sum yes`` adds instead of setting.  In 2d, vz must be 0,
    NULL or absent of variables (LAMMPS's errors).  Collective when a variable needs it."""
    values = []
    for d, word in enumerate(pos):
        if word == "NULL":
            values.append(None)
        elif word.startswith("v_"):
            variable_style(sim, word[2:], ("equal", "atom"), "velocity set")
            values.append(word[2:])
        else:
            values.append(to_float(word, f"velocity component v{'xyz'[d]}") * scale[d])
    if sim.dimension == 2:
        if isinstance(values[2], str):
            raise DeckError("velocity set: cannot set a variable z velocity in a 2d simulation")
        if values[2] is not None and values[2] != 0.0:
            raise DeckError(f"velocity set: cannot set a non-zero z velocity ({pos[2]}) in a 2d simulation")
    ctx = SimContext(sim)
    for d, val in enumerate(values):
        if isinstance(val, str):
            val = evaluate_variable(sim, val, ctx, "velocity set")
            values[d] = val[sel] if isinstance(val, np.ndarray) else float(val)
    v = sim.particles.v[:sim.particles.nlocal]
    for d, val in enumerate(values):
        if val is None:
            continue
        if add:
            v[sel, d] += val
        else:
            v[sel, d] = val


@command("velocity")
def velocity(deck, args):
    need(args, 2, "velocity group style args")
    sim = deck.sim
    sim.require_box("velocity")
    p = sim.particles
    n = p.nlocal
    group = args[0]
    sel = (p.mask[:n] & sim.groups.bit(group)) != 0
    style = args[1]
    nfixed = VELOCITY_ARGS.get(style)
    if nfixed is None:
        raise DeckError(f"velocity: expected set, create, ramp, zero or scale, got '{style}'")
    need(args, 2 + nfixed, f"velocity group {style} with {nfixed} values")
    pos, o = args[2:2 + nfixed], _velocity_options(deck, args[2 + nfixed:])
    scale = sim.lattice.spacing() if o["units"] == "lattice" else np.ones(3)
    v = p.v[:n]
    if style == "set":
        _set(sim, sel, pos, scale, o["sum"])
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
            _zero_rotation(sim, sel)
        else:
            raise DeckError(f"velocity zero: expected linear or angular, got '{pos[0]}'")
    elif style == "create":
        _create(deck, group, sel, pos, o)
    else:
        t_target = to_float(pos[0], "temperature")
        if t_target < 0:
            raise DeckError(f"velocity scale: temperature must be >= 0, got {t_target:g}")
        _rescale(sim, sel, _temperature(deck, o, group, sim.groups.bit(group)), t_target, "scale")
    sim.invalidate(rebuild=False, forces=True)
