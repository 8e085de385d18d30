"""``compute ID group temp``: the temperature of a group, as LAMMPS's ``compute temp``.

T = mvv2e * sum(m v^2) / (dof * boltz) over the group's owned atoms, with dof = dimension * N -
dimension (LAMMPS's default ``extra/dof``; pshell has no constraint fixes that remove more, and no
``compute_modify``).  T is 0 when dof <= 0.  Units: the deck's temperature unit.  The scalar is
global (a collective sum over all ranks).  ``velocity ... temp ID`` uses it to rescale.
"""

import numpy as np

from ..errors import DeckError
from .base import Compute, register


def group_temperature(sim, groupbit):
    """(T, N): the temperature and atom count of the group ``groupbit`` (collective; same on every
    rank)."""
    p = sim.particles
    n = p.nlocal
    sel = (p.mask[:n] & groupbit) != 0
    v = p.v[:n][sel]
    sums = sim.par.sum(np.array([float((p.mass[:n][sel] * (v * v).sum(axis=1)).sum()),
                                 float(np.count_nonzero(sel))]))
    count = int(sums[1])
    dof = sim.dimension * count - sim.dimension
    return (sim.units.mvv2e * float(sums[0]) / (dof * sim.units.boltz) if dof > 0 else 0.0), count


@register("compute", "temp")
class ComputeTemp(Compute):
    """Scalar temperature of the group (intensive)."""

    has_scalar = True

    def __init__(self, sim, cid, group, args):
        super().__init__(sim, cid, group, args)
        if args:
            raise DeckError(f"compute temp takes no arguments, got '{' '.join(args)}'")

    def scalar(self, sim):
        return group_temperature(sim, self.groupbit)[0]
