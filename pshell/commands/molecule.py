"""``molecule ID FILE [offset Toff Boff Aoff Doff Ioff] [toff T] [boff B] [aoff A] [doff D] [ioff I]
[scale S]``: read a LAMMPS molecule file into a template for ``create_atoms ... mol`` and
``fix deposit ... mol`` (file format: :mod:`pshell.geometry.molecule`).

Rank 0 reads and parses the file; the template is broadcast, so every rank holds the same one
(``sim.molecules[ID]``).  Angle, dihedral and improper offsets are accepted (a pshell molecule has
none of those, so they change nothing, as in LAMMPS for such a file).  A molecule set (several files
under one ID) and JSON molecule files are refused by name.
"""

import math

import numpy as np

from ..deck.args import need, positive, to_float, to_int
from ..errors import DeckError, NotImplementedInPshell
from ..geometry import molecule as gmol
from ..random_mars import RanMars
from ..state.fields import has_bonds
from ..state.bonds import BOND_DTYPE
from . import command
from .datafile import _error
from . import setup      # add_atoms; setup imports this module, so looked up at call time

_ONE_INT = ("toff", "boff", "aoff", "doff", "ioff")


def _options(words):
    """toff, boff, scale from the keywords after the file name."""
    opts = {"toff": 0, "boff": 0, "scale": 1.0}
    i = 0
    while i < len(words):
        kw = words[i]
        if kw == "offset":
            if i + 5 >= len(words):
                raise DeckError("molecule offset: expected 5 integers Toff Boff Aoff Doff Ioff")
            vals = [to_int(w, "offset") for w in words[i + 1:i + 6]]
            if any(v < 0 for v in vals):
                raise DeckError(f"molecule offset: the offsets must be >= 0, got {' '.join(words[i + 1:i + 6])}")
            opts["toff"], opts["boff"] = vals[0], vals[1]
            i += 6
        elif kw in _ONE_INT:
            if i + 1 >= len(words):
                raise DeckError(f"molecule {kw}: expected an integer offset")
            v = to_int(words[i + 1], kw)
            positive(v, f"molecule {kw}", allow_zero=True)
            if kw in ("toff", "boff"):
                opts[kw] = v
            i += 2
        elif kw == "scale":
            if i + 1 >= len(words):
                raise DeckError("molecule scale: expected a factor")
            opts["scale"] = positive(to_float(words[i + 1], "scale"), "molecule scale")
            i += 2
        elif kw == "json":
            raise NotImplementedInPshell("molecule json", "give a molecule file in LAMMPS's text format")
        elif kw.startswith("#"):
            break
        else:
            # LAMMPS takes any other word as the next file of a molecule set
            raise NotImplementedInPshell(f"molecule {kw}", "one file per molecule ID (no molecule sets); "
                                         "keywords: offset, toff, boff, aoff, doff, ioff, scale")
    return opts


@command("molecule")
def molecule(deck, args):
    need(args, 2, "a molecule ID and a molecule file")
    sim = deck.sim
    mid, path = args[0], args[1]
    if not all(c.isalnum() or c == "_" for c in mid):
        raise DeckError(f"molecule ID '{mid}' must be letters, digits and underscores")
    if mid in sim.molecules:
        raise DeckError(f"molecule ID '{mid}' is already in use")
    if path.endswith(".json"):
        raise NotImplementedInPshell("molecule JSON files", "give a molecule file in LAMMPS's text format")
    opts = _options(args[2:])
    box = sim.box is not None
    mol, err = None, None
    if sim.par.is_root:
        try:
            mol = gmol.parse(gmol.read_text(path), path, mid, sim.dimension,
                             sim.ntypes if box else None, sim.nbondtypes if box else None,
                             opts["toff"], opts["boff"], opts["scale"])
        except DeckError as e:
            err = (isinstance(e, NotImplementedInPshell), e.message)
    mol, err = sim.par.bcast((mol, err))
    if err:
        raise _error(*err)
    if len(mol.bonds):
        if not box:
            # LAMMPS: "Cannot auto-generate special bonds before simulation box is defined"
            raise DeckError(f"{path} has bonds: define the simulation box before reading it")
        if not has_bonds(sim.atom_style):
            raise DeckError(f"{path} has bonds, but atom_style {sim.atom_style} has none (use bond or hybrid "
                            f"rheo bond)")
    sim.molecules[mid] = mol
    deck.out.print(mol.summary())
    if mol.ignored:
        # LAMMPS: "Molecule attributes do not match system attributes" when the template is used
        sim.warn_once(f"molecule {mid} ignored",
                      f"molecule {mid}: sections {', '.join(mol.ignored)} of {path} are not used (pshell atoms "
                      f"have per-type masses and no charge or diameter, as LAMMPS atom styles without them)")


