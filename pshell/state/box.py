"""The orthogonal simulation box: bounds, boundary conditions, minimum image.

Identical on all ranks.  Lengths in the deck's length unit.  Boundary codes per side follow LAMMPS:
``p`` periodic, ``f`` fixed (a particle leaving is an error), ``s`` shrink-wrapped, ``m``
shrink-wrapped but never smaller than the initial bound.
"""

import numpy as np

from ..errors import DeckError

BOUNDARY_CODES = ("p", "f", "s", "m")


class Box:
    """Box bounds ``lo``/``hi`` (3,), per-dimension side codes and the problem dimension (2 or 3)."""

    def __init__(self, lo, hi, boundary, dimension):
        self.lo = np.array(lo, dtype=np.float64)
        self.hi = np.array(hi, dtype=np.float64)
        self.boundary = [tuple(b) for b in boundary]  # [(lower, upper)] per dimension
        self.dimension = dimension
        self.periodic = np.array([b[0] == "p" for b in self.boundary])
        self.initial_lo = self.lo.copy()
        self.initial_hi = self.hi.copy()
        if np.any(self.hi <= self.lo):
            raise DeckError(f"box bounds must have lo < hi, got lo={self.lo.tolist()} hi={self.hi.tolist()}")

    @staticmethod
    def parse_boundary(args):
        """``boundary`` arguments (3 words such as ``p p f`` or ``fs``) -> list of (lower, upper)."""
        if len(args) != 3:
            raise DeckError(f"boundary: expected 3 words (x y z), got {len(args)}")
        out = []
        for given in args:
            word = given * 2 if len(given) == 1 else given
            if len(word) != 2 or any(c not in BOUNDARY_CODES for c in word):
                raise DeckError(f"boundary: expected p, f, s or m (or a pair such as 'fs'), got '{given}'")
            if ("p" in word) and word != "pp":
                raise DeckError(f"boundary: a periodic dimension must be periodic on both sides, got '{word}'")
            out.append((word[0], word[1]))
        return out

    @property
    def prd(self):
        """Box lengths (3,)."""
        return self.hi - self.lo

    @property
    def volume(self):
        """Volume in 3D, area in 2D."""
        p = self.prd
        return float(p[0] * p[1] * (p[2] if self.dimension == 3 else 1.0))

    def shrink_wrapped(self):
        """True if any side is shrink-wrapped (the box follows the particles at each rebuild)."""
        return any(c in "sm" for side in self.boundary for c in side)

    def minimum_image(self, d):
        """Minimum-image displacement(s) ``d`` (..., 3) in place-free numpy form."""
        d = np.array(d, dtype=np.float64, copy=True)
        for k in range(3):
            if self.periodic[k]:
                L = self.prd[k]
                d[..., k] -= L * np.round(d[..., k] / L)
        return d

    def state(self):
        """Plain-data description for restarts."""
        return {"lo": self.lo.tolist(), "hi": self.hi.tolist(), "boundary": ["".join(b) for b in self.boundary],
                "dimension": self.dimension, "initial_lo": self.initial_lo.tolist(),
                "initial_hi": self.initial_hi.tolist()}

    @classmethod
    def from_state(cls, s):
        box = cls(s["lo"], s["hi"], [tuple(b) for b in s["boundary"]], int(s["dimension"]))
        box.initial_lo = np.array(s["initial_lo"], dtype=np.float64)
        box.initial_hi = np.array(s["initial_hi"], dtype=np.float64)
        return box
