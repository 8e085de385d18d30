"""Unit tests of the rheo/shell bond kernel against SPEC section 3 (force table, timer, break test).

The kernel is called directly on two particles (rows 0 and 1; particle 0 has the lower tag).
"""

import math

import numpy as np
import pytest

from pshell.kernels import shell as ks

K, EC, GAMMA = 0.2, 0.2, 0.1


def one_bond(d, dv=(0.0, 0.0, 0.0), r0=1.0, enabled=1, timer=0.0, k=K, ec=EC, gamma=GAMMA, law=0,
             dt=0.01, tform=1.0, tick=1, cut=-1.0, rsurf=-1.0, phase=(0, 0), rsurface=(0.0, 0.0),
             solid_delete=0):
    """Run the kernel on one bond with x1 - x2 = d, v1 - v2 = dv.  Returns (f, fbond, state, counts)."""
    x = np.zeros((2, 3))
    x[0] = d
    v = np.zeros((2, 3))
    v[0] = dv
    f = np.zeros((2, 3))
    btype = np.array([1], dtype=np.int32)
    r0a = np.array([r0])
    timera = np.array([timer])
    en = np.array([enabled], dtype=np.int8)
    fb = np.zeros(1)
    events = np.zeros(4, dtype=np.int64)
    counts = np.zeros(5, dtype=np.int64)
    broken_type = np.zeros(4, dtype=np.int32)
    i1, i2 = np.array([0]), np.array([1])
    ks.shell_bonds(x, v, f, np.array(phase, dtype=np.int32), np.array(rsurface, dtype=np.float64),
                   i1, i2, btype, r0a, timera, en, fb, 1, np.ones(2, dtype=np.int8),
                   np.array([0.0, k]), np.array([0.0, ec]), np.array([0.0, gamma]), dt, tform, tick, law,
                   np.array([cut, cut]), np.array([rsurf, rsurf]), solid_delete, events, broken_type, counts)
    tally = np.zeros(7)
    ks.bond_virial(x, i1, i2, fb, 1, tally)
    return f, fb[0], dict(btype=int(btype[0]), r0=r0a[0], timer=timera[0], enabled=int(en[0]),
                                 broken_type=int(broken_type[0])), counts, tally


# SPEC 3 table (k = 0.2, eps_c = 0.2, gamma = 0.1; f1 = force on the lower tag).  Tolerance 1e-15
# absolute: the values are O(0.01-0.04), so this allows about one unit in the last place.
@pytest.mark.parametrize("d,dv,r0,expected", [
    ((1.1, 0, 0), (0, 0, 0), 1.0, (-0.030000000000000013, 0, 0)),
    ((0.9, 0, 0), (0, 0, 0), 1.0, (0.03, 0, 0)),
    ((1.1, 0, 0), (0.1, 0, 0), 1.0, (-0.040000000000000015, 0, 0)),
    ((0.6, 0.8, 0), (0, 0, 0), 1.0746, (0.015746881217510927, 0.020995841623347902, 0)),
])
def test_force_table(d, dv, r0, expected):
    f, _, state, counts, _ = one_bond(d, dv, r0)
    assert state["btype"] == 1 and counts[0] == 0
    assert np.allclose(f[0], expected, rtol=0, atol=1e-15)
    assert np.array_equal(f[1], -f[0])           # Newton's third law, exactly


def test_at_the_limit_is_not_broken():
    """r = 1.2, r0 = 1: strain 0.19999999999999996 is not > 0.2; force about -4.4e-17."""
    f, _, state, counts, _ = one_bond((1.2, 0, 0))
    assert state["btype"] == 1 and counts[0] == 0
    assert abs(f[0, 0]) < 1e-16 and f[0, 0] != 0.0


def test_just_over_breaks():
    f, fb, state, counts, _ = one_bond((1.2000001, 0, 0))
    assert state["btype"] == 0 and counts[0] == 1
    assert state["broken_type"] == 1             # the type it had, for the broken-bond record
    assert not f.any() and fb == 0.0


def test_compression_breaks_too():
    _, _, state, counts, _ = one_bond((0.79, 0, 0))
    assert state["btype"] == 0 and counts[0] == 1


def test_stiffen_law_against_its_formula():
    """law stiffen: F = -2k dr - 2k dr^3 / (r0^2 eps_c^2) (the LAMMPS documentation's law)."""
    for r in (0.85, 0.97, 1.03, 1.15):
        f, fb, _, _, _ = one_bond((r, 0, 0), law=1)
        dr = r - 1.0
        expected = -2 * K * dr - 2 * K * dr ** 3 / (EC ** 2)
        assert fb == pytest.approx(expected, rel=1e-14)           # operation order differs from this line
        assert f[0, 0] == pytest.approx(expected, rel=1e-14)      # along +x, rhat = (1, 0, 0)


