"""Section 9 of the verification page: LAMMPS's oxidation example over its full 40,000 steps (issue 13).

Three runs of the official deck with output added (``docs/verification/in.oxidation_counts``, the
deck unchanged except for a ``fix print`` of counts every 200 steps and ``run ${nsteps}``):

* LAMMPS on 1 rank (``oxidation_lammps.csv``);
* pshell on 2 ranks in its default mode, ``solid/pending keep`` (``oxidation_pshell_keep.csv``);
* pshell on 2 ranks in LAMMPS's mode, the same deck with ``solid/pending delete`` added to its
  rheo/shell sub-style (``in.oxidation_counts_delete``, ``oxidation_pshell_delete.csv``).

The counts (columns of every CSV; all global, summed over ranks by ``compute reduce``, written by
rank 0): ``step``; ``solid_bonds``, the type-1 (bpm/spring) bonds, half the sum of ``compute
nbond/atom bond/type 1``; ``shell_bonds``, the type-2 (rheo/shell) bonds in the topology, pending or
formed (``compute nbond/atom bond/type 2``); ``formed_shell``, half the sum of ``compute
rheo/property/atom nbond/shell``; ``fluid_atoms``, the atoms of phase 0 (every atom starts solid, so
these are the melted ones).  Time is ``step`` times the deck's timestep, 0.1 (lj units).
``oxidation_runs.csv`` has one row per run: its loop time (s), the 1-minute load average before and
after it, ranks, steps and neighbour-list builds as each code prints them.

``python -m pshell.verify.oxidation`` makes the plot and the page section from the stored CSVs (a few
seconds); ``--run`` first re-runs the three (one after the other; on this project's shared 2-core machine
on 2026-12-20 22:12-22:49 UTC: LAMMPS 11 min at 1 rank, pshell at 2 ranks 2.6 min in keep mode and
6 min in delete mode, at load averages of 0.7 to 4), ``--only`` picks some of them, ``--steps N`` shortens them, ``--lmp PATH`` names LAMMPS's binary (default
``/work/lmp/bin/lmp``, with its ``lib`` beside it on LD_LIBRARY_PATH).  Not part of ``python -m
pshell.verify``, which only copies the stored section into the page (:func:`section`).
"""

import argparse
import csv
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time

import numpy as np

from . import common

VERIFY_DIR = os.path.join(common.ROOT, "docs", "verification")
DECKS = {"keep": os.path.join(VERIFY_DIR, "in.oxidation_counts"),
         "delete": os.path.join(VERIFY_DIR, "in.oxidation_counts_delete")}
CURVES = {"lammps": "oxidation_lammps.csv", "keep": "oxidation_pshell_keep.csv",
          "delete": "oxidation_pshell_delete.csv"}
RUNS_CSV = "oxidation_runs.csv"
PLOT = "oxidation_curves.png"
COLUMNS = ("solid_bonds", "shell_bonds", "formed_shell", "fluid_atoms")
LABELS = {"solid_bonds": "solid bonds (type 1, bpm/spring)",
          "shell_bonds": "shell bonds (type 2, pending or formed)",
          "formed_shell": "formed shell bonds (nbond/shell / 2)",
          "fluid_atoms": "melted atoms (phase 0)"}
DT = 0.1                      # the deck's timestep (lj time units)
TOL = 0.05                    # issue 13: within 5% of LAMMPS's curves
LMP = "/work/lmp/bin/lmp"
HEADING = "## 9. Oxidation example, full run"


# ---- running ---------------------------------------------------------------------------------------------------
def parse_log(text):
    """Loop time (s), ranks, steps and neighbour-list builds of the last run in a LAMMPS or pshell log."""
    loops = re.findall(r"Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps", text)
    builds = re.findall(r"Neighbor list builds = (\d+)", text)
    if not loops:
        raise RuntimeError("no 'Loop time' line in the log: the run did not finish")
    loop, ranks, steps = loops[-1]
    return dict(loop=float(loop), ranks=int(ranks), steps=int(steps), builds=int(builds[-1]) if builds else -1)


def _run(cmd, cwd, env, out_csv, dest):
    load0 = os.getloadavg()[0]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    load1 = os.getloadavg()[0]
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed (exit {proc.returncode}):\n{proc.stdout[-2000:]}\n{proc.stderr[-2000:]}")
    shutil.copy(os.path.join(cwd, out_csv), dest)
    row = parse_log(proc.stdout)
    row.update(wall=wall, load_before=load0, load_after=load1, date=time.strftime("%Y-%m-%d %H:%M", time.gmtime()))
    return row


