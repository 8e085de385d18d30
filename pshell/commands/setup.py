"""Set-up commands: units, dimension, boundary, atom_style, lattice, region, create_box,
create_atoms, mass, timestep, neighbor, neigh_modify, comm_modify, newton, special_bonds, processors."""

import numpy as np

from ..deck.args import bounds, exactly, need, positive, to_float, to_int, yes_no
from ..deck import limits
from ..errors import DeckError, NotImplementedInPshell
from ..geometry.lattice import Lattice
from ..geometry.region import Region
from ..geometry.region_compound import CompoundRegion
from ..state.fields import ATOM_STYLES, has_bonds
from ..state.particles import Particles
from ..state.box import Box
from ..units import get_units
from ..kernels import neighbor as kneigh
from ..geometry.random_fill import random_points
from ..random_park import check_seed
from . import command
from . import molecule as molcmd



def _before_box(sim, what):
    if sim.box is not None:
        raise DeckError(f"{what} must come before the simulation box is defined")


@command("units")
def units(deck, args):
    exactly(args, 1, "a unit style (lj or si)")
    sim = deck.sim
    _before_box(sim, "units")
    sim.units = get_units(args[0])
    sim.dt = sim.units.dt
    sim.neighbor.skin = sim.units.skin
    if not sim.thermo.norm_set:
        sim.thermo.norm = sim.units.style == "lj"


@command("dimension")
def dimension(deck, args):
    exactly(args, 1, "2 or 3")
    sim = deck.sim
    _before_box(sim, "dimension")
    if args[0] not in ("2", "3"):
        raise DeckError(f"expected 2 or 3, got '{args[0]}'")
    sim.dimension = int(args[0])


@command("boundary")
def boundary(deck, args):
    sim = deck.sim
    _before_box(deck.sim, "boundary")
    sim.boundary = Box.parse_boundary(args)


@command("atom_style")
def atom_style(deck, args):
    sim = deck.sim
    _before_box(sim, "atom_style")
    key = " ".join(args)
    if key not in ATOM_STYLES:
        known = ", ".join(ATOM_STYLES)
        if args and args[0] in ("molecular", "full", "angle", "charge", "sphere", "bpm/sphere", "ellipsoid",
                                "body", "line", "tri", "dipole", "peri", "template", "hybrid"):
            raise NotImplementedInPshell(f"atom_style {key}", f"supported: {known}")
        raise DeckError(f"expected one of {known}; got '{key}'")
    sim.atom_style = ATOM_STYLES[key][0]
    sim.particles = Particles()            # no atoms before the box: a second atom_style replaces the first
    sim.particles.set_style(sim.atom_style)


@command("lattice")
def lattice(deck, args):
    need(args, 2, "a lattice style and a scale")
    sim = deck.sim
    try:
        sim.lattice = Lattice.from_args(args, sim.units.style, sim.dimension)
    except ValueError as e:
        raise DeckError(str(e)) from None
    if sim.lattice.style != "none":
        sp = sim.lattice.spacing()
        deck.out.print(f"Lattice spacing in x,y,z = {sp[0]:.8g} {sp[1]:.8g} {sp[2]:.8g}")


@command("region")
def region(deck, args):
    need(args, 2, "a region ID and a style")
    sim = deck.sim
    rid = args[0]
    if args[1] == "delete":
        if rid not in sim.regions:
            raise DeckError(f"region {rid} does not exist")
        del sim.regions[rid]
        return
    if rid in sim.regions:
        raise DeckError(f"region ID '{rid}' is already in use")
    if args[1] not in ("block", "sphere", "cylinder", "union", "intersect"):
        raise NotImplementedInPshell(f"region style {args[1]}",
                                     "supported: block, sphere, cylinder, union, intersect")
    box_lo = sim.box.lo if sim.box is not None else None
    box_hi = sim.box.hi if sim.box is not None else None
    try:
        if args[1] in ("union", "intersect"):
            sim.regions[rid] = CompoundRegion.from_args(rid, args[1:], sim.regions)
        else:
            sim.regions[rid] = Region.from_args(rid, args[1:], box_lo, box_hi, sim.lattice, sim.dimension)
    except ValueError as e:
        raise DeckError(str(e)) from None