def test_soften_force_is_continuous_at_break_and_peaks_where_spec_says():
    """Soften law: zero at |dr| = r0 eps_c, largest magnitude 4/(3 sqrt 3) k r0 eps_c at r0 eps_c/sqrt 3."""
    r0 = 1.3
    peak = 4.0 / (3.0 * math.sqrt(3.0)) * K * r0 * EC
    dr_peak = r0 * EC / math.sqrt(3.0)
    _, fb, _, _, _ = one_bond((r0 + dr_peak, 0, 0), r0=r0)
    assert fb == pytest.approx(-peak, rel=1e-13)
    _, fb_edge, state, _, _ = one_bond((r0 * (1 + EC) * (1 - 1e-12), 0, 0), r0=r0)
    assert state["btype"] == 1 and abs(fb_edge) < 1e-11 * K


@pytest.mark.parametrize("law", [0, 1])
def test_elastic_force_is_minus_energy_gradient(law):
    """Central finite difference of E = k dr^2 -/+ k dr^4 / (2 r0^2 eps_c^2) equals the elastic force.
    Step h = 1e-6: truncation O(h^2) ~ 1e-12, round-off ~ 1e-16 / h ~ 1e-10 relative to E ~ 1e-3;
    tolerance 1e-7 relative."""
    r0, h = 1.0, 1e-6
    sign = -1.0 if law == 0 else 1.0

    def energy(r):
        dr = r - r0
        return K * dr * dr + sign * K * dr ** 4 / (2 * r0 * r0 * EC * EC)

    for r in (0.9, 0.95, 1.05, 1.12):
        _, fb, _, _, _ = one_bond((r, 0, 0), r0=r0, gamma=0.0, law=law)
        fd = -(energy(r + h) - energy(r - h)) / (2 * h)
        assert fb == pytest.approx(fd, rel=1e-7)


def test_damping_conserves_momentum_and_uses_relative_velocity():
    """With damping the pair force stays equal and opposite (momentum conserved to round-off) and is
    -gamma (rhat . dv) along rhat at zero strain."""
    d = np.array([0.3, -0.4, 1.2])
    r = np.linalg.norm(d)
    dv = np.array([0.05, 0.2, -0.1])
    f, fb, _, _, _ = one_bond(d, dv, r0=r)
    rhat = d / r
    assert fb == pytest.approx(-GAMMA * rhat.dot(dv), rel=1e-14)
    assert np.allclose(f[0] + f[1], 0.0, atol=1e-18)
    assert np.allclose(f[0], fb * rhat, rtol=1e-14, atol=0)


@pytest.mark.parametrize("dt,tform,ticks", [(0.1, 1.0, 10), (0.25, 10.0, 40), (0.005, 1.0, 200), (0.01, 0.0, 1)])
def test_timer_table(dt, tform, ticks):
    """SPEC 3: dt 0.1 / t/form 1.0 enables on tick 10, 0.25 / 10 on tick 40, 0.005 / 1 on tick 200;
    t/form 0 on the first tick."""
    timer, enabled, n = 0.0, 0, 0
    while not enabled:
        n += 1
        _, _, state, counts, _ = one_bond((1.05, 0, 0), r0=0.0, enabled=0, timer=timer, dt=dt, tform=tform)
        timer, enabled = state["timer"], state["enabled"]
        assert n <= ticks
    assert n == ticks
    assert counts[1] == 1 and state["r0"] == pytest.approx(1.05, rel=1e-15)


def test_pending_bond_applies_no_force_and_enables_with_zero_strain():
    f, fb, state, _, _ = one_bond((1.05, 0, 0), dv=(0.3, 0, 0), r0=0.0, enabled=0, timer=0.0, tform=0.5)
    assert not f.any() and fb == 0.0 and state["enabled"] == 0 and state["timer"] == pytest.approx(0.01)
    # the tick that enables applies only damping (strain 0): F = -gamma (rhat . dv)
    f, fb, state, _, _ = one_bond((1.05, 0, 0), dv=(0.3, 0, 0), r0=0.0, enabled=0, timer=0.495, tform=0.5)
    assert state["enabled"] == 1 and state["r0"] == 1.05
    assert fb == pytest.approx(-GAMMA * 0.3, rel=1e-15)


