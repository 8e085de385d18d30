"""Pair styles: ``zero`` and ``lj/cut``."""

import numpy as np

from ..deck.args import bounds, need, positive, to_float
from ..errors import DeckError
from ..kernels import pair as kpair
from .base import register


class Pair:
    """A pair style: global settings from ``pair_style``, coefficients from ``pair_coeff``."""

    def __init__(self, sim, args):
        self.args = list(args)
        self.coeffs = {}

    def cutoff(self):
        """Largest pair cutoff (length)."""
        raise NotImplementedError

    def init(self, sim):
        pass

    def compute(self, sim):
        pass

    def conserves_momentum(self):
        """Whether the style's forces on the two atoms of every pair are equal and opposite (``--check``
        tests Newton's third law only for such styles)."""
        return True

    def ghost_forces(self):
        """Whether :meth:`compute` may leave force contributions in ghost rows for the reverse pass to
        sum onto their owners (True unless the style says otherwise: a style whose owned rows are
        complete without the reverse pass returns False; the partial sums it may leave in ghost
        rows are then read by nothing)."""
        return True

    def same_settings(self, other):
        return type(self) is type(other) and self.args == other.args

    def state(self):
        return {"style": self.style, "args": self.args, "coeffs": {f"{i} {j}": v for (i, j), v in self.coeffs.items()}}

    def load_coeffs(self, coeffs):
        self.coeffs = {tuple(int(t) for t in k.split()): list(v) for k, v in coeffs.items()}


@register("pair", "zero")
class PairZero(Pair):
    """``pair_style zero CUT [nocoeff]``: no forces, but a neighbour cutoff (length)."""

    def __init__(self, sim, args):
        super().__init__(sim, args)
        need(args, 1, "pair_style zero CUTOFF [nocoeff]")
        self.cut = positive(to_float(args[0], "pair cutoff"), "pair cutoff")
        self.nocoeff = "nocoeff" in args[1:]
        extra = [a for a in args[1:] if a != "nocoeff"]
        if extra:
            raise DeckError(f"pair_style zero: unexpected '{extra[0]}' (expected nocoeff)")

    def coeff(self, sim, args):
        need(args, 2, "pair_coeff I J [cutoff]")
        ilo, ihi = bounds(args[0], sim.ntypes, "atom type")
        jlo, jhi = bounds(args[1], sim.ntypes, "atom type")
        if len(args) > 3 and not self.nocoeff:
            raise DeckError("pair_coeff for pair zero: expected I J [cutoff]")
        for i in range(ilo, ihi + 1):
            for j in range(max(i, jlo), jhi + 1):
                self.coeffs[(i, j)] = list(args[2:3]) if not self.nocoeff else []

    def cutoff(self):
        cut = self.cut
        for v in self.coeffs.values():
            if v:
                cut = max(cut, float(v[0]))
        return cut

    def ghost_forces(self):
        return False


@register("pair", "lj/cut")
class PairLJCut(Pair):
    """``pair_style lj/cut CUT``; ``pair_coeff I J epsilon sigma [cut]`` (energy, length).

    Unset I != J pairs mix geometrically (LAMMPS default): eps = sqrt(eps_i eps_j),
    sigma = sqrt(sigma_i sigma_j), cut = sqrt(cut_i cut_j).  Energies are not shifted.
    """

    def __init__(self, sim, args):
        super().__init__(sim, args)
        if len(args) != 1:
            raise DeckError("pair_style lj/cut: expected one global cutoff")
        self.cut = positive(to_float(args[0], "pair cutoff"), "pair cutoff")

    def coeff(self, sim, args):
        if len(args) not in (4, 5):
            raise DeckError(f"pair_coeff for lj/cut: expected I J epsilon sigma [cutoff], got {len(args)} values")
        ilo, ihi = bounds(args[0], sim.ntypes, "atom type")
        jlo, jhi = bounds(args[1], sim.ntypes, "atom type")
        eps = positive(to_float(args[2], "epsilon"), "epsilon", allow_zero=True)
        sig = positive(to_float(args[3], "sigma"), "sigma")
        cut = positive(to_float(args[4], "cutoff"), "cutoff") if len(args) == 5 else self.cut
        for i in range(ilo, ihi + 1):
            for j in range(max(i, jlo), jhi + 1):
                self.coeffs[(i, j)] = [eps, sig, cut]

    def cutoff(self):
        return max([self.cut] + [v[2] for v in self.coeffs.values()])

    def init(self, sim):
        nt = sim.ntypes
        table = {}
        for i in range(1, nt + 1):
            for j in range(i, nt + 1):
                if (i, j) in self.coeffs:
                    table[(i, j)] = self.coeffs[(i, j)]
                elif (i, i) in self.coeffs and (j, j) in self.coeffs:
                    a, b = self.coeffs[(i, i)], self.coeffs[(j, j)]
                    table[(i, j)] = [np.sqrt(a[0] * b[0]), np.sqrt(a[1] * b[1]), np.sqrt(a[2] * b[2])]
                else:
                    raise DeckError(f"pair lj/cut: no pair_coeff for types {i} {j}")
        n1 = nt + 1
        self.tables = [np.zeros(n1 * n1) for _ in range(6)]
        cutsq, lj1, lj2, lj3, lj4, offset = self.tables
        for (i, j), (eps, sig, cut) in table.items():
            for a, b in ((i, j), (j, i)):
                k = a * n1 + b
                cutsq[k] = cut * cut
                lj1[k] = 48.0 * eps * sig ** 12
                lj2[k] = 24.0 * eps * sig ** 6
                lj3[k] = 4.0 * eps * sig ** 12
                lj4[k] = 4.0 * eps * sig ** 6

    def compute(self, sim):
        p = sim.particles
        start, nbr = sim.neighbor_pairs()
        cutsq, lj1, lj2, lj3, lj4, offset = self.tables
        kpair.lj_cut(p.x, p.f, p.type, p.nlocal, start, nbr, sim.ntypes, cutsq, lj1, lj2, lj3, lj4, offset,
                     sim.tally)
