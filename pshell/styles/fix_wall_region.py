"""``fix ID group wall/region REGION harmonic EPS SIGMA CUTOFF`` (LAMMPS ``fix_wall_region.cpp``).

The region's surface is a wall.  For each owned group atom, each contact of the atom with the
surface closer than CUTOFF (:meth:`pshell.geometry.region.Region.surface`, LAMMPS's
``Region::surface``: the inner faces of a ``side in`` block, its outer surface for ``side out``, and
for a block with ``open`` faces the inner faces that are not open or, for an atom outside, the
nearest point of a closed face; for a sphere the nearest point of the sphere, inside for ``side in``
with no contact at the centre, outside for ``side out``) at distance r with the vector ``del`` from
the contact point to the
atom adds, with ``dr = CUTOFF - r``,

    f += 2 EPS dr * del / r      energy += EPS dr^2

in LAMMPS's contact order (faces xlo, xhi, ylo, yhi, zlo, zhi), so the forces are LAMMPS's bit for
bit.  SIGMA is read and unused, as in LAMMPS's harmonic wall.  An atom outside the region (for a
region without open faces), or on its surface (r = 0), stops the run, as LAMMPS's "Particle outside
surface of region used in fix wall/region".  The region is the one named when the run starts (a
region redefined later is used).  Applied at post_force and at the run's set-up.  ``f_ID`` is the
wall energy, ``f_ID[1..3]`` the force on the wall (minus the sum of the added forces), both global
and extensive.  No virial is tallied and the energy is not in thermo ``pe`` (LAMMPS adds them only
with ``fix_modify virial/energy yes``, which pshell does not implement).

pshell computes the surface of block and sphere regions only; other region styles (cylinder,
union, intersect) and the wall styles lj93, lj126, lj1043, morse, colloid and tjatjopoulos are refused by
name.
"""

import numpy as np

from ..deck.args import to_float
from ..errors import DeckError, NotImplementedInPshell
from .base import Fix, register

LAMMPS_STYLES = ("lj93", "lj126", "lj1043", "colloid", "morse", "tjatjopoulos")


@register("fix", "wall/region")
class FixWallRegion(Fix):
    """See the module docstring."""

    changes_forces = True

    def __init__(self, sim, fid, group, args):
        super().__init__(sim, fid, group, args)
        if len(args) < 2:
            raise DeckError("fix wall/region: expected REGION harmonic EPS SIGMA CUTOFF")
        self.region_id, style = args[0], args[1]
        if self.region_id not in sim.regions:
            raise DeckError(f"fix wall/region: region '{self.region_id}' does not exist")
        if style in LAMMPS_STYLES:
            raise NotImplementedInPshell(f"fix wall/region style {style}", "use harmonic")
        if style != "harmonic":
            raise DeckError(f"fix wall/region: unknown wall style '{style}' (expected harmonic)")
        if len(args) != 5:
            raise DeckError(f"fix wall/region harmonic: expected EPS SIGMA CUTOFF, got {len(args) - 2} values")
        self.epsilon = to_float(args[2], "fix wall/region epsilon")
        to_float(args[3], "fix wall/region sigma")
        self.cutoff = to_float(args[4], "fix wall/region cutoff")
        if self.cutoff <= 0.0:
            raise DeckError(f"fix wall/region: cutoff must be > 0, got {args[4]}")
        self._region(sim)
        self.tally = np.zeros(4)     # rank-local: energy, then minus the added force (x, y, z)

    def _region(self, sim):
        region = sim.regions.get(self.region_id)
        if region is None:
            raise DeckError(f"fix {self.id} wall/region: region '{self.region_id}' does not exist")
        if not region.has_surface:
            raise NotImplementedInPshell(f"fix wall/region with a {region.style} region",
                                         "pshell computes the surface of block and sphere regions only")
        return region

    def init(self, sim):
        self.region = self._region(sim)

    def post_force(self, sim):
        p = sim.particles
        n = p.nlocal
        sel = np.flatnonzero((p.mask[:n] & self.groupbit) != 0)
        x = p.x[sel]
        self.tally[:] = 0.0
        message = None
        region = self.region
        if not region.has_open_face():
            outside = ~region.contains(x)
            if np.any(outside):
                message = self._outside(sim, sel[np.flatnonzero(outside)[0]])
        f = p.f
        for idx, r, dl in region.surface(x, self.cutoff):
            on = r <= 0.0
            if message is None and np.any(on):
                message = self._outside(sim, sel[idx[np.flatnonzero(on)[0]]])
            act = ~on
            rows, r, dl = sel[idx[act]], r[act], dl[act]
            dr = self.cutoff - r
            fwall = 2.0 * self.epsilon * dr
            rinv = 1.0 / r
            for d in range(3):
                fd = fwall * dl[:, d] * rinv
                f[rows, d] += fd
                self.tally[1 + d] -= float(np.sum(fd))
            self.tally[0] += float(np.sum(self.epsilon * dr * dr))
        if message is not None and sim.local_error is None:
            sim.local_error = message   # raised on every rank with the step's flags: no extra collective

    def _outside(self, sim, i):
        return (f"fix {self.id} wall/region: particle {int(sim.particles.tag[i])} is outside or on the surface "
                f"of region {self.region_id} at step {sim.step}")

    def extensive_value(self, sim, index):
        """The energy and the wall force are extensive (thermo divides them by N under ``thermo_modify norm yes``)."""
        return True

    def value(self, sim, index):
        total = sim.par.sum(self.tally)
        if index is None:
            return float(total[0])
        if not 1 <= index <= 3:
            raise DeckError(f"f_{self.id}[{index}]: fix wall/region has the values 1..3 (force on the wall)")
        return float(total[index])
