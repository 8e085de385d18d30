"""Bond topology commands: create_bonds and delete_bonds (SPEC 1, 7)."""

import numpy as np

from ..deck.args import bounds, need, positive, to_float, to_int
from ..errors import DeckError, NotImplementedInPshell
from ..kernels import shell as kshell
from ..state.bonds import BOND_DTYPE
from . import command


def _strip_special(args, style):
    """Accept LAMMPS's trailing ``special yes|no`` (shell bonds never change special lists)."""
    if len(args) >= 2 and args[-2] == "special":
        if args[-1] not in ("yes", "no"):
            raise DeckError(f"create_bonds {style}: special expects yes or no, got '{args[-1]}'")
        return args[:-2]
    return args


def _need_bonds(sim, what):
    sim.require_box(what)
    if sim.nbondtypes == 0:
        raise DeckError(f"{what}: the box has no bond types (create_box ... bond/types N)")


@command("create_bonds")
def create_bonds(deck, args):
    """``create_bonds single/bond T I J`` or ``create_bonds many G1 G2 T rmin rmax`` (new bonds are pending)."""
    need(args, 1, "create_bonds single/bond T I J | many G1 G2 T rmin rmax")
    sim = deck.sim
    _need_bonds(sim, "create_bonds")
    style = args[0]
    args = _strip_special(args, style)
    if style == "single/bond":
        if len(args) != 4:
            raise DeckError("create_bonds single/bond: expected T I J [special yes|no]")
        btype = to_int(args[1], "bond type")
        if not 1 <= btype <= sim.nbondtypes:
            raise DeckError(f"bond type {btype} is out of range 1..{sim.nbondtypes}")
        t1, t2 = sorted((to_int(args[2], "atom id"), to_int(args[3], "atom id")))
        if t1 == t2:
            raise DeckError(f"create_bonds single/bond: cannot bond atom {t1} to itself")
        p = sim.particles
        owned = p.tag[:p.nlocal]
        found = sim.par.sum(np.array([np.count_nonzero(owned == t1), np.count_nonzero(owned == t2)]))
        for t, c in zip((t1, t2), found):
            if c != 1:
                raise DeckError(f"create_bonds single/bond: atom {t} does not exist")
        pos = np.zeros((2, 3))
        for k, t in enumerate((t1, t2)):
            hit = np.flatnonzero(owned == t)
            if len(hit):
                pos[k] = p.x[hit[0]]
        pos = sim.par.sum(pos)
        dist = float(np.linalg.norm(sim.box.minimum_image(pos[0] - pos[1])))
        if np.any(owned == t1):
            rows = np.zeros(1, dtype=BOND_DTYPE)
            rows["tag1"], rows["tag2"], rows["btype"] = t1, t2, btype
            sim.bonds.append(rows)
        sim.max_bond_created = max(sim.max_bond_created, dist)
        sim.invalidate()
        deck.out.print("Created 1 bonds")
    elif style == "many":
        if len(args) != 6:
            raise DeckError(f"create_bonds many: expected G1 G2 T rmin rmax, got {len(args) - 1} values")
        bit1, bit2 = sim.groups.bit(args[1]), sim.groups.bit(args[2])
        btype = to_int(args[3], "bond type")
        if not 1 <= btype <= sim.nbondtypes:
            raise DeckError(f"bond type {btype} is out of range 1..{sim.nbondtypes}")
        rmin = positive(to_float(args[4], "rmin"), "rmin", allow_zero=True)
        rmax = positive(to_float(args[5], "rmax"), "rmax")
        if rmin > rmax:
            raise DeckError(f"create_bonds many: rmin {rmin:g} > rmax {rmax:g}")
        box = sim.box
        longest = min([0.5 * box.prd[d] for d in range(box.dimension) if box.periodic[d]] +
                      [float(np.linalg.norm(box.prd[:box.dimension]))])
        if rmax > longest:
            raise DeckError(f"create_bonds many: rmax {rmax:g} is longer than any bond this box can hold "
                            f"({longest:g}: half the shortest periodic side, or the box diagonal)")
        sim.ensure_lists(min_cut=rmax)
        p, b = sim.particles, sim.bonds
        start, nbr = sim.neighbor_pairs()
        cap = max(1024, 8 * p.nlocal)
        while True:
            out_a = np.zeros(cap, dtype=np.int64)
            out_b = np.zeros(cap, dtype=np.int64)
            m = kshell.pairs_in_shell(p.x, p.tag, p.mask, p.nlocal, start, nbr, bit1, bit2, rmin, rmax, out_a, out_b)
            if m <= cap:
                break
            cap = 2 * m
        a, c = out_a[:m], out_b[:m]
        rows = np.zeros(m, dtype=BOND_DTYPE)
        rows["tag1"], rows["tag2"], rows["btype"] = p.tag[a], p.tag[c], btype
        # no duplicate of an existing bond of this type, nor two images of one pair
        key_new = rows["tag1"] * (sim.maxtag + 1) + rows["tag2"]
        live = b.btype[:b.n] == btype
        key_old = b.tag1[:b.n][live] * (sim.maxtag + 1) + b.tag2[:b.n][live]
        _, first = np.unique(key_new, return_index=True)
        keep = np.zeros(m, dtype=bool)
        keep[first] = True
        keep &= ~np.isin(key_new, key_old)
        rows, a, c = rows[keep], a[keep], c[keep]
        b.append(rows, a, c)
        total = int(sim.par.sum(len(rows)))
        sim.max_bond_created = max(sim.max_bond_created, rmax)
        sim.invalidate()
        deck.out.print(f"Created {total} bonds")
    else:
        raise NotImplementedInPshell(f"create_bonds {style}", "supported: single/bond, many")


