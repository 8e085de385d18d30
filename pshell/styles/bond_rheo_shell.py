"""``bond_style rheo/shell``: time-formed, breakable shell bonds (SPEC sections 1, 3, 4, 6, 10).

Syntax::

    bond_style rheo/shell t/form T [law soften|stiffen] [solid/pending keep|delete]
                          [store/local FIXID N attr ...] [overlay/pair yes|no] [break yes|no] [log FILE|none]
    bond_coeff T k eps_c gamma            (T a type or a range such as * or 2*)

``k`` force/length, ``eps_c`` dimensionless (> 0), ``gamma`` force/velocity (>= 0).  The physics of
one bond is in :func:`pshell.kernels.shell.shell_bonds`; this module holds the settings, calls the
kernel, and turns its events into broken-bond records, warnings and errors.

``solid/pending`` decides the fate of a pending bond with a solid end (an atom whose RHEO phase is
solid): ``keep`` (default, SPEC section 4) lets it tick and form like any other; ``delete`` removes
it at every force evaluation, the start of a run included, without a broken-bond record -- what
LAMMPS 22Jul2025u4 does (its eligibility test reads ``rsurface``, which is ``h > rsurf`` for every
solid), so such a pair never bonds there and ``fix rheo/oxidation`` makes it again every step.
"""

import numpy as np

from ..deck.args import bounds, positive, to_float, yes_no
from ..errors import DeckError
from ..kernels import shell as kshell
from ..kernels import stability as kstab
from ..numbers import round_down
from .base import BondStyle, register
from .broken_records import RecordOptions

_NO_STATUS = np.zeros(0, dtype=np.int32)        # stand-ins when the scene has no fix rheo surface fields
_NO_RSURFACE = np.zeros(0, dtype=np.float64)
LAWS = ("soften", "stiffen")
SOLID_PENDING = ("keep", "delete")


