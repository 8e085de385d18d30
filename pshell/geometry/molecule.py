"""LAMMPS molecule files (the text format read by the ``molecule`` command, LAMMPS ``molecule.cpp``).

A molecule file is a title line, header lines (``N atoms``, ``N bonds``, ...), then sections, each a
keyword line, a blank line and one line per atom or bond.  pshell reads:

========================= =================================================================================
header ``N atoms``         required, N >= 1
header ``N bonds``         the number of lines of the Bonds section
header ``M mass``,         stored as given (scaled); they matter only to rigid bodies, which pshell lacks
``x y z com``,
``Ixx ... inertia``
``Coords``                 ``ID x y z`` (length, times ``scale``); z must be 0 in 2d
``Types``                  ``ID type`` (plus ``toff``)
``Masses``                 ``ID mass`` (mass, times ``scale``^3); read and checked, not used: pshell's
                           masses are per type, as in LAMMPS atom styles without per-atom masses
``Charges``, ``Diameters`` read and checked, not used (no pshell atom style carries them; LAMMPS ignores
                           them the same way for such styles)
``Bonds``                  ``ID type atom1 atom2`` (plus ``boff``)
========================= =================================================================================

Any other LAMMPS header or section (angles, dihedrals, impropers, fragments, Molecules, Special
Bond Counts / Special Bonds, Shake ..., Body ..., Dipoles) is refused by name.  Errors name the
file and the line: ``square.mol:120: Types: expected 'ID type', got '3'``.

Everything here runs on one rank (the molecule command parses on rank 0 and broadcasts the result).
"""

import math

import numpy as np

from ..errors import DeckError, NotImplementedInPshell

#: sections pshell reads, with the number of words per line
SECTIONS = {"Coords": 4, "Types": 2, "Masses": 2, "Charges": 2, "Diameters": 2, "Bonds": 4}
#: LAMMPS sections pshell refuses by name, with why
REFUSED_SECTIONS = {
    "Molecules": "pshell atoms carry no molecule ID",
    "Fragments": "pshell atoms carry no molecule ID",
    "Angles": "pshell has bonds only", "Dihedrals": "pshell has bonds only", "Impropers": "pshell has bonds only",
    "Special Bond Counts": "special lists are made from the bonds", "Special Bonds": "special lists are made from the bonds",
    "Shake Flags": "pshell has no fix shake", "Shake Atoms": "pshell has no fix shake",
    "Shake Bond Types": "pshell has no fix shake",
    "Body Integers": "pshell has no body particles", "Body Doubles": "pshell has no body particles",
    "Dipoles": "pshell atoms carry no dipole",
}
DATA_FILE_SECTIONS = ("Atoms", "Velocities", "Pair Coeffs", "Bond Coeffs", "Angle Coeffs", "Dihedral Coeffs",
                      "Improper Coeffs")
REFUSED_COUNTS = ("angles", "dihedrals", "impropers", "fragments")


class Molecule:
    """One molecule template (the same on every rank).

    ``x`` (n, 3) coordinates (length, scaled); ``types`` (n,) atom types (offset applied); ``masses``
    (n,) or None; ``bonds`` (nb, 3) int64 rows ``(type, atom1, atom2)`` with 1-based atom indices of
    the molecule; ``center`` (3,) the geometric centre and ``dx`` (n, 3) each atom's displacement from
    it, summed and divided as LAMMPS's ``Molecule::compute_center``; ``ignored`` names the sections
    read but not used (Masses, Charges, Diameters)."""

    def __init__(self, mid, name):
        self.id = mid
        self.file = name
        self.natoms = 0
        self.nbonds_declared = 0
        self.x = None
        self.types = None
        self.masses = None
        self.bonds = np.zeros((0, 3), dtype=np.int64)
        self.masstotal = None
        self.com = None
        self.inertia = None
        self.ignored = []
        self.center = None
        self.dx = None

    @property
    def ntypes(self):
        """Largest atom type used (after the offset)."""
        return int(self.types.max())

    @property
    def nbondtypes(self):
        return int(self.bonds[:, 0].max()) if len(self.bonds) else 0

    def compute_center(self):
        """Geometric centre and displacements, in LAMMPS's order of operations (atoms summed in
        index order, then divided by natoms)."""
        self.center = np.cumsum(self.x, axis=0)[-1] / self.natoms     # cumsum adds in order, as LAMMPS
        self.dx = self.x - self.center

    def longest_bond(self):
        """Longest bond of the template (length); 0 without bonds."""
        if not len(self.bonds):
            return 0.0
        d = self.x[self.bonds[:, 1] - 1] - self.x[self.bonds[:, 2] - 1]
        return float(np.sqrt((d * d).sum(axis=1)).max())

    def summary(self):
        return (f"Read molecule template {self.id}:\n  {self.natoms} atoms with max type {self.ntypes}\n"
                f"  {len(self.bonds)} bonds with max type {self.nbondtypes}")


