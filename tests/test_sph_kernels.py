"""SPH kernels of the RHEO fluid: RK corrections, gradients, density (pshell/kernels/sph/{rk,gradients,density}.py).

References: the independent Python formulas of tests/sph_kernel_reference.py (RHEO_SPEC 3.2-3.4), analytic
consistency (RK1 linear, RK2 quadratic fields), finite differences, and reference LAPACK as LAMMPS
bundles it (loaded from the LAMMPS wheel when present).
"""

import ctypes
import math
import os

import numpy as np
import pytest

import sph_kernel_reference as ref
from pshell.kernels import neighbor as kneigh
from pshell.kernels.sph import density, gradients, pairs, rk, smoothing as S, thermal
from pshell.kernels.surface import coordination

KID = {ref.QUINTIC: S.QUINTIC, ref.RK0: S.RK0, ref.RK1: S.RK1, ref.RK2: S.RK2, ref.WENDLAND: S.WENDLAND_C4}
H = 3.0


def setup_cloud(dim, kern, zmin=0, seed=1, n_side=None, jitter=0.25):
    n_side = n_side or (5 if dim == 2 else 4)
    x = ref.cloud(dim, n_side, 0.9, jitter, seed)
    n = len(x)
    rng = np.random.default_rng(seed + 100)
    v = np.zeros((n, 3))
    v[:, :dim] = rng.uniform(-0.05, 0.05, (n, dim))
    rho = rng.uniform(0.9, 1.1, n)
    mass = rng.uniform(0.8, 1.2, n)
    lists = ref.all_owned_lists(n)
    corr = rk.KernelCorrections.allocate(KID[kern], n, dim)
    if kern in (ref.RK0, ref.RK1, ref.RK2):
        coord = np.zeros(n, np.int32)
        coordination(x, n, n, *lists, H, coord)
        nfail = rk.rk_coefficients(pairs=plain_table(KID[kern], x, lists, dim), x=x, rho=rho, mass=mass, nlocal=n,
                                   dim=dim, zmin=zmin, coord=coord, cmat=corr.cmat, c0=corr.c0,
                                   corrected=corr.corrected)
        assert nfail == 0
    return x, v, rho, mass, lists, corr


def lists_kw(lists):
    return dict(start=lists[0], nbr=lists[1], start2=lists[2], nbr2=lists[3])


def plain_table(kernel_id, x, lists, dim, nlocal=None):
    """The pair table without corrections (what rho/sum and the RK moments read)."""
    return pairs.from_lists(kernel_id=kernel_id, x=x, nlocal=len(x) if nlocal is None else nlocal, h=H, dim=dim,
                            **lists_kw(lists))


def table(x, lists, corr, dim, nlocal=None):
    """The pair table of rows [0, nlocal) from the lists and corrections (what fix rheo's pre_force
    fills and every pair pass reads)."""
    return pairs.from_lists(kernel_id=corr.kernel_id, x=x, nlocal=len(x) if nlocal is None else nlocal, h=H, dim=dim,
                            corrections=corr, **lists_kw(lists))


# ---------------------------------------------------------------- Cholesky (dpotrf/dpotri)

def _lammps_lapack():
    lib = "/work/lmp/lib/python3.11/site-packages/lammps/liblammps.so.0"
    if not os.path.exists(lib):
        return None
    try:
        ctypes.CDLL("/work/lmp/lib/libmpi.so.12", mode=ctypes.RTLD_GLOBAL)
        return ctypes.CDLL(lib)
    except OSError:
        return None


def test_cholesky_inverse_matches_numpy():
    rng = np.random.default_rng(3)
    for n in range(1, 11):
        A = rng.normal(size=(n, n))
        M = A @ A.T + n * np.eye(n)
        a = np.triu(M).copy()
        assert rk.potrf_upper(a, n) == 0 and rk.potri_upper(a, n) == 0
        inv = np.triu(a) + np.triu(a, 1).T
        # well conditioned (cond < 100): two inverses agree to a few hundred ulp of the entries
        np.testing.assert_allclose(inv, np.linalg.inv(M), rtol=0, atol=1e-13 * np.abs(np.linalg.inv(M)).max())