@register("bond", "rheo/shell")
class BondRheoShell(BondStyle):
    """Settings and coefficients of the shell bond style; per-bond state lives in the bond table."""

    history = {"r0": np.float64, "timer": np.float64, "enabled": np.int8, "fbond": np.float64}

    def __init__(self, sim, args, in_hybrid=False):
        super().__init__(sim, args, in_hybrid)
        self.tform = None
        self.law = "soften"
        self.solid_pending = "keep"
        self.overlay_pair = True
        self.breakable = True
        self.record_options = RecordOptions("rheo/shell")
        i = 0
        while i < len(args):
            kw = args[i]
            after = self.record_options.parse(args, i)
            if after is not None:
                i = after
            elif kw == "t/form":
                self.tform = _value(args, i, "t/form")
                if self.tform < 0:
                    raise DeckError(f"bond_style rheo/shell: t/form must be >= 0, got {self.tform:g}")
                i += 2
            elif kw == "law":
                if i + 1 >= len(args) or args[i + 1] not in LAWS:
                    raise DeckError("bond_style rheo/shell: law expects soften or stiffen")
                self.law = args[i + 1]
                i += 2
            elif kw == "solid/pending":
                if i + 1 >= len(args) or args[i + 1] not in SOLID_PENDING:
                    raise DeckError("bond_style rheo/shell: solid/pending expects keep or delete")
                self.solid_pending = args[i + 1]
                i += 2
            elif kw == "overlay/pair":
                self.overlay_pair = yes_no(args[i + 1] if i + 1 < len(args) else None, "overlay/pair")
                i += 2
            elif kw == "break":
                self.breakable = yes_no(args[i + 1] if i + 1 < len(args) else None, "break")
                i += 2
            elif kw in ("smooth", "normalize", "r/max"):
                raise DeckError(f"bond_style rheo/shell: keyword '{kw}' is not part of this style "
                                f"(the pending-bond cutoff comes from fix rheo/oxidation)")
            else:
                raise DeckError(f"bond_style rheo/shell: unknown keyword '{kw}' (expected t/form, law, "
                                f"solid/pending, store/local, overlay/pair, break, log)")
        if self.tform is None:
            raise DeckError("bond_style rheo/shell: t/form is required")
        if not in_hybrid:
            self.records = self.record_options.make(sim)
        n = sim.nbondtypes
        self.k = np.zeros(n + 1)
        self.ecrit = np.zeros(n + 1)
        self.gamma = np.zeros(n + 1)
        self._events = np.zeros(16, dtype=np.int64)
        self._broken_type = np.zeros(16, dtype=np.int32)   # type of each broken bond of a step (kernel output)
        self._counts = np.zeros(5, dtype=np.int64)
        self.cut_t = np.full(n + 1, -1.0)
        self.rsurf_t = np.full(n + 1, -1.0)

    # ---- settings -----------------------------------------------------------------------------------
    def coeff(self, sim, args):
        if len(args) != 4:
            raise DeckError(f"bond_coeff for rheo/shell: expected T k eps_c gamma, got {len(args)} values")
        lo, hi = bounds(args[0], sim.nbondtypes, "bond type")
        k = positive(to_float(args[1], "k"), "k", allow_zero=True)
        ec = to_float(args[2], "eps_c")
        if not ec > 0:
            raise DeckError(f"bond_coeff: eps_c must be > 0, got {ec:g}")
        g = positive(to_float(args[3], "gamma"), "gamma", allow_zero=True)
        changed = False
        for t in range(lo, hi + 1):
            new = (k, ec, g)
            if not self.setflag[t] or (self.k[t], self.ecrit[t], self.gamma[t]) != new:
                changed = True
            self.k[t], self.ecrit[t], self.gamma[t] = new
            self.setflag[t] = True
        return changed

    def same_settings(self, other):
        return isinstance(other, BondRheoShell) and (self.tform, self.law, self.breakable, self.solid_pending) == \
            (other.tform, other.law, other.breakable, other.solid_pending)

    def adopt_coeffs(self, old):
        self.k, self.ecrit, self.gamma, self.setflag = old.k, old.ecrit, old.gamma, old.setflag

    def state(self):
        return {"style": "rheo/shell", "args": self.args, "k": self.k.tolist(), "ecrit": self.ecrit.tolist(),
                "gamma": self.gamma.tolist(), "setflag": self.setflag.tolist()}

    def load_state(self, s):
        self.k = np.array(s["k"])
        self.ecrit = np.array(s["ecrit"])
        self.gamma = np.array(s["gamma"])
        self.setflag = np.array(s["setflag"], dtype=bool)

    # ---- run set-up ------------------------------------------------------------------------------------
    def init_style(self, sim):
        self.cut_t[:] = -1.0
        self.rsurf_t[:] = -1.0
        for f in sim.fix_by_style("rheo/oxidation"):
            self.cut_t[f.btype] = f.cut
            self.rsurf_t[f.btype] = f.rsurf

    def max_stretch(self):
        set_ec = self.ecrit[self.setflag]
        return 1.0 + (float(set_ec.max()) if len(set_ec) else 0.0)

    def reach(self, sim):
        """Longest bond possible (length): the longest creation distance (create_bonds, data files,
        the oxidation cut) stretched by 1 + max eps_c; the ghost cutoff covers it."""
        longest = sim.max_bond_created
        for f in sim.fix_by_style("rheo/oxidation"):
            longest = max(longest, f.cut)
        longest = sim.par.max(longest)
        return longest * self.max_stretch()

    def elastic_energy(self, b, rows, r):
        """Elastic energy of the force law for table rows ``rows`` at lengths ``r`` (energy; 0 while
        pending): k dr^2 -/+ k dr^4 / (2 r0^2 eps_c^2) for law soften/stiffen."""
        t = b.btype[rows]
        r0 = b.r0[rows]
        on = b.enabled[rows] == 1
        dr = np.where(on, r - r0, 0.0)
        ec = self.ecrit[t]
        sign = -1.0 if self.law == "soften" else 1.0
        with np.errstate(divide="ignore", invalid="ignore"):
            quart = np.where(on, dr ** 4 / (2.0 * r0 * r0 * ec * ec), 0.0)
        return self.k[t] * (dr * dr + sign * quart)

    # ---- the timestep -------------------------------------------------------------------------------------
    def compute(self, sim, tick):
        """Phase 5 for all bonds of this rank (rank-local); ``tick`` is False at run set-up."""
        p, b = sim.particles, sim.bonds
        nb = b.n
        if len(self._events) < 2 * nb:
            self._events = np.zeros(2 * nb + 64, dtype=np.int64)
            self._broken_type = np.zeros(2 * nb + 64, dtype=np.int32)
        ev, cnt = self._events, self._counts
        law = 0 if self.law == "soften" else 1
        # rsurface is read only for types made by fix rheo/oxidation, which needs fix rheo's fields; the
        # phase in status by those and by solid/pending delete (an atom style without it has no solids)
        status = p.status if p.has("status") else _NO_STATUS
        rsurface = p.rsurface if p.has("rsurface") else _NO_RSURFACE
        kshell.shell_bonds(p.x, p.v, p.f, status, rsurface, b.i1, b.i2, b.btype, b.r0, b.timer, b.enabled,
                           b.fbond, nb, self.owns, self.k, self.ecrit, self.gamma, sim.dt, self.tform,
                           1 if tick else 0, law, self.cut_t, self.rsurf_t,
                           1 if self.solid_pending == "delete" else 0, ev, self._broken_type, cnt)
        nbroken, nenabled, ndeleted, ncoincident = cnt[:4].tolist()
        if ncoincident and tick:
            n = int(cnt[4])
            sim.local_error = (f"bond {int(b.tag1[n])}-{int(b.tag2[n])}: the two atoms coincide (r = 0) at step "
                               f"{sim.step}{' as the bond enables' if not b.enabled[n] else ''}; the bond force has "
                               f"no direction (separate the atoms or delete the bond)")
        if sim.checks is not None:
            sim.checks.bonds_broken(nbroken if self.breakable else 0)
            sim.checks.bonds_deleted(ndeleted)
        if nenabled:
            self._check_stability(sim, ev[len(ev) - nenabled:])
        if nbroken:
            broken = ev[:nbroken].copy()
            if not self.breakable:
                n = int(broken[0])
                sim.local_error = (f"bond {int(b.tag1[n])}-{int(b.tag2[n])} exceeded its critical strain at "
                                   f"step {sim.step} (r = {b.lengths(p.x, [n])[0]:.10g}, r0 = {b.r0[n]:.10g}), and "
                                   f"bond_style rheo/shell has 'break no'")
            else:
                self.records.record(sim, broken, self._broken_type[:nbroken])
        if ndeleted:
            b.keep(b.btype[:nb] >= 0)

    def check_network(self, sim):
        """Stability of the whole bond network (collective): the per-atom bound of
        :mod:`pshell.kernels.stability` in the pair rule W^2 + 2G < 4.  For an isolated pair of equal
        masses it is the per-bond test; an atom holding many bonds has a lower limit.  Counts pending
        bonds too (they will act).  Run at each neighbour rebuild and run set-up; warns once per
        timestep, and only when every bond passes the per-bond test on its own (otherwise the per-bond
        warning, which names the type, already says the timestep is too large)."""
        p, b = sim.particles, sim.bonds
        stiff = self._effective_stiffness()
        tensors = np.zeros((p.nall, 12))
        kstab.bond_stiffness_tensors(p.x, b.i1, b.i2, b.btype, b.n, stiff, self.gamma, tensors)
        sim.exchange.reverse(tensors, "sum")
        atom = np.zeros(4)
        kstab.worst_atom(tensors, p.mass, p.nlocal, sim.dt, atom)
        single = kstab.worst_bond(b.i1, b.i2, b.btype, b.n, p.mass, stiff, self.gamma, sim.dt)
        tag = int(p.tag[int(atom[3])]) if atom[3] >= 0 else 0
        everyone = sim.par.allgather(((float(atom[0]), float(atom[1]), float(atom[2]), tag), single))
        (shrink, w, g, tag), single = max(e[0] for e in everyone), max(e[1] for e in everyone)
        if shrink >= 1.0 and single < 1.0:
            sim.warn_once(("network", sim.dt),
                          f"atom {tag}: the bonds it holds give (dt*omega_max)^2 + 2 dt*gamma_max/m = "
                          f"{w * w + 2 * g:.4g} >= 4 (W = {w:.4g}, G = {g:.4g}) at step {sim.step} although each "
                          f"bond alone is stable: velocity Verlet is unstable for the bonded network at this "
                          f"timestep; use a timestep below {round_down(sim.dt / shrink)}")

    def _effective_stiffness(self):
        """Per bond type, d|F|/dr at r0 (force/length): 2k for the softening law, 8k for the stiffening."""
        return 2.0 * self.k * (1.0 if self.law == "soften" else 4.0)

    def _check_stability(self, sim, idx):
        """Verlet and damping limits of newly enabled bonds (SPEC 10); worst values per type are
        reduced at the end of the step and warned about once per type."""
        p, b = sim.particles, sim.bonds
        t = b.btype[idx]
        m1, m2 = p.mass[b.i1[idx]], p.mass[b.i2[idx]]
        mu = m1 * m2 / (m1 + m2)
        w = sim.dt * np.sqrt(self._effective_stiffness()[t] / mu)
        g = sim.dt * self.gamma[t] / mu
        sim.stability_probe(t, w, g)


def _value(args, i, what):
    """The number after keyword ``args[i]``."""
    if i + 1 >= len(args):
        raise DeckError(f"bond_style rheo/shell: {what} needs a value")
    return to_float(args[i + 1], what)

