"""compute rheo/vshift (pshell.kernels.sph.shift) and divergence surface detection and normals
(pshell.kernels.sph.surface) against independent references (RHEO_SPEC 3.9, 3.10) on disordered
2D and 3D clouds, each seen as one rank of a two-rank split so the half list, the owned-ghost
complement and ghost rows are all exercised."""

import math

import numpy as np
import pytest

from pshell.kernels.sph import pairs as sph_pairs, shift, smoothing, surface
from pshell.kernels.surface import coordination
from sph_reference import cloud, pairs, split_lists, w_quintic, w_wendland, wp_quintic, wp_wendland

H = 2.6
SOLID, SURF, SPLASH, NO_SHIFT = 1, 16, 32, 64
# Sums of 10-60 terms of size ~1 in a different order, and the references' own power forms of W
# (x**5 against LAMMPS's t2*t2*t): relative error a few 1e-15 of the largest term.
RTOL = 1e-12


def _scene(dim, seed, n_side):
    rng = np.random.default_rng(seed)
    x = cloud(n_side, dim, seed)
    n = len(x)
    v = np.zeros((n, 3))
    v[:, :dim] = rng.uniform(-0.3, 0.3, (n, dim))
    rho = rng.uniform(0.9, 1.1, n)
    mass = rng.uniform(0.8, 1.2, n)   # per-row masses: V_j = m_j/rho_j must use j's mass
    atype = rng.integers(1, 3, n).astype(np.int32)
    status = np.zeros(n, np.int32)
    status[rng.random(n) < 0.2] |= SOLID
    status[rng.random(n) < 0.2] |= NO_SHIFT
    mask = np.where(rng.random(n) < 0.85, 3, 1).astype(np.int64)  # group bit 2 on most rows
    return x, v, rho, mass, atype, status, mask


def _ref_vshift(x, v, rho, mass, status, mask, dim, w, wp, shift_type, atype):
    n = len(x)
    vs = np.zeros((n, 3))
    w0 = w(H / 3, H, dim)
    vol = mass / rho
    for i, j in pairs(x, H):
        fi, fj = not status[i] & 3, not status[j] & 3
        if not fi and not fj:
            continue
        if status[i] & NO_SHIFT and status[j] & NO_SHIFT:
            continue
        d = x[i] - x[j]
        r = math.sqrt(d @ d)
        dr = -2 * (H / 3) * (1 + 0.2 * (w(r, H, dim) / w0) ** 4) * wp(r, H, dim) / r
        if fi and mask[i] & 2:
            vs[i] += np.linalg.norm(v[i, :dim]) * vol[j] * dr * d
        if fj and mask[j] & 2:
            vs[j] -= np.linalg.norm(v[j, :dim]) * vol[i] * dr * d
    vs[shift_type[atype] == 0] = 0.0
    return vs


def _local(rows, *arrays):
    return [np.ascontiguousarray(a[rows]) for a in arrays]