def test_cholesky_reports_non_positive_definite():
    a = np.array([[1.0, 2.0], [0.0, 1.0]])            # [[1,2],[2,1]] has eigenvalue -1
    assert rk.potrf_upper(a, 2) == 2                   # LAPACK info: the minor of order 2 fails
    a = np.array([[float("nan")]])
    assert rk.potrf_upper(a, 1) == 1


def test_cholesky_bit_identical_to_lammps_lapack():
    lib = _lammps_lapack()
    if lib is None:
        pytest.skip("LAMMPS wheel library not present")
    rng = np.random.default_rng(1)
    up = ctypes.c_char(b"U")
    for _ in range(200):
        n = int(rng.integers(1, 11))
        A = rng.normal(size=(n, n))
        M = A @ A.T + 0.1 * np.eye(n)
        f = np.asfortranarray(M.copy())
        nn, info = ctypes.c_int(n), ctypes.c_int(0)
        lib.dpotrf_(ctypes.byref(up), ctypes.byref(nn), f.ctypes.data_as(ctypes.c_void_p), ctypes.byref(nn),
                    ctypes.byref(info))
        lib.dpotri_(ctypes.byref(up), ctypes.byref(nn), f.ctypes.data_as(ctypes.c_void_p), ctypes.byref(nn),
                    ctypes.byref(info))
        a = np.triu(M).copy()
        rk.potrf_upper(a, n)
        rk.potri_upper(a, n)
        # ulp parity is the point: same operations in the same order
        assert np.array_equal(np.triu(a), np.triu(np.asarray(f)))


# ---------------------------------------------------------------- RK coefficients

@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("kern", [ref.RK0, ref.RK1, ref.RK2])
def test_rk_coefficients_match_reference(dim, kern):
    x, v, rho, mass, lists, corr = setup_cloud(dim, kern, zmin=4)
    C, C0, ok, _ = ref.corrections(kern, x, mass / rho, H, dim, 4)
    assert np.array_equal(corr.corrected.astype(bool), ok) and ok.all()
    if kern == ref.RK0:
        # one division of the same sum in a different order
        np.testing.assert_allclose(corr.c0, C0, rtol=1e-14)
    else:
        # numpy's LU inverse against Cholesky: both backward stable, differ by ~cond(M) eps relative to
        # the largest coefficient; cond(M) <= ~1e4 for these clouds (RK2 in 3D the worst)
        scale = np.abs(C).max()
        assert np.abs(corr.cmat - C).max() <= 1e-12 * scale


def test_rk_uncorrected_below_zmin_and_counts_failures():
    x, v, rho, mass, lists, corr = setup_cloud(2, ref.RK1, zmin=0)
    n = len(x)
    coord = np.zeros(n, np.int32)
    coordination(x, n, n, *lists, H, coord)
    zmin = int(np.median(coord))
    nfail = rk.rk_coefficients(pairs=plain_table(S.RK1, x, lists, 2), x=x, rho=rho, mass=mass, nlocal=n, dim=2,
                               zmin=zmin, coord=coord, cmat=corr.cmat, c0=corr.c0, corrected=corr.corrected)
    assert nfail == 0
    assert np.array_equal(corr.corrected == 1, coord >= zmin)
    # two atoms on a line: M is singular in 2D (no spread in y), so the factorisation fails
    xl = np.zeros((3, 3))
    xl[:, 0] = [0.0, 0.5, 1.0]
    one = np.ones(3)
    c = rk.KernelCorrections.allocate(S.RK1, 3, 2)
    lst = ref.all_owned_lists(3)
    nfail = rk.rk_coefficients(pairs=plain_table(S.RK1, xl, lst, 2), x=xl, rho=one, mass=one, nlocal=3, dim=2,
                               zmin=0, coord=np.full(3, 2, np.int32), cmat=c.cmat, c0=c.c0, corrected=c.corrected)
    assert nfail == 3 and not c.corrected.any()


def _field_gradient(dim, kern, f, gradf, seed=2):
    """Max error (relative to max(|grad f|, 1)) of the SPH gradient of f, taken as fix rheo/thermal's
    energy gradient (the kernel gradients every pass shares), against gradf."""
    x, v, rho, mass, lists, corr = setup_cloud(dim, kern, zmin=0, seed=seed)
    n = len(x)
    vals = np.array([f(p) for p in x])
    ge = np.zeros((n, dim))
    thermal.energy_gradient(pairs=table(x, lists, corr, dim), x=x, esph=vals, rho=rho, mass=mass, nlocal=n, dim=dim,
                            need=np.ones(n, np.uint8), grade=ge)
    exact = np.array([gradf(p) for p in x])[:, :dim]
    return np.abs(ge - exact).max() / max(np.abs(exact).max(), 1.0)


