"""Sections 5 and 6: every example deck at 1, 2, 3 and 4 ranks (``mpirun -n N python -m pshell DECK``,
3 and 4 ranks oversubscribe a 2-core machine), and the invariant mode (``--check``).

Agreement against 1 rank: max |dx| of the final positions (last snapshot of the deck's atom dump, by
id), the thermo rows (step and bond counts of every thermo line), and the broken-bond records of
``broken_bonds.h5`` (id1, id2, step identical; midpoints within round-off).
"""

import os
import tempfile

import numpy as np

from . import common

EXAMPLE_RUNS = {
    "oxidize_tear_3d": (common.OXIDIZE_DECK, "tear.atoms.dump",
                        dict(nx=10, ny=5, nz=5, tform=0.25, nform=60, npull=400, vpull=0.5, nthermo=10, ndump=460)),
    "sheet_tear_2d": (common.SHEET_DECK, "sheet.atoms.dump", dict(nx=30, ny=12, nsteps=2000, ndump=100)),
}
RANKS = (1, 2, 3, 4)


def _args(deck, variables, check=False):
    args = [deck]
    for k, v in variables.items():
        args += ["-var", k, str(v)]
    args += ["-echo", "none", "-screen", "none"]
    if check:
        args.append("--check")
    return args


def thermo_rows(log):
    """Every thermo line of a pshell log, as tuples of its words (header lines start the blocks)."""
    rows, on = [], False
    for line in open(log):
        w = line.split()
        if w[:1] == ["Step"]:
            on = True
            continue
        if on and w and w[0].isdigit():
            rows.append(tuple(w))
        elif on:
            on = False
    return rows


def read_run(d, dumpname):
    from ..io.dumpfile import read_dump
    from ..output.broken_log import read_log
    snaps = read_dump(os.path.join(d, dumpname))
    step, cols, rows = snaps[-1]
    rows = rows[np.argsort(rows[:, cols.index("id")])]
    x = rows[:, [cols.index(c) for c in ("x", "y", "z") if c in cols]]
    log = os.path.join(d, "broken_bonds.h5")
    rec = read_log(log) if os.path.exists(log) else None
    return dict(step=step, ids=rows[:, cols.index("id")], x=x, rec=rec, thermo=thermo_rows(os.path.join(d, "log.pshell")))


def compare(ref, r):
    out = dict(step=r["step"] == ref["step"], ids=bool(np.array_equal(r["ids"], ref["ids"])))
    out["max_dx"] = float(np.abs(r["x"] - ref["x"]).max()) if out["ids"] else float("nan")
    # thermo: step, atoms and bond counts must be equal; float columns (ke) compared separately
    out["thermo_rows"] = len(r["thermo"])
    ints_equal = len(r["thermo"]) == len(ref["thermo"]) and all(
        [w for w in a if w.lstrip("-").isdigit()] == [w for w in b if w.lstrip("-").isdigit()]
        for a, b in zip(r["thermo"], ref["thermo"]))
    out["thermo_counts_equal"] = ints_equal
    a, b = r["rec"], ref["rec"]
    if a is None or b is None:
        out.update(nrec=0 if a is None else len(a), nrec_ref=0 if b is None else len(b),
                   records_identical=(a is None and b is None), rec_dx=0.0)
    else:
        same = len(a) == len(b) and all(np.array_equal(a[c], b[c]) for c in ("id1", "id2", "time"))
        dx = max(float(np.abs(a[c] - b[c]).max()) for c in ("x", "y", "z")) if same and len(a) else 0.0
        out.update(nrec=len(a), nrec_ref=len(b), records_identical=same, rec_dx=dx)
    return out


def full_precision_deck(deck, base):
    """A copy of ``deck`` with ``dump_modify 1 format float %.17g`` after its ``dump_modify 1 sort id``
    (the decks dump with %g, 6 digits, which cannot show round-off differences)."""
    import re
    text = open(deck).read()
    new, n = re.subn(r"^(dump_modify\s+1\s+sort\s+id[^\n]*)$", r"\g<1>\ndump_modify 1 format float %.17g", text,
                     flags=re.M)
    if n != 1:
        raise RuntimeError(f"{deck}: expected one 'dump_modify 1 sort id' line")
    path = os.path.join(base, os.path.basename(deck))
    with open(path, "w") as fh:
        fh.write(new)
    return path


def collect(log=print):
    import shutil
    base = tempfile.mkdtemp(prefix="pshell-verify-ranks-")
    try:
        return _collect(base, log)
    finally:
        shutil.rmtree(base, ignore_errors=True)


def _collect(base, log):
    out = {}
    for name, (deck0, dumpname, variables) in EXAMPLE_RUNS.items():
        deck = full_precision_deck(deck0, base)
        runs, walls = {}, {}
        for n in RANKS:
            d = os.path.join(base, f"{name}-n{n}")
            os.makedirs(d)
            proc, wall = common.run_cli(_args(deck, variables), n, d)
            if proc.returncode != 0:
                raise RuntimeError(f"{name} at {n} ranks failed: {proc.stderr[-2000:]}")
            runs[n] = read_run(d, dumpname)
            walls[n] = wall
        rows = {n: dict(compare(runs[1], runs[n]), wall=walls[n]) for n in RANKS}
        # --check at 2 ranks
        d = os.path.join(base, f"{name}-check")
        os.makedirs(d)
        proc, wall = common.run_cli(_args(deck, variables, check=True), 2, d)
        chk = dict(returncode=proc.returncode, wall=wall, stderr=proc.stderr.strip()[-500:])
        if proc.returncode == 0:
            chk.update(compare(runs[2], read_run(d, dumpname)))
        out[name] = dict(rows=rows, check=chk, variables=variables, natoms=len(runs[1]["ids"]))
        log(f"  ranks: {name} at 1-4 ranks and --check at 2 ranks")
    return out


# ---- --check in-process at 2 ranks on the convergence scenes (worker jobs) ---------------------------------
def check_job(scene):
    """Run one scene of section 1 without and with the invariant checks; the checks must not change the
    trajectory and must pass every step."""
    from . import convergence as cv
    if scene == "block":
        plain = cv.block_job(0.005)
        checked = cv.block_job(0.005, check=True)
    else:
        ec, gamma, v1, v2, T = cv.SCENES[scene]
        plain = cv.pair_job(0.0125, ec, gamma, v1, v2, T)
        checked = cv.pair_job(0.0125, ec, gamma, v1, v2, T, check=True)
    if "error" in checked:
        return dict(error=checked["error"])
    dx = float(np.abs(np.array(plain["x"]) - np.array(checked["x"])).max())
    return dict(steps_checked=checked["steps_checked"], steps=checked["steps"], max_dx=dx,
                wall_plain=plain["wall_deck"], wall_check=checked["wall_deck"])


def check_collect(log=print):
    scenes = ["osc_g0.2", "brk_g0", "block"]
    res, wall = common.launch([dict(name=s, func="pshell.verify.ranks:check_job", kwargs=dict(scene=s))
                               for s in scenes], 2, label="check")
    log(f"  --check: {len(scenes)} scenes at 2 ranks in {wall:.1f} s")
    return {r["name"]: (r["result"] if r["result"] is not None else {"error": r["error"]}) for r in res}
