"""The velocity-Verlet kernels of ``fix nve``: the group-``all`` forms (flat rows, vectorised) give the
same bits as the masked loop, and both follow LAMMPS's ``fix nve`` arithmetic written out here."""

import numpy as np

from pshell.kernels import integrate as kint


def _state(n, seed):
    rng = np.random.default_rng(seed)
    extra = 7                                   # rows past n (ghosts) must not be touched
    x = rng.uniform(-5, 5, (n + extra, 3))
    v = rng.normal(0, 1, (n + extra, 3))
    f = rng.normal(0, 3, (n + extra, 3))
    mass = rng.uniform(0.5, 2.0, n + extra)
    return x, v, f, mass


def test_initial_integrate_all_is_the_masked_loop_and_fix_nve():
    """Bitwise: the same IEEE operations per element in the same order, so no tolerance."""
    n, dtf, dtv = 1003, 0.5 * 0.005, 0.005      # odd n: the vector loop's remainder rows too
    x, v, f, mass = _state(n, 1)
    xa, va = x.copy(), v.copy()
    kint.initial_integrate_all(xa, va, f, mass, n, dtf, dtv)
    xm, vm = x.copy(), v.copy()
    kint.initial_integrate(xm, vm, f, mass, np.ones(n + 7, dtype=np.int64), 1, n, dtf, dtv)
    assert np.array_equal(xa, xm) and np.array_equal(va, vm)
    dtfm = dtf / mass[:n, None]                 # LAMMPS: dtfm = dtf / mass; v += dtfm f; x += dtv v
    want_v = v[:n] + dtfm * f[:n]
    want_x = x[:n] + dtv * want_v
    assert np.array_equal(va[:n], want_v) and np.array_equal(xa[:n], want_x)
    assert np.array_equal(xa[n:], x[n:]) and np.array_equal(va[n:], v[n:])


def test_final_integrate_all_is_the_masked_loop_and_fix_nve():
    n, dtf = 517, 0.5 * 0.01
    _, v, f, mass = _state(n, 2)
    va = v.copy()
    kint.final_integrate_all(va, f, mass, n, dtf)
    vm = v.copy()
    kint.final_integrate(vm, f, mass, np.ones(n + 7, dtype=np.int64), 1, n, dtf)
    assert np.array_equal(va, vm)
    assert np.array_equal(va[:n], v[:n] + (dtf / mass[:n, None]) * f[:n])
    assert np.array_equal(va[n:], v[n:])


def test_masked_loop_leaves_other_groups_alone():
    n, dtf, dtv = 50, 0.01, 0.02
    x, v, f, mass = _state(n, 3)
    mask = np.ones(n + 7, dtype=np.int64)
    mask[::3] |= 2                              # group bit 2 on every third row
    xm, vm = x.copy(), v.copy()
    kint.initial_integrate(xm, vm, f, mass, mask, 2, n, dtf, dtv)
    moved = (mask[:n] & 2) != 0
    assert np.array_equal(xm[:n][~moved], x[:n][~moved]) and not np.array_equal(xm[:n][moved], x[:n][moved])
