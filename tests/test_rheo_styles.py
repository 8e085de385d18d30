"""pair_style hybrid/overlay rheo + rheo/solid, fix rheo shift and surface detection, against LAMMPS.

The deck tests/data/rheo_lammps/in.hybrid_solid (README there) runs in pshell and its dump is
compared with LAMMPS 22Jul2025u4's, atom by atom (IDs are LAMMPS's 1-rank IDs, decision P10), serially
and at 2 ranks.  Tolerance: 1e-13 absolute on x, v, f and rho after 50 steps (values are O(0.01-10);
pshell's pair order differs from LAMMPS's, decision P13, and the measured difference is 2e-15);
status and coordination identical.
"""

import os
import shutil

import numpy as np
import pytest
from mpi4py import MPI

from pshell import Simulation
from pshell.io.dumpfile import read_dump

COMM = MPI.COMM_WORLD
HERE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "data", "rheo_lammps")


def run_reference_deck(deck, dump):
    """Run tests/data/rheo_lammps/``deck`` in the current directory (the test's shared ``rundir``) on
    all ranks; rank 0 returns its dump ``dump`` and LAMMPS's, the others None."""
    comm = MPI.COMM_WORLD
    if comm.rank == 0:
        shutil.copy(os.path.join(HERE, deck), ".")
    comm.Barrier()
    Simulation.from_file(deck, log="none", screen=False).close()
    if comm.rank != 0:
        return None
    return read_dump(dump), read_dump(os.path.join(HERE, deck[3:] + ".lammps.dump"))


def test_hybrid_overlay_rheo_solid_shift_surface_matches_lammps(rundir):
    dumps = run_reference_deck("in.hybrid_solid", "dump.hy")
    if dumps is None:
        return
    ours, ref = dumps
    assert [s for s, _, _ in ours] == [s for s, _, _ in ref] == [0, 50]
    for (step, cols, a), (_, rcols, b) in zip(ours, ref):
        assert cols == rcols
        for k, name in enumerate(cols):
            err = float(np.max(np.abs(a[:, k] - b[:, k])))
            tol = 0.0 if name in ("id", "c_p[2]", "c_p[3]") else 1e-13
            assert err <= tol, f"step {step}: column {name} differs from LAMMPS by {err:.2e}"


def test_2d_fluid_leaves_z_velocities_out_as_lammps(rundir):
    """A 2D fluid without fix enforce2d, some atoms with v_z != 0 (tests/data/rheo_lammps/in.planar_vz):
    LAMMPS's fix rheo kicks and drifts only the first dim components and pair rheo copies only v[a],
    a < dim, so x_z stays 0, v_z keeps its set value and f_z is 0.  Before pshell did the same, its z
    drift and viscous z forces put x 1.8e-4 off LAMMPS's after 20 steps; now every column agrees to
    1e-13 (measured 1.8e-15) and z, v_z, f_z exactly."""
    dumps = run_reference_deck("in.planar_vz", "dump.vz")
    if dumps is None:
        return
    ours, ref = dumps
    assert [s for s, _, _ in ours] == [s for s, _, _ in ref] == [0, 10, 20]
    for (step, cols, a), (_, rcols, b) in zip(ours, ref):
        assert cols == rcols
        assert np.any(b[:, cols.index("vz")] != 0.0)
        for k, name in enumerate(cols):
            err = float(np.max(np.abs(a[:, k] - b[:, k])))
            tol = 0.0 if name in ("id", "z", "vz", "fz", "c_p[2]", "c_p[3]") else 1e-13
            assert err <= tol, f"step {step}: column {name} differs from LAMMPS by {err:.2e}"


POISEUILLE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "data", "lammps_shared", "rheo", "poiseuille",
                          "in.rheo.poiseuille.short")


def poiseuille(timestep):
    with open(POISEUILLE) as fh:
        lines = [line for line in fh.read().splitlines() if not line.strip().startswith("run")]
    return "\n".join(f"timestep {timestep}" if line.startswith("timestep") else line for line in lines)


