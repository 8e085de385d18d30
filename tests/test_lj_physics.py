"""``pair_style lj/cut`` physics against closed-form values, and the velocity-Verlet integrator.

In-process on MPI.COMM_WORLD: 1 rank in the serial suite, 2 ranks under ``--with-mpi`` (the dimers
straddle the x = 0 rank boundary of the 2x1x1 grid, or the periodic boundary).  Expected values are
formulas evaluated here:

    V(r) = 4 eps ((s/r)^12 - (s/r)^6),  F(r) = -V'(r) = 24 eps (2 (s/r)^12 - (s/r)^6) / r

(F > 0 repulsive, along the pair), zero beyond the cutoff (lj/cut is not shifted).  The analytic
values are evaluated at the separations of the positions pshell actually stores (gathered), so the
rounding of the input coordinates does not enter the comparison.
"""

import numpy as np
import pytest
from mpi4py import MPI

from mpi_scripts.pshell_logs import thermo_rows
from pshell.parallel.comm import Parallel
from pshell.session import Session

COMM = MPI.COMM_WORLD
ROW = np.dtype([("tag", np.int64), ("x", np.float64, (3,)), ("f", np.float64, (3,))])

# Force and energy tolerance for a handful of pairs: pshell evaluates the same formula in a
# different arrangement (r^-2 powers, lj1/lj2 prefactors) and sums at most 2 pair terms per atom, so
# results differ from ours by a few ulps of the largest term; 1e-13 relative to that term is ~500
# ulps, while any wrong prefactor, exponent, sign or missing pair is off by > 1e-3.
PAIR_RTOL = 1e-13


def run(text, rundir=None, log="none"):
    """Run deck ``text`` on MPI.COMM_WORLD quietly; returns the Session (all ranks)."""
    s = Session(Parallel(COMM), logfile=log, echo="none", screen=False)
    s.run_text(text, "in.lj_test")
    s.finish()
    COMM.Barrier()
    return s


def gathered(sim):
    """Owned (tag, x, f) of all ranks, sorted by tag, on every rank."""
    p = sim.particles
    n = p.nlocal
    rows = np.zeros(n, dtype=ROW)
    rows["tag"], rows["x"], rows["f"] = p.tag[:n], p.x[:n], p.f[:n]
    allrows = sim.par.allgather_rows(rows)
    return allrows[np.argsort(allrows["tag"])]


def lj_force_energy(d, eps, sig, cut):
    """Force on the particle at +d from the one at 0 (vector) and the pair energy."""
    r = float(np.linalg.norm(d))
    if r >= cut:
        return np.zeros(3), 0.0, 0.0
    sr6 = (sig / r) ** 6
    fmag = 24.0 * eps * (2.0 * sr6 * sr6 - sr6) / r
    scale = 24.0 * eps * (2.0 * sr6 * sr6 + sr6) / r      # size of the terms (F may cancel to 0)
    return fmag * d / r, 4.0 * eps * (sr6 * sr6 - sr6), scale


def min_image(d, L):
    return d - L * np.round(d / L)


def deck(atoms, pair_lines, ntypes=1, half=6.0, masses=None):
    """Periodic cube [-half, half)^3, atoms as (type, x, y, z), run 0, thermo pe unnormalised."""
    lines = ["units lj", "atom_style atomic", "boundary p p p",
             f"region box block {-half} {half} {-half} {half} {-half} {half} units box",
             f"create_box {ntypes} box"]
    for t, x, y, z in atoms:
        lines.append(f"create_atoms {t} single {float(x)!r} {float(y)!r} {float(z)!r} units box")
    for t in range(1, ntypes + 1):
        lines.append(f"mass {t} {(masses or {}).get(t, 1.0)}")
    lines += pair_lines
    lines += ["thermo_style custom step pe", "thermo_modify norm no format float %.17g", "run 0"]
    return "\n".join(lines) + "\n"


def pe_from_log(path):
    header, rows = thermo_rows(path)
    assert header == ["Step", "PotEng"], header
    return rows[0, 1]


def check_pairs(s, pe_logged, coeff, box_len):
    """Compare gathered forces and the logged pe with the sum of analytic pair terms.

    ``coeff(ti, tj)`` -> (eps, sigma, cut) for the atoms with tags ti < tj."""
    g = gathered(s.sim)
    n = len(g)
    f_exp = np.zeros((n, 3))
    e_exp, scale = 0.0, np.zeros(n)
    for a in range(n):
        for b in range(a + 1, n):
            d = min_image(g["x"][b] - g["x"][a], box_len)
            fb, e, sc = lj_force_energy(d, *coeff(g["tag"][a], g["tag"][b]))
            f_exp[b] += fb
            f_exp[a] -= fb
            e_exp += e
            scale[a] += sc
            scale[b] += sc
    err = np.abs(g["f"] - f_exp)
    assert np.all(err <= PAIR_RTOL * scale[:, None] + 1e-300), f"forces {g['f'].tolist()} expected {f_exp.tolist()}"
    assert np.all(np.abs(g["f"].sum(axis=0)) <= PAIR_RTOL * scale.sum()), "forces do not sum to zero"
    assert abs(pe_logged - e_exp) <= PAIR_RTOL * max(abs(e_exp), 1.0) * n, (pe_logged, e_exp)
    return g, f_exp, e_exp


