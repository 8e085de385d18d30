"""``fix ID group rheo/pressure TYPES STYLE [args] ...``: the equation of state of the RHEO fluid.

Styles (RHEO_SPEC 3.5, :mod:`pshell.kernels.sph.eos`): ``linear``, ``tait/water``, ``tait/general
gamma``, ``cubic c3``, ``ideal/gas gamma`` (needs rheo/thermal's esph) and ``background p_b`` added to
a type's law; every type needs a law.  In pre_force (after fix rheo's density update) the pressure of
the owned and the ghost atoms is computed from their rho (LAMMPS computes the owned atoms' and forwards
it: the same numbers).  Units: pressure (force/length^(dim-1)).

Without ``pair_style rheo`` nothing reads the pressure; the fix then checks its arguments and runs
nothing (one note says so).  ``compute rheo/property/atom pressure`` recomputes p(rho) from the law as
LAMMPS does, with or without the pair style.
"""

from ..errors import DeckError
from ..state.fields import has_thermal
from .base import register
from .fix_rheo import RheoSolverFix


@register("fix", "rheo/pressure")
class FixRheoPressure(RheoSolverFix):
    """Pressure from density, per type range (rank-local, owned and ghost rows)."""

    field = "pressure"

    def __init__(self, sim, fid, group, args):
        super().__init__(sim, fid, group, args)
        from ..kernels.sph import eos, laws     # compiled only by scenes with this style
        self._eos = eos
        try:
            self.table = laws.parse_pressure(list(args), sim.ntypes, has_thermal(sim.atom_style))
        except DeckError as e:
            raise DeckError(f"fix rheo/pressure: {e}") from None

    def pressure_of(self, sim, rho, n, out):
        """p(rho) of rows [0, n) into ``out`` (the law of each row's type)."""
        eos = self._eos
        p = sim.particles
        rheo = self.rheo or sim.fix_by_style("rheo")[0]
        esph = p.esph if p.has("esph") else rho[:0]
        eos.pressure(rho=rho, esph=esph, mass=p.mass, atype=p.type, n=n, table=self.table, rho0=rheo.rho0,
                     csq=rheo.csq, out=out)

    def pre_force(self, sim):
        """p(rho) of the owned and the ghost rows: a ghost's rho (and type, mass, esph) is its
        owner's at this point (forwarded with the positions, and again after rho/sum), so it gets the
        value a forward of the owner's pressure would bring, bit for bit, without the message."""
        p = sim.particles
        self.pressure_of(sim, p.rho, p.nall, p.pressure)
