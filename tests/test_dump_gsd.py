"""``dump gsd`` (issue 11 item 3): every frame read back with gsd.hoomd matches the simulation state,
checked against pshell's text dumps of the same steps (``dump custom`` with 17 digits, ``dump local``
of ``compute property/local``), which are written by separate code; serially and at 2 ranks.  Also
MDAnalysis (where installed), OVITO and freud (through PSHELL_VIEWER_PYTHON, a Python that has them),
and ``dump_modify time/units`` of text dumps."""

import json
import os
import subprocess

import numpy as np
import pytest
from mpi4py import MPI

from lammps_refs import run_deck
from pshell.errors import DeckError
from pshell.io.dumpfile import read_dump

gsd_hoomd = pytest.importorskip("gsd.hoomd")
COMM = MPI.COMM_WORLD
HERE = os.path.dirname(os.path.abspath(__file__))
SHEET = os.path.join(HERE, "..", "examples", "sheet_tear_2d", "in.sheet_tear")

# A hot bonded lattice in a box periodic in x and y: atoms cross the periodic faces, bonds of two
# types break (eps_c 0.05 and 0.5), some still pending at the first frames (t/form 0.02).
GAS = """
units          lj
atom_style     bond
boundary       p p f
lattice        sc 1.0
region         box block 0 6 0 5 -6 10
create_box     2 box bond/types 2
region         body block 0 6 0 5 0 3.5
create_atoms   1 region body
region         left block 0 2.9 INF INF INF INF
group          left region left
set            group left type 2
mass           * 1.0
pair_style     zero 1.2
pair_coeff     * *
bond_style     rheo/shell t/form 0.02
bond_coeff     1 1.0 0.05 0.0
bond_coeff     2 1.0 0.5 0.0
create_bonds   many all all 1 0.9 1.1
create_bonds   many left left 2 0.9 1.1
velocity       all create 0.5 4928
fix            1 all nve
compute        nb all nbond/atom
compute        pl all property/local batom1 batom2 btype
timestep       0.005
dump           1 all custom 50 t.dump id type x y z ix iy iz vx vy vz c_nb
dump_modify    1 sort id format float %.17g time yes units yes
dump           2 all local 50 b.dump c_pl[1] c_pl[2] c_pl[3]
dump           3 all gsd 50 t.gsd c_nb
dump           4 left gsd 50 left.gsd
run            400
"""
EVERY, DT, STEPS = 50, 0.005, 400


def frame_state(frame):
    """ids, unwrapped positions (pshell coordinates), velocities, types, bond set of a gsd frame."""
    box = np.asarray(frame.configuration.box[:3], dtype=np.float64)
    lo = np.asarray(frame.log["box_lo"])
    hi = np.asarray(frame.log["box_hi"])
    centre = 0.5 * (lo + hi)
    x = frame.particles.position.astype(np.float64) + centre + frame.particles.image * box
    ids = frame.log["particles/id"]
    bonds = {(int(ids[a]), int(ids[b]), int(t) + 1) for (a, b), t in zip(frame.bonds.group, frame.bonds.typeid)}
    return ids, x, frame.particles.velocity, frame.particles.typeid + 1, bonds


