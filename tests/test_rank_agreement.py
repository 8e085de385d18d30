"""Every example deck at 1, 2, 3 and 4 ranks (issue 3 and 6 acceptance; SPEC 9).

Each run wraps the example in a deck that includes it and then writes the final state with 17
significant digits (the examples' own dumps use LAMMPS's default %g, too coarse for 1e-12).

Each rank count runs in its own ``mpirun`` (3 and 4 ranks oversubscribe this 2-core machine).  The
runs must agree: the bond count and shell-bond count at every step exactly; the final positions
to 1e-12 (summation order of forces differs between decompositions, so bits may differ; 1e-12 over
460 steps leaves room for the round-off growth of a few hundred steps, which is about 1e-14 here);
the broken-bond records (ids and step) exactly.
"""

import os

import numpy as np
import pytest

from conftest import run_pshell, serial_only
from pshell.io.dumpfile import read_dump

SCENE = os.path.join(os.path.dirname(__file__), "..", "examples", "oxidize_tear_3d", "in.oxidize_tear")
FINAL = "write_dump all custom final.dump id x y z vx vy vz modify sort id format float %.17g\n"


def wrapped(deck, directory):
    """A deck in ``directory`` that runs ``deck`` and writes the full-precision final state."""
    path = directory / "wrapped.in"
    path.write_text(f"include {os.path.abspath(deck)}\n" + FINAL)
    return str(path)


SMALL = ["-var", "nx", "10", "-var", "ny", "5", "-var", "nz", "5", "-var", "tform", "0.25",
         "-var", "nform", "60", "-var", "npull", "400", "-var", "vpull", "0.5",
         "-var", "nthermo", "1", "-var", "ndump", "460", "-echo", "none", "-screen", "none"]


def thermo_rows(log):
    """(step, bonds, v_shell) of every thermo row of the log."""
    rows, on = [], False
    for line in open(log):
        w = line.split()
        if w[:2] == ["Step", "Time"]:
            on = True
            continue
        if on and w and w[0].isdigit() and len(w) == 6:
            rows.append((int(w[0]), int(w[3]), float(w[4])))
        elif on:
            on = False
    return rows


@serial_only()
def test_example_agrees_on_1_to_4_ranks(tmp_path):
    results = {}
    for n in (1, 2, 3, 4):
        d = tmp_path / f"n{n}"
        d.mkdir()
        proc = run_pshell([wrapped(SCENE, d)] + SMALL, nprocs=n, cwd=d, timeout=240)
        assert proc.returncode == 0, proc.stderr[-2000:]
        step, cols, rows = read_dump(d / "final.dump")[0]
        broken = read_dump(d / "tear.broken.dump")
        recs = np.concatenate([r for _, _, r in broken]) if broken else np.zeros((0, 7))
        results[n] = dict(thermo=thermo_rows(d / "log.pshell"), step=step,
                          x=rows[:, [cols.index(c) for c in ("x", "y", "z")]], ids=rows[:, 0], recs=recs)
    ref = results[1]
    assert len(ref["thermo"]) == 61 + 401             # every step of both runs: 0..60, then 60..460
    assert ref["thermo"][0][1] < ref["thermo"][-1][1] or len(ref["recs"]) > 0
    assert len(ref["recs"]) > 0, "the scene must break bonds for this test to mean anything"
    for n in (2, 3, 4):
        r = results[n]
        assert r["thermo"] == ref["thermo"], f"{n} ranks: bond counts differ from 1 rank"
        assert r["step"] == ref["step"] and np.array_equal(r["ids"], ref["ids"])
        assert np.allclose(r["x"], ref["x"], rtol=0, atol=1e-12), f"{n} ranks: positions differ"
        a, b = r["recs"], ref["recs"]
        assert a.shape == b.shape
        assert np.array_equal(a[:, 1:4], b[:, 1:4]), f"{n} ranks: broken-bond records differ"
        assert np.allclose(a[:, 4:], b[:, 4:], rtol=0, atol=1e-12)


SHEET = os.path.join(os.path.dirname(__file__), "..", "examples", "sheet_tear_2d", "in.sheet_tear")
SHEET_SMALL = ["-var", "nx", "24", "-var", "ny", "10", "-var", "vpull", "0.1", "-var", "nsteps", "600",
               "-var", "ndump", "600", "-echo", "none", "-screen", "none"]


@serial_only()
def test_sheet_example_agrees_on_1_to_4_ranks(tmp_path):
    """The 2D sheet (bonds only, fix nve): same broken-bond records and final positions within 1e-12."""
    results = {}
    for n in (1, 2, 3, 4):
        d = tmp_path / f"n{n}"
        d.mkdir()
        proc = run_pshell([wrapped(SHEET, d)] + SHEET_SMALL, nprocs=n, cwd=d, timeout=240)
        assert proc.returncode == 0, proc.stderr[-2000:]
        step, cols, rows = read_dump(d / "final.dump")[0]
        recs = np.concatenate([r for _, _, r in read_dump(d / "sheet.broken.dump")])
        results[n] = (rows, recs)
    rows1, recs1 = results[1]
    assert len(recs1) > 0, "the sheet must tear for this test to mean anything"
    for n in (2, 3, 4):
        rows, recs = results[n]
        assert np.array_equal(rows[:, 0], rows1[:, 0])
        assert np.allclose(rows[:, 1:4], rows1[:, 1:4], rtol=0, atol=1e-12), f"{n} ranks: positions differ"
        assert np.array_equal(recs[:, 1:4], recs1[:, 1:4]), f"{n} ranks: broken-bond records differ"
