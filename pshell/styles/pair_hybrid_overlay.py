"""``pair_style hybrid/overlay STYLE1 args1 STYLE2 args2 ...``: several pair styles on the same pairs.

``pair_coeff I J STYLE args`` gives the coefficients of one sub-style.  The forces are the sum of the
sub-styles', computed in the order of the command (LAMMPS's order), and the neighbour cutoff is the
largest sub-style cutoff.  A sub-style may appear once (LAMMPS's multiple-instance numbering is not
implemented and is refused).
"""

from ..errors import DeckError, NotImplementedInPshell
from .base import REGISTRY, lookup, register
from .pair import Pair


@register("pair", "hybrid/overlay")
class PairHybridOverlay(Pair):
    """Sub-styles in command order (``self.styles``)."""

    def __init__(self, sim, args):
        super().__init__(sim, args)
        if not args:
            raise DeckError("pair_style hybrid/overlay: expected STYLE args [STYLE args ...]")
        if args[0] not in REGISTRY["pair"]:
            lookup("pair", args[0])          # refuses an unknown or unimplemented style by name
        groups = []
        for a in args:
            if a in REGISTRY["pair"] and a not in ("hybrid", "hybrid/overlay"):
                groups.append([a])
            elif a in ("hybrid", "hybrid/overlay"):
                raise DeckError(f"pair_style hybrid/overlay: a sub-style cannot be {a}")
            else:
                groups[-1].append(a)
        names = [g[0] for g in groups]
        for name in names:
            if names.count(name) > 1:
                raise NotImplementedInPshell(f"pair_style hybrid/overlay with {name} twice")
        self.styles = [lookup("pair", g[0])(sim, g[1:]) for g in groups]
        self.by_name = {s.style: s for s in self.styles}
        self.coeffs = {s.style: {} for s in self.styles}

    def coeff(self, sim, args):
        if len(args) < 3 or args[2] not in self.by_name:
            raise DeckError(f"pair_coeff for hybrid/overlay: expected I J STYLE args with STYLE one of "
                            f"{', '.join(self.by_name)}")
        sub = self.by_name[args[2]]
        sub.coeff(sim, args[:2] + args[3:])
        self.coeffs = {s.style: dict(s.coeffs) for s in self.styles}

    def cutoff(self):
        return max(s.cutoff() for s in self.styles)

    def conserves_momentum(self):
        return all(s.conserves_momentum() for s in self.styles)

    def ghost_forces(self):
        return any(s.ghost_forces() for s in self.styles)

    def init(self, sim):
        for s in self.styles:
            s.init(sim)

    def compute(self, sim):
        for s in self.styles:
            s.compute(sim)

    def state(self):
        return {"style": self.style, "args": self.args, "coeffs": {s.style: s.state()["coeffs"] for s in self.styles}}

    def load_coeffs(self, coeffs):
        for s in self.styles:
            s.load_coeffs(coeffs.get(s.style, {}))
        self.coeffs = {s.style: dict(s.coeffs) for s in self.styles}
