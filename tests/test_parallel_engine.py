"""The parallel engine (SPEC 9): migration, ghost layers, half neighbour lists, rank independence.

The in-process tests run on MPI.COMM_WORLD: on 1 rank in the serial suite and on 2 ranks under
``mpirun -n 2 pytest --with-mpi``.  3 and 4 ranks run as subprocesses (``mpirun -n 3|4``) of the
script ``tests/mpi_scripts/engine_checks.py`` from serial-only tests.  All expectations are brute
force over the gathered global positions (see that module), never numbers pshell printed.

Scenarios (``engine_checks.SCENARIOS``): mostly an ideal gas (``pair_style zero``, so particles fly
on straight lines) with r.m.s. speed ~1700, i.e. ~9 length units per step of 0.005 -- more than any
box length here -- so every step moves particles across several bricks and periodic boundaries;
lists are rebuilt every step (``neigh_modify every 1 delay 0 check no``).  Boxes: an ordinary one, a
tiny one with the cutoff above half the box, one with the cutoff above the whole box length, a long
one whose brick width at 4 ranks is below the cutoff (multi-hop ghosts; at 2 ranks the tiny boxes
already need two hops), an fcc crystal at rest with lattice planes on the brick faces, fixed and
shrink-wrapped boundaries, and a 2d box.
"""

import json
import os
import subprocess
import time

import numpy as np
import pytest
from mpi4py import MPI

import conftest
from mpi_scripts import engine_checks as ec
from mpi_scripts.pshell_logs import thermo_rows

COMM = MPI.COMM_WORLD
HERE = os.path.dirname(os.path.abspath(__file__))
SCRIPT = os.path.join(HERE, "mpi_scripts", "engine_checks.py")


def _assert_no_problems(result):
    bad = {k: v for k, v in result.items() if v}
    assert not bad, json.dumps(bad, indent=1)


# ---- migration, ghosts and half lists at 1 (serial suite) and 2 ranks (MPI suite) ----------------------
@pytest.mark.parametrize("name", sorted(ec.SCENARIOS))
def test_migration_ghosts_half_list(name):
    """Every particle owned exactly once by the rank whose brick holds it, with its unwrapped
    position x0 + v t (all fields travel with it); ghosts complete within the ghost cutoff, as
    images of their owners; every pair within the neighbour cutoff in exactly one half list."""
    _assert_no_problems(ec.run_scenario(name))


def test_every_rank_owns_particles_at_two_ranks():
    """At 2 ranks the 'gas' scenario really is decomposed (both ranks own particles, the pair
    lists contain cross-rank pairs): otherwise the test above would be a serial test twice."""
    natoms = ec.SCENARIOS["gas"]["natoms"]
    s = ec.make_session()
    s.run_text(ec.scenario_deck(ec.SCENARIOS["gas"], nsteps=2), "gas")
    p = s.sim.particles
    counts = s.sim.par.allgather(p.nlocal)
    start, nbr = s.sim.neighbor_pairs()
    ghost_pairs = s.sim.par.allgather(int(np.count_nonzero(nbr[:start[p.nlocal]] >= p.nlocal)))
    s.close()
    assert sum(counts) == natoms
    assert all(c > 0 for c in counts), counts
    assert all(g > 0 for g in ghost_pairs), ghost_pairs


# ---- the checkers themselves catch faults (so the tests above can fail) ---------------------------------
def _gas_session(name="gas", nsteps=2):
    s = ec.make_session()
    s.run_text(ec.scenario_deck(ec.SCENARIOS[name], nsteps=nsteps), name)
    return s


def _ghost_near_owned(sim):
    """(owned row, ghost row) with the ghost within the ghost cutoff of the owned particle, or None."""
    p = sim.particles
    X = p.x[:p.nall]
    for i in range(p.nlocal):
        d = X[p.nlocal:] - X[i]
        close = np.flatnonzero(np.einsum("ij,ij->i", d, d) < sim.cutghost ** 2)
        if len(close):
            return i, p.nlocal + int(close[0])
    return None


@pytest.mark.parametrize("fault", ["moved_ghost", "duplicated_ghost"])
def test_ghost_checker_detects_faults(fault):
    s = _gas_session()
    sim = s.sim
    found = _ghost_near_owned(sim)
    # only the lowest rank with a suitable ghost is corrupted; the check is collective
    first = next(r for r, f in enumerate(sim.par.allgather(found is not None)) if f)
    if sim.par.rank == first:
        i, j = found
        p = sim.particles
        if fault == "moved_ghost":
            p.x[j] += 100.0
        else:
            p.append_ghosts(p.pack(np.array([j]), p.border_dtype))
    problems = ec.check_ghosts(sim)
    s.close()
    assert problems and any("missing" in m or "extra" in m for m in problems), problems


def test_half_list_checker_detects_missing_and_double_pairs():
    s = _gas_session()
    sim = s.sim
    p = sim.particles
    start, nbr = sim.neighbor_pairs()
    n = p.nlocal
    rows_with_pairs = np.flatnonzero(np.diff(start[:n + 1]) > 0)
    first = next(r for r, f in enumerate(sim.par.allgather(len(rows_with_pairs) > 0)) if f)
    results = []
    for fault in ("drop", "double"):
        s2, n2 = start[:n + 1].copy(), nbr[:start[n]].copy()
        if sim.par.rank == first:
            i = int(rows_with_pairs[0])
            k = int(start[i])
            if fault == "drop":
                n2 = np.delete(n2, k)
                s2[i + 1:] -= 1
            else:
                n2 = np.insert(n2, k, n2[k])
                s2[i + 1:] += 1
        sim.neighbor_pairs = lambda s2=s2, n2=n2: (s2, n2)
        results.append(ec.check_half_list(sim))
    s.close()
    assert any("missing" in m for m in results[0]), results[0]
    assert any("more than once" in m for m in results[1]), results[1]


