"""The timestep as an ordered list of passes, and the run loop that repeats it.

:class:`Step` is built at every run's set-up (:meth:`pshell.simulation.Simulation.setup`) from the
scene as it stands: the fixes' hooks in deck order (:data:`pshell.styles.base.FIX_HOOKS`, LAMMPS's
``Verlet::run`` order) and the named passes of the engine (neighbour check, forces, reverse
communication, bond bookkeeping, checks, outputs).  A hook no fix implements, or a pass a scene does
not need (no bond style), is left out of the list, so a timestep is one loop over bound methods: no
per-step look-up by name and no allocation.  ``python -m pshell --print-step DECK`` prints the list
(:meth:`Step.describe`).

The order, with LAMMPS's hook names (RHEO_SPEC section 2.1 is LAMMPS's own):

1. ``next step``: step += 1, time += dt;
2. ``initial_integrate`` fixes;
3. ``forward ghosts``: positions (and velocities, with bonds or ``comm_modify vel yes``) of the
   owners onto their ghosts; see below for why this comes before ``post_integrate``;
4. ``post_integrate`` fixes (``fix rheo/oxidation`` creates pending bonds);
5. ``neighbor``: the rebuild decision (one collective per step, which also carries the previous
   step's end-of-step flags and any fix's :meth:`~pshell.simulation.Simulation.request_rebuild`);
   on a rebuild the ``pre_exchange`` fixes, then wrap, migration, ghosts, lists, then the
   ``post_neighbor`` fixes;
6. ``pre_force`` fixes;
7. ``forces``: zero, pair style, bond style; 8. ``reverse comm``: ghost forces back to owners;
9. ``post_force`` fixes; 10. ``bond end_of_force`` (broken-bond records published at step % N == 0);
11. ``final_integrate`` fixes; 12. ``end_of_step`` fixes; 13. ``step checks`` (the end-of-step flags,
    reduced with the next step's collective); 14. ``output`` (thermo, dumps, restarts, the progress
    line).

LAMMPS forwards the ghosts inside its neighbour decision, after ``post_integrate``, so there a
``post_integrate`` fix reads ghost positions of the previous step: an owned-ghost pair then measures
a distance that depends on where the rank boundary lies.  pshell forwards them first, so bond creation
sees the same positions at every rank count (on a rebuild step the forward is repeated by the rebuild's
ghost exchange; rebuilds are rare in pshell, which creates bonds without one).
"""

import time
from functools import partial

from .styles.base import FIX_HOOKS, hook_calls

PROGRESS_SECONDS = 30.0   # a progress line when thermo has been silent this long


class StepPrinted(Exception):
    """Control flow of ``--print-step``: the deck stops at its first ``run`` once the passes are printed."""


def print_step(sim, where):
    """Print the passes ``run`` would execute now (rank 0; to the screen and the log), without set-up."""
    sim.out.print(f"pshell --print-step: the timestep of this scene {where}, in order (deck commands before "
                  f"it executed; no run set-up, no steps):")
    for line in Step(sim).describe():
        sim.out.print(line)
    sim.out.flush()


class HookPass:
    """The fixes implementing one hook, in deck order, timed as ``modify``."""

    def __init__(self, sim, hook):
        self.sim = sim
        self.hook = hook
        self.calls = hook_calls(sim.fixes, hook)
        self.fixes = [call.__self__ for call in self.calls]

    def timed(self):
        """The hook inside a timestep."""
        sim = self.sim
        t = sim.timers
        t.start("modify")
        for call in self.calls:
            call(sim)
        t.stop("modify")

    def run_untimed(self):
        """The hook outside a timestep (run set-up, or inside the neighbour pass's own timers)."""
        for call in self.calls:
            call(self.sim)