def read_text(path):
    """Text of molecule file ``path``; a missing or unreadable file is a one-line DeckError."""
    try:
        with open(path) as fh:
            return fh.read()
    except OSError as e:
        raise DeckError(f"cannot open molecule file '{path}': {e.strerror or e}") from None
    except UnicodeDecodeError as e:
        raise DeckError(f"molecule file '{path}' is not a text file ({e})") from None


def _strip(line):
    k = line.find("#")
    return (line if k < 0 else line[:k]).strip()


def _int(word, where, what):
    try:
        return int(word)
    except ValueError:
        raise DeckError(f"{where}: expected an integer for {what}, got '{word}'") from None


def _float(word, where, what):
    try:
        v = float(word)
    except ValueError:
        raise DeckError(f"{where}: expected a number for {what}, got '{word}'") from None
    if not math.isfinite(v):
        raise DeckError(f"{where}: expected a finite number for {what}, got '{word}'")
    return v


def parse(text, name, mid, dimension, ntypes=None, nbondtypes=None, toff=0, boff=0, scale=1.0):
    """Parse the text of molecule file ``name`` into a :class:`Molecule` with id ``mid``.

    ``ntypes``/``nbondtypes`` are the box's type counts (None before the box exists: then types are
    only checked to be >= 1, as LAMMPS); ``toff``/``boff`` are added to atom and bond types;
    ``scale`` multiplies coordinates (and masses by its cube).  Raises DeckError naming
    ``name:line``."""
    lines = text.splitlines()
    mol = Molecule(mid, name)
    i = 1                                           # line 1 is the title
    if not lines:
        raise DeckError(f"{name}: the molecule file is empty (expected a title line, then 'N atoms')")
    counts = {}
    # ---- header ----
    while i < len(lines):
        words = _strip(lines[i]).split()
        where = f"{name}:{i + 1}"
        if not words:
            i += 1
            continue
        try:
            float(words[0])
        except ValueError:
            break                                    # a section keyword
        key = words[-1]
        if key in ("atoms", "bonds") + REFUSED_COUNTS:
            if len(words) != 2:
                raise DeckError(f"{where}: expected 'N {key}', got '{lines[i].strip()}'")
            n = _int(words[0], where, f"the number of {key}")
            if n < 0:
                raise DeckError(f"{where}: the number of {key} must be >= 0, got {n}")
            if key in REFUSED_COUNTS and n > 0:
                raise NotImplementedInPshell(f"molecule files with {key}", f"{where}: pshell has atoms and bonds only")
            counts[key] = n
        elif key in ("mass", "com", "inertia"):
            want = {"mass": 2, "com": 4, "inertia": 7}[key]
            if len(words) != want:
                raise DeckError(f"{where}: expected {want - 1} numbers before '{key}', got '{lines[i].strip()}'")
            vals = np.array([_float(w, where, key) for w in words[:-1]])
            if key == "mass":
                mol.masstotal = float(vals[0]) * scale ** 3
            elif key == "com":
                mol.com = vals * scale
                if dimension == 2 and mol.com[2] != 0.0:
                    raise DeckError(f"{where}: the z centre of mass must be 0.0 in a 2d simulation")
            else:
                mol.inertia = vals * scale ** 5
        elif key == "body":
            raise NotImplementedInPshell("molecule files with body particles", where)
        elif key in ("types", "xhi", "yhi", "zhi") or (len(words) >= 2 and words[-2].endswith("types")):
            raise DeckError(f"{where}: '{lines[i].strip()}' is a data file header line, not a molecule file one")
        else:
            raise DeckError(f"{where}: unknown header line '{lines[i].strip()}' (expected N atoms, N bonds, "
                            f"mass, com or inertia)")
        i += 1
    if "atoms" not in counts:
        raise DeckError(f"{name}: the header has no 'N atoms' line")
    mol.natoms = counts["atoms"]
    if mol.natoms < 1:
        raise DeckError(f"{name}: the molecule must have at least one atom, the header says {mol.natoms}")
    nbonds = counts.get("bonds", 0)
    mol.nbonds_declared = nbonds
    seen = set()
    # ---- sections ----
    while i < len(lines):
        keyword = _strip(lines[i])
        where = f"{name}:{i + 1}"
        if not keyword:
            i += 1
            continue
        if keyword in REFUSED_SECTIONS:
            raise NotImplementedInPshell(f"molecule file section {keyword}", f"{where}: {REFUSED_SECTIONS[keyword]}")
        if keyword in DATA_FILE_SECTIONS:
            raise DeckError(f"{where}: '{keyword}' is a data file section, not a molecule file one")
        if keyword not in SECTIONS:
            raise DeckError(f"{where}: unknown section '{keyword}' (expected Coords, Types, Masses, Bonds, "
                            f"Charges or Diameters; a section with too many or too few lines also ends here)")
        if keyword in seen:
            raise DeckError(f"{where}: section {keyword} appears twice")
        seen.add(keyword)
        nrows = nbonds if keyword == "Bonds" else mol.natoms
        if keyword == "Bonds" and nbonds == 0:
            raise DeckError(f"{where}: a Bonds section, but the header has no 'N bonds' line")
        i += 1
        if i < len(lines) and _strip(lines[i]):
            raise DeckError(f"{name}:{i + 1}: expected a blank line after the section keyword {keyword}")
        i += 1
        rows = []
        while len(rows) < nrows:
            if i >= len(lines):
                raise DeckError(f"{name}:{len(lines)}: the file ends inside section {keyword} "
                                f"({len(rows)} of {nrows} lines)")
            words = _strip(lines[i]).split()
            if words:
                rows.append((i + 1, words))
            i += 1
        _section(mol, keyword, rows, name, dimension, ntypes, nbondtypes, toff, boff, scale)
    for need in ("Coords", "Types"):
        if need not in seen:
            # LAMMPS lets a template lack them until a command needs them; every pshell use needs both
            raise DeckError(f"{name}: the molecule file has no {need} section (create_atoms and fix deposit need it)")
    if nbonds and "Bonds" not in seen:
        raise DeckError(f"{name}: the header declares {nbonds} bonds but the file has no Bonds section")
    mol.compute_center()
    return mol


