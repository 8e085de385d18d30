"""``fix ID group rheo/viscosity TYPES LAW values ...``: the dynamic viscosity of the RHEO fluid.

Laws (RHEO_SPEC 3.6, :mod:`pshell.kernels.sph.viscosity`): ``constant eta`` and ``power eta gd0 K n``,
per type range; every type needs a law.  ``constant`` writes eta[type] into owned and ghost rows (no
message); ``power`` updates the owned and ghost rows from fix rheo's velocity gradient (the
ghosts' gradient was just sent by fix rheo: the values LAMMPS's forward of the owners' would bring).  Both run in pre_force, after fix rheo's gradients (LAMMPS sets the constant law at
post_neighbor; the value is the same).  Units: viscosity (mass/(length^(dim-2) time)).

Without ``pair_style rheo`` nothing reads the viscosity; the fix then checks its arguments and runs
nothing (one note says so).
"""

from ..errors import DeckError
from .base import register
from .fix_rheo import RheoSolverFix


@register("fix", "rheo/viscosity")
class FixRheoViscosity(RheoSolverFix):
    """Viscosity per type range (rank-local, owned and ghost rows)."""

    field = "viscosity"

    def __init__(self, sim, fid, group, args):
        super().__init__(sim, fid, group, args)
        from ..kernels.sph import laws, viscosity     # compiled only by scenes with this style
        self._viscosity = viscosity
        try:
            self.table = laws.parse_viscosity(list(args), sim.ntypes)
        except DeckError as e:
            raise DeckError(f"fix rheo/viscosity: {e}") from None

    def pre_force(self, sim):
        viscosity = self._viscosity
        p = sim.particles
        if self.table.constant:
            viscosity.set_constant(atype=p.type, nall=p.nall, table=self.table, viscosity=p.viscosity)
        if self.table.evolve:
            # ghost rows too: fix rheo (before this fix) has just sent the ghosts their gradv, so they
            # get the owner's value without a message
            viscosity.power_update(gradv=p.gradv, atype=p.type, n=p.nall, dim=sim.box.dimension,
                                   table=self.table, viscosity=p.viscosity)
