"""fix rheo integration pieces (pshell.kernels.sph.integrate.advance, one part at a time) in the
RHEO_SPEC 2.1 sequence, the parts run together against the same parts run one by one, and pair
rheo/solid (pshell.kernels.sph.pair_rheo_solid) against its formula."""

import importlib.util
import math
import os

import numpy as np
import pytest

from pshell.kernels.sph import integrate, pair_rheo_solid, pairs as sph_pairs, shift, smoothing
from sph_reference import cloud, pairs, split_lists, wp_quintic

H = 3.0
NO_SHIFT, NO_INTEGRATION, SOLID = 64, 128, 1
BLACKBOX = "/work/shared/ref/lammps/rheo/blackbox"
PARTS = ("kick", "drift", "continuity", "shift")


def advance(n, dim=2, groupbit=1, dtf=0.0, dt=0.0, rho_sum=False, check=False, kick=False, drift=False,
            continuity=False, shift=False, **arrays):
    """integrate.advance on n owned rows with the given parts; arrays not given are neutral stand-ins."""
    args = dict(x=np.zeros((n, 3)), v=np.zeros((n, 3)), f=np.zeros((n, 3)), mass=np.ones(n), rho=np.ones(n),
                drho=np.zeros(n), vshift=np.zeros((n, 3)), gradv=np.zeros((n, dim * dim)), gradr=np.zeros((n, dim)),
                status=np.zeros(n, np.int32), mask=np.ones(n, np.int64))
    args.update(arrays)
    return integrate.advance(**args, groupbit=groupbit, nlocal=n, dim=dim, dtf=dtf, dt=dt, kick=kick, drift=drift,
                             continuity=continuity, shift=shift, rho_sum=rho_sum, check=check)


def _grad(x, v, rho, mass, dim):
    """Minimal reference gradient (compute rheo/grad, plain quintic): gradv (n, dim*dim), gradr (n, dim)."""
    n = len(x)
    vol = mass / rho
    gv = np.zeros((n, dim, dim))
    gr = np.zeros((n, dim))
    for i, j in pairs(x, H):
        d = x[i] - x[j]
        r = math.sqrt(d @ d)
        dw = (d * wp_quintic(r, H, dim) / r)[:dim]
        dv = (v[i] - v[j])[:dim]
        gv[i] -= np.outer(dv, dw) * vol[j]
        gv[j] -= np.outer(dv, dw) * vol[i]      # dv_ij (-dW) with the minus of the i side
        gr[i] -= (rho[i] - rho[j]) * vol[j] * dw
        gr[j] -= (rho[i] - rho[j]) * vol[i] * dw
    return np.ascontiguousarray(gv.reshape(n, dim * dim)), gr


def _vshift(x, v, rho, mass, status, dim):
    """vshift through the kernel, all rows owned (one rank)."""
    n = len(x)
    rows, nlocal, s1, n1, s2, n2 = split_lists(x, range(n), H, H + 0.3)
    out = np.zeros((n, 3))
    tab = sph_pairs.from_lists(kernel_id=smoothing.QUINTIC, x=x, nlocal=n, start=s1, nbr=n1, start2=s2, nbr2=n2, h=H,
                           dim=dim)
    shift.vshift(pairs=tab, x=x, v=v, rho=rho, mass=mass, atype=np.ones(n, np.int32), status=status,
                 mask=np.ones(n, np.int64), groupbit=1, nlocal=n, dim=dim, shift_type=np.ones(2, np.int32),
                 vshift=out)
    return out


def _state(seed, dim=2):
    rng = np.random.default_rng(seed)
    x = cloud(4, dim, seed, jitter=0.2, spacing=0.9)
    n = len(x)
    v = np.zeros((n, 3))
    v[:, :dim] = rng.uniform(-0.05, 0.05, (n, dim))
    rho = rng.uniform(0.9, 1.1, n)
    mass = np.ones(n)
    f = np.zeros((n, 3))
    f[:, :dim] = rng.normal(0, 0.1, (n, dim))
    return x, v, rho, mass, f


