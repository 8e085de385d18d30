"""Per-atom fields: what each one is and how it travels, and the atom styles as lists of fields.

A :class:`Field` declares once its dtype and per-atom shape and how the particle store and the
exchanges treat it (LAMMPS's ``fields_*`` lists of ``atom_vec_*.cpp`` are the model):

=========== =================================================================================
flag        meaning
=========== =================================================================================
migrate     carried when its atom changes owner (LAMMPS ``fields_exchange``)
border      copied to the ghosts when the ghost layer is rebuilt (``fields_border``)
forward     sent to the ghosts every step by the scene's passes (``fields_comm``)
reverse     ghost contributions are summed back into the owners (``fields_reverse``)
restart     written to and read from restart files (``fields_restart``)
clear       zeroed at every force clear, before the force passes (``force_clear``)
=========== =================================================================================

pshell migrates and restarts every field of the store (LAMMPS does not migrate ``pressure`` or
``viscosity``, which it recomputes before use): a pass that reads a field before it is recomputed
then still gives results that do not depend on the rank count, and a restart continues bitwise.
``forward``, ``reverse`` and ``clear`` follow LAMMPS; the exchanges take explicit tuples of names
(:meth:`pshell.parallel.exchange.Exchange.forward`), the flags say which tuples a scene uses.

An atom style is a tuple of sub-styles (``hybrid`` lists several), each a list of field names;
:func:`style_fields` gives a style's fields.  Fixes and styles add their internal per-atom fields at
construction with one call, :meth:`pshell.state.particles.Particles.add_field`, e.g. fix rheo's
``coord`` and ``rsurface`` (:data:`RHEO_SURFACE`).

Units: ``rho`` mass/length^dim, ``drho`` its rate (mass/length^dim/time), ``pressure`` pressure,
``viscosity`` dynamic viscosity, ``temperature`` temperature, ``esph`` energy (LAMMPS's per-atom SPH
energy), ``heatflow`` energy/time, ``conductivity`` energy/(time length temperature); ``status`` is
the RHEO status word (:mod:`pshell.state.status`).
"""

import math

import numpy as np


class Field:
    """One per-atom array of the particle store: ``name``, numpy ``dtype``, per-atom ``shape`` and
    the flags of the module docstring."""

    __slots__ = ("name", "dtype", "shape", "migrate", "border", "forward", "reverse", "restart", "clear")
    FLAGS = ("migrate", "border", "forward", "reverse", "restart", "clear")

    def __init__(self, name, dtype, shape=(), *, migrate=True, border=False, forward=False, reverse=False,
                 restart=True, clear=False):
        self.name = name
        self.dtype = np.dtype(dtype)
        self.shape = tuple(shape)
        self.migrate = migrate
        self.border = border
        self.forward = forward
        self.reverse = reverse
        self.restart = restart
        self.clear = clear

    @property
    def width(self):
        """Numbers per atom (1 for a scalar field)."""
        return math.prod(self.shape)

    def spec(self):
        """The field as plain data (restart files store the list of them)."""
        d = {"name": self.name, "dtype": self.dtype.str, "shape": list(self.shape)}
        d.update({f: bool(getattr(self, f)) for f in self.FLAGS})
        return d

    @classmethod
    def from_spec(cls, d):
        return cls(d["name"], np.dtype(d["dtype"]), tuple(d["shape"]), **{f: bool(d[f]) for f in cls.FLAGS})

    def __eq__(self, other):
        return isinstance(other, Field) and self.spec() == other.spec()

    def __hash__(self):
        return hash(self.name)

    def __repr__(self):
        flags = " ".join(f for f in self.FLAGS if getattr(self, f))
        return f"Field({self.name} {self.dtype}{list(self.shape) if self.shape else ''} {flags})"


#: every field pshell knows, by name
KNOWN = {}


def declare(name, dtype, shape=(), **flags):
    """Add a field to :data:`KNOWN` (once; declaring it again identically returns the same field)."""
    f = Field(name, dtype, shape, **flags)
    old = KNOWN.get(name)
    if old is not None:
        if old != f:
            raise ValueError(f"per-atom field '{name}' declared twice with different layouts: {old} and {f}")
        return old
    KNOWN[name] = f
    return f