def test_unstable_fluid_stops_with_step_and_atom():
    """dt = 1 is 3 times the sound-speed limit of this deck (c dt/(h/3) = 1): the density of some atom
    goes negative within a few dozen steps, and the run stops on every rank naming the step and atom,
    after a warning at set-up that gives the CFL number."""
    sim = Simulation.from_text(poiseuille(1.0), log="none", screen=False)
    with pytest.raises(Exception, match=r"density -?[0-9.e+-]+ of atom \d+ at step \d+ is not positive"):
        sim.run(400)
    assert any("c dt / (h/3) = 1 > 0.25" in w for w in sim.engine.out.warnings)


def test_stable_timestep_gives_no_warning():
    sim = Simulation.from_text(poiseuille(0.1), log="none", screen=False)
    sim.run(2)
    assert not [w for w in sim.engine.out.warnings if "limit" in w]


def test_fluid_step_order_is_lammps_verlet_order():
    """RHEO_SPEC 2.1: initial_integrate (fix rheo), the ghosts' x, v, status and rho, the neighbour
    decision, pre_force (rheo, then viscosity, then pressure, in deck order), pair forces,
    post_force, final_integrate."""
    from pshell.step import Step
    sim = Simulation.from_text(poiseuille(0.1), log="none", screen=False)
    lines = Step(sim.engine).describe()
    names = [line.split()[1] for line in lines]
    assert names[:7] == ["next", "initial_integrate", "forward", "neighbor", "pre_force", "forces", "reverse"]
    assert "x, v, status, rho" in lines[2]
    assert "fix 1 rheo, fix 2 rheo/viscosity, fix 3 rheo/pressure" in lines[4]
    assert "pair rheo" in lines[5]
    assert names.index("post_force") < names.index("final_integrate")


def test_pair_rheo_alone_sends_no_reverse_forces_and_gives_the_same_forces(monkeypatch):
    """pair rheo completes its owned rows and leaves the ghost rows zero, so the official Poiseuille
    deck (periodic: ghost images at every rank count) sends no reverse force message; forcing the
    reverse pass changes no value of x, v, f or rho after 30 steps (a missing ghost contribution
    would).  A bond style or pair rheo/solid beside it keeps the pass."""
    def run(force_reverse):
        sim = Simulation.from_text(poiseuille(0.1), log="none", screen=False)
        eng = sim.engine
        if force_reverse:
            monkeypatch.setattr(eng, "ghost_forces", lambda: True)
        calls = []
        orig = eng.exchange.reverse
        monkeypatch.setattr(eng.exchange, "reverse", lambda *a, **k: (calls.append(a[0]), orig(*a, **k))[1])
        sim.run(30)
        state = {k: sim.gather(k) for k in ("x", "v", "f", "rho")}
        sim.close()
        return calls, state
    calls, skipped = run(False)
    assert "f" not in calls
    calls, forced = run(True)
    assert calls.count("f") == 31          # set-up and 30 steps
    if MPI.COMM_WORLD.rank == 0:
        for k in skipped:
            assert np.array_equal(skipped[k], forced[k]), k
    hybrid = Simulation.from_text(poiseuille(0.1).replace("pair_style         rheo ${cut} artificial/visc ${zeta} rho/damp ${Dr}\npair_coeff         * *",
                                                          "pair_style hybrid/overlay rheo ${cut} rheo/solid\n"
                                                          "pair_coeff * * rheo\npair_coeff * * rheo/solid 1.0 1.0 1.0"),
                                  log="none", screen=False)
    assert hybrid.engine.pair.style == "hybrid/overlay" and hybrid.engine.ghost_forces()
    hybrid.close()


FLUID_FIELDS = ("tag", "x", "v", "f", "rho", "drho", "pressure", "viscosity", "status", "vshift")


def fluid_state(session):
    p = session.sim.particles
    rows = session.sim.par.allgather_rows(p.pack(np.arange(p.nlocal)))
    return rows[np.argsort(rows["tag"])]


