"""LAMMPS habits (docs/commands.md): a deck on standard input, label/jump/next loops, f_ID[*] / c_ID[*]
of fixes and computes defined after the dump, fix ave/time, fix print, thermo_style yaml,
cpuremain and the progress line.

Expected values come from LAMMPS's documented semantics and from independent calculations: time
averages are recomputed with numpy from the per-step values that thermo prints (older, separate
code), the broken-bond record from the straight-line motion of a pair with no force, the YAML block
is parsed with the yaml module when it is installed (else matched line by line against LAMMPS's
documented layout).  In-process tests run on MPI.COMM_WORLD, so at 2 ranks they check that every
rank agrees.
"""

import io
import os
import re
import subprocess

import numpy as np
import pytest
from mpi4py import MPI

from conftest import PYTHON, ROOT, mpirun, serial_only
from pshell import step as step_passes
from pshell.deck import reader
from pshell.errors import DeckError
from pshell.parallel.comm import Parallel
from pshell.session import Session

COMM = MPI.COMM_WORLD

LJ = """units lj
atom_style bond
boundary p p p
lattice sc 1.0
region box block 0 4 0 4 0 4
create_box 1 box bond/types 1
create_atoms 1 box
mass 1 1.0
pair_style lj/cut 1.5
pair_coeff 1 1 1.0 1.0
velocity all create 0.5 4928 loop geom
fix 1 all nve
timestep 0.002
"""


def run_deck(text, log="log.habits"):
    """Run ``text`` in-process, quietly, logging to ``log``; returns the log's lines (all ranks)."""
    s = Session(Parallel(COMM), logfile=log, echo="none", screen=False)
    try:
        s.run_text(text, "in.habits")
        s.finish()
    finally:
        s.close()
    COMM.Barrier()
    with open(log) as fh:
        return fh.read().splitlines()


def deck_error(text):
    s = Session(Parallel(COMM), logfile="none", echo="none", screen=False)
    try:
        with pytest.raises(DeckError) as err:
            s.run_text(text, "in.habits")
    finally:
        s.close()
    return str(err.value)


def thermo_rows(lines):
    """Numeric rows of every thermo block of a log: from a header starting with Step to the run's
    "Loop time" line, skipping the other lines printed meanwhile (fix print, progress)."""
    rows, inside = [], False
    for ln in lines:
        if ln.split()[:1] == ["Step"]:
            inside = True
        elif ln.startswith("Loop time"):
            inside = False
        elif inside:
            try:
                rows.append([float(w) for w in ln.split()])
            except ValueError:
                pass
    return np.array(rows)


# ---- standard input -----------------------------------------------------------------------------------
LOOP_DECK = """variable a loop 3
label top
print "iteration $a"
next a
jump SELF top
print "done"
"""


@serial_only()
@pytest.mark.parametrize("nprocs", [1, 2])
def test_deck_on_standard_input(tmp_path, nprocs):
    """``python -m pshell < in.deck`` and ``mpirun -n 2 python -m pshell < in.deck``: the deck runs
    once (rank 0 reads it, every rank executes it), and jump SELF works on it."""
    deck = tmp_path / "in.loop"
    deck.write_text(LOOP_DECK + "frobnicate\n")
    cmd = [PYTHON, "-m", "pshell", "-log", "none"]
    if nprocs > 1:
        cmd = [mpirun(), "-n", str(nprocs)] + cmd
    env = dict(os.environ, PYTHONPATH=ROOT, MPIEXEC_TIMEOUT="120")
    with open(deck) as stdin:
        out = subprocess.run(cmd, stdin=stdin, cwd=tmp_path, capture_output=True, text=True, timeout=130, env=env)
    assert out.stdout.splitlines() == ["iteration 1", "iteration 2", "iteration 3", "done"]
    assert out.returncode == 1
    assert out.stderr.strip() == "ERROR: stdin:7: frobnicate: unknown command 'frobnicate'"


class FakeStdin(io.TextIOWrapper):
    """A text stream on a pipe's read end, standing in for sys.stdin."""


