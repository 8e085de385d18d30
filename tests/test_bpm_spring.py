"""bond_style bpm/spring against LAMMPS 22Jul2025u4 and the formula of RHEO_SPEC 3.14; bond_style hybrid.

The LAMMPS references in tests/data/lammps_bpm/ were made by its make_refs.sh from the deck
in.bpm_lattice, which the tests run unchanged: a hot 4x4x4 block of bonded particles in which about a
third of the bonds break within 100 steps.  Tests run in-process on MPI.COMM_WORLD (serially, and at
2 ranks in the 2-rank suite).
"""

import math
import os

import numpy as np
import pytest
from mpi4py import MPI

from lammps_refs import assert_close, run_deck
from pshell.errors import DeckError, NotImplementedInPshell
from pshell.io.dumpfile import read_dump
from pshell.kernels import bpm as kbpm

HERE = os.path.dirname(os.path.abspath(__file__))
REF = os.path.join(HERE, "data", "lammps_bpm")
DECK = os.path.join(REF, "in.bpm_lattice")

VARIANTS = {   # tag: deck variables, as in make_refs.sh
    "base": {},
    "smooth_no": {"opts": "smooth no"},
    "normalize": {"opts": "normalize yes", "k": 0.8},
    "nobreak": {"opts": "break no smooth no", "temp": 0.002, "ecrit": 0.5},
    # break no with strains far beyond ecrit (0.02; at ecrit 0.12 a third of the bonds break): LAMMPS
    # keeps every bond acting
    "nobreak_over": {"opts": "break no smooth no", "ecrit": 0.02},
    "periodic": {"bc": "p p p", "lo": 0, "hi": 4, "gam": 0.3},
    "volume": {"opts": "volume/factor yes", "av": 0.6},
    # bonded pairs keep their lj/cut force (all special weights 1, as LAMMPS requires)
    "overlay": {"opts": "overlay/pair yes", "pair": "lj/cut 1.2", "pcoeff": "* * 0.02 0.9",
                "special": "lj/coul 1.0 1.0 1.0"},
    "volume_periodic": {"opts": "volume/factor yes", "av": 0.6, "bc": "p p p", "lo": 0, "hi": 4, "gam": 0.3},
}


def local_rows(path):
    """{(step, int columns...)} of a dump local."""
    return {(step,) + tuple(int(v) for v in row) for step, cols, rows in read_dump(path) for row in rows}


@pytest.fixture
def rundir(tmp_path_factory):
    """A directory shared by the ranks (rank 0 makes it)."""
    d = str(tmp_path_factory.mktemp("bpm")) if MPI.COMM_WORLD.rank == 0 else None
    d = MPI.COMM_WORLD.bcast(d)
    old = os.getcwd()
    os.chdir(d)
    yield d
    os.chdir(old)


@pytest.mark.parametrize("tag", sorted(VARIANTS))
def test_matches_lammps(tag, rundir):
    """Positions and velocities every 25 steps to 1e-12 relative (+1e-14 absolute, for values that
    cross zero; the acceptance bound of the shell-bond issue: pshell does LAMMPS's operations per bond
    in its order, only the order of the bond forces summed on an atom differs), and the surviving
    and broken bonds (with the step of each break) exactly."""
    variables = dict(VARIANTS[tag], tag=tag)
    run_deck(DECK, variables)
    if MPI.COMM_WORLD.rank != 0:
        return
    ours = read_dump(f"atoms_{tag}.dump")
    theirs = read_dump(os.path.join(REF, f"atoms_{tag}.dump"))
    assert [s for s, _, _ in ours] == [s for s, _, _ in theirs] == [0, 25, 50, 75, 100]
    for (step, c1, r1), (_, c2, r2) in zip(ours, theirs):
        assert np.array_equal(r1[:, c1.index("id")], r2[:, c2.index("id")])
        for col in ("x", "y", "z", "vx", "vy", "vz"):
            assert_close(r1[:, c1.index(col)], r2[:, c2.index(col)], f"{tag} step {step} {col}")
    assert local_rows(f"bonds_{tag}.dump") == local_rows(os.path.join(REF, f"bonds_{tag}.dump"))
    broken = local_rows(f"broken_{tag}.dump")
    assert broken == local_rows(os.path.join(REF, f"broken_{tag}.dump"))
    assert (len(broken) == 0) == tag.startswith("nobreak")