def _step_pieces(x, v, rho, mass, f, vs, status, dim, dt, rho_sum=False, drho=None):
    """initial_integrate with the pshell kernels: kick, grad (reference), drift, continuity (the
    test's own; test_continuity_update checks advance's), shift."""
    n = len(x)
    mask = np.ones(n, np.int64)
    advance(n, dim=dim, v=v, f=f, mass=mass, status=status, mask=mask, dtf=0.5 * dt, kick=True)
    gv, gr = _grad(x, v, rho, mass, dim)
    advance(n, dim=dim, x=x, v=v, status=status, mask=mask, dt=dt, drift=True)
    if not rho_sum:
        divu = gv[:, 0] + gv[:, dim * dim - 1] + (gv[:, 4] if dim == 3 else 0.0)
        ok = (status & (NO_INTEGRATION | 3)) == 0
        rho[ok] += 0.5 * dt * ((0.0 if drho is None else drho[ok]) - rho[ok] * divu[ok])
    advance(n, dim=dim, x=x, v=v, rho=rho, vshift=vs, gradv=gv, gradr=gr, status=status, mask=mask, dt=dt,
            rho_sum=rho_sum, shift=True)


@pytest.mark.parametrize("dim", [2, 3])
def test_initial_integrate_sequence(dim):
    """The integ.py sequence (V += dtf F/m; grad at the half-kicked v; X += dt V; continuity;
    X += dt vs; V += dt gradv vs; rho += dt vs.gradr), written with numpy, against the kernels."""
    x, v, rho, mass, f = _state(1, dim)
    n = len(x)
    status = np.zeros(n, np.int32)
    dt = 0.1
    vs = _vshift(x, v, rho, mass, status, dim)
    assert np.abs(vs).max() > 1e-4
    X, V, R = x[:, :dim].copy(), v[:, :dim].copy(), rho.copy()
    V += 0.5 * dt * f[:, :dim] / mass[:, None]
    gv, gr = _grad(x, np.pad(V, ((0, 0), (0, 3 - dim))), R, mass, dim)
    gv = gv.reshape(n, dim, dim)
    X += dt * V
    R += 0.5 * dt * (0.0 - R * np.trace(gv, axis1=1, axis2=2))
    X += dt * vs[:, :dim]
    V += dt * np.einsum("iab,ib->ia", gv, vs[:, :dim])
    R += dt * np.einsum("ia,ia->i", vs[:, :dim], gr)
    _step_pieces(x, v, rho, mass, f, vs, status, dim, dt)
    # einsum sums the dim terms before adding to v, the kernel adds them one by one (as fix_rheo.cpp):
    # round-off of O(1e-17) on values of O(1)
    np.testing.assert_allclose(x[:, :dim], X, rtol=0, atol=1e-15)
    np.testing.assert_allclose(v[:, :dim], V, rtol=0, atol=1e-15)
    np.testing.assert_allclose(rho, R, rtol=0, atol=1e-15)
    assert (x[:, dim:] == 0).all() and (v[:, dim:] == 0).all()


def test_2d_kick_and_drift_leave_z_alone():
    """In 2D the kick and the drift act on x and y only, as fix_rheo.cpp's loops a < dim: a row with
    v_z and f_z != 0 keeps x_z, v_z (f_z is not applied); x and y move by the plain formulas; in 3D
    z moves too."""
    for dim in (2, 3):
        x, v, rho, mass, f = _state(6, 2)
        n = len(x)
        x[:, 2] = 0.25
        v[:, 2] = 0.5
        f[:, 2] = -0.75
        x0, v0 = x.copy(), v.copy()
        advance(n, dim=dim, x=x, v=v, f=f, mass=mass, dtf=0.05, dt=0.1, kick=True, drift=True)
        moved = 3 if dim == 3 else 2
        np.testing.assert_array_equal(v[:, :moved], v0[:, :moved] + 0.05 * f[:, :moved])
        np.testing.assert_array_equal(x[:, :moved], x0[:, :moved] + 0.1 * v[:, :moved])
        if dim == 2:
            assert (x[:, 2] == 0.25).all() and (v[:, 2] == 0.5).all()


