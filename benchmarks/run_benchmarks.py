"""pshell's benchmarks (not tests): speed on LAMMPS's perf lattice, an LJ melt, and restart I/O.

    .venv/bin/python benchmarks/run_benchmarks.py [--lammps /path/to/lammps-venv] [--quick] [--repeat N]
                                                  [--out FILE]

Runs every case in a scratch directory with ``mpirun -n 1`` and ``-n 2``, parses the "Loop time"
line of each log (pshell prints it like LAMMPS) and prints markdown tables with atom-steps per
second.  Each case runs ``--repeat`` times (default 3), pshell and LAMMPS alike, and the best run
counts: on a shared virtual machine a single run can lose a third of its speed to other guests,
and the best of several is the figure that depends least on them.  With ``--lammps`` the same decks also run in the real LAMMPS
(``pip install lammps==2025.7.22.4.0 mpich`` in a separate venv, docs/performance.md) on the same
machine in the same session, so the ratios compare like with like.  In the fluid and bpm/spring
tables the two codes alternate run by run, and besides the ratio of the two best runs the tables
give the median and range of the ``repeat`` paired ratios (each pshell run over the LAMMPS run
right after it): when the machine's speed drifts during the benchmark, the paired ratios follow it
less than the best runs, which may come from different minutes.  The perf decks are LAMMPS's
``tests/data/lammps_shared/perf/in.perf_rheo`` and ``in.perf_bpm``, unchanged.  The fluid table
(``--only fluid`` runs it alone) has LAMMPS's official RHEO fluid, oxidation and ice-cube decks and
``benchmarks/in.rheo_dam_break_3d`` (the official dam-break deck's commands in 3D, 100,896 atoms), each with
only ``run N`` changed, with pshell's time per part and both codes' neighbour-list builds; ``--only bpm``
runs only the bpm/spring table (both codes on ``in.perf_bpm``, alternating).
"""

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time

from pshell.machine import describe

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
PERF = os.path.join(ROOT, "tests", "data", "lammps_shared", "perf")   # copy of shared/ref/lammps/perf
PY = sys.executable
LOOP = re.compile(r"Loop time of ([\d.eE+-]+) on (\d+) procs for (\d+) steps with (\d+) atoms")
BUILDS = re.compile(r"Neighbor list builds = (\d+)")
SIZES = [(20, 20, 10, 2000), (40, 40, 20, 400), (80, 80, 40, 60)]   # 4,000 / 32,000 / 256,000 atoms


def run(cmd, cwd, env=None):
    e = dict(os.environ, OMP_NUM_THREADS="1", NUMBA_NUM_THREADS="1")
    e.update(env or {})
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, env=e)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed:\n{proc.stdout[-2000:]}\n{proc.stderr[-2000:]}")
    return proc.stdout + proc.stderr, wall


def best_rate(args, cmd, env=None):
    """(loop seconds, steps, atoms, atom-steps/s) of the fastest of ``args.repeat`` runs of ``cmd``
    (:func:`alternating` with one command)."""
    return max(alternating(args, [(cmd, env)])[0], key=lambda res: res[3])[:4]


def alternating(args, cmds, files=()):
    """Run each ``(cmd, env)`` of ``cmds`` in turn, ``args.repeat`` rounds, each run in a fresh scratch
    directory with copies of ``files``: a list per command of ``(loop seconds, steps, atoms,
    atom-steps/s, log text)`` in round order."""
    out = [[] for _ in cmds]
    for _ in range(args.repeat):
        for k, (cmd, env) in enumerate(cmds):
            d = tempfile.mkdtemp(dir=args.work)
            for f in files:
                shutil.copy(f, d)
            run(cmd, d, env)
            log = open(os.path.join(d, "log.bench")).read()
            out[k].append(loop_rate(log) + (log,))
    return out