class Step:
    """The ordered passes of one timestep of ``sim`` (same on all ranks), and the run loop."""

    def __init__(self, sim):
        self.sim = sim
        self.hooks = {h: HookPass(sim, h) for h in FIX_HOOKS}
        self._pre_exchange, self._post_neighbor = self.hooks["pre_exchange"], self.hooks["post_neighbor"]
        self.passes = []      # (name, callable, what it does), in order
        self.last_print = 0.0
        self._add("next step", self.next_step, "step += 1, time += dt")
        self._add_hook("initial_integrate")
        xv = sim.comm_vel or sim.bond_style is not None
        extra = tuple(name for f in sim.fixes if hasattr(f, "ghost_fields") for name in f.ghost_fields(sim))
        self.ghost_fields = ("x", "v") + extra if extra else (("x", "v") if xv else ("x",))
        if extra:
            self._add("forward ghosts", self.forward_fields, f"owners' {', '.join(self.ghost_fields)} to their ghosts")
        else:
            self._add("forward ghosts", self.forward_xv if xv else self.forward_x,
                      "owners' x and v to their ghosts" if xv else "owners' x to their ghosts")
        self._add_hook("post_integrate")
        self._add("neighbor", self.neighbor,
                  "rebuild decision (the step's one collective); on a rebuild: pre_exchange fixes, wrap, "
                  "migrate, ghosts, lists, post_neighbor fixes" + self._fix_list("pre_exchange", "post_neighbor"))
        self._add_hook("pre_force")
        styles = [f"{kind} {style.style}" for kind, style in (("pair", sim.pair), ("bond", sim.bond_style))
                  if style is not None]
        self._add("forces", sim.apply_force_styles, ", ".join(["zero f"] + styles))
        self._add("reverse comm", sim.reverse_forces,
                  "ghost forces summed onto their owners" if sim.ghost_forces() else
                  "nothing to sum: the force styles leave no force on ghosts" +
                  (" (--check invariants only)" if sim.checks is not None else ""))
        self._add_hook("post_force")
        if sim.bond_style is not None:
            self._add("bond end_of_force", partial(sim.bond_style.end_of_force, sim),
                      "broken-bond records published at step % N == 0")
        self._add_hook("final_integrate")
        self._add_hook("end_of_step")
        self._add("step checks", sim.end_of_step_checks,
                  "error and stability flags, reduced with the next step's collective")
        self._add("output", self.output, "thermo, dumps, restart files due at this step")
        self._calls = tuple(call for _, call, _ in self.passes)

    def _add(self, name, call, what):
        self.passes.append((name, call, what))

    def _add_hook(self, hook):
        hp = self.hooks[hook]
        if hp.calls:
            self._add(hook, hp.timed, ", ".join(f"fix {f.id} {f.style}" for f in hp.fixes))

    def _fix_list(self, *hooks):
        named = [f"{h}: fix {f.id} {f.style}" for h in hooks for f in self.hooks[h].fixes]
        return f" ({'; '.join(named)})" if named else ""

    def names(self):
        """The pass names in order."""
        return [name for name, _, _ in self.passes]

    def describe(self):
        """The passes as numbered lines, for ``--print-step``."""
        return [f"{k:2d}. {name:<18} {what}" for k, (name, _, what) in enumerate(self.passes, 1)]

    # ---- the passes --------------------------------------------------------------------------------
    def next_step(self):
        sim = self.sim
        sim.step += 1
        sim.time += sim.dt

    def forward_x(self):
        t = self.sim.timers
        t.start("comm")
        self.sim.exchange.forward("x")
        t.stop("comm")

    def forward_xv(self):
        t = self.sim.timers
        t.start("comm")
        self.sim.exchange.forward(("x", "v"))
        t.stop("comm")

    def forward_fields(self):
        t = self.sim.timers
        t.start("comm")
        self.sim.exchange.forward(self.ghost_fields)
        t.stop("comm")

    def neighbor(self):
        sim = self.sim
        if sim.rebuild_due():
            self._pre_exchange.run_untimed()
            sim.rebuild(in_run=True)
            self._post_neighbor.run_untimed()

    def output(self):
        """Thermo, dumps and restarts due now; the progress line when thermo has been silent."""
        if output_step(self.sim):
            self.last_print = time.perf_counter()
        elif time.perf_counter() - self.last_print > PROGRESS_SECONDS:
            self.last_print = time.perf_counter()
            _progress(self.sim)

    # ---- the run loop ------------------------------------------------------------------------------
    def run(self, nsteps):
        """Outputs of the set-up step, then ``nsteps`` timesteps (collective)."""
        output_step(self.sim)
        self.last_print = time.perf_counter()
        calls = self._calls
        for _ in range(nsteps):
            for call in calls:
                call()
        self.sim.flush_checks()


def output_step(sim):
    """Thermo, dumps and restart files due at this step (collective).  Returns True if thermo printed."""
    t = sim.timers
    t.start("output")
    printed = False
    if sim.thermo.due(sim.step):
        sim.thermo.row()
        printed = True
    for d in sim.dumps:
        if d.due(sim):
            d.write(sim)
    if sim.restart_writer is not None:
        sim.restart_writer.maybe_write(sim)
    t.stop("output")
    return printed


def _progress(sim):
    """A line when thermo has been silent for PROGRESS_SECONDS: where the run is, its speed in
    steps per wall second since the run started, and the time left at that speed (rank 0 prints;
    a YAML comment under thermo_style yaml, so the YAML block stays readable)."""
    done = sim.step - sim.run_first
    total = sim.run_last - sim.run_first
    el = time.perf_counter() - sim.run_wall_start
    rate = done / el if el > 0 else 0.0
    eta = (total - done) / rate if rate > 0 else 0.0
    lead = "# " if sim.thermo.line == "yaml" else ""
    sim.out.print(f"{lead}  progress: step {sim.step} ({done}/{total}, {100.0 * done / max(total, 1):.0f}%), "
                  f"{el:.0f} s elapsed, {rate:.4g} steps/s, about {eta:.0f} s to go")
    sim.out.flush()