def test_status_bits():
    """NO_INTEGRATION: no kick, no drift (P8), no shift of its x/v/rho beyond that; NO_SHIFT: kicked and
    drifted, not shifted; SOLID: kicked and drifted, not shifted; outside the group: untouched;
    rho/sum: the shift leaves rho alone."""
    x, v, rho, mass, f = _state(2)
    n = len(x)
    vs = np.random.default_rng(3).normal(0, 0.01, (n, 3))
    vs[:, 2] = 0
    gv = np.random.default_rng(4).normal(0, 0.1, (n, 4))
    gr = np.random.default_rng(5).normal(0, 0.1, (n, 2))
    status = np.zeros(n, np.int32)
    status[0], status[1], status[2] = NO_INTEGRATION, NO_SHIFT, SOLID
    status[3] = NO_SHIFT | NO_INTEGRATION
    mask = np.ones(n, np.int64)
    mask[4] = 2
    dt = 0.1
    x0, v0, r0 = x.copy(), v.copy(), rho.copy()
    advance(n, v=v, f=f, mass=mass, status=status, mask=mask, dtf=0.05, kick=True)
    kicked = v.copy()
    advance(n, x=x, v=v, status=status, mask=mask, dt=dt, drift=True)
    drifted = x.copy()
    advance(n, x=x, v=v, rho=rho, vshift=vs, gradv=gv, gradr=gr, status=status, mask=mask, dt=dt, shift=True)
    for i in (0, 3, 4):
        assert np.array_equal(kicked[i], v0[i]) and np.array_equal(drifted[i], x0[i])
    for i in (1, 2, 5):
        np.testing.assert_allclose(kicked[i], v0[i] + 0.05 * f[i], rtol=1e-15)  # one multiply-add
        np.testing.assert_allclose(drifted[i], x0[i] + dt * kicked[i], rtol=1e-15)
    for i in (1, 2, 3, 4):
        assert np.array_equal(x[i], drifted[i]) and np.array_equal(v[i], kicked[i]) and rho[i] == r0[i]
    assert not np.array_equal(x[0], x0[0]) and rho[0] != r0[0]   # NO_INTEGRATION alone still shifts
    np.testing.assert_allclose(x[5], drifted[5] + dt * vs[5], rtol=1e-15)
    np.testing.assert_allclose(rho[5], r0[5] + dt * (vs[5, :2] @ gr[5]), rtol=1e-15)
    rho2 = r0.copy()
    advance(n, x=x.copy(), v=v.copy(), rho=rho2, vshift=vs, gradv=gv, gradr=gr, status=status, mask=mask, dt=dt,
            rho_sum=True, shift=True)
    assert np.array_equal(rho2, r0)


def test_continuity_update_skips_solid_and_no_integration():
    n, dim = 6, 2
    rho = np.linspace(0.95, 1.05, n)
    drho = np.linspace(-0.1, 0.1, n)
    gradv = np.random.default_rng(4).normal(size=(n, 4))
    status = np.array([0, 1, 2, 128, 4 | 16, 0], np.int32)      # fluid, solid, phase bit 2, NO_INTEGRATION, surface
    mask = np.array([1, 1, 1, 1, 1, 2], np.int64)                # the last atom is outside the group
    got = rho.copy()
    advance(n, rho=got, drho=drho, gradv=gradv, status=status, mask=mask, dtf=0.05, continuity=True)
    want = rho.copy()
    for i in (0, 4):
        want[i] += 0.05 * (drho[i] - rho[i] * (gradv[i, 0] + gradv[i, 3]))
    assert np.array_equal(got, want)


def _mixed_state(dim, seed=7, n=40):
    """Random rows with every combination of the status bits the parts test, and some outside the group."""
    rng = np.random.default_rng(seed)
    st = dict(x=rng.normal(size=(n, 3)), v=rng.normal(size=(n, 3)), f=rng.normal(size=(n, 3)),
              mass=rng.uniform(0.5, 2.0, n), rho=rng.uniform(0.9, 1.1, n), drho=rng.normal(size=n),
              vshift=rng.normal(size=(n, 3)), gradv=rng.normal(size=(n, dim * dim)), gradr=rng.normal(size=(n, dim)),
              status=rng.choice(np.array([0, 1, 2, NO_SHIFT, NO_INTEGRATION, NO_SHIFT | NO_INTEGRATION, 1 | NO_SHIFT],
                                         np.int32), n),
              mask=rng.choice(np.array([1, 3, 2], np.int64), n))
    return st


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("rho_sum", [False, True])
@pytest.mark.parametrize("parts", [PARTS, ("drift", "continuity", "shift"), ("kick", "continuity"),
                                   ("kick", "shift")])