def test_pending_deletion_rules():
    """SPEC 4: r > cut deletes (strict); a fluid end with rsurface > rsurf deletes; a solid end never."""
    _, _, st, c, _ = one_bond((1.5, 0, 0), enabled=0, cut=1.5)
    assert st["btype"] == 1 and c[2] == 0
    _, _, st, c, _ = one_bond((1.5000001, 0, 0), enabled=0, cut=1.5)
    assert st["btype"] == -1 and c[2] == 1
    _, _, st, c, _ = one_bond((1.0, 0, 0), enabled=0, cut=1.5, rsurf=1.0, rsurface=(0.0, 1.2))
    assert st["btype"] == -1
    _, _, st, c, _ = one_bond((1.0, 0, 0), enabled=0, cut=1.5, rsurf=1.0, rsurface=(0.0, 1.2), phase=(0, 1))
    assert st["btype"] == 1 and st["timer"] > 0
    _, _, st, c, _ = one_bond((1.0, 0, 0), enabled=0, cut=1.5, rsurf=1.0, rsurface=(0.0, 1.0))
    assert st["btype"] == 1                      # rsurface == rsurf is still eligible


@pytest.mark.parametrize("phase", [(0, 1), (1, 0), (1, 1)])
def test_solid_pending_delete(phase):
    """solid/pending delete (LAMMPS): a pending bond with a solid end is deleted, in a timestep and at
    run set-up (tick 0), whatever its distance and whether or not its type has an oxidation fix; a
    fluid-fluid pending bond and an enabled bond with a solid end are untouched."""
    for tick in (1, 0):
        for cut, rsurf in ((1.5, 1.0), (-1.0, -1.0)):
            _, _, st, c, _ = one_bond((1.0, 0, 0), enabled=0, cut=cut, rsurf=rsurf, phase=phase, tick=tick,
                                      solid_delete=1)
            assert st["btype"] == -1 and c[2] == 1 and c[0] == 0 and st["timer"] == 0.0
    _, _, st, c, _ = one_bond((1.0, 0, 0), enabled=0, cut=1.5, rsurf=1.0, solid_delete=1)
    assert st["btype"] == 1 and st["timer"] > 0
    f, _, st, c, _ = one_bond((1.1, 0, 0), r0=1.0, phase=phase, solid_delete=1)
    assert st["btype"] == 1 and c[2] == 0 and f.any()
    # no phase information (an atom style without status): no end is solid
    x = np.array([[1.0, 0, 0], [0, 0, 0]])
    btype = np.array([1], dtype=np.int32)
    counts = np.zeros(5, dtype=np.int64)
    ks.shell_bonds(x, np.zeros((2, 3)), np.zeros((2, 3)), np.zeros(0, dtype=np.int32), np.zeros(0),
                   np.array([0]), np.array([1]), btype, np.zeros(1), np.zeros(1), np.zeros(1, dtype=np.int8),
                   np.zeros(1), 1, np.ones(2, dtype=np.int8), np.array([0.0, K]), np.array([0.0, EC]),
                   np.array([0.0, GAMMA]), 0.01, 1.0, 1, 0, np.array([-1.0, -1.0]), np.array([-1.0, -1.0]), 1,
                   np.zeros(4, dtype=np.int64), np.zeros(4, dtype=np.int32), counts)
    assert btype[0] == 1 and counts[2] == 0


def test_setup_pass_changes_no_state():
    """tick = 0 (the force evaluation at the start of a run): no timer tick, no deletion, no break."""
    _, fb, st, c, _ = one_bond((2.0, 0, 0), enabled=0, cut=1.5, tick=0)
    assert st == dict(btype=1, r0=1.0, timer=0.0, enabled=0, broken_type=0) and fb == 0.0
    f, fb, st, c, _ = one_bond((1.3, 0, 0), tick=0)
    assert st["btype"] == 1 and not f.any() and c[0] == 0


def test_coincident_atoms_are_reported_not_enabled():
    """SPEC 10: r = 0 when a bond would enable (or while enabled) is an error: no force, no enabling."""
    f, fb, st, c, _ = one_bond((0.0, 0, 0), r0=0.0, enabled=0, timer=0.0, tform=0.0)
    assert c[3] == 1 and c[4] == 0 and st["enabled"] == 0 and not f.any()
    f, fb, st, c, _ = one_bond((0.0, 0, 0), r0=1.0, ec=10.0)
    assert c[3] == 1 and not f.any() and np.isfinite(fb)
    f, fb, st, c, _ = one_bond((1e-9, 0, 0), r0=0.0, enabled=0, timer=0.0, tform=0.0)
    assert c[3] == 0 and st["enabled"] == 1 and st["r0"] == 1e-9 and np.isfinite(f).all()


def test_virial_tally():
    """The bond's virial contribution (formed by bond_virial from the applied force) is
    d (x) F d / r; it reports no energy."""
    d = np.array([1.1, 0.2, 0.0])
    f, fb, _, _, tally = one_bond(d, r0=1.0)
    r = np.linalg.norm(d)
    assert tally[0] == 0.0
    assert tally[1] == pytest.approx(d[0] * d[0] * fb / r, rel=1e-14)
    assert tally[4] == pytest.approx(d[0] * d[1] * fb / r, rel=1e-14)