def get_region(sim, rid):
    if rid not in sim.regions:
        raise DeckError(f"unknown region '{rid}'")
    return sim.regions[rid]


@command("create_box")
def create_box(deck, args):
    """``create_box N region-ID [bond/types M] [extra/... K] ...``"""
    need(args, 2, "the number of atom types and a region ID")
    sim = deck.sim
    _before_box(sim, "create_box")
    if sim.atom_style is None:
        sim.atom_style = "atomic"
    ntypes = to_int(args[0], "number of atom types")
    positive(ntypes, "number of atom types")
    reg = get_region(sim, args[1])
    if reg.style != "block" or not reg.interior:
        raise DeckError("create_box needs a block region with side in (pshell has orthogonal boxes only)")
    if reg.bbox() is None:
        raise DeckError(f"region {reg.id} has an infinite bound (INF or -INF): a box needs finite bounds")
    lo, hi = reg.bbox()
    limits.check_box_extent(lo, hi, sim.dimension)
    if np.any(hi <= lo):
        d = int(np.argmax(hi <= lo))
        raise DeckError(f"region {reg.id} has zero width along {'xyz'[d]} ({lo[d]:g} to {hi[d]:g}): "
                        f"a box needs lo < hi")
    nbondtypes = 0
    i = 2
    while i < len(args):
        kw = args[i]
        if i + 1 >= len(args):
            raise DeckError(f"create_box: keyword '{kw}' needs a value")
        if kw == "bond/types":
            nbondtypes = to_int(args[i + 1], "bond/types")
            positive(nbondtypes, "bond/types", allow_zero=True)
            if nbondtypes and not has_bonds(sim.atom_style):
                raise DeckError(f"create_box bond/types: atom_style {sim.atom_style} has no bonds "
                                f"(use bond or hybrid rheo bond)")
        elif kw.startswith("extra/") or kw in ("angle/types", "dihedral/types", "improper/types"):
            if kw in ("angle/types", "dihedral/types", "improper/types") and to_int(args[i + 1], kw) > 0:
                raise NotImplementedInPshell(f"create_box {kw}", "pshell has bonds only")
        else:
            raise DeckError(f"create_box: unknown keyword '{kw}'")
        i += 2
    limits.check_type_tables(sim.par, ntypes, nbondtypes)
    if sim.dimension == 2:
        if sim.boundary[2] != ("p", "p"):
            raise DeckError("a 2d simulation needs a periodic z boundary (boundary ... p)")
        if not (lo[2] < 0 < hi[2]):
            raise DeckError(f"a 2d box must straddle z = 0, got z from {lo[2]:g} to {hi[2]:g}")
    sim.set_ntypes(ntypes, nbondtypes)
    sim.set_box(Box(lo, hi, sim.boundary, sim.dimension))
    deck.out.print(f"Created orthogonal box = ({lo[0]:.8g} {lo[1]:.8g} {lo[2]:.8g}) to "
                   f"({hi[0]:.8g} {hi[1]:.8g} {hi[2]:.8g})")
    g = sim.decomp.grid
    deck.out.print(f"  {g[0]} by {g[1]} by {g[2]} MPI processor grid")