# separations: strongly repulsive, the force zero 2^(1/6) sigma, the well, attractive tail, just inside
# and just outside the cutoff
DIMERS = [
    # (r, eps, sigma, cut, centre, direction)
    (0.9, 1.0, 1.0, 2.5, (0.0, 0.3, -0.2), (1.0, 0.0, 0.0)),
    (2 ** (1 / 6), 1.0, 1.0, 2.5, (0.0, 0.0, 0.0), (0.6, 0.8, 0.0)),
    (1.3, 0.7, 1.2, 3.0, (0.01, -1.0, 2.0), (1.0, 2.0, 2.0)),
    (1.9, 1.5, 0.8, 2.0, (0.0, 0.0, 0.0), (-3.0, 1.0, 0.5)),
    (2.49, 1.0, 1.0, 2.5, (5.5, 5.5, -5.5), (1.0, 1.0, 1.0)),     # across the periodic corner
    (2.51, 1.0, 1.0, 2.5, (0.0, 0.0, 0.0), (1.0, 0.0, 0.0)),      # beyond the cutoff: no force
]


@pytest.mark.parametrize("r,eps,sig,cut,centre,direction", DIMERS)
def test_dimer_force_and_energy(r, eps, sig, cut, centre, direction, rundir):
    u = np.asarray(direction, float) / np.linalg.norm(direction)
    c = np.asarray(centre, float)
    x1, x2 = c - 0.5 * r * u, c + 0.5 * r * u
    L = 12.0
    x1, x2 = (min_image(x, L) for x in (x1, x2))                 # wrap into [-6, 6)
    s = run(deck([(1, *x1), (1, *x2)], ["pair_style lj/cut 9.0", f"pair_coeff 1 1 {eps} {sig} {cut}"]),
            log="log.dimer")
    pe = pe_from_log("log.dimer")
    g, f_exp, e_exp = check_pairs(s, pe, lambda a, b: (eps, sig, cut), L)
    # the formula itself, at the nominal r (positions rounded to double shift r by ~1e-16 r)
    sr6 = (sig / r) ** 6
    if r < cut:
        assert f_exp[1] @ u == pytest.approx(24 * eps * (2 * sr6 ** 2 - sr6) / r, rel=1e-9, abs=1e-12)
        assert e_exp == pytest.approx(4 * eps * (sr6 ** 2 - sr6), rel=1e-12)
    else:
        assert np.all(g["f"] == 0.0) and pe == 0.0
    if abs(r - 2 ** (1 / 6)) < 1e-12:
        assert e_exp == pytest.approx(-eps, rel=1e-12)            # well depth at the minimum


def test_dimer_sees_the_nearest_image_only_once(rundir):
    """A pair 1.2 apart across the periodic boundary of a 6-box with cutoff 2.5: the other images are
    4.8 away, so exactly one pair term."""
    s = run(deck([(1, 2.9, 0.0, 0.0), (1, -1.9, 0.0, 0.0)], ["pair_style lj/cut 2.5", "pair_coeff 1 1 1.0 1.0"],
                 half=3.0), log="log.img")
    pe = pe_from_log("log.img")
    check_pairs(s, pe, lambda a, b: (1.0, 1.0, 2.5), 6.0)
    g = gathered(s.sim)
    d = min_image(g["x"][1] - g["x"][0], 6.0)
    assert np.linalg.norm(d) == pytest.approx(1.2, rel=1e-12)


TRIMERS = {
    # all three pairs inside the cutoff
    "triangle": [(0.1, 0.2, 0.3), (1.2, 0.1, 0.25), (0.5, 1.05, -0.4)],
    # 1-2 at 1.15, 2-3 at 1.45, 1-3 at 2.57 > cutoff 2.5: the vector sum of two pair terms only
    "open": [(-1.15, 0.0, 0.0), (0.0, 0.0, 0.0), (1.45 * np.cos(0.3), 1.45 * np.sin(0.3), 0.0)],
    # through the periodic corner of the box
    "wrapped": [(5.7, 5.8, -5.9), (-5.6, 5.9, 5.8), (5.9, -5.5, -5.7)],
}