@pytest.mark.parametrize("content, expect", [
    (b"print hello\n", "print hello\n"),     # a deck: read to the end
    (b"", None),                             # closed and empty (< /dev/null, a batch job)
    (b"  \n\n", None),                       # blank
    (None, None),                            # a pipe nobody writes to (a terminal behind mpirun)
])
def test_stdin_rule(monkeypatch, content, expect):
    rfd, wfd = os.pipe()
    if content is not None:
        os.write(wfd, content)
        os.close(wfd)
    monkeypatch.setattr(reader.sys, "stdin", FakeStdin(io.FileIO(rfd, "r")))
    try:
        assert reader.stdin_deck(Parallel(COMM), wait=0.2) == expect
    finally:
        if content is None:
            os.close(wfd)


def test_terminal_stdin_is_not_a_deck(monkeypatch):
    class Terminal:
        def isatty(self):
            return True
    monkeypatch.setattr(reader.sys, "stdin", Terminal())
    assert reader.stdin_deck(Parallel(COMM), wait=0.1) is None


# ---- label / jump / next --------------------------------------------------------------------------------
def printed(lines):
    return [ln for ln in lines if ln.startswith("> ")]


def test_loop_with_index_and_loop_variables(rundir):
    text = """variable n loop 3
label outer
variable w index a b
label inner
print "> $n $w"
next w
jump SELF inner
next n
jump SELF outer
variable p loop 8 10 pad
print "> pad $p"
next p
print "> pad $p"
print "> end"
"""
    # LAMMPS: an exhausted variable is deleted, so the inner loop restarts at 'a' for each n
    assert printed(run_deck(text)) == ["> 1 a", "> 1 b", "> 2 a", "> 2 b", "> 3 a", "> 3 b",
                                       "> pad 08", "> pad 09", "> end"]


def test_jump_out_of_a_loop_keeps_the_variable(rundir):
    """LAMMPS's documented loop with an exit: 'if ... then \"jump SELF break\"' leaves a at 6."""
    text = """variable a loop 10
label loop
print "> A = $a"
if "$a > 5" then "jump SELF break"
next a
jump SELF loop
label break
print "> ALL DONE at $a"
"""
    assert printed(run_deck(text)) == [f"> A = {i}" for i in range(1, 7)] + ["> ALL DONE at 6"]


def test_next_moves_several_variables_and_stops_at_the_shortest(rundir):
    text = """variable a index x y z
variable b index 1 2
label l
print "> $a$b"
next a b
jump SELF l
print "> after"
"""
    assert printed(run_deck(text)) == ["> x1", "> y2", "> after"]


def test_jump_to_another_file_and_label(rundir):
    if COMM.Get_rank() == 0:
        with open("in.second", "w") as fh:
            fh.write('print "> skipped"\nlabel here\nprint "> in second"\n')
    COMM.Barrier()
    text = 'print "> first"\njump in.second here\nprint "> never"\n'
    assert printed(run_deck(text)) == ["> first", "> in second"]


def test_jump_errors_name_the_jump_line(monkeypatch):
    msg = deck_error("label a\nprint x\njump SELF b\n")
    assert msg == "in.habits:3: jump: label 'b' not found in in.habits"
    msg = deck_error("jump no_such_file.in\n")
    assert msg.startswith("in.habits:1: jump: cannot open 'no_such_file.in'")
    monkeypatch.setattr(reader, "MAX_JUMPS", 50)
    msg = deck_error("variable x equal 1\nlabel spin\njump SELF spin\n")
    assert msg.startswith("in.habits:3: jump: more than 50 jumps: an endless loop?")
    assert "next: variable 'x' is equal-style" in deck_error("variable x equal 1\nnext x\n")
    assert "next: no variable 'q'" in deck_error("next q\n")
    assert "loop: expected 1 <= N1 <= N2" in deck_error("variable q loop 5 2\n")


# ---- references to fixes and computes defined later -----------------------------------------------------
LATE = """units lj
atom_style bond
boundary f f f
region box block -5 5 -5 5 -5 5
create_box 1 box bond/types 1
create_atoms 1 single -0.5 0 0
create_atoms 1 single  0.5 0 0
mass 1 1.0
pair_style zero 2.0
pair_coeff * *
dump brk all local 100 broken.dump index f_brk[*]
dump a all custom 1000 atoms.dump id c_n[*] c_one
compute n all rheo/property/atom nbond/shell nbond/shell
compute one all nbond/atom
bond_style rheo/shell t/form 0.5 store/local brk 100 id1 id2 time x log none
bond_coeff 1 1.0 0.15 0.0
create_bonds single/bond 1 1 2
set atom 1 vx -0.01
set atom 2 vx  0.01
fix 1 all nve
fix 2 all setforce 0 0 0
timestep 0.01
run 1000
"""


