"""``molecule ID FILE [offset Toff Boff Aoff Doff Ioff] [toff T] [boff B] [aoff A] [doff D] [ioff I]
[scale S]``: read a LAMMPS molecule file into a template for ``create_atoms ... mol`` and
``fix deposit ... mol`` (file format: :mod:`pshell.geometry.molecule`).

Rank 0 reads and parses the file; the template is broadcast, so every rank holds the same one
(``sim.molecules[ID]``).  Angle, dihedral and improper offsets are accepted (a pshell molecule has
none of those, so they change nothing, as in LAMMPS for such a file).  A molecule set (several files
under one ID) and JSON molecule files are refused by name.
"""

from ..deck.args import need, positive, to_float, to_int
from ..errors import DeckError, NotImplementedInPshell
from ..geometry import molecule as gmol
from ..io.datafile import read_text
from ..state.atom_style import has_bonds
from . import command
from .datafile import _error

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
            mol = gmol.parse(read_text(path), path, mid, sim.dimension,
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