@pytest.mark.parametrize("dim", [2, 3])
def test_rk1_reproduces_constant_and_linear_fields(dim):
    g = np.array([0.7, -1.3, 0.4])
    # constant: differences vanish identically
    assert _field_gradient(dim, ref.RK1, lambda p: 2.5, lambda p: np.zeros(3)) == 0.0
    # linear: M^-1 M = I up to round-off (cond(M) ~ 1e2 .. 1e3)
    assert _field_gradient(dim, ref.RK1, lambda p: 2.5 + g @ p, lambda p: g) < 1e-12
    # quintic alone does not: the same cloud shows an O(1) error, so the test can fail
    assert _field_gradient(dim, ref.QUINTIC, lambda p: 2.5 + g @ p, lambda p: g) > 1e-2


@pytest.mark.parametrize("dim", [2, 3])
def test_rk2_reproduces_quadratic_fields(dim):
    g = np.array([0.7, -1.3, 0.4])
    Q = np.array([[0.3, 0.2, -0.1], [0.2, -0.5, 0.15], [-0.1, 0.15, 0.25]])

    def f(p):
        return 1.0 + g @ p + 0.5 * p @ Q @ p

    def gradf(p):
        return g + Q @ p
    # quadratic terms are in the RK2 basis: exact to round-off (cond(M) up to ~1e4 in 3D)
    assert _field_gradient(dim, ref.RK2, f, gradf) < 1e-11
    # RK1 is only linear: an O(h) error on the same field, so the check can fail
    assert _field_gradient(dim, ref.RK1, f, gradf) > 1e-3


def test_rk0_is_a_partition_of_unity():
    x, v, rho, mass, lists, corr = setup_cloud(2, ref.RK0)
    vol = mass / rho
    pre_w = S.prefactors(S.QUINTIC, H, 2)[0]
    for i in range(len(x)):
        s = sum(corr.c0[i] * S.w_quintic(math.sqrt(((x[i] - x[j]) ** 2).sum()), H, pre_w) * vol[j]
                for j in range(len(x)) if j != i and ((x[i] - x[j]) ** 2).sum() < H * H)
        assert abs(s - 1.0) < 1e-14          # the same sum divided by itself, reordered


# ---------------------------------------------------------------- smoothing functions

@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("kid", [S.QUINTIC, S.WENDLAND_C4])
def test_kernel_normalisation_on_fine_lattice(dim, kid):
    h = 3.0
    dx = h / 12.0
    pre_w = S.prefactors(kid, h, dim)[0]
    m = int(h / dx) + 1
    ax = np.arange(-m, m + 1) * dx
    pts = np.array(np.meshgrid(*([ax] * dim), indexing="ij")).reshape(dim, -1).T
    r = np.sqrt((pts ** 2).sum(axis=1))
    s = sum(S.w_of(kid, float(rr), h, pre_w) for rr in r) * dx ** dim
    # a lattice sum of a smooth compact kernel converges fast; 12 points per h is well below 1e-4
    assert abs(s - 1.0) < 1e-4


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("kid", [S.QUINTIC, S.WENDLAND_C4])
def test_wp_against_finite_differences(dim, kid):
    h = 2.2
    pre_w, pre_wp = S.prefactors(kid, h, dim)
    eps = 1e-6
    for r in np.linspace(0.05, 0.98 * h, 37):
        fd = (S.w_of(kid, r + eps, h, pre_w) - S.w_of(kid, r - eps, h, pre_w)) / (2 * eps)
        wp = S.wp_of(kid, r, h, pre_wp)
        # central difference: O(eps^2) truncation (the quintic's third derivative jumps at s = 1, 2,
        # not on this grid) plus ~1e-16/eps cancellation
        assert abs(fd - wp) <= 1e-8 * max(abs(wp), pre_wp)