def spring(d, dv, r0, k, ec, gamma, smooth=True, normalize=False):
    """Force on tag1 for x1 - x2 = d, v1 - v2 = dv: RHEO_SPEC 3.14 written independently (no 1/r
    folding, s^8 by power)."""
    d, dv = np.asarray(d, float), np.asarray(dv, float)
    r = math.sqrt(d @ d)
    e = (r - r0) / r0
    mag = -k * e if normalize else k * (r0 - r)
    mag -= gamma * (d @ dv) / r
    if smooth:
        mag *= 1 - ((r - r0) / (r0 * ec)) ** 8
    return mag * d / r


def one_bond(d, dv, r0, k=1.3, ec=0.2, gamma=0.4, smooth=1, normalize=0, breakable=1, store_all=0, owns=1):
    x = np.zeros((2, 3))
    x[0] = d
    v = np.zeros((2, 3))
    v[0] = dv
    f = np.zeros((2, 3))
    btype = np.array([1], dtype=np.int32)
    r0a, fb = np.array([r0]), np.zeros(1)
    events, broken_type, counts = np.zeros(1, dtype=np.int64), np.zeros(1, dtype=np.int32), np.zeros(3, dtype=np.int64)
    unused = np.zeros(1)
    kbpm.bpm_spring_bonds(x, v, f, np.array([0]), np.array([1]), btype, r0a, fb, 1,
                          np.array([0, owns], dtype=np.int8), np.array([0.0, k]), np.array([0.0, ec]),
                          np.array([0.0, gamma]), np.zeros(2), unused, unused, unused, smooth, normalize, breakable,
                          0, 3, store_all, events, broken_type, counts)
    return f, fb[0], int(btype[0]), r0a[0], counts


@pytest.mark.parametrize("smooth,normalize", [(1, 0), (0, 0), (1, 1), (0, 1)])
@pytest.mark.parametrize("d,dv", [((1.1, 0.2, -0.1), (0.05, -0.2, 0.1)), ((0.0, -0.93, 0.0), (0.0, 0.3, 0.01))])
def test_kernel_formula(smooth, normalize, d, dv):
    """Force, fbond = F r and Newton's third law against the independent formula; tolerance 1e-15
    absolute on forces of order 0.1-1 (a few units in the last place: the two orders of operations differ)."""
    r0 = 1.0
    f, fb, t, _, counts = one_bond(d, dv, r0, smooth=smooth, normalize=normalize)
    want = spring(d, dv, r0, 1.3, 0.2, 0.4, bool(smooth), bool(normalize))
    assert t == 1 and counts[0] == 0
    assert np.allclose(f[0], want, rtol=0, atol=1e-15)
    assert np.array_equal(f[1], -f[0])
    r = math.sqrt(np.dot(d, d))
    assert fb == pytest.approx(float(np.dot(want, d)) / r, abs=1e-15)


def test_kernel_breaks_beyond_ecrit_and_stores_r0():
    # |e| = 0.25 > 0.2: broken, no force, type 0, event recorded with the old type
    f, fb, t, _, counts = one_bond((1.25, 0, 0), (0, 0, 0), 1.0)
    assert (t, fb, counts[0]) == (0, 0.0, 1) and not f.any()
    # breaking off: the bond is kept and acts at any strain (LAMMPS: the strain test needs break yes)
    f, fb, t, _, counts = one_bond((1.25, 0, 0), (0, 0, 0), 1.0, smooth=0, breakable=0)
    assert (t, counts[0]) == (1, 0)
    assert np.allclose(f[0], spring((1.25, 0, 0), (0, 0, 0), 1.0, 1.3, 0.2, 0.4, smooth=False), rtol=0, atol=1e-15)
    # r0 unset (0): set to the current length, so no spring force, only damping
    f, fb, t, r0, counts = one_bond((0.0, 1.7, 0.0), (0.0, 0.1, 0.0), 0.0)
    assert r0 == 1.7 and f[0] == pytest.approx(spring((0, 1.7, 0), (0, 0.1, 0), 1.7, 1.3, 0.2, 0.4), abs=1e-16)
    # store_all: r0 replaced by the current length even when set
    _, _, _, r0, _ = one_bond((0.0, 0.0, 1.05), (0, 0, 0), 1.0, store_all=1)
    assert r0 == 1.05
    # a type of another sub-style: untouched
    f, fb, t, r0, counts = one_bond((1.25, 0, 0), (0, 0, 0), 1.0, owns=0)
    assert (t, r0, counts[0]) == (1, 1.0, 0) and not f.any()


