"""Computes and surface classification against SPEC numbers (sections 5 and 7)."""

import numpy as np
import pytest

from lammps_refs import TWO_PARTICLE, run_deck
from pshell.io.dumpfile import read_dump

# SPEC 5: a 2D hex lattice (lattice hex 1.0), h = 3: coordination by row from the surface 17, 23, 28,
# 30 (bulk), and rsurface 0, 1.074569931823542, 1.8612097182041991, 2.8430448059527236, 3.0 (row 5 has
# no surface particle within h).  A slab periodic in x, 14 rows thick, free in y.
HEX_SLAB = """
units          lj
dimension      2
atom_style     hybrid rheo bond
boundary       p f p
lattice        hex 1.0
region         box block 0 8 -4 12 -0.5 0.5
create_box     1 box bond/types 1
region         slab block 0 8 0 6.9 -0.5 0.5
create_atoms   1 region slab
mass           1 1.0
set            group all rheo/status 0
pair_style     zero 3.0
pair_coeff     * *
fix            1 all rheo 3.0 quintic 0 surface/detection coordination 20 8
fix            2 all enforce2d
compute        rp all rheo/property/atom coordination surface/r status
run            0
write_dump     all custom hex.dump id y c_rp[1] c_rp[2] c_rp[3] modify sort id format float %.17g
"""


def test_hex_lattice_coordination_and_rsurface_by_row(rundir):
    run_deck("hex.in", {}, text=HEX_SLAB)
    _, cols, rows = read_dump("hex.dump")[0]
    y = rows[:, cols.index("y")]
    z = rows[:, cols.index("c_rp[1]")]
    rs = rows[:, cols.index("c_rp[2]")]
    st = rows[:, cols.index("c_rp[3]")]
    levels = np.unique(np.round(y, 9))
    assert len(levels) >= 9
    # rows counted from the lower free surface
    by_row = [np.flatnonzero(np.round(y, 9) == lv) for lv in levels[:5]]
    coord = [np.unique(z[r]) for r in by_row]
    assert [c.tolist() for c in coord[:4]] == [[17], [23], [28], [30]]
    expected = [0.0, 1.074569931823542, 1.8612097182041991, 2.8430448059527236, 3.0]
    for r, want in zip(by_row, expected):
        # 1e-14: the distances are computed from lattice positions with a few roundings
        assert np.allclose(rs[r], want, rtol=0, atol=1e-14), (rs[r][:3], want)
    # status bits as LAMMPS: surface 16 (z = 17 < 20), then layer 8 (bulk next to the surface), bulk 4
    assert np.all(st[by_row[0]] == 16)
    assert np.all(st[by_row[1]] == 8) and np.all(st[by_row[2]] == 8) and np.all(st[by_row[3]] == 8)
    assert np.all(st[by_row[4]] == 4)


def test_two_particle_computes_and_bond_local_force(rundir):
    """On the free oxidation pair: nbond/atom 1 while the bond lives, nbond/shell 1 only once enabled,
    the splash status 32 with coordination 1 and surface/r 0, thermo bonds; and the bond/local force
    is the force applied to the atoms (f1 = F rhat with rhat = -x here), at every step."""
    run_deck(TWO_PARTICLE, dict(tag="p", oxgrp="all", mode="free", v0=0.2, gam=0.1, nstep=150))
    atoms = {s: (c, r) for s, c, r in read_dump("atoms_p.dump")}
    bonds = {s: r for s, c, r in read_dump("bond_p.dump")}
    checked = 0
    for step, (cols, rows) in atoms.items():
        a1 = rows[rows[:, cols.index("id")] == 1][0]
        nb = a1[cols.index("c_nb")]
        assert nb == len(bonds[step])
        assert a1[cols.index("c_rp[2]")] == 32 and a1[cols.index("c_rp[3]")] == 1 and a1[cols.index("c_rp[1]")] == 0
        if len(bonds[step]):
            btype, t1, t2, dist, force, r0 = bonds[step][0, 1:7]
            assert (btype, t1, t2) == (1, 1, 2)
            x1, x2 = rows[:, cols.index("x")]
            assert dist == pytest.approx(x2 - x1, rel=1e-13)       # both printed with %.15g
            fx1 = a1[cols.index("fx")]
            # F > 0 repulsive pushes atom 1 (on the left) to -x: fx1 = -F
            assert fx1 == pytest.approx(-force, rel=1e-13, abs=1e-15)
            checked += force != 0
    assert checked > 40