def _quintic_branched(r, h, pre_w, pre_wp):
    """LAMMPS's calc_w_quintic / calc_dw_quintic as written there: terms 3, 2, 1 added under
    branches, then scaled (plain Python floats are IEEE doubles: the same roundings)."""
    s = r * 3.0 * (1.0 / h)
    w = wp = 0.0
    if s <= 3.0:
        t = 3.0 - s
        t2 = t * t
        w = t2 * t2 * t
        wp = -5.0 * t2 * t2
    if s <= 2.0:
        t = 2.0 - s
        t2 = t * t
        w -= 6.0 * t2 * t2 * t
        wp += 30.0 * t2 * t2
    if s <= 1.0:
        t = 1.0 - s
        t2 = t * t
        w += 15.0 * t2 * t2 * t
        wp -= 75.0 * t2 * t2
    return w * pre_w, wp * pre_wp


@pytest.mark.parametrize("h", [3.0, 2.2, 1.0 / 3.0])
def test_quintic_selects_give_lammps_branches_bit_for_bit(h):
    """The selected (branch-free) quintic terms of pshell give the branched values to the last bit,
    the sign of zero included: at and next to the term edges s = 1, 2, 3, beyond h, at 0 and NaN."""
    pre_w, pre_wp = S.prefactors(S.QUINTIC, h, 3)
    rs = list(np.linspace(0.0, 1.1 * h, 2001))
    for edge in (1.0, 2.0, 3.0):
        r = edge * h / 3.0
        rs += [r, np.nextafter(r, 0.0), np.nextafter(r, 2 * h), np.nextafter(np.nextafter(r, 2 * h), 2 * h)]
    rs += [float("nan"), 5e-324]
    for r in rs:
        w, wp = S.w_quintic(float(r), h, pre_w), S.wp_quintic(float(r), h, pre_wp)
        rw, rwp = _quintic_branched(float(r), h, pre_w, pre_wp)
        for got, want in ((w, rw), (wp, rwp)):
            assert (got == want and math.copysign(1.0, got) == math.copysign(1.0, want)) or \
                (math.isnan(got) and math.isnan(want)), (r, got, want)


# ---------------------------------------------------------------- gradients and density

@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("kern", [ref.QUINTIC, ref.WENDLAND, ref.RK0, ref.RK1, ref.RK2])
def test_gradients_match_reference(dim, kern):
    x, v, rho, mass, lists, corr = setup_cloud(dim, kern, zmin=4)
    n = len(x)
    e = np.random.default_rng(7).uniform(2, 4, n)
    C, C0, ok, _ = ref.corrections(kern, x, mass / rho, H, dim, 4)
    if kern in (ref.RK1, ref.RK2):
        C = corr.cmat          # same coefficients, so the comparison isolates the gradient sums
    gv_r, gr_r, ge_r = ref.grad(kern, x, v, rho, mass, H, dim, C, C0, ok, field_e=e)
    gv = np.zeros((n, dim * dim))
    gr = np.zeros((n, dim))
    ge = np.zeros((n, dim))
    tab = table(x, lists, corr, dim)
    gradients.gradients(pairs=tab, x=x, v=v, rho=rho, mass=mass, nlocal=n, dim=dim, gradv=gv, gradr=gr)
    thermal.energy_gradient(pairs=tab, x=x, esph=e, rho=rho, mass=mass, nlocal=n, dim=dim,
                            need=np.ones(n, np.uint8), grade=ge)
    # same pair order and formulas: differences are the reference's re-association, a few ulp of the
    # largest term
    for got, want in ((gv, gv_r), (gr, gr_r), (ge, ge_r)):
        assert np.abs(got - want).max() <= 1e-14 * np.abs(want).max()


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("kern", [ref.QUINTIC, ref.RK1])
def test_gradients_of_needed_rows_only_are_those_of_all_rows(dim, kern):
    """The early gradients complete only the fluid rows of the group (fix rheo's continuity and
    shifting read nothing else before pre_force recomputes all rows): those rows must be bit for bit
    the rows of the full pass, whichever of their partners are needed."""
    x, v, rho, mass, lists, corr = setup_cloud(dim, kern, zmin=4)
    n = len(x)
    status = np.where(np.random.default_rng(11).random(n) < 0.6, 1, 0).astype(np.int32)    # 60% solid
    status[::7] |= 16                          # surface bits do not matter
    mask = np.ones(n, np.int64)
    mask[::5] = 2                              # outside the group
    need = np.zeros(n, np.uint8)
    gradients.fluid_rows(status, mask, 1, n, n, need)
    assert np.array_equal(need == 1, ((status & 3) == 0) & ((mask & 1) != 0))
    assert 0 < need.sum() < n
    tab = table(x, lists, corr, dim)
    full = np.zeros((n, dim * dim)), np.zeros((n, dim))
    part = np.full((n, dim * dim), np.nan), np.full((n, dim), np.nan)
    gradients.gradients(pairs=tab, x=x, v=v, rho=rho, mass=mass, nlocal=n, dim=dim, gradv=full[0], gradr=full[1])
    gradients.gradients(pairs=tab, x=x, v=v, rho=rho, mass=mass, nlocal=n, dim=dim, gradv=part[0], gradr=part[1],
                        need=need)
    rows = need == 1
    for f, p in zip(full, part):
        assert np.array_equal(f[rows], p[rows])          # the same terms in the same order: bitwise
        assert not np.array_equal(f[~rows], p[~rows])   # and the skipped rows were really skipped


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("kern", [ref.QUINTIC, ref.WENDLAND, ref.RK1])
@pytest.mark.parametrize("self_mass", [False, True])
def test_rho_sum_matches_reference(dim, kern, self_mass):
    x, v, rho, mass, lists, corr = setup_cloud(dim, ref.QUINTIC)
    n = len(x)
    wk = ref.WENDLAND if kern == ref.WENDLAND else ref.QUINTIC        # rho/sum never corrects W
    want = np.array([ref.w_wp(wk, 0.0, H, dim)[0] * mass[i] for i in range(n)])
    for (i, j) in ref.pairs(x, H):
        w = ref.w_wp(wk, math.sqrt(((x[i] - x[j]) ** 2).sum()), H, dim)[0]
        want[i] += w * (mass[i] if self_mass else mass[j])
        want[j] += w * (mass[j] if self_mass else mass[i])
    got = np.zeros(n)
    density.rho_sum(pairs=plain_table(KID[kern], x, lists, dim), mass=mass, nlocal=n, nall=n, self_mass=self_mass,
                    rho=got)
    np.testing.assert_allclose(got, want, rtol=1e-14)      # same sum, W from a different formula


