"""LAMMPS data files: parsing for ``read_data`` and writing for ``write_data``.

The format is LAMMPS's (``read_data`` doc page): a title line (always skipped), header lines
(``N atoms``, ``N bonds``, ``N atom types``, ``N bond types``, ``xlo xhi``, ``ylo yhi``, ``zlo zhi``;
``extra ... per atom`` lines are ignored), then sections, each a keyword line, and as many entry lines as
the header says.  ``#`` starts a comment anywhere; blank lines are skipped.

Columns of the ``Atoms`` section per pshell atom style (checked against LAMMPS's ``atom_style`` and
``read_data`` pages and the ``fields_data_atom`` lists of ``atom_vec_bond.cpp`` / ``atom_vec_rheo.cpp`` /
``atom_vec_rheo_thermal.cpp``, and against files written by LAMMPS 22 Jul 2025 itself, see
``tests/data/lammps_data``):

================= ===================================== =====================================
pshell style       LAMMPS atom_style                     Atoms columns
================= ===================================== =====================================
atomic             atomic                                id type x y z
bond               bond                                  id mol type x y z
rheo               rheo                                  id type status rho x y z
rheo/thermal       rheo/thermal                          id type status rho esph x y z
rheo/bond          hybrid rheo bond                      id type x y z status rho mol
bond/rheo          hybrid bond rheo                      id type x y z mol status rho
rheo/thermal/bond  hybrid rheo/thermal bond              id type x y z status rho esph mol
bond/rheo/thermal  hybrid bond rheo/thermal              id type x y z mol status rho esph
================= ===================================== =====================================

each optionally followed by the 3 image flags ``ix iy iz`` (all lines or none).  For ``hybrid`` the
sub-style columns follow ``id type x y z`` in the order of the ``atom_style`` command; LAMMPS writes the
section as ``Atoms # hybrid`` without naming the sub-styles, so pshell takes the deck's order unless
the comment names the sub-styles (``Atoms # hybrid bond rheo`` read with ``atom_style hybrid rheo
bond`` gives ``... mol status rho``).

``status`` is LAMMPS's full RHEO status word (:mod:`pshell.state.status`), read and written as it is;
``rho`` (mass/length^dim) and ``esph`` (energy) are the per-atom fields of the same names; ``mol`` is
read and dropped (pshell has no molecules) and written as 0.

Everything here works on plain numpy arrays on one rank; :mod:`pshell.commands.datafile` reads on rank
0 and scatters, and gathers to rank 0 to write.  Errors are :class:`~pshell.errors.DeckError` with
``file:line: section: what was expected``.
"""

import gzip
import os
import re

import numpy as np

from ..errors import DeckError, NotImplementedInPshell
from ..state.fields import LAMMPS_NAME, SUBSTYLES_OF, has_bonds

# ---- format tables -------------------------------------------------------------------------------------
#: per sub-style: its Atoms columns when alone, and the columns it adds after ``id type x y z`` in a hybrid
SUB_COLUMNS = {
    "atomic": (("id", "type", "x", "y", "z"), ()),
    "bond": (("id", "mol", "type", "x", "y", "z"), ("mol",)),
    "rheo": (("id", "type", "status", "rho", "x", "y", "z"), ("status", "rho")),
    "rheo/thermal": (("id", "type", "status", "rho", "esph", "x", "y", "z"), ("status", "rho", "esph")),
}


def _columns_of(subs):
    if len(subs) == 1:
        return SUB_COLUMNS[subs[0]][0]
    return ("id", "type", "x", "y", "z") + tuple(c for sub in subs for c in SUB_COLUMNS[sub][1])


ATOM_COLUMNS = {name: _columns_of(subs) for name, subs in SUBSTYLES_OF.items()}
INT_COLUMNS = ("id", "mol", "type", "status", "ix", "iy", "iz", "atom1", "atom2")
ATOMS_COMMENT = {name: "hybrid" if len(subs) > 1 else subs[0] for name, subs in SUBSTYLES_OF.items()}
#: per-atom float64 fields of the Atoms section (beyond x), with their value when a style lacks them
FLOAT_FIELDS = {"rho": 1.0, "esph": 0.0}