def test_frames_match_the_simulation(rundir):
    s = run_deck("gas.in", {}, GAS)
    sim = s.sim
    b = sim.bonds
    live_now = int(sim.par.sum(int(np.count_nonzero(b.btype[:b.n] > 0))))     # the final state
    if COMM.Get_rank() != 0:
        COMM.Barrier()
        return
    text = read_dump("t.dump")
    local = read_dump("b.dump")
    traj = gsd_hoomd.open("t.gsd")
    assert len(traj) == len(text) == len(local) == STEPS // EVERY + 1
    crossed = broken = 0
    for frame, (step, cols, rows), (lstep, _, lrows) in zip(traj, text, local):
        assert frame.configuration.step == step == lstep
        assert frame.configuration.dimensions == 3
        box = frame.configuration.box
        assert box[0] == np.float32(6.0) and box[1] == np.float32(5.0) and list(box[3:]) == [0, 0, 0]
        # z is fixed (f): the frame's box holds the pshell box, and no pair is within the pair cutoff
        # 1.2 through its (periodic, for HOOMD/freud/OVITO) z faces
        lo, hi = frame.log["box_lo"], frame.log["box_hi"]
        assert lo[2] <= -6 and hi[2] >= 10 and box[2] == pytest.approx(hi[2] - lo[2], rel=1e-6)
        z = frame.particles.position[:, 2]
        assert (z.min() + box[2] / 2) + (box[2] / 2 - z.max()) >= 1.2
        assert frame.log["time"][0] == pytest.approx(step * DT, abs=1e-12)
        assert frame.log["dt"][0] == DT and frame.log["units"] == "lj"
        ids, x, v, types, bonds = frame_state(frame)
        c = {name: rows[:, k] for k, name in enumerate(cols)}
        assert np.array_equal(ids, c["id"])                        # sorted by id, every atom
        assert np.array_equal(types, c["type"])
        unwrapped = np.stack([c[a] + c["i" + a] * L for a, L in (("x", 6.0), ("y", 5.0), ("z", 0.0))], axis=1)
        # float32 positions: |x| <= 10 here, so rounding is below 10 * 2^-24 = 6e-7; 2e-6 allows the centring
        assert np.allclose(x, unwrapped, rtol=0, atol=2e-6)
        assert np.allclose(v, np.stack([c["vx"], c["vy"], c["vz"]], 1), rtol=1e-6, atol=1e-7)
        half = frame.configuration.box[:3] / 2
        assert np.all(frame.particles.position >= -half) and np.all(frame.particles.position < half)
        assert np.array_equal(frame.log["particles/c_nb"], c["c_nb"])
        assert frame.particles.types == ["1", "2"] and frame.bonds.types == ["1", "2"]
        assert frame.particles.typeid.max() < 2 and (frame.bonds.N == 0 or frame.bonds.typeid.max() < 2)
        live = {(int(a), int(b), int(t)) for a, b, t in lrows}
        assert bonds == live, f"step {step}"
        crossed += int(np.any(c["ix"] != 0) or np.any(c["iy"] != 0))
        broken += len(live) < len(traj[0].bonds.group)
    assert crossed and broken                                        # the scene tests what it should
    assert traj[-1].bonds.N == live_now
    # a group's dump: its atoms, and the bonds with both ends among them (frame 0: all bonds live)
    lids, _, _, ltypes, lbonds = frame_state(gsd_hoomd.open("left.gsd")[0])
    ids, _, _, types, bonds = frame_state(traj[0])
    assert set(ltypes.tolist()) == {2} and len(lids) == np.count_nonzero(types == 2)
    inside = set(lids.tolist())
    assert lbonds == {t for t in bonds if t[0] in inside and t[1] in inside}
    assert any((t[0] in inside) != (t[1] in inside) for t in bonds)       # some were left out
    COMM.Barrier()


def test_text_dump_time_and_units_headers(rundir):
    run_deck("gas.in", {}, GAS.replace("run            400", "run            100"))
    if COMM.Get_rank() == 0:
        lines = open("t.dump").read().splitlines()
        assert lines[:6] == ["ITEM: UNITS", "lj", "ITEM: TIME", "0", "ITEM: TIMESTEP", "0"]
        second = lines.index("ITEM: TIMESTEP", 6)
        assert lines[second - 2] == "ITEM: TIME" and lines[second:second + 2] == ["ITEM: TIMESTEP", "50"]
        # the running time (50 additions of dt 0.005: 0.2500000000000001), 16 digits as LAMMPS prints
        assert float(lines[second - 1]) == pytest.approx(50 * DT, abs=1e-15)
        assert lines.count("ITEM: UNITS") == 1
        assert [s for s, _, _ in read_dump("t.dump")] == [0, 50, 100]
    COMM.Barrier()


def test_two_d_sheet(rundir):
    """2D: dimensions 2, Lz = 0 and z = 0 (the schema's 2D box); the live bonds of the last frame
    are the simulation's bonds of type > 0."""
    s = run_deck(SHEET, dict(nx=20, ny=8, nsteps=300, ndump=100))
    b = s.sim.bonds
    live = int(s.sim.par.sum(int(np.count_nonzero(b.btype[:b.n] > 0))))
    natoms = s.sim.natoms
    if COMM.Get_rank() == 0:
        traj = gsd_hoomd.open("sheet.gsd")
        assert [f.configuration.step for f in traj] == [0, 100, 200, 300]
        last = traj[-1]
        assert last.configuration.dimensions == 2 and last.configuration.box[2] == 0.0
        assert np.all(last.particles.position[:, 2] == 0.0) and last.particles.N == natoms
        assert last.bonds.N == live > 0
    COMM.Barrier()


def test_write_dump_of_a_scene_without_bonds(rundir):
    """atom_style atomic: no bond types, no bonds chunk to misread; write_dump needs no value."""
    run_deck("a.in", {}, "units lj\nregion box block 0 4 0 4 0 4\ncreate_box 1 box\n"
             "create_atoms 1 single 1 1 1\ncreate_atoms 1 single 3.5 2 2\nmass 1 1\n"
             "write_dump all gsd one.gsd\n")
    if COMM.Get_rank() == 0:
        frame = gsd_hoomd.open("one.gsd")[0]
        assert frame.particles.N == 2 and frame.bonds.N == 0 and frame.bonds.types == []
        assert np.allclose(frame.particles.position, [[-1, -1, -1], [1.5, 0, 0]])
    COMM.Barrier()