@pytest.mark.parametrize("r0,ec", [(1.0, 0.2), (0.97, 0.1), (1.3, 0.05)])
def test_break_decision_at_the_threshold_is_lammps_division(r0, ec):
    """The kernel skips the division of the break test for bonds surely below ecrit; near the
    threshold its decision must be exactly LAMMPS's fabs((r - r0)/r0) > ecrit.  Lengths within 40 ulps
    of r0 (1 +- ecrit), stretched and compressed, each decided as Python's IEEE division decides."""
    for target in (r0 * (1 + ec), r0 * (1 - ec)):
        r = target
        for _ in range(40):
            r = np.nextafter(r, -np.inf)
        for _ in range(80):
            _, _, t, _, counts = one_bond((r, 0.0, 0.0), (0.0, 0.0, 0.0), r0, ec=ec, gamma=0.0)
            assert (t == 0) == (abs((r - r0) / r0) > ec), r
            r = np.nextafter(r, np.inf)


PAIR_DECK = """
units lj
atom_style bond
boundary f f f
newton on off
comm_modify vel yes
region box block -5 5 -5 5 -5 5
create_box 1 box bond/types 2 extra/bond/per/atom 2
create_atoms 1 single -0.5 0 0
create_atoms 1 single 0.5 0 0
create_atoms 1 single -0.5 2 0
create_atoms 1 single 0.5 2 0
mass 1 1.0
pair_style zero 1.5
pair_coeff * *
special_bonds lj 0 1 1 coul 1 1 1
{style}
{coeffs}
create_bonds single/bond 1 1 2
create_bonds single/bond 2 3 4
velocity all set 0 0 0
set atom 1 vx -0.2
set atom 2 vx 0.2
set atom 3 vx -0.15
set atom 4 vx 0.15
fix 1 all nve
timestep 0.01
run 300
"""


def pair_run(style, coeffs):
    s = run_deck("pairs.in", {}, text=PAIR_DECK.format(style=style, coeffs="\n".join(coeffs)))
    return s.sim


@pytest.mark.parametrize("shell_first", [True, False])
def test_hybrid_is_each_style_on_its_types(rundir, shell_first):
    """bond_style hybrid bpm/spring + rheo/shell on two disjoint pairs gives, bit for bit, what each
    style alone gives its pair (the sub-styles' kernels skip each other's types); both pairs break
    and both records are in the one log with their bond types."""
    subs = ["rheo/shell t/form 0.2", "bpm/spring"] if shell_first else ["bpm/spring", "rheo/shell t/form 0.2"]
    hyb = pair_run("bond_style hybrid " + " ".join(subs),
                   ["bond_coeff 1 bpm/spring 1.0 0.1 0.1", "bond_coeff 2 rheo/shell 1.0 0.1 0.05"])
    bpm = pair_run("bond_style bpm/spring", ["bond_coeff * 1.0 0.1 0.1"])
    shell = pair_run("bond_style rheo/shell t/form 0.2", ["bond_coeff * 1.0 0.1 0.05"])

    def state(sim, tags):
        p = sim.particles
        mine = np.concatenate([p.tag[:p.nlocal, None], p.x[:p.nlocal], p.v[:p.nlocal]], axis=1)
        g = sim.par.allgather_rows(mine).reshape(-1, 7)
        g = g[np.argsort(g[:, 0])]
        return g[[t - 1 for t in tags]]

    assert np.array_equal(state(hyb, [1, 2]), state(bpm, [1, 2]))
    assert np.array_equal(state(hyb, [3, 4]), state(shell, [3, 4]))
    rec = hyb.par.gather_rows(hyb.bond_style.records.unpublished())
    if hyb.par.is_root:
        from pshell.output.broken_log import read_log
        logged = read_log("broken_bonds.h5")
        got = sorted((int(r["id1"]), int(r["id2"]), int(r["type"])) for r in np.concatenate([logged, rec]))
        assert got == [(1, 2, 1), (3, 4, 2)]