def test_fluid_restart_continues_bitwise(rundir):
    """poiseuille (shift, rho/damp, artificial viscosity, walls): run 60 == run 30, write_restart,
    read_restart in a new session with the fixes redefined, run 30 -- every fluid field bitwise
    (the kernel corrections and the shift velocity carried between steps are in the file)."""
    from lammps_refs import run_deck
    body = poiseuille(0.1)
    one = run_deck("one.in", {}, text=body + "\nrun 60\n")
    first = run_deck("a.in", {}, text=body + "\nrun 30\nwrite_restart fluid.h5\n")
    # the continuation redefines the writer's fixes with its (expanded) arguments, as a user would
    fixes = "\n".join(f"fix {f.id} {f.group} {f.style} {' '.join(f.args)}" for f in first.sim.fixes)
    fixes = f"timestep {first.sim.dt!r}\n" + fixes
    two = run_deck("b.in", {}, text="read_restart fluid.h5\n" + fixes + "\nrun 30\n")
    a, b = fluid_state(one), fluid_state(two)
    for name in FLUID_FIELDS:
        assert np.array_equal(a[name], b[name]), f"{name} differs after the restart"
    assert not np.array_equal(a["vshift"], 0.0)


def test_oxidation_no_shift_on_bonded_atoms_matches_lammps(rundir):
    """The oxidized drop with particle shifting (tests/data/rheo_lammps/in.drop_shift_oxidation)
    against LAMMPS over 300 steps: rheo/oxidation marks every bonded atom NO_SHIFT (status bit 64) in
    post_force, so shifting leaves the skin in place.  x, v to 1e-13 absolute (measured 1e-14 at step
    300; pair order differs, decision P13); the status word identical once LAYER (8) is read as BULK
    (4): LAMMPS's binary marks LAYER only from the first atom of each half-list pair, so its LAYER set
    depends on its internal atom order and is a subset of pshell's symmetric one (docs/commands.md);
    LAYER feeds no force, shift or bond decision."""
    dumps = run_reference_deck("in.drop_shift_oxidation", "ns.dump")
    if dumps is None:
        return
    ours, ref = dumps
    assert [s for s, _, _ in ours] == [s for s, _, _ in ref] == [0, 100, 200, 300]
    for (step, cols, a), (_, rcols, b) in zip(ours, ref):
        assert cols == rcols
        for name in ("x", "y", "vx", "vy"):
            k = cols.index(name)
            err = float(np.max(np.abs(a[:, k] - b[:, k])))
            assert err < 1e-13, f"step {step}: {name} differs from LAMMPS by {err:.2e}"
        k = cols.index("c_st")
        sa, sb = a[:, k].astype(int), b[:, k].astype(int)
        fold = lambda s: np.where(s & 8, (s & ~8) | 4, s)   # noqa: E731
        assert np.array_equal(fold(sa), fold(sb)), f"step {step}: status differs beyond the LAYER bit"
        if step > 0:
            assert np.count_nonzero(sa & 64) > 0          # bonded atoms are NO_SHIFT
        assert set(np.flatnonzero(sb & 8)) <= set(np.flatnonzero(sa & 8))


DAM_BREAK = os.path.join(os.path.dirname(os.path.abspath(__file__)), "data", "lammps_shared", "rheo", "dam-break",
                         "in.rheo.dam.break.short")


@pytest.mark.parametrize("reader, read", [
    ("", False),                                                         # defined, never read (the deck)
    ("dump d all custom 10 sn.txt id c_sn[1]", True),
    ("variable nx atom c_sn[2]", True),
    ("compute snmax all reduce max c_sn[1]\nthermo_style custom step c_snmax", True),
    ("dump d all custom 10 s.txt id c_surf_n", False),                   # another name, not c_sn
])
def test_surface_normals_are_computed_only_when_a_compute_asking_them_is_read(rundir, reader, read):
    """The official dam-break deck defines ``compute sn ... surface/n/x surface/n/y`` and never reads
    it: pshell then skips the divergence and normal pass (a third of the pre_force pass); any reader
    of c_sn turns it on."""
    with open(DAM_BREAK) as fh:
        lines = [line for line in fh.read().splitlines() if not line.strip().startswith("run")]
    if "c_surf_n" in reader:
        lines.append("compute surf_n all rheo/property/atom surface")
    sim = Simulation.from_text("\n".join(lines + [reader, "run 0"]), log="none", screen=False)
    fix = next(f for f in sim.engine.fixes if f.style == "rheo")
    assert fix.sph.want_normals is read
    sim.close()


