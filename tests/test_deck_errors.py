"""Deck errors and deck-language features (the command line, ``if``, ``include``, ``&``, quotes,
``$`` substitution).

Error contract (pshell/cli.py, pshell/errors.py): a deck error prints ONE line on stderr,
``ERROR: FILE:LINE: COMMAND: what was expected``, and every rank exits with status 1, without a Python
traceback; under ``mpirun -n 2`` the whole job ends promptly (bound here: 20 s; a healthy run takes
~1.5 s, a hang in a collective would run into the 60 s MPIEXEC_TIMEOUT).

The subprocess tests run only in the serial suite (they launch their own ``mpirun``); the in-process
tests call ``pshell.cli.main`` or a Session on MPI.COMM_WORLD, so at 2 ranks they check that both
ranks raise the same error together and that features behave the same on every rank.
"""

import os
import sys
import time
from concurrent.futures import ThreadPoolExecutor

import pytest
from mpi4py import MPI

import conftest
from pshell import cli
from pshell.parallel.comm import Parallel
from pshell.session import Session

COMM = MPI.COMM_WORLD

HEADER = """units lj
atom_style atomic
region box block 0 4 0 4 0 4 units box
create_box 1 box
mass 1 1.0
"""
NHEAD = HEADER.count("\n")

# name: (deck lines after HEADER, line number of the error, command named, fragment of the message)
ERRORS = {
    "unknown_command": (["frobnicate 1 2"], 1, "frobnicate", "unknown command 'frobnicate'"),
    "not_implemented_fix": (["fix 1 all langevin 1.0 1.0 1.0 48279"], 1, "fix",
                            "pshell does not implement 'fix langevin'"),
    "not_implemented_command": (["minimize 1e-4 1e-6 100 1000"], 1, "minimize", "pshell does not implement"),
    "jump_to_missing_label": (["label here", "jump SELF nowhere"], 2, "jump", "label 'nowhere' not found"),
    "too_few_arguments": (["mass 1"], 1, "mass", "expected"),
    "pair_style_arguments": (["pair_style lj/cut"], 1, "pair_style", "expected one global cutoff"),
    "unknown_variable_in_print": (['print "value ${nope}"'], 1, "print", "nope"),
    "unknown_variable_in_if": (['if "${nope} > 1" then "print x"'], 1, "if", "nope"),
    "bad_expression": (["variable a equal 2*(3+"], 1, "variable", "2*(3+"),
    "missing_include": (["include no_such_file.in"], 1, "include", "no_such_file.in"),
    "unknown_group": (["velocity nogroup create 1.0 4928"], 1, "velocity", "nogroup"),
    "division_by_zero_in_print": (["variable z equal 1/0", 'print "z = ${z}"'], 2, "print",
                                  "division by zero"),
    "error_after_continuation": (["variable q equal &", "  2+3", "mass 1 &", "  1.0 2.0"], 3, "mass",
                                 "expected"),
    "error_inside_if_branch": (['if "1 > 0" then "frobnicate2"'], 1, "frobnicate2", "unknown command"),
    "comm_modify_balance_value": (["comm_modify balance maybe"], 1, "comm_modify", "balance"),
    "dump_every_variable": (["dump d all custom 10 d.txt id x", "dump_modify d every v_n"], 2, "dump_modify",
                            "pshell does not implement 'dump_modify every v_name"),
    # keywords that would change which atoms interact if honoured, refused instead of ignored
    "comm_modify_group": (["group low id 1", "comm_modify vel yes group low"], 2, "comm_modify",
                          "pshell does not implement 'comm_modify group low'"),
    "comm_modify_cutoff_multi": (["comm_modify cutoff/multi * 3.0"], 1, "comm_modify",
                                 "pshell does not implement 'comm_modify cutoff/multi'"),
    "indexed_variable": (["variable a equal 2", 'print "${a} $(v_a[1])"'], 2, "print",
                         "pshell does not implement 'v_a[1]'"),
    "neigh_modify_include": (["group low id 1", "neigh_modify every 1 include low"], 2, "neigh_modify",
                             "pshell does not implement 'neigh_modify include low'"),
}

# Substitution errors in an ordinary command: the message still names the command
SUBST_ERRORS = {
    "unknown_variable_in_command": (["mass 1 ${nope}"], 1, "mass", "nope"),
    "division_by_zero_in_command": (["variable z equal 1/0", "mass 1 ${z}"], 2, "mass", "division by zero"),
}