HYBRID_ERRORS = [
    ("bond_style hybrid", "expected sub-styles"),
    ("bond_style hybrid t/form 1 rheo/shell", "expected sub-styles"),
    ("bond_style hybrid bpm/spring bpm/spring", "given twice"),
    ("bond_style hybrid bpm/spring none", "'none' cannot be a sub-style"),
    ("bond_style hybrid bpm/spring harmonic", "bond_style harmonic"),
    ("bond_style hybrid bpm/spring log a.h5 rheo/shell t/form 1 log b.h5", "one sub-style"),
    ("bond_style hybrid bpm/spring\nbond_coeff 1 rheo/shell 1 0.1 0", "not a sub-style"),
    ("bond_style hybrid bpm/spring\nbond_coeff 1 none 2", "nothing after none"),
    ("bond_style hybrid bpm/spring\nbond_coeff 1", "T STYLE"),
    ("bond_style bpm/spring foo yes", "unknown keyword 'foo'"),
    ("bond_style bpm/spring smooth maybe", "expected yes or no"),
    ("bond_style bpm/spring break no", "break no needs smooth no"),
    ("bond_style bpm/spring volume/factor yes\nbond_coeff 1 1 0.1 0.1", "expected T k ecrit gamma av"),
    ("bond_style bpm/spring volume/factor yes\nbond_coeff 1 1 0.1 0.1 x", "av"),
    ("bond_style bpm/spring\nbond_coeff 1 1 0.1 0.1 0.5", "expected T k ecrit gamma,"),
    ("bond_style bpm/spring volume/factor", "volume/factor expects yes or no"),
    ("bond_style bpm/spring store/local brk 0 id1", "positive integer"),
    ("bond_style bpm/spring store/local brk 10 nope", "expects attributes"),
    ("bond_style bpm/spring\nbond_coeff 1 1 0.1", "expected T k ecrit gamma"),
    ("bond_style bpm/spring\nbond_coeff 1 1 0 0.1", "ecrit must be > 0"),
    ("bond_style bpm/spring\nbond_coeff 1 1 x 0.1", "ecrit"),
]

BASE = """units lj
atom_style bond
boundary f f f
{newton}
{comm}
region box block -5 5 -5 5 -5 5
create_box 1 box bond/types 1 extra/bond/per/atom 2
create_atoms 1 single -0.5 0 0
create_atoms 1 single 0.5 0 0
mass 1 1.0
pair_style {pair}
pair_coeff * *{pc}
{special}
"""


def base(newton="newton on off", comm="comm_modify vel yes", pair="zero 1.5", pc="",
         special="special_bonds lj 0 1 1 coul 1 1 1"):
    return BASE.format(newton=newton, comm=comm, pair=pair, pc=pc, special=special)


@pytest.mark.parametrize("lines,expected", HYBRID_ERRORS)
def test_bad_settings(rundir, lines, expected):
    with pytest.raises(DeckError) as e:
        run_deck("bad.in", {}, text=base() + lines + "\n")
    assert expected in str(e.value)
    assert "\n" not in str(e.value)


RUN = "bond_style bpm/spring {opts}\nbond_coeff 1 1.0 0.1 0.1\ncreate_bonds single/bond 1 1 2\nfix 1 all nve\nrun 1\n"
INIT_ERRORS = [   # LAMMPS's init checks of BondBPM / BondBPMSpring
    (dict(newton="newton on"), "", "newton bond must be off"),
    (dict(special="special_bonds lj 0 0 1 coul 1 1 1"), "", "lj weights must be 0 1 1"),
    (dict(special="special_bonds lj 0 1 1 coul 0 1 1"), "", "coul weights must be 1 1 1"),
    (dict(special="special_bonds lj/coul 1 1 1"), "overlay/pair no", "lj weights must be 0 1 1"),
    (dict(special="special_bonds lj 0 1 1 coul 1 1 1"), "overlay/pair yes", "every special_bonds weight must be 1.0"),
    (dict(special="special_bonds lj/coul 1 0.5 1"), "overlay/pair yes", "every special_bonds weight"),
    (dict(comm=""), "", "comm_modify vel yes"),
    (dict(special="special_bonds fene"), "", "coul weights must be 1 1 1"),      # fene: lj 0 1 1, coul 0 1 1
    (dict(pair="lj/cut 1.5", pc=" 1 1"), "", "does not read special-bond weights"),
]


