"""The RHEO fixes pshell needs for shell bonds: ``rheo`` (integration and surface detection),
``rheo/viscosity`` and ``rheo/pressure`` (accepted, no effect), ``rheo/oxidation`` (bond creation).

``fix ID group rheo h kernel zmin [surface/detection coordination Zsurf Zsplash]``: ``h`` is the kernel
cutoff (length); the group is integrated exactly like ``fix nve``; with surface detection, every step
(phase 4) each particle of the group is classified (see :mod:`pshell.kernels.surface`).  Keywords that
need the SPH solver are refused by name.

``fix ID group rheo/oxidation cut btype rsurf``: every step (phase 2) pending bonds of type ``btype``
are created between group members closer than ``cut`` (length, ``0 < cut <= h``), not both solid, whose
fluid ends have ``rsurface <= rsurf`` (``0 < rsurf < h``), unless they already share a bond of that type.
Distances use the minimum image, so bonds form across periodic boundaries.
"""

import numpy as np

from ..deck.args import to_float, to_int
from ..errors import DeckError, NotImplementedInPshell
from ..kernels import shell as kshell
from ..kernels import surface as ksurf
from ..state.fields import RHEO_SURFACE, has_rheo
from ..state.bonds import BOND_DTYPE
from .base import Fix, register
from .fix_integrate import VerletFix

KERNELS = ("quintic", "wendland/c4", "RK0", "RK1", "RK2")
SURFACE_FIELDS = ("status", "rsurface")      # what surface detection sends to the ghosts
SPH_KEYWORDS = ("thermal", "shift", "rho/sum", "self/mass", "density", "speed/sound", "interface/reconstruct",
                "surface/detection divergence")


@register("fix", "rheo")
class FixRheo(VerletFix):
    """``fix rheo``: Verlet integration of its group plus optional coordination surface detection."""

    def __init__(self, sim, fid, group, args):
        super().__init__(sim, fid, group, args)
        if len(args) < 3:
            raise DeckError("fix rheo: expected h kernel zmin [surface/detection coordination Zsurf Zsplash]")
        self.h = to_float(args[0], "kernel cutoff h")
        if not self.h > 0:
            raise DeckError(f"fix rheo: kernel cutoff h must be > 0, got {self.h:g}")
        if args[1] not in KERNELS:
            raise DeckError(f"fix rheo: expected a kernel ({', '.join(KERNELS)}), got '{args[1]}'")
        self.zmin = to_int(args[2], "zmin")
        self.detect = False
        i = 3
        while i < len(args):
            kw = args[i]
            if kw == "surface/detection":
                if i + 1 < len(args) and args[i + 1] == "divergence":
                    raise NotImplementedInPshell("fix rheo surface/detection divergence",
                                                 "pshell implements coordination")
                if i + 3 >= len(args) or args[i + 1] != "coordination":
                    raise DeckError("fix rheo: expected surface/detection coordination Zsurf Zsplash")
                self.zsurf = to_int(args[i + 2], "Zsurf")
                self.zsplash = to_int(args[i + 3], "Zsplash")
                if self.zsurf < 0 or self.zsplash < 0:
                    raise DeckError("fix rheo: Zsurf and Zsplash must be >= 0")
                self.detect = True
                i += 4
            elif kw in SPH_KEYWORDS:
                raise NotImplementedInPshell(f"fix rheo {kw}", "pshell has no SPH solver; it keeps the "
                                             "integration and surface detection that shell bonds need")
            else:
                raise DeckError(f"fix rheo: unknown keyword '{kw}'")
        if not has_rheo(sim.atom_style):
            raise DeckError("fix rheo needs atom_style rheo, rheo/thermal or a hybrid with one of them")
        for field in RHEO_SURFACE:
            sim.particles.add_field(field)
        self._coord = None

    def neighbor_cutoff(self):
        return self.h if self.detect else 0.0

    def pre_force(self, sim):
        """Phase 4: classify the surface from current positions (point-to-point with the neighbour
        ranks; no collective)."""
        if not self.detect:
            return
        p, ex = sim.particles, sim.exchange
        start, nbr = sim.neighbor_pairs()
        start2, nbr2 = sim.ghost_pairs()
        ksurf.coordination(p.x, p.nlocal, p.nall, start, nbr, start2, nbr2, self.h, p.coord)
        nopen = ksurf.classify(p.coord, p.mask, self.groupbit, p.nlocal, self.zsurf, self.zsplash,
                               self.h, p.status, p.rsurface)
        plan = ex.forward_changing(SURFACE_FIELDS, may_change=nopen > 0)
        if nopen and ksurf.count_with_bits(p.status, p.nall, ksurf.SURFACE):
            ksurf.surface_distance(p.x, p.nlocal, start, nbr, start2, nbr2, self.h, p.status, p.rsurface)
        # only ranks with bulk fluid can have changed rows: their ghosts are refreshed, without a collective
        ex.refresh(SURFACE_FIELDS, plan)


