"""``pair_style bpm/spring [anharmonic yes|no]``: LAMMPS's repulsive contact spring of bonded particle
models (BPM package), :func:`pshell.kernels.bpm.bpm_spring_pairs`.

``pair_coeff I J k rc gamma [ka]`` (``ka`` only with ``anharmonic yes``): two particles closer than
``rc`` (length) push apart with ``F = k (rc - r) [+ ka (rc - r)^3] - gamma (rhat . dv) (1 - (r/rc)^8)``
(k force/length, ka force/length^3, gamma force/velocity); energy ``k (rc - r)^2 / 2 [+ ka (rc -
r)^4 / 4]`` (the damping has none).  Unset I != J pairs mix as LAMMPS's default geometric rule:
``rc = sqrt(rc_i rc_j)``, ``k`` and ``gamma`` geometric means; with ``anharmonic yes`` every pair
needs its own ``pair_coeff`` (LAMMPS does not mix ``ka`` and leaves it unset).  Pairs bonded by a
bond type that enters special lists (every bond style but rheo/shell) are weighted by the 1-2
``special_bonds lj`` weight (decision P14; bpm/spring bonds require it to be 0, so bonded pairs feel
no contact force), through :class:`pshell.kernels.special.SpecialWeights`; a broken bond's pair
interacts again from the next force call on, as in LAMMPS's ``fix update/special/bonds``.  Needs
ghost velocities (comm_modify vel yes), as LAMMPS.
"""

import numpy as np

from ..deck.args import bounds, to_float, yes_no
from ..errors import DeckError
from .base import register
from .pair import Pair

_EMPTY = np.zeros(0)


@register("pair", "bpm/spring")
class PairBpmSpring(Pair):
    """Coefficients per type pair; tables built at run set-up (rank-local kernel, ghost forces folded
    by the reverse exchange that follows every force call)."""

    def __init__(self, sim, args):
        super().__init__(sim, args)
        self.anharmonic = False
        i = 0
        while i < len(args):
            if args[i] != "anharmonic":
                raise DeckError(f"pair_style bpm/spring: unknown keyword '{args[i]}' (expected anharmonic)")
            if i + 1 >= len(args):
                raise DeckError("pair_style bpm/spring: anharmonic expects yes or no")
            self.anharmonic = yes_no(args[i + 1], "pair_style bpm/spring anharmonic")
            i += 2

    def coeff(self, sim, args):
        want = 6 if self.anharmonic else 5
        if len(args) != want:
            form = "I J k rc gamma ka (anharmonic yes)" if self.anharmonic else "I J k rc gamma"
            raise DeckError(f"pair_coeff for bpm/spring: expected {form}, got {len(args)} values")
        ilo, ihi = bounds(args[0], sim.ntypes, "atom type")
        jlo, jhi = bounds(args[1], sim.ntypes, "atom type")
        k = to_float(args[2], "k")
        cut = to_float(args[3], "rc")
        gamma = to_float(args[4], "gamma")
        ka = to_float(args[5], "ka") if self.anharmonic else 0.0
        if not cut > 0:
            raise DeckError(f"pair_coeff for bpm/spring: rc must be > 0, got {cut:g}")
        for i in range(ilo, ihi + 1):
            for j in range(max(i, jlo), jhi + 1):
                self.coeffs[(i, j)] = [k, cut, gamma, ka]

    def _table(self, ntypes):
        """{(i, j): [k, rc, gamma, ka]} for every type pair i <= j, mixed where unset."""
        table = {}
        for i in range(1, ntypes + 1):
            for j in range(i, ntypes + 1):
                if (i, j) in self.coeffs:
                    table[(i, j)] = self.coeffs[(i, j)]
                elif (i, i) in self.coeffs and (j, j) in self.coeffs and not self.anharmonic:
                    a, b = self.coeffs[(i, i)], self.coeffs[(j, j)]
                    table[(i, j)] = [np.sqrt(a[0] * b[0]), np.sqrt(a[1] * b[1]), np.sqrt(a[2] * b[2]), 0.0]
                else:
                    why = " (anharmonic yes does not mix ka)" if self.anharmonic else ""
                    raise DeckError(f"pair bpm/spring: no pair_coeff for types {i} {j}{why}")
        return table

    def cutoff(self):
        nt = max((max(i, j) for i, j in self.coeffs), default=0)
        return max([v[1] for v in self._table(nt).values()], default=0.0) if nt else 0.0

    def init(self, sim):
        if not sim.comm_vel:
            raise DeckError("pair bpm/spring needs ghost velocities: use comm_modify vel yes")
        from ..kernels import bpm as kbpm, special     # compiled only by scenes with a bpm style
        self._kbpm = kbpm
        types = special.special_bond_types(sim)
        if sim.special is None and types.any() and sim.special_lj[0] != 1.0:
            sim.special = special.SpecialWeights(types, sim.special_lj[0])
        n1 = sim.ntypes + 1
        self.tables = [np.zeros(n1 * n1) for _ in range(5)]
        k, ka, cut, cutsq, gamma = self.tables
        for (i, j), (kk, rc, g, a) in self._table(sim.ntypes).items():
            for m in (i * n1 + j, j * n1 + i):
                k[m], ka[m], cut[m], cutsq[m], gamma[m] = kk, a, rc, rc * rc, g

    def compute(self, sim):
        kbpm = self._kbpm
        p = sim.particles
        start, nbr = sim.neighbor_pairs()
        w, use = _EMPTY, 0
        if sim.special is not None:
            sim.special.sync(sim)
            w, use = sim.special.half, 1
        k, ka, cut, cutsq, gamma = self.tables
        kbpm.bpm_spring_pairs(p.x, p.v, p.f, p.type, p.nlocal, start, nbr, w, use, sim.ntypes, k, ka, cut, cutsq,
                              gamma, sim.tally)
