"""``bond_style bpm/spring``: LAMMPS's breakable spring of bonded particle models (RHEO_SPEC 3.14).

Syntax::

    bond_style bpm/spring [smooth yes|no] [normalize yes|no] [break yes|no] [overlay/pair yes|no]
                          [volume/factor yes|no] [store/local FIXID N attr ...] [log FILE|none]
    bond_coeff T k ecrit gamma [av]        (T a type or a range such as * or 2*; av with volume/factor yes)

``k`` force/length (force with ``normalize yes``), ``ecrit`` dimensionless, ``gamma``
force/velocity, ``av`` force/length.  Defaults as LAMMPS: smooth yes, normalize no, break yes,
overlay/pair no, volume/factor no.  ``log`` is pshell's (the broken-bond log, as for rheo/shell).
The reference length r0 of every bond is stored at the first force call of the first run (LAMMPS's
``store_data``), that of a bond made later at its first force call.  With ``break no`` a bond acts
at any strain.  With ``volume/factor yes`` each particle carries the sum of ``r^dim`` over its bonds
now (``bpm_vol``, recomputed every force call) and at the reference state (``bpm_vol0``, a per-atom
field that migrates and is restarted), and the spring force gains ``av ((V/V0)^(1/dim) - 1 - e)``
(LAMMPS's volume term).  The physics of one bond is in :func:`pshell.kernels.bpm.bpm_spring_bonds`
(each run calls the variant of its options, :func:`pshell.kernels.bpm.spring_bonds_for`).
"""

import numpy as np

from ..deck.args import bounds, to_float, yes_no
from ..errors import DeckError, NotImplementedInPshell
from .base import BondStyle, register
from .broken_records import RecordOptions

# pair styles whose bonded pairs act as LAMMPS's with special lj 0 1 1: zero has no force, rheo/solid
# and bpm/spring skip 1-2 pairs (kernels.special), rheo never excludes them in LAMMPS either (RHEO_SPEC 3.7)
EXCLUDING_PAIRS = ("zero", "rheo", "rheo/solid", "bpm/spring")
FLAGS = ("smooth", "normalize", "break", "overlay/pair", "volume/factor")


