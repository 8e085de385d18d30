"""``pair_style rheo/solid``; ``pair_coeff I J k sigma gamma``: the contact force between solid RHEO
particles (RHEO_SPEC 3.8, :mod:`pshell.kernels.sph.pair_rheo_solid`).

Only pairs of two SOLID atoms closer than sigma (length) interact: ``f = k (sigma - r) - gamma (dx.dv)
(1 - (r^2/sigma^2)^4)/r`` along dx (k force/length, gamma mass/time).  Unset I != J pairs mix: k and
gamma geometrically, sigma arithmetically.  No energy.  ``single()`` equals the force kernel (P6).
Pairs bonded by a bond of a type that enters special lists (any bond style but rheo/shell) are
weighted by the 1-2 ``special_bonds lj`` weight (decision P14; with bpm/spring bonds it is 0, so they
are skipped), through the per-entry weights of :class:`pshell.kernels.special.SpecialWeights`: a
broken bond's pair interacts again from the next force call on, as in LAMMPS.  A scene without such
bonds, or with a 1-2 weight of 1, builds no weights.
"""

import numpy as np

from ..deck.args import bounds, positive, to_float
from ..errors import DeckError
from .base import register
from .pair import Pair
from .pair_rheo import GhostRows

_EMPTY = np.zeros(0)


@register("pair", "rheo/solid")
class PairRheoSolid(Pair):
    """Solid-solid contacts of RHEO particles (rank-local; owned sums complete)."""

    def __init__(self, sim, args):
        super().__init__(sim, args)
        if args:
            raise DeckError("pair_style rheo/solid takes no arguments")

    def coeff(self, sim, args):
        if len(args) != 5:
            raise DeckError(f"pair_coeff for rheo/solid: expected I J k sigma gamma, got {len(args)} values")
        ilo, ihi = bounds(args[0], sim.ntypes, "atom type")
        jlo, jhi = bounds(args[1], sim.ntypes, "atom type")
        k = positive(to_float(args[2], "k"), "k", allow_zero=True)
        sigma = positive(to_float(args[3], "sigma"), "sigma")
        gamma = positive(to_float(args[4], "gamma"), "gamma", allow_zero=True)
        for i in range(ilo, ihi + 1):
            for j in range(max(i, jlo), jhi + 1):
                self.coeffs[(i, j)] = [k, sigma, gamma]

    def cutoff(self):
        nt = max((max(i, j) for i, j in self.coeffs), default=0)
        cut = 0.0
        for i in range(1, nt + 1):
            for j in range(i, nt + 1):
                if (i, j) in self.coeffs:
                    cut = max(cut, self.coeffs[(i, j)][1])
                elif (i, i) in self.coeffs and (j, j) in self.coeffs:
                    cut = max(cut, 0.5 * (self.coeffs[(i, i)][1] + self.coeffs[(j, j)][1]))
        return cut

    def init(self, sim):
        from ..kernels.sph import pair_rheo_solid as ksolid
        if not sim.particles.has("status"):
            raise DeckError("pair rheo/solid needs atom_style rheo, rheo/thermal or a hybrid with one of them")
        if not sim.comm_vel:
            raise DeckError("pair rheo/solid needs ghost velocities: use comm_modify vel yes")
        from ..kernels import special
        types = special.special_bond_types(sim)
        if types.any() and sim.special_lj[0] != 1.0:
            sim.special = special.SpecialWeights(types, sim.special_lj[0])
        try:
            self.tables = ksolid.tables({k: tuple(v) for k, v in self.coeffs.items()}, sim.ntypes)
        except KeyError as e:
            i, j = e.args[0]
            raise DeckError(f"pair rheo/solid: no pair_coeff for types {i} {j}") from None
        self._vir = np.zeros(6)
        self._ksolid = ksolid
        self._near_key = None
        self._near_sel = None

    def _near(self, sim):
        """The entries of both lists closer than the largest sigma plus the skin, made at the first force
        call after each neighbour build, where x is the build's
        (:func:`pshell.kernels.sph.pair_rheo_solid.near_entries`), or None where the rebuild rule does
        not keep every atom within half the skin of its build position (``neigh_modify`` with
        ``check no``, ``once``, ``every`` above 1 or a ``delay``): then every entry is visited.  With
        the lists at cutoff + skin and sigma below the cutoff (the oxidation and balloon decks: sigma 1,
        h 3) most entries are beyond sigma."""
        s = sim.neighbor
        if not s.check or s.once or s.every != 1 or s.delay != 0:
            return None
        p = sim.particles
        key = (sim.nbuilds, p.nlocal, p.nall)
        if key != self._near_key:
            start, nbr = sim.neighbor_pairs()
            start2, nbr2 = sim.ghost_pairs()
            # a margin far above the rounding of the distances and of the displacement check
            reach = (self.cutoff() + s.skin) * (1.0 + 1e-9)
            a = self._ksolid.near_entries(x=p.x, nlocal=p.nlocal, start=start, nbr=nbr, reach=reach)
            b = self._ksolid.near_entries(x=p.x, nlocal=p.nlocal, start=start2, nbr=nbr2, reach=reach)
            self._near_sel = (a[0], a[1], b[0], b[1])
            self._near_key = key
        return self._near_sel

    def compute(self, sim):
        ksolid = self._ksolid
        p = sim.particles
        start, nbr = sim.neighbor_pairs()
        start2, nbr2 = sim.ghost_pairs()
        k, cutsq, cut, gamma = self.tables
        vir = self._vir
        vir[:] = 0.0
        w, w2 = _EMPTY, _EMPTY
        if sim.special is not None:
            sim.special.sync(sim)
            w, w2 = sim.special.half, sim.special.complement
        keep = GhostRows(sim, ("f",))
        ksolid.compute(x=p.x, v=p.v, atype=p.type, status=p.status, nlocal=p.nlocal, start=start, nbr=nbr,
                       start2=start2, nbr2=nbr2, special_lj=w, special_lj2=w2, ntypes=sim.ntypes, k=k,
                       cutsq=cutsq, cut=cut, gamma=gamma, f=p.f, virial=vir if sim.virial_wanted else None,
                       near=self._near(sim))
        keep.restore()
        sim.tally_pair_virial(vir)