def test_parts_together_give_the_bits_of_parts_one_by_one(dim, rho_sum, parts):
    """One row pass with several parts on is bitwise the same parts as consecutive calls, in the order
    kick, drift, continuity, shift (LAMMPS's loops): each part reads and writes only its own row."""
    ref = _mixed_state(dim)
    n = len(ref["rho"])
    got = {k: a.copy() for k, a in ref.items()}
    for part in PARTS:
        if part in parts:
            advance(n, dim=dim, dtf=0.05, dt=0.1, rho_sum=rho_sum, **{part: True}, **ref)
    advance(n, dim=dim, dtf=0.05, dt=0.1, rho_sum=rho_sum, **{part: True for part in parts}, **got)
    for k in ("x", "v", "rho"):
        assert np.array_equal(got[k], ref[k]), k
    fresh = _mixed_state(dim)
    for part in parts:                              # every part did change its field
        field = {"kick": "v", "drift": "x", "continuity": "rho", "shift": "x"}[part]
        assert not np.array_equal(ref[field], fresh[field]), part


def test_density_check_returns_the_first_row_not_positive():
    """check=True: the first owned row (whatever its group) whose rho is zero, negative or NaN after
    the parts; rows past nlocal are not looked at."""
    n = 8
    rho = np.ones(n)
    assert advance(n, rho=rho.copy(), check=True) == -1
    assert advance(n, rho=rho.copy(), check=False) == -1
    for bad, value in ((5, 0.0), (2, -1e-300), (3, np.nan)):
        r = rho.copy()
        r[bad] = value
        r[6] = -1.0
        mask = np.full(n, 2, np.int64)                  # no row in the group: the check still sees them
        assert advance(n, rho=r, mask=mask, check=True) == bad
    r = rho.copy()
    r[7] = -1.0
    assert advance(7, rho=r, check=True) == -1
    # continuity drives row 1 negative in the same pass: the check sees the updated value
    r = rho.copy()
    assert advance(n, rho=r, drho=np.full(n, -30.0) * (np.arange(n) == 1), dtf=0.05, continuity=True,
                   check=True) == 1


def _load_blackbox():
    if not os.path.isfile(os.path.join(BLACKBOX, "integ.py")):
        pytest.skip("the black-box oracle is not on this machine")
    import sys
    sys.path.insert(0, BLACKBOX)
    try:
        spec = importlib.util.spec_from_file_location("bb_integ", os.path.join(BLACKBOX, "integ.py"))
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
    finally:
        sys.path.remove(BLACKBOX)
    return mod


