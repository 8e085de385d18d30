"""Unit systems (``units lj`` and ``units si``): conversion constants and defaults, as in LAMMPS's
``update.cpp``."""

from .errors import DeckError, NotImplementedInPshell


class Units:
    """Constants of one unit style: ``boltz`` (energy/temperature), ``mvv2e`` (mass*velocity^2 to
    energy), ``ftm2v`` (force*time/mass to velocity), ``nktv2p`` (pressure conversion), plus the
    default timestep (time) and neighbour skin (length)."""

    def __init__(self, style, boltz, mvv2e, ftm2v, nktv2p, dt, skin):
        self.style = style
        self.boltz = boltz
        self.mvv2e = mvv2e
        self.ftm2v = ftm2v
        self.nktv2p = nktv2p
        self.dt = dt
        self.skin = skin


UNITS = {
    "lj": Units("lj", 1.0, 1.0, 1.0, 1.0, 0.005, 0.3),
    "si": Units("si", 1.380649e-23, 1.0, 1.0, 1.0, 1.0e-8, 0.001),
}

LAMMPS_UNIT_STYLES = ("real", "metal", "cgs", "electron", "micro", "nano")


def get_units(style):
    if style in UNITS:
        return UNITS[style]
    if style in LAMMPS_UNIT_STYLES:
        raise NotImplementedInPshell(f"units {style}", "supported: lj, si")
    raise DeckError(f"expected a unit style (lj or si), got '{style}'")