def add_atoms(sim, x, atype, extra=None, first=None, in_step=False):
    """Append atoms at positions ``x`` (n,3; the same array on all ranks, in tag order) with type(s)
    ``atype``; each rank keeps the ones in its brick.  New tags are ``first, first + 1, ...``
    (default: after the current maximum).  Collective.  ``extra`` maps field names to per-atom
    arrays (n,) to set (names the atom style lacks are skipped).  ``in_step``: called by a fix inside
    a timestep, whose rebuild and force pass follow, so the forces the step ends with stay valid for
    the next run.  Returns the count."""
    n = len(x)
    first = sim.maxtag + 1 if first is None else first
    p, b = sim.particles, sim.bonds
    if p.nghost:
        # appending drops the ghosts: forget their tag-map entries too, or the next rebuild (which
        # clears the entries of the rows it finds) would chain stale ghost rows into the new map;
        # and bond partners that were ghosts are unresolved until then (their rows are reused)
        kneigh.clear_tag_map(p.tag, p.nall, sim.tagmap)
        b.i2[:b.n][b.i2[:b.n] >= p.nlocal] = -1
    rows = p.new_rows(n)
    rows["tag"] = np.arange(first, first + n, dtype=np.int64)
    rows["type"] = atype
    rows["mask"] = 1
    rows["x"] = x
    if "xref" in rows.dtype.names:
        rows["xref"] = x
    if "rho" in rows.dtype.names:
        rows["rho"] = 1.0            # LAMMPS's AtomVecRheo(Thermal)::create_atom_post
    rows["mass"] = sim.type_mass[rows["type"]]
    for k, v in (extra or {}).items():
        if k in rows.dtype.names:       # a field the atom style lacks (xref without bonds) is left out
            rows[k] = v
    owner = sim.decomp.owner_rank(x) if n else np.zeros(0, dtype=np.int64)
    sim.particles.append_local(rows[owner == sim.par.rank])
    sim.update_natoms()
    sim.maxtag = max(sim.maxtag, first + n - 1)
    sim.invalidate(forces=not in_step)
    return n


#: LAMMPS's Domain::set_initial_box widens a shrink-wrapped (``s``) side by this fraction of the box
#: length when the box is created, so create_atoms keeps lattice points up to that far outside it
SHRINK_WRAP_SMALL = 1.0e-4


def _box_points(sim, lo, hi):
    """Lattice points in [lo, hi) clipped to the box, as LAMMPS's create_atoms: half-open on every
    side (a point on the upper bound of an ``f`` or ``m`` side is left out), with an ``s`` side
    widened by SHRINK_WRAP_SMALL of the box length."""
    box = sim.box
    lo = np.maximum(lo, box.lo).astype(np.float64)
    hi = np.minimum(hi, box.hi).astype(np.float64)
    for d in range(3):
        if not box.periodic[d]:
            lower, upper = box.boundary[d]
            if lower == "s":
                lo[d] = min(lo[d], box.lo[d] - SHRINK_WRAP_SMALL * box.prd[d])
            if upper == "s":
                hi[d] = max(hi[d], box.hi[d] + SHRINK_WRAP_SMALL * box.prd[d])
    if sim.dimension == 2:
        lo[2], hi[2] = -0.5, 0.5
    count = sim.lattice.candidates_in_box(lo, hi)
    limits.check_memory(sim.par, count * limits.BYTES_PER_ATOM,
                        f"create_atoms on {count:.4g} lattice points (lattice {sim.lattice.style} spacing "
                        f"{sim.lattice.spacing()[0]:.4g} in a box {np.max(hi - lo):.4g} wide)")
    return sim.lattice.points_in_box(lo, hi)