def test_three_steps_against_blackbox_run():
    """integ.run (the oracle that matches LAMMPS to 5e-16 over 3 steps) against the pshell pieces, with
    the oracle's pair forces and gradients and pshell's vshift, kicks, drift and shift."""
    bb = _load_blackbox()
    rng = np.random.default_rng(5)
    X = np.array([[a * 0.9 + rng.uniform(-0.2, 0.2), b * 0.9 + rng.uniform(-0.2, 0.2)]
                  for a in range(4) for b in range(4)])
    n = len(X)
    V = rng.uniform(-0.05, 0.05, (n, 2))
    rho = rng.uniform(0.9, 1.1, n)
    mass = np.ones(n)
    dt, eta, steps = 0.1, 0.1, 3
    Xr, Vr, rr, _ = bb.run(X, V, rho, mass, H, eta, dt, steps, av=0.7, rhodamp=0.3, shift=True)
    x = np.zeros((n, 3))
    v = np.zeros((n, 3))
    x[:, :2], v[:, :2], r = X, V, rho.copy()
    status = np.zeros(n, np.int32)
    mask = np.ones(n, np.int64)

    def forces():
        gv, gr = bb.grad(x[:, :2], v[:, :2], r, mass, H)
        F, drho = bb.pair(x[:, :2], v[:, :2], r, mass, H, eta, gv, gr, av=0.7, rhodamp=0.3)
        f = np.zeros((n, 3))
        f[:, :2] = F
        return f, drho, gv

    vs = _vshift(x, v, r, mass, status, 2)
    f, drho, _ = forces()
    for _ in range(steps):
        advance(n, v=v, f=f, mass=mass, status=status, mask=mask, dtf=0.5 * dt, kick=True)
        g1v, g1r = bb.grad(x[:, :2], v[:, :2], r, mass, H)
        advance(n, x=x, v=v, status=status, mask=mask, dt=dt, drift=True)
        r += 0.5 * dt * (drho - r * np.trace(g1v, axis1=1, axis2=2))
        advance(n, x=x, v=v, rho=r, vshift=vs, gradv=np.ascontiguousarray(g1v.reshape(n, 4)),
                gradr=np.ascontiguousarray(g1r), status=status, mask=mask, dt=dt, shift=True)
        vs = _vshift(x, v, r, mass, status, 2)
        f, drho, gv = forces()
        advance(n, v=v, f=f, mass=mass, status=status, mask=mask, dtf=0.5 * dt, kick=True)
        r += 0.5 * dt * (drho - r * np.trace(gv, axis1=1, axis2=2))
    # 3 steps of the same arithmetic in a different summation order (einsum vs term by term, the
    # kernel's pair order): round-off, the size run_all.py reports between the oracle and LAMMPS
    np.testing.assert_allclose(x[:, :2], Xr, rtol=0, atol=2e-15)
    np.testing.assert_allclose(v[:, :2], Vr, rtol=0, atol=2e-15)
    np.testing.assert_allclose(r, rr, rtol=0, atol=2e-15)


# ---------------------------------------------------------------- pair rheo/solid

def _fpair_formula(rsq, dxdv, k, cut, gamma, factor):
    r = math.sqrt(rsq)
    return (k * (cut - r) - gamma * dxdv * (1 - (rsq / cut ** 2) ** 4) / r) * factor / r


def test_rheo_solid_mixing():
    k, cutsq, cut, gamma = pair_rheo_solid.tables({(1, 1): (2.0, 1.0, 0.5), (2, 2): (8.0, 1.5, 2.0),
                                                   (1, 3): (3.0, 0.7, 0.1), (3, 3): (1.0, 1.0, 1.0)}, 3)
    t = lambda i, j: i * 4 + j
    assert (k[t(1, 2)], cut[t(1, 2)], gamma[t(1, 2)]) == (4.0, 1.25, 1.0) == (k[t(2, 1)], cut[t(2, 1)],
                                                                              gamma[t(2, 1)])
    assert (k[t(3, 1)], cut[t(3, 1)], gamma[t(3, 1)]) == (3.0, 0.7, 0.1)   # explicit pair, not mixed
    assert cutsq[t(1, 2)] == 1.25 ** 2
    with pytest.raises(KeyError):
        pair_rheo_solid.tables({(1, 1): (1.0, 1.0, 1.0)}, 2)