@register("bond", "bpm/spring")
class BondBpmSpring(BondStyle):
    """Settings and coefficients of bpm/spring; r0 and the last force live in the bond table."""

    history = {"r0": np.float64, "fbond": np.float64}

    def __init__(self, sim, args, in_hybrid=False):
        super().__init__(sim, args, in_hybrid)
        self.flags = {"smooth": True, "normalize": False, "break": True, "overlay/pair": False,
                      "volume/factor": False}
        self.record_options = RecordOptions("bpm/spring")
        i = 0
        while i < len(args):
            kw = args[i]
            after = self.record_options.parse(args, i)
            if after is not None:
                i = after
            elif kw in FLAGS:
                if i + 1 >= len(args):
                    raise DeckError(f"bond_style bpm/spring: {kw} expects yes or no")
                self.flags[kw] = yes_no(args[i + 1], f"bond_style bpm/spring {kw}")
                i += 2
            else:
                raise DeckError(f"bond_style bpm/spring: unknown keyword '{kw}' (expected {', '.join(FLAGS)}, "
                                f"store/local, log)")
        if self.flags["smooth"] and not self.flags["break"]:
            raise DeckError("bond_style bpm/spring: break no needs smooth no (as LAMMPS: the smoothing "
                            "uses the break strain)")
        if not in_hybrid:
            self.records = self.record_options.make(sim)
        n = sim.nbondtypes
        self.k = np.zeros(n + 1)
        self.ecrit = np.zeros(n + 1)
        self.gamma = np.zeros(n + 1)
        self.av = np.zeros(n + 1)       # volume/factor coefficient (force/length), 0 without it
        if self.flags["volume/factor"]:
            # LAMMPS's fix property/atom d_vol d_vol0 ghost yes: vol0 travels with its atom and is
            # restarted; vol and the pending change dvol0 are recomputed within each force call
            p = sim.particles
            p.add_field("bpm_vol", np.float64, migrate=False, restart=False)
            p.add_field("bpm_vol0", np.float64, border=True)
            p.add_field("bpm_dvol0", np.float64, migrate=False, restart=False)
        self.r0_stored = False          # LAMMPS's stored_flag: r0 of all bonds set once, at the first force call
        self._events = np.zeros(16, dtype=np.int64)
        self._broken_type = np.zeros(16, dtype=np.int32)
        self._counts = np.zeros(3, dtype=np.int64)
        self._unused = np.zeros(1)      # the volume arrays of the kernel without volume/factor

    # ---- settings -----------------------------------------------------------------------------------
    def coeff(self, sim, args):
        volume = self.flags["volume/factor"]
        want = 5 if volume else 4
        if len(args) != want:
            form = "T k ecrit gamma av (volume/factor yes)" if volume else "T k ecrit gamma"
            raise DeckError(f"bond_coeff for bpm/spring: expected {form}, got {len(args)} values")
        lo, hi = bounds(args[0], sim.nbondtypes, "bond type")
        new = (to_float(args[1], "k"), to_float(args[2], "ecrit"), to_float(args[3], "gamma"),
               to_float(args[4], "av") if volume else 0.0)
        if self.flags["smooth"] and not new[1] > 0:
            raise DeckError(f"bond_coeff for bpm/spring: ecrit must be > 0 with smooth yes (the smoothing "
                            f"divides by it), got {new[1]:g}")
        if not new[1] >= 0:
            raise DeckError(f"bond_coeff for bpm/spring: ecrit must be >= 0, got {new[1]:g}")
        changed = False
        for t in range(lo, hi + 1):
            if not self.setflag[t] or (self.k[t], self.ecrit[t], self.gamma[t], self.av[t]) != new:
                changed = True
            self.k[t], self.ecrit[t], self.gamma[t], self.av[t] = new
            self.setflag[t] = True
        return changed

    def coeff_values(self, t):
        """The ``bond_coeff`` values of type ``t`` after the type (write_data)."""
        vals = [self.k[t], self.ecrit[t], self.gamma[t]]
        return vals + [self.av[t]] if self.flags["volume/factor"] else vals

    def same_settings(self, other):
        return isinstance(other, BondBpmSpring) and self.flags == other.flags

    def adopt_coeffs(self, old):
        self.k, self.ecrit, self.gamma, self.setflag = old.k, old.ecrit, old.gamma, old.setflag
        self.av = old.av
        self.r0_stored = old.r0_stored

    def state(self):
        return {"style": "bpm/spring", "args": self.args, "k": self.k.tolist(), "ecrit": self.ecrit.tolist(),
                "gamma": self.gamma.tolist(), "av": self.av.tolist(), "setflag": self.setflag.tolist(),
                "r0_stored": self.r0_stored}

    def load_state(self, s):
        self.k = np.array(s["k"])
        self.ecrit = np.array(s["ecrit"])
        self.gamma = np.array(s["gamma"])
        self.av = np.array(s.get("av", np.zeros(len(self.k))))   # restarts written before volume/factor
        self.setflag = np.array(s["setflag"], dtype=bool)
        self.r0_stored = bool(s["r0_stored"])

    # ---- run set-up ------------------------------------------------------------------------------------
    def init_style(self, sim):
        """LAMMPS's init checks of BondBPM and BondBPMSpring (collective; same on all ranks)."""
        lj, coul = sim.special_lj, sim.special_coul
        if self.flags["overlay/pair"]:
            if any(w != 1.0 for w in lj + coul):
                raise DeckError("bond_style bpm/spring: with overlay/pair yes, every special_bonds weight must "
                                f"be 1.0 (got lj {_w(lj)} coul {_w(coul)})")
        else:
            if sim.newton_bond and self.flags["break"]:
                raise DeckError("bond_style bpm/spring: with overlay/pair no or break yes, newton bond must be "
                                "off (newton on off)")
            if lj != (0.0, 1.0, 1.0):
                raise DeckError(f"bond_style bpm/spring: with overlay/pair no, special_bonds lj weights must be "
                                f"0 1 1 (got {_w(lj)})")
            if self.flags["break"] and coul != (1.0, 1.0, 1.0):
                raise DeckError(f"bond_style bpm/spring: with overlay/pair no and break yes, special_bonds coul "
                                f"weights must be 1 1 1 (got {_w(coul)})")
            pairs = [] if sim.pair is None else getattr(sim.pair, "styles", [sim.pair])
            other = [s.style for s in pairs if s.style not in EXCLUDING_PAIRS]
            if other:
                raise NotImplementedInPshell(f"bond_style bpm/spring overlay/pair no with pair_style {other[0]}",
                                             "that pair style does not read special-bond weights in pshell; "
                                             "use overlay/pair yes, or pair_style zero, bpm/spring, rheo or "
                                             "rheo/solid")
            if sim.special_coul[0] == 0.0 and sim.particles.has("status"):
                raise NotImplementedInPshell("special_bonds lj 0 coul 0 with bpm/spring bonds in a RHEO scene",
                                             "LAMMPS then drops bonded pairs from every neighbour list, "
                                             "fix rheo's included; pshell keeps them (use coul 1 1 1)")
        if lj[1:] != (1.0, 1.0) or coul[1:] != (1.0, 1.0):
            raise DeckError(f"bond_style bpm/spring: the 1-3 and 1-4 special_bonds weights must be 1.0 (got lj "
                            f"{_w(lj)} coul {_w(coul)})")
        if not sim.comm_vel:
            raise DeckError("bond_style bpm/spring needs ghost velocities (comm_modify vel yes)")
        from ..kernels import bpm as kbpm     # compiled only by scenes with this style
        self._kbpm = kbpm                     # kept for the force calls (no import statement per step)
        # the kernel variant of this run's options (bond_coeff of a hybrid, which sets owns, comes between runs)
        self._bonds_kernel = kbpm.spring_bonds_for(int(self.flags["smooth"]), int(self.flags["normalize"]),
                                                   int(self.flags["break"]), int(self.flags["volume/factor"]),
                                                   sim.box.dimension, bool(np.all(self.owns[1:] == 1)))

    def max_stretch(self):
        set_ec = self.ecrit[self.setflag & (self.owns == 1)]
        return 1.0 + (float(set_ec.max()) if len(set_ec) else 0.0)

    # ---- the timestep -------------------------------------------------------------------------------------
    def compute(self, sim, tick):
        """Forces of this style's bonds (rank-local, but with ``volume/factor yes`` every rank calls it
        together: the per-particle volumes are folded from ghosts and forwarded to them, three
        point-to-point exchanges); bonds break at run set-up too, as in LAMMPS."""
        p, b = sim.particles, sim.bonds
        nb = b.n
        if len(self._events) < nb:
            self._events = np.zeros(nb + 64, dtype=np.int64)
            self._broken_type = np.zeros(nb + 64, dtype=np.int32)
        cnt = self._counts
        store_all = 0 if self.r0_stored else 1
        self.r0_stored = True
        volume = self.flags["volume/factor"]
        kbpm = self._kbpm
        if volume:
            vol, vol0, dvol0 = p.bpm_vol, p.bpm_vol0, p.bpm_dvol0
            self._volumes(sim, kbpm, store_all)
        else:
            vol = vol0 = dvol0 = self._unused
        self._bonds_kernel(p.x, p.v, p.f, b.i1, b.i2, b.btype, b.r0, b.fbond, nb, self.owns, self.k, self.ecrit,
                           self.gamma, self.av, vol, vol0, dvol0, store_all, self._events, self._broken_type, cnt)
        if volume:
            # LAMMPS's update_vol0 after the loop: the broken bonds' r0^dim leave both ends' vol0
            sim.exchange.reverse("bpm_dvol0")
            vol0[:p.nlocal] += dvol0[:p.nlocal]
        nbroken, ncoincident, first_coincident = cnt.tolist()
        if ncoincident:
            n = first_coincident
            sim.local_error = (f"bond {int(b.tag1[n])}-{int(b.tag2[n])}: the two atoms coincide (r = 0) at step "
                               f"{sim.step}; the bpm/spring force has no direction (separate the atoms or delete "
                               f"the bond)")
        if sim.checks is not None:
            sim.checks.bonds_broken(nbroken)
        if nbroken:
            idx = self._events[:nbroken].copy()
            self.records.record(sim, idx, self._broken_type[:nbroken])
            if sim.special is not None:
                sim.special.broke(b.tag1[idx], b.tag2[idx])

    def add_energy(self, sim):
        """LAMMPS 22Jul2025u4's E_bond of this style's live bonds, rank-local
        (:func:`pshell.kernels.bpm.bpm_spring_energy`)."""
        p, b = sim.particles, sim.bonds
        sim.tally[7] += self._kbpm.bpm_spring_energy(p.x, b.i1, b.i2, b.btype, b.r0, b.n, self.owns, self.k,
                                                     int(self.flags["normalize"]))

    def _volumes(self, sim, kbpm, store_all):
        """``bpm_vol`` of owned and ghost rows from the current positions, and ``bpm_vol0``: all of it
        at the first force call (``store_all``), else plus the volume of bonds made since the last
        call (LAMMPS's ``calculate_vol`` and ``update_vol0`` before the force loop).  Collective."""
        p, b = sim.particles, sim.bonds
        n, nl = p.nall, p.nlocal
        vol, vol0, dvol0 = p.bpm_vol, p.bpm_vol0, p.bpm_dvol0
        vol[:n] = 0.0
        dvol0[:n] = 0.0
        kbpm.bpm_bond_volumes(p.x, b.i1, b.i2, b.btype, b.r0, b.n, self.owns, sim.box.dimension, store_all,
                              vol, dvol0)
        sim.exchange.reverse(("bpm_vol", "bpm_dvol0"))
        if store_all:
            vol0[:nl] = vol[:nl]
        else:
            vol0[:nl] += dvol0[:nl]
        sim.exchange.forward(("bpm_vol", "bpm_vol0"))
        dvol0[:n] = 0.0


def _w(weights):
    return " ".join(f"{w:g}" for w in weights)