def run_lammps(lmp, steps, workdir, dest):
    """LAMMPS 1 rank on the default deck (LAMMPS has one rule: it deletes the pending solid-ended bonds)."""
    env = dict(os.environ)
    lib = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(lmp))), "lib")
    env["LD_LIBRARY_PATH"] = lib + os.pathsep + env.get("LD_LIBRARY_PATH", "")
    cmd = [lmp, "-in", DECKS["keep"], "-var", "countfile", CURVES["lammps"], "-var", "nsteps", str(steps)]
    return _run(cmd, workdir, env, CURVES["lammps"], dest)


def run_pshell(mode, ranks, steps, workdir, dest):
    """pshell at ``ranks`` ranks in ``mode`` (``keep`` or ``delete``)."""
    env = dict(os.environ)
    env["PYTHONPATH"] = common.ROOT + os.pathsep + env.get("PYTHONPATH", "")
    cmd = [shutil.which("mpirun") or "mpirun", "-n", str(ranks), common.PYTHON, "-m", "pshell", DECKS[mode],
           "-var", "countfile", CURVES[mode], "-var", "nsteps", str(steps)]
    return _run(cmd, workdir, env, CURVES[mode], dest)


RUN_FIELDS = ["code", "mode", "ranks", "steps", "loop", "wall", "load_before", "load_after", "builds", "date"]
RUN_KEYS = {"lammps": ("lammps", "delete"), "keep": ("pshell", "keep"), "delete": ("pshell", "delete")}


def run_all(lmp=LMP, ranks=2, steps=40000, out=VERIFY_DIR, only=("lammps", "keep", "delete"), log=print):
    """The runs named in ``only`` ("lammps", "keep", "delete") one after the other, each in its own scratch
    directory; writes their CSVs into ``out`` and replaces their rows of ``oxidation_runs.csv`` (the
    other rows are kept)."""
    rows = {(r["code"], r["mode"]): r for r in read_runs(out)}
    for key in only:
        code, mode = RUN_KEYS[key]
        work = tempfile.mkdtemp(prefix=f"pshell-verify-oxidation-{key}-")
        log(f"oxidation: {code} ({mode}) {steps} steps in {work}")
        dest = os.path.join(out, CURVES[key])
        if code == "lammps":
            row = run_lammps(lmp, steps, work, dest)
        else:
            row = run_pshell(mode, ranks, steps, work, dest)
        row.update(code=code, mode=mode)
        log(f"  loop {row['loop']:.1f} s at {row['ranks']} rank(s), load {row['load_before']:.2f} -> "
            f"{row['load_after']:.2f}, {row['builds']} neighbour builds")
        rows[(code, mode)] = {k: (f"{row[k]:.2f}" if isinstance(row[k], float) else row[k]) for k in RUN_FIELDS}
        shutil.rmtree(work, ignore_errors=True)
        write_runs(out, [rows[k] for k in (RUN_KEYS[n] for n in CURVES) if k in rows])
    return rows