@pytest.mark.parametrize("name", sorted(TRIMERS))
def test_trimer_forces_are_vector_sums(name, rundir):
    atoms = [(1, *x) for x in TRIMERS[name]]
    s = run(deck(atoms, ["pair_style lj/cut 2.5", "pair_coeff 1 1 1.0 1.0"]), log="log.tri")
    pe = pe_from_log("log.tri")
    g, f_exp, e_exp = check_pairs(s, pe, lambda a, b: (1.0, 1.0, 2.5), 12.0)
    if name == "open":
        # atom 1 interacts with atom 2 only: its force lies along the 1-2 axis
        d12, d13 = g["x"][1] - g["x"][0], g["x"][2] - g["x"][0]
        assert np.linalg.norm(d13) > 2.5
        assert np.linalg.norm(np.cross(g["f"][0], d12)) <= 1e-13 * np.linalg.norm(g["f"][0]) * np.linalg.norm(d12)


def test_mixed_types_geometric_mixing(rundir):
    """Types 1 and 2 with only 1-1 and 2-2 coefficients: the 1-2 pair uses eps = sqrt(e1 e2),
    sigma = sqrt(s1 s2), cutoff = sqrt(c1 c2) (LAMMPS's default geometric mixing); the 1-1 and
    2-2 pairs their own coefficients."""
    e1, s1, c1, e2, s2, c2 = 1.0, 1.0, 2.5, 0.5, 1.4, 3.2
    atoms = [(1, -0.6, 0.0, 0.0), (2, 0.7, 0.2, 0.1), (1, -0.5, 1.2, 0.3), (2, 0.8, -1.6, -0.2)]
    s = run(deck(atoms, ["pair_style lj/cut 2.5", f"pair_coeff 1 1 {e1} {s1} {c1}",
                         f"pair_coeff 2 2 {e2} {s2} {c2}"], ntypes=2), log="log.mix")
    pe = pe_from_log("log.mix")
    types = {1: 1, 2: 2, 3: 1, 4: 2}
    coeffs = {1: (e1, s1, c1), 2: (e2, s2, c2)}

    def coeff(a, b):
        ta, tb = types[int(a)], types[int(b)]
        if ta == tb:
            return coeffs[ta]
        return tuple(np.sqrt(np.array(coeffs[ta]) * np.array(coeffs[tb])))

    check_pairs(s, pe, coeff, 12.0)


# ---- the fcc lattice sum ---------------------------------------------------------------------------------
def test_fcc_lattice_energy_and_pressure(rundir):
    """fcc at reduced density 0.8442 (lattice constant a = (4/0.8442)^(1/3)), cutoff 2.5: the first
    four neighbour shells (12 at a/sqrt2, 6 at a, 24 at a sqrt(3/2), 12 at a sqrt2 = 2.375) lie inside,
    the fifth (2.656) outside.  Per atom pe = 1/2 sum_shells n V(r); pressure at temperature T (dof
    3N - 3, velocities created then scaled to exactly T) = ((3N - 3) T + N w) / (3 V) with
    w = 1/2 sum_shells n r F(r).

    Tolerance 2e-12 relative: pshell sums 256 * 54 / 2 = 6912 pair terms of one sign naively, whose
    rounding error is at most 6912 * 1.1e-16 = 7.7e-13 of the sum, plus a few ulps per term."""
    text = """units lj
atom_style atomic
lattice fcc 0.8442
region box block 0 4 0 4 0 4
create_box 1 box
create_atoms 1 box
mass 1 1.0
velocity all create 1.44 87287 loop geom
pair_style lj/cut 2.5
pair_coeff 1 1 1.0 1.0 2.5
thermo_style custom step temp pe press
thermo_modify format float %.17g
run 0
"""
    s = run(text, log="log.fcc")
    header, rows = thermo_rows("log.fcc")
    assert header == ["Step", "Temp", "PotEng", "Press"]
    temp, pe, press = rows[0, 1:]
    a = (4.0 / 0.8442) ** (1.0 / 3.0)
    shells = [(12, a / np.sqrt(2)), (6, a), (24, a * np.sqrt(1.5)), (12, a * np.sqrt(2))]
    assert a * np.sqrt(2.5) > 2.5 > shells[-1][1]
    pe_exp = 0.5 * sum(n * 4 * (r ** -12 - r ** -6) for n, r in shells)
    w = 0.5 * sum(n * 24 * (2 * r ** -12 - r ** -6) for n, r in shells)    # r F(r) per pair
    N, V = 256, (4 * a) ** 3
    press_exp = ((3 * N - 3) * 1.44 + N * w) / (3 * V)
    assert s.sim.natoms == N
    assert temp == pytest.approx(1.44, rel=1e-14)          # velocity create scales to T exactly
    assert pe == pytest.approx(pe_exp, rel=2e-12)          # norm yes (lj default): per atom
    assert press == pytest.approx(press_exp, rel=2e-12)
    # LAMMPS's documented bench value for this lattice (bench/in.lj: -6.7733681, press -5.0244179)
    assert round(pe, 7) == -6.7733681 and round(press, 7) == -5.0244179