def test_wildcards_of_fixes_and_computes_defined_after_the_dump(rundir):
    run_deck(LATE)
    if COMM.Get_rank() != 0:
        return
    text = open("broken.dump").read()
    assert "ITEM: ENTRIES index f_brk[1] f_brk[2] f_brk[3] f_brk[4]" in text
    block = text.split("ITEM: TIMESTEP\n900\n")[1].split("ITEM: TIMESTEP")[0]
    row = block.split("ITEM: ENTRIES index f_brk[1] f_brk[2] f_brk[3] f_brk[4]\n")[1].split()
    # no force acts: r grows by 0.02 per time unit from 1; the bond enables at step 50 (t/form 0.5)
    r = lambda n: 1.0 + 0.02 * n * 0.01      # noqa: E731
    expect = next(n for n in range(51, 1000) if (r(n) - r(50)) / r(50) > 0.15)
    assert [int(w) for w in row[:4]] == [1, 1, 2, expect] and abs(float(row[4])) < 1e-12
    assert "ITEM: ATOMS id c_n[1] c_n[2] c_one" in open("atoms.dump").read()


def test_wildcard_of_a_fix_that_never_appears():
    msg = deck_error(LATE.replace("store/local brk 100 id1 id2 time x ", ""))
    assert msg == "in.habits:23: run: f_brk[*]: no fix with ID 'brk'"


# ---- fix ave/time -----------------------------------------------------------------------------------------
def per_step(lines):
    """step -> [temp, v_s2] from a thermo block printed every step (thermo_style custom step temp v_s2)."""
    rows = thermo_rows(lines)
    return {int(r[0]): r[1:] for r in rows}


def read_table(path):
    return np.array([[float(w) for w in ln.split()] for ln in open(path) if not ln.startswith("#")])


AVE = LJ + """variable t equal temp
variable s2 equal step*step
compute r all reduce sum vx vy
fix one all ave/time 2 5 20 v_t v_s2 file one.txt format %.15g
fix run all ave/time 10 2 20 v_t ave running file run.txt format %.15g
fix win all ave/time 10 1 10 v_t v_s2 ave window 3 off 2 start 30 file win.txt format %.15g
fix vec all ave/time 5 2 10 c_r mode vector file vec.txt format %.15g title1 "# mine" overwrite
thermo 1
thermo_style custom step temp v_s2 f_one[1] f_run f_win[1]
thermo_modify format float %.17g
run 60
"""


def test_fix_ave_time_against_numpy_means(rundir):
    lines = run_deck(AVE)
    vals = per_step(lines)
    temp = {k: v[0] for k, v in vals.items()}
    rows = thermo_rows(lines)
    # ave one: Nevery 2, Nrepeat 5, Nfreq 20 -> samples 12..20, 32..40, 52..60
    one = read_table("one.txt")
    assert one[:, 0].tolist() == [20, 40, 60]
    for step, t, s2 in one:
        samples = range(int(step) - 8, int(step) + 1, 2)
        assert t == pytest.approx(np.mean([temp[k] for k in samples]), rel=1e-13)
        assert s2 == np.mean([k * k for k in samples])
    # ave running: Nevery 10 Nrepeat 2 Nfreq 20 -> averages of (10, 20), (30, 40), (50, 60), then their running mean
    run = read_table("run.txt")
    blocks = [np.mean([temp[a], temp[a + 10]]) for a in (10, 30, 50)]
    assert run[:, 1] == pytest.approx([np.mean(blocks[:k]) for k in (1, 2, 3)], rel=1e-13)
    # ave window 3, start 30: no sample before step 30 (LAMMPS's nextvalid); column 2 is 'off' (its
    # last sample, not averaged)
    win = read_table("win.txt")
    assert win[:, 0].tolist() == [30, 40, 50, 60]
    for step, t, s2 in win:
        used = [k for k in range(30, int(step) + 1, 10)][-3:]
        assert t == pytest.approx(np.mean([temp[k] for k in used]), rel=1e-13)
        assert s2 == step * step
    # f_ID between outputs holds the last result, 0 before the first one
    by_step = {int(r[0]): r for r in rows}
    assert by_step[19][3] == 0.0 and by_step[21][3] == pytest.approx(one[0, 1], rel=1e-14)
    # the files hold 15 digits, thermo 17
    assert by_step[45][4] == pytest.approx(run[1, 1], rel=1e-14)
    assert by_step[60][5] == pytest.approx(win[-1, 1], rel=1e-14)
    # mode vector with overwrite: only the last block (step 60), one row per element of c_r
    if COMM.Get_rank() == 0:
        text = open("vec.txt").read().splitlines()
        assert text[:3] == ["# mine", "# TimeStep Number-of-rows", "# Row c_r"]
        assert text[3] == "60 2" and [ln.split()[0] for ln in text[4:]] == ["1", "2"]