HEADER_COUNTS = {
    "atoms": "natoms", "bonds": "nbonds", "atom types": "ntypes", "bond types": "nbondtypes",
}
HEADER_ZERO_ONLY = ("angles", "dihedrals", "impropers", "angle types", "dihedral types", "improper types",
                    "ellipsoids", "lines", "triangles", "bodies")
HEADER_IGNORED = ("extra bond per atom", "extra angle per atom", "extra dihedral per atom",
                  "extra improper per atom", "extra special per atom")
HEADER_TRICLINIC = ("xy xz yz", "avec", "bvec", "cvec", "abc origin")

SECTIONS = ("Masses", "Atoms", "Velocities", "Bonds", "Pair Coeffs", "PairIJ Coeffs", "Bond Coeffs")
SECTIONS_NOT_IMPLEMENTED = (
    "Ellipsoids", "Lines", "Triangles", "Bodies", "Angles", "Dihedrals", "Impropers", "Angle Coeffs",
    "Dihedral Coeffs", "Improper Coeffs", "BondBond Coeffs", "BondAngle Coeffs", "MiddleBondTorsion Coeffs",
    "EndBondTorsion Coeffs", "AngleTorsion Coeffs", "AngleAngleTorsion Coeffs", "BondBond13 Coeffs",
    "AngleAngle Coeffs", "Atom Type Labels", "Bond Type Labels", "Angle Type Labels", "Dihedral Type Labels",
    "Improper Type Labels",
)
FIX_SECTION_COMMENT = re.compile(r"^((i|d|i2|d2)_\S+\s*)+$")   # fix property/atom: "ID # i_name d_name"


def _strip(line):
    """Line without its comment, stripped."""
    k = line.find("#")
    return (line if k < 0 else line[:k]).strip()


def _comment(line):
    k = line.find("#")
    return line[k + 1:].strip() if k >= 0 else ""


def _not_implemented(where, what, hint):
    """NotImplementedInPshell whose message starts with ``file:line``."""
    e = NotImplementedInPshell(what, hint)
    e.message = f"{where}: {e.message}"
    e.args = (e.message,)
    return e


def _is_number(word):
    try:
        float(word)
        return True
    except ValueError:
        return False


class DataFile:
    """A parsed data file (one rank): header values, per-atom and per-bond arrays, coefficient lines.

    ``tag`` (n,), ``type`` (n,), ``x`` (n,3, wrapped into periodic dimensions), ``image`` (n,3),
    ``status`` (n,) are in file order; ``v`` (n,3) holds the Velocities rows matched to atoms (zero
    where absent).  Bonds: ``bond_type``, ``bond_tag1 < bond_tag2`` (swapped if listed the other way),
    ``pair_coeffs`` / ``pairij_coeffs`` / ``bond_coeffs`` are lists of
    word lists; ``*_style`` the comment of their section line.  ``notes`` are messages for the screen.
    """

    def __init__(self, name):
        self.name = name
        self.title = ""
        self.units = None
        self.natoms = 0
        self.nbonds = 0
        self.ntypes = 0
        self.nbondtypes = 0
        self.lo = np.array([-0.5, -0.5, -0.5])
        self.hi = np.array([0.5, 0.5, 0.5])
        self.masses = []
        self.tag = np.zeros(0, dtype=np.int64)
        self.type = np.zeros(0, dtype=np.int32)
        self.x = np.zeros((0, 3))
        self.v = np.zeros((0, 3))
        self.image = np.zeros((0, 3), dtype=np.int32)
        self.status = np.zeros(0, dtype=np.int32)
        self.rho = np.zeros(0)
        self.esph = np.zeros(0)
        self.nvelocities = 0
        self.bond_type = np.zeros(0, dtype=np.int32)
        self.bond_tag1 = np.zeros(0, dtype=np.int64)
        self.bond_tag2 = np.zeros(0, dtype=np.int64)
        self.pair_coeffs, self.pair_style = [], None
        self.pairij_coeffs, self.pairij_style = [], None
        self.bond_coeffs, self.bond_style = [], None
        self.notes = []

    def longest_bond(self, lo, hi, periodic):
        """Largest minimum-image bond length (length), 0 without bonds."""
        if not len(self.bond_tag1):
            return 0.0
        order = np.argsort(self.tag)
        i1 = order[np.searchsorted(self.tag[order], self.bond_tag1)]
        i2 = order[np.searchsorted(self.tag[order], self.bond_tag2)]
        d = self.x[i1] - self.x[i2]
        prd = hi - lo
        for k in range(3):
            if periodic[k]:
                d[:, k] -= prd[k] * np.round(d[:, k] / prd[k])
        return float(np.sqrt((d * d).sum(axis=1)).max())


