"""The ``region`` command: LAMMPS-style block, sphere and cylinder regions (union and intersect
are in :mod:`pshell.geometry.region_compound`).

All stored lengths are in box units.  With ``units lattice`` (the default, as in LAMMPS)
the numbers in the deck are multiplied by the lattice spacings ``Lattice.spacing()``:
per dimension for block bounds, sphere centre and cylinder centre/ends; the sphere radius
by xlattice; the cylinder radius by the spacing of the first radial axis (ylattice for
axis x, xlattice for axes y and z).  ``INF`` and ``EDGE`` are never scaled.

Inside tests include the surface, as LAMMPS's ``inside()``: block lo <= x <= hi, sphere
r <= R, cylinder radial distance r <= R and lo <= axial coordinate <= hi.  With ``side out``
a point matches when it is not inside, so surface points match neither side.
"""

from __future__ import annotations

import math

import numpy as np

from ..kernels import wall_region as kwall
from .lattice import Lattice, _number

_AXES = {"x": 0, "y": 1, "z": 2}
_UNSUPPORTED_KEYWORDS = ("move", "rotate")
#: faces ``open`` may name per style (LAMMPS: block 1-6 = xlo xhi ylo yhi zlo zhi, cylinder 1-3)
_OPEN_FACES = {"block": 6, "cylinder": 3}
#: LAMMPS's stand-in for an INF block bound (region_block.cpp BIG); surface distances use it so they
#: match LAMMPS's exactly
BIG = 1.0e20




