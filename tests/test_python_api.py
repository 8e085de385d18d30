"""The Python API (pshell.Simulation, docs/python.md), serially and at 2 ranks.

Values are checked against independent calculations: the shell-bond force against SPEC section 3's
table and the force law written out here, positions set through the API against distances the deck's
own ``x[id]`` formulas compute, kinetic energy against 0.5 sum m v^2 of the gathered arrays, and the
break step of a pair pulled apart at constant speed against its straight-line motion.
"""

import numpy as np
import pytest
from mpi4py import MPI

import pshell

COMM = MPI.COMM_WORLD

TWO_ATOMS = """
units          lj
atom_style     bond
boundary       f f f
region         box block -5 5 -5 5 -5 5
create_box     1 box bond/types 1
create_atoms   1 single  0.5 0 0
create_atoms   1 single -0.5 0 0
mass           1 1.0
pair_style     zero 2.0
pair_coeff     * *
bond_style     rheo/shell t/form 0 log none
bond_coeff     1 0.2 0.2 0.1
create_bonds   single/bond 1 1 2
fix            1 all nve
timestep       0.01
"""

LATTICE = """
units          lj
atom_style     bond
boundary       p p p
lattice        sc 1.0
region         box block 0 6 0 4 0 4
create_box     1 box bond/types 1
create_atoms   1 box
mass           1 1.0
pair_style     lj/cut 1.5
pair_coeff     1 1 1.0 1.0
velocity       all create 0.5 4928 loop geom
fix            1 all nve
timestep       0.002
thermo_modify  norm no
"""


def quiet(**kw):
    return pshell.Simulation(log="none", echo="none", screen=False, **kw)


def spec_force(d, dv, r0, k=0.2, eps=0.2, gamma=0.1):
    """SPEC 3 force on the lower tag, written out independently of the kernel."""
    r = np.linalg.norm(d)
    rhat = d / r
    dr = r - r0
    F = 2 * k * (-dr + dr ** 3 / (r0 ** 2 * eps ** 2)) - gamma * np.dot(rhat, dv)
    return F * rhat


@pytest.mark.parametrize("sep, dv, expected", [
    (1.1, 0.0, -0.030000000000000013),      # SPEC 3 table: tension
    (0.9, 0.0, 0.03),                       # compression
    (1.1, 0.1, -0.040000000000000015),      # tension + damping
])
def test_two_particle_bond_force_matches_spec_table(sep, dv, expected):
    with quiet() as sim:
        sim.commands_string(TWO_ATOMS)
        sim.run(1)                           # t/form 0: the bond enables at its first tick, r0 = 1
        table = sim.bonds()
        if sim.rank == 0:
            assert table["enabled"].tolist() == [1] and table["r0"][0] == 1.0
        x = np.array([[sep / 2, 0, 0], [-sep / 2, 0, 0]])
        v = np.array([[dv / 2, 0, 0], [-dv / 2, 0, 0]])
        sim.scatter("x", x)
        sim.scatter("v", v)
        sim.run(0)                           # the state changed: forces are recomputed, no step taken
        f = sim.gather("f")
        if sim.rank == 0:
            # SPEC values are given to 17 digits; 1e-14 relative leaves room for the order of operations
            assert f[0, 0] == pytest.approx(expected, rel=1e-14)
            assert np.allclose(f[0], spec_force(x[0] - x[1], v[0] - v[1], 1.0), rtol=1e-14, atol=0)
            assert np.array_equal(f[1], -f[0])
            assert f[0, 1] == f[0, 2] == 0.0
        table = sim.bonds()
        if sim.rank == 0:
            assert table["force"][0] == f[0, 0]     # scalar force F with f1 = F rhat, rhat = +x here


