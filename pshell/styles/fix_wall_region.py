"""``fix ID group wall/region REGION harmonic|lj93|lj126|lj1043 EPS SIGMA CUTOFF`` (LAMMPS
``fix_wall_region.cpp``).

The region's surface is a wall.  For each owned group atom, each contact of the atom with the
surface closer than CUTOFF (:meth:`pshell.geometry.region.Region.surface`, LAMMPS's
``Region::surface``: the inner faces of a ``side in`` block, its outer surface for ``side out``, and
for a block with ``open`` faces the inner faces that are not open or, for an atom outside, the
nearest point of a closed face; for a sphere the nearest point of the sphere, inside for ``side in``
with no contact at the centre, outside for ``side out``; for a closed ``side in`` cylinder its curved
face, none on the axis, then its lo and hi end faces) at distance r with the vector ``del`` from
the contact point to the
atom adds, with ``dr = CUTOFF - r``,

    f += 2 EPS dr * del / r      energy += EPS dr^2

for ``harmonic`` (SIGMA read and unused, as LAMMPS), and for the other laws f += fwall(r) del / r,
energy += E(r) - E(CUTOFF), with LAMMPS's formulas and its coefficients (``MathSpecial::powint``
powers of SIGMA):

* ``lj93``: fwall = 6/5 eps s^9 / r^10 - 3 eps s^3 / r^4, E = 2/15 eps s^9 / r^9 - eps s^3 / r^3;
* ``lj126``: fwall = (48 eps s^12 / r^12 - 24 eps s^6 / r^6) / r, E = 4 eps ((s/r)^12 - (s/r)^6);
* ``lj1043``: fwall = 2 pi eps (4 s^10 / r^11 - 4 s^4 / r^5 - sqrt(2) s^3 / (r + 0.61 s / sqrt(2))^4),
  E = 2 pi eps (2/5 s^10 / r^10 - s^4 / r^4 - sqrt(2)/3 s^3 / (r + 0.61 s / sqrt(2))^3);

in LAMMPS's contact order (faces xlo, xhi, ylo, yhi, zlo, zhi), so the forces are LAMMPS's bit for
bit.  An atom outside the region (for a
region without open faces), or on its surface (r = 0), stops the run, as LAMMPS's "Particle outside
surface of region used in fix wall/region".  The region is the one named when the run starts (a
region redefined later is used).  Applied at post_force and at the run's set-up.  ``f_ID`` is the
wall energy, ``f_ID[1..3]`` the force on the wall (minus the sum of the added forces), both global
and extensive.  No virial is tallied and the energy is not in thermo ``pe`` (LAMMPS adds them only
with ``fix_modify virial/energy yes``, which pshell does not implement).

pshell computes the surface of block and sphere regions and the interior surface of closed
cylinders only; other regions (a ``side out`` or open cylinder, union, intersect) and the wall
styles morse, colloid and tjatjopoulos are refused by name.
"""

import numpy as np

from ..deck.args import to_float
from ..errors import DeckError, NotImplementedInPshell
from ..kernels import wall_region as kwall
from ..kernels.wall_region import powint
from .base import Fix, register
from .fix_integrate import ALL_BIT

LAMMPS_STYLES = ("colloid", "morse", "tjatjopoulos")
STYLES = ("harmonic", "lj93", "lj126", "lj1043")
MY_2PI = 6.28318530717958647692     # LAMMPS's math_const.h
MY_SQRT2 = 1.41421356237309504880


