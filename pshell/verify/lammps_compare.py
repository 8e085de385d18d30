"""Section 4: the LAMMPS decks side by side with LAMMPS.

Trajectories: pshell runs each LAMMPS reference deck (``tests/data/lammps_shared/{a_two_particle,b_timer}``
and the free-oxidation variants of tests/data/lammps) in this process, serially; its per-step atom dump is
compared with the stored LAMMPS references (positions, velocities, applied forces at every step).
Decks whose bonds come from ``create_bonds`` are also run with ``-var tform`` lowered by one timestep,
which moves pshell's enabling onto LAMMPS's step (SPEC 3).

Event steps: both codes run the deck with one more per-atom output, ``nbond/shell`` (enabled shell
bonds per atom) added to ``compute rp ... rheo/property/atom`` and to the atom dump; events per pair:
*created* (the bond appears in the bond dump), *enabled* (nbond/shell of its lower atom rises), and
*broken* / *deleted* (the bond leaves the dump while enabled / pending).  LAMMPS's events are stored in
``docs/verification/lammps_events.csv``, made by::

    .venv/bin/python -m pshell.verify.lammps_compare --lammps /work/lmp

(LAMMPS 22 Jul 2025 update 4 from the ``lammps==2025.7.22.4.0`` wheel, serial; that command also
checks that the fresh LAMMPS runs reproduce the stored reference trajectories and records the largest
difference in the CSV).
"""

import csv
import os
import re
import subprocess
import sys
import tempfile


from . import common

A_DECK = os.path.join(common.SHARED_REF, "a_two_particle", "in.two_particle")
B_DECK = os.path.join(common.SHARED_REF, "b_timer", "in.timer")
EVENTS_CSV = os.path.join(common.ROOT, "docs", "verification", "lammps_events.csv")

# name: (deck, variables, reference kind, tform shift for create_bonds decks or None, atom tags)
DECKS = {
    "a1_pull_g0": ("a", dict(v0=0.01, gam=0.0, mode="pull", oxgrp="none", nstep=1000), 0.5 - 0.01),
    "a1_pull_g05": ("a", dict(v0=0.01, gam=0.5, mode="pull", oxgrp="none", nstep=1000), 0.5 - 0.01),
    "a2_oxpull_g0": ("a", dict(v0=0.01, gam=0.0, mode="pull", oxgrp="all", nstep=3000), None),
    "a3_free_osc": ("a", dict(v0=0.05, gam=0.0, mode="free", oxgrp="none", nstep=1000), 0.5 - 0.01),
    "a3_free_brk": ("a", dict(v0=0.2, gam=0.1, mode="free", oxgrp="none", nstep=1000), 0.5 - 0.01),
    "b1_create_dt0.01": ("b", dict(oxgrp="none", dt=0.01, tform=1.0), 0.99),
    "b2_oxid_dt0.01": ("b", dict(oxgrp="all", dt=0.01, tform=1.0), None),
    "b3_create_dt0.1": ("b", dict(oxgrp="none", dt=0.1, tform=1.0, nstep=40, vA=0.3), None),
    "ox_free_brk": ("x", dict(oxgrp="all", mode="free", v0=0.2, gam=0.1, nstep=300), None),
    "ox_free_osc": ("x", dict(oxgrp="all", mode="free", v0=0.05, gam=0.0, nstep=600), None),
    "ox_free_damp": ("x", dict(oxgrp="all", mode="free", v0=0.05, gam=0.5, nstep=600), None),
}

# Why the codes differ, per deck (SPEC sections; docs/commands.md "Where pshell differs from LAMMPS").
T3 = "[SPEC 3, timer at run set-up](commands.md#timer-at-run-set-up)"
T2 = "[SPEC 3, timer comparison](commands.md#timer-comparison)"
S4 = "[SPEC 4, solid partners](commands.md#solid-partners)"
EXPLAIN = {
    "a1": f"create_bonds before the first run: LAMMPS ticks the timer at run set-up, pshell does not ({T3}), so "
          "pshell enables one step later (50 vs 49) with r0 one step longer and breaks one step later. Under "
          "fix setforce nothing moves differently, so positions and velocities agree anyway; with t/form - dt "
          "the event steps agree too.",
    "a2": "Bonds made by fix rheo/oxidation: the same steps in both codes (SPEC 3: the first tick is in the creation "
          "step); broken bonds leave LAMMPS's topology at once and stay in pshell's as type 0, invisible to "
          "dump local ([broken bonds](commands.md#broken-bonds-are-kept-as-type-0)).",
    "a3": f"As a1 ({T3}): the one-step later enabling changes r0 and the free trajectory; with t/form - dt both enable "
          "at 49 and the trajectories agree.",
    "b1": f"Pairs A, B as a1 ({T3}). Pair C (solid partner): LAMMPS deletes the pending bond at set-up (a solid "
          f"carries rsurface = h > rsurf); pshell never deletes on a solid end ({S4}) and enables it; the pair is at "
          "rest at r0, so it applies no force.",
    "b2": f"Oxidation: pairs A, B on the same steps. Pair C: LAMMPS creates and deletes the bond within every step "
          f"(never visible in a dump), pshell creates it once and enables it ({S4}); no force at rest.",
    "b3": f"dt 0.1, t/form 1.0: LAMMPS needs 11 ticks (10 x 0.1 = 0.9999999999999999) and ticks once at set-up; "
          f"pshell ticks 10 times with a 1e-6 dt tolerance ({T2}, {T3}): both enable pair B at step 10. "
          f"Pair C as b1 ({S4}).",
    "ox": "Bonds made by fix rheo/oxidation under free dynamics: same events, same trajectories.",
}