def test_gather_is_sorted_by_id_and_matches_the_decks_own_view():
    with quiet() as sim:
        sim.commands_string(LATTICE)
        sim.run(20)
        ids, x, v = sim.gather_ids(), sim.gather("x"), sim.gather("v")
        n = sim.natoms
        assert n == 96
        # the deck's x[id] / vx[id] formulas read each atom where it is owned: an independent path
        for tag in (1, 17, 50, 96):
            sim.command(f"variable px{tag} equal x[{tag}]")
            sim.command(f"variable vy{tag} equal vy[{tag}]")
        got = {tag: (sim.thermo(f"v_px{tag}"), sim.thermo(f"v_vy{tag}")) for tag in (1, 17, 50, 96)}
        if sim.rank == 0:
            assert ids.tolist() == list(range(1, n + 1))
            assert x.shape == (n, 3) and v.shape == (n, 3)
            for tag, (px, vy) in got.items():
                assert x[tag - 1, 0] == px and v[tag - 1, 1] == vy
        else:
            assert ids is None and x is None


def test_local_views_are_zero_copy_owned_then_ghosts():
    with quiet() as sim:
        sim.commands_string(LATTICE)
        sim.run(5)
        p = sim.engine.particles
        x = sim.local("x")
        assert x.shape == (sim.nlocal, 3) and np.shares_memory(x, p.x)
        with pytest.raises(ValueError):
            x[0, 0] = 1.0                         # read-only view
        owned = sim.local("id")
        allx = sim.local("x", ghosts=True)
        assert allx.shape == (sim.nlocal + sim.nghost, 3) and sim.nghost > 0     # periodic images at least
        assert np.array_equal(allx[:sim.nlocal], x)
        # every atom is owned by exactly one rank
        everyone = np.concatenate(COMM.allgather(owned))
        assert sorted(everyone.tolist()) == list(range(1, sim.natoms + 1))
        # a ghost is a copy of an atom owned somewhere, at a periodic image of its position
        ghost_ids = sim.local("id", ghosts=True)[sim.nlocal:]
        assert set(ghost_ids.tolist()) <= set(everyone.tolist())
        with pytest.raises(pshell.DeckError, match="unknown per-atom array 'pos'"):
            sim.local("pos")


def test_set_positions_locally_then_check_distances():
    with quiet() as sim:
        sim.commands_string(LATTICE)
        before = sim.gather("x")
        shift = np.array([0.11, -0.07, 0.03])
        with sim.local_arrays() as a:
            a["x"][:] += shift * a["id"][:, None] / sim.natoms     # a different shift for each atom
            with pytest.raises(ValueError):
                a["id"][0] = 5                                       # ids are read-only
        after = sim.gather("x")
        sim.command("variable d equal sqrt((x[3]-x[90])^2+(y[3]-y[90])^2+(z[3]-z[90])^2)")
        d = sim.thermo("v_d")
        if sim.rank == 0:
            expect = before + shift * np.arange(1, sim.natoms + 1)[:, None] / sim.natoms
            assert np.array_equal(after, expect)
            assert d == pytest.approx(np.linalg.norm(expect[2] - expect[89]), rel=1e-15)
        sim.run(1)                      # the changed state is rebuilt and the run goes on
        assert sim.step == 1


def test_thermo_on_demand_and_last_row():
    with quiet() as sim:
        sim.commands_string(LATTICE)
        sim.command("thermo_style custom step atoms ke pe")
        sim.command("thermo_modify norm no")        # thermo_style restored the default (LAMMPS)
        sim.run(10)
        v, m = sim.gather("v"), sim.gather("mass")
        ke = sim.thermo("ke")
        row = sim.last_thermo()
        assert list(row) == ["Step", "Atoms", "KinEng", "PotEng"]
        assert row["Step"] == 10 and row["Atoms"] == 96
        if sim.rank == 0:
            # norm no: ke = 0.5 sum m v^2 (dof cancel between temp and ke); sums in a different order
            assert ke == pytest.approx(0.5 * float((m[:, None] * v * v).sum()), rel=1e-12)
        assert row["KinEng"] == ke                # nothing moved since the row was printed
        assert sim.thermo("pe") == row["PotEng"]
        with pytest.raises(pshell.DeckError, match="unknown thermo keyword 'nosuch'"):
            sim.thermo("nosuch")