class Region:
    """A parsed ``region`` command (use :meth:`from_args`; the styles are subclasses).

    Attributes:
        id: the region ID.
        style: 'block', 'sphere' or 'cylinder'.
        interior: True for ``side in`` (default), False for ``side out``.
        open_faces: the faces named by ``open`` (1-based, LAMMPS's numbering).  As in LAMMPS
            (``Region::match`` returns 1 when ``openflag`` is set) a region with an open face
            matches every point, whatever its shape and side; the faces themselves matter only to
            a region's surface as a wall (``fix wall/region``, :meth:`surface`).
    """

    open_faces = frozenset()

    style = ""

    def __init__(self, rid: str, interior: bool) -> None:
        self.id = rid
        self.interior = interior

    def contains(self, x: np.ndarray) -> np.ndarray:
        """Bool (n,) mask of the points x (n, 3, box units) that match the region, respecting
        ``side``: inside-or-on-surface for side in, strictly outside for side out."""
        x = np.asarray(x, dtype=np.float64)
        if x.ndim != 2 or x.shape[1] != 3:
            raise ValueError(f"region {self.id}: expected points of shape (n, 3), "
                             f"got {x.shape}")
        if self.open_faces:                  # LAMMPS Region::match: an open region matches everything
            return np.ones(len(x), dtype=bool)
        inside = self._inside(x)
        return inside if self.interior else ~inside

    def has_open_face(self) -> bool:
        """True if this region, or a region it is built from, has an ``open`` face."""
        return bool(self.open_faces)

    #: True for the styles whose surface (:meth:`surface`) pshell computes: block and sphere
    has_surface = False

    def surface(self, x: np.ndarray, cutoff: float) -> list:
        """The contacts of the points x (n, 3, box units) with the region's surface closer than
        ``cutoff``, as LAMMPS's ``Region::surface``: the interior surface for ``side in``, the
        exterior one for ``side out``, both for a region with an open face (a point has contacts of
        one kind only).  Returns a list of (idx, r, dl) in LAMMPS's per-point contact order: idx the
        point indices with that contact, r their distance to the surface, dl (m, 3) the vector from
        the contact point to the point.  No communication."""
        if self.open_faces:
            return self._surface_exterior(x, cutoff) + self._surface_interior(x, cutoff)
        if self.interior:
            return self._surface_interior(x, cutoff)
        return self._surface_exterior(x, cutoff)

    def _surface_interior(self, x, cutoff):
        raise NotImplementedError(f"region style {self.style} has no surface in pshell")

    def _surface_exterior(self, x, cutoff):
        raise NotImplementedError(f"region style {self.style} has no surface in pshell")

    def bbox(self) -> tuple[np.ndarray, np.ndarray] | None:
        """(lo, hi) extent of the region's interior in box units, or None when that is
        unbounded (an INF bound) or the region is ``side out``."""
        if not self.interior:
            return None
        lo, hi = self._extent()
        if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
            return None
        return lo, hi

    def _inside(self, x: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def _extent(self) -> tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError

    @classmethod
    def from_args(cls, rid: str, args: list[str], box_lo, box_hi, lattice: Lattice | None,
                  dimension: int) -> "Region":
        """Build a region from the words after ``region ID`` in a deck.

        Forms (lengths as described in the module docstring)::

            block xlo xhi ylo yhi zlo zhi
            sphere xc yc zc radius
            cylinder x|y|z c1 c2 radius lo hi

        followed by keywords ``side in|out`` and ``units box|lattice``.  Block bounds and the
        cylinder ends may be ``INF`` (infinite on that side; ``-INF`` is also accepted for a
        lower bound) or ``EDGE`` (the box bound on that side, from ``box_lo``/``box_hi``,
        which may be None before the box exists).  ``units lattice`` needs a lattice (LAMMPS's
        default is ``lattice none 1.0``, whose spacing is 1).  ``dimension`` (2 or 3) is the simulation dimension.  Raises
        ValueError with a one-line message on bad input; ``move`` and ``rotate``
        are not implemented.  ``open F`` (block faces 1-6, cylinder faces 1-3) is recorded in
        ``open_faces``.
        """
        if dimension not in (2, 3):
            raise ValueError(f"region {rid}: expected dimension 2 or 3, got {dimension!r}")
        if not args:
            raise ValueError(f"region {rid}: expected a style (block, sphere or cylinder)")
        style = args[0]
        if style not in _STYLE_CLASSES:
            raise ValueError(f"region {rid}: expected a style (block, sphere or cylinder), "
                             f"got {style!r}")
        sub = _STYLE_CLASSES[style]
        where = f"region {rid} {style}"
        nvalues = sub.nargs
        if len(args) - 1 < nvalues:
            raise ValueError(f"{where}: expected {nvalues} values ({sub.syntax}), "
                             f"got {len(args) - 1}")
        values = args[1:1 + nvalues]

        interior, lattice_units, open_faces = True, True, set()
        keywords = args[1 + nvalues:]
        iarg = 0
        while iarg < len(keywords):
            word = keywords[iarg]
            if word in _UNSUPPORTED_KEYWORDS:
                raise ValueError(f"{where}: keyword {word!r} is not implemented")
            if word not in ("side", "units", "open"):
                raise ValueError(f"{where}: expected keyword 'side', 'units' or 'open', got {word!r}")
            if iarg + 1 >= len(keywords):
                raise ValueError(f"{where}: keyword {word!r} expects a value")
            value = keywords[iarg + 1]
            if word == "open":
                nfaces = _OPEN_FACES.get(style, 0)
                if not nfaces:
                    raise ValueError(f"{where}: keyword 'open' needs a block or cylinder region")
                if value not in [str(k) for k in range(1, nfaces + 1)]:
                    raise ValueError(f"{where}: expected an open face 1..{nfaces}, got {value!r}")
                open_faces.add(int(value))
            elif word == "side":
                if value not in ("in", "out"):
                    raise ValueError(f"{where}: expected side in or out, got {value!r}")
                interior = value == "in"
            else:
                if value not in ("box", "lattice"):
                    raise ValueError(f"{where}: expected units box or lattice, got {value!r}")
                lattice_units = value == "lattice"
            iarg += 2

        if lattice_units:
            if lattice is None:
                raise ValueError("region with units lattice needs a lattice command first "
                                 "(or 'units box')")
            scale = lattice.spacing()
        else:
            scale = np.ones(3)
        bounds = _Bounds(where, box_lo, box_hi, scale)
        region = sub(rid, interior, values, bounds, where)
        region.open_faces = frozenset(open_faces)
        return region


class _Bounds:
    """Converts the words of one region command into box-unit numbers."""

    def __init__(self, where: str, box_lo, box_hi, scale: np.ndarray) -> None:
        self.where = where
        self.box_lo = box_lo
        self.box_hi = box_hi
        self.scale = scale

    def length(self, text: str, what: str, d: int) -> float:
        """A plain number scaled by the spacing of dimension d."""
        return self.scale[d] * _number(text, what, self.where)

    def bound(self, text: str, what: str, d: int, upper: bool) -> float:
        """A lower or upper bound along dimension d: a number, INF, -INF (lower) or EDGE."""
        if text == "EDGE":
            box = self.box_hi if upper else self.box_lo
            if box is None:
                raise ValueError(f"{self.where}: EDGE needs a simulation box")
            return float(box[d])
        if text == "INF" or (text == "-INF" and not upper):
            return math.inf if upper else -math.inf
        try:
            return self.length(text, what, d)
        except ValueError:
            infs = "INF" if upper else "INF, -INF"
            raise ValueError(f"{self.where}: expected a number, {infs} or EDGE for {what}, "
                             f"got {text!r}") from None


class _Block(Region):
    style = "block"
    nargs = 6
    syntax = "xlo xhi ylo yhi zlo zhi"

    def __init__(self, rid, interior, values, bounds: _Bounds, where) -> None:
        super().__init__(rid, interior)
        lo, hi = np.empty(3), np.empty(3)
        for d, c in enumerate("xyz"):
            lo[d] = bounds.bound(values[2 * d], f"{c}lo", d, upper=False)
            hi[d] = bounds.bound(values[2 * d + 1], f"{c}hi", d, upper=True)
            if lo[d] > hi[d]:
                raise ValueError(f"{where}: expected {c}lo <= {c}hi, got {lo[d]:g} > {hi[d]:g}")
        self.lo, self.hi = lo, hi

    def _inside(self, x):
        return np.all((x >= self.lo) & (x <= self.hi), axis=1)

    def _extent(self):
        return self.lo.copy(), self.hi.copy()

    # ---- surface (LAMMPS region_block.cpp surface_interior / surface_exterior) -------------------
    has_surface = True
    # face k = 2*dim + (0 lo, 1 hi); outward normals and corners in LAMMPS's order (its constructor)
    _NORMALS = np.array([[-1.0, 0, 0], [1.0, 0, 0], [0, -1.0, 0], [0, 1.0, 0], [0, 0, -1.0], [0, 0, 1.0]])

    def _bounds_big(self):
        """lo, hi with INF bounds as LAMMPS's +-1e20."""
        return np.clip(self.lo, -BIG, BIG), np.clip(self.hi, -BIG, BIG)

    def _corners(self):
        """(6, 4, 3) corners of each face, as RegBlock's constructor orders them."""
        (xl, yl, zl), (xh, yh, zh) = self._bounds_big()
        f0 = [[xl, yl, zl], [xl, yl, zh], [xl, yh, zh], [xl, yh, zl]]
        f1 = [[xh, yl, zl], [xh, yl, zh], [xh, yh, zh], [xh, yh, zl]]
        return np.array([f0, f1, [f0[0], f1[0], f1[1], f0[1]], [f0[3], f0[2], f1[2], f1[3]],
                         [f0[0], f0[3], f1[3], f1[0]], [f0[1], f1[1], f1[2], f0[2]]])

    def surface(self, x, cutoff):
        """One contact list for all faces (:func:`pshell.kernels.wall_region.block_contacts`, which
        follows RegBlock's surface_interior, surface_exterior and find_closest_point): a point's
        contacts are consecutive, in LAMMPS's face order."""
        if getattr(self, "_faces", None) is None:      # open_faces is set after construction
            lo, hi = self._bounds_big()
            closed = np.array([face + 1 not in self.open_faces for face in range(6)])
            self._faces = (lo, hi, closed, self._corners(), self._NORMALS)
        lo, hi, closed, corners, normals = self._faces
        return [kwall.block_contacts(np.ascontiguousarray(x, dtype=np.float64), lo, hi, float(cutoff), closed,
                                     bool(self.interior), bool(self.open_faces), corners, normals)]


class _Sphere(Region):
    style = "sphere"
    nargs = 4
    syntax = "xc yc zc radius"

    def __init__(self, rid, interior, values, bounds: _Bounds, where) -> None:
        super().__init__(rid, interior)
        self.center = np.array([bounds.length(values[d], f"{c} centre", d)
                                for d, c in enumerate("xyz")])
        self.radius = bounds.length(values[3], "radius", 0)
        if self.radius < 0.0:
            raise ValueError(f"{where}: expected a radius >= 0, got {values[3]}")

    def _inside(self, x):
        delx = x[:, 0] - self.center[0]
        dely = x[:, 1] - self.center[1]
        delz = x[:, 2] - self.center[2]
        return np.sqrt(delx * delx + dely * dely + delz * delz) <= self.radius

    def _extent(self):
        return self.center - self.radius, self.center + self.radius

    # ---- surface (LAMMPS region_sphere.cpp surface_interior / surface_exterior) ------------------
    has_surface = True

    def _distances(self, x):
        d = x - self.center
        return d, np.sqrt(d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1] + d[:, 2] * d[:, 2])

    def _contact(self, idx, d, r, delta):
        with np.errstate(divide="ignore", invalid="ignore"):
            factor = 1.0 - self.radius / r[idx]
        return [(idx, delta[idx], d[idx] * factor[:, None])]

    def _surface_interior(self, x, cutoff):
        d, r = self._distances(x)
        delta = self.radius - r
        idx = np.flatnonzero((r <= self.radius) & (r != 0.0) & (delta < cutoff))
        return self._contact(idx, d, r, delta)

    def _surface_exterior(self, x, cutoff):
        d, r = self._distances(x)
        delta = r - self.radius
        idx = np.flatnonzero((r >= self.radius) & (delta < cutoff))
        return self._contact(idx, d, r, delta)


