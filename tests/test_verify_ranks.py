"""The rank-agreement part of the verification report (pshell/verify/ranks.py, report.py): which
broken-bond records differ between rank counts, and the strain margins of such near ties, measured on a
pair pulled just past eps_c (the strain from the dumped positions against the exact strain of the set-up)."""

import numpy as np

from conftest import serial_only
from pshell.output.broken_log import LOG_DTYPE
from pshell.verify import ranks, report


def records(rows):
    out = np.zeros(len(rows), dtype=LOG_DTYPE)
    for k, (i, j, t) in enumerate(rows):
        out[k]["id1"], out[k]["id2"], out[k]["step"] = i, j, t
    return out


def test_differing_records_pairs_breaks_by_occurrence():
    ref = records([(1, 2, 10), (3, 4, 20), (1, 2, 30), (5, 6, 40)])
    run = records([(1, 2, 10), (3, 4, 21), (1, 2, 30), (7, 8, 50)])
    assert ranks.differing_records(ref, run) == [(3, 4, 20, 21), (5, 6, 40, None), (7, 8, None, 50)]
    assert ranks.differing_records(ref, ref) == []


def test_discussion_names_every_moved_break():
    tie = dict(id1=3, id2=4, step1=20, stepN=21, steps=[20, 21], eps_c=0.03, margin1=[2e-9, 1e-6],
               marginN=[-1e-9, 1e-6], dx=5e-9)
    row = dict(max_dx=1e-7, records_identical=False, differing=[(3, 4, 20, 21)], near_ties=[tie])
    text = report.ranks_discussion({"deck": dict(rows={1: dict(max_dx=0.0, records_identical=True), 2: row})})
    assert "except 1 break(s)" in text and "bond 3-4 breaks at step 20 on 1 rank and at step 21 on 2 ranks" in text
    assert "2.00e-09 at step 20" in text and "-1.00e-09 at step 20" in text
    same = report.ranks_discussion({"deck": dict(rows={1: dict(max_dx=0.0, records_identical=True)})})
    assert "bit for bit" in same and "identical at every rank count" in same


PAIR = """units lj
dimension 2
atom_style bond
boundary f f p
region box block -5 5 -5 5 -0.5 0.5 units box
create_box 1 box bond/types 1
create_atoms 1 single -0.5 0 0 units box
create_atoms 1 single 0.5 0 0 units box
mass 1 1.0
pair_style zero 1.5
pair_coeff * *
bond_style rheo/shell t/form 0.0
bond_coeff 1 1.0 0.1 0.0
create_bonds many all all 1 0.5 1.5
group left id 1
group right id 2
velocity left set -0.05 0 0 units box
velocity right set 0.05 0 0 units box
fix 1 all nve
fix 2 all setforce 0 0 0
timestep 0.01
run 300
"""


@serial_only()
def test_near_ties_measures_the_strain_of_a_moved_break(tmp_path):
    """Two atoms drift apart at relative speed 0.1 without forces (setforce), the bond enabled at step 1 with
    r0 = 1.001: strain(s) = 0.001 (s - 1) / 1.001, which first exceeds eps_c = 0.1 at step 102.  A fake
    'moved' record (step 103 at 2 ranks) must give the exact margins at steps 102 and 103 and dx = 0 (the
    runs are identical)."""
    deck = tmp_path / "pair.in"
    deck.write_text(PAIR)
    out = ranks.near_ties(str(deck), {}, {2: [(1, 2, 102, 103)]}, str(tmp_path))[2][0]
    exact = [0.001 * (s - 1) / 1.001 - 0.1 for s in (102, 103)]
    assert out["steps"] == [102, 103] and out["eps_c"] == 0.1
    assert np.allclose(out["margin1"], exact, rtol=0, atol=1e-12)
    assert np.allclose(out["marginN"], exact, rtol=0, atol=1e-12)
    assert out["dx"] == 0.0