@pytest.mark.parametrize("reader, read", [
    ("", False),
    ("compute gv all rheo/property/atom grad/v/xx", False),              # defined, never read
    ("compute gv all rheo/property/atom grad/v/xy\nvariable g atom c_gv>0\ngroup gg dynamic all var g every 1", True),
    ("compute gv all rheo/property/atom rho\nvariable g atom c_gv>0\ngroup gg dynamic all var g every 1", False),
])
def test_early_gradients_complete_every_row_only_when_a_gradient_can_be_read(rundir, reader, read):
    """The gradients at the old positions (initial_integrate) are read by continuity and shifting on
    the group's fluid rows only, so pshell completes only those; a ``grad/v`` compute that is read
    (e.g. by a dynamic group at post_integrate, before pre_force recomputes every row) turns on all
    rows, so it sees LAMMPS's values."""
    with open(DAM_BREAK) as fh:
        lines = [line for line in fh.read().splitlines() if not line.strip().startswith("run")]
    sim = Simulation.from_text("\n".join(lines + [reader, "run 0"]), log="none", screen=False)
    fix = next(f for f in sim.engine.fixes if f.style == "rheo")
    assert fix.sph.early_all_rows is read
    sim.close()


# a free 2D fluid block with bulk inside and a surface around it (h = 3 on the unit square lattice: the
# interior has about 28 neighbours, the edge rows fewer than Zsurf = 22)
FREE_BLOCK = """
dimension 2
units lj
atom_style rheo
boundary p p p
comm_modify vel yes
region box block -12 12 -12 12 -0.01 0.01 units box
create_box 1 box
lattice sq 1.0
region blob block -6 6 -6 6 EDGE EDGE units box
create_atoms 1 region blob
displace_atoms all random 0.05 0.05 0 4711 units box
mass * 1.0
set group all rheo/rho 1.0
timestep 0.05
pair_style rheo 3.0 artificial/visc 0.1
pair_coeff * *
fix 1 all rheo 3.0 quintic 0 shift surface/detection coordination 22 8
fix 2 all rheo/viscosity * constant 0.1
fix 3 all rheo/pressure * linear
fix 4 all enforce2d
"""
SURFACE_R_READ = "compute rs all rheo/property/atom surface/r\ncompute rmax all reduce max c_rs\nthermo_style custom step c_rmax"


@pytest.mark.parametrize("reader, read", [
    ("", False),
    ("compute st all rheo/property/atom status surface/r", False),       # defined, never read
    (SURFACE_R_READ, True),
    ("compute st all rheo/property/atom status\ndump d all custom 50 st.txt id c_st", True),
    ("compute sf all rheo/property/atom surface\ndump d all custom 50 sf.txt id c_sf", False),  # no LAYER in it
])
def test_surface_distance_runs_only_when_read_or_seen(rundir, monkeypatch, reader, read):
    """rsurface and the LAYER bit (the surface-distance pass) feed nothing in a fluid step without
    oxidation or shell bonds, so pshell forms them at every step only when a compute reading them is
    read, and otherwise at the steps whose state can be seen from outside: the run's last, and a
    dump's.
    The final state is bitwise the one with every step formed, LAYER atoms included."""
    from pshell.kernels import surface as ksurf
    calls = []
    real = ksurf.surface_distance
    monkeypatch.setattr(ksurf, "surface_distance", lambda *a: (calls.append(1), real(*a))[1])

    def final(extra):
        calls.clear()
        sim = Simulation.from_text(FREE_BLOCK + extra + "\nrun 12\n", log="none", screen=False)
        fix = next(f for f in sim.engine.fixes if f.style == "rheo")
        p = sim.engine.particles
        rows = sim.engine.par.allgather_rows(p.pack(np.arange(p.nlocal)))
        n = COMM.allreduce(len(calls))
        every = fix.distance_every_step
        sim.close()
        return rows[np.argsort(rows["tag"])], n, every

    got, n, every = final(reader)
    assert every is read
    ref, nref, every_ref = final(SURFACE_R_READ)
    assert every_ref and nref >= 13                  # set-up and the 12 steps, on some rank
    if not read:
        # the last step, and step 0 where a dump writes, on the ranks with bulk fluid
        assert 1 <= n <= (2 if "dump" in reader else 1) * COMM.size
    for name in ("status", "rsurface", "x", "v", "rho"):
        assert np.array_equal(got[name], ref[name]), name
    assert np.any(got["status"] & 8) and np.any(got["status"] & 16)   # LAYER and SURFACE atoms


