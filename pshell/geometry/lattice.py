"""The ``lattice`` command: LAMMPS-style lattice definition and lattice-point generation.

All lengths are in box units (the distance unit of the ``units`` style).

A lattice is a unit cell with edges along x, y and z (LAMMPS's default orientation;
``orient`` is not supported) of lengths ``a = scale * cell``, where ``cell`` is (1, 1, 1)
for sc, bcc, fcc, sq and sq2 and (1, sqrt(3), 1) for hex, plus ``nbasis`` basis atoms at
fractional positions ``basis[m]`` in the cell.  Lattice point (i, j, k, m) sits at

    x_d = (cell_d * (n_d + basis[m, d])) * scale + spacing_d * origin_d,   (n_x, n_y, n_z) = (i, j, k)

evaluated in this order, as LAMMPS's ``Lattice::lattice2box`` does, so the coordinates
agree with LAMMPS bit for bit.  Note that the origin shift uses the lattice *spacings*
(``spacing()``), which differ from the cell edges ``a`` only when the ``spacing`` keyword
is given; that is LAMMPS's rule too.

The scale factor follows LAMMPS: for ``units lj`` the number after the style is the
reduced density rho*, and ``scale = (nbasis / (V_cell * rho*)) ** (1 / dimension)`` with
``V_cell = cell_x * cell_y * cell_z`` (sqrt(3) for hex, else 1); for every other unit
style it is the lattice constant itself.
"""

from __future__ import annotations

import math

import numpy as np

#: style -> (dimension, cell edges in units of the scale, fractional basis positions)
_STYLES = {
    "sc": (3, (1.0, 1.0, 1.0), ((0.0, 0.0, 0.0),)),
    "bcc": (3, (1.0, 1.0, 1.0), ((0.0, 0.0, 0.0), (0.5, 0.5, 0.5))),
    "fcc": (3, (1.0, 1.0, 1.0),
            ((0.0, 0.0, 0.0), (0.5, 0.5, 0.0), (0.5, 0.0, 0.5), (0.0, 0.5, 0.5))),
    "sq": (2, (1.0, 1.0, 1.0), ((0.0, 0.0, 0.0),)),
    "sq2": (2, (1.0, 1.0, 1.0), ((0.0, 0.0, 0.0), (0.5, 0.5, 0.0))),
    "hex": (2, (1.0, math.sqrt(3.0), 1.0), ((0.0, 0.0, 0.0), (0.5, 0.5, 0.0))),
}
_UNSUPPORTED_STYLES = ("hcp", "diamond", "custom")
_UNSUPPORTED_KEYWORDS = ("orient", "a1", "a2", "a3", "basis", "triclinic/general")
_UNIT_STYLES = ("lj", "real", "metal", "si", "cgs", "electron", "micro", "nano")
_STYLE_LIST = "sc, bcc, fcc, sq, sq2, hex or none"

#: a lattice point closer than this fraction of the cell edge to a box bound counts as lying
#: on it (lower bounds keep such points, upper bounds drop them), so round-off in the bounds
#: or in the point coordinates never duplicates or loses a point between neighbouring boxes
BOUND_TOL = 1.0e-6


def _number(text: str, what: str, where: str) -> float:
    """Parse a finite float from a deck word, or raise ValueError naming ``what``."""
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"{where}: expected a number for {what}, got {text!r}") from None
    if not math.isfinite(value):
        raise ValueError(f"{where}: expected a finite number for {what}, got {text!r}")
    return value


def _positive(text: str, what: str, where: str) -> float:
    value = _number(text, what, where)
    if value <= 0.0:
        raise ValueError(f"{where}: expected a positive {what}, got {text}")
    return value


def _bounds(value, name: str) -> np.ndarray:
    arr = np.asarray(value, dtype=np.float64)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"points_in_box: expected {name} as 3 finite numbers, got {value!r}")
    return arr