@command("create_atoms")
def create_atoms(deck, args):
    """``create_atoms type box | region ID | single x y z | random N seed region-ID [units box|lattice]``"""
    need(args, 2, "an atom type and a style (box, region, single, random)")
    sim = deck.sim
    sim.require_box("create_atoms")
    atype = to_int(args[0], "atom type")
    style = args[1]
    if style == "box":
        rest = args[2:]
    elif style == "region":
        need(args, 3, "create_atoms T region ID")
        rest = args[3:]
    elif style == "single":
        need(args, 5, "create_atoms T single x y z")
        rest = args[5:]
    elif style == "random":
        need(args, 5, "create_atoms T random N seed region-ID")
        rest = args[5:]
    else:
        raise NotImplementedInPshell(f"create_atoms {style}", "supported: box, region, single, random")
    units = "lattice"
    mol = None               # (template, seed, user rotation or None) of the mol keyword
    rotate = None
    i = 0
    while i < len(rest):
        if rest[i] == "units":
            if i + 1 >= len(rest) or rest[i + 1] not in ("box", "lattice"):
                raise DeckError(f"create_atoms: units expects box or lattice, got "
                                f"{repr(rest[i + 1]) if i + 1 < len(rest) else 'nothing'}")
            units = rest[i + 1]
            i += 2
        elif rest[i] == "mol":
            if i + 2 >= len(rest):
                raise DeckError("create_atoms mol: expected a molecule template ID and a random seed")
            mol = (molcmd.template(sim, rest[i + 1], "create_atoms"), to_int(rest[i + 2], "create_atoms mol seed"))
            i += 3
        elif rest[i] == "rotate":
            if i + 4 >= len(rest):
                raise DeckError("create_atoms rotate: expected an angle (degrees) and an axis Rx Ry Rz")
            rotate = [to_float(w, "create_atoms rotate") for w in rest[i + 1:i + 5]]
            if not any(rotate[1:]):
                raise DeckError("create_atoms rotate: the axis must not be zero")
            if sim.dimension == 2 and (rotate[1] or rotate[2]):
                raise DeckError("create_atoms rotate: in 2d the axis must be 0 0 Rz")
            i += 5
        elif rest[i] in ("basis", "remap", "overlap", "maxtry", "ratio", "subset", "var", "set",
                         "radscale", "meshmode"):
            raise NotImplementedInPshell(f"create_atoms keyword {rest[i]}")
        else:
            raise DeckError(f"create_atoms: unknown keyword '{rest[i]}'")
    if mol is None and not 1 <= atype <= sim.ntypes:
        raise DeckError(f"atom type {atype} is out of range 1..{sim.ntypes}")
    if mol is not None:
        molcmd.check_types(sim, mol[0], atype, "create_atoms")
    elif rotate is not None:
        raise DeckError("create_atoms rotate: needs the mol keyword")
    box = sim.box
    if style in ("box", "region"):
        if sim.lattice.style == "none":
            raise DeckError(f"create_atoms {style} needs a lattice (use the lattice command first)")
        if style == "box":
            x = _box_points(sim, box.lo, box.hi)
        else:
            reg = get_region(sim, args[2])
            if reg.has_open_face():
                raise NotImplementedInPshell(f"create_atoms region {reg.id} with an open face",
                                             "LAMMPS fills the lattice cells around such a region's box")
            ext = reg.bbox()
            # the region's box only narrows the scan (a cell of margin, as LAMMPS's loop bounds):
            # which points are kept is decided by the box rules and the region's inside test
            cell = sim.lattice.a
            lo, hi = (box.lo, box.hi) if ext is None else (ext[0] - cell, ext[1] + cell)
            x = _box_points(sim, np.asarray(lo, float), np.asarray(hi, float))
            x = x[reg.contains(x)]
    elif style == "single":
        x = np.array([[to_float(a, "coordinate") for a in args[2:5]]])
        if units == "lattice":
            x *= sim.lattice.spacing()
        xin = x.copy()
        for d in range(3):
            out = (xin[:, d] < box.lo[d]) | (xin[:, d] >= box.hi[d])
            if box.periodic[d] and np.any(out):      # a point inside keeps its bits, as in LAMMPS
                L = box.prd[d]
                xin[out, d] = box.lo[d] + np.mod(xin[out, d] - box.lo[d], L)
        if np.any(xin < box.lo) or np.any(xin > box.hi):
            raise DeckError(f"create_atoms single: point {x[0].tolist()} is outside the box")
        x = xin
    else:
        count = to_int(args[2], "number of atoms")
        seed = to_int(args[3], "random seed")
        positive(count, "number of atoms", allow_zero=True)
        positive(seed, "random seed")
        check_seed(seed, "create_atoms random")
        reg = None if args[4] == "NULL" else get_region(sim, args[4])
        limits.check_memory(sim.par, float(count) * limits.BYTES_PER_ATOM, f"create_atoms random of {count} atoms")
        x, skipped = random_points(seed, count, box, reg, sim.dimension)
        if skipped:
            deck.out.warning(f"Only inserted {count - skipped} particles out of {count}")
    if mol is None:
        n = add_atoms(sim, x, atype)
    else:
        n = molcmd.add_molecules(sim, *molcmd.place_copies(sim, mol[0], x, mol[1], rotate), mol[0], atype)
    deck.out.print(f"Created {n} atoms")


