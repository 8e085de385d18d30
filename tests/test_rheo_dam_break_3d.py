"""The 3D dam-break benchmark deck (benchmarks/in.rheo_dam_break_3d) in pshell against LAMMPS 22Jul2025u4.

The deck is the official 2D dam-break deck's commands in 3D (about 100,000 atoms); the benchmark runs it
unchanged in both codes, so it must mean the same in both.  Reference: LAMMPS's 1-rank step-5 snapshot of
a subset of the atoms (tests/data/lammps/dam_break_3d/README.md), matched by ID (pshell's create_atoms
gives LAMMPS's 1-rank IDs, decision P10).

Tolerance: 1e-12 of the field's largest magnitude over the subset (x, v, f) and 1e-12 absolute on rho
(~1), as tests/test_rheo_lammps.py: pshell sums pairs in its own order (decision P13); measured after 5
steps: x 7e-17, v 5e-14, f 5e-14, rho 3e-14 on all 100,896 atoms.  Coordination must be identical.
The surface class differs on 87 of the 100,896 atoms, always the same way: pshell marks LAYER (a bulk
fluid atom with a SURFACE atom within h) where LAMMPS leaves BULK, although LAMMPS's own dump shows that
SURFACE neighbour within h (e.g. atom 183 and SURFACE atom 91, 1.587 apart, h = 2.2).  pshell follows the
symmetric LAYER rule that RHEO_SPEC 3.9 found in the binary on 2D decks; this deck has no shifting, so the
class does not enter the dynamics.  The test holds every other status bit, and every other atom, exact.

The deck runs as the benchmark runs it, ``python -m pshell DECK`` in its own process, with the reference's
dump lines in place of its ``run``.  (In one Python process a 3D RHEO scene after a 2D one stops with
"per-atom field 'gradv' declared twice with different layouts", since the field registry is global and
``gradv`` has dim^2 columns; that is the registry's limit, not this deck's.)
"""

import os

import numpy as np
import pytest

import conftest
from pshell.io.dumpfile import read_dump
from pshell.state import status as st

HERE = os.path.dirname(os.path.abspath(__file__))
DECK = os.path.join(os.path.dirname(HERE), "benchmarks", "in.rheo_dam_break_3d")
REF = os.path.join(HERE, "data", "lammps", "dam_break_3d", "ref.step5.subset.dump.gz")
TOL = 1e-12
# the reference's lines in place of the deck's run (tests/data/lammps/dam_break_3d/README.md)
DUMP = """compute            lab all rheo/property/atom status coordination
dump               d all custom 5 ref.dump id type x y z vx vy vz fx fy fz c_rho c_lab[1] c_lab[2]
dump_modify        d sort id format float %.17g
run 5
"""


@pytest.mark.slow
@conftest.serial_only()
def test_dam_break_3d_deck_matches_lammps_after_5_steps(tmp_path):
    lines = open(DECK).read().splitlines()
    text = "\n".join(ln for ln in lines if not ln.strip().startswith("run")) + "\n" + DUMP
    (tmp_path / "in.deck").write_text(text)
    proc = conftest.run_pshell(["in.deck", "-log", "none", "-echo", "none", "-screen", "none"], cwd=tmp_path,
                               timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    snaps = {step: (cols, rows) for step, cols, rows in read_dump(str(tmp_path / "ref.dump"))}
    cols, mine = snaps[5]
    assert len(mine) == 100896          # the benchmark's size: at least 100,000 atoms
    (step, rcols, ref), = read_dump(REF)
    assert step == 5 and rcols == cols
    ids = mine[:, cols.index("id")].astype(np.int64)
    ref = ref[np.argsort(ref[:, cols.index("id")])]
    idx = np.searchsorted(ids, ref[:, cols.index("id")].astype(np.int64))
    assert np.array_equal(ids[idx], ref[:, cols.index("id")].astype(np.int64))
    mine = mine[idx]
    for name, keys in (("x", ("x", "y", "z")), ("v", ("vx", "vy", "vz")), ("f", ("fx", "fy", "fz"))):
        k = [cols.index(c) for c in keys]
        err = np.max(np.abs(mine[:, k] - ref[:, k])) / np.max(np.abs(ref[:, k]))
        assert err < TOL, f"{name} differs from LAMMPS by {err:.2e} of its largest value"
    k = cols.index("c_rho")
    err = np.max(np.abs(mine[:, k] - ref[:, k]))
    assert err < TOL, f"rho differs from LAMMPS by {err:.2e}"
    k = cols.index("c_lab[2]")
    assert np.array_equal(mine[:, k], ref[:, k]), "coordination differs from LAMMPS"
    k = cols.index("c_lab[1]")
    a, b = mine[:, k].astype(np.int64), ref[:, k].astype(np.int64)
    differ = a != b
    assert np.all(a[differ] == st.LAYER) and np.all(b[differ] == st.BULK), (
        f"status differs from LAMMPS other than LAYER/BULK, first id {int(ref[differ, 0][0])}")
