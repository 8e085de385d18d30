"""``fix rheo ... shift scale/cross/type SCALE CMIN WMIN`` (RHEO_SPEC 3.10 step 5) in whole runs.

The kernel itself is checked against an independent reference in tests/test_sph_shift_surface.py
(``test_cross_type_against_reference``: disordered 2D and 3D clouds of mixed types seen as one rank
of two).  Here:

* two 2D two-type decks of tests/data/cross_type (README there) against LAMMPS 22Jul2025u4's own
  1-rank dumps at steps 1, 10 and 100, matched by atom ID (decision P10), serially and at 2 ranks:
  ``in.cross_row`` (a row of atoms: both the normal correction and the isolation act, and LAMMPS's
  stale colour-gradient direction of issue 4770 is the true one there), ``in.cross_slab`` (a slab
  with free surfaces: the isolation acts next to surface detection, the normal correction never);
* the 2-rank run of the slab with the normal correction acting against the 1-rank run, and its
  restart continuation (bitwise);
* the keyword changes the result (scale 1 leaves vshift as without the keyword, bitwise; scale 0
  does not), and a deck without it pays nothing (no scratch fields);
* bad values stop at the fix command with one line naming file, line, command and what was expected.
"""

import os

import numpy as np
import pytest
from mpi4py import MPI

from pshell import Simulation
from pshell.errors import PshellError
from pshell.io.dumpfile import read_dump

HERE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "data", "cross_type")
DECKS = {"row": "in.cross_row", "slab": "in.cross_slab"}
FIX_VALUES = {"row": "scale/cross/type 0.2 0.01 0.14", "slab": "scale/cross/type 0.2 2.0 0.5"}
# pshell sums pairs in its own order (decision P13): each pair sum differs from LAMMPS's by
# round-off (~1e-16 relative a step), which 100 steps of a fluid grow to ~1e-14; 1e-12 of the field's
# largest magnitude leaves room and still fails at any real difference (one pair or one atom's
# correction missing moves v by 1e-4 of its scale).  A per-element relative tolerance would be
# meaningless for components that are zero to round-off (vy of the row, vshift of isolated atoms).
TOL = 1e-12


def deck_text(name, values=None):
    """The LAMMPS deck ``name`` without its run and dump lines (the test runs the steps itself);
    ``values`` replaces ``scale/cross/type S C W`` (None: as in the file; "" removes the keyword)."""
    with open(os.path.join(HERE, DECKS[name])) as fh:
        text = fh.read()
    if values is not None:
        assert FIX_VALUES[name] in text
        text = text.replace(FIX_VALUES[name], values)
    keep = [line for line in text.splitlines()
            if not line.startswith(("run", "dump", "variable        next"))]
    return "\n".join(keep) + "\n"


def reference(name):
    path = os.path.join(HERE, "dump." + DECKS[name][3:] + ".gz")
    return {step: (cols, rows) for step, cols, rows in read_dump(path)}


def state(sim):
    """id, x, v, rho and vshift (the decks' ``compute p ... rho shift/v/x shift/v/y``), 2D columns,
    gathered on rank 0."""
    out = {"id": sim.gather("id"), "x": sim.gather("x"), "v": sim.gather("v"), "rho": sim.gather("rho")}
    vs = [sim.gather("c_p[2]"), sim.gather("c_p[3]")]
    if MPI.COMM_WORLD.rank == 0:
        for k in ("x", "v"):
            out[k] = out[k][:, :2]
        out["vshift"] = np.column_stack(vs)
    return out


def fold_layer(status):
    return np.where(status & 8, (status & ~8) | 4, status)


def compare_with_lammps(got, cols, rows, what):
    rows = rows[np.argsort(rows[:, cols.index("id")])]
    assert np.array_equal(got["id"], rows[:, cols.index("id")].astype(np.int64)), f"{what}: atom IDs differ"
    for name, keys in (("x", ("x", "y")), ("v", ("vx", "vy")), ("rho", ("rho",)),
                       ("vshift", ("vshiftx", "vshifty"))):
        ref = rows[:, [cols.index(k) for k in keys]]
        ours = got[name].reshape(ref.shape)
        scale = np.max(np.abs(ref))
        assert scale > 0, f"{what}: {name} is zero in the reference"
        err = np.max(np.abs(ours - ref)) / scale
        assert err < TOL, f"{what}: {name} differs from LAMMPS by {err:.2e} of its largest value"


@pytest.mark.parametrize("name", sorted(DECKS))
def test_two_type_deck_matches_lammps_after_1_10_100_steps(name):
    ref = reference(name)
    sim = Simulation.from_text(deck_text(name), log="none", screen=False)
    sim.run(0)
    done = 0
    for step in (1, 10, 100):
        sim.run(step - done)
        done = step
        got = state(sim)
        status = sim.gather("status") if name == "slab" else None
        if MPI.COMM_WORLD.rank != 0:
            continue
        cols, rows = ref[step]
        compare_with_lammps(got, cols, rows, f"{name} step {step}")
        if status is not None:
            # identical once LAYER (8) is read as BULK (4): LAMMPS's binary marks LAYER from the first
            # atom of a half-list pair only (docs/commands.md, "LAYER labels"); LAYER feeds no shift
            rows = rows[np.argsort(rows[:, cols.index("id")])]
            theirs = rows[:, cols.index("status")].astype(np.int64)
            assert np.array_equal(fold_layer(status), fold_layer(theirs)), f"step {step}: status"
    if MPI.COMM_WORLD.rank == 0:
        # the keyword acted in this run: atoms isolated (vshift zero although they move)
        cols, rows = ref[100]
        vs = rows[:, [cols.index("vshiftx"), cols.index("vshifty")]]
        assert np.count_nonzero(np.all(vs == 0.0, axis=1)) > 0
    sim.close()