def test_command_errors_raise_with_the_one_line_message_and_the_session_goes_on():
    with quiet() as sim:
        sim.commands_list(["units lj", "atom_style bond"])
        with pytest.raises(pshell.DeckError) as err:
            sim.command("region box block 0 1 0 1")
        text = str(err.value)
        assert text.startswith("<python>:3: region") and "\n" not in text
        with pytest.raises(pshell.DeckError, match=r"^<python string 4>:2: nosuchcommand: unknown command"):
            sim.commands_string("region box block 0 2 0 2 0 2\nnosuchcommand 1")
        sim.command("create_box 1 box bond/types 1")     # the region of the block above exists
        assert sim.box is not None and sim.box[1].tolist() == [2.0, 2.0, 2.0]


def test_run_error_is_an_exception_on_every_rank():
    with quiet() as sim:
        sim.commands_string(TWO_ATOMS)
        sim.command("velocity all set 10 0 0")
        with pytest.raises(pshell.RunError, match="left the box through the fixed boundary xhi"):
            sim.run(100)


def test_broken_bond_records_as_arrays_and_dataframe(rundir):
    deck = TWO_ATOMS.replace("t/form 0 log none", "t/form 0.5 store/local brk 100 id1 id2 time x "
                                                  "log broken.h5")
    deck = deck.replace("bond_coeff     1 0.2 0.2 0.1", "bond_coeff     1 1.0 0.15 0.0")
    with quiet() as sim:
        sim.commands_string(deck + "fix 2 all setforce 0 0 0\nset atom 1 vx 0.01\nset atom 2 vx -0.01\n")
        sim.run(850)
        early = sim.broken_bonds()            # broken, not yet published (next publication: 900)
        sim.run(150)
        late = sim.broken_bonds()             # published to broken.h5 at step 900
        try:
            import pandas  # noqa: F401
            have_pandas = True
        except ImportError:
            have_pandas = False
        if have_pandas:
            frame = sim.broken_bonds_frame()
        else:
            with pytest.raises(ImportError, match="pip install pandas"):
                sim.broken_bonds_frame()
    if sim.rank != 0:
        assert early is None and late is None
        return
    # independent: with no force the atoms move apart at 0.02 per time unit; the bond enables at
    # step 50 (t/form 0.5, dt 0.01) with r0 = r then, and breaks at the first step with strain > 0.15
    r = lambda n: (0.5 + n * 0.01 * 0.01) - (-0.5 - n * 0.01 * 0.01)   # noqa: E731
    r0 = r(50)
    expect = next(n for n in range(51, 1000) if (r(n) - r0) / r0 > 0.15)
    for recs in (early, late):
        assert len(recs) == 1
        assert (recs["id1"][0], recs["id2"][0], recs["step"][0]) == (1, 2, expect)
        assert abs(recs["x"][0]) < 1e-12 and recs["y"][0] == 0.0
    assert "x_ref" in late.dtype.names
    if have_pandas:
        assert list(frame.columns) == list(late.dtype.names)
        assert frame["step"].tolist() == [expect]


def test_create_from_file_text_and_restart(rundir):
    if COMM.Get_rank() == 0:
        with open("in.lattice", "w") as fh:
            fh.write(LATTICE + "run 10\nwrite_restart state.h5\n")
    COMM.Barrier()
    with pshell.Simulation.from_file("in.lattice", log="none", echo="none", screen=False) as a:
        xa = a.gather("x")
        a.run(10)
        xa20 = a.gather("x")
    with pshell.Simulation.from_restart("state.h5", log="none", echo="none", screen=False) as b:
        assert b.step == 10 and b.natoms == 96
        xb = b.gather("x")
        b.commands_list(["pair_style lj/cut 1.5", "pair_coeff 1 1 1.0 1.0", "fix 1 all nve"])
        b.run(10)
        xb20 = b.gather("x")
    with pshell.Simulation.from_text(LATTICE, log="none", echo="none", screen=False) as c:
        assert c.step == 0 and c.natoms == 96
    if COMM.Get_rank() == 0:
        assert np.array_equal(xa, xb)
        assert np.array_equal(xa20, xb20)       # SPEC 8: a restart continues bit for bit


