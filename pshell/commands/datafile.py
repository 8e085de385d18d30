"""``read_data`` and ``write_data``: LAMMPS data files (SPEC 8; format in :mod:`pshell.io.datafile`).

A data file does not carry the reference state: bonds read from one are pending (timer 0, r0 0,
not enabled), as LAMMPS documents for bond styles with history, and every particle's reference
position is its unwrapped position in the file.

Reading is done by rank 0, which parses the whole file into numpy arrays; the rows are then placed
on their owners by :meth:`pshell.parallel.exchange.Exchange.distribute`.  Writing gathers particles
(sorted by tag) and bonds (sorted by tag1, tag2) to rank 0, which writes through a temporary name.

Coefficient sections of a file are given to the pair / bond style if one is defined; pshell (like
LAMMPS for ``bond_style rheo/shell``) defines styles only once the box exists, so in practice they are
ignored with a note and the deck gives ``pair_coeff`` / ``bond_coeff`` after ``read_data``.
``write_data`` therefore writes the rheo/shell coefficients as comment lines (``# bond_coeff T k eps_c
gamma``), not as a ``Bond Coeffs`` section, which LAMMPS reads only with ``read_data ... nocoeff``.
"""

import time

import numpy as np

from ..deck import limits
from ..deck.args import need, positive, to_int
from ..errors import DeckError, NotImplementedInPshell
from ..io import datafile as dio
from ..state.fields import has_bonds
from ..state.bonds import BOND_DTYPE
from ..state.box import Box
from . import command

WRITE_FIELDS = ("tag", "type", "x", "v", "image", "status", "rho", "esph")     # those the style has are written


def _read_options(args):
    """Keywords after the file name -> dict."""
    opts = {"extra_types": 0, "extra_bond_types": 0, "groups": [], "nocoeff": False, "fix_sections": [],
            "fix_headers": []}
    i = 0
    while i < len(args):
        kw = args[i]
        if kw == "nocoeff":
            opts["nocoeff"] = True
            i += 1
            continue
        if kw in ("add", "offset", "shift"):
            raise NotImplementedInPshell(f"read_data {kw}", "pshell reads one data file, into a new box")
        if kw == "fix":
            if i + 3 >= len(args):
                raise DeckError("read_data fix: expected a fix ID, a header string and a section name")
            if args[i + 2] != "NULL":
                opts["fix_headers"].append(args[i + 2])
            opts["fix_sections"].append(args[i + 3])
            i += 4
            continue
        if i + 1 >= len(args):
            raise DeckError(f"read_data: keyword '{kw}' needs a value")
        val = args[i + 1]
        if kw == "extra/atom/types":
            opts["extra_types"] = int(positive(to_int(val, kw), kw, allow_zero=True))
        elif kw == "extra/bond/types":
            opts["extra_bond_types"] = int(positive(to_int(val, kw), kw, allow_zero=True))
        elif kw in ("extra/angle/types", "extra/dihedral/types", "extra/improper/types"):
            if to_int(val, kw) > 0:
                raise NotImplementedInPshell(f"read_data {kw}", "pshell has bonds only")
        elif kw in ("extra/bond/per/atom", "extra/angle/per/atom", "extra/dihedral/per/atom",
                    "extra/improper/per/atom", "extra/special/per/atom"):
            to_int(val, kw)        # storage hints: pshell's tables grow as needed
        elif kw == "group":
            opts["groups"].append(val)
        else:
            raise DeckError(f"read_data: unknown keyword '{kw}' (expected extra/atom/types, extra/bond/types, "
                            f"extra/.../per/atom, group, nocoeff, fix)")
        i += 2
    return opts