def _section(mol, keyword, rows, name, dimension, ntypes, nbondtypes, toff, boff, scale):
    """Fill one section's arrays from ``rows`` [(line number, words)]."""
    want = SECTIONS[keyword]
    form = {"Coords": "ID x y z", "Types": "ID type", "Masses": "ID mass", "Charges": "ID q",
            "Diameters": "ID diameter", "Bonds": "ID type atom1 atom2"}[keyword]
    n = mol.natoms
    if keyword == "Bonds":
        bonds = np.zeros((len(rows), 3), dtype=np.int64)
        for k, (ln, w) in enumerate(rows):
            where = f"{name}:{ln}: Bonds"
            if len(w) != want:
                raise DeckError(f"{where}: expected '{form}', got '{' '.join(w)}'")
            t = _int(w[1], where, "the bond type") + boff
            a, b = _int(w[2], where, "atom1"), _int(w[3], where, "atom2")
            if not (1 <= a <= n and 1 <= b <= n) or a == b:
                raise DeckError(f"{where}: atoms {a} and {b} must be two different atoms in 1..{n}")
            if t < 1 or (nbondtypes is not None and t > nbondtypes):
                top = f"1..{nbondtypes}" if nbondtypes is not None else ">= 1"
                raise DeckError(f"{where}: bond type {t} is out of range {top}" + (f" (boff {boff})" if boff else ""))
            bonds[k] = (t, a, b)
        mol.bonds = bonds
        return
    values = np.zeros((n, want - 1))
    found = np.zeros(n, dtype=bool)
    for ln, w in rows:
        where = f"{name}:{ln}: {keyword}"
        if len(w) != want:
            raise DeckError(f"{where}: expected '{form}', got '{' '.join(w)}'")
        a = _int(w[0], where, "the atom index")
        if not 1 <= a <= n:
            raise DeckError(f"{where}: atom index {a} is out of range 1..{n}")
        if found[a - 1]:
            raise DeckError(f"{where}: atom {a} is listed twice")
        found[a - 1] = True
        if keyword == "Types":
            t = _int(w[1], where, "the atom type") + toff
            if t < 1 or (ntypes is not None and t > ntypes):
                top = f"1..{ntypes}" if ntypes is not None else ">= 1"
                raise DeckError(f"{where}: atom type {t} is out of range {top}" + (f" (toff {toff})" if toff else ""))
            values[a - 1, 0] = t
        else:
            values[a - 1] = [_float(v, where, keyword.lower()) for v in w[1:]]
            if keyword == "Masses" and not values[a - 1, 0] > 0:
                raise DeckError(f"{where}: the mass of atom {a} must be > 0, got {w[1]}")
            if keyword == "Diameters" and values[a - 1, 0] < 0:
                raise DeckError(f"{where}: the diameter of atom {a} must be >= 0, got {w[1]}")
    if keyword == "Coords":
        mol.x = values * scale
        if dimension == 2:
            bad = np.flatnonzero(mol.x[:, 2] != 0.0)
            if len(bad):
                ln = next(ln for ln, w in rows if int(w[0]) == bad[0] + 1)
                raise DeckError(f"{name}:{ln}: Coords: atom {bad[0] + 1} has z = {mol.x[bad[0], 2]:g}; z must be 0 "
                                f"in a 2d simulation")
    elif keyword == "Types":
        mol.types = values[:, 0].astype(np.int64)
    elif keyword == "Masses":
        mol.masses = values[:, 0] * scale ** 3
        mol.ignored.append("Masses")
    else:
        mol.ignored.append(keyword)