ALL_ERRORS = dict(ERRORS, **SUBST_ERRORS)


# the errors of the brief, also run as ``mpirun -n 2`` jobs (each costs ~1.4 s of start-up; every case
# runs at 2 ranks in-process in the MPI suite anyway)
TWO_RANK_JOBS = ("unknown_command", "not_implemented_fix", "too_few_arguments", "unknown_variable_in_print",
                 "bad_expression", "missing_include", "unknown_group", "division_by_zero_in_print")


def _params(names=None):
    out = []
    for name, case in ALL_ERRORS.items():
        if names is not None and name not in names:
            continue
        out.append(pytest.param(name, id=name))
    return out


def write_error_deck(directory, name):
    lines, rel, command, fragment = ALL_ERRORS[name][:4]
    path = os.path.join(directory, f"in.{name}")
    with open(path, "w") as fh:
        fh.write(HEADER + "\n".join(lines) + "\n" + 'print "not reached"\n')
    return f"in.{name}", NHEAD + rel, command, fragment


def check_error_output(stderr, deck, line, command, fragment):
    """stderr holds exactly one non-empty line: ERROR: deck:line: command: ...fragment..."""
    assert "Traceback" not in stderr, stderr
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, f"expected one line on stderr, got:\n{stderr}"
    msg = lines[0]
    # the command, then either ": " or its style words ("pair_style lj/cut: ...")
    prefix = f"ERROR: {deck}:{line}: {command}"
    assert msg.startswith(prefix) and msg[len(prefix)] in ": ", f"{msg!r} does not start with {prefix!r}"
    assert ": " in msg[len(prefix):] and fragment in msg[len(prefix):], f"{fragment!r} not in {msg!r}"


# ---- the command-line program, serially and at 2 ranks ---------------------------------------------------
_SERIAL_RUNS = {}


def serial_run(name, tmp_path_factory):
    """Result of ``python -m pshell in.NAME`` for error case NAME.  The first call runs every case,
    two at a time (python + numba start-up, ~0.6 s each, is CPU bound; this machine has 2 cores)."""
    if not _SERIAL_RUNS:
        base = tmp_path_factory.mktemp("deck_errors")

        def one(case):
            d = base / case
            d.mkdir()
            deck, line, command, fragment = write_error_deck(str(d), case)
            return case, (d, deck, line, command, fragment, conftest.run_pshell([deck], cwd=d, timeout=60))

        with ThreadPoolExecutor(max_workers=2) as pool:
            _SERIAL_RUNS.update(pool.map(one, ALL_ERRORS))
    return _SERIAL_RUNS[name]


@conftest.serial_only()
@pytest.mark.parametrize("name", _params())
def test_error_serial(name, tmp_path_factory):
    d, deck, line, command, fragment, proc = serial_run(name, tmp_path_factory)
    assert proc.returncode != 0
    assert "not reached" not in proc.stdout
    check_error_output(proc.stderr, deck, line, command, fragment)
    # the log file ends with the same error line
    log = (d / "log.pshell").read_text().splitlines()
    assert log[-1] == proc.stderr.strip().splitlines()[-1]


@conftest.serial_only()
@pytest.mark.parametrize("name", _params(TWO_RANK_JOBS))
def test_error_two_ranks_stops_the_job_promptly(name, tmp_path):
    deck, line, command, fragment = write_error_deck(str(tmp_path), name)
    t0 = time.monotonic()
    proc = conftest.run_pshell([deck], nprocs=2, cwd=tmp_path, timeout=60)
    elapsed = time.monotonic() - t0
    # 20 s: start-up of 2 ranks is ~1.5 s here; a rank left waiting in a collective would be killed
    # only by MPIEXEC_TIMEOUT (60 s) or _stop_together's 5 s abort (which the test then sees as
    # extra stderr lines)
    assert elapsed < 20.0, f"mpirun -n 2 took {elapsed:.1f} s"
    assert proc.returncode != 0
    assert "not reached" not in proc.stdout
    check_error_output(proc.stderr, deck, line, command, fragment)