@pytest.mark.parametrize("modify, selected", [("", True), ("neigh_modify check no", False),
                                              ("neigh_modify every 2", False)])
def test_rheo_solid_walks_its_near_entries_only_where_the_skin_rule_holds(rundir, modify, selected):
    """pair rheo/solid (sigma 1 under lists for h 3 plus the skin) visits only the entries within
    sigma plus the skin, chosen once per build, when the rebuild rule keeps every atom within half the
    skin of where the lists were built; with another rule it walks every entry.  Both give the forces
    of the full walk (tests/test_sph_integrate.py checks the bits; the LAMMPS comparison above runs
    this deck with the selection)."""
    with open(os.path.join(HERE, "in.hybrid_solid")) as fh:
        text = fh.read().replace("run 50", modify + "\nrun 3")
    text = "\n".join(line for line in text.splitlines() if not line.startswith("dump"))
    sim = Simulation.from_text(text, log="none", screen=False)
    solid = next(s for s in sim.engine.pair.styles if s.style == "rheo/solid")
    sel = solid._near(sim.engine)
    assert (sel is not None) is selected
    if selected:
        start, _ = sim.engine.neighbor_pairs()
        n = sim.engine.particles.nlocal
        assert 0 < sel[0][n] < start[n]          # fewer entries than the half list, but some
    sim.close()


def test_timing_table_lists_the_fluid_parts_inside_modify(rundir):
    """After a fluid run the log breaks fix rheo's share of Modify into its parts (the issue's
    breakdown: kernel, gradients, surface, integration, messages); they run inside fix rheo's hooks,
    so their sum cannot exceed Modify."""
    lines = [ln for ln in open(POISEUILLE).read().splitlines() if not ln.strip().startswith("run")]
    sim = Simulation.from_text("\n".join(lines + ["run 20"]), log="log.parts", screen=False)
    sim.close()
    if MPI.COMM_WORLD.rank != 0:
        return
    log = open("log.parts").read().split("Loop time")[-1]
    modify = float(next(ln for ln in log.splitlines() if ln.startswith("Modify")).split("|")[2])
    parts = {ln.split("|")[0].strip(): float(ln.split("|")[2]) for ln in log.splitlines() if ln.startswith("fluid ")}
    assert {"fluid kernel", "fluid gradients", "fluid integrate", "fluid comm"} <= set(parts), parts
    assert 0.0 < sum(parts.values()) <= modify * 1.0001 + 1e-6, (parts, modify)


FLUID_3D = """
units lj
atom_style rheo
boundary p p p
comm_modify vel yes
lattice sc 1.0
region box block 0 6 0 6 0 6
create_box 1 box
create_atoms 1 box
mass 1 1.0
set group all rheo/rho 1.0
set group all rheo/status 0
velocity all create 0.01 4928 loop geom
timestep 0.01
pair_style rheo 2.5
pair_coeff * *
fix 1 all rheo 2.5 RK1 0 shift
fix 2 all rheo/viscosity * constant 0.1
fix 3 all rheo/pressure * linear
run 2
"""


def test_a_3d_fluid_after_a_2d_one_in_the_same_process(rundir):
    """The gradient and RK fields' layouts depend on the dimension; a 3D fluid after a 2D one in the
    same process (a Python script, or this test suite) lays them out anew instead of refusing."""
    lines = [ln for ln in open(POISEUILLE).read().splitlines() if not ln.strip().startswith("run")]
    Simulation.from_text("\n".join(lines + ["run 2"]), log="none", screen=False).close()
    sim = Simulation.from_text(FLUID_3D, log="none", screen=False)
    p = sim.engine.particles
    assert p.gradv.shape[1:] == (9,) and p.rk_c.shape[1:] == (4, 4)
    assert np.isfinite(p.v[:p.nlocal]).all()
    sim.close()