def explain(name):
    return EXPLAIN[name[:2] if name.startswith(("a", "b")) else "ox"]


def deck_text(kind):
    """The deck text with nbond/shell added to compute rp and to the atom dump (outputs only)."""
    path = A_DECK if kind in ("a", "x") else B_DECK
    text = open(path).read()
    m = re.search(r"^(compute\s+rp\s+all\s+rheo/property/atom)([^\n]*)$", text, flags=re.M)
    if not m:
        raise RuntimeError(f"{path}: no 'compute rp ... rheo/property/atom' line")
    nprops = len(m.group(2).split())
    text = text[:m.start()] + m.group(1) + m.group(2) + " nbond/shell" + text[m.end():]
    text, n = re.subn(r"^(dump\s+2\s+all\s+custom[^\n]*)$", rf"\g<1> c_rp[{nprops + 1}]", text, flags=re.M)
    if n != 1:
        raise RuntimeError(f"{path}: expected one 'dump 2 all custom' line")
    return text, f"c_rp[{nprops + 1}]"


# ---- reading outputs ------------------------------------------------------------------------------------------
def atom_rows(path):
    """{step: {id: {column: value}}} of a text dump."""
    from ..io.dumpfile import read_dump
    out = {}
    for step, cols, rows in read_dump(path):
        out[step] = {int(r[cols.index("id")]): dict(zip(cols, r)) for r in rows}
    return out


def reference_rows(name):
    """LAMMPS per-step x, vx, fx (and y, z ... where stored) of both or all atoms."""
    kind = DECKS[name][0]
    out = {}
    if kind == "a":
        with open(os.path.join(common.SHARED_REF, "a_two_particle", f"{name}.csv")) as fh:
            for r in csv.DictReader(fh):
                s = int(r["step"])
                out[s] = {1: {"x": float(r["x1"]), "vx": float(r["vx1"]), "fx": float(r["fx1_applied"])},
                          2: {"x": float(r["x2"]), "vx": float(r["vx2"]), "fx": float(r["fx2_applied"])}}
    elif kind == "b":
        with open(os.path.join(common.SHARED_REF, "b_timer", f"atoms_{name}.csv")) as fh:
            for r in csv.DictReader(fh):
                out.setdefault(int(r["step"]), {})[int(r["id"])] = {
                    c: float(r[c]) for c in ("x", "y", "z", "vx", "vy", "vz", "fx", "fy", "fz")}
    else:
        out = atom_rows(os.path.join(common.EXTRA_REF, f"atoms_{name}.dump"))
    return out


def max_differences(ours, ref):
    """Max |dx|, |dv|, |df| over all steps and atoms present in the reference (and the step counts)."""
    d = {"x": 0.0, "v": 0.0, "f": 0.0}
    missing = 0
    for step, atoms in ref.items():
        if step not in ours:
            missing += 1
            continue
        for tag, cols in atoms.items():
            o = ours[step][tag]
            for c, val in cols.items():
                if c[0] in "vf" and len(c) == 2:
                    key = c[0]
                elif c in ("x", "y", "z"):
                    key = "x"
                else:
                    continue
                d[key] = max(d[key], abs(o[c] - val))
    return dict(dx=d["x"], dv=d["v"], df=d["f"], steps=len(ref), missing=missing)


def events(bond_dump, atoms, shell_col, pairs=None):
    """Per pair: list of (event, step) from a bond dump (index btype batom1 batom2 ...) and the atom
    dump's nbond/shell column (enabled bonds of the lower atom)."""
    from ..io.dumpfile import read_dump
    live = {}
    out = {}
    enabled_state = {}
    for step, cols, rows in read_dump(bond_dump):
        now = set()
        for r in rows:
            pair = (int(r[2]), int(r[3]))
            now.add(pair)
            if pair not in live:
                out.setdefault(pair, []).append(("created", step))
                enabled_state[pair] = False
        # enabling from the lower atom's nbond/shell count rising
        for pair in now:
            a = min(pair)
            prev = atoms.get(step - 1, {}).get(a, {}).get(shell_col, 0.0) if step > 0 else 0.0
            cur = atoms.get(step, {}).get(a, {}).get(shell_col, 0.0)
            if not enabled_state[pair] and cur > prev or (not enabled_state[pair] and step == 0 and cur > 0):
                out[pair].append(("enabled", step))
                enabled_state[pair] = True
        for pair in live:
            if pair not in now:
                out.setdefault(pair, []).append(("broken" if enabled_state.get(pair) else "deleted", step))
                enabled_state[pair] = False
        live = {p: True for p in now}
    return out