# ---- fields of every atom style ------------------------------------------------------------------------------
declare("tag", np.int64, border=True)                     # global id, 1-based
declare("type", np.int32, border=True)
declare("mask", np.int64, border=True)                    # group bits (bit 0: all)
declare("x", np.float64, (3,), border=True, forward=True)  # position (length), wrapped
declare("v", np.float64, (3,), border=True, forward=True)  # velocity; forwarded with comm_modify vel yes
declare("f", np.float64, (3,), reverse=True, clear=True)   # force; kept between runs and in restarts
declare("image", np.int32, (3,))                           # periodic image counts
declare("mass", np.float64, border=True)
declare("xhold", np.float64, (3,))                         # position at the last list build (skin check)
CORE = ("tag", "type", "mask", "x", "v", "f", "image", "mass", "xhold")

# ---- sub-styles ------------------------------------------------------------------------------------------------
# bond: the unwrapped reference position of ``bond_style`` (broken-bond records use it, also on ghosts)
declare("xref", np.float64, (3,), border=True)
# rheo (atom_vec_rheo.cpp); forward = fields_comm, reverse = fields_reverse, clear = force_clear
declare("status", np.int32, border=True, forward=True)
declare("rho", np.float64, border=True, forward=True)
declare("drho", np.float64, reverse=True, clear=True)
declare("pressure", np.float64)
declare("viscosity", np.float64)
# rheo/thermal adds (atom_vec_rheo_thermal.cpp)
declare("temperature", np.float64)
declare("esph", np.float64, border=True, forward=True)
declare("heatflow", np.float64, reverse=True, clear=True)
declare("conductivity", np.float64)

SUBSTYLES = {
    "atomic": (),
    "bond": ("xref",),
    "rheo": ("status", "rho", "drho", "pressure", "viscosity"),
    "rheo/thermal": ("status", "rho", "drho", "pressure", "viscosity", "temperature", "esph", "heatflow",
                     "conductivity"),
}

#: ``atom_style`` words -> (pshell name, sub-styles in command order)
ATOM_STYLES = {
    "atomic": ("atomic", ("atomic",)),
    "bond": ("bond", ("bond",)),
    "rheo": ("rheo", ("rheo",)),
    "rheo/thermal": ("rheo/thermal", ("rheo/thermal",)),
    "hybrid rheo bond": ("rheo/bond", ("rheo", "bond")),
    "hybrid bond rheo": ("bond/rheo", ("bond", "rheo")),
    "hybrid rheo/thermal bond": ("rheo/thermal/bond", ("rheo/thermal", "bond")),
    "hybrid bond rheo/thermal": ("bond/rheo/thermal", ("bond", "rheo/thermal")),
}
#: pshell name -> sub-styles
SUBSTYLES_OF = {name: subs for name, subs in ATOM_STYLES.values()}
#: pshell name -> the ``atom_style`` words
LAMMPS_NAME = {name: words for words, (name, _) in ATOM_STYLES.items()}

# ---- internal fields of fixes -----------------------------------------------------------------------------------
#: fix rheo surface detection: coordination number (owned rows complete) and the distance to the nearest
#: surface particle (length), both restarted (oxidation reads rsurface of the previous step)
RHEO_SURFACE = (declare("coord", np.int32), declare("rsurface", np.float64, border=True))


def substyles(style):
    """Sub-styles of pshell atom style ``style`` (``None``: atomic)."""
    return SUBSTYLES_OF[style or "atomic"]


def style_fields(style):
    """Field names of atom style ``style`` (``None``: atomic): the core fields, then each sub-style's
    in command order, each name once."""
    names = list(CORE)
    for sub in substyles(style):
        names.extend(n for n in SUBSTYLES[sub] if n not in names)
    return tuple(names)


def has_bonds(style):
    """True for atom styles with bonds (LAMMPS's ``rheo`` style has none)."""
    return "bond" in substyles(style)


def has_rheo(style):
    """True for atom styles with the RHEO fields (status, rho, ...; ``set ... rheo/status``, fix rheo)."""
    return any(s.startswith("rheo") for s in substyles(style))


def has_thermal(style):
    """True for atom styles with the rheo/thermal fields (temperature, esph, ...; ``set ... sph/e``)."""
    return "rheo/thermal" in substyles(style)
