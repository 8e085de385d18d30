"""``fix ID group add/heat STYLE ARGS [overwrite yes|no]``: heat added to the RHEO energy equation
(LAMMPS ``src/GRANULAR/fix_add_heat.cpp``, RHEO_SPEC 3.12).

Styles (energy/time per atom added to ``heatflow`` of each owned group atom, at post_force):

* ``constant Q``: ``heatflow += Q``;
* ``linear Ttarget prefactor``: ``heatflow += prefactor (Ttarget - T)``;
* ``quartic Ttarget prefactor``: ``heatflow += prefactor (Ttarget^4 - T^4)``.

``Q`` and ``Ttarget`` may be ``v_name``, an equal-style or atom-style variable evaluated at every
step; ``T`` is the temperature of the last pre_force (fix rheo/thermal).  ``overwrite yes`` first sets
heatflow to 0 for the group atoms, so only this fix's heat (and fixes after it) remain: with
``constant 0`` it pins the group's energy.  Dynamic groups are allowed (the group of this step's
post_integrate).  As LAMMPS, the fix has no set-up pass: the heat is not part of the set-up forces, so
the first step's post_integrate energy update lacks it.  Difference from LAMMPS (decision P7):
LAMMPS 22Jul2025u4 refuses ``overwrite`` after ``linear`` and ``quartic`` (its argument count check);
pshell accepts it.  Rank-local.
"""

import numpy as np

from ..deck.args import to_float, yes_no
from ..deck.context import SimContext
from ..deck.expression import ExpressionError
from ..errors import DeckError
from ..kernels import external as kext
from ..state.fields import has_thermal
from .base import Fix, register

STYLES = ("constant", "linear", "quartic")


@register("fix", "add/heat")
class FixAddHeat(Fix):
    """See the module docstring.  ``value`` is a float or a variable name."""

    def __init__(self, sim, fid, group, args):
        super().__init__(sim, fid, group, args)
        usage = "constant Q | linear Ttarget prefactor | quartic Ttarget prefactor [overwrite yes|no]"
        if not args or args[0] not in STYLES:
            got = f"'{args[0]}'" if args else "nothing"
            raise DeckError(f"fix add/heat: expected {usage}, got {got}")
        self.mode = args[0]
        nval = 1 if self.mode == "constant" else 2
        if len(args) < 1 + nval:
            what = "Q" if self.mode == "constant" else "Ttarget prefactor"
            raise DeckError(f"fix add/heat: {self.mode} expects {what} (got {len(args) - 1} value(s))")
        word = args[1]
        self.value = word[2:] if word.startswith("v_") else to_float(word, "heat" if nval == 1 else "Ttarget")
        if isinstance(self.value, str) and not self.value:
            raise DeckError("fix add/heat: expected a variable name after v_")
        self.prefactor = to_float(args[2], "prefactor") if nval == 2 else 0.0
        self.overwrite = False
        i = 1 + nval
        while i < len(args):
            if args[i] != "overwrite":
                raise DeckError(f"fix add/heat: unknown keyword '{args[i]}' (expected overwrite yes|no)")
            if i + 1 >= len(args):
                raise DeckError("fix add/heat: overwrite expects yes or no")
            self.overwrite = yes_no(args[i + 1], "fix add/heat overwrite")
            i += 2
        if not has_thermal(sim.atom_style):
            raise DeckError("fix add/heat needs an atom style with temperature and heatflow (atom_style "
                            "rheo/thermal or a hybrid with it)")
        self._sim = sim

    def init(self, sim):
        if isinstance(self.value, str):
            try:
                var = sim.variables.get(self.value)
            except KeyError:
                raise DeckError(f"fix {self.id} add/heat: variable '{self.value}' does not exist") from None
            if var.style not in ("equal", "atom"):
                raise DeckError(f"fix {self.id} add/heat: variable '{self.value}' must be equal- or atom-style, "
                                f"it is {var.style}")
        if self.mode != "constant" and not sim.fix_by_style("rheo/thermal"):
            raise DeckError(f"fix {self.id} add/heat {self.mode} reads the temperature of fix rheo/thermal, "
                            f"which this scene does not define")

    def _values(self, sim, sel):
        """The heat (constant) or target temperature of the selected owned rows."""
        if not isinstance(self.value, str):
            return self.value
        try:
            value = sim.variables.evaluate(self.value, SimContext(sim))
        except ExpressionError as e:
            raise DeckError(f"fix {self.id} add/heat: {e}") from None
        return value[sel] if isinstance(value, np.ndarray) else float(value)

    def post_force(self, sim):
        if not sim.running:      # LAMMPS's fix add/heat has no setup()
            return
        p = sim.particles
        n = p.nlocal
        if self.mode != "quartic" and not isinstance(self.value, str):
            kext.add_heat(p.heatflow, p.temperature, p.mask, self.groupbit, n, int(self.mode == "linear"),
                          float(self.value), float(self.prefactor), int(self.overwrite))
            return
        sel = (p.mask[:n] & self.groupbit) != 0
        value = self._values(sim, sel)
        hf = p.heatflow[:n]
        if self.overwrite:
            hf[sel] = 0.0
        if self.mode == "constant":
            hf[sel] += value
        elif self.mode == "linear":
            hf[sel] += self.prefactor * (value - p.temperature[:n][sel])
        else:
            hf[sel] += self.prefactor * (np.power(value, 4.0) - np.power(p.temperature[:n][sel], 4.0))