# ---- reading -------------------------------------------------------------------------------------------
def read_text(path):
    """Text of a data file (``.gz`` decompressed); OSError as a one-line DeckError."""
    try:
        if path.endswith(".gz"):
            with gzip.open(path, "rt") as fh:
                return fh.read()
        with open(path) as fh:
            return fh.read()
    except OSError as e:
        raise DeckError(f"cannot open data file '{path}': {e.strerror or e}") from None
    except (UnicodeDecodeError, EOFError) as e:
        raise DeckError(f"data file '{path}' is not a text file ({e})") from None


def parse(text, name, atom_style, dimension=3, boundary=None, fix_sections=(), fix_headers=()):
    """Parse data file ``text`` (named ``name`` in messages) for pshell ``atom_style``.

    ``boundary`` (3 pairs of side codes) decides which dimensions are wrapped; ``fix_sections`` are
    section names to skip (the ``fix`` keyword of read_data), ``fix_headers`` header strings to skip.
    Returns a validated :class:`DataFile`.
    """
    boundary = boundary or [("p", "p")] * 3
    df = DataFile(name)
    lines = text.splitlines()
    if not lines:
        raise DeckError(f"{name}: empty data file (expected a title line, a header and sections)")
    df.title = lines[0].strip()
    m = re.search(r"units\s*=\s*(\S+)", df.title)
    df.units = m.group(1) if m else None
    i = _parse_header(df, lines, fix_headers)
    sections = _parse_sections(df, lines, i, fix_sections)
    _check_counts(df, sections)
    _convert(df, sections, atom_style, dimension, boundary)
    return df


def _parse_header(df, lines, fix_headers):
    """Header lines from line 2 up to the first section keyword; returns the index of that line."""
    name = df.name
    seen = {}
    i = 1
    while i < len(lines):
        ln = i + 1
        s = _strip(lines[i])
        if not s:
            i += 1
            continue
        if s in SECTIONS or s in SECTIONS_NOT_IMPLEMENTED or not _is_number(s.split()[0]):
            break
        if any(h in s for h in fix_headers):
            i += 1
            continue
        words = s.split()
        if len(words) == 4 and words[2:] in (["xlo", "xhi"], ["ylo", "yhi"], ["zlo", "zhi"]):
            k = "xyz".index(words[2][0])
            lo, hi = _header_float(words[0], ln, name, words[2]), _header_float(words[1], ln, name, words[3])
            if not hi > lo:
                raise DeckError(f"{name}:{ln}: {words[2]} {words[3]}: expected lo < hi, got {words[0]} {words[1]}")
            df.lo[k], df.hi[k] = lo, hi
        else:
            kw = " ".join(w for w in words if not _is_number(w))
            if kw in HEADER_TRICLINIC:
                raise _not_implemented(f"{name}:{ln}", f"triclinic boxes ('{kw}')", "orthogonal boxes only")
            if kw in HEADER_IGNORED:
                i += 1
                continue
            if len(words) < 2 or kw != " ".join(words[1:]):
                raise DeckError(f"{name}:{ln}: unknown header line '{s}' (expected N atoms, N bonds, N atom types, "
                                f"N bond types, xlo xhi, ylo yhi, zlo zhi, or a section name)")
            value = _header_int(words[0], ln, name, kw)
            if kw in HEADER_COUNTS:
                if kw in seen:
                    raise DeckError(f"{name}:{ln}: '{kw}' given twice (first on line {seen[kw]})")
                seen[kw] = ln
                setattr(df, HEADER_COUNTS[kw], value)
            elif kw in HEADER_ZERO_ONLY:
                if value > 0:
                    hint = "bonds only" if kw.split()[0] in ("angles", "dihedrals", "impropers", "angle",
                                                             "dihedral", "improper") else "point particles only"
                    raise _not_implemented(f"{name}:{ln}", f"{kw} in data files ({value} {kw})", hint)
            else:
                raise DeckError(f"{name}:{ln}: unknown header keyword '{kw}' (expected atoms, bonds, atom types, "
                                f"bond types, xlo xhi, ylo yhi, zlo zhi)")
        i += 1
    return i