@command("delete_bonds")
def delete_bonds(deck, args):
    """``delete_bonds G stats`` | ``delete_bonds G multi|bond T [remove]`` (turned-off bonds become type 0)."""
    need(args, 2, "delete_bonds group style [args] [remove]")
    sim = deck.sim
    _need_bonds(sim, "delete_bonds")
    b = sim.bonds
    style = args[1]
    rest = args[2:]
    if style == "stats":
        sim.groups.bit(args[0])
        _stats(deck)
        return
    for kw in ("any", "undo"):
        if kw in rest:
            raise NotImplementedInPshell(f"delete_bonds keyword {kw}", "supported: remove, special")
    remove = "remove" in rest
    rebuild_special = "special" in rest
    rest = [r for r in rest if r not in ("remove", "special")]
    if style == "multi":
        if rest:
            raise DeckError(f"delete_bonds multi: unexpected '{rest[0]}' (expected remove or special)")
        sel_type = np.ones(b.n, dtype=bool)
    elif style == "bond":
        if len(rest) != 1:
            raise DeckError("delete_bonds bond: expected a bond type (or range; 0 = broken bonds)")
        if rest[0] == "0":
            lo = hi = 0
        else:
            lo, hi = bounds(rest[0], sim.nbondtypes, "bond type")
        sel_type = (b.btype[:b.n] >= lo) & (b.btype[:b.n] <= hi)
    elif style in ("atom", "angle", "dihedral", "improper", "partial"):
        raise NotImplementedInPshell(f"delete_bonds {style}", "supported: multi, bond T, stats")
    else:
        raise DeckError(f"delete_bonds: unknown style '{style}'")
    sim.ensure_lists()
    p = sim.particles
    bit = sim.groups.bit(args[0])
    # the far end of a broken bond may be out of reach (i2 = -1): such a bond goes with its owner
    i2 = b.i2[:b.n]
    far_mask = np.where(i2 >= 0, p.mask[np.maximum(i2, 0)], p.mask[b.i1[:b.n]])
    in_group = ((p.mask[b.i1[:b.n]] & bit) != 0) & ((far_mask & bit) != 0)
    sel = sel_type & in_group
    _check_special_pairs(sim, sel, remove and rebuild_special)
    nsel = int(sim.par.sum(int(np.count_nonzero(sel))))
    if remove:
        b.keep(~sel)
    else:
        b.btype[:b.n][sel] = 0
        b.enabled[:b.n][sel] = 0
        b.fbond[:b.n][sel] = 0.0
    sim.invalidate(rebuild=False, forces=True)
    deck.out.print(f"Deleting bonds ...\n  {nsel} bonds {'removed' if remove else 'turned off (type 0)'}")


def _check_special_pairs(sim, sel, removed_and_rebuilt):
    """Refuse a deletion whose pairs LAMMPS would keep excluded (collective: the same verdict on every rank).

    pshell's 1-2 weights follow the live bonds (kernels.special), so a pair whose bond is turned off
    or removed interacts again at the next force call.  LAMMPS keeps its special lists unless
    ``special`` rebuilds them, and its rebuild counts turned-off bonds as bonds: only ``remove special``
    lets the pair interact again.  That matters for the live bonds of types that enter special lists
    when the 1-2 lj weight is not 1 (bpm/spring bonds with pair rheo/solid or bpm/spring)."""
    from ..kernels.special import special_bond_types
    if sim.special_lj[0] == 1.0 or removed_and_rebuilt:
        return
    types = special_bond_types(sim)
    if not types.any():
        return
    bt = sim.bonds.btype[:sim.bonds.n]
    hit = int(sim.par.sum(int(np.count_nonzero(sel & (bt > 0) & types[np.maximum(bt, 0)]))))
    if hit:
        raise NotImplementedInPshell(
            "delete_bonds on bonds in the special lists without remove special",
            f"{hit} selected bond(s) enter the special lists with 1-2 lj weight {sim.special_lj[0]:g}: LAMMPS "
            f"keeps their pairs weighted until 'remove special' rebuilds the lists, pshell's weights follow "
            f"the live bonds; add 'remove special'")


def _stats(deck):
    """Counts per bond type, including type 0 (broken), split into pending and enabled (collective)."""
    sim = deck.sim
    b = sim.bonds
    nt = sim.nbondtypes
    t = b.btype[:b.n]
    on = b.enabled[:b.n] == 1
    counts = np.zeros((nt + 1, 2), dtype=np.int64)
    np.add.at(counts, (t, on.astype(np.int64)), 1)
    counts = sim.par.sum(counts)
    lines = ["Bond statistics:", f"  type 0 (broken): {int(counts[0].sum())}"]
    for k in range(1, nt + 1):
        lines.append(f"  type {k}: {int(counts[k].sum())} ({int(counts[k, 0])} pending, {int(counts[k, 1])} enabled)")
    lines.append(f"  {int(counts.sum())} bonds in the table, {int(counts[1:].sum())} of type > 0")
    deck.out.print("\n".join(lines))