def test_fix_ave_time_errors():
    assert "Nfreq (15) must be a multiple of Nevery (2)" in deck_error(LJ + "fix a all ave/time 2 3 15 v_x\n")
    assert "unknown keyword 'every'" in deck_error(LJ + "variable x equal 1\nfix a all ave/time 1 1 1 v_x every 2\n")
    assert deck_error(LJ + "fix a all ave/time 1 1 1 c_nope\nrun 1\n") == \
        "in.habits:15: run: fix a ave/time: no compute with ID 'nope'"


# ---- fix print ----------------------------------------------------------------------------------------------
def test_fix_print_every_n_steps(rundir):
    text = LJ + """variable s equal step
fix p all print 20 "> step $s temp $(temp:%.10f)" file print.txt title "# my title"
fix q all print 25 "> quiet $s" screen no append quiet.txt
thermo 1
thermo_style custom step temp
thermo_modify format float %.17g
run 50
run 10
"""
    lines = run_deck(text)
    temp = {k: v[0] for k, v in per_step(lines).items()}
    got = printed(lines)
    # at the run's set-up when it starts on a multiple of N (LAMMPS's setup -> end_of_step), then every N
    steps = [0, 20, 40, 60]
    assert got == [f"> step {k} temp {temp[k]:.10f}" for k in steps]
    if COMM.Get_rank() == 0:
        assert open("print.txt").read().splitlines() == ["# my title"] + got
        assert open("quiet.txt").read().splitlines() == ["# Fix print output for fix q", "> quiet 0",
                                                         "> quiet 25", "> quiet 50", "> quiet 50"]


# ---- thermo_style yaml, cpuremain, progress ------------------------------------------------------------------
YAML_LINE = {"head": r"^---$", "keywords": r"^keywords: \[('[^']+', )+\]$", "data": r"^data:$",
             "row": r"^  - \[([^,\]]+, )+\]$", "end": r"^\.\.\.$"}


def yaml_blocks(lines):
    blocks, cur = [], None
    for ln in lines:
        if ln == "---":
            cur = [ln]
        elif cur is not None:
            cur.append(ln)
            if ln == "...":
                blocks.append(cur)
                cur = None
    return blocks


def test_thermo_yaml_is_lammps_yaml(rundir):
    lines = run_deck(LJ + "thermo 10\nthermo_style yaml\nrun 20\nthermo_style custom step pe bonds\n"
                          "thermo_modify line yaml\nrun 10\n")
    blocks = yaml_blocks(lines)
    assert len(blocks) == 2
    try:
        import yaml
    except ImportError:
        yaml = None
    for block in blocks:
        assert re.match(YAML_LINE["keywords"], block[1]) and block[2] == "data:" and block[-1] == "..."
        assert all(re.match(YAML_LINE["row"], r) for r in block[3:-1])
    if yaml is not None:
        first, second = (yaml.safe_load("\n".join(b)) for b in blocks)
    else:    # the same structure, read by hand
        def parse(block):
            keys = re.findall(r"'([^']+)'", block[1])
            data = [[float(w) for w in r[5:-1].split(",") if w.strip()] for r in block[3:-1]]
            return {"keywords": keys, "data": data}
        first, second = parse(blocks[0]), parse(blocks[1])
    # LAMMPS's yaml style: step temp ke pe ebond eangle edihed eimp evdwl ecoul elong press
    assert first["keywords"] == ["Step", "Temp", "KinEng", "PotEng", "E_bond", "E_angle", "E_dihed", "E_impro",
                                 "E_vdwl", "E_coul", "E_long", "Press"]
    assert [r[0] for r in first["data"]] == [0, 10, 20] and first["data"][0][1] == 0.5
    # temp and ke (lj, norm yes) are tied: ke = 1.5 T (N-1)/N with 3N-3 degrees of freedom
    for r in first["data"]:
        assert r[2] == pytest.approx(1.5 * r[1] * 63 / 64, rel=1e-14)
    assert second["keywords"] == ["Step", "PotEng", "Bonds"] and [r[0] for r in second["data"]] == [20, 30]