# ---- placing a template (fix deposit, create_atoms ... mol) ----------------------------------------
def rotation(axis, theta):
    """LAMMPS's MathExtra norm3, axisangle_to_quat and quat_to_mat, with its order of operations:
    the (3, 3) matrix of a rotation by ``theta`` (radians) about ``axis``."""
    scale = 1.0 / math.sqrt(axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2])
    r = [axis[0] * scale, axis[1] * scale, axis[2] * scale]
    half = 0.5 * theta
    s = math.sin(half)
    w, i, j, k = math.cos(half), r[0] * s, r[1] * s, r[2] * s
    w2, i2, j2, k2 = w * w, i * i, j * j, k * k
    ij, ik, jk = 2.0 * i * j, 2.0 * i * k, 2.0 * j * k
    iw, jw, kw = 2.0 * i * w, 2.0 * j * w, 2.0 * k * w
    return np.array([[w2 + i2 - j2 - k2, ij - kw, jw + ik],
                     [ij + kw, w2 - i2 + j2 - k2, jk - iw],
                     [ik - jw, jk + iw, w2 - i2 - j2 + k2]])


def place(mat, dx, coord):
    """Rows ``mat . dx[i] + coord`` summed term by term as LAMMPS's matvec (no BLAS reordering)."""
    out = np.empty_like(dx)
    for d in range(3):
        out[:, d] = mat[d, 0] * dx[:, 0] + mat[d, 1] * dx[:, 1] + mat[d, 2] * dx[:, 2] + coord[d]
    return out


def remap(x, box):
    """LAMMPS's Domain::remap for an orthogonal box: periodic coordinates shifted into [lo, hi)
    one box length at a time, counting image flags.  Returns (x, image) (n, 3)."""
    x = x.copy()
    image = np.zeros(x.shape, dtype=np.int32)
    for d in range(3):
        if not box.periodic[d]:
            continue
        lo, hi, prd = box.lo[d], box.hi[d], box.prd[d]
        col = x[:, d]
        while np.any(col < lo):
            low = col < lo
            col[low] += prd
            image[low, d] -= 1
        while np.any(col >= hi):
            high = col >= hi
            col[high] -= prd
            image[high, d] += 1
        np.maximum(col, lo, out=col)
    return x, image