@command("read_data")
def read_data(deck, args):
    """``read_data FILE [extra/atom/types N] [extra/bond/types N] [extra/.../per/atom N] [group ID]
    [nocoeff] [fix ID header section]``"""
    need(args, 1, "a data file name")
    sim, par, out = deck.sim, deck.sim.par, deck.out
    path = args[0]
    opts = _read_options(args[1:])
    if sim.box is not None:
        raise DeckError("the simulation box already exists; reading a data file into an existing system "
                        "(LAMMPS's read_data ... add) is not implemented")
    if sim.atom_style is None:
        sim.atom_style = "atomic"
    if not has_bonds(sim.atom_style) and opts["extra_bond_types"]:
        raise DeckError(f"read_data extra/bond/types: atom_style {sim.atom_style} has no bonds "
                        f"(use bond or hybrid rheo bond)")
    t0 = time.perf_counter()
    out.print("Reading data file ...")
    df, err = None, None
    if par.is_root:
        try:
            df = dio.parse(dio.read_text(path), path, sim.atom_style, sim.dimension, sim.boundary,
                           opts["fix_sections"], opts["fix_headers"])
            if not has_bonds(sim.atom_style) and (df.nbonds or df.nbondtypes):
                raise DeckError(f"{path}: the file has {df.nbonds} bonds and {df.nbondtypes} bond types, but "
                                f"atom_style {sim.atom_style} has no bonds (use atom_style bond or hybrid rheo "
                                f"bond before read_data)")
        except DeckError as e:
            err = (isinstance(e, NotImplementedInPshell), str(e))
    summary = None
    if df is not None:
        summary = dict(natoms=df.natoms, nbonds=df.nbonds, ntypes=df.ntypes, nbondtypes=df.nbondtypes,
                       lo=df.lo, hi=df.hi, masses=df.masses, nvel=df.nvelocities, notes=df.notes, units=df.units,
                       pair=(df.pair_style, df.pair_coeffs), pairij=(df.pairij_style, df.pairij_coeffs),
                       bond=(df.bond_style, df.bond_coeffs),
                       longest=df.longest_bond(df.lo, df.hi, [b[0] == "p" for b in sim.boundary]))
    summary, err = par.bcast((summary, err))
    if err:
        raise _error(*err)
    s = summary
    lo, hi = s["lo"], s["hi"]
    if sim.dimension == 2:
        if sim.boundary[2] != ("p", "p"):
            raise DeckError("a 2d simulation needs a periodic z boundary (boundary ... p)")
        if not (lo[2] < 0 < hi[2]):
            raise DeckError(f"{path}: a 2d box must straddle z = 0, got zlo zhi = {lo[2]:g} {hi[2]:g}")
    if s["units"] and s["units"] != sim.units.style:
        out.warning(f"{path} was written with units {s['units']}, the deck uses units {sim.units.style}")
    limits.check_box_extent(lo, hi, sim.dimension)
    limits.check_type_tables(sim.par, s["ntypes"] + opts["extra_types"], s["nbondtypes"] + opts["extra_bond_types"])
    sim.set_ntypes(s["ntypes"] + opts["extra_types"], s["nbondtypes"] + opts["extra_bond_types"])
    sim.set_box(Box(lo, hi, sim.boundary, sim.dimension))
    out.print(f"  orthogonal box = ({lo[0]:.8g} {lo[1]:.8g} {lo[2]:.8g}) to ({hi[0]:.8g} {hi[1]:.8g} {hi[2]:.8g})")
    g = sim.decomp.grid
    out.print(f"  {g[0]} by {g[1]} by {g[2]} MPI processor grid")
    for t, m in s["masses"]:
        sim.type_mass[t] = m
        sim.type_mass_set[t] = True
    groupbits = 1
    for gname in opts["groups"]:
        groupbits |= sim.groups.create(gname)

    # rank 0 holds every row; distribute sends each to the rank owning its position
    rows = sim.particles.new_rows(0)
    brows = np.zeros(0, dtype=BOND_DTYPE)
    if df is not None:
        rows = sim.particles.new_rows(len(df.tag))
        rows["tag"] = df.tag
        rows["type"] = df.type
        rows["mask"] = groupbits
        rows["x"] = df.x
        rows["v"] = df.v
        rows["image"] = df.image
        rows["mass"] = sim.type_mass[df.type]
        for name in ("status", "rho", "esph"):
            if name in rows.dtype.names:
                rows[name] = getattr(df, name)
        if "xref" in rows.dtype.names:
            rows["xref"] = df.x + df.image * (hi - lo)
        brows = np.zeros(len(df.bond_tag1), dtype=BOND_DTYPE)   # pending: r0 0, timer 0, not enabled
        brows["tag1"] = df.bond_tag1
        brows["tag2"] = df.bond_tag2
        brows["btype"] = df.bond_type
        order = np.lexsort((brows["tag2"], brows["tag1"]))
        brows = brows[order]
    mine = sim.exchange.distribute(rows, brows)
    if len(mine):
        sim.bonds.append(mine)
    sim.bonds.sort()
    sim.update_natoms()
    sim.max_bond_created = max(sim.max_bond_created, float(s["longest"]))
    sim.invalidate()

    out.print("  reading atoms ...")
    out.print(f"  {s['natoms']} atoms")
    if s["nvel"]:
        out.print("  reading velocities ...")
        out.print(f"  {s['nvel']} velocities")
    if sim.atom_style != "atomic":
        out.print("  reading bonds ...")
        out.print(f"  {s['nbonds']} bonds (pending: the reference state is not carried by data files)")
    for note in s["notes"]:
        out.note(note)
    _apply_coeffs(deck, path, s, opts["nocoeff"])
    out.print(f"  read_data CPU = {time.perf_counter() - t0:.3f} seconds")