class _Inert(Fix):
    """A RHEO fix accepted for compatibility: it has no effect without an SPH pair style."""

    def __init__(self, sim, fid, group, args):
        super().__init__(sim, fid, group, args)
        sim.warn_once(f"inert {self.style}", f"fix {self.style} has no effect in pshell "
                      f"(it needs an SPH pair style, which pshell does not have)")


@register("fix", "rheo/viscosity")
class FixRheoViscosity(_Inert):
    pass


@register("fix", "rheo/pressure")
class FixRheoPressure(_Inert):
    pass


@register("fix", "rheo/oxidation")
class FixRheoOxidation(Fix):
    """``fix rheo/oxidation cut btype rsurf``: creates pending shell bonds in phase 2."""

    def __init__(self, sim, fid, group, args):
        super().__init__(sim, fid, group, args)
        if len(args) != 3:
            raise DeckError(f"fix rheo/oxidation: expected cut btype rsurf, got {len(args)} values")
        self.cut = to_float(args[0], "cut")
        if not self.cut > 0:
            raise DeckError(f"fix rheo/oxidation: cut must be > 0, got {self.cut:g}")
        self.btype = to_int(args[1], "bond type")
        if not 1 <= self.btype <= sim.nbondtypes:
            raise DeckError(f"fix rheo/oxidation: bond type {self.btype} is out of range 1..{sim.nbondtypes}")
        self.rsurf = to_float(args[2], "rsurf")
        if not self.rsurf > 0:
            raise DeckError(f"fix rheo/oxidation: rsurf must be > 0, got {self.rsurf:g}")
        self._a = np.zeros(256, dtype=np.int64)
        self._b = np.zeros(256, dtype=np.int64)
        self.created = 0
        self.rheo = None
        self._members_at_build = -1
        self._has_members = True

    def init(self, sim):
        fixes = sim.fix_by_style("rheo")
        rheo = fixes[0] if fixes else None
        if rheo is None:
            raise DeckError(f"fix {self.id} rheo/oxidation needs a fix rheo")
        if self.cut > rheo.h:
            raise DeckError(f"fix {self.id} rheo/oxidation: cut {self.cut:g} exceeds the kernel cutoff h = {rheo.h:g}")
        if not self.rsurf < rheo.h:
            raise DeckError(f"fix {self.id} rheo/oxidation: rsurf {self.rsurf:g} must be < h = {rheo.h:g}")
        if not rheo.detect:
            raise DeckError(f"fix {self.id} rheo/oxidation needs fix rheo ... surface/detection coordination")
        sub = sim.bond_style.style_of_type(self.btype) if sim.bond_style is not None else None
        if sub is None or sub.style != "rheo/shell":
            got = ("there is no bond_style" if sim.bond_style is None else
                   f"it is {sub.style}" if sub is not None else "bond_coeff gave it no sub-style")
            raise DeckError(f"fix {self.id} rheo/oxidation needs bond_style rheo/shell for its bond type "
                            f"{self.btype} ({got})")
        if not sub.setflag[self.btype]:
            raise DeckError(f"fix {self.id} rheo/oxidation creates bonds of type {self.btype}, which has no "
                            f"bond_coeff")
        self.rheo = rheo

    def neighbor_cutoff(self):
        return self.cut

    def post_integrate(self, sim):
        """Phase 2: create pending bonds from the previous step's classification (rank-local)."""
        p, b = sim.particles, sim.bonds
        if self._members_at_build != sim.nbuilds:
            self._members_at_build = sim.nbuilds
            self._has_members = bool(np.any(p.mask[:p.nall] & self.groupbit))
        if not self._has_members:
            return
        start, nbr = sim.neighbor_pairs()
        while True:
            m = kshell.oxidation_candidates(p.x, p.tag, p.mask, p.status, p.rsurface, p.nlocal, start, nbr,
                                            b.i1, b.tag2, b.btype, b.n, self.groupbit, self.cut, self.rsurf,
                                            self.btype, self._a, self._b)
            if m <= len(self._a):
                break
            self._a = np.zeros(2 * m, dtype=np.int64)
            self._b = np.zeros(2 * m, dtype=np.int64)
        if m == 0:
            return
        a, c = self._a[:m], self._b[:m]
        rows = np.zeros(m, dtype=BOND_DTYPE)
        rows["tag1"] = p.tag[a]
        rows["tag2"] = p.tag[c]
        if m > 1:  # two periodic images of one partner: keep one bond
            _, first = np.unique(rows[["tag1", "tag2"]], return_index=True)
            if len(first) < m:
                keep = np.sort(first)
                rows, a, c = rows[keep], a[keep], c[keep]
        rows["btype"] = self.btype
        b.append(rows, a, c)
        self.created += len(rows)
        if sim.checks is not None:
            sim.checks.bonds_created(len(rows))

    def state(self):
        return {"created": self.created}

    def load_state(self, s):
        self.created = int(s.get("created", 0))
