"""examples/oxidized_drop runs (serially and at 2 ranks) and its first phase is free fall.

Before the drop touches the floor (it starts 1.5 above the wall's reach and falls 1.25 in 500 steps),
every particle falls freely: vy = -g t and the top of the drop at y0 - g t^2/2 exactly (the pair
forces of a uniform drop cancel in the mean; each particle's vy is checked to 1e-9, the size of the
SPH pressure forces' effect on an individual particle over 500 steps, measured 2e-11).  The skin
must exist with oxidation and not without.
"""

import os

import numpy as np
from mpi4py import MPI

from pshell import Simulation

DECK = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "examples", "oxidized_drop",
                    "in.oxidized_drop")
G, DT = 1e-3, 0.1


def drop(skin):
    """The example deck set up (run 0) in the current directory (the test's scratch ``rundir``)."""
    with open(DECK) as fh:
        text = fh.read()
    return Simulation.from_text(text, log="none", screen=False, variables={"nsteps": "0", "skin": skin})


def test_free_fall_then_skin(rundir):
    sim = drop("all")
    top = sim.thermo("v_height")
    sim.run(500)
    t = 500 * DT
    v = sim.gather("v")
    if MPI.COMM_WORLD.rank == 0:
        assert np.max(np.abs(v[:, 1] + G * t)) < 1e-9
    # velocity Verlet is exact for constant acceleration: round-off only
    assert abs(sim.thermo("v_height") - (top - 0.5 * G * t * t)) < 1e-9
    assert sim.thermo("v_bonds") > 0


def test_no_skin_without_oxidation(rundir):
    sim = drop("none")
    sim.run(500)
    assert sim.thermo("v_bonds") == 0