class _Cylinder(Region):
    style = "cylinder"
    nargs = 6
    syntax = "axis c1 c2 radius lo hi"

    def __init__(self, rid, interior, values, bounds: _Bounds, where) -> None:
        super().__init__(rid, interior)
        if values[0] not in _AXES:
            raise ValueError(f"{where}: expected axis x, y or z, got {values[0]!r}")
        self.axis = _AXES[values[0]]
        #: the two radial dimensions, in LAMMPS's c1, c2 order
        self.radial = tuple(d for d in range(3) if d != self.axis)
        self.center = np.array([bounds.length(values[1 + n], f"c{1 + n}", d)
                                for n, d in enumerate(self.radial)])
        self.radius = bounds.length(values[3], "radius", self.radial[0])
        if self.radius <= 0.0:
            raise ValueError(f"{where}: expected a positive radius, got {values[3]}")
        self.lo = bounds.bound(values[4], "lo", self.axis, upper=False)
        self.hi = bounds.bound(values[5], "hi", self.axis, upper=True)
        if self.lo > self.hi:
            raise ValueError(f"{where}: expected lo <= hi, got {self.lo:g} > {self.hi:g}")

    def _inside(self, x):
        del1 = x[:, self.radial[0]] - self.center[0]
        del2 = x[:, self.radial[1]] - self.center[1]
        axial = x[:, self.axis]
        return ((np.sqrt(del1 * del1 + del2 * del2) <= self.radius)
                & (axial >= self.lo) & (axial <= self.hi))

    # ---- surface (LAMMPS region_cylinder.cpp surface_interior) ----------------------------------------
    @property
    def has_surface(self):
        """The interior surface of a closed cylinder only: the exterior one (``side out``, or with
        ``open`` faces) is not implemented."""
        return self.interior and not self.open_faces

    def _surface_interior(self, x, cutoff):
        """LAMMPS's contacts of points inside (or on) the cylinder, in its order: the curved face
        (none on the axis), then the lo and hi end faces."""
        a, (d1, d2) = self.axis, self.radial
        del1 = x[:, d1] - self.center[0]
        del2 = x[:, d2] - self.center[1]
        r = np.sqrt(del1 * del1 + del2 * del2)
        axial = x[:, a]
        inside = (r <= self.radius) & (axial >= self.lo) & (axial <= self.hi)
        contacts = []
        delta = self.radius - r
        idx = np.flatnonzero(inside & (delta < cutoff) & (r > 0.0))
        dl = np.zeros((len(idx), 3))
        factor = 1.0 - self.radius / r[idx]
        dl[:, d1] = del1[idx] * factor
        dl[:, d2] = del2[idx] * factor
        contacts.append((idx, delta[idx], dl))
        for delta, sign in ((axial - self.lo, 1.0), (self.hi - axial, -1.0)):
            idx = np.flatnonzero(inside & (delta < cutoff))
            dl = np.zeros((len(idx), 3))
            dl[:, a] = sign * delta[idx]
            contacts.append((idx, delta[idx], dl))
        return contacts

    def _extent(self):
        lo, hi = np.empty(3), np.empty(3)
        lo[self.axis], hi[self.axis] = self.lo, self.hi
        for n, d in enumerate(self.radial):
            lo[d] = self.center[n] - self.radius
            hi[d] = self.center[n] + self.radius
        return lo, hi


_STYLE_CLASSES = {cls.style: cls for cls in (_Block, _Sphere, _Cylinder)}