def write_runs(out, rows):
    with open(os.path.join(out, RUNS_CSV), "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=RUN_FIELDS)
        w.writeheader()
        for row in rows:
            w.writerow(row)


# ---- reading and comparing -------------------------------------------------------------------------------------
def read_curves(folder=VERIFY_DIR):
    """{"lammps"|"keep"|"delete": {column: int array}} from the stored CSVs (missing files left out)."""
    out = {}
    for key, name in CURVES.items():
        path = os.path.join(folder, name)
        if os.path.exists(path):
            data = np.genfromtxt(path, delimiter=",", names=True)
            out[key] = {c: np.rint(data[c]).astype(np.int64) for c in ("step",) + COLUMNS}
    return out


def read_runs(folder=VERIFY_DIR):
    path = os.path.join(folder, RUNS_CSV)
    if not os.path.exists(path):
        return []
    with open(path) as fh:
        return list(csv.DictReader(fh))


def deviation(ref, got, column):
    """How far ``got``'s curve is from ``ref``'s at the steps both have: the largest relative deviation
    |got - ref| / ref over the samples where ref > 0 (and its step), the largest |got - ref| as a fraction
    of ref's largest value, and the first step where the relative deviation exceeds TOL (None if never).
    ``n_over`` of the ``n`` common samples exceed TOL.  Counts are global (every rank's)."""
    steps = np.intersect1d(ref["step"], got["step"])
    a = ref[column][np.searchsorted(ref["step"], steps)].astype(float)
    b = got[column][np.searchsorted(got["step"], steps)].astype(float)
    pos = a > 0
    rel = np.zeros_like(a)
    rel[pos] = np.abs(b[pos] - a[pos]) / a[pos]
    rel[~pos] = np.where(b[~pos] == 0, 0.0, np.inf)
    over = np.flatnonzero(rel > TOL)
    i = int(np.argmax(np.where(pos, rel, 0.0))) if pos.any() else 0
    scale = max(np.max(np.abs(a)), 1.0)
    return dict(max_rel=float(rel[i]) if pos.any() else 0.0, step_max_rel=int(steps[i]),
                max_of_max=float(np.max(np.abs(b - a)) / scale),
                first_over=int(steps[over[0]]) if len(over) else None, n_over=len(over), n=len(steps),
                last_step=int(steps[-1]),
                ref_at_first=None if not len(over) else int(a[over[0]]),
                got_at_first=None if not len(over) else int(b[over[0]]))


def rel_series(ref, got, column):
    """(steps, |got - ref| / ref) at the common steps with ref > 0 (for the plot)."""
    steps = np.intersect1d(ref["step"], got["step"])
    a = ref[column][np.searchsorted(ref["step"], steps)].astype(float)
    b = got[column][np.searchsorted(got["step"], steps)].astype(float)
    pos = a > 0
    return steps[pos], np.abs(b[pos] - a[pos]) / a[pos]


def divergence(dir_a, dir_b, pattern="dump.*.txt"):
    """Where two runs' atoms part: for every step both folders have a text dump of (``id x y vx vy c_phase
    c_nbond_shell c_nbond_solid``, sorted by id), the largest |dx| (length units) and |dv| over the atoms
    (gathered: whole dumps), and how many atoms differ in phase, in nbond/shell and in solid bonds.  The
    dumps of the investigation in section 9 came from the counts decks with ``dump ... custom 500`` and
    ``dump_modify sort id format float %.17g`` added."""
    import glob
    from ..io.dumpfile import read_dump

    def snaps(folder):
        out = {}
        for path in glob.glob(os.path.join(folder, pattern)):
            for step, cols, rows in read_dump(path):
                out[step] = (cols, rows)
        return out

    a, b = snaps(dir_a), snaps(dir_b)
    rows = []
    for step in sorted(set(a) & set(b)):
        (ca, ra), (cb, rb) = a[step], b[step]
        col = lambda c, r, k: r[:, c.index(k)]
        same_ids = np.array_equal(col(ca, ra, "id"), col(cb, rb, "id"))
        if not same_ids:
            raise ValueError(f"step {step}: the two dumps have different atoms")
        dx = max(np.max(np.abs(col(ca, ra, k) - col(cb, rb, k))) for k in ("x", "y"))
        dv = max(np.max(np.abs(col(ca, ra, k) - col(cb, rb, k))) for k in ("vx", "vy"))
        diff = {k: int(np.count_nonzero(col(ca, ra, k) != col(cb, rb, k)))
                for k in ("c_phase", "c_nbond_shell", "c_nbond_solid")}
        rows.append(dict(step=step, dx=float(dx), dv=float(dv), phase=diff["c_phase"],
                         nbond_shell=diff["c_nbond_shell"], nbond_solid=diff["c_nbond_solid"]))
    return rows


# ---- plot and page ---------------------------------------------------------------------------------------------
def plot(curves, path):
    """Four panels against time: solid bonds, shell bonds (all type 2 and the formed ones), melted
    atoms, and the relative deviation of pshell's delete mode from LAMMPS with the 5% line."""
    from .report import _plt
    plt = _plt()
    fig, axes = plt.subplots(1, 4, figsize=(19, 4.6))
    style = {"lammps": dict(color="k", lw=2.2, label="LAMMPS, 1 rank"),
             "delete": dict(color="C1", lw=1.2, label="pshell 2 ranks, solid/pending delete (LAMMPS's mode)"),
             "keep": dict(color="C0", lw=1.2, label="pshell 2 ranks, default (solid/pending keep)")}
    panels = ((axes[0], ("solid_bonds",), "solid bonds (type 1)", "(a) solid bonds"),
              (axes[1], ("shell_bonds", "formed_shell"), "shell bonds (type 2)",
               "(b) shell bonds: all (solid), formed (dashed)"),
              (axes[2], ("fluid_atoms",), "melted atoms (phase 0)", "(c) melted atoms"))
    for ax, cols, ylabel, title in panels:
        for key in ("lammps", "delete", "keep"):
            if key not in curves:
                continue
            c = curves[key]
            for j, col in enumerate(cols):
                kw = dict(style[key])
                if j:
                    kw.update(ls="--", label=None)
                ax.plot(c["step"] * DT, c[col], **kw)
        ax.set_xlabel("time (lj units; step x 0.1)")
        ax.set_ylabel(ylabel)
        ax.set_title(title)
    ax = axes[3]
    if "lammps" in curves and "delete" in curves:
        for col, color in zip(COLUMNS, ("C2", "C3", "C4", "C5")):
            s, r = rel_series(curves["lammps"], curves["delete"], col)
            ax.semilogy(s * DT, np.maximum(r, 1e-4), ".", ms=2.5, color=color, label=LABELS[col])
        ax.axhline(TOL, color="k", ls=":", lw=1, label="5% (issue 13)")
    ax.set_xlabel("time (lj units)")
    ax.set_ylabel("|pshell delete - LAMMPS| / LAMMPS (floored at 1e-4)")
    ax.set_title("(d) deviation of LAMMPS's mode from LAMMPS")
    for ax in axes:
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _at(curve, step, col):
    i = np.searchsorted(curve["step"], step)
    return int(curve[col][i]) if i < len(curve["step"]) and curve["step"][i] == step else None


def section(folder=VERIFY_DIR, analysis=None):
    """The page section from the stored CSVs (``analysis``: the paragraphs on the first divergence and
    on the two modes, written from the runs; :data:`ANALYSIS` by default)."""
    curves = read_curves(folder)
    runs = read_runs(folder)
    out = [HEADING, ""]
    if not {"lammps", "delete", "keep"} <= set(curves):
        out.append("Not measured yet: run `python -m pshell.verify.oxidation --run`.")
        return "\n".join(out)
    out.append(
        "LAMMPS's `examples/rheo/oxidation` deck over its full 40,000 steps (a 2D bar on a heated floor: its "
        "surface melts, the melt oxidizes into rheo/shell bonds), with only output added: "
        "`docs/verification/in.oxidation_counts` prints the counts every 200 steps with `fix print` from "
        "`compute reduce` sums of `compute nbond/atom bond/type 1|2`, `compute rheo/property/atom "
        "nbond/shell` and an atom-style variable `c_phase==0`, which both codes compute the same way. "
        "`in.oxidation_counts_delete` adds `solid/pending delete` (LAMMPS's rule) to the rheo/shell "
        "sub-style. The CSVs beside them are these runs' outputs; `python -m pshell.verify.oxidation --run` "
        "re-runs all three (one at a time) and rewrites them, the plot and this section "
        "(`python -m pshell.verify.oxidation` alone redraws from the CSVs).")
    out.append("")
    out.append(f"![oxidation curves](verification/{PLOT})")
    out.append("")
    if runs:
        rows = [[r["code"], r["mode"] if r["code"] == "pshell" else "(its rule: delete)", r["ranks"], r["steps"],
                 f"{float(r['loop']):.0f}", f"{float(r['load_before']):.2f} / {float(r['load_after']):.2f}",
                 r["builds"], r["date"]] for r in runs]
        from .report import table
        out.append(table(["code", "mode", "ranks", "steps", "loop time (s)", "load before / after",
                          "neighbour builds", "finished (UTC)"], rows))
        out.append("")
        out.append(RUN_NOTE)
        out.append("")
    ref = curves["lammps"]
    rows = []
    for col in COLUMNS:
        for key, name in (("delete", "pshell, delete"), ("keep", "pshell, keep (default)")):
            d = deviation(ref, curves[key], col)
            first = "never" if d["first_over"] is None else (
                f"step {d['first_over']} ({d['got_at_first']} vs LAMMPS {d['ref_at_first']}); "
                f"{d['n_over']} of {d['n']} samples")
            rows.append([LABELS[col], name, f"{100 * d['max_rel']:.2f}% (step {d['step_max_rel']})",
                         f"{100 * d['max_of_max']:.2f}%", first])
    from .report import table
    out.append(table(["curve", "run", "largest relative deviation from LAMMPS (samples with LAMMPS > 0)",
                      "largest deviation / LAMMPS's largest value", "first sample beyond 5%; how many"], rows))
    names = {"lammps": "LAMMPS", "delete": "pshell delete", "keep": "pshell keep"}
    for end in sorted({int(c["step"][-1]) for c in curves.values()}):
        have = [k for k in ("lammps", "delete", "keep") if _at(curves[k], end, "step") is not None]
        out.append("")
        out.append(f"At step {end}: " + "; ".join(
            LABELS[col] + " " + ", ".join(f"{names[k]} {_at(curves[k], end, col)}" for k in have)
            for col in COLUMNS) + ".")
    if int(curves["keep"]["step"][-1]) < int(ref["step"][-1]):
        out.append("")
        out.append(f"The keep run was run for {int(curves['keep']['step'][-1]):,} steps only (the time left in "
                   "the session that made it); its deviations are over those steps.")
    out.append("")
    out.append(ANALYSIS if analysis is None else analysis)
    return "\n".join(out)


RUN_NOTE = """\
Loop times as each code prints them, on the 2-core machine shared with other engineers' jobs (the load
average is the 1-minute one before and after each run; a load above 2 means the runs waited for a core).
They are not a speed comparison at equal rank count (docs/performance.md has those); they say how long
the full example takes. The runs of 2026-12-20 22:12-22:49 UTC: the keep run with main at 58aa3d1, the
delete run at cb08029 (the same trajectory: the changes between are bitwise; it shared the cores with
two other engineers' test runs from 22:45 on), LAMMPS while tests and profiling ran beside it. At 1 rank
and load 1-2 the delete mode costs about 14% more per step than the keep mode early in the run (3,000
steps: 14.2 s against 12.4 s), for re-making the pending bonds it deletes every step."""

ANALYSIS = """\
**The 5% criterion (LAMMPS's mode).** The table above is computed from the CSVs at every 200th step.
Where a count is small (the first formed shell bonds, the first melted atoms) one bond or one atom is a
large fraction of it, so the relative deviation is taken only where LAMMPS's count is positive, and the
deviation as a fraction of the curve's largest value is given beside it. In the runs of 2026-12-20 the
criterion is met by all four curves at every sample through step 32,800 (t = 3280), and by the formed
shell bonds and the melted atoms over the whole run; it is missed at two single samples late in the run:
the solid bonds at step 33,000 (5.2%: 2304 against 2431) and the shell bonds at step 38,000 (5.1%: 493
against 469), each back within 5% at the next sample. Both fall in the last stage of the run, where
LAMMPS's melt partly freezes again (its solid bonds rise from 2412 to 2450 between steps 30,400 and
31,600 and its melted atoms fall from 1399 to 1379: type-1 bonds made by rheo/thermal's `react 1.5 1` where
melt freezes), while pshell's melt does not refreeze in that window (its solid
bonds keep falling, 2401 to 2304; small rises come later, near steps 34,000 and 40,000): which
atoms of the slowly flowing melt fall back below T = 1, and when, is where the two trajectories, apart since step
1075 (below), differ most. Through step 30,000 no curve deviates by more than 1.8%.

**The first divergence, investigated** (2026-12-20, on 1-rank runs of both codes with a `dump custom` of
every atom, `%.17g`, added to the counts decks; `divergence()` in `pshell/verify/oxidation.py` compares
two folders of such dumps). Positions agree to 2e-14 and temperatures to 1e-15 through step 1073, phases
and bonds identically. In step 1074 pshell enables the first shell bond made by oxidation (between atoms
2253 and 2255 at the bar's top right corner, created in step 75), LAMMPS in step 1075: after 1,000 ticks
of dt = 0.1 the timer is 99.9999999999986, just below t/form = 100, and SPEC.md section 3 decides that
pshell's comparison tolerates this accumulation (a bond enables on its 1,000th tick, LAMMPS's on its
1,001st). The forces differ by 7e-8 in that step, positions from the next (1e-8 by step 1080, 5e-5 by
step 1500), and the counts, sampled every 10 steps, first differ at step 1190 (two atoms melt a few steps
earlier in pshell: 192 melted against 190; equal again at 1200). With `t/form 100.05` in both decks (both
codes then enable on the 1,001st tick) the two codes agree to 1e-13 in positions and 1e-14 in
temperatures through step 1500 and every count every 20 steps is identical: this decision alone separates
the curves. From step 1075 on the two runs are two nearby trajectories of a melting front, whose
discrete events (an atom reaching T = 1, a bond breaking) amplify any difference; the 2-rank run adds the
round-off of its summation order (decision P13) on top. Sampled every 200 steps the 2-rank curves first
differ from LAMMPS's at step 5800 (formed shell bonds 173 against 170), and they stay close because both
codes solve the same equations: the differences are timing jitter of discrete events, not a drift.

**The two modes: does the skin bond to the solid bar?** `fix rheo/oxidation` (group `rbar`, the bar's
right half) joins surface atoms within 1.5 of each other by pending rheo/shell bonds, which form after
t/form = 100 (1,000 steps). The bar melts from its heated surface inwards, so the first melted atoms lie
on solid ones. In LAMMPS's mode a pending bond with a solid end is deleted at its first force call (and
made again in the next step, which is why LAMMPS rebuilds its neighbour lists at 39,932 of the 40,000
steps): only bonds between two melted atoms survive, and the oxide skin is a shell on the melt alone that
never bonds to the bar. In pshell's default (SPEC.md section 4: a solid end never deletes a pending
bond) the bonds between the first melted layer and the solid beneath it live and form like the others:
278 type-2 bonds at step 400 against 99 in LAMMPS's mode, 276 formed at step 2,000 against 99, so the
skin is tied to the solid bar from about step 1,070 on. The tied skin then gains few bonds for a long time
(280 to 284 between steps 2,000 and 8,000, while LAMMPS's mode grows from 100 to 349), and the bar melts
more slowly (8% fewer melted atoms than LAMMPS at step 8,800, 1.7% fewer at step 20,000, with correspondingly more
solid bonds); by step 20,000 the keep run has fewer shell bonds than LAMMPS's mode (368 against 389).
In the second half the kept skin grows faster than LAMMPS's (shell bonds 464 against 432 at step 30,000,
531 against 489 at step 40,000, of them 515 formed against 469) while the melt catches up (1,376 melted
atoms against 1,394 at step 30,000, 1,432 against 1,410 at the end).
Which of the kept bonds' effects (their forces on the skin, or their atoms' NO_SHIFT status, which stops
shifting there) slows the melting has not been separated here. Before the first melting (step 69) the
two modes are the same run; their solid bonds and melted atoms stay identical through step 3,000
(tests/test_oxidation_counts.py checks both modes' first 200 steps against LAMMPS).

(Also seen while investigating, not followed further: with the deck split into `run 1000` and `run 300`,
LAMMPS's dump written at the second run's set-up (step 1000) has temperatures up to 2e-4 away from its
own one-`run` values at step 1000, in 2,251 atoms, while pshell's are identical to its one-`run` values;
LAMMPS's run set-up changes the temperatures. The counts decks use one `run`.)
"""


def splice(page, text):
    """Put ``text`` into the page in place of its section 9, or before "## Findings" if it has none."""
    with open(page) as fh:
        body = fh.read()
    start = body.find(HEADING)
    if start >= 0:
        nxt = body.find("\n## ", start + len(HEADING))
        body = body[:start] + text.rstrip() + "\n\n" + (body[nxt + 1:] if nxt >= 0 else "")
    else:
        at = body.find("## Findings")
        body = (body[:at] + text.rstrip() + "\n\n" + body[at:]) if at >= 0 else body.rstrip() + "\n\n" + text + "\n"
    with open(page, "w") as fh:
        fh.write(body)


def main(argv=None):
    parser = argparse.ArgumentParser(prog="python -m pshell.verify.oxidation", description=__doc__.splitlines()[0])
    parser.add_argument("--run", action="store_true", help="re-run LAMMPS and both pshell modes first (over an hour on 2 shared cores)")
    parser.add_argument("--lmp", default=LMP, help=f"LAMMPS binary (default {LMP})")
    parser.add_argument("--only", default="lammps,keep,delete",
                        help="with --run: which runs, comma-separated from lammps, keep, delete (default all)")
    parser.add_argument("--ranks", type=int, default=2, help="pshell's ranks (default 2)")
    parser.add_argument("--steps", type=int, default=40000, help="steps of each run (default 40000, the deck's)")
    parser.add_argument("--out", default=os.path.join(common.ROOT, "docs"), help="folder of verification.md")
    args = parser.parse_args(argv)
    folder = os.path.join(args.out, "verification")
    if args.run:
        only = [k for k in args.only.split(",") if k]
        bad = [k for k in only if k not in RUN_KEYS]
        if bad:
            parser.error(f"--only: unknown run(s) {', '.join(bad)} (expected lammps, keep, delete)")
        run_all(args.lmp, args.ranks, args.steps, folder, only)
    curves = read_curves(folder)
    plot(curves, os.path.join(folder, PLOT))
    splice(os.path.join(args.out, "verification.md"), section(folder))
    print(f"wrote {os.path.join(folder, PLOT)} and section 9 of {os.path.join(args.out, 'verification.md')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