def test_dump_modify_keywords_that_do_not_apply(rundir):
    deck = GAS.replace("run            400", "dump_modify 3 sort id")
    with pytest.raises(DeckError, match="'sort' does not apply to dump gsd"):
        run_deck("gas.in", {}, deck)
    with pytest.raises(DeckError, match="'format' does not apply to dump gsd"):
        run_deck("gas.in", {}, GAS.replace("run            400", "dump_modify 3 every 10 format float %g"))
    with pytest.raises(DeckError, match="dump 9 gsd: unknown field 'c_nb\\]'"):
        run_deck("gas.in", {}, GAS.replace("run            400", "dump 9 all gsd 10 x.gsd c_nb]"))


def test_mdanalysis_reads_positions_bonds_and_time(rundir):
    mda = pytest.importorskip("MDAnalysis", reason="MDAnalysis is not installed")
    run_deck("gas.in", {}, GAS)
    if COMM.Get_rank() == 0:
        traj = gsd_hoomd.open("t.gsd")
        u = mda.Universe("t.gsd", dt=EVERY * DT)
        assert u.atoms.n_atoms == traj[0].particles.N and len(u.trajectory) == len(traj)
        assert {tuple(sorted(b)) for b in u.bonds.indices.tolist()} == \
            {tuple(sorted(b)) for b in traj[0].bonds.group.tolist()}      # MDAnalysis: frame-0 topology
        for k in (0, 3, len(traj) - 1):
            ts = u.trajectory[k]
            assert ts.data["step"] == traj[k].configuration.step
            assert ts.time == pytest.approx(traj[k].log["time"][0], abs=1e-12)
            assert np.array_equal(u.atoms.positions, traj[k].particles.position)
        # the bonds of a later frame, as docs/outputs.md shows
        frame = traj[len(traj) - 1]
        u.delete_bonds(u.bonds)
        u.add_bonds(frame.bonds.group)
        # MDAnalysis keeps one bond per pair: a pair holding bonds of both types counts once
        assert len(u.bonds) == len({tuple(sorted(b)) for b in frame.bonds.group.tolist()}) > 0
    COMM.Barrier()


VIEWERS = os.environ.get("PSHELL_VIEWER_PYTHON")


@pytest.mark.skipif(not VIEWERS, reason="set PSHELL_VIEWER_PYTHON to a Python with ovito and freud to check them")
def test_ovito_and_freud_read_the_trajectory(rundir):
    run_deck("gas.in", {}, GAS)
    run_deck(SHEET, dict(nx=20, ny=8, nsteps=300, ndump=100))
    if COMM.Get_rank() == 0:
        out = subprocess.run([VIEWERS, os.path.join(HERE, "gsd_viewers.py"), "t.gsd", "sheet.gsd"],
                             capture_output=True, text=True, timeout=300)
        assert out.returncode == 0, out.stderr[-2000:]
        seen = json.loads(out.stdout)
        for name in ("t.gsd", "sheet.gsd"):
            traj = gsd_hoomd.open(name)
            got = seen[name]
            assert got["ovito"]["frames"] == len(traj)
            for k, frame in enumerate(traj):
                o = got["ovito"]["per_frame"][k]
                assert o["timestep"] == frame.configuration.step and o["bonds"] == frame.bonds.N
                assert o["particles"] == frame.particles.N and o["time"] == frame.log["time"][0]
                assert o["is2D"] == (frame.configuration.dimensions == 2)
                assert np.allclose(o["first_position"], frame.particles.position[0], rtol=0, atol=1e-6)
                assert o["c_nb_sum"] == float(frame.log["particles/c_nb"].sum())
            f = got["freud"]
            last = traj[-1]
            assert f["is2D"] == (last.configuration.dimensions == 2)
            assert f["L"] == pytest.approx([float(v) for v in last.configuration.box[:3]])
            # freud's minimum-image bond lengths equal numpy's from the same positions and box
            L = last.configuration.box[:3].astype(np.float64)
            a, c = last.bonds.group[:, 0], last.bonds.group[:, 1]
            d = last.particles.position[a].astype(np.float64) - last.particles.position[c]
            for k in range(3):
                if L[k] > 0:
                    d[:, k] -= L[k] * np.round(d[:, k] / L[k])
            assert np.allclose(f["bond_lengths"], np.linalg.norm(d, axis=1), rtol=0, atol=1e-5)
    COMM.Barrier()