def _error(not_implemented, message):
    """The error rank 0 found, raised on every rank with its class."""
    if not not_implemented:
        return DeckError(message)
    e = NotImplementedInPshell("")
    e.message = message
    e.args = (message,)
    return e


def _apply_coeffs(deck, path, s, nocoeff):
    """Pair Coeffs / PairIJ Coeffs / Bond Coeffs of the file: given to the styles if defined, else noted."""
    sim, out = deck.sim, deck.out
    for key, section in (("pair", "Pair Coeffs"), ("pairij", "PairIJ Coeffs"), ("bond", "Bond Coeffs")):
        style, entries = s[key]
        if not entries:
            continue
        if nocoeff:
            out.note(f"{path}: {section} ignored (nocoeff)")
            continue
        target = sim.pair if key != "bond" else sim.bond_style
        kind = "pair" if key != "bond" else "bond"
        tstyle = getattr(target, "style", None) if target is not None else None
        if target is None or (style and style != tstyle):
            why = (f"no {kind} style is defined yet" if target is None else
                   f"they are for {kind} style {style}, the deck's is {tstyle}")
            out.note(f"{path}: {section}{' # ' + style if style else ''} ignored: {why} (pshell defines styles "
                     f"after the box: give {kind}_coeff in the deck)")
            continue
        for ln, words in entries:
            try:
                if key == "pair":
                    target.coeff(sim, [words[0], words[0]] + words[1:])
                else:
                    target.coeff(sim, words)
            except DeckError as e:
                raise DeckError(f"{path}:{ln}: {section}: {e.message}") from None
        sim.invalidate(rebuild=False, forces=True)