@pytest.mark.parametrize("kw,opts,expected", INIT_ERRORS)
def test_init_checks(rundir, kw, opts, expected):
    with pytest.raises((DeckError, NotImplementedInPshell)) as e:
        run_deck("bad.in", {}, text=base(**kw) + RUN.format(opts=opts))
    assert expected in str(e.value)


@pytest.mark.parametrize("kw,opts", [
    (dict(special="special_bonds lj/coul 1 1 1", pair="lj/cut 1.5", pc=" 1 1 1.5"), "overlay/pair yes"),
    (dict(newton="newton on"), "break no smooth no"),     # LAMMPS allows newton bond on without breaking
])
def test_accepted_settings_run(rundir, kw, opts):
    s = run_deck("ok.in", {}, text=base(**kw) + RUN.format(opts=opts))
    assert s.sim.step == 1


def test_oxidation_check_looks_at_the_type(rundir):
    """fix rheo/oxidation's "needs rheo/shell" is asked of its bond type's sub-style."""
    from pshell.styles.bond_hybrid import BondHybrid
    s = run_deck("h.in", {}, text=base().replace("bond/types 1", "bond/types 2") +
                 "bond_style hybrid bpm/spring rheo/shell t/form 1\nbond_coeff 1 bpm/spring 1 0.1 0.1\n"
                 "bond_coeff 2 rheo/shell 1 0.1 0\n")
    hyb = s.sim.bond_style
    assert isinstance(hyb, BondHybrid)
    assert hyb.style_of_type(1).style == "bpm/spring" and hyb.style_of_type(2).style == "rheo/shell"
    assert list(hyb.styles[0].owns) == [0, 1, 0] and list(hyb.styles[1].owns) == [0, 0, 1]


# The restart test's oxidizing block (tests/test_restart.py) with a bpm/spring core: bond_style hybrid,
# bpm bonds (type 1) breaking under the stretch, shell bonds (type 2) forming on the skin.
HYBRID_COMMON = """
units          lj
atom_style     hybrid rheo bond
boundary       s s s
newton         on off
comm_modify    vel yes
lattice        sc 1.0
region         box block -1 11 -1 6 -1 6
create_box     1 box bond/types 2
region         body block 0 10 0 5 0 5
create_atoms   1 region body
mass           1 1.0
region         inner block 0.5 9.5 0.5 4.5 0.5 4.5
group          core region inner
group          skin subtract all core
set            group core rheo/status 1
set            group skin rheo/status 0
pair_style     zero 1.5
pair_coeff     * *
special_bonds  lj 0 1 1 coul 1 1 1
bond_style     hybrid bpm/spring rheo/shell t/form 0.25 store/local brk 30 id1 id2 time x y z
create_bonds   many core core 1 0.9 1.1
velocity       all ramp vx -0.5 0.5 x 0 10 units box
velocity       all create 0.01 4928 sum yes
"""
HYBRID_STYLES = """
bond_style     hybrid bpm/spring rheo/shell t/form 0.25 store/local brk 30 id1 id2 time x y z
bond_coeff     1 bpm/spring 1.0 0.04 0.2
bond_coeff     2 rheo/shell 0.6 0.05 0.2
fix            1 all rheo 1.5 quintic 0 surface/detection coordination 17 4
fix            2 all rheo/viscosity * constant 0.1
fix            3 all rheo/pressure * linear
fix            4 skin rheo/oxidation 1.1 2 0.5
timestep       0.005
"""


def tables(session):
    """Global particle and bond tables (gathered, sorted by tag)."""
    sim = session.sim
    p, b = sim.particles, sim.bonds
    rows = sim.par.allgather_rows(p.pack(np.arange(p.nlocal)))
    bonds = sim.par.allgather_rows(b.rows())
    return rows[np.argsort(rows["tag"])], bonds[np.lexsort((bonds["tag2"], bonds["tag1"]))]