# ---- the same errors in-process on MPI.COMM_WORLD (1 rank serially, 2 ranks in the MPI suite) -------------
@pytest.mark.parametrize("name", _params())
def test_error_in_process_all_ranks(name, rundir, capfd, monkeypatch):
    """cli.main on every rank returns 1 (all ranks raised the error together: one rank alone would
    make _stop_together abort the job); rank 0 prints the error line."""
    monkeypatch.setattr(sys, "excepthook", sys.excepthook)   # cli installs an abort hook at > 1 rank
    deck, line, command, fragment = write_error_deck(rundir, name) if COMM.Get_rank() == 0 else (None,) * 4
    deck, line, command, fragment = COMM.bcast((deck, line, command, fragment))
    rc = cli.main([deck, "-log", "none", "-screen", "none"])
    out, err = capfd.readouterr()
    rcs = COMM.allgather(rc)
    errs = COMM.allgather(err)
    assert rcs == [1] * COMM.Get_size()
    assert all(e == "" for e in errs[1:]), errs     # only rank 0 writes
    check_error_output(errs[0], deck, line, command, fragment)


def test_error_in_included_file_names_that_file(rundir, capfd, monkeypatch):
    monkeypatch.setattr(sys, "excepthook", sys.excepthook)
    if COMM.Get_rank() == 0:
        with open("in.main", "w") as fh:
            fh.write(HEADER + "include part.in\n")
        with open("part.in", "w") as fh:
            fh.write('print "in part"\nbogus_cmd 1\n')
    COMM.Barrier()
    rc = cli.main(["in.main", "-log", "none", "-screen", "none"])
    out, err = capfd.readouterr()
    assert rc == 1
    if COMM.Get_rank() == 0:
        check_error_output(err, "part.in", 2, "bogus_cmd", "unknown command")


# ---- command line -------------------------------------------------------------------------------------------
@conftest.serial_only()
def test_help(tmp_path):
    proc = conftest.run_pshell(["--help"], cwd=tmp_path, timeout=60)
    assert proc.returncode == 0
    assert proc.stdout.startswith("usage: python -m pshell")
    for option in ("-var", "-log", "-echo", "-screen", "--help"):
        assert option in proc.stdout
    assert proc.stderr == ""
    assert not os.path.exists(tmp_path / "log.pshell")       # --help runs nothing


@conftest.serial_only()
def test_version_names_the_stack_once_at_two_ranks(tmp_path):
    """--version prints pshell's version and whether h5py has MPI (read here from h5py itself), once
    (rank 0) at 2 ranks, and runs nothing."""
    import h5py

    import pshell
    proc = conftest.run_pshell(["--version"], nprocs=2, cwd=tmp_path, timeout=60)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    assert lines[0] == f"pshell {pshell.__version__}"
    assert proc.stdout.count("pshell ") == 1                  # printed by rank 0 only
    assert "2 ranks in this job" in proc.stdout
    assert ("built with MPI (parallel restarts work)" in proc.stdout) == bool(h5py.get_config().mpi)
    assert not os.path.exists(tmp_path / "log.pshell")


@conftest.serial_only()
def test_var_overrides_index_variable(tmp_path):
    """``-var a bar`` defines index variable a before the deck runs, so the deck's
    ``variable a index foo`` is ignored (LAMMPS semantics); without -var the deck's value holds."""
    (tmp_path / "in.var").write_text('variable a index foo\nvariable b index x y\nprint "a=${a} b=${b}"\n')
    plain = conftest.run_pshell(["in.var", "-log", "none"], cwd=tmp_path, timeout=60)
    over = conftest.run_pshell(["in.var", "-var", "a", "bar", "-var", "b", "7", "-log", "none"], cwd=tmp_path,
                               timeout=60)
    for p in (plain, over):
        assert p.returncode == 0, p.stderr
    assert plain.stdout.splitlines() == ["a=foo b=x"]
    assert over.stdout.splitlines() == ["a=bar b=7"]


# ---- deck-language features, in-process ------------------------------------------------------------------------
FEATURES = r'''variable a index foo
if "${a} == foo" then "print yes" else "print no"
if "${a} == bar" then "print second=bar" elif "${a} == foo" "print second=foo" else "print second=else"
variable n equal 2*3
print "six=$(2*3) n=${n} third=$(1/3:%.3f)"
variable m equal $(2*3)+1
print "m=${m}"
variable b equal &
  4+5
print "b=${b}"
region box block 0 $(2*2) 0 4 &
   0 4 units box
create_box 1 box
print "xhi=$(xhi)"
variable x equal 3
print "x=$x"
print 'single ${a}'
print """triple
quoted ${a}"""
print "hash # inside quotes"   # a comment with a "quote
variable s string "two words"
print "s=${s}"
include inc.part
print "c=${c}"
print "done"
'''
INCLUDED = 'print "from include a=${a}"\nvariable c equal 7\n'