# ---------------------------------------------------------------- ghost rows and the complement list

def split_with_ghosts(x, dim, nowned):
    """The first ``nowned`` atoms owned (even tags, ascending), the others ghost copies (odd tags), with
    pshell's real half list and owned-ghost complement (kernels.neighbor): an owned-ghost pair lands in
    the half list when the owned tag is lower, in the complement otherwise."""
    n = len(x)
    tag = np.concatenate([2 * np.arange(1, nowned + 1), 2 * np.arange(n - nowned) + 1]).astype(np.int64)
    lo = x.min(axis=0) - 1.0
    hi = x.max(axis=0) + 1.0
    start = np.zeros(nowned + 1, np.int64)
    start2 = np.zeros(nowned + 1, np.int64)
    nbr = np.zeros(n * n, np.int32)
    nbr2 = np.zeros(n * n, np.int32)
    n2 = np.zeros(1, np.int64)
    kneigh.build_half_list(x, tag, nowned, n, H, dim, lo, hi, np.full(3, 100, np.int64), start, nbr, start2,
                           nbr2, n2)
    assert n2[0] > 0 and start[nowned] > 0                   # both lists are exercised
    return start, nbr, start2, nbr2


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("kern", [ref.QUINTIC, ref.RK0, ref.RK2])
def test_complement_list_gives_the_single_list_sums(dim, kern):
    x, v, rho, mass, lists, corr = setup_cloud(dim, kern, zmin=4)
    n = len(x)
    gv = np.zeros((n, dim * dim))
    gr = np.zeros((n, dim))
    gradients.gradients(pairs=table(x, lists, corr, dim), x=x, v=v, rho=rho, mass=mass, nlocal=n, dim=dim, gradv=gv,
                        gradr=gr)
    rs = np.zeros(n)
    density.rho_sum(pairs=plain_table(KID[kern], x, lists, dim), mass=mass, nlocal=n, nall=n, self_mass=False,
                    rho=rs)
    # the owned half in tag order; ghost rows hold the forwarded values of the single-list run.
    # Tags are scrambled against positions so owned-ghost pairs fall in both lists.
    perm = np.random.default_rng(11).permutation(n)
    x, v, rho, mass = x[perm].copy(), v[perm].copy(), rho[perm].copy(), mass[perm].copy()
    no = n // 2
    gl = split_with_ghosts(x, dim, no)
    c2 = rk.KernelCorrections.allocate(KID[kern], n, dim)
    if kern != ref.QUINTIC:
        coord = np.zeros(n, np.int32)
        coordination(x, no, n, *gl, H, coord)
        assert np.array_equal(coord[:no], np.array([
            sum(1 for j in range(n) if j != i and ((x[i] - x[j]) ** 2).sum() < H * H) for i in range(no)]))
        rk.rk_coefficients(pairs=plain_table(KID[kern], x, gl, dim, nlocal=no), x=x, rho=rho, mass=mass, nlocal=no,
                           dim=dim, zmin=4, coord=coord, cmat=c2.cmat, c0=c2.c0, corrected=c2.corrected)
        # owned coefficients equal the single-list ones (summation order differs: round-off)
        np.testing.assert_allclose(c2.cmat[:no], corr.cmat[perm][:no], rtol=0,
                                   atol=1e-12 * np.abs(corr.cmat).max())
        np.testing.assert_allclose(c2.c0[:no], corr.c0[perm][:no], rtol=1e-14)
        assert np.array_equal(c2.corrected[:no], corr.corrected[perm][:no])
        c2.cmat[no:] = corr.cmat[perm][no:]           # the forward comm of the corrections
        c2.c0[no:] = corr.c0[perm][no:]
        c2.corrected[no:] = corr.corrected[perm][no:]
    gv2 = np.zeros((n, dim * dim))
    gr2 = np.zeros((n, dim))
    gradients.gradients(pairs=table(x, gl, c2, dim, nlocal=no), x=x, v=v, rho=rho, mass=mass, nlocal=no, dim=dim,
                        gradv=gv2, gradr=gr2)
    # reordered sums of the same terms (plus RK coefficients equal to ~1e-12 for RK2)
    tol = 1e-11 if kern == ref.RK2 else 1e-14
    assert np.abs(gv2[:no] - gv[perm][:no]).max() <= tol * np.abs(gv).max()
    assert np.abs(gr2[:no] - gr[perm][:no]).max() <= tol * np.abs(gr).max()
    rs2 = np.zeros(n)
    density.rho_sum(pairs=plain_table(KID[kern], x, gl, dim, nlocal=no), mass=mass, nlocal=no, nall=n,
                    self_mass=False, rho=rs2)
    np.testing.assert_allclose(rs2[:no], rs[perm][:no], rtol=1e-14)