@command("mass")
def mass(deck, args):
    exactly(args, 2, "an atom type (or range) and a mass")
    sim = deck.sim
    sim.require_box("mass")
    lo, hi = bounds(args[0], sim.ntypes, "atom type")
    m = positive(to_float(args[1], "mass"), "mass")
    changed = bool(np.any(sim.type_mass[lo:hi + 1] != m) or not np.all(sim.type_mass_set[lo:hi + 1]))
    sim.type_mass[lo:hi + 1] = m
    sim.type_mass_set[lo:hi + 1] = True
    p = sim.particles
    sel = (p.type[:p.nlocal] >= lo) & (p.type[:p.nlocal] <= hi)
    p.mass[:p.nlocal][sel] = m
    if changed:
        sim.invalidate(rebuild=True, forces=True)    # ghosts carry masses


@command("timestep")
def timestep(deck, args):
    exactly(args, 1, "a timestep size")
    dt = to_float(args[0], "timestep size")
    if not dt > 0:
        raise DeckError(f"timestep must be > 0, got {dt:g}")
    deck.sim.dt = dt


@command("neighbor")
def neighbor(deck, args):
    exactly(args, 2, "a skin distance and a style (bin)")
    skin = positive(to_float(args[0], "neighbor skin"), "neighbor skin", allow_zero=True)
    if args[1] not in ("bin", "nsq", "multi"):
        raise DeckError(f"neighbor: expected bin, nsq or multi, got '{args[1]}'")
    sim = deck.sim
    if skin != sim.neighbor.skin:
        sim.neighbor.skin = skin
        sim.invalidate(rebuild=True, forces=False)


@command("neigh_modify")
def neigh_modify(deck, args):
    s = deck.sim.neighbor
    i = 0
    while i < len(args):
        kw = args[i]
        if i + 1 >= len(args):
            raise DeckError(f"neigh_modify: keyword '{kw}' needs a value")
        val = args[i + 1]
        if kw == "every":
            s.every = int(positive(to_int(val, "every"), "every"))
        elif kw == "delay":
            s.delay = int(positive(to_int(val, "delay"), "delay", allow_zero=True))
        elif kw == "check":
            s.check = yes_no(val, "check")
        elif kw == "once":
            s.once = yes_no(val, "once")
        elif kw == "include":
            # LAMMPS then lists only the group's atoms: their interactions with the others are dropped
            if val != "all":
                raise NotImplementedInPshell(f"neigh_modify include {val}",
                                             "neighbour lists of one group only; pshell lists every atom")
        elif kw in ("one", "page", "binsize", "cluster", "collection/type", "collection/interval"):
            pass
        elif kw == "exclude":
            raise NotImplementedInPshell("neigh_modify exclude")
        else:
            raise DeckError(f"neigh_modify: unknown keyword '{kw}'")
        i += 2


@command("comm_modify")
def comm_modify(deck, args):
    sim = deck.sim
    i = 0
    while i < len(args):
        kw = args[i]
        if i + 1 >= len(args):
            raise DeckError(f"comm_modify: keyword '{kw}' needs a value")
        if kw == "vel":
            sim.comm_vel = yes_no(args[i + 1], "vel")
        elif kw == "cutoff":
            sim.comm_cutoff = positive(to_float(args[i + 1], "cutoff"), "cutoff", allow_zero=True)
        elif kw == "balance":
            # pshell's own keyword: move the brick planes to the atoms (yes, the default) or keep them even
            sim.auto_balance = yes_no(args[i + 1], "balance")
            if not sim.auto_balance and sim.decomp is not None and not sim.decomp.even:
                sim.decomp.set_splits(sim.decomp.even_splits())
                sim.invalidate()
        elif kw == "mode":
            if args[i + 1] != "single":
                raise NotImplementedInPshell(f"comm_modify mode {args[i + 1]}")
        elif kw == "group":
            # LAMMPS then makes ghosts of the group's atoms only; "all" is its default
            if args[i + 1] != "all":
                raise NotImplementedInPshell(f"comm_modify group {args[i + 1]}",
                                             "ghosts of one group only; pshell makes ghosts of every atom")
        elif kw == "cutoff/multi":
            raise NotImplementedInPshell("comm_modify cutoff/multi", "it sets the cutoffs of mode multi")
        else:
            raise DeckError(f"comm_modify: unknown keyword '{kw}'")
        i += 2


