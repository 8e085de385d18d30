"""The timestep as an ordered list of passes (pshell.step) against LAMMPS's order (RHEO_SPEC 2.1).

The reference order is written here from RHEO_SPEC section 2.1 (LAMMPS ``Verlet::run``):
initial_integrate, post_integrate, the neighbour decision (pre_exchange and post_neighbor around a
rebuild), force clear, pre_force, pair + bond forces + reverse communication, post_force,
final_integrate, end_of_step, output; fixes inside a hook in definition order.  The full RHEO order
(fix rheo's passes) comes with the fluid.
"""

import re

import numpy as np
import pytest
from mpi4py import MPI

from conftest import run_pshell, serial_only
from pshell.parallel.comm import Parallel
from pshell.session import Session
from pshell.step import Step
from pshell.styles.base import Fix

COMM = MPI.COMM_WORLD

# RHEO_SPEC 2.1, in order; pshell's own passes (next step, forward ghosts, bond end_of_force, step
# checks) sit between these and are not LAMMPS hooks
LAMMPS_ORDER = ["initial_integrate", "post_integrate", "neighbor", "pre_force", "forces", "reverse comm",
                "post_force", "final_integrate", "end_of_step", "output"]

# a shell-only scene using every hook a pshell fix implements today
SHELL_SCENE = """
units lj
atom_style hybrid rheo bond
boundary p p p
comm_modify vel yes
lattice sc 1.0
region box block 0 6 0 6 0 6
create_box 1 box bond/types 1 extra/bond/per/atom 12 extra/special/per/atom 30
create_atoms 1 box
mass 1 1.0
set group all rheo/status 0
pair_style zero 1.5 nocoeff
pair_coeff * *
create_bonds many all all 1 0.9 1.1
bond_style rheo/shell t/form 0.01
bond_coeff 1 1.0 0.1 0.1
velocity all create 0.001 12345 loop geom
fix 1 all rheo 1.5 quintic 0 surface/detection coordination 20 4
fix 2 all rheo/viscosity * constant 0.1
fix 3 all rheo/pressure * linear
fix 4 all rheo/oxidation 1.1 1 0.5
region lo block INF INF INF INF INF 1
group lo region lo
fix 5 lo setforce 0.0 0.0 0.0
fix 6 all print 10 "a line" screen no
fix 7 lo setforce NULL NULL 0.0
timestep 0.01
"""

# the fixes of each hook in SHELL_SCENE, in deck order (from the styles' own hooks: fix rheo integrates
# and detects the surface, oxidation creates bonds, setforce edits forces, print writes at end_of_step)
SHELL_HOOKS = {"initial_integrate": ["1"], "post_integrate": ["4"], "pre_force": ["1"], "post_force": ["5", "7"],
               "final_integrate": ["1"], "end_of_step": ["6"]}


def session():
    return Session(Parallel(COMM), logfile="none", echo="none", screen=False)


def in_lammps_order(names):
    """The LAMMPS passes among ``names`` keep RHEO_SPEC 2.1's order, and none is missing."""
    seen = [n for n in names if n in LAMMPS_ORDER]
    return seen == [n for n in LAMMPS_ORDER if n in seen]


def test_shell_scene_passes_in_lammps_order():
    s = session()
    try:
        s.run_text(SHELL_SCENE, "in.shell")
        step = Step(s.sim)
    finally:
        s.close()
    names = step.names()
    assert in_lammps_order(names)
    assert [n for n in names if n in LAMMPS_ORDER] == LAMMPS_ORDER       # every hook of this scene is there
    assert names.index("forward ghosts") < names.index("post_integrate")  # pshell: fresh ghosts (module doc)
    for hook, ids in SHELL_HOOKS.items():
        assert [f.id for f in step.hooks[hook].fixes] == ids, hook
    assert not step.hooks["pre_exchange"].fixes and not step.hooks["post_neighbor"].fixes