@pytest.mark.parametrize("dim", [2, 3])
def test_rheo_solid_force_and_single(dim):
    rng = np.random.default_rng(60 + dim)
    x = cloud(5 if dim == 2 else 3, dim, 9, jitter=0.3, spacing=0.8)
    n = len(x)
    v = rng.normal(0, 0.2, (n, 3))
    if dim == 2:
        v[:, 2] = 0
    atype = rng.integers(1, 3, n).astype(np.int32)
    status = np.where(rng.random(n) < 0.75, SOLID, 0).astype(np.int32)
    status[::5] |= 16   # surface bits must not matter
    coeffs = {(1, 1): (1.5, 1.0, 0.4), (2, 2): (0.6, 1.2, 1.1)}
    k, cutsq, cut, gamma = pair_rheo_solid.tables(coeffs, 2)
    nt = 3
    # special lj weights per global pair: a few bonded pairs with weight 0 and one with 0.5
    weight = {}
    for i, j in pairs(x, 1.2):
        u = rng.random()
        weight[(i, j)] = 0.0 if u < 0.15 else (0.5 if u < 0.25 else 1.0)
    ref = np.zeros((n, 3))
    npairs = 0
    for (i, j), wgt in weight.items():
        if not (status[i] & 1 and status[j] & 1) or wgt == 0:
            continue
        d = x[i] - x[j]
        rsq = d @ d
        t = atype[i] * nt + atype[j]
        if rsq >= cutsq[t]:
            continue
        fp = _fpair_formula(rsq, d @ (v[i] - v[j]), k[t], cut[t], gamma[t], wgt)
        ref[i] += d * fp
        ref[j] -= d * fp
        npairs += 1
        e, fs = pair_rheo_solid.single(rsq=rsq, dxdv=d @ (v[i] - v[j]), itype=atype[i], jtype=atype[j],
                                       factor_lj=wgt, ntypes=2, k=k, cutsq=cutsq, cut=cut, gamma=gamma)
        assert e == 0.0 and fs == pytest.approx(fp, rel=1e-14, abs=1e-15)   # P6: single() is compute()
    assert npairs > 5
    owned = np.sort(rng.choice(n, n // 2, replace=False))
    rows, nlocal, s1, n1, s2, n2 = split_lists(x, owned, 1.2, 1.5)

    def w_of(start, nbr):
        out = np.ones(len(nbr))
        for i in range(nlocal):
            for kk in range(start[i], start[i + 1]):
                a, b = sorted((rows[i], rows[nbr[kk]]))
                out[kk] = weight.get((a, b), 1.0)
        return out

    f = np.zeros((n, 3))
    vir = np.zeros(6)
    pair_rheo_solid.compute(x=np.ascontiguousarray(x[rows]), v=np.ascontiguousarray(v[rows]),
                            atype=atype[rows].copy(), status=status[rows].copy(), nlocal=nlocal, start=s1, nbr=n1,
                            start2=s2, nbr2=n2, special_lj=w_of(s1, n1), special_lj2=w_of(s2, n2), ntypes=2,
                            k=k, cutsq=cutsq, cut=cut, gamma=gamma, f=f, virial=vir)
    # O(1) forces, a handful of pairs per atom summed in another order: round-off
    np.testing.assert_allclose(f[:nlocal], ref[rows[:nlocal]], rtol=0, atol=1e-14)
    assert np.abs(ref[rows[:nlocal]]).max() > 0.05
    # only the entries within the largest sigma (1.2) plus a skin: the same terms in the same order, so
    # the same bits, from fewer entries; each selected entry is one of the list's within that reach
    xr = np.ascontiguousarray(x[rows])
    a = pair_rheo_solid.near_entries(x=xr, nlocal=nlocal, start=s1, nbr=n1, reach=1.3)
    b = pair_rheo_solid.near_entries(x=xr, nlocal=nlocal, start=s2, nbr=n2, reach=1.3)
    for (st, idx), (s0, nb) in ((a, (s1, n1)), (b, (s2, n2))):
        want = [kk for i in range(nlocal) for kk in range(s0[i], s0[i + 1])
                if np.sum((xr[i] - xr[nb[kk]]) ** 2) < 1.3 ** 2]
        assert list(idx[:st[nlocal]]) == want and 0 < len(want) < s0[nlocal]
    f_near, vir_near = np.zeros((n, 3)), np.zeros(6)
    pair_rheo_solid.compute(x=xr, v=np.ascontiguousarray(v[rows]), atype=atype[rows].copy(),
                            status=status[rows].copy(), nlocal=nlocal, start=s1, nbr=n1, start2=s2, nbr2=n2,
                            special_lj=w_of(s1, n1), special_lj2=w_of(s2, n2), ntypes=2, k=k, cutsq=cutsq, cut=cut,
                            gamma=gamma, f=f_near, virial=vir_near, near=(a[0], a[1], b[0], b[1]))
    assert np.array_equal(f_near, f) and np.array_equal(vir_near, vir)
    with pytest.raises(TypeError):
        pair_rheo_solid.single(rsq=1.0)