def _run_vshift(dim, seed, kernel_id, n_side, shift_type):
    x, v, rho, mass, atype, status, mask = _scene(dim, seed, n_side)
    n = len(x)
    rng = np.random.default_rng(seed + 100)
    owned = np.sort(rng.choice(n, n // 2, replace=False))
    rows, nlocal, s1, n1, s2, n2 = split_lists(x, owned, H, H + 0.4)
    xl, vl, rhol, massl, tl, stl, ml = _local(rows, x, v, rho, mass, atype, status, mask)
    tab = sph_pairs.from_lists(kernel_id=kernel_id, x=xl, nlocal=nlocal, start=s1, nbr=n1, start2=s2, nbr2=n2, h=H,
                           dim=dim)
    out = np.full((n, 3), np.nan)
    shift.vshift(pairs=tab, x=xl, v=vl, rho=rhol, mass=massl, atype=tl, status=stl, mask=ml, groupbit=2,
                 nlocal=nlocal, dim=dim, shift_type=shift_type, vshift=out)
    return (x, v, rho, mass, atype, status, mask), rows, nlocal, (s1, n1, s2, n2), out


@pytest.mark.parametrize("dim, kernel_id, n_side", [(2, smoothing.QUINTIC, 8), (3, smoothing.QUINTIC, 4),
                                                    (2, smoothing.WENDLAND_C4, 8), (3, smoothing.RK1, 4)])
def test_vshift_against_reference(dim, kernel_id, n_side):
    shift_type = np.array([0, 1, 0], np.int32)   # exclude/type 2
    (x, v, rho, mass, atype, status, mask), rows, nlocal, _, out = _run_vshift(dim, 3 + dim, kernel_id, n_side,
                                                                               shift_type)
    wendland = kernel_id == smoothing.WENDLAND_C4
    ref = _ref_vshift(x, v, rho, mass, status, mask, dim, w_wendland if wendland else w_quintic,
                      wp_wendland if wendland else wp_quintic, shift_type, atype)
    got = out[:nlocal]
    want = ref[rows[:nlocal]]
    scale = np.abs(ref).max()
    assert scale > 1e-3 and np.count_nonzero(np.abs(want).sum(1) > 0) > nlocal // 3  # a real test
    np.testing.assert_allclose(got, want, rtol=0, atol=RTOL * scale)
    # rows that must stay zero: solid, excluded type, outside the group, isolated NO_SHIFT pairs
    lo = rows[:nlocal]
    assert (got[(status[lo] & 3) != 0] == 0).all() and (got[atype[lo] == 2] == 0).all()
    assert (got[(mask[lo] & 2) == 0] == 0).all()


def _ref_cross(x, rho, mass, atype, vs, dim, scale, cmin, wmin):
    n = len(x)
    vol = mass / rho
    ct = np.zeros(n)
    cg = np.zeros((n, 3))
    ws = np.zeros(n)
    for i, j in pairs(x, H):
        d = x[i] - x[j]
        r = math.sqrt(d @ d)
        w = w_quintic(r, H, dim)
        dwij = d * wp_quintic(r, H, dim) / r
        if atype[i] != atype[j]:
            ct[i] += vol[j] * w
            ct[j] += vol[i] * w
            cg[i] -= vol[j] * dwij
            cg[j] -= vol[i] * (-dwij)
        else:
            ws[i] += w * r
            ws[j] += w * r
    vs = vs.copy()
    for i in range(n):
        if ws[i] < wmin:
            vs[i, :dim] = 0
        elif ct[i] >= cmin:
            nrm = cg[i, :dim] / np.linalg.norm(cg[i, :dim])
            vs[i, :dim] -= (1 - scale) * (nrm @ vs[i, :dim]) * nrm
    return vs, ct, ws


@pytest.mark.parametrize("dim", [2, 3])
def test_cross_type_against_reference(dim):
    n_side = 8 if dim == 2 else 4
    shift_type = np.array([0, 1, 1], np.int32)
    (x, v, rho, mass, atype, status, mask), rows, nlocal, (s1, n1, s2, n2), out = _run_vshift(
        dim, 11, smoothing.QUINTIC, n_side, shift_type)
    n = len(x)
    full = _ref_vshift(x, v, rho, mass, status, mask, dim, w_quintic, wp_quintic, shift_type, atype)
    # thresholds in the middle of the clouds' ranges, so all three branches occur
    ref, ct_ref, ws_ref = _ref_cross(x, rho, mass, atype, full, dim, 0.3, 0.0, 0.0)
    wmin = float(np.median(ws_ref))
    cmin = float(np.median(ct_ref))
    ref, _, _ = _ref_cross(x, rho, mass, atype, full, dim, 0.3, cmin, wmin)
    xl, rhol, massl, tl = _local(rows, x, rho, mass, atype)
    tab = sph_pairs.from_lists(kernel_id=smoothing.QUINTIC, x=xl, nlocal=nlocal, start=s1, nbr=n1, start2=s2,
                               nbr2=n2, h=H, dim=dim)
    ct, ws, cg = np.zeros(n), np.zeros(n), np.zeros((n, 3))
    shift.cross_type(pairs=tab, x=xl, rho=rhol, mass=massl, atype=tl, nlocal=nlocal, dim=dim, scale=0.3, cmin=cmin,
                     wmin=wmin, ct=ct, cgradt=cg, wsame=ws, vshift=out)
    lo = rows[:nlocal]
    np.testing.assert_allclose(ct[:nlocal], ct_ref[lo], rtol=RTOL)
    np.testing.assert_allclose(ws[:nlocal], ws_ref[lo], rtol=RTOL)
    scale = np.abs(full).max()
    np.testing.assert_allclose(out[:nlocal], ref[lo], rtol=0, atol=RTOL * scale)
    changed = np.abs(ref[lo] - full[lo]).sum(1) > 1e-12 * scale
    zeroed = (ws_ref[lo] < wmin) & (np.abs(full[lo]).sum(1) > 0)
    assert changed.sum() > zeroed.sum() > 0   # projection and isolation both happened


def _ref_surface(x, rho, mass, status, mask, dim, dr, zsplash):
    n = len(x)
    vol = mass / rho
    divr = np.zeros(n)
    gc = np.zeros((n, 3))
    coord = np.zeros(n, int)
    for i, j in pairs(x, H):
        d = x[i] - x[j]
        r = math.sqrt(d @ d)
        dw = d * wp_quintic(r, H, dim) / r
        divr[i] -= (dw @ d) * vol[j]
        divr[j] -= (dw @ d) * vol[i]   # = -(dW_ji . x_ji) V_i
        gc[i] += dw * vol[j]
        gc[j] -= dw * vol[i]
        coord[i] += 1
        coord[j] += 1
    cls = np.zeros(n, int)
    rs = np.zeros(n)
    for i in range(n):
        if not mask[i] & 2:
            continue
        if not status[i] & 3 and divr[i] < dr:
            cls[i] = SPLASH if coord[i] < zsplash else SURF
        else:
            cls[i], rs[i] = 4, H
    nsurf = np.zeros((n, 3))
    for i in range(n):
        if cls[i] == SURF:
            nsurf[i, :dim] = -gc[i, :dim] / (np.linalg.norm(gc[i, :dim]) + 1e-10)
    return divr, gc, cls, rs, nsurf


@pytest.mark.parametrize("dim, n_side", [(2, 9), (3, 5)])
def test_divergence_surface_and_normals(dim, n_side):
    x, v, rho, mass, atype, status, mask = _scene(dim, 20 + dim, n_side)
    status &= ~NO_SHIFT
    status |= 8 * (np.arange(len(x)) % 2 == 0).astype(np.int32)  # stale LAYER bits: must be cleared
    status |= 128 * (np.arange(len(x)) % 3 == 0).astype(np.int32)  # a temporary bit: must be kept
    n = len(x)
    dr = 2.2 if dim == 2 else 3.0
    zsplash = 6 if dim == 2 else 10
    divr_r, gc_r, cls_r, rs_r, ns_r = _ref_surface(x, rho, mass, status, mask, dim, dr, zsplash)
    assert (cls_r == SURF).sum() > 3 and (cls_r == 4).sum() > 3   # both classes present
    owned = np.sort(np.random.default_rng(5).choice(n, n // 2, replace=False))
    rows, nlocal, s1, n1, s2, n2 = split_lists(x, owned, H, H + 0.4)
    xl, rhol, massl, stl, ml = _local(rows, x, rho, mass, status, mask)
    tab = sph_pairs.from_lists(kernel_id=smoothing.QUINTIC, x=xl, nlocal=nlocal, start=s1, nbr=n1, start2=s2, nbr2=n2,
                           h=H, dim=dim)
    divr, gc = np.zeros(n), np.zeros((n, 3))
    surface.divergence(pairs=tab, x=xl, rho=rhol, mass=massl, nlocal=nlocal, divr=divr, gradc=gc)
    lo = rows[:nlocal]
    np.testing.assert_allclose(divr[:nlocal], divr_r[lo], rtol=RTOL)
    np.testing.assert_allclose(gc[:nlocal], gc_r[lo], rtol=0, atol=RTOL * np.abs(gc_r).max())
    coord = np.zeros(n, np.int32)
    coordination(xl, nlocal, n, s1, n1, s2, n2, H, coord)
    rsurf = np.full(n, -1.0)
    before = stl.copy()
    surface.classify_divergence(divr=divr, coord=coord, mask=ml, groupbit=2, n=nlocal, dr=dr, zsplash=zsplash,
                                h=H, status=stl, rsurface=rsurf)
    assert np.array_equal(stl[:nlocal] & 0x3C, cls_r[lo])
    assert np.array_equal(stl[:nlocal] & ~0x3C, before[:nlocal] & ~0x3C)   # phase and temporary bits kept
    np.testing.assert_array_equal(rsurf[:nlocal], rs_r[lo])
    ns = np.full((n, 3), np.nan)
    surface.normals(gradc=gc, status=stl, mask=ml, groupbit=2, nlocal=nlocal, dim=dim, nsurface=ns)
    np.testing.assert_allclose(ns[:nlocal], ns_r[lo], rtol=0, atol=1e-12)  # unit vectors from RTOL-exact gradc
    surf = (stl[:nlocal] & SURF) != 0
    g = np.linalg.norm(gc[:nlocal][surf], axis=1)
    # |n| = |gradc| / (|gradc| + 1e-10): the EPSILON of LAMMPS, visible where gradc is small; round-off
    np.testing.assert_allclose(np.linalg.norm(ns[:nlocal][surf], axis=1), g / (g + 1e-10), rtol=1e-14)
    assert (ns[:nlocal][~surf] == 0).all()


@pytest.mark.parametrize("dim", [2, 3])
def test_correct_surfaces(dim):
    rng = np.random.default_rng(40 + dim)
    n = 60
    nrm = rng.normal(size=(n, 3))
    if dim == 2:
        nrm[:, 2] = 0
    nrm /= np.linalg.norm(nrm, axis=1)[:, None]
    vs = rng.normal(size=(n, 3))
    if dim == 2:
        vs[:, 2] = rng.normal(size=n)   # a stray z component: 2D surface rows must end with vs_z = 0
    status = rng.choice(np.array([4, 8, SURF, SPLASH, SURF | SOLID, SPLASH | SOLID], np.int32), n)
    mask = np.where(rng.random(n) < 0.9, 2, 0).astype(np.int64)
    out = vs.copy()
    shift.correct_surfaces(nsurface=nrm, status=status, mask=mask, groupbit=2, nlocal=n, dim=dim, vshift=out)
    for i in range(n):
        want = vs[i].copy()
        if mask[i] and not status[i] & 3:
            if status[i] & SURF and nrm[i, :dim] @ vs[i, :dim] >= 0:
                want[:dim] = vs[i, :dim] - (nrm[i, :dim] @ vs[i, :dim]) * nrm[i, :dim]   # tangential part
                if dim == 2:
                    want[2] = 0.0
            elif status[i] & SPLASH:
                want[:] = 0
        np.testing.assert_allclose(out[i], want, rtol=0, atol=1e-14, err_msg=str(i))  # O(1) values, round-off
    kept_inward = [(status[i] == SURF and mask[i] and nrm[i, :dim] @ vs[i, :dim] < 0) for i in range(n)]
    assert any(kept_inward)


def test_divergence_detection_against_lammps():
    """LAMMPS 22Jul2025u4 run 0 (tests/data/sph/make_surface_lammps.py): divr, the SURFACE/SPLASH
    labels, nsurface and the corrected vshift of a 2D cloud, the kernels run as one of two ranks.
    (LAYER and rsurface of the bulk come from pshell.kernels.surface.surface_distance, not tested here.)"""
    import os
    data = np.loadtxt(os.path.join(os.path.dirname(__file__), "data", "sph", "surface_lammps.txt"))
    n = len(data)
    x = np.zeros((n, 3))
    v = np.zeros((n, 3))
    x[:, :2], v[:, :2], rho = data[:, 0:2], data[:, 2:4], data[:, 4].copy()
    lmp_coord, lmp_label, lmp_rs, lmp_divr = data[:, 5], data[:, 6], data[:, 7], data[:, 8]
    lmp_n, lmp_vs, lmp_status = data[:, 9:11], data[:, 11:13], data[:, 13].astype(int)
    h, mass = 3.0, np.ones(n)
    owned = np.sort(np.random.default_rng(8).choice(n, n // 2, replace=False))
    rows, nlocal, s1, n1, s2, n2 = split_lists(x, owned, h, h + 0.3)
    xl, vl, rhol = _local(rows, x, v, rho)
    lo = rows[:nlocal]
    ones = np.ones(n, np.int64)
    coord = np.zeros(n, np.int32)
    coordination(xl, nlocal, n, s1, n1, s2, n2, h, coord)
    assert np.array_equal(coord[:nlocal], lmp_coord[lo])
    tab = sph_pairs.from_lists(kernel_id=smoothing.QUINTIC, x=xl, nlocal=nlocal, start=s1, nbr=n1, start2=s2, nbr2=n2,
                           h=h, dim=2)
    divr, gc = np.zeros(n), np.zeros((n, 3))
    surface.divergence(pairs=tab, x=xl, rho=rhol, mass=mass, nlocal=nlocal, divr=divr, gradc=gc)
    # sums of ~25 terms in another order than LAMMPS's binned list: round-off of values <= 2.1
    np.testing.assert_allclose(divr[:nlocal], lmp_divr[lo], rtol=0, atol=1e-14)
    status = np.zeros(n, np.int32)
    rs = np.zeros(n)
    surface.classify_divergence(divr=divr, coord=coord, mask=ones, groupbit=1, n=nlocal, dr=1.6, zsplash=8, h=h,
                                status=status, rsurface=rs)
    label = np.where(status & SURF, 1, np.where(status & SPLASH, 2, 0))
    assert np.array_equal(label[:nlocal], lmp_label[lo])
    assert np.array_equal((status[:nlocal] & 4) != 0, (lmp_status[lo] & (4 | 8)) != 0)  # BULK before LAYER
    np.testing.assert_array_equal(rs[:nlocal][label[:nlocal] > 0], 0.0)
    assert (lmp_rs[lo][label[:nlocal] > 0] == 0).all()
    ns = np.zeros((n, 3))
    surface.normals(gradc=gc, status=status, mask=ones, groupbit=1, nlocal=nlocal, dim=2, nsurface=ns)
    np.testing.assert_allclose(ns[:nlocal, :2], lmp_n[lo], rtol=0, atol=1e-13)  # unit vectors, round-off of gradc
    vs = np.zeros((n, 3))
    shift.vshift(pairs=tab, x=xl, v=vl, rho=rhol, mass=mass, atype=np.ones(n, np.int32), status=np.zeros(n, np.int32),
                 mask=ones, groupbit=1, nlocal=nlocal, dim=2, shift_type=np.ones(2, np.int32), vshift=vs)
    shift.correct_surfaces(nsurface=ns, status=status, mask=ones, groupbit=1, nlocal=nlocal, dim=2, vshift=vs)
    scale = np.abs(lmp_vs).max()
    assert scale > 1e-3
    np.testing.assert_allclose(vs[:nlocal, :2], lmp_vs[lo], rtol=0, atol=1e-13 * scale)  # round-off, as above
    assert {1, 2} <= set(label[:nlocal])   # surface and splash rows on this rank
