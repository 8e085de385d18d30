"""Sections 5 and 6: every example deck at 1, 2, 3 and 4 ranks (``mpirun -n N python -m pshell DECK``,
3 and 4 ranks oversubscribe a 2-core machine), and the invariant mode (``--check``).

Agreement against 1 rank: max |dx| of the final positions (last snapshot of the deck's atom dump, by
id), the thermo rows (step and bond counts of every thermo line), and the broken-bond records of
``broken_bonds.h5`` (id1, id2, step; midpoints).  A record that breaks on another step at N ranks is
examined by :func:`near_ties`: the deck is run again at 1 and N ranks with both atoms of each such
bond dumped every step, which gives the bond's strain against its eps_c at the steps in question and
how far apart the two runs' positions of those atoms were then.
"""

import os
import re
import tempfile

import numpy as np

from . import common

EXAMPLE_RUNS = {
    "oxidize_tear_3d": (common.OXIDIZE_DECK, "tear.atoms.dump",
                        dict(nx=10, ny=5, nz=5, tform=0.25, nform=60, npull=400, vpull=0.5, nthermo=10, ndump=460)),
    # the deck's default size, as a user runs it
    "sheet_tear_2d": (common.SHEET_DECK, "sheet.atoms.dump", dict(nx=60, ny=24, nsteps=4000, ndump=100)),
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
        same = len(a) == len(b) and all(np.array_equal(a[c], b[c]) for c in ("id1", "id2", "step"))
        out.update(nrec=len(a), nrec_ref=len(b), records_identical=same, rec_dx=midpoint_difference(b, a),
                   differing=[] if same else differing_records(b, a))
    return out


def _breaks(rec):
    """{(id1, id2, k): (step, midpoint (3,))} of the k-th break (in time) of each pair."""
    out, seen = {}, {}
    for row in np.sort(rec, order=["step", "id1", "id2"]):
        pair = (int(row["id1"]), int(row["id2"]))
        k = seen.get(pair, 0)
        seen[pair] = k + 1
        out[pair + (k,)] = (int(row["step"]), np.array([row["x"], row["y"], row["z"]]))
    return out


def midpoint_difference(ref, rec):
    """Largest midpoint difference over the breaks both runs have on the same step (0 if none)."""
    a, b = _breaks(ref), _breaks(rec)
    return max((float(np.abs(a[k][1] - b[k][1]).max()) for k in a if k in b and a[k][0] == b[k][0]), default=0.0)


def differing_records(ref, rec):
    """[(id1, id2, step at 1 rank or None, step at N ranks or None)] for breaks that differ."""
    a = {k: v[0] for k, v in _breaks(ref).items()}
    b = {k: v[0] for k, v in _breaks(rec).items()}
    return sorted(((i, j, a.get((i, j, k)), b.get((i, j, k))) for (i, j, k) in set(a) | set(b)
                   if a.get((i, j, k)) != b.get((i, j, k))), key=lambda r: min(s for s in r[2:] if s is not None))


# ---- near ties: why a break moved to another step -------------------------------------------------------------
def _eps_c(deck):
    """{bond type: eps_c} from the deck's literal ``bond_coeff T k eps_c gamma`` lines."""
    out = {}
    for m in re.finditer(r"^bond_coeff\s+(\d+)\s+\S+\s+(\S+)", open(deck).read(), flags=re.M):
        out[int(m.group(1))] = float(m.group(2))
    return out


def _diagnostic_deck(deck, base, tags):
    """A copy of ``deck`` that also dumps the atoms ``tags`` (positions) and their bonds (type, r0) every
    step, from before its first run on."""
    lines = (f"group near_ties id {' '.join(str(t) for t in sorted(tags))}\n"
             "compute near_r0 near_ties bond/local b1\n"
             "compute near_bt near_ties property/local batom1 batom2 btype\n"
             "dump near_x near_ties custom 1 near_ties.atoms id x y z\n"
             "dump_modify near_x sort id format float %.17g\n"
             "dump near_b near_ties local 1 near_ties.bonds c_near_bt[1] c_near_bt[2] c_near_bt[3] c_near_r0\n"
             "dump_modify near_b format float %.17g\n")
    text = open(deck).read()
    new, n = re.subn(r"^(run\s)", lambda m: lines + m.group(1), text, count=1, flags=re.M)
    if n != 1:
        raise RuntimeError(f"{deck}: expected a run command")
    path = os.path.join(base, "near_ties_" + os.path.basename(deck))
    with open(path, "w") as fh:
        fh.write(new)
    return path


def _strain_series(d):
    """{(id1, id2): {step: (strain, x1, x2)}} from a diagnostic run: the strain |r - r0| / r0 at every step
    from the dumped positions, with r0 of the bond's last listing (it is no longer listed once broken)."""
    from ..io.dumpfile import read_dump
    xs = {step: {int(r[cols.index("id")]): r[[cols.index(c) for c in ("x", "y", "z")]] for r in rows}
          for step, cols, rows in read_dump(os.path.join(d, "near_ties.atoms"))}
    r0s, btypes, out = {}, {}, {}
    for step, _, rows in read_dump(os.path.join(d, "near_ties.bonds")):
        for i, j, t, r0 in rows[:, -4:]:
            key = (int(i), int(j))
            btypes[key] = int(t)
            if r0 > 0:
                r0s[key] = r0
        for key in r0s:
            x1, x2 = xs[step][key[0]], xs[step][key[1]]
            out.setdefault(key, {})[step] = (abs(float(np.sqrt(((x1 - x2) ** 2).sum())) - r0s[key]) / r0s[key], x1, x2)
    return out, btypes


def near_ties(deck, variables, differing, base):
    """``differing`` = {N: [(id1, id2, step1, stepN)]} of breaks that moved between 1 and N ranks.  For each:
    the bond's strain minus eps_c at those steps, at 1 and at N ranks (``margin1``, ``marginN``, one value per
    step in ``steps``), and ``dx``, the largest difference of its two atoms' positions between the runs at those
    steps.  Runs the diagnostic deck once at 1 rank and once at each N."""
    tags = {t for recs in differing.values() for rec in recs for t in rec[:2]}
    deck = _diagnostic_deck(deck, base, tags)
    series = {}
    for n in [1] + sorted(differing):
        d = os.path.join(base, f"near-ties-{os.path.basename(deck)}-n{n}")
        os.makedirs(d)
        proc, _ = common.run_cli(_args(deck, variables), n, d)
        if proc.returncode != 0:
            raise RuntimeError(f"near-tie run at {n} ranks failed: {proc.stderr[-2000:]}")
        series[n] = _strain_series(d)
    eps = _eps_c(deck)
    out = {}
    for n, recs in differing.items():
        rows = []
        for i, j, s1, sn in recs:
            steps = sorted(s for s in (s1, sn) if s is not None)
            ec = eps.get(series[1][1].get((i, j)))
            row = dict(id1=i, id2=j, step1=s1, stepN=sn, steps=steps, eps_c=ec)
            for m, tag in ((1, "1"), (n, "N")):
                e = series[m][0].get((i, j), {})
                row[f"margin{tag}"] = [None if s not in e or ec is None else e[s][0] - ec for s in steps]
            a, b = series[1][0].get((i, j), {}), series[n][0].get((i, j), {})
            row["dx"] = max((float(np.abs(np.concatenate(a[s][1:]) - np.concatenate(b[s][1:])).max())
                             for s in steps if s in a and s in b), default=None)
            rows.append(row)
        out[n] = rows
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
        differing = {n: r["differing"] for n, r in rows.items() if r.get("differing")}
        if differing:
            for n, ties in near_ties(deck, variables, differing, base).items():
                rows[n]["near_ties"] = ties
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