@command("newton")
def newton(deck, args):
    if len(args) not in (1, 2) or any(a not in ("on", "off") for a in args):
        raise DeckError("newton: expected on or off (and optionally a second on/off for bonds)")
    deck.sim.newton = args[0] == "on"
    deck.sim.newton_bond = args[-1] == "on"


SPECIAL_PRESETS = {"amber": ((0.0, 0.0, 0.5), (0.0, 0.0, 5.0 / 6.0)), "charmm": ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0)),
                   "dreiding": ((0.0, 0.0, 1.0), (0.0, 0.0, 1.0)), "fene": ((0.0, 1.0, 1.0), (0.0, 1.0, 1.0))}


@command("special_bonds")
def special_bonds(deck, args):
    """The 1-2, 1-3, 1-4 weights (LAMMPS's keywords lj/coul, lj, coul and the presets).  The 1-2 lj
    weight scales pair rheo/solid and bpm/spring between particles bonded by a bond type that enters special lists
    (every type but rheo/shell's; :mod:`pshell.kernels.special`); other pair styles read no weight,
    and the weights feed bpm/spring's checks (docs/commands.md)."""
    sim = deck.sim
    lj, coul = list(sim.special_lj), list(sim.special_coul)
    i = 0
    while i < len(args):
        kw = args[i]
        if kw in ("lj/coul", "lj", "coul"):
            if len(args) - i < 4:
                raise DeckError(f"special_bonds: {kw} expects three weights")
            w = [to_float(a, f"special_bonds {kw} weight") for a in args[i + 1:i + 4]]
            if any(not 0.0 <= x <= 1.0 for x in w):
                raise DeckError(f"special_bonds: {kw} weights must be between 0 and 1, got {' '.join(args[i + 1:i + 4])}")
            if kw != "coul":
                lj = w
            if kw != "lj":
                coul = w
            i += 4
        elif kw in SPECIAL_PRESETS:
            lj, coul = (list(x) for x in SPECIAL_PRESETS[kw])
            i += 1
        elif kw in ("angle", "dihedral", "one/five"):
            if i + 1 >= len(args) or args[i + 1] not in ("yes", "no"):
                raise DeckError(f"special_bonds: {kw} expects yes or no")
            if args[i + 1] == "yes":
                raise NotImplementedInPshell(f"special_bonds {kw} yes", "pshell has no angles or dihedrals")
            i += 2
        else:
            raise DeckError(f"special_bonds: unknown keyword '{kw}' (expected lj/coul, lj, coul, amber, charmm, "
                            f"dreiding, fene, angle, dihedral, one/five)")
    sim.special_lj, sim.special_coul = tuple(lj), tuple(coul)
    sim.warn_once("special_bonds", "special_bonds weights act only on pair rheo/solid and bpm/spring between "
                  "particles bonded by a bond style other than rheo/shell (rheo/shell bonds never enter special "
                  "lists, and other pair styles act between bonded particles as between any others)")


@command("processors")
def processors(deck, args):
    need(args, 3, "Px Py Pz (numbers or *)")
    sim = deck.sim
    _before_box(sim, "processors")
    grid = []
    for a in args[:3]:
        grid.append(None if a == "*" else int(positive(to_int(a, "processor count"), "processor count")))
    if len(args) > 3:
        raise NotImplementedInPshell(f"processors keyword {args[3]}")
    prod = int(np.prod([g for g in grid if g is not None])) if any(g is not None for g in grid) else 1
    if sim.par.size % prod or (None not in grid and prod != sim.par.size):
        raise DeckError(f"processors {' '.join(args[:3])} does not fit {sim.par.size} ranks "
                        f"(the product must equal the rank count)")
    if sim.dimension == 2 and grid[2] not in (None, 1):
        raise DeckError("processors: a 2d simulation cannot split z (use 1 or * for Pz)")
    sim.user_grid = grid


@command("thermo")
def thermo(deck, args):
    exactly(args, 1, "an output interval")
    n = to_int(args[0], "thermo interval")
    deck.sim.thermo.every = int(positive(n, "thermo interval", allow_zero=True))


@command("thermo_style")
def thermo_style(deck, args):
    deck.sim.thermo.set_style(args)


@command("thermo_modify")
def thermo_modify(deck, args):
    deck.sim.thermo.modify(args)