def run_features(rundir, variables=None):
    if COMM.Get_rank() == 0:
        with open("inc.part", "w") as fh:
            fh.write(INCLUDED)
    COMM.Barrier()
    s = Session(Parallel(COMM), logfile="log.features", echo="none", screen=False, variables=variables)
    s.run_text(FEATURES, "in.features")
    s.finish()
    COMM.Barrier()
    with open(os.path.join(rundir, "log.features")) as fh:
        return fh.read().splitlines()


def test_deck_features(rundir):
    """if/elif/else, $(formula) with and without a format, & continuation (also inside a command's
    arguments), $x, single, double and triple quotes, # in quotes, include."""
    lines = [ln for ln in run_features(rundir) if not ln.startswith("Created") and "processor grid" not in ln]
    assert lines == ["yes", "second=foo", "six=6 n=6 third=0.333", "m=7", "b=9",
                     "xhi=4",                # region 0 $(2*2) ... continued on the next line
                     "x=3", "single foo", "triple", "quoted foo", "hash # inside quotes",
                     "s=two words", "from include a=foo", "c=7", "done"]


def test_deck_features_with_index_override(rundir):
    """A command-line index variable (Session variables = ``-var a bar``) takes the else/elif paths."""
    lines = run_features(rundir, variables={"a": ["bar"]})
    assert lines[:2] == ["no", "second=bar"]
    assert "from include a=bar" in lines


@pytest.mark.parametrize("a,expected", [("foo", "yes"), ("bar", "no"), ("foobar", "no")])
def test_if_string_comparison(a, expected, rundir):
    s = Session(Parallel(COMM), logfile="log.if", echo="none", screen=False, variables={"a": [a]})
    s.run_text('if "${a} == foo" then "print yes" else "print no"\n'
               'if "${a} != foo" then "print ne"\n', "in.if")
    s.finish()
    COMM.Barrier()
    with open(os.path.join(rundir, "log.if")) as fh:
        lines = fh.read().splitlines()
    assert lines == [expected] + (["ne"] if a != "foo" else [])


# ---- limits that legal decks must not hit (pshell/deck/limits.py) ---------------------------------------
def run_logged(text, name, files=None):
    """Run deck ``text`` on every rank with a log; ``files`` (name -> text) are written first by rank 0.
    Returns the log's lines."""
    if COMM.Get_rank() == 0:
        for fname, body in (files or {}).items():
            with open(fname, "w") as fh:
                fh.write(body)
    COMM.Barrier()
    s = Session(Parallel(COMM), logfile=f"log.{name}", echo="none", screen=False)
    s.run_text(text, name)
    s.finish()
    COMM.Barrier()
    with open(f"log.{name}") as fh:
        return fh.read().splitlines()


def test_include_chain_300_deep(rundir):
    """Each of 300 files includes the next, then prints after its include returns: the bottom prints
    first, then 300 ... 1 in reverse order, as nested includes do (no recursion limit is hit; the limit
    is MAX_NESTING = 1000 levels)."""
    depth = 300
    files = {f"chain{k}.inc": f"include chain{k + 1}.inc\nprint \"back in {k}\"\n" for k in range(1, depth + 1)}
    files[f"chain{depth + 1}.inc"] = 'print "bottom"\n'
    lines = run_logged('include chain1.inc\nprint "after"\n', "chain", files)
    assert lines == ["bottom"] + [f"back in {k}" for k in range(depth, 0, -1)] + ["after"]


def test_include_inside_if_runs_before_the_next_command(rundir):
    """``if ... then "include F" "print x"``: F runs completely before "print x", as in LAMMPS."""
    lines = run_logged('if "1 > 0" then "include part.inc" "print after"\nprint last\n', "ifinc",
                       {"part.inc": 'print "in part 1"\nprint "in part 2"\n'})
    assert lines == ["in part 1", "in part 2", "after", "last"]


def test_variable_chain_within_the_depth_limit(rundir):
    """60 equal-style variables each adding 1 to the previous one (below MAX_VARIABLE_DEPTH = 64)
    evaluate to 60; a long single-level sum of 5000 terms evaluates to 5000 (a loop, no recursion)."""
    chain = "variable v0 equal 0\n" + "".join(f"variable v{k} equal v_v{k - 1}+1\n" for k in range(1, 61))
    lines = run_logged(chain + 'print "${v60}"\nvariable s equal 0' + "+1" * 5000 + '\nprint "${s}"\n', "vchain")
    assert lines == ["60", "5000"]


