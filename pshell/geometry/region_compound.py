"""Compound regions: ``region ID union N ID1 ... IDN`` and ``region ID intersect N ID1 ... IDN``.

As LAMMPS's ``region_union.cpp`` and ``region_intersect.cpp``: a point is inside a union when it
matches (respects the ``side`` of) at least one sub-region, and inside an intersection when it
matches all of them; the compound's own ``side out`` then inverts that.  The extent used to limit
``create_atoms`` is, for ``side in``, the box around all sub-regions for a union (only when every
sub-region has one) and the overlap of the sub-regions that have one for an intersection.  The
sub-regions are held by reference as they were when the compound was defined.  Positions in box
units; nothing here communicates.
"""

from __future__ import annotations

import numpy as np

from .region import Region


def _count(text: str, where: str) -> int:
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not value.is_integer() or value < 2:
        raise ValueError(f"{where}: expected the number of sub-regions (an integer >= 2), got {text!r}")
    return int(value)


class CompoundRegion(Region):
    """Union or intersection of earlier regions (``subs``: the Region objects)."""

    def __init__(self, rid: str, interior: bool, subs: list[Region]) -> None:
        super().__init__(rid, interior)
        self.subs = subs

    @classmethod
    def from_args(cls, rid: str, args: list[str], regions: dict) -> "CompoundRegion":
        """Build from the words after ``region ID``: ``union|intersect N ID1 .. IDN`` then the
        keywords ``side in|out`` and ``units box|lattice`` (accepted as LAMMPS does; it has no
        effect here because each sub-region has its own units).  ``regions`` maps the IDs defined so
        far to Region objects.  Raises ValueError with a one-line message on bad input."""
        style = args[0]
        where = f"region {rid} {style}"
        if len(args) < 2:
            raise ValueError(f"{where}: expected N and N region IDs")
        n = _count(args[1], where)
        if len(args) < 2 + n:
            raise ValueError(f"{where}: expected {n} region IDs, got {len(args) - 2}")
        subs = []
        for sid in args[2:2 + n]:
            if sid not in regions:
                raise ValueError(f"{where}: region {sid!r} does not exist")
            subs.append(regions[sid])
        interior = True
        keywords = args[2 + n:]
        for iarg in range(0, len(keywords), 2):
            word = keywords[iarg]
            value = keywords[iarg + 1] if iarg + 1 < len(keywords) else None
            if word == "side" and value in ("in", "out"):
                interior = value == "in"
            elif word == "units" and value in ("box", "lattice"):
                pass
            elif word in ("side", "units"):
                raise ValueError(f"{where}: keyword {word!r} expects "
                                 f"{'in or out' if word == 'side' else 'box or lattice'}, got {value!r}")
            elif word in ("move", "rotate", "open"):
                raise ValueError(f"{where}: keyword {word!r} is not allowed for a {style} region")
            else:
                raise ValueError(f"{where}: expected keyword 'side' or 'units', got {word!r}")
        return _COMPOUND[style](rid, interior, subs)

    def has_open_face(self) -> bool:
        return any(sub.has_open_face() for sub in self.subs)

    def _matches(self, x: np.ndarray) -> np.ndarray:
        """(nsub, n) bool: which sub-regions each point matches (each with its own side)."""
        return np.array([sub.contains(x) for sub in self.subs]).reshape(len(self.subs), len(x))


class _Union(CompoundRegion):
    style = "union"

    def _inside(self, x):
        return np.any(self._matches(x), axis=0)

    def _extent(self):
        boxes = [sub.bbox() for sub in self.subs]
        if any(b is None for b in boxes):
            return np.full(3, -np.inf), np.full(3, np.inf)
        return (np.min([b[0] for b in boxes], axis=0), np.max([b[1] for b in boxes], axis=0))


class _Intersect(CompoundRegion):
    style = "intersect"

    def _inside(self, x):
        return np.all(self._matches(x), axis=0)

    def _extent(self):
        boxes = [b for b in (sub.bbox() for sub in self.subs) if b is not None]
        if not boxes:
            return np.full(3, -np.inf), np.full(3, np.inf)
        return (np.max([b[0] for b in boxes], axis=0), np.min([b[1] for b in boxes], axis=0))


_COMPOUND = {"union": _Union, "intersect": _Intersect}
