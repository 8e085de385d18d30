"""The messages a fluid timestep sends at 2 ranks (docs/architecture.md, "One timestep"): what rides
another message must not come back as a message of its own.

The official oxidation deck (surface detection, shifting, rheo/oxidation, pair rheo/solid with
special-list weights, a dynamic group) is run for 30 steps with the MPI layer's two entry points
wrapped (``Parallel.start`` for the exchanges, ``Parallel._reduce`` for the reductions), each call
recorded with the pshell function that made it.  Three call sites that used to send a message of
their own every step must send none:

* ``SpecialWeights.sync`` (whether any rank has special-list breaks: rides the neighbour check, on
  every step but a run's first);
* ``RheoSPH.pre_force`` (the SPH gradients: ride the surface status message);
* ``FixRheoOxidation.post_force`` (the bond ends: ride the forces' reverse message);

and the reductions of a step are the neighbour check's and rheo/thermal's melt/freeze count.  The
surface-distance refresh is sent on the decks whose styles read what it carries, and not on the others."""

import os
import sys
from collections import Counter

import pytest

from lammps_refs import SHARED_REF
from pshell import Simulation
from pshell.parallel import comm as pcomm

DECK = os.path.join(SHARED_REF, "rheo", "oxidation", "in.rheo.oxidation.short")
STEPS = 30


def _deck(path=DECK):
    with open(path) as fh:
        return "\n".join(line for line in fh.read().splitlines() if not line.strip().startswith("run"))


def _caller():
    """'Class.method' of the nearest pshell frame outside the MPI layer (parallel/)."""
    frame = sys._getframe(2)
    while frame is not None:
        path = frame.f_code.co_filename
        if "pshell" in path and os.sep + "parallel" + os.sep not in path:
            return frame.f_code.co_qualname
        frame = frame.f_back
    return "?"


@pytest.mark.mpi(min_size=2)
def test_riding_messages_are_not_sent_on_their_own(rundir, monkeypatch):
    sim = Simulation.from_text(_deck() + "\nrun 5", log="none", screen=False)
    sent, reduced = Counter(), Counter()
    start, reduce = pcomm.Parallel.start, pcomm.Parallel._reduce

    def counting_start(self, requests):
        sent[_caller()] += 1
        return start(self, requests)

    def counting_reduce(self, value, op):
        reduced[_caller()] += 1
        return reduce(self, value, op)

    monkeypatch.setattr(pcomm.Parallel, "start", counting_start)
    monkeypatch.setattr(pcomm.Parallel, "_reduce", counting_reduce)
    sim.engine.passes.run(STEPS)
    monkeypatch.undo()
    sim.close()
    for site in ("SpecialWeights.sync", "RheoSPH.pre_force", "FixRheoOxidation.post_force"):
        assert sent[site] == 0, (site, dict(sent))
    assert reduced["RheoSPH.pre_force"] == reduced["FixRheoOxidation.post_force"] == 0, dict(reduced)
    # the first step of a run has no end-of-step flags pending (the run before flushed them): there,
    # and only there, sync reduces whether a rank has breaks itself
    assert reduced["SpecialWeights.sync"] == 1, dict(reduced)
    # what does send: the early fields, the step's forward, the surface message, the forces' reverse
    for site in ("RheoSPH.initial_integrate", "Step.forward_fields", "FixRheo.classify_surface",
                 "Simulation.reverse_forces"):
        assert sent[site] >= STEPS, (site, dict(sent))
    assert reduced["Simulation.rebuild_due"] == STEPS
    assert reduced["FixRheoThermal.post_integrate"] == STEPS


@pytest.mark.parametrize("example, deck, refresh", [
    ("oxidation", "in.rheo.oxidation.short", True),      # rheo/shell bonds and rheo/oxidation read them
    ("dam-break", "in.rheo.dam.break.short", False),     # nothing reads a ghost's LAYER or rsurface
    ("balloon", "in.rheo.balloon.short", False),
])
def test_surface_refresh_only_where_read(rundir, example, deck, refresh):
    """The refresh after the surface-distance pass is sent when a style reads ghosts' LAYER or rsurface
    before the next step's status forward (fix_rheo.reads_ghost_layers), and only then."""
    sim = Simulation.from_text(_deck(os.path.join(SHARED_REF, "rheo", example, deck)) + "\nrun 0", log="none",
                               screen=False)
    rheo = sim.engine.fix_by_style("rheo")[0]
    assert rheo.detect and rheo.refresh_layers is refresh
    sim.close()