# ---- NVE: energy conservation and the dt^2 law ---------------------------------------------------------------
def nve_deck(dt, time_total, temp=0.02, every_time=0.01):
    """fcc 0.8442 crystal, 256 atoms, velocities at ``temp``; thermo etotal (total, not per atom) at
    every ``every_time`` time units."""
    nsteps = int(round(time_total / dt))
    every = int(round(every_time / dt))
    return f"""units lj
atom_style atomic
lattice fcc 0.8442
region box block 0 4 0 4 0 4
create_box 1 box
create_atoms 1 box
mass 1 1.0
velocity all create {temp} 87287 loop geom
pair_style lj/cut 2.5
pair_coeff 1 1 1.0 1.0 2.5
neighbor 0.3 bin
neigh_modify every 1 delay 0 check yes
timestep {dt}
fix 1 all nve
thermo_style custom step temp etotal
thermo_modify norm no format float %.17g
thermo {every}
run {nsteps}
"""


def energy_series(dt, time_total, log):
    run(nve_deck(dt, time_total), log=log)
    header, rows = thermo_rows(log)
    assert header == ["Step", "Temp", "TotEng"]
    return rows


# Why a cold crystal (velocity create 0.02, equilibrating at T ~ 0.01): lj/cut is not shifted, so each
# time a pair crosses r = 2.5 the total energy jumps by V(2.5) = -0.0163 whatever dt is; in the melt
# (T = 1.44) such jumps dominate and the energy error does not depend on dt at all.  In the cold
# crystal the fourth and fifth neighbour shells (2.375, 2.656) stay > 4 r.m.s. displacements from
# the cutoff, so no pair crosses it and only the integrator's error remains.

def test_nve_energy_conservation(rundir):
    """600 steps of dt = 0.005: max |E(t) - E(0)| / |E(0)| below 5e-6, and no drift.

    Bound: velocity Verlet's energy error for a vibration of angular frequency w is ~ (w dt)^2 / 4
    of its energy.  The Einstein frequency of this crystal is ~7.4 (curvature of the 12 nearest
    neighbour bonds), so (w dt)^2 / 4 ~ 3.4e-4 of the vibrational energy 1.5 T0 = 0.03 per atom,
    i.e. 1.5e-6 of |E| / N = 6.74; 5e-6 leaves room for the faster phonons.  A missing half kick,
    a wrong force or a lost pair gives errors of order dt or larger (> 1e-4)."""
    rows = energy_series(0.005, 3.0, "log.nve")
    e = rows[:, 2]
    assert len(e) == 301
    rel = np.abs(e - e[0]) / abs(e[0])
    assert rel.max() < 5e-6, rel.max()
    # no secular drift: the error in the last sixth is no larger than in the first (bounded
    # oscillation of the shadow energy), allowing a 1.5 factor for the phase of the oscillation
    assert np.abs(e[-50:] - e[0]).max() < 1.5 * np.abs(e[1:51] - e[0]).max()
    # the crystal vibrates (the check is not vacuous): T settles near half the initial 0.02
    assert 0.005 < rows[-1, 1] < 0.015


def test_energy_error_scales_as_dt_squared(rundir):
    """dt, dt/2, dt/4 over the same 1.0 time units: max |E(t) - E(0)| falls by 4 per halving.

    Velocity Verlet conserves a shadow energy H + dt^2 H2 + O(dt^4), so the energy error is
    dt^2 H2 + O(dt^4); the relative size of the dt^4 term is ~(w dt)^2 ~ 1e-3 here, and the
    trajectories of the three runs stay within the same harmonic oscillation, so the ratios should be
    4 within about 1%.  Window 3.5 .. 4.5 (a first-order error would give 2, a wrong force or
    truncation jumps give ~1)."""
    errs = []
    for k, dt in enumerate((0.005, 0.0025, 0.00125)):
        rows = energy_series(dt, 1.0, f"log.dt{k}")
        assert np.allclose(rows[:, 0] * dt, np.arange(len(rows)) * 0.01, atol=1e-12)   # same times
        errs.append(np.abs(rows[:, 2] - rows[0, 2]).max())
    r1, r2 = errs[0] / errs[1], errs[1] / errs[2]
    assert 3.5 < r1 < 4.5 and 3.5 < r2 < 4.5, (errs, r1, r2)