@pytest.mark.parametrize("kern", [ref.RK0, ref.RK1, ref.RK2])
def test_uncorrected_side_uses_plain_gradient(kern):
    # P3: with zmin at the median coordination about half the atoms are uncorrected; their side of a
    # pair takes dx W'/r, the other side its corrections
    x, v, rho, mass, lists, _ = setup_cloud(2, ref.QUINTIC)
    n = len(x)
    coord = np.zeros(n, np.int32)
    coordination(x, n, n, *lists, H, coord)
    zmin = int(np.median(coord))
    corr = rk.KernelCorrections.allocate(KID[kern], n, 2)
    rk.rk_coefficients(pairs=plain_table(KID[kern], x, lists, 2), x=x, rho=rho, mass=mass, nlocal=n, dim=2,
                       zmin=zmin, coord=coord, cmat=corr.cmat, c0=corr.c0, corrected=corr.corrected)
    assert 0 < corr.corrected.sum() < n
    C, C0, ok, _ = ref.corrections(kern, x, mass / rho, H, 2, zmin)
    assert np.array_equal(ok, corr.corrected == 1)
    gv_r, gr_r, _ = ref.grad(kern, x, v, rho, mass, H, 2, corr.cmat if kern != ref.RK0 else C, C0, ok)
    gv = np.zeros((n, 4))
    gr = np.zeros((n, 2))
    gradients.gradients(pairs=table(x, lists, corr, 2), x=x, v=v, rho=rho, mass=mass, nlocal=n, dim=2, gradv=gv,
                        gradr=gr)
    assert np.abs(gv - gv_r).max() <= 1e-14 * np.abs(gv_r).max()      # reassociation only
    assert np.abs(gr - gr_r).max() <= 1e-14 * np.abs(gr_r).max()