def paired(a, b):
    """(median, min, max) of the ratios a[k] / b[k] of two equally long lists of rates."""
    r = sorted(x / y for x, y in zip(a, b))
    m = len(r) // 2
    return (r[m] if len(r) % 2 else 0.5 * (r[m - 1] + r[m])), r[0], r[-1]


def paired_cell(row):
    """The table cell of a row's paired ratios: ``median (min-max)``."""
    med, lo, hi = paired(row["pshell_runs"], row["lammps_runs"])
    return f"{med:.2f}x ({lo:.2f}-{hi:.2f})"


def neighbor_builds(log):
    """The last run's "Neighbor list builds = N" of a pshell or LAMMPS log (None if absent)."""
    found = BUILDS.findall(log.split("Loop time")[-1])
    return int(found[-1]) if found else None


def loop_rate(text, which=-1):
    """(loop seconds, steps, atoms, atom-steps/s) of the last (or given) run in a log."""
    found = LOOP.findall(text)
    sec, _, steps, atoms = found[which]
    sec, steps, atoms = float(sec), int(steps), int(atoms)
    return sec, steps, atoms, steps * atoms / sec


def pshell_cmd(n, deck, vars_):
    cmd = [PY, "-m", "pshell", deck, "-echo", "none", "-screen", "none", "-log", "log.bench"]
    for k, v in vars_.items():
        cmd += ["-var", k, str(v)]
    return (["mpirun", "-n", str(n)] if n > 1 else []) + cmd


def lammps_cmd(lmp, n, deck, vars_):
    cmd = [os.path.join(lmp, "bin", "lmp"), "-in", deck, "-screen", "none", "-log", "log.bench"]
    for k, v in vars_.items():
        cmd += ["-var", k, str(v)]
    return ([os.path.join(lmp, "bin", "mpiexec"), "-n", str(n)] if n > 1 else []) + cmd