def test_scatter_checks_the_shape():
    with quiet() as sim:
        sim.commands_string(LATTICE)
        with pytest.raises(pshell.DeckError, match=r"expected an array of shape \(96, 3\)"):
            sim.scatter("x", np.zeros((3, 3)))
        with pytest.raises(pshell.DeckError, match="cannot be set"):
            sim.scatter("id", np.zeros(96))


def test_broken_bonds_need_a_log():
    with quiet() as sim:
        sim.commands_string(TWO_ATOMS)
        with pytest.raises(pshell.DeckError, match="log none"):
            sim.broken_bonds()


@pytest.mark.skipif(COMM.Get_size() > 1, reason="runs the example in its own process")
def test_the_documented_example_runs_as_written(tmp_path):
    import os
    import shutil
    import subprocess
    import sys
    src = os.path.join(os.path.dirname(__file__), "..", "examples", "python_api", "pull_apart.py")
    shutil.copy(src, tmp_path)
    env = dict(os.environ, PYTHONPATH=os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    out = subprocess.run([sys.executable, "pull_apart.py"], cwd=tmp_path, capture_output=True, text=True,
                         timeout=300, env=env)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert lines[0].startswith("step 500: 9 bonds left")
    broke = [ln for ln in lines if ln.startswith("bond ")]
    # the chain is symmetric about x = 4.5: the breaks come in mirror pairs
    assert len(broke) == 2 and "4-5" in broke[0] and "6-7" in broke[1]
    xs = [float(ln.rsplit("= ", 1)[1]) for ln in broke]
    assert xs[0] + xs[1] == pytest.approx(9.0, abs=1e-3)       # printed to 4 decimals


def test_per_atom_values_of_the_deck_and_local_bonds():
    """c_ID of nbond/atom, an atom-style variable and the rank-local bond rows against the gathered
    bond table: the chain 1-2-3-...-10 has 2 bonds at its inner atoms and 1 at its ends."""
    with quiet() as sim:
        sim.commands_string(TWO_ATOMS.replace("create_atoms   1 single  0.5 0 0\ncreate_atoms   1 single -0.5 0 0\n",
                                              "".join(f"create_atoms 1 single {i - 4.5} 0 0\n" for i in range(10)))
                            .replace("create_bonds   single/bond 1 1 2\n",
                                     "".join(f"create_bonds single/bond 1 {i} {i + 1}\n" for i in range(1, 10))))
        sim.commands_list(["compute nb all nbond/atom", "variable twice atom 2*x", "variable g equal 1.0"])
        sim.run(1)
        nb, twice, x = sim.gather("c_nb"), sim.gather("v_twice"), sim.gather("x")
        mine = sim.local_bonds()
        assert set(mine) == {"id1", "id2", "type", "r0", "timer", "enabled", "force"}
        owned = set(sim.local("id").tolist())
        assert all(int(t) in owned for t in mine["id1"])          # a bond lives with its lower id
        rows = COMM.allgather(np.column_stack([mine["id1"], mine["id2"]]))
        table = sim.bonds()
        with pytest.raises(pshell.DeckError, match="global value, not a per-atom one"):
            sim.peratom("v_g")
        with pytest.raises(pshell.DeckError, match="no compute with ID 'nope'"):
            sim.gather("c_nope")
    if COMM.Get_rank() == 0:
        assert nb.tolist() == [1.0] + [2.0] * 8 + [1.0]
        assert np.array_equal(twice, 2 * x[:, 0])
        together = np.concatenate(rows)
        together = together[np.lexsort((together[:, 1], together[:, 0]))]
        assert np.array_equal(together, np.column_stack([table["id1"], table["id2"]]))


def test_loops_in_a_command_block_but_not_in_a_single_command():
    with quiet() as sim:
        sim.commands_string('variable a loop 4\nvariable sum equal 0\nlabel l\n'
                            'variable sum equal ${sum}+$a\nnext a\njump SELF l\n')
        assert sim.thermo("v_sum") == 10.0        # 1 + 2 + 3 + 4
        with pytest.raises(pshell.DeckError, match="jump works inside a deck file or deck text"):
            sim.command("jump SELF l")