class _Law:
    """One wall law of fix_wall_region.cpp: its style id, coefficients and energy offset, as
    :func:`pshell.kernels.wall_region.law` reads them."""

    def __init__(self, style, epsilon, sigma, cutoff):
        self.epsilon, self.cutoff = epsilon, cutoff
        self.style_id = {"harmonic": kwall.HARMONIC, "lj93": kwall.LJ93, "lj126": kwall.LJ126,
                         "lj1043": kwall.LJ1043}[style]
        c = np.zeros(7)
        self.offset = 0.0
        if style == "lj93":
            c[:4] = (6.0 / 5.0 * epsilon * powint(sigma, 9), 3.0 * epsilon * powint(sigma, 3),
                     2.0 / 15.0 * epsilon * powint(sigma, 9), epsilon * powint(sigma, 3))
            self.offset = kwall.law(self.style_id, c, cutoff, epsilon, 0.0, cutoff)[1]
        elif style == "lj126":
            c[:4] = (48.0 * epsilon * powint(sigma, 12), 24.0 * epsilon * powint(sigma, 6),
                     4.0 * epsilon * powint(sigma, 12), 4.0 * epsilon * powint(sigma, 6))
            r2inv = 1.0 / (cutoff * cutoff)
            r6inv = r2inv * r2inv * r2inv
            self.offset = r6inv * (c[2] * r6inv - c[3])
        elif style == "lj1043":
            c1 = MY_2PI * 2.0 / 5.0 * epsilon * powint(sigma, 10)
            c2 = MY_2PI * epsilon * powint(sigma, 4)
            c3 = MY_2PI * MY_SQRT2 / 3.0 * epsilon * powint(sigma, 3)
            c4 = 0.61 / MY_SQRT2 * sigma
            c[:] = (c1, c2, c3, c4, c1 * 10.0, c2 * 4.0, c3 * 3.0)
            rinv = 1.0 / cutoff
            r2inv = rinv * rinv
            r4inv = r2inv * r2inv
            self.offset = c1 * r4inv * r4inv * r2inv - c2 * r4inv - c3 * powint(cutoff + c4, -3)
        self.c = c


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
            raise NotImplementedInPshell(f"fix wall/region style {style}", "use harmonic, lj93, lj126 or lj1043")
        if style not in STYLES:
            raise DeckError(f"fix wall/region: unknown wall style '{style}' (expected {', '.join(STYLES)})")
        if len(args) != 5:
            raise DeckError(f"fix wall/region {style}: expected EPS SIGMA CUTOFF, got {len(args) - 2} values")
        epsilon = to_float(args[2], "fix wall/region epsilon")
        sigma = to_float(args[3], "fix wall/region sigma")
        self.cutoff = to_float(args[4], "fix wall/region cutoff")
        if self.cutoff <= 0.0:
            raise DeckError(f"fix wall/region: cutoff must be > 0, got {args[4]}")
        self.law = _Law(style, epsilon, sigma, self.cutoff)
        self._region(sim)
        self.tally = np.zeros(4)     # rank-local: energy, then minus the added force (x, y, z)
        self._all_rows = np.zeros(0, dtype=np.int64)

    def _region(self, sim):
        region = sim.regions.get(self.region_id)
        if region is None:
            raise DeckError(f"fix {self.id} wall/region: region '{self.region_id}' does not exist")
        if not region.has_surface:
            what = region.style if region.style != "cylinder" else "side out or open cylinder"
            raise NotImplementedInPshell(f"fix wall/region with a {what} region",
                                         "pshell computes the surface of block and sphere regions and the "
                                         "interior surface of closed cylinders only")
        return region

    def init(self, sim):
        self.region = self._region(sim)

    def post_force(self, sim):
        p = sim.particles
        n = p.nlocal
        if self.groupbit == ALL_BIT:        # every row: a view, no selection or copy
            if len(self._all_rows) < n:
                self._all_rows = np.arange(p.capacity, dtype=np.int64)
            sel = self._all_rows[:n]
            x = p.x[:n]
        else:
            sel = np.flatnonzero((p.mask[:n] & self.groupbit) != 0)
            x = p.x[sel]
        self.tally[:] = 0.0
        message = None
        region = self.region
        if not region.has_open_face():
            outside = ~region.contains(x)
            if np.any(outside):
                message = self._outside(sim, sel[np.flatnonzero(outside)[0]])
        law = self.law
        for idx, r, dl in region.surface(x, self.cutoff):
            if len(idx) == 0:           # a face nobody is near (most faces, most steps)
                continue
            bad = kwall.apply_law(sel, idx, r, dl, p.f, law.style_id, law.c, law.cutoff, law.epsilon, law.offset,
                                  self.tally)
            if message is None and bad >= 0:
                message = self._outside(sim, sel[idx[bad]])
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