def test_migration_checker_detects_faults():
    s = ec.make_session()
    s.run_text(ec.scenario_deck(ec.SCENARIOS["gas"], nsteps=0), "gas")
    before = ec.gather_owned(s.sim)
    s.run_text("run 2\n", "gas_run")
    elapsed = 2 * s.sim.dt
    wrong_v = before.copy()
    wrong_v["v"][5, 0] += 1.0e-3          # the position check must see 1e-5 over 2 steps
    wrong_image = before.copy()
    wrong_image["image"][7, 1] += 1       # a lost/doubled wrap: error of one box length
    missing = before[1:]
    p1 = ec.check_migration(s.sim, wrong_v, elapsed)
    p2 = ec.check_migration(s.sim, wrong_image, elapsed)
    p3 = ec.check_migration(s.sim, missing, elapsed)
    ok = ec.check_migration(s.sim, before, elapsed)
    s.close()
    assert ok == []
    assert any("unwrapped position" in m for m in p1), p1
    assert any("unwrapped position" in m for m in p2), p2
    assert any("count changed" in m for m in p3) and any("appeared" in m for m in p3), p3


# ---- 3 and 4 ranks ---------------------------------------------------------------------------------------
@conftest.serial_only()
@pytest.mark.parametrize("nprocs", [3, 4])
def test_engine_at_3_and_4_ranks(nprocs, tmp_path):
    """The same checks on 3 ranks (grid 3x1x1 or 1x1x3 ...) and 4 ranks (2x2x1, 4x1x1, 1x2x2):
    odd rank counts, several neighbours per direction, multi-hop ghosts in the long box."""
    env = dict(os.environ, MPIEXEC_TIMEOUT="100")
    cmd = [conftest.mpirun(), "-n", str(nprocs), conftest.PYTHON, SCRIPT]
    t0 = time.monotonic()
    proc = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, timeout=110, env=env)
    elapsed = time.monotonic() - t0
    assert proc.returncode == 0, proc.stderr[-3000:]
    data = json.loads(proc.stdout.strip().splitlines()[-1])
    assert data["nprocs"] == nprocs
    assert set(data["results"]) == set(ec.SCENARIOS)
    for name, result in data["results"].items():
        _assert_no_problems({f"{name}/{k}": v for k, v in result.items()})
    assert elapsed < 100


# ---- 1 rank and 2 ranks give the same thermo ----------------------------------------------------------------
LJ_DECK = """\
units lj
atom_style atomic
lattice fcc 0.8442
region box block 0 5 0 5 0 5
create_box 1 box
create_atoms 1 box
mass 1 1.0
velocity all create 1.44 87287 loop geom
pair_style lj/cut 2.5
pair_coeff 1 1 1.0 1.0 2.5
neighbor 0.3 bin
neigh_modify every 2 delay 0 check yes
fix 1 all nve
thermo_style custom step temp pe ke etotal press
thermo_modify format float %.17g
thermo 25
run 300
"""


@conftest.serial_only()
def test_thermo_one_rank_equals_two_ranks(tmp_path):
    """An LJ melt (500 atoms, 300 steps): every thermo value at 1 and 2 ranks agrees to 1e-12.

    Tolerance: |a - b| <= 1e-12 * max(|b|, scale of the column).  The decomposition changes only the
    order of floating-point sums (forces and energies): at step 0 the energies already differ by
    ~2e-13 relative (naive summation of ~12000 identical lattice pair terms), and the trajectory
    difference grows with the Lyapunov exponent over the 1.5 time units simulated, staying below
    ~1e-13.  The column scale (largest |value| of that column) is used because the pressure passes
    near zero, where a purely relative comparison would be meaningless.  A decomposition bug (a
    missing or doubled pair, a lost particle) changes pe by ~1e-4 or more."""
    for d in ("r1", "r2"):
        (tmp_path / d).mkdir()
        (tmp_path / d / "in.lj").write_text(LJ_DECK)
    p1 = conftest.run_pshell(["in.lj", "-screen", "none"], nprocs=1, cwd=tmp_path / "r1")
    p2 = conftest.run_pshell(["in.lj", "-screen", "none"], nprocs=2, cwd=tmp_path / "r2")
    assert p1.returncode == 0, p1.stderr
    assert p2.returncode == 0, p2.stderr
    h1, a = thermo_rows(tmp_path / "r1" / "log.pshell")
    h2, b = thermo_rows(tmp_path / "r2" / "log.pshell")
    assert h1 == h2 == ["Step", "Temp", "PotEng", "KinEng", "TotEng", "Press"]
    assert a.shape == b.shape == (13, 6)
    assert np.array_equal(a[:, 0], np.arange(0, 301, 25))
    log2 = (tmp_path / "r2" / "log.pshell").read_text()
    assert "on 2 procs" in log2 or "2 MPI" in log2     # the second run really used 2 ranks
    scale = np.max(np.abs(b), axis=0)
    bad = np.abs(a - b) > 1e-12 * np.maximum(np.abs(b), scale)
    assert not np.any(bad), f"1 vs 2 ranks differ at (row, col) {np.argwhere(bad)[:5].tolist()}:\n{a}\n{b}"
    # and the run is not trivial: the crystal melts (temperature drops to about half)
    assert 0.6 < a[-1, 1] < 0.85