@pytest.mark.parametrize("fmt", ["%g", "%.17g", "%10.4f", "%-12.6e", "%d", "%8i", "%ld", "x=%g%%", "%+.3E"])
def test_valid_formats_accepted(fmt):
    """Formats LAMMPS decks use pass the format check (pshell/deck/formats.py) unchanged."""
    from pshell.deck import formats
    assert formats.check_column_format(fmt, "test") == fmt


@pytest.mark.parametrize("style,scale,lo,hi", [("sc", 1.0, (0, 0, 0), (3, 3, 3)), ("fcc", 2.0, (-1.5, 0, 0.3), (4, 2, 5)),
                                               ("bcc", 0.7, (0, 0, 0), (1, 1, 1))])
def test_lattice_candidate_count_bounds_the_points(style, scale, lo, hi):
    """The count create_atoms checks against memory before generating points is an upper bound of the
    points generated, and equals the cells of the generated grid (one cell of margin on each side,
    counted here independently: floor(lo/a) - 1 .. ceil(hi/a) + 1 per axis, times the basis size)."""
    import math

    from pshell.geometry.lattice import Lattice
    lat = Lattice.from_args([style, str(scale)], "si", 3)
    count = lat.candidates_in_box(lo, hi)
    assert len(lat.points_in_box(lo, hi)) <= count
    a = lat.a
    cells = [math.ceil(hi[d] / a[d]) + 1 - (math.floor((lo[d] - 1e-6 * a[d]) / a[d]) - 1) + 1 for d in range(3)]
    assert count == cells[0] * cells[1] * cells[2] * len(lat.basis)


def test_memory_check_names_the_number_and_the_limit():
    """check_memory passes what fits and names both sizes when it does not (the limit is this node's
    MemAvailable, which is far below 10^20 bytes on any machine)."""
    from pshell.deck import limits
    from pshell.errors import DeckError
    par = Parallel(COMM)
    limits.check_memory(par, 1000, "a small thing")
    with pytest.raises(DeckError, match=r"a huge thing would need about 1e\+20 bytes of memory, more than the .* available"):
        limits.check_memory(par, 1e20, "a huge thing")


def test_ghost_layer_estimate_counts_the_sph_pair_table(monkeypatch):
    """A fluid scene's lists cost the SPH pair table too: with the machine's memory set just above
    what the plain lists of a scene need, the same scene with pair rheo is refused, without it passes
    (the numbers of limits.check_ghost_layer's estimate, computed here)."""
    import math
    from types import SimpleNamespace

    import numpy as np

    from pshell.deck import limits
    from pshell.errors import DeckError
    box = SimpleNamespace(dimension=3, prd=np.array([100.0, 100.0, 100.0]), periodic=[False, False, False])
    natoms = 1e6
    cutneigh = 3.3
    pairs = 0.5 * natoms * min(natoms, natoms / 1e6 * (4.0 / 3.0) * math.pi * cutneigh ** 3)
    plain = pairs * limits.BYTES_PER_PAIR                 # no ghosts: no periodic side
    monkeypatch.setattr(limits, "available_memory", lambda par: 1.5 * plain)
    par = SimpleNamespace(nodes=lambda: 1)
    sim = SimpleNamespace(box=box, natoms=natoms, neighbor=SimpleNamespace(skin=0.3), par=par, pair=None)
    limits.check_ghost_layer(sim, cutneigh, cutneigh)
    sim.pair = SimpleNamespace(style="rheo")
    with pytest.raises(DeckError, match="would need about"):
        limits.check_ghost_layer(sim, cutneigh, cutneigh)


def test_group_keywords_naming_all_are_accepted(rundir):
    """``comm_modify group all`` and ``neigh_modify include all`` are LAMMPS's defaults, so pshell
    accepts them (any other group is refused: the ERRORS cases above)."""
    from pshell.api import Simulation
    sim = Simulation.from_text(HEADER + "comm_modify group all vel yes\nneigh_modify include all every 2\n",
                               screen=False, log="none")
    assert sim.session.sim.comm_vel and sim.session.sim.neighbor.every == 2
    sim.close()