def test_hybrid_restart_continues_bitwise(rundir):
    """run 200 == run 100, write_restart, read_restart (+ the styles again), run 100: bitwise particles,
    bond tables (every history column) and broken-bond log; both sub-styles' bonds break."""
    from pshell.output.broken_log import read_log
    for d in ("one", "rst"):
        os.makedirs(d, exist_ok=True)
    MPI.COMM_WORLD.Barrier()
    os.chdir("one")
    one = run_deck("one.in", {}, text=HYBRID_COMMON + HYBRID_STYLES + "run 200\n")
    os.chdir("../rst")
    run_deck("a.in", {}, text=HYBRID_COMMON + HYBRID_STYLES + "run 100\nwrite_restart r.h5\n")
    second = run_deck("b.in", {}, text="read_restart r.h5\n" + HYBRID_STYLES + "run 100\n")
    os.chdir("..")
    a, b = tables(one), tables(second)
    for name in ("tag", "x", "v", "f", "image"):
        assert np.array_equal(a[0][name], b[0][name]), name
    assert a[1].dtype == b[1].dtype
    for name in a[1].dtype.names:
        assert np.array_equal(a[1][name], b[1][name]), name
    if MPI.COMM_WORLD.rank == 0:
        log = read_log("one/broken_bonds.h5")
        assert np.array_equal(read_log("rst/broken_bonds.h5"), log)
        assert set(log["type"].tolist()) == {1, 2}, "both sub-styles must break bonds"
    assert second.sim.bond_style.style_of_type(1).style == "bpm/spring"
    assert second.sim.bond_style.styles[0].r0_stored


VOLUME_DECK = """units lj
dimension {dim}
atom_style bond
boundary {bc}
newton on off
comm_modify vel yes
lattice {lattice} 1.0
region box block -1 4 -1 4 {zbox}
region blk block 0 2.5 0 2.5 {zblk}
create_box 1 box bond/types 1 extra/bond/per/atom 6
create_atoms 1 region blk
displace_atoms all random 0.04 0.04 {dz} 8812 units box
mass 1 1.0
pair_style zero 1.2 nocoeff
pair_coeff * *
special_bonds lj 0 1 1 coul 1 1 1
create_bonds many all all 1 0.8 1.2
bond_style bpm/spring volume/factor yes smooth {smooth}
bond_coeff 1 1.0 {ecrit} 0.0 0.7
velocity all create 0.01 4321 loop geom
fix 1 all nve
{fix2d}
timestep 0.01
run 0
"""


def volume_reference(x, bonds, r0, alive, dim, k, ec, av, smooth):
    """Forces of undamped bpm/spring bonds with the volume term, written from LAMMPS's documentation
    independently of the kernel: V_i = sum of r^dim over i's bonds now, V0_i = sum of r0^dim over
    the bonds i still has (a broken bond leaves both sums), F = k (r0 - r) + av ((V/V0)^(1/dim) - 1 - e)
    with V = V_i + V_j, times (1 - ((r - r0)/(r0 ec))^8) with smoothing; f_i += F d/r."""
    n = len(x)
    vol, vol0 = np.zeros(n), np.zeros(n)
    for (i, j), rr0, ok in zip(bonds, r0, alive):
        if ok:
            r = np.linalg.norm(x[i] - x[j])
            vol[[i, j]] += r ** dim
            vol0[[i, j]] += rr0 ** dim
    f = np.zeros((n, 3))
    for (i, j), rr0, ok in zip(bonds, r0, alive):
        if not ok:
            continue
        d = x[i] - x[j]
        r = np.linalg.norm(d)
        e = (r - rr0) / rr0
        mag = k * (rr0 - r) + av * (((vol[i] + vol[j]) / (vol0[i] + vol0[j])) ** (1.0 / dim) - 1.0 - e)
        if smooth:
            mag *= 1.0 - ((r - rr0) / (rr0 * ec)) ** 8
        f[i] += mag * d / r
        f[j] -= mag * d / r
    return f


