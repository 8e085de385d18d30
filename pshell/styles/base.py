"""Base classes (bond style, fix, compute) and the registry of styles (pair, bond, fix, compute, dump), by
LAMMPS name.

A style module defines a subclass, decorates it with ``@register(kind, name)``, and is imported by
:mod:`pshell.styles`; the deck commands ``pair_style``, ``bond_style``, ``fix``, ``compute`` and
``dump`` look the name up here.  A name LAMMPS has but pshell lacks is refused with "pshell does not
implement ...".
"""

import numpy as np

from ..errors import DeckError, NotImplementedInPshell
from ..kernels import shell as kshell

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
    # the fix evaluates deck expressions of its own during a run (fix print's text, fix ave/time's
    # inputs, a dynamic group's variable), so it may read a thermo keyword such as press on the steps
    # of evaluates_at; a fix with a v_name argument may at any step (Simulation.virial_every_step)
    evaluates_expressions = False
    # a method (sim) -> float64 (nall,) array filled after the force styles, which the forces' reverse
    # message sums onto the owners before post_force (Simulation.reverse_forces); None: none
    force_reverse_rider = None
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

    def evaluates_at(self, step):
        """Whether a fix with ``evaluates_expressions`` may evaluate them in a hook of timestep ``step``
        (default: on every step)."""
        return True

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


class BondStyle:
    """A bond style: settings from ``bond_style``, coefficients per bond type from ``bond_coeff``.

    ``history`` declares the per-bond columns the style keeps in the bond table besides tag1, tag2 and
    btype (name -> numpy dtype; :mod:`pshell.state.bonds`): each style declares them to the table when
    it is defined, so the table carries the union of the columns of the scene's styles.  ``owns[t]`` is 1 for the bond types this style computes
    (every type for a plain style; the types ``bond_coeff`` gave it under ``bond_style hybrid``), so
    a style's kernel skips bonds of other styles' types.  ``records`` is the scene's one broken-bond
    record buffer (:class:`pshell.styles.broken_records.BrokenBondRecords`), shared by the sub-styles
    of a hybrid.  Methods taking ``sim`` and not marked collective are rank-local.
    """

    style = None
    history = {}

    def __init__(self, sim, args, in_hybrid=False):
        self.args = list(args)
        n = sim.nbondtypes
        self.setflag = np.zeros(n + 1, dtype=bool)
        self.owns = np.full(n + 1, 0 if in_hybrid else 1, dtype=np.int8)
        self.records = None        # a plain style makes it; a hybrid makes one for its sub-styles
        sim.bonds.declare(self.history, self.style)

    def style_of_type(self, t):
        """The style that computes bonds of type ``t`` (None: ``none`` under hybrid)."""
        return self

    def subs(self):
        """The styles that compute bonds (itself; a hybrid's sub-styles in the order of its line)."""
        return [self]

    def same_settings(self, other):
        return type(self) is type(other) and self.args == other.args

    def adopt(self, old):
        """Keep what a re-issued ``bond_style`` must not reset: the unpublished records and counts,
        and the coefficients of the types whose style stays the same (:meth:`adopt_coeffs`)."""
        self.records.adopt(old.records)
        for sub in self.subs():
            for was in old.subs():
                if type(was) is type(sub):
                    sub.adopt_coeffs(was)

    def adopt_coeffs(self, old):
        """Take the coefficients of ``old``, a definition of the same style."""

    def coeff_values(self, t):
        """The ``bond_coeff`` arguments of type ``t`` after the type, as numbers or words (write_data;
        the type must have coefficients)."""
        return [self.k[t], self.ecrit[t], self.gamma[t]]

    def init(self, sim):
        """Before a run (collective): every bond type in use has coefficients, the style's own
        checks (:meth:`init_style`), the broken-bond records' fix and log."""
        self.check_used_types(sim)
        self.init_style(sim)
        self.records.init(sim)

    def init_style(self, sim):
        """The style's own checks and set-up before a run (collective)."""

    def check_used_types(self, sim):
        """Every bond type present in the table has coefficients (collective)."""
        b = sim.bonds
        used = np.unique(b.btype[:b.n][b.btype[:b.n] > 0]).astype(np.int64)
        used = np.unique(sim.par.allgather_rows(used))
        for t in used:
            if not self.setflag[t]:
                raise DeckError(f"bond type {int(t)} has bonds but no bond_coeff")

    def max_stretch(self):
        """Largest length / reference length a bond of this style survives (dimensionless)."""
        return 1.0

    def reach(self, sim):
        """Longest bond possible (length): the longest creation distance times :meth:`max_stretch`
        (collective); the ghost cutoff covers it."""
        return sim.par.max(sim.max_bond_created) * self.max_stretch()

    def elastic_energy(self, b, rows, r):
        """Elastic energy of table rows ``rows`` at lengths ``r`` (energy); 0 unless overridden."""
        return np.zeros(len(rows))

    def compute(self, sim, tick):
        """Forces of this style's bonds (rank-local); ``tick`` is False at run set-up."""
        raise NotImplementedError

    def add_virial(self, sim):
        """Add the virial of the last force call to ``sim.tally`` from the bond table's ``fbond``
        (rank-local; see :meth:`pshell.simulation.Simulation.local_tally`)."""
        b = sim.bonds
        kshell.bond_virial(sim.particles.x, b.i1, b.i2, b.fbond, b.n, sim.tally)
        self.add_energy(sim)

    def add_energy(self, sim):
        """Add this style's bond energy of the last force call to ``sim.tally[7]`` (rank-local,
        energy units; called with :meth:`add_virial`); none unless overridden (rheo/shell tallies 0,
        as LAMMPS)."""

    def check_network(self, sim):
        """Stability checks of the bond network at a rebuild and run set-up (collective)."""

    def end_of_force(self, sim):
        """Publish the interval's broken-bond records when ``step % N == 0`` (collective)."""
        if sim.step % self.records.every == 0:
            self.records.publish(sim)

    def finish(self, sim):
        """End of the deck: records never published go to the log (collective)."""
        self.records.publish(sim, visible=False)

    def state(self):
        return {"style": self.style, "args": self.args}

    def load_state(self, s):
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