@command("write_data")
def write_data(deck, args):
    """``write_data FILE [nocoeff] [nofix] [nolabelmap] [pair ii|ij] [types numeric]``"""
    need(args, 1, "a data file name")
    sim, par = deck.sim, deck.sim.par
    sim.require_box("write_data")
    path = args[0]
    nocoeff = False
    i = 1
    while i < len(args):
        kw = args[i]
        if kw == "nocoeff":
            nocoeff = True
            i += 1
        elif kw in ("nofix", "nolabelmap"):
            i += 1
        elif kw == "pair" and i + 1 < len(args) and args[i + 1] in ("ii", "ij"):
            i += 2                                 # pair coefficients are not written by pshell
        elif kw == "types" and i + 1 < len(args) and args[i + 1] == "numeric":
            i += 2
        elif kw in ("types", "triclinic/general"):
            raise NotImplementedInPshell(f"write_data {' '.join(args[i:i + 2])}")
        else:
            raise DeckError(f"write_data: unknown keyword '{kw}' (expected nocoeff, nofix, nolabelmap, pair ii|ij)")
    p, b, box = sim.particles, sim.bonds, sim.box
    n = p.nlocal
    rows = p.pack(np.arange(n), np.dtype([(f.name, f.dtype, f.shape) for name, f in p.fields.items()
                                          if name in WRITE_FIELDS]))
    # positions wrapped into periodic dimensions on a copy (the run's own state is not touched)
    for d in range(3):
        if box.periodic[d]:
            L = box.prd[d]
            shift = np.floor((rows["x"][:, d] - box.lo[d]) / L)
            rows["x"][:, d] -= shift * L
            rows["image"][:, d] += shift.astype(np.int32)
            over = rows["x"][:, d] >= box.hi[d]
            rows["x"][over, d] -= L
            rows["image"][over, d] += 1
    live = b.btype[:b.n] > 0                       # broken (type 0) bonds are not bonds in LAMMPS
    brows = np.zeros(int(np.count_nonzero(live)), dtype=[("btype", np.int64), ("tag1", np.int64),
                                                            ("tag2", np.int64)])
    brows["btype"] = b.btype[:b.n][live]
    brows["tag1"] = b.tag1[:b.n][live]
    brows["tag2"] = b.tag2[:b.n][live]
    # shrink-wrapped sides: the bounds cover particles that moved since the last rebuild
    lo, hi = box.lo.copy(), box.hi.copy()
    if box.shrink_wrapped():
        xlo = par.min(rows["x"].min(axis=0) if n else np.full(3, np.inf))
        xhi = par.max(rows["x"].max(axis=0) if n else np.full(3, -np.inf))
        for d in range(3):
            if box.boundary[d][0] in "sm" and np.isfinite(xlo[d]):
                lo[d] = min(lo[d], xlo[d])
            if box.boundary[d][1] in "sm" and np.isfinite(xhi[d]):
                hi[d] = max(hi[d], xhi[d])
    allrows = par.gather_rows(rows)
    allbonds = par.gather_rows(brows)
    err = None
    if par.is_root:
        allrows = allrows[np.argsort(allrows["tag"], kind="stable")]
        allbonds = allbonds[np.lexsort((allbonds["tag2"], allbonds["tag1"]))]
        masses = None
        if sim.ntypes and np.all(sim.type_mass_set[1:]):
            masses = [(t, float(sim.type_mass[t])) for t in range(1, sim.ntypes + 1)]
        elif np.any(sim.type_mass_set[1:]):
            deck.out.warning("write_data: not every atom type has a mass; the Masses section is left out")
        coeffs = None
        bs = sim.bond_style
        if not nocoeff and bs is not None and sim.nbondtypes:
            if np.all(bs.setflag[1:]):
                coeffs = (bs.style, [(t, bs.coeff_values(t)) for t in range(1, sim.nbondtypes + 1)])
            else:
                deck.out.warning("write_data: not every bond type has a bond_coeff; Bond Coeffs left out")
        info = dict(title=f"LAMMPS data file via pshell write_data, timestep = {sim.step}, units = {sim.units.style}",
                    atom_style=sim.atom_style, ntypes=sim.ntypes, nbondtypes=sim.nbondtypes, lo=lo, hi=hi,
                    dimension=sim.dimension)
        bonds = np.stack([allbonds["btype"], allbonds["tag1"], allbonds["tag2"]], axis=1) if len(allbonds) \
            else np.zeros((0, 3), dtype=np.int64)
        try:
            dio.write(path, info, allrows, bonds, coeffs, masses)
        except DeckError as e:
            err = str(e)
    err = par.bcast(err)
    if err:
        raise DeckError(err)
    counts = par.sum(np.array([n, len(brows)], dtype=np.int64))
    deck.out.print(f"System init for write_data ...\n  wrote {int(counts[0])} atoms and {int(counts[1])} bonds "
                   f"to {path}")
