"""The internal fix behind ``group ID dynamic PARENT [region R] [var V] [every N]`` (LAMMPS
``fix_group.cpp``, fix ID ``GROUP_ID``).

The ``group`` command inserts it into the fix list at its own place in the deck, as LAMMPS does
(RHEO_SPEC 2.1), so among the ``post_integrate`` fixes it runs where the group command stands.  It
sets the group's bit on every owned atom that is in PARENT, inside region R (if given; LAMMPS's
``Region::match``) and for which the atom-style variable V (if given) is non-zero, and clears it on
every other owned atom, then forwards the masks to the ghosts:

* at ``post_integrate`` of every step that is a multiple of N (default 1), after the atoms moved,
  and on such a step again after a neighbour rebuild (``post_neighbor``), so an atom that crossed a
  periodic boundary is judged at its wrapped position.  LAMMPS's source calls it at post_integrate
  only, but its binary (22Jul2025u4) assigns the group from the wrapped positions on a rebuild step
  (measured: an atom moving from x = 5.75 by 0.1 per step in a periodic box 0..6, ``var x>6.0 every
  1``, is in the group at step 3, x = 6.05, and not at step 4, x = 6.15 wrapped to 0.15 by that
  step's rebuild); pshell reproduces that.  Where the two codes rebuild at different steps (pshell
  may rebuild less often, RHEO_SPEC P13) a position-dependent group can differ for an atom outside
  the periodic box;
* at the set-up of every run, after the set-up forces and before the set-up's ``post_force`` fixes,
  as LAMMPS's ``FixGroup::setup`` comes before the setups of the fixes defined after it (in pshell
  the set-up ``post_force`` hooks run as one pass, so every fix sees the new group there).  When the
  forces of the previous run are still valid and the group changed on some rank, pshell recomputes
  the set-up forces so the ``post_force`` fixes act on the new group, as LAMMPS (which always does).

The region and the variable are looked up when a run starts, as LAMMPS: a missing one, a variable
that is not atom-style, or a PARENT that is itself dynamic stops the run there.  Rank-local apart
from the variable's collectives and the ghost forward.  ``property`` (custom per-atom vectors) is not
implemented.
"""

import numpy as np

from ..deck.args import to_int
from ..deck.context import SimContext
from ..deck.variables import evaluate_variable
from ..errors import DeckError, NotImplementedInPshell
from .base import Fix


def dynamic_fix_id(group):
    """The ID of the fix behind dynamic group ``group`` (LAMMPS's name)."""
    return "GROUP_" + group


class FixGroup(Fix):
    """See the module docstring.  ``self.group`` is PARENT; ``self.target`` the dynamic group."""

    evaluates_expressions = True

    style = "GROUP"

    def __init__(self, sim, target, parent, args):
        super().__init__(sim, dynamic_fix_id(target), parent, args)
        self.target = target
        self.region_id = self.variable = None
        self.every = 1
        i = 0
        while i < len(args):
            word = args[i]
            if word not in ("region", "var", "every", "property"):
                raise DeckError(f"group {target} dynamic: unknown keyword '{word}' (expected region, var or every)")
            if i + 1 >= len(args):
                raise DeckError(f"group {target} dynamic: keyword '{word}' needs a value")
            value = args[i + 1]
            if word == "property":
                raise NotImplementedInPshell("group dynamic keyword property")
            if word == "region":
                self.region_id = value
            elif word == "var":
                self.variable = value
            else:
                self.every = to_int(value, f"group {target} dynamic every")
                if self.every <= 0:
                    raise DeckError(f"group {target} dynamic: every must be >= 1, got {value}")
            i += 2
        self.region = None

    def init(self, sim):
        where = f"group {self.target} dynamic"
        if sim.fix_by_id(dynamic_fix_id(self.group)) is not None:
            raise DeckError(f"{where}: the parent group {self.group} cannot be dynamic")
        if self.region_id is not None:
            if self.region_id not in sim.regions:
                raise DeckError(f"{where}: region '{self.region_id}' does not exist")
            self.region = sim.regions[self.region_id]
        if self.variable is not None:
            try:
                style = sim.variables.get(self.variable).style
            except KeyError:
                raise DeckError(f"{where}: variable '{self.variable}' does not exist") from None
            if style != "atom":
                raise DeckError(f"{where}: variable '{self.variable}' must be atom-style, it is {style}-style")
        self.groupbit = sim.groups.bit(self.group)
        self.bit = sim.groups.bit(self.target)

    def set_group(self, sim):
        """Re-assign the group on the owned atoms and forward the masks (collective).  Returns True
        if any owned atom's membership changed on this rank."""
        p = sim.particles
        n = p.nlocal
        inflag = (p.mask[:n] & self.groupbit) != 0
        if self.region is not None:
            inflag &= self.region.contains(p.x[:n])
        if self.variable is not None:
            value = evaluate_variable(sim, self.variable, SimContext(sim), f"group {self.target} dynamic")
            inflag &= np.broadcast_to(value, (n,)) != 0.0
        before = (p.mask[:n] & self.bit) != 0
        flags = np.zeros(p.nall)            # membership as float64 rows: the ghosts' copy comes with it
        flags[:n] = inflag
        sim.exchange.forward(flags)
        mask = p.mask[:p.nall]
        member = flags != 0.0
        mask[member] |= self.bit
        mask[~member] &= ~self.bit
        return bool(np.any(before != inflag))

    def evaluates_at(self, step):
        """The variable is evaluated on the multiples of ``every`` only (post_integrate, post_neighbor)."""
        return step % self.every == 0

    def post_integrate(self, sim):
        if self.evaluates_at(sim.step):
            self.set_group(sim)

    def post_neighbor(self, sim):
        """Again after a rebuild on a step of the group (the wrapped positions; see the module docstring)."""
        if self.evaluates_at(sim.step):
            self.set_group(sim)

    def setup_group(self, sim):
        """The set-up assignment (see the module docstring); returns whether this rank's group changed."""
        return self.set_group(sim)