def add_molecules(sim, coords, image, mol, type_offset, extra=None, first=None, in_step=False):
    """Create ``len(coords) // mol.natoms`` copies of template ``mol`` (collective).

    ``coords`` (k natoms, 3) are the atoms of the copies one after the other, already placed and
    remapped, with their ``image`` flags; the copies get consecutive IDs from ``first`` (default:
    after the largest), types ``type_offset + template type``, and the template's bonds, each kept
    by the rank that owns its lower-ID atom (:func:`pshell.commands.setup.add_atoms` puts each atom
    on the rank owning its position).  ``extra`` and ``in_step`` as for add_atoms.  Returns the number
    of atoms."""
    n = mol.natoms
    k = len(coords) // n
    first = sim.maxtag + 1 if first is None else first
    fields = {"image": image, "xref": coords + image * sim.box.prd}
    fields.update(extra or {})
    setup.add_atoms(sim, coords, type_offset + np.tile(mol.types, k), fields, first=first, in_step=in_step)
    mb = mol.bonds
    if len(mb) and k:
        base = first - 1 + n * np.repeat(np.arange(k, dtype=np.int64), len(mb))
        lo = base + np.tile(np.minimum(mb[:, 1], mb[:, 2]), k)
        hi = base + np.tile(np.maximum(mb[:, 1], mb[:, 2]), k)
        mine = sim.decomp.owner_rank(coords)[lo - first] == sim.par.rank
        rows = np.zeros(int(np.count_nonzero(mine)), dtype=BOND_DTYPE)
        rows["tag1"], rows["tag2"], rows["btype"] = lo[mine], hi[mine], np.tile(mb[:, 0], k)[mine]
        sim.bonds.append(rows)
        sim.max_bond_created = max(sim.max_bond_created, mol.longest_bond())
    return len(coords)


def check_types(sim, mol, offset, what):
    """The template's types shifted by ``offset`` must be atom types of the box (LAMMPS checks the
    largest only), and its bond types bond types of the box."""
    if offset + int(mol.types.min()) < 1 or offset + mol.ntypes > sim.ntypes:
        raise DeckError(f"{what} mol {mol.id}: type offset {offset} puts the molecule's types "
                        f"{offset + int(mol.types.min())}..{offset + mol.ntypes} outside 1..{sim.ntypes}")
    if mol.nbondtypes > sim.nbondtypes:
        raise DeckError(f"{what} mol {mol.id}: bond type {mol.nbondtypes} is out of range 1..{sim.nbondtypes}")


def template(sim, mid, what):
    if mid not in sim.molecules:
        raise DeckError(f"{what}: unknown molecule template '{mid}' (define it with the molecule command)")
    return sim.molecules[mid]


def place_copies(sim, mol, centers, seed, rotate=None):
    """Copies of ``mol`` centred on ``centers`` (k, 3), in order, as LAMMPS's create_atoms ... mol:
    each copy turned by a random rotation from one RanMars(seed) stream (3d: an axis from three
    uniforms - 0.5, then the angle 2 pi u; 2d: about z), or by ``rotate`` = [degrees, Rx, Ry, Rz];
    then remapped into the periodic box.  LAMMPS seeds the stream with seed + rank on each rank, so
    its orientations depend on the rank count; pshell's are those of a 1-rank LAMMPS run at every
    rank count.  Returns (coords (k natoms, 3), image)."""
    if not len(centers):
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int32)
    if rotate is not None:
        fixed = gmol.rotation(rotate[1:], rotate[0] / 180.0 * math.pi)
    ran = RanMars(seed)
    parts = []
    for c in centers:           # one template copy per centre, at set-up
        if rotate is not None:
            mat = fixed
        else:
            axis = ([ran.uniform() - 0.5, ran.uniform() - 0.5, ran.uniform() - 0.5] if sim.dimension == 3
                    else [0.0, 0.0, 1.0])
            mat = gmol.rotation(axis, ran.uniform() * 2.0 * math.pi)
        parts.append(gmol.place(mat, mol.dx, c))
    return gmol.remap(np.concatenate(parts), sim.box)
