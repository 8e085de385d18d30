"""Base classes and the registry of styles (pair, bond, fix, compute, dump), by LAMMPS name.

A style module defines a subclass, decorates it with ``@register(kind, name)``, and is imported by
:mod:`pshell.styles`; the deck commands ``pair_style``, ``bond_style``, ``fix``, ``compute`` and
``dump`` look the name up here.  A name LAMMPS has but pshell lacks is refused with "pshell does not
implement ...".
"""

from ..errors import DeckError, NotImplementedInPshell

REGISTRY = {"pair": {}, "bond": {}, "fix": {}, "compute": {}, "dump": {}}

# the points of a timestep where fixes act, in LAMMPS's order (verlet.cpp; pshell.step shows the passes)
FIX_HOOKS = ("initial_integrate", "post_integrate", "pre_exchange", "post_neighbor", "pre_force", "post_force",
             "final_integrate", "end_of_step")


def register(kind, name):
    """Class decorator: make a style available to the deck under its LAMMPS name."""
    def deco(cls):
        cls.style = name
        REGISTRY[kind][name] = cls
        return cls
    return deco


def hook_calls(fixes, hook):
    """The bound ``hook`` methods of ``fixes`` that implement it, in the given (deck) order: the one
    place where the timestep's hook calls are made (:mod:`pshell.step`)."""
    return [getattr(f, hook) for f in fixes if f.implements(hook)]


def lookup(kind, name):
    """The class registered for ``kind`` ``name``; a clear DeckError otherwise."""
    table = REGISTRY[kind]
    if name in table:
        return table[name]
    raise NotImplementedInPshell(f"{kind}{'_style' if kind in ('pair', 'bond') else ''} {name}",
                                 f"available: {', '.join(sorted(table))}")


class Fix:
    """A fix: hooks called at fixed points of the timestep (see :mod:`pshell.simulation`).

    Subclasses override any of the hook methods named in ``FIX_HOOKS`` (each takes the simulation;
    ``pre_exchange`` and ``post_neighbor`` run only on a timestep's neighbour rebuild, around it); only
    overridden hooks are called.  A fix that needs the neighbour lists rebuilt on this step calls
    :meth:`pshell.simulation.Simulation.request_rebuild` in a hook before the ``neighbor`` pass.  ``changes_forces`` marks fixes whose addition or removal invalidates the stored forces.
    """

    style = None
    changes_forces = False
    initial_integrate = None
    post_integrate = None
    pre_exchange = None
    post_neighbor = None
    pre_force = None
    post_force = None
    final_integrate = None
    end_of_step = None

    def __init__(self, sim, fid, group, args):
        self.id = fid
        self.group = group
        self.groupbit = sim.groups.bit(group)
        self.args = list(args)

    def implements(self, hook):
        return getattr(type(self), hook) is not None

    def init(self, sim):
        """Check settings before a run (collective)."""

    def setup(self, sim):
        """Called at the end of a run's set-up, after forces are valid."""

    def neighbor_cutoff(self):
        """Distance this fix needs in the neighbour list (length); 0 if none."""
        return 0.0

    # values for f_ID references (override as needed)
    def value(self, sim, index):
        raise DeckError(f"fix {self.id} ({self.style}) produces no global value")

    def peratom(self, sim):
        raise DeckError(f"fix {self.id} ({self.style}) produces no per-atom values")

    def local(self, sim):
        raise DeckError(f"fix {self.id} ({self.style}) produces no local values")

    def state(self):
        """Plain data for restarts (fixes with state override)."""
        return None

    def load_state(self, state):
        pass


class Compute:
    """A compute.  Flags say what it produces; methods are collective where they return global data.

    * ``scalar(sim)`` -> float (global) when ``has_scalar``;
    * ``vector(sim)`` -> 1-D array of ``vector_size`` (global) when ``vector_size``;
    * ``peratom(sim)`` -> (nlocal,) or (nlocal, peratom_cols) array (rank-local) when ``has_peratom``;
    * ``local(sim)`` -> (nrows,) or (nrows, local_cols) array (rank-local rows) when ``has_local``.

    ``extensive`` scalars/vectors are divided by the atom count under ``thermo_modify norm yes``.
    """

    style = None
    has_scalar = False
    vector_size = 0
    has_peratom = False
    peratom_cols = 0
    has_local = False
    local_cols = 0
    extensive = False

    def __init__(self, sim, cid, group, args):
        self.id = cid
        self.group = group
        self.groupbit = sim.groups.bit(group)
        self.args = list(args)

    def init(self, sim):
        pass