@pytest.mark.parametrize("dim,smooth", [(3, "yes"), (3, "no"), (2, "yes")])
def test_volume_factor_against_reference(rundir, dim, smooth):
    """volume/factor yes: the forces after 150 steps of a jittered, heated block in which some bonds
    break equal the independent reference above evaluated at the final positions, with r0 and V0 from
    the positions at the first force call (gamma 0, so the forces depend on positions only).  Tolerance
    1e-12 relative to the largest force: the reference sums V and V0 in another order and forms r^3
    as a power; both codes otherwise do IEEE operations on the same numbers.  At 2 ranks the
    volumes of bonds across the rank boundary are folded back and forwarded (three exchanges)."""
    three = dim == 3
    text = VOLUME_DECK.format(dim=dim, bc="f f f" if three else "f f p", lattice="sc" if three else "sq",
                              zbox="-1 4" if three else "-0.5 0.5", zblk="0 2.5" if three else "0 0",
                              dz=0.04 if three else 0.0, smooth=smooth, ecrit=0.1,
                              fix2d="" if three else "fix 2 all enforce2d")
    s = run_deck("vol.in", {}, text=text)
    sim = s.sim

    def gathered():
        p = sim.particles
        mine = np.concatenate([p.tag[:p.nlocal, None], p.x[:p.nlocal], p.f[:p.nlocal]], axis=1)
        g = sim.par.allgather_rows(mine).reshape(-1, 7)
        return g[np.argsort(g[:, 0])]

    def table():
        b = sim.bonds
        rows = np.stack([b.tag1[:b.n], b.tag2[:b.n], b.btype[:b.n], b.r0[:b.n]], axis=1)
        g = sim.par.allgather_rows(rows).reshape(-1, 4)
        return g[np.lexsort((g[:, 1], g[:, 0]))]

    x_store = gathered()[:, 1:4]
    s.run_text("run 150\n", "vol.in")
    g, t = gathered(), table()
    alive = t[:, 2] > 0
    assert 0 < np.count_nonzero(~alive) < len(t) // 2          # the case covers breaks, but not too many
    bonds = t[:, :2].astype(np.int64) - 1
    r0 = np.array([np.linalg.norm(x_store[i] - x_store[j]) for i, j in bonds])
    # r0 stored at the first force call (numpy's norm may sum the squares in another order: 1 ulp)
    assert np.allclose(r0[alive], t[alive, 3], rtol=4e-16, atol=0)
    want = volume_reference(g[:, 1:4], bonds, r0, alive, dim, 1.0, 0.1, 0.7, smooth == "yes")
    scale = np.abs(want).max()
    assert np.abs(g[:, 4:7] - want).max() <= 1e-12 * scale
    # the volume term matters here: without it the forces differ by far more than the tolerance
    plain = volume_reference(g[:, 1:4], bonds, r0, alive, dim, 1.0, 0.1, 0.0, smooth == "yes")
    assert np.abs(plain - want).max() > 1e-3 * scale


def test_volume_factor_restart_continues_bitwise(rundir):
    """volume/factor yes: run 150 == run 60, write_restart, read_restart (+ the style again), run 90,
    bitwise in particles (bpm_vol0 included, the reference volumes after the breaks so far) and bonds."""
    text = VOLUME_DECK.format(dim=3, bc="f f f", lattice="sc", zbox="-1 4", zblk="0 2.5", dz=0.04, smooth="yes",
                              ecrit=0.1, fix2d="")
    styles = "bond_style bpm/spring volume/factor yes smooth yes\nbond_coeff 1 1.0 0.1 0.0 0.7\nfix 1 all nve\n" \
             "timestep 0.01\n"
    for d in ("one", "rst"):
        os.makedirs(d, exist_ok=True)
    MPI.COMM_WORLD.Barrier()
    os.chdir("one")
    one = run_deck("one.in", {}, text=text + "run 150\n")
    os.chdir("../rst")
    run_deck("a.in", {}, text=text + "run 60\nwrite_restart r.h5\n")
    second = run_deck("b.in", {}, text="read_restart r.h5\n" + styles + "run 90\n")
    os.chdir("..")
    a, b = tables(one), tables(second)
    assert "bpm_vol0" in a[0].dtype.names
    for name in ("tag", "x", "v", "f", "bpm_vol0"):
        assert np.array_equal(a[0][name], b[0][name]), name
    for name in a[1].dtype.names:
        assert np.array_equal(a[1][name], b[1][name]), name
    assert np.count_nonzero(a[1]["btype"] == 0) > 0