class Lattice:
    """A parsed ``lattice`` command.

    Attributes (lengths in box units):
        style: 'sc', 'bcc', 'fcc', 'sq', 'sq2', 'hex' or 'none'.
        dimension: the simulation dimension the lattice was built for (2 or 3).
        scale: the LAMMPS scale factor (the lattice constant; for lj computed from rho*).
        a: (3,) unit-cell edge lengths along x, y, z, ``scale * cell``; for the 2d styles
            ``a[2] == scale`` as in LAMMPS.  For 'none' all three equal the given spacing.
        basis: (nbasis, 3) fractional basis positions in [0, 1); empty for 'none'.
        origin: (3,) fractional origin offset (keyword ``origin``), each in [0, 1).
    """

    def __init__(self, style: str, dimension: int, scale: float, cell, basis, origin,
                 spacing) -> None:
        self.style = style
        self.dimension = dimension
        self.scale = float(scale)
        self._cell = np.array(cell, dtype=np.float64)
        self.a = self._cell * self.scale
        self.basis = np.array(basis, dtype=np.float64).reshape(-1, 3)
        self.origin = np.array(origin, dtype=np.float64)
        self._spacing = np.array(spacing, dtype=np.float64)

    @classmethod
    def from_args(cls, args: list[str], units: str, dimension: int) -> "Lattice":
        """Build a lattice from the words after ``lattice`` in a deck.

        ``args`` is e.g. ``['fcc', '0.8442']``, ``['hex', '0.9', 'origin', '0.5', '0.5', '0']``,
        ``['sq', '1.0', 'spacing', '1', '1', '1']`` or ``['none', '1.0']``.  Keywords:
        ``origin ox oy oz`` (fractions in [0, 1); oz must be 0 in 2d) and
        ``spacing sx sy sz`` (positive, in units of the scale factor; they set ``spacing()``
        but not the point positions).  ``units`` is the unit style ('lj' makes the scale a
        reduced density).  sc/bcc/fcc need ``dimension`` 3, sq/sq2/hex need 2; 'none' takes
        exactly one positive number, used as the spacing in all three directions, never
        rescaled.  Raises ValueError with a one-line message on bad input.
        """
        if dimension not in (2, 3):
            raise ValueError(f"lattice: expected dimension 2 or 3, got {dimension!r}")
        if units not in _UNIT_STYLES:
            raise ValueError(f"lattice: expected a units style ({', '.join(_UNIT_STYLES)}), "
                             f"got {units!r}")
        if not args:
            raise ValueError(f"lattice: expected a style ({_STYLE_LIST})")
        style = args[0]
        where = f"lattice {style}"
        if style == "none":
            if len(args) != 2:
                raise ValueError(f"{where}: expected exactly one value (the spacing), "
                                 f"got {len(args) - 1}")
            value = _positive(args[1], "spacing", where)
            return cls("none", dimension, value, (1.0, 1.0, 1.0), np.empty((0, 3)),
                       (0.0, 0.0, 0.0), (value, value, value))
        if style in _UNSUPPORTED_STYLES:
            raise ValueError(f"lattice: style {style!r} is not implemented "
                             f"(supported: {_STYLE_LIST})")
        if style not in _STYLES:
            raise ValueError(f"lattice: expected a style ({_STYLE_LIST}), got {style!r}")
        style_dim, cell, basis = _STYLES[style]
        if style_dim != dimension:
            raise ValueError(f"{where}: style needs dimension {style_dim}, "
                             f"got dimension {dimension}")
        if len(args) < 2:
            raise ValueError(f"{where}: expected a scale value after the style")
        scale = _positive(args[1], "scale", where)

        origin = [0.0, 0.0, 0.0]
        spacing = None
        iarg = 2
        while iarg < len(args):
            word = args[iarg]
            if word in ("origin", "spacing"):
                if iarg + 4 > len(args):
                    raise ValueError(f"{where}: keyword {word!r} expects 3 values, "
                                     f"got {len(args) - iarg - 1}")
                values = args[iarg + 1:iarg + 4]
                if word == "origin":
                    origin = [_number(v, f"origin {c}", where) for v, c in zip(values, "xyz")]
                    for value, c in zip(origin, "xyz"):
                        if not 0.0 <= value < 1.0:
                            raise ValueError(f"{where}: expected origin {c} in [0, 1), "
                                             f"got {value:g}")
                else:
                    spacing = [_positive(v, f"spacing {c}", where) for v, c in zip(values, "xyz")]
                iarg += 4
            elif word in _UNSUPPORTED_KEYWORDS:
                raise ValueError(f"{where}: keyword {word!r} is not implemented")
            else:
                raise ValueError(f"{where}: expected keyword 'origin' or 'spacing', got {word!r}")
        if dimension == 2 and origin[2] != 0.0:
            raise ValueError(f"{where}: expected origin z = 0 in 2d, got {origin[2]:g}")

        if units == "lj":
            volume = cell[0] * cell[1] * cell[2]
            scale = (len(basis) / volume / scale) ** (1.0 / dimension)
        if spacing is None:
            spacing = np.array(cell) * scale
        else:
            spacing = np.array(spacing) * scale
        return cls(style, dimension, scale, cell, basis, origin, spacing)

    def spacing(self) -> np.ndarray:
        """(3,) xlattice, ylattice, zlattice in box units: the factors applied to lengths given
        in ``units lattice``.  Equal to ``a`` unless the ``spacing`` keyword was used."""
        return self._spacing.copy()

    def points_in_box(self, lo, hi) -> np.ndarray:
        """All lattice points p with lo <= p < hi per dimension, as a float64 (n, 3) array.

        ``lo`` and ``hi`` are finite (3,) bounds in box units, e.g. one rank's sub-box.  The
        test is half-open like LAMMPS's ``create_atoms`` for a periodic box: a point on a lower
        bound is kept and a point on an upper bound is dropped, so the boxes of a partition
        of space receive every point exactly once.  A point within ``BOUND_TOL`` cell edges of
        a bound counts as lying on it, which makes that hold under round-off too (LAMMPS
        instead shrinks the global box by 1e-6 of its length).

        Order is LAMMPS's serial order: k (z) outermost, then j (y), then i (x), then the basis
        index m innermost.

        For the 2d styles only the z = 0 plane is generated (k = 0, the basis and origin have
        z = 0) and ``lo[2] <= 0 < hi[2]`` is required, e.g. lo[2] = -0.5, hi[2] = 0.5.
        Raises ValueError for lattice style 'none', which has no points.
        """
        if self.style == "none":
            raise ValueError("lattice none: has no lattice points; use a lattice style such "
                             "as sc or fcc before create_atoms")
        lo = _bounds(lo, "lo")
        hi = _bounds(hi, "hi")
        if self.dimension == 2 and not lo[2] <= 0.0 < hi[2]:
            raise ValueError(f"lattice {self.style}: a 2d box needs lo[2] <= 0 < hi[2], "
                             f"got lo[2] = {lo[2]:g}, hi[2] = {hi[2]:g}")
        nbasis = len(self.basis)
        coords, keep = [], []
        for d in range(3):
            if d == 2 and self.dimension == 2:
                coords.append(np.zeros((1, nbasis)))
                keep.append(np.ones((1, nbasis), dtype=bool))
                continue
            coord = self._plane_coords(d, lo[d], hi[d])
            tol = BOUND_TOL * self.a[d]
            coords.append(coord)
            keep.append((coord >= lo[d] - tol) & (coord < hi[d] - tol))
        # axes (k, j, i, m): C order of the mask is the LAMMPS loop order
        mask = keep[2][:, None, None, :] & keep[1][None, :, None, :] & keep[0][None, None, :, :]
        points = np.empty((np.count_nonzero(mask), 3))
        points[:, 0] = np.broadcast_to(coords[0][None, None, :, :], mask.shape)[mask]
        points[:, 1] = np.broadcast_to(coords[1][None, :, None, :], mask.shape)[mask]
        points[:, 2] = np.broadcast_to(coords[2][:, None, None, :], mask.shape)[mask]
        return points

    def candidates_in_box(self, lo, hi) -> float:
        """Number of candidate lattice points :meth:`points_in_box` examines for the bounds
        ``lo``, ``hi`` (an upper bound of the points it returns, a cell of margin on each side), as
        a float so that an absurd count does not overflow; computed without allocating."""
        if self.style == "none":
            return 0.0
        lo = _bounds(lo, "lo")
        hi = _bounds(hi, "hi")
        count = float(len(self.basis))
        for d in range(self.dimension):
            first, last = self._cell_range(d, lo[d], hi[d])
            count *= max(last - first + 1, 0)
        return count

    def _cell_range(self, d: int, lo: float, hi: float) -> tuple[int, int]:
        """First and last cell index along dimension d that can hold points in [lo, hi)."""
        offset = self._spacing[d] * self.origin[d]
        edge = self._cell[d] * self.scale
        first = math.floor((lo - BOUND_TOL * edge - offset) / edge) - 1
        last = math.ceil((hi - offset) / edge) + 1
        return first, last

    def _plane_coords(self, d: int, lo: float, hi: float) -> np.ndarray:
        """Coordinates along dimension d of the lattice planes (cell index n, basis m) that can
        fall in [lo, hi), as an (n_cells, nbasis) array; a cell of margin on both sides."""
        offset = self._spacing[d] * self.origin[d]
        first, last = self._cell_range(d, lo, hi)
        cells = np.arange(first, last + 1, dtype=np.float64)
        return (self._cell[d] * (cells[:, None] + self.basis[None, :, d])) * self.scale + offset