def _header_int(word, ln, name, what):
    try:
        v = float(word)
    except ValueError:
        v = None
    if v is None or not v.is_integer() or v < 0:
        raise DeckError(f"{name}:{ln}: {what}: expected a non-negative integer, got '{word}'")
    return int(v)


def _header_float(word, ln, name, what):
    try:
        v = float(word)
    except ValueError:
        v = float("nan")
    if not np.isfinite(v):
        raise DeckError(f"{name}:{ln}: {what}: expected a number, got '{word}'")
    return v


def _expected_lines(df, section):
    """(number of entry lines, description of where the count comes from) for a section."""
    return {
        "Masses": (df.ntypes, f"{df.ntypes} atom types"),
        "Atoms": (df.natoms, f"{df.natoms} atoms"),
        "Velocities": (df.natoms, f"{df.natoms} atoms"),
        "Bonds": (df.nbonds, f"{df.nbonds} bonds"),
        "Pair Coeffs": (df.ntypes, f"{df.ntypes} atom types"),
        "PairIJ Coeffs": (df.ntypes * (df.ntypes + 1) // 2, f"{df.ntypes} atom types"),
        "Bond Coeffs": (df.nbondtypes, f"{df.nbondtypes} bond types"),
    }[section]


def _parse_sections(df, lines, i, fix_sections):
    """Sections from line index ``i``: {name: (line number, comment, [(line number, words), ...])}."""
    name = df.name
    sections = {}
    previous = None
    n = len(lines)
    while i < n:
        ln = i + 1
        s = _strip(lines[i])
        if not s:
            i += 1
            continue
        if s in SECTIONS:
            if s in sections:
                raise DeckError(f"{name}:{ln}: a second {s} section (the first is on line {sections[s][0]})")
            count, why = _expected_lines(df, s)
            body = []
            i += 1
            while len(body) < count:
                if i >= n:
                    raise DeckError(f"{name}: {s}: expected {count} lines (header: {why}), the file ended after "
                                    f"{len(body)}")
                t = _strip(lines[i])
                if t:
                    if t in SECTIONS or t in SECTIONS_NOT_IMPLEMENTED:
                        raise DeckError(f"{name}:{i + 1}: {s}: expected {count} lines (header: {why}), got "
                                        f"{len(body)} before the {t} section")
                    body.append((i + 1, t.split()))
                i += 1
            sections[s] = (ln, _comment(lines[ln - 1]), body)
            previous = (s, count, why)
            continue
        if s in SECTIONS_NOT_IMPLEMENTED:
            hint = ("numeric types only" if "Labels" in s else
                    "point particles only" if s in ("Ellipsoids", "Lines", "Triangles", "Bodies") else "bonds only")
            raise _not_implemented(f"{name}:{ln}", f"the data file section '{s}'", hint)
        if s in fix_sections or (len(s.split()) == 1 and FIX_SECTION_COMMENT.match(_comment(lines[i]))):
            df.notes.append(f"{name}:{ln}: section '{s}' (written by a fix) skipped")
            i += 1
            while i < n:
                t = _strip(lines[i])
                if t and (t in SECTIONS or t in SECTIONS_NOT_IMPLEMENTED or not _is_number(t.split()[0])):
                    break
                i += 1
            previous = None
            continue
        if _is_number(s.split()[0]) and previous is not None:
            sec, count, why = previous
            raise DeckError(f"{name}:{ln}: {sec}: more lines than the {count} expected (header: {why})")
        if _is_number(s.split()[0]):
            raise DeckError(f"{name}:{ln}: expected a section name, got the data line '{s}'")
        raise DeckError(f"{name}:{ln}: unknown section '{s}' (expected one of {', '.join(SECTIONS)})")
    return sections


def _check_counts(df, sections):
    name = df.name
    if df.natoms and "Atoms" not in sections:
        raise DeckError(f"{name}: no Atoms section (header: {df.natoms} atoms)")
    if df.nbonds and "Bonds" not in sections:
        raise DeckError(f"{name}: no Bonds section (header: {df.nbonds} bonds)")


def _table(body, names, section, name, image=False):
    """Entry lines as a float64 array (rows, columns); optional 3 trailing image flags (all or none).
    Integer columns (INT_COLUMNS) must hold integers."""
    ncol = len(names)
    if not body:
        return np.zeros((0, ncol)), names
    want = ncol
    if image and len(body[0][1]) == ncol + 3:
        want = ncol + 3
        names = names + ("ix", "iy", "iz")
    for ln, words in body:
        if len(words) != want:
            if want != ncol:
                exp = f"{want} values ({' '.join(names)}, as on the first line)"
            elif image:
                exp = f"{ncol} values ({' '.join(names)}) or {ncol + 3} with image flags ix iy iz"
            else:
                exp = f"{ncol} values ({' '.join(names)})"
            raise DeckError(f"{name}:{ln}: {section}: expected {exp}, got {len(words)}")
    try:
        arr = np.array([w for _, words in body for w in words], dtype=np.float64).reshape(len(body), want)
    except ValueError:
        arr = None
    if arr is None or not np.all(np.isfinite(arr)):
        for ln, words in body:
            for col, w in zip(names, words):
                try:
                    ok = np.isfinite(float(w))
                except ValueError:
                    ok = False
                if not ok:
                    kind = "an integer" if col in INT_COLUMNS else "a number"
                    raise DeckError(f"{name}:{ln}: {section}: expected {kind} for {col}, got '{w}'")
    for k, col in enumerate(names):
        if col in INT_COLUMNS:
            bad = np.flatnonzero(arr[:, k] != np.floor(arr[:, k]))
            if len(bad):
                ln, words = body[bad[0]]
                raise DeckError(f"{name}:{ln}: {section}: expected an integer for {col}, got '{words[k]}'")
    return arr, names


def _lines(body):
    return np.array([ln for ln, _ in body], dtype=np.int64)


def _convert(df, sections, atom_style, dimension, boundary):
    name = df.name
    periodic = np.array([b[0] == "p" for b in boundary])
    # Masses
    if "Masses" in sections:
        arr, _ = _table(sections["Masses"][2], ("type", "mass"), "Masses", name)
        for (ln, words), (t, mass) in zip(sections["Masses"][2], arr):
            if not (t == int(t) and 1 <= t <= df.ntypes):
                raise DeckError(f"{name}:{ln}: Masses: atom type {words[0]} is out of range 1..{df.ntypes}")
            if not mass > 0:
                raise DeckError(f"{name}:{ln}: Masses: mass must be > 0, got {words[1]}")
            df.masses.append((int(t), float(mass)))
    # Atoms
    if "Atoms" in sections:
        ln0, comment, body = sections["Atoms"]
        cols = _atom_columns(atom_style, comment, name, ln0)
        arr, names = _table(body, cols, "Atoms", name, image=True)
        lines = _lines(body)
        c = {col: k for k, col in enumerate(names)}
        df.tag = arr[:, c["id"]].astype(np.int64)
        df.type = arr[:, c["type"]].astype(np.int32)
        df.x = arr[:, [c["x"], c["y"], c["z"]]].copy()
        if "ix" in c:
            df.image = arr[:, [c["ix"], c["iy"], c["iz"]]].astype(np.int32)
        else:
            df.image = np.zeros((len(arr), 3), dtype=np.int32)
        df.status = arr[:, c["status"]].astype(np.int32) if "status" in c else np.zeros(len(arr), dtype=np.int32)
        for field, default in FLOAT_FIELDS.items():
            setattr(df, field, arr[:, c[field]].copy() if field in c else np.full(len(arr), default))
        bad = np.flatnonzero(df.tag <= 0)
        if len(bad):
            raise DeckError(f"{name}:{lines[bad[0]]}: Atoms: atom id must be a positive integer, got {df.tag[bad[0]]}")
        bad = np.flatnonzero((df.type < 1) | (df.type > df.ntypes))
        if len(bad):
            raise DeckError(f"{name}:{lines[bad[0]]}: Atoms: atom type {df.type[bad[0]]} is out of range "
                            f"1..{df.ntypes} (header: {df.ntypes} atom types)")
        _no_duplicates(df.tag, lines, name, "Atoms", "atom id")
        _place_in_box(df, lines, periodic, boundary, dimension)
    # Velocities
    df.v = np.zeros((len(df.tag), 3))
    if "Velocities" in sections:
        body = sections["Velocities"][2]
        arr, _ = _table(body, ("id", "vx", "vy", "vz"), "Velocities", name)
        lines = _lines(body)
        vtag = arr[:, 0].astype(np.int64)
        _no_duplicates(vtag, lines, name, "Velocities", "atom id")
        row = _rows_of(df.tag, vtag)
        bad = np.flatnonzero(row < 0)
        if len(bad):
            raise DeckError(f"{name}:{lines[bad[0]]}: Velocities: atom {vtag[bad[0]]} does not exist (not in the "
                            f"Atoms section)")
        df.v[row] = arr[:, 1:4]
        df.nvelocities = len(arr)
    # Bonds
    if "Bonds" in sections:
        if not has_bonds(atom_style):
            raise DeckError(f"{name}:{sections['Bonds'][0]}: Bonds: atom_style {atom_style} has no bonds (use "
                            f"atom_style bond or hybrid rheo bond before read_data)")
        body = sections["Bonds"][2]
        arr, _ = _table(body, ("id", "type", "atom1", "atom2"), "Bonds", name)
        lines = _lines(body)
        bid = arr[:, 0].astype(np.int64)
        btype = arr[:, 1].astype(np.int64)
        a1 = arr[:, 2].astype(np.int64)
        a2 = arr[:, 3].astype(np.int64)
        bad = np.flatnonzero((btype < 1) | (btype > df.nbondtypes))
        if len(bad):
            raise DeckError(f"{name}:{lines[bad[0]]}: Bonds: bond type {btype[bad[0]]} is out of range "
                            f"1..{df.nbondtypes} (header: {df.nbondtypes} bond types)")
        for atoms in (a1, a2):
            bad = np.flatnonzero(_rows_of(df.tag, atoms) < 0)
            if len(bad):
                k = bad[0]
                raise DeckError(f"{name}:{lines[k]}: bond {bid[k]} refers to atom {atoms[k]}, which does not exist")
        bad = np.flatnonzero(a1 == a2)
        if len(bad):
            k = bad[0]
            raise DeckError(f"{name}:{lines[k]}: Bonds: bond {bid[k]} joins atom {a1[k]} to itself")
        df.bond_type = btype.astype(np.int32)
        df.bond_tag1 = np.minimum(a1, a2)
        df.bond_tag2 = np.maximum(a1, a2)
    # coefficients: kept as words for the styles
    for sec, attr in (("Pair Coeffs", "pair"), ("PairIJ Coeffs", "pairij"), ("Bond Coeffs", "bond")):
        if sec in sections:
            ln0, comment, body = sections[sec]
            setattr(df, f"{attr}_coeffs", [(ln, words) for ln, words in body])
            setattr(df, f"{attr}_style", comment or None)


def _atom_columns(atom_style, comment, name, ln):
    """Atoms columns for the deck's style, checked against the section's ``# style`` comment."""
    words = comment.split()
    if not words:
        return ATOM_COLUMNS[atom_style]
    subs = SUBSTYLES_OF[atom_style]
    if len(subs) > 1 and words[0] == "hybrid":
        if len(words) == 1:
            return ATOM_COLUMNS[atom_style]
        if sorted(words[1:]) == sorted(subs):
            return _columns_of(tuple(words[1:]))
    elif words == [ATOMS_COMMENT[atom_style]]:
        return ATOM_COLUMNS[atom_style]
    raise DeckError(f"{name}:{ln}: Atoms: the section is for atom_style {comment} but the deck's atom_style is "
                    f"{LAMMPS_NAME[atom_style]} (set the matching atom_style before read_data)")


def _no_duplicates(tags, lines, name, section, what):
    if len(tags) < 2:
        return
    order = np.argsort(tags, kind="stable")
    st = tags[order]
    dup = np.flatnonzero(st[1:] == st[:-1])
    if len(dup):
        # report the duplicate that comes last in file order among the first pair found
        first, second = order[dup[0]], order[dup[0] + 1]
        raise DeckError(f"{name}:{lines[second]}: {section}: {what} {st[dup[0]]} appears twice (first on line "
                        f"{lines[first]})")


def _rows_of(tags, wanted):
    """Index into ``tags`` of each of ``wanted`` (-1 if absent)."""
    if not len(tags):
        return np.full(len(wanted), -1, dtype=np.int64)
    order = np.argsort(tags, kind="stable")
    pos = np.clip(np.searchsorted(tags[order], wanted), 0, len(tags) - 1)
    hit = tags[order][pos] == wanted
    return np.where(hit, order[pos], -1)


def _place_in_box(df, lines, periodic, boundary, dimension):
    """Wrap periodic coordinates (updating image flags, as LAMMPS does); atoms outside a fixed
    boundary are an error (LAMMPS would lose them); shrink-wrapped sides accept them."""
    name = df.name
    x, image = df.x, df.image
    names = "xyz"
    if dimension == 2:
        bad = np.flatnonzero(np.abs(x[:, 2]) > 1e-6)
        if len(bad):
            raise DeckError(f"{name}:{lines[bad[0]]}: Atoms: a 2d simulation needs z = 0, atom {df.tag[bad[0]]} has "
                            f"z = {x[bad[0], 2]:.10g}")
        x[:, 2] = 0.0
        bad = np.flatnonzero(image[:, 2] != 0)
        if len(bad):
            raise DeckError(f"{name}:{lines[bad[0]]}: Atoms: a 2d simulation needs image flag iz = 0, atom "
                            f"{df.tag[bad[0]]} has iz = {image[bad[0], 2]}")
    for d in range(3):
        lo, hi = df.lo[d], df.hi[d]
        col = x[:, d]
        if periodic[d]:
            L = hi - lo
            shift = np.floor((col - lo) / L)
            moved = shift != 0
            if np.any(moved):
                col[moved] -= shift[moved] * L
                image[moved, d] += shift[moved].astype(np.int32)
            over = col >= hi
            col[over] -= L
            image[over, d] += 1
            under = col < lo
            col[under] = lo
        else:
            side_lo, side_hi = boundary[d]
            out = ((col < lo) & (side_lo == "f")) | ((col > hi) & (side_hi == "f"))
            if np.any(out):
                k = int(np.flatnonzero(out)[0])
                raise DeckError(f"{name}:{lines[k]}: Atoms: atom {df.tag[k]} has {names[d]} = {col[k]:.10g}, outside "
                                f"the fixed boundary {names[d]}lo {names[d]}hi = {lo:.10g} {hi:.10g}")
            if np.any(image[:, d] != 0):
                k = int(np.flatnonzero(image[:, d] != 0)[0])
                df.notes.append(f"{name}: image flags in the non-periodic dimension {names[d]} set to 0 "
                                f"(atom {df.tag[k]} had {image[k, d]})")
                image[:, d] = 0


# ---- writing -------------------------------------------------------------------------------------------
def format_float(v):
    """Shortest text that reads back as the same float64."""
    return repr(float(v))


def write(path, info, atoms, bonds, bond_coeffs=None, masses=None):
    """Write a data file to ``path`` through a temporary name renamed at the end (rank 0 only).

    ``info``: dict with ``title``, ``atom_style`` (pshell name), ``ntypes``, ``nbondtypes``, ``lo``,
    ``hi``, ``dimension``.  ``atoms``: structured array sorted by tag with fields tag, type, x, v,
    image, and the style's status, rho, esph (positions wrapped).  ``bonds``: (m, 3) int array of (type,
    tag1, tag2) sorted by (tag1, tag2).  ``bond_coeffs``: (bond style name, [(type, [values after the type]) ...])
    or None, written as comment lines ``# bond_coeff T values...`` under the style's name (values are
    numbers, or words such as a hybrid's sub-style); ``masses``: list of (type, mass) or None.
    """
    style = info["atom_style"]
    out = [info["title"], ""]
    out.append(f"{len(atoms)} atoms")
    out.append(f"{info['ntypes']} atom types")
    with_bonds = has_bonds(style)
    if with_bonds:             # (LAMMPS's atom_style rheo has no bonds; pshell's may have some)
        out.append(f"{len(bonds)} bonds")
        out.append(f"{info['nbondtypes']} bond types")
    out.append("")
    for d, (a, b) in enumerate((("xlo", "xhi"), ("ylo", "yhi"), ("zlo", "zhi"))):
        out.append(f"{format_float(info['lo'][d])} {format_float(info['hi'][d])} {a} {b}")
    if masses:
        out += ["", "Masses", ""]
        out += [f"{t} {format_float(m)}" for t, m in masses]
    if bond_coeffs:
        # as comments, not a Bond Coeffs section: LAMMPS reads that section only with the bond style defined,
        # and bond_style rheo/shell cannot be defined before the box exists (nor can pshell's styles)
        bstyle, rows = bond_coeffs
        out += ["", f"# bond_style {bstyle} coefficients (comments: give them as bond_coeff after read_data)"]
        out += [f"# bond_coeff {t} " + " ".join(v if isinstance(v, str) else format_float(v) for v in vals)
                for t, vals in rows]
    out += ["", f"Atoms # {ATOMS_COMMENT[style]}", ""]
    tag = atoms["tag"].tolist()
    f = format_float
    text_of = {"id": [str(t) for t in tag], "type": [str(t) for t in atoms["type"].tolist()],
               "mol": ["0"] * len(atoms)}
    for d, c in enumerate("xyz"):
        text_of[c] = [f(v) for v in atoms["x"][:, d].tolist()]
    cols = ATOM_COLUMNS[style]
    if "status" in cols:
        text_of["status"] = [str(v) for v in atoms["status"].tolist()]
    for field in FLOAT_FIELDS:
        if field in cols:
            text_of[field] = [f(v) for v in atoms[field].tolist()]
    img = [f"{i[0]} {i[1]} {i[2]}" for i in atoms["image"].tolist()]
    rows = (" ".join(r) for r in zip(*[text_of[c] for c in cols], img))
    out.extend(rows)
    if len(atoms):
        out += ["", "Velocities", ""]
        out.extend(f"{t} {f(v[0])} {f(v[1])} {f(v[2])}" for t, v in zip(tag, atoms["v"].tolist()))
    if len(bonds):
        out += ["", "Bonds", ""]
        out.extend(f"{n} {b[0]} {b[1]} {b[2]}" for n, b in enumerate(bonds.tolist(), 1))
    text = "\n".join(out) + "\n"
    tmp = f"{path}.tmp.{os.getpid()}"
    try:
        with open(tmp, "w") as fh:
            fh.write(text)
        os.replace(tmp, path)
    except OSError as e:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise DeckError(f"cannot write data file '{path}': {e.strerror or e}") from None