def test_cpuremain_and_progress_line(rundir, monkeypatch):
    monkeypatch.setattr(step_passes, "PROGRESS_SECONDS", 0.0)     # a progress line at every silent step
    lines = run_deck(LJ + "thermo 100\nthermo_style custom step cpu cpuremain\nrun 300\n"
                          "thermo_style yaml\nrun 3\n")
    rows = thermo_rows(lines)
    assert rows[:, 0].tolist() == [0, 100, 200, 300]
    assert rows[0, 2] == 0.0 and rows[-1, 2] == 0.0          # nothing done yet / nothing left
    for step, cpu, left in rows[1:-1]:                        # LAMMPS: cpu * steps left / steps done
        assert left == pytest.approx(cpu * (300 - step) / step, rel=0.05)
    progress = [ln for ln in lines if "progress:" in ln]
    pat = re.compile(r"^(# )?  progress: step (\d+) \((\d+)/(\d+), \d+%\), \d+ s elapsed, ([0-9.e+]+) steps/s, "
                     r"about \d+ s to go$")
    assert len(progress) == 297 + 2           # every step without a thermo row: 1..299 but 100, 200; 301, 302
    for ln in progress:
        m = pat.match(ln)
        assert m and float(m.group(5)) > 0
    assert all(ln.startswith("#   progress") for ln in progress[-2:])    # inside the YAML block: comments
    assert not any(ln.startswith("#") for ln in progress[:-2])


def test_fix_ave_time_of_an_extensive_compute_is_normalised_by_thermo(rundir):
    """LAMMPS: f_ID takes the extensive flag of what it averages; thermo norm yes divides it by N."""
    text = LJ + """compute k all reduce sumsq vx
variable k equal c_k
fix a all ave/time 1 1 1 c_k
fix b all ave/time 1 1 1 v_k
thermo_style custom step c_k f_a f_b
thermo_modify norm yes format float %.17g
run 5
"""
    for step, ck, fa, fb in thermo_rows(run_deck(text)):
        assert ck > 0 and fa == ck and fb == pytest.approx(ck * 64, rel=1e-14)


def test_thermo_style_restores_every_thermo_modify_setting(rundir):
    """LAMMPS (thermo_modify doc): a thermo_style command restores all thermodynamic settings to their
    defaults, including those a thermo_modify set; so norm, format, flush and lost must be undone."""
    s = Session(Parallel(COMM), logfile="none", echo="none", screen=False)
    try:
        s.run_text("units lj\nthermo_modify norm no flush yes lost ignore lost/bond warn format float %.3f "
                   "format int %8d format line \"%d %g\" format 1 %5d\n", "in.habits")
        th, sim = s.sim.thermo, s.sim
        assert (th.norm, th.flush, sim.lost, sim.lost_bond, th.format_float) == (False, True, "ignore", "warn", "%.3f")
        s.run_text("thermo_style custom step pe\n", "in.habits")
        assert th.norm is True and not th.norm_set                  # lj units: norm yes by default
        assert th.flush is False and (sim.lost, sim.lost_bond) == ("error", "error")
        assert (th.format_line, th.format_int, th.format_float, th.format_col) == (None, None, None, {})
        s.run_text("units si\n", "in.habits")
        assert th.norm is False                                      # the default follows the units again
    finally:
        s.close()