def perf_table(args):
    rows = []
    sizes = SIZES[:2] if args.quick else SIZES
    for nx, ny, nz, nstep in sizes:
        v = dict(nx=nx, ny=ny, nz=nz, nstep=nstep)
        for n in (1, 2):
            sec, steps, atoms, rate = best_rate(args, pshell_cmd(n, os.path.join(PERF, "in.perf_rheo"), v))
            row = {"atoms": atoms, "ranks": n, "steps": steps, "pshell": rate}
            if args.lammps:
                env = {"LD_LIBRARY_PATH": os.path.join(args.lammps, "lib")}
                for style, deck, lsteps in (("rheo", "in.perf_rheo", max(20, steps // 8)), ("bpm", "in.perf_bpm", steps)):
                    cmd = lammps_cmd(args.lammps, n, os.path.join(PERF, deck), dict(v, nstep=lsteps))
                    row[f"lammps_{style}"] = best_rate(args, cmd, env)[3]
            rows.append(row)
            print(f"  perf_rheo {atoms} atoms, {n} ranks: {rate / 1e6:.2f} M atom-steps/s", flush=True)
    return rows


BPM_SIZES = [(40, 40, 20, 400), (80, 80, 40, 100)]   # 32,000 / 256,000 atoms (issue 13's sizes)


CPU = re.compile(r"([\d.]+)% CPU use")


def rates(log):
    """(atom-steps per second of loop time, per second of CPU time) of the last run in a log; the
    second divides by the CPU use LAMMPS and pshell print, so it leaves out the time the process
    waited for a core on a shared machine (time spent waiting in MPI still counts)."""
    sec, steps, atoms, rate = loop_rate(log)
    cpu = float(CPU.findall(log)[-1]) / 100.0
    return rate, rate / cpu if cpu > 0 else rate


def bpm_table(args):
    """pshell and LAMMPS on LAMMPS's in.perf_bpm (bond_style bpm/spring), unchanged, at 1 and 2 ranks:
    best of ``repeat`` runs each, the two codes alternating so both see the same machine load; with
    pshell's timing table of its best run and the best rates per CPU second of both."""
    rows = []
    sizes = BPM_SIZES[:1] if args.quick else BPM_SIZES
    deck = os.path.join(PERF, "in.perf_bpm")
    for nx, ny, nz, nstep in sizes:
        v = dict(nx=nx, ny=ny, nz=nz, nstep=nstep if not args.quick else 100)
        for n in (1, 2):
            cmds = [(pshell_cmd(n, deck, v), None)]
            if args.lammps:
                cmds.append((lammps_cmd(args.lammps, n, deck, v), {"LD_LIBRARY_PATH": os.path.join(args.lammps, "lib")}))
            runs = alternating(args, cmds)
            best = max(runs[0], key=lambda res: res[3])
            row = {"ranks": n, "steps": best[1], "atoms": best[2], "pshell": best[3], "parts": breakdown(best[4]),
                   "pshell_runs": [res[3] for res in runs[0]],
                   "pshell_cpu": max(rates(res[4])[1] for res in runs[0])}
            if args.lammps:
                row["lammps_runs"] = [res[3] for res in runs[1]]
                row["lammps"] = max(row["lammps_runs"])
                row["lammps_cpu"] = max(rates(res[4])[1] for res in runs[1])
            rows.append(row)
            print(f"  perf_bpm {row['atoms']} atoms, {n} ranks: {row['pshell'] / 1e6:.2f} M atom-steps/s"
                  + (f", LAMMPS {row['lammps'] / 1e6:.2f} M" if args.lammps else ""), flush=True)
    return rows


def bpm_markdown(rows, args):
    head = "| atoms | ranks | steps | pshell atom-steps/s |"
    sep = "|---|---|---|---|"
    if args.lammps:
        head += (" LAMMPS bpm/spring | pshell / LAMMPS | paired runs: median (range) |"
                 " the same per CPU second: pshell, LAMMPS, ratio |")
        sep += "---|---|---|---|"
    head += " pshell bond / comm / modify / neigh / other (ms per step) |"
    sep += "---|"
    out = ["### perf_bpm lattice (bond_style bpm/spring, LAMMPS's deck unchanged)", "", head, sep]
    for r in rows:
        line = f"| {r['atoms']:,} | {r['ranks']} | {r['steps']} | {r['pshell'] / 1e6:.2f} M |"
        if args.lammps:
            line += (f" {r['lammps'] / 1e6:.2f} M | {r['pshell'] / r['lammps']:.2f}x | {paired_cell(r)} |"
                     f" {r['pshell_cpu'] / 1e6:.2f} M, {r['lammps_cpu'] / 1e6:.2f} M, "
                     f"{r['pshell_cpu'] / r['lammps_cpu']:.2f}x |")
        p = r["parts"]
        line += " " + " / ".join(f"{1e3 * p.get(k, 0.0) / r['steps']:.2f}"
                                 for k in ("Bond", "Comm", "Modify", "Neigh", "Other")) + " |"
        out.append(line)
    return "\n".join(out) + "\n"


def lj_table(args):
    rows = []
    for n in (1, 2):
        sec, steps, atoms, rate = best_rate(args, pshell_cmd(n, os.path.join(HERE, "in.lj"),
                                                             dict(nstep=100 if args.quick else 200)))
        rows.append({"ranks": n, "atoms": atoms, "steps": steps, "rate": rate, "sps": steps / sec})
        print(f"  lj {atoms} atoms, {n} ranks: {rate / 1e6:.2f} M atom-steps/s", flush=True)
    return rows


RESTART_DECK = """
units lj
atom_style bond
boundary p p p
lattice sc 1.0
region box block 0 {n} 0 {n} 0 {n}
create_box 1 box bond/types 1
create_atoms 1 box
mass 1 1.0
pair_style zero 1.2
pair_coeff * *
bond_style rheo/shell t/form 1.0
bond_coeff 1 1.0 0.1 0.0
create_bonds many all all 1 0.9 1.1
fix 1 all nve
run 0
write_restart big.h5
"""
READ_DECK = """
read_restart big.h5
bond_coeff 1 1.0 0.1 0.0
fix 1 all nve
run 0
"""
SECS = re.compile(r"([\d.]+) s\)")
RHEO = os.path.join(ROOT, "tests", "data", "lammps_shared", "rheo")
# the official RHEO fluid decks and the 3D dam break of benchmarks/ (only ``run N`` changed) and the steps each
# benchmark runs; the 3D deck's 100,896 atoms take about 0.6 s of CPU a step in LAMMPS at 1 rank, so 50 steps
# keep that case under a minute
FLUID = [("poiseuille", os.path.join(RHEO, "poiseuille", "in.rheo.poiseuille.short"), 2000),
         ("dam-break", os.path.join(RHEO, "dam-break", "in.rheo.dam.break.short"), 500),
         ("taylor-green", os.path.join(RHEO, "taylor-green", "in.rheo.taylor.green.short"), 300),
         ("balloon", os.path.join(RHEO, "balloon", "in.rheo.balloon.short"), 500),
         ("oxidation", os.path.join(RHEO, "official", "oxidation", "in.rheo.oxidation"), 1000),
         ("ice-cubes", os.path.join(RHEO, "official", "ice-cubes", "in.rheo.ice.cubes"), 1000),
         ("dam-break-3d", os.path.join(HERE, "in.rheo_dam_break_3d"), 50)]
# files a deck reads beside itself (copied into each run's directory)
FLUID_FILES = {"ice-cubes": (os.path.join(RHEO, "official", "ice-cubes", "square.mol"),)}
SECTION = re.compile(r"^(Pair|Bond|Neigh|Comm|Output|Modify|Other|fluid [a-z]+)\s*\|(.*)$", re.M)
# the breakdown of a fluid step: (column, parts of pshell's timing tables summed into it)
FLUID_PARTS = (("kernel", ("fluid kernel",)), ("gradients", ("fluid gradients",)), ("surface", ("fluid surface",)),
               ("shifting", ("fluid shifting",)), ("pair", ("Pair",)), ("comm", ("Comm", "fluid comm")))
LOOP_SECTIONS = ("Pair", "Bond", "Neigh", "Comm", "Output", "Modify", "Other")   # they add up to the loop time


def breakdown(log):
    """{section: seconds (average over ranks)} of the last run's timing table in a log."""
    out = {}
    for name, rest in SECTION.findall(log.split("Loop time")[-1]):
        cols = [c.strip() for c in rest.split("|")]
        try:
            out[name] = float(cols[1]) if name != "Other" else float(cols[1] or 0.0)
        except (ValueError, IndexError):
            pass
    return out


def fluid_table(args):
    """pshell and LAMMPS atom-steps/s on the fluid decks of ``FLUID`` at 1 and 2 ranks (best of repeat,
    the two codes alternating run by run), with pshell's time breakdown of its best run and the
    per-round rates for the paired ratios; a deck pshell cannot run yet is reported as such."""
    rows = []
    for name, src, steps in FLUID:
        if args.quick:
            steps = max(20, steps // 10)
        text = "\n".join(f"run {steps}" if ln.strip().startswith("run") else ln for ln in open(src).read().splitlines())
        path = os.path.join(args.work, f"in.{name}")
        open(path, "w").write(text + "\n")
        for n in (1, 2):
            row = {"case": name, "ranks": n, "steps": steps}
            files = FLUID_FILES.get(name, ())
            cmds = [(pshell_cmd(n, path, {}), None)]
            if args.lammps:
                cmds.append((lammps_cmd(args.lammps, n, path, {}), {"LD_LIBRARY_PATH": os.path.join(args.lammps, "lib")}))
            try:
                runs = alternating(args, cmds, files)
            except RuntimeError as e:
                row["error"] = str(e).strip().splitlines()[-1][:120]
                if args.lammps:     # LAMMPS alone, for the table's reference column
                    runs = [None] + alternating(args, cmds[1:], files)
            if "error" not in row:
                best = max(runs[0], key=lambda res: res[3])
                row["atoms"], row["pshell"], row["parts"] = best[2], best[3], breakdown(best[4])
                row["builds"] = neighbor_builds(best[4])
                row["pshell_runs"] = [res[3] for res in runs[0]]
            if args.lammps:
                best = max(runs[1], key=lambda res: res[3])
                row["lammps"], row["atoms"] = best[3], best[2]
                row["lammps_builds"] = neighbor_builds(best[4])
                row["lammps_runs"] = [res[3] for res in runs[1]]
            rows.append(row)
            print(f"  {name} {n} ranks: " + (f"{row['pshell'] / 1e3:.0f} k atom-steps/s" if "pshell" in row
                                              else f"does not run: {row['error']}"), flush=True)
    return rows


def fluid_markdown(rows, args):
    head = "| deck | atoms | ranks | steps | pshell atom-steps/s |"
    sep = "|---|---|---|---|---|"
    if args.lammps:
        head += " LAMMPS | pshell / LAMMPS | paired runs: median (range) |"
        sep += "---|---|---|"
    head += " pshell " + " / ".join(c for c, _ in FLUID_PARTS) + " / rest (s) | neighbour builds pshell" + \
        (" / LAMMPS |" if args.lammps else " |")
    sep += "---|---|"
    out = ["### RHEO: the official fluid, oxidation and ice-cube decks and benchmarks/in.rheo_dam_break_3d "
           "(only run N changed)", "",
           head, sep]
    for r in rows:
        if "pshell" not in r:
            out.append(f"| {r['case']} | {r.get('atoms', '')} | {r['ranks']} | {r['steps']} | does not run: "
                       f"{r['error']} |" + (f" {r['lammps'] / 1e3:.0f} k | | |" if args.lammps else "") + " | |")
            continue
        line = f"| {r['case']} | {r['atoms']:,} | {r['ranks']} | {r['steps']} | {r['pshell'] / 1e3:.0f} k |"
        if args.lammps:
            line += f" {r['lammps'] / 1e3:.0f} k | {r['pshell'] / r['lammps']:.2f}x | {paired_cell(r)} |"
        p = r["parts"]
        cols = [sum(p.get(k, 0.0) for k in keys) for _, keys in FLUID_PARTS]
        rest = sum(p.get(k, 0.0) for k in LOOP_SECTIONS) - sum(cols)     # integration, other fixes, lists, output
        line += " " + " / ".join(f"{c:.2f}" for c in cols + [rest]) + " |"
        line += f" {r.get('builds')}" + (f" / {r.get('lammps_builds')} |" if args.lammps else " |")
        out.append(line)
    return "\n".join(out) + "\n"


def restart_io(args):
    """Best write and read times of ``args.repeat`` write/read pairs (each pair in one directory)."""
    n = 50 if args.quick else 100
    write = read = float("inf")
    for _ in range(args.repeat):
        d = tempfile.mkdtemp(dir=args.work)
        open(os.path.join(d, "w.in"), "w").write(RESTART_DECK.format(n=n))
        open(os.path.join(d, "r.in"), "w").write(READ_DECK)
        run(pshell_cmd(2, "w.in", {}), d)
        log = open(os.path.join(d, "log.bench")).read()
        line = [ln for ln in log.splitlines() if ln.startswith("Wrote restart")][0]
        write = min(write, float(SECS.findall(line)[0]))
        size = os.path.getsize(os.path.join(d, "big.h5"))
        run(pshell_cmd(2, "r.in", {}), d)
        log = open(os.path.join(d, "log.bench")).read()
        line = [ln for ln in log.splitlines() if ln.startswith("Reading restart")][0]
        read = min(read, float(SECS.findall(line)[0]))
        shutil.rmtree(d, ignore_errors=True)
    res = {"particles": n ** 3, "bonds": 3 * n ** 3, "write_s": write, "read_s": read, "mb": size / 1e6}
    print(f"  restart {n ** 3} particles, {3 * n ** 3} bonds at 2 ranks: write {write:.2f} s, read {read:.2f} s",
          flush=True)
    return res


def markdown(perf, lj, rst, args, elapsed):
    out = [f"Machine: {describe()}.  Date: {time.strftime('%Y-%m-%d %H:%M')}.  "
           f"Best of {args.repeat} runs per case.  Benchmark wall time {elapsed:.0f} s.", ""]
    head = "| atoms | ranks | steps | pshell atom-steps/s |"
    sep = "|---|---|---|---|"
    if args.lammps:
        head += " LAMMPS rheo/shell | pshell / LAMMPS rheo | LAMMPS bpm/spring |"
        sep += "---|---|---|"
    out += ["### perf_rheo lattice (all bonds enabled, surface detection on)", "", head, sep]
    for r in perf:
        line = f"| {r['atoms']:,} | {r['ranks']} | {r['steps']} | {r['pshell'] / 1e6:.2f} M |"
        if args.lammps:
            line += (f" {r['lammps_rheo'] / 1e6:.2f} M | {r['pshell'] / r['lammps_rheo']:.1f}x |"
                     f" {r['lammps_bpm'] / 1e6:.1f} M |")
        out.append(line)
    out += ["", "### LJ melt (benchmarks/in.lj, 32,000 atoms, lj/cut 2.5)", "",
            "| ranks | steps/s | atom-steps/s |", "|---|---|---|"]
    for r in lj:
        out.append(f"| {r['ranks']} | {r['sps']:.1f} | {r['rate'] / 1e6:.2f} M |")
    out += ["", "### Restart I/O at 2 ranks", "",
            "| particles | bonds | file size | write_restart | read_restart |", "|---|---|---|---|---|",
            f"| {rst['particles']:,} | {rst['bonds']:,} | {rst['mb']:.0f} MB | {rst['write_s']:.2f} s | "
            f"{rst['read_s']:.2f} s |"]
    return "\n".join(out) + "\n"


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--lammps", help="venv holding the lammps wheel (bin/lmp, lib/)")
    ap.add_argument("--quick", action="store_true", help="smaller sizes (a check that the script works)")
    ap.add_argument("--repeat", type=int, default=3, help="runs per case; the best counts (default 3)")
    ap.add_argument("--out", help="also write the tables to this file")
    ap.add_argument("--only", choices=("all", "fluid", "bpm"), default="all",
                    help="run every table, or only the fluid or the bpm/spring one")
    args = ap.parse_args()
    if args.repeat < 1:
        ap.error("--repeat must be at least 1")
    t0 = time.perf_counter()
    args.work = tempfile.mkdtemp(prefix="pshell-bench-")
    try:
        print("pshell benchmarks:", describe(), flush=True)
        head = f"Machine: {describe()}.  Best of {args.repeat} runs per case.\n\n"
        if args.only == "bpm":
            text = head + bpm_markdown(bpm_table(args), args)
        elif args.only == "fluid":
            text = head + fluid_markdown(fluid_table(args), args)
        else:
            fluid = fluid_markdown(fluid_table(args), args)
            perf = perf_table(args)
            lj = lj_table(args)
            rst = restart_io(args)
            bpm = bpm_markdown(bpm_table(args), args)
            text = markdown(perf, lj, rst, args, time.perf_counter() - t0) + "\n" + bpm + "\n" + fluid
    finally:
        shutil.rmtree(args.work, ignore_errors=True)
    print(text)
    if args.out:
        open(args.out, "w").write(text)


if __name__ == "__main__":
    main()