@pytest.mark.parametrize("extra, always", [
    ("", False),
    ('variable pv equal press\nfix pr all print 3 "${pv}"', True),         # fix print: any step
    ("variable vx atom vx\ndump d all custom 4 v.txt id v_vx", True),      # a dump of a variable
    ("dump d all custom 4 x.txt id x y", False),                           # a dump without one
    ("variable g equal 1e-4\nfix push all addforce v_g 0.0 0.0", True),   # a v_name argument
    # a dynamic group: its steps and the ones before them
    ("variable fast atom vx>0.0\ngroup fast dynamic all var fast every 7", {6, 7, 13, 14}),
])
def test_pair_virial_is_formed_on_the_steps_that_may_read_it(rundir, extra, always):
    """LAMMPS's vflag: pair rheo forms its virial on thermo and restart steps, on every step when
    something may evaluate a variable (which may use press) at any step between them, and around the
    steps on which a dynamic group evaluates its variable (steps 7 and 14 with every 7: the force calls
    of steps 6 and 7, the last before its post_integrate and the one at that step)."""
    deck = poiseuille(0.1) + "\nthermo 5\nrestart 4 r.*.h5\n" + extra
    sim = Simulation.from_text(deck + "\nrun 0", log="none", screen=False)
    eng = sim.engine
    eng.setup()
    due = {}
    for step in (1, 3, 4, 5, 6, 7, 8, 10, 13, 14):
        eng.step = step
        due[step] = eng.virial_due()
    extra_steps = always if isinstance(always, set) else set()
    want = {s: always is True or s in extra_steps or s % 5 == 0 or s % 4 == 0 for s in due}
    assert due == want
    sim.close()


def test_dynamic_group_reading_press_between_thermo_steps(rundir):
    """A dynamic group whose variable uses press, evaluated every 7 steps with thermo every 100: the
    force calls before its steps form the virial, so the run reads a pressure and does not stop."""
    deck = poiseuille(0.1) + ('\nthermo 100\nvariable hi atom "press > -1e30"\n'
                              'group hi dynamic all var hi every 7\nvariable n equal count(hi)\nrun 15')
    sim = Simulation.from_text(deck, log="none", screen=False)
    assert sim.thermo("v_n") == sim.natoms > 0        # every atom passed the press test at step 14
    sim.close()


def test_pressure_printed_between_thermo_steps_is_the_thermo_pressure(rundir):
    """fix print of press every 3 steps with thermo every 100 (the virial formed every step) gives the
    values thermo prints at those steps in a run that ends there (the virial of a thermo step);
    %.15g on both sides, so they agree to the last printed digit."""
    deck = poiseuille(0.1) + "\nthermo 100\nvariable pv equal press"
    ref = Simulation.from_text(deck, log="none", screen=False)
    want = []
    for _ in range(3):
        ref.run(3)
        want.append(float(f"{ref.thermo('press'):.15g}"))
    ref.close()
    sim = Simulation.from_text(deck + '\nfix pr all print 3 "${pv}" file pr.txt screen no', log="none",
                               screen=False)
    sim.run(9)
    sim.close()
    if MPI.COMM_WORLD.rank == 0:
        with open("pr.txt") as fh:
            got = [float(line) for line in fh if line.strip() and not line.startswith("#")]
        assert got[-3:] == want
        assert len(set(want)) == 3 and all(w != 0.0 for w in want)


def test_tally_read_after_a_force_call_without_the_virial_refuses(rundir):
    """The guard behind virial_due: a force call on a step that forms no virial leaves the tally
    unreadable as a virial, so a reader the rule missed stops with a message instead of a wrong
    pressure."""
    sim = Simulation.from_text(poiseuille(0.1) + "\nthermo 5\nrun 20", log="none", screen=False)
    eng = sim.engine
    eng.step = 27
    eng.apply_force_styles()
    with pytest.raises(RuntimeError, match="left the pair virial out"):
        sim.thermo("press")
    assert sim.thermo("ke") > 0.0                  # what needs no virial is still read
    eng.step = 30
    eng.apply_force_styles()
    assert eng.virial_tally()[1:3].any()
    sim.close()