PAIRS = {"a": [(1, 2)], "x": [(1, 2)], "b": [(1, 2), (3, 4), (5, 6)]}


def events_text(ev, kind):
    """'1-2: created 1, enabled 50, broken 808; ...' with long create/delete cycles summarised."""
    parts = []
    for pair in sorted(set(ev) | set(PAIRS[kind])):
        seq = ev.get(pair)
        if not seq:
            parts.append(f"{pair[0]}-{pair[1]}: never in the bond dump")
        elif len(seq) > 12:
            kinds = {k for k, _ in seq}
            nc = sum(1 for k, _ in seq if k == "created")
            parts.append(f"{pair[0]}-{pair[1]}: {'/'.join(sorted(kinds))} {nc} times (steps {seq[0][1]}..{seq[-1][1]})")
        else:
            parts.append(f"{pair[0]}-{pair[1]}: " + ", ".join(f"{k} {s}" for k, s in seq))
    return "; ".join(parts)


# ---- pshell side ---------------------------------------------------------------------------------------------------
def run_pshell(name, tform=None):
    kind, variables, _ = DECKS[name]
    text, col = deck_text(kind)
    v = dict(variables, tag="p")
    if tform is not None:
        v["tform"] = tform
    run = common.run_text(text, variables=v, name=os.path.basename(A_DECK if kind != "b" else B_DECK))
    if run.error:
        raise RuntimeError(f"pshell failed on {name}: {run.error}")
    atoms = atom_rows("atoms_p.dump")
    return atoms, events_text(events("bond_p.dump", atoms, col), kind), run.wall


def read_lammps_events():
    out = {}
    if not os.path.exists(EVENTS_CSV):
        return out
    with open(EVENTS_CSV) as fh:
        for r in csv.DictReader(line for line in fh if not line.startswith("#")):
            out[r["deck"]] = r
    return out


def collect(log=print):
    lmp = read_lammps_events()
    rows = []
    with common.scratch(prefix="pshell-verify-lammps-"):
        for name, (kind, variables, shift) in DECKS.items():
            ref = reference_rows(name)
            atoms, ev, wall = run_pshell(name)
            row = dict(name=name, unchanged=max_differences(atoms, ref), events=ev, wall=wall,
                       lammps_events=lmp.get(name, {}).get("events", "(missing: run --lammps)"),
                       lammps_repro=lmp.get(name, {}).get("repro_max_diff"), explain=explain(name))
            if shift is not None:
                atoms2, ev2, _ = run_pshell(name, tform=shift)
                row["shifted"] = max_differences(atoms2, ref)
                row["shift_tform"] = shift
                row["events_shifted"] = ev2
            row["same_events"] = row["events"] == row["lammps_events"]
            rows.append(row)
    log(f"  lammps: {len(rows)} decks compared")
    return rows


# ---- making the LAMMPS event table (needs LAMMPS) ---------------------------------------------------------------
def make_lammps_events(lmp_dir, out=EVENTS_CSV):
    """Run LAMMPS on every deck (with the nbond/shell output) and write the event table."""
    exe = os.path.join(lmp_dir, "bin", "lmp")
    env = dict(os.environ, LD_LIBRARY_PATH=os.path.join(lmp_dir, "lib"))
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for name, (kind, variables, _) in DECKS.items():
            text, col = deck_text(kind)
            deck = os.path.join(tmp, f"in.{kind}")
            with open(deck, "w") as fh:
                fh.write(text)
            args = [exe, "-in", deck, "-screen", "none", "-log", "none", "-var", "tag", "L"]
            for k, v in variables.items():
                args += ["-var", k, str(v)]
            subprocess.run(args, cwd=tmp, env=env, check=True, capture_output=True, timeout=600)
            atoms = atom_rows(os.path.join(tmp, "atoms_L.dump"))
            ev = events(os.path.join(tmp, "bond_L.dump"), atoms, col)
            diff = max_differences(atoms, reference_rows(name))
            rows.append(dict(deck=name, events=events_text(ev, kind),
                             repro_max_diff=f"{max(diff['dx'], diff['dv'], diff['df']):.3g}"))
            print(name, rows[-1]["events"], rows[-1]["repro_max_diff"])
    os.makedirs(os.path.dirname(out), exist_ok=True)
    with open(out, "w", newline="") as fh:
        fh.write("# LAMMPS 22 Jul 2025 update 4 (lammps==2025.7.22.4.0 wheel), serial; made by "
                 "'python -m pshell.verify.lammps_compare --lammps DIR' (see pshell/verify/lammps_compare.py)\n")
        w = csv.DictWriter(fh, fieldnames=["deck", "events", "repro_max_diff"])
        w.writeheader()
        w.writerows(rows)


def _main(argv):
    if len(argv) == 2 and argv[0] == "--lammps":
        make_lammps_events(argv[1])
        return 0
    print("usage: python -m pshell.verify.lammps_compare --lammps LAMMPS_VENV_DIR")
    return 2


if __name__ == "__main__":
    raise SystemExit(_main(sys.argv[1:]))
