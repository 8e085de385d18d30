"""Style commands: pair_style, pair_coeff, bond_style, bond_coeff, fix, unfix, compute,
uncompute, dump, dump_modify, undump, write_dump."""

from ..deck.args import need
from ..errors import DeckError, NotImplementedInPshell
from ..state.fields import has_bonds
from ..styles.base import REGISTRY, lookup
from ..styles.bond_hybrid import LAMMPS_BOND_STYLES
from . import command

@command("pair_style")
def pair_style(deck, args):
    need(args, 1, "a pair style")
    sim = deck.sim
    sim.require_box("pair_style")
    cls = lookup("pair", args[0])
    new = cls(sim, args[1:])
    old = sim.pair
    if old is not None and type(old) is type(new):
        new.coeffs = old.coeffs
    if old is None or not old.same_settings(new) or new.coeffs != old.coeffs:
        sim.invalidate(rebuild=False, forces=True)
    sim.pair = new


@command("pair_coeff")
def pair_coeff(deck, args):
    sim = deck.sim
    if sim.pair is None:
        raise DeckError("pair_coeff needs a pair_style first")
    before = dict(sim.pair.coeffs)
    sim.pair.coeff(sim, args)
    if sim.pair.coeffs != before:
        sim.invalidate(rebuild=False, forces=True)


@command("bond_style")
def bond_style(deck, args):
    need(args, 1, "a bond style")
    sim = deck.sim
    sim.require_box("bond_style")
    if not has_bonds(sim.atom_style):
        raise DeckError(f"bond_style: atom_style {sim.atom_style} has no bonds (use bond or hybrid rheo bond)")
    if args[0] in LAMMPS_BOND_STYLES and args[0] not in REGISTRY["bond"]:
        raise NotImplementedInPshell(f"bond_style {args[0]}", "pshell implements "
                                     f"{', '.join(sorted(REGISTRY['bond']))}")
    cls = lookup("bond", args[0])
    new = cls(sim, args[1:])
    old = sim.bond_style
    if old is None:
        p = sim.particles
        n = p.nlocal
        p.xref[:n] = p.x[:n] + p.image[:n] * sim.box.prd
    else:
        new.adopt(old)
    if old is None or not old.same_settings(new):
        sim.invalidate(rebuild=False, forces=True)
    sim.bond_style = new


@command("bond_coeff")
def bond_coeff(deck, args):
    sim = deck.sim
    if sim.bond_style is None:
        raise DeckError("bond_coeff needs a bond_style first")
    if sim.bond_style.coeff(sim, args):
        sim.invalidate(rebuild=False, forces=True)


@command("fix")
def fix(deck, args):
    need(args, 3, "fix ID group style args")
    sim = deck.sim
    sim.require_box("fix")
    fid, group, style = args[0], args[1], args[2]
    cls = lookup("fix", style)
    new = cls(sim, fid, group, args[3:])
    old = sim.fix_by_id(fid)
    same = False
    if old is not None:
        if old.style != style:
            raise DeckError(f"fix ID '{fid}' is in use by a fix {old.style}; unfix it first")
        state = old.state()
        if state is not None:
            new.load_state(state)
        same = old.args == new.args and old.group == new.group
        sim.fixes[sim.fixes.index(old)] = new
    else:
        saved = sim.saved_fix_states.pop(fid, None)     # from read_restart: (style, group, args, state)
        if saved is not None and saved[0] == style:
            if saved[3] is not None:
                new.load_state(saved[3])
            same = (saved[1], saved[2]) == (new.group, new.args)
        sim.fixes.append(new)
    if new.changes_forces and not same:
        sim.invalidate(rebuild=False, forces=True)


@command("unfix")
def unfix(deck, args):
    if len(args) != 1:
        raise DeckError("unfix: expected one fix ID")
    sim = deck.sim
    f = sim.fix_by_id(args[0])
    if f is None:
        raise DeckError(f"unfix: no fix with ID '{args[0]}'")
    sim.fixes.remove(f)
    if f.changes_forces:
        sim.invalidate(rebuild=False, forces=True)


@command("compute")
def compute(deck, args):
    need(args, 3, "compute ID group style args")
    sim = deck.sim
    sim.require_box("compute")
    cid = args[0]
    if cid in sim.computes:
        raise DeckError(f"compute ID '{cid}' is already in use (uncompute it first)")
    cls = lookup("compute", args[2])
    sim.computes[cid] = cls(sim, cid, args[1], args[3:])


@command("uncompute")
def uncompute(deck, args):
    if len(args) != 1:
        raise DeckError("uncompute: expected one compute ID")
    if deck.sim.computes.pop(args[0], None) is None:
        raise DeckError(f"uncompute: no compute with ID '{args[0]}'")


@command("dump")
def dump(deck, args):
    need(args, 5, "dump ID group style N file fields ...")
    sim = deck.sim
    sim.require_box("dump")
    did = args[0]
    if any(d.id == did for d in sim.dumps):
        raise DeckError(f"dump ID '{did}' is already in use (undump it first)")
    cls = lookup("dump", args[2])
    sim.dumps.append(cls(sim, did, args[1], args[3:]))


def _dump_by_id(sim, did):
    for d in sim.dumps:
        if d.id == did:
            return d
    raise DeckError(f"no dump with ID '{did}'")


@command("dump_modify")
def dump_modify(deck, args):
    need(args, 2, "dump_modify ID keyword value ...")
    _dump_by_id(deck.sim, args[0]).modify(args[1:])


@command("undump")
def undump(deck, args):
    if len(args) != 1:
        raise DeckError("undump: expected one dump ID")
    sim = deck.sim
    sim.dumps.remove(_dump_by_id(sim, args[0]))


@command("write_dump")
def write_dump(deck, args):
    """``write_dump group style file fields ... [modify keyword value ...]``"""
    need(args, 3, "write_dump group style file fields ...")
    sim = deck.sim
    sim.require_box("write_dump")
    words = list(args)
    mod = []
    if "modify" in words:
        k = words.index("modify")
        words, mod = words[:k], words[k + 1:]
    cls = lookup("dump", words[1])
    d = cls(sim, "write_dump", words[0], ["1", words[2]] + words[3:])
    if mod:
        d.modify(mod)
    sim.ensure_lists()
    d.init(sim)
    d.write(sim)