def run_state(text, steps):
    sim = Simulation.from_text(text, log="none", screen=False)
    sim.run(steps)
    got = state(sim)
    sim.close()
    return got


# the slab with cmin 0.05: the normal correction acts on the atoms next to the type interface
SLAB_NORMAL = "scale/cross/type 0.2 0.05 0.5"


@pytest.mark.mpi(min_size=2)
def test_two_ranks_agree_with_one_rank_with_the_normal_correction():
    """The slab with the normal correction acting, 100 steps on all ranks against the same deck on
    rank 0 alone.  Tolerance 1e-10 of each field's largest value: the two runs sum pairs across the
    rank boundary in another order (owned-ghost complement rows), round-off that 100 steps grow to
    ~1e-14 (decision P13's bound for pshell's rank counts)."""
    text = deck_text("slab", SLAB_NORMAL)
    many = run_state(text, 100)
    comm = MPI.COMM_WORLD
    one = None
    if comm.rank == 0:
        solo = Simulation.from_text(text, comm=MPI.COMM_SELF, log="none", screen=False)
        solo.run(100)
        one = state(solo)
        solo.close()
    comm.Barrier()
    if comm.rank != 0:
        return
    assert np.array_equal(many["id"], one["id"])
    for k in ("x", "v", "rho", "vshift"):
        err = np.max(np.abs(many[k] - one[k])) / np.max(np.abs(one[k]))
        assert err < 1e-10, f"{k}: 2 ranks differ from 1 rank by {err:.2e} of its largest value"


def test_scale_one_is_no_correction_and_scale_zero_changes_the_run():
    """With wmin below any wsame nothing is isolated; then scale 1 must give exactly the run without
    the keyword (its correction is vshift -= 0 * ...), and scale 0 (the normal part removed) a
    different one: the keyword is wired into the step."""
    plain = run_state(deck_text("slab", ""), 20)
    one = run_state(deck_text("slab", "scale/cross/type 1.0 0.05 -1"), 20)
    zero = run_state(deck_text("slab", "scale/cross/type 0.0 0.05 -1"), 20)
    if MPI.COMM_WORLD.rank != 0:
        return
    for k in ("x", "v", "rho", "vshift"):
        assert np.array_equal(one[k], plain[k]), k
    assert np.max(np.abs(zero["x"] - plain["x"])) > 1e-6
    assert np.max(np.abs(zero["vshift"] - plain["vshift"])) > 1e-2 * np.max(np.abs(plain["vshift"]))


def test_restart_continues_bitwise(rundir):
    """The slab with the normal correction: run 20 == run 10, write_restart, read_restart with the
    fixes redefined, run 10 -- bitwise (the cross-type sums are rebuilt every pre_force; the shift
    velocity they correct is in the file)."""
    from lammps_refs import run_deck
    body = deck_text("slab", SLAB_NORMAL)
    one = run_deck("one.in", {}, text=body + "run 20\n")
    first = run_deck("a.in", {}, text=body + "run 10\nwrite_restart cross.h5\n")
    fixes = "\n".join(f"fix {f.id} {f.group} {f.style} {' '.join(f.args)}" for f in first.sim.fixes)
    two = run_deck("b.in", {}, text=f"read_restart cross.h5\ntimestep {first.sim.dt!r}\n{fixes}\nrun 10\n")
    rows = []
    for session in (one, two):
        p = session.sim.particles
        got = session.sim.par.allgather_rows(p.pack(np.arange(p.nlocal)))
        rows.append(got[np.argsort(got["tag"])])
    for name in ("tag", "x", "v", "rho", "status", "vshift"):
        assert np.array_equal(rows[0][name], rows[1][name]), f"{name} differs after the restart"


def test_a_deck_without_the_keyword_allocates_nothing_for_it():
    sim = Simulation.from_text(deck_text("slab", ""), log="none", screen=False)
    sim.run(1)
    p = sim.engine.particles
    assert not any(p.has(f) for f in ("ct", "cgradt", "wsame"))
    sim.close()


SURF = "surface/detection coordination 22 8"
BAD = {   # the fix's keywords after "density 1.0 2.0"
    "too few": (f"{SURF} shift scale/cross/type 0.2 0.1", "expected shift scale/cross/type SCALE CMIN WMIN"),
    "none": (f"{SURF} shift scale/cross/type", "expected shift scale/cross/type SCALE CMIN WMIN"),
    "not a number": (f"shift scale/cross/type 0.2 abc 0.5 {SURF}",
                     "expected a number for fix rheo shift scale/cross/type cmin, got 'abc'"),
    "not finite": (f"shift scale/cross/type 0.2 0.1 inf {SURF}",
                   "expected a finite number for fix rheo shift scale/cross/type wmin, got 'inf'"),
    "a keyword in place of a value": (f"shift scale/cross/type 0.2 0.1 exclude/type 1 {SURF}",
                                      "expected a number for fix rheo shift scale/cross/type wmin"),
    "without shift": (f"scale/cross/type 0.2 0.1 0.5 {SURF}", "unknown keyword 'scale/cross/type'"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_cross_type_values_give_one_line_errors(case):
    keywords, fragment = BAD[case]
    text = deck_text("slab", "")
    old = f"density 1.0 2.0 shift  {SURF}"
    assert old in text
    text = text.replace(old, f"density 1.0 2.0 {keywords}")
    lineno = next(k for k, line in enumerate(text.splitlines(), 1) if line.startswith("fix             1 all rheo"))
    with pytest.raises(PshellError) as err:
        Simulation.from_text(text, log="none", screen=False)
    message = str(err.value)
    assert "\n" not in message
    assert f":{lineno}: fix" in message, message
    assert fragment in message, message