@serial_only()
def test_print_step_cli(tmp_path):
    """``--print-step`` stops at the first run: exit 0, the numbered passes, no step taken."""
    deck = tmp_path / "in.shell"
    deck.write_text(SHELL_SCENE + "thermo 1\nrun 5\nrun 5\n")
    proc = run_pshell(["--print-step", str(deck), "-log", "none"], cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    lines = [ln for ln in proc.stdout.splitlines() if re.match(r"^\s*\d+\. ", ln)]
    names = [re.match(r"^\s*\d+\. (\S+(?: \S+)?)\s{2,}", ln).group(1) for ln in lines]
    assert [int(ln.split(".")[0]) for ln in lines] == list(range(1, len(lines) + 1))
    assert in_lammps_order(names) and [n for n in names if n in LAMMPS_ORDER] == LAMMPS_ORDER
    hook_line = {n: ln for n, ln in zip(names, lines)}
    assert re.search(r"fix 5 setforce, fix 7 setforce$", hook_line["post_force"])
    assert "Loop time" not in proc.stdout and "Step" not in proc.stdout


class Recorder(Fix):
    """Records (step, hook, fix id) for every hook; asks for a rebuild in post_integrate at ``ask``
    (on rank ``asker`` only: any rank asking is enough)."""

    style = "test/record"

    def __init__(self, sim, fid, log, ask=(), asker=0):
        super().__init__(sim, fid, "all", [])
        self.log, self.ask, self.asker = log, ask, asker

    def _rec(self, sim, hook):
        self.log.append((sim.step, hook, self.id))

    def initial_integrate(self, sim):
        self._rec(sim, "initial_integrate")

    def post_integrate(self, sim):
        self._rec(sim, "post_integrate")
        if sim.step in self.ask and sim.par.rank == self.asker:
            sim.request_rebuild()

    def pre_exchange(self, sim):
        self._rec(sim, "pre_exchange")

    def post_neighbor(self, sim):
        self._rec(sim, "post_neighbor")

    def pre_force(self, sim):
        self._rec(sim, "pre_force")

    def post_force(self, sim):
        self._rec(sim, "post_force")

    def final_integrate(self, sim):
        self._rec(sim, "final_integrate")

    def end_of_step(self, sim):
        self._rec(sim, "end_of_step")


LJ = """
units lj
lattice fcc 0.8442
region box block 0 4 0 4 0 4
create_box 1 box
create_atoms 1 box
mass 1 1.0
pair_style lj/cut 2.5
pair_coeff 1 1 1.0 1.0
velocity all create 0.01 4928 loop geom
fix 1 all nve
neighbor 0.3 bin
neigh_modify every 1 delay 10 check yes
timestep 0.001
thermo 100
"""


@pytest.mark.parametrize("asker", [0, COMM.Get_size() - 1])
def test_hook_calls_and_requested_rebuild(rundir, asker):
    """Each step calls the hooks in LAMMPS's order, fixes in deck order; a rebuild requested in
    post_integrate by one rank happens on that same step on every rank (despite ``delay 10``), with
    pre_exchange and post_neighbor around it, and only then."""
    log = []
    s = Session(Parallel(COMM), logfile="log.rec", echo="none", screen=False)
    try:
        s.run_text(LJ, "in.lj")
        sim = s.sim
        sim.fixes += [Recorder(sim, "a", log, ask=(3,), asker=asker), Recorder(sim, "b", log)]
        s.run_text("run 6 post no\n", "in.run")
        builds = sim.nbuilds
        s.finish()
    finally:
        s.close()
    hooks = ["initial_integrate", "post_integrate", "pre_force", "post_force", "final_integrate", "end_of_step"]
    setup = [(0, "pre_force", "a"), (0, "pre_force", "b"), (0, "post_force", "a"), (0, "post_force", "b")]
    expect = list(setup)
    for step in range(1, 7):
        for h in hooks:
            expect += [(step, h, "a"), (step, h, "b")]
            if step == 3 and h == "post_integrate":
                expect += [(3, "pre_exchange", "a"), (3, "pre_exchange", "b"),
                           (3, "post_neighbor", "a"), (3, "post_neighbor", "b")]
    assert log == expect
    # the set-up build and the requested one; LJ at T = 0.01 moves far less than skin/2 in 6 steps
    assert builds == 2
    assert np.all(np.array(COMM.allgather(builds)) == builds)
