"""pshell.kernels.sph.pair_sums: fix rheo's pre_force forms the gradients, the shifting velocity and
the divergence in one walk of the pair table.  Each part alone is checked against independent
references in test_sph_kernels.py (gradients) and test_sph_shift_surface.py (vshift, divergence);
here the fused walk must give exactly their bits (same terms, same order per output), on one rank of
a two-rank split (half list, owned-ghost complement, ghost rows), in 2D and 3D, for the plain, the
Wendland and the RK1 kernels, and with the corrections of interface/reconstruct."""

import numpy as np
import pytest

from pshell.kernels.sph import gradients, pair_sums, pairs as sph_pairs, rk, shift, smoothing, surface
from sph_reference import cloud, split_lists

H = 2.6
REACH = H + 0.4          # the neighbour lists' cutoff (h plus a skin)
SOLID, NO_SHIFT = 1, 64


def _scene(dim, kernel_id, seed):
    rng = np.random.default_rng(seed)
    x = cloud(8 if dim == 2 else 4, dim, seed)
    n = len(x)
    owned = np.sort(rng.choice(n, n // 2, replace=False))
    rows, nlocal, s1, n1, s2, n2 = split_lists(x, owned, H, REACH)
    x = np.ascontiguousarray(x[rows])
    v = np.zeros((n, 3))
    v[:, :dim] = rng.uniform(-0.3, 0.3, (n, dim))
    status = np.zeros(n, np.int32)
    status[rng.random(n) < 0.2] |= SOLID
    status[rng.random(n) < 0.2] |= NO_SHIFT
    s = dict(x=x, v=v, rho=rng.uniform(0.9, 1.1, n), mass=rng.uniform(0.8, 1.2, n),
             atype=rng.integers(1, 3, n).astype(np.int32), status=status,
             mask=np.where(rng.random(n) < 0.85, 3, 1).astype(np.int64), nlocal=nlocal)
    lists = dict(start=s1, nbr=n1, start2=s2, nbr2=n2)
    corrections = None
    if kernel_id == smoothing.RK1:
        # corrections of every row (ghost rows as if sent by their owner): any finite values will do here
        corrections = rk.KernelCorrections.allocate(kernel_id, n, dim)
        corrections.cmat[:] = rng.uniform(-0.2, 0.2, corrections.cmat.shape)
        corrections.cmat[:, 0] += 1.0
        corrections.corrected[:] = (rng.random(n) < 0.8).astype(corrections.corrected.dtype)
    s["lists"] = lists
    s["pairs"] = sph_pairs.from_lists(kernel_id=kernel_id, x=x, nlocal=nlocal, h=H, dim=dim,
                                      corrections=corrections, **lists)
    s["iface"] = (status, s["atype"], rng.uniform(0.0, 1.0, n), np.array([0.0, 1.0, 0.95]), H,
                  np.sqrt(3.0) / 12.0 * H)
    return s


# each case compiles four variants (about 4 s each on a cold cache), so the cases cover each switch once
# rather than every combination: interface/reconstruct is refused with the RK kernels anyway
@pytest.mark.parametrize("dim, kernel_id, with_interface", [
    (2, smoothing.QUINTIC, True), (3, smoothing.QUINTIC, False), (2, smoothing.WENDLAND_C4, False),
    (3, smoothing.RK1, False)])
def test_fused_walk_gives_the_bits_of_the_separate_passes(dim, kernel_id, with_interface):
    s = _scene(dim, kernel_id, seed=7 + dim)
    n, nlocal = len(s["x"]), s["nlocal"]
    iface = s["iface"] if with_interface else None
    shift_type = np.array([1, 1, 0], np.int32)          # type 2 excluded from shifting
    common = dict(pairs=s["pairs"], x=s["x"], rho=s["rho"], mass=s["mass"], nlocal=nlocal, interface=iface)

    def fresh(*shape):
        return np.full(shape, np.nan)

    sep = dict(gv=fresh(n, dim * dim), gr=fresh(n, dim), vs=fresh(n, 3), dv=fresh(n), gc=fresh(n, 3))
    gradients.gradients(v=s["v"], dim=dim, gradv=sep["gv"], gradr=sep["gr"], **common)
    shift.vshift(v=s["v"], atype=s["atype"], status=s["status"], mask=s["mask"], groupbit=2, dim=dim,
                 shift_type=shift_type, vshift=sep["vs"], **common)
    surface.divergence(divr=sep["dv"], gradc=sep["gc"], **common)

    fus = {k: fresh(*a.shape) for k, a in sep.items()}
    pair_sums.pair_sums(v=s["v"], dim=dim, gradients=(fus["gv"], fus["gr"]),
                        vshift=(s["atype"], s["status"], s["mask"], 2, shift_type, fus["vs"]),
                        divergence=(fus["dv"], fus["gc"]), **common)
    for k in sep:
        assert np.array_equal(fus[k], sep[k]), k
        # the comparison means something: the owned rows carry sums, not the zeros they start from
        assert np.count_nonzero(sep[k][:nlocal]) > nlocal // 2, k
    # the excluded type's owned rows were zeroed, the others shift
    assert not sep["vs"][:nlocal][s["atype"][:nlocal] == 2].any()


def _solid_block(s, fraction=0.7):
    """Make every atom left of ``fraction`` of the cloud's width solid, so some solids have no fluid
    within h (nor within the lists' reach, for a large enough fraction)."""
    x0 = s["x"][:, 0]
    s["status"][:] = np.where(x0 < x0.min() + fraction * (x0.max() - x0.min()), SOLID, 0)


def _adjacent_reference(s):
    """need by numpy: owned fluid rows, and owned solids with a fluid partner within the lists' reach."""
    x, status, nlocal = s["x"], s["status"], s["nlocal"]
    fluid = (status & 3) == 0
    d = np.sqrt(((x[:nlocal, None, :] - x[None, :, :]) ** 2).sum(axis=2))
    near = (d < REACH) & (d > 0)
    need = np.zeros(len(x), np.uint8)
    need[:nlocal] = fluid[:nlocal] | (near & fluid[None, :]).any(axis=1)
    return need


def _adjacent(s, need, phase):
    return gradients.fluid_adjacent_rows(status=s["status"], nlocal=s["nlocal"], nall=len(s["x"]), need=need,
                                         phase=phase, **s["lists"])


@pytest.mark.parametrize("dim", [2, 3])
def test_fluid_adjacent_rows_against_distances(dim):
    s = _scene(dim, smoothing.QUINTIC, seed=11 + dim)
    _solid_block(s, 0.9)
    n, nlocal = len(s["x"]), s["nlocal"]
    need = np.full(n, 7, np.uint8)
    phase = np.full(n, 9, np.int32)
    left = _adjacent(s, need, phase)
    want = _adjacent_reference(s)
    assert np.array_equal(need[:n], want)
    assert left == nlocal - int(want[:nlocal].sum()) and 0 < left < nlocal
    # the mask is kept while no row changes phase: the record says when one does (a ghost row included)
    assert np.array_equal(phase, s["status"] & 3)
    assert gradients.phases_unchanged(s["status"], phase, n)
    s["status"][n - 1] ^= SOLID
    assert not gradients.phases_unchanged(s["status"], phase, n)
    s["status"][n - 1] ^= SOLID | NO_SHIFT                   # a bit other than the phase: still unchanged
    assert gradients.phases_unchanged(s["status"], phase, n)
    s["status"][:] = 0                                       # no solid: nothing left out, need untouched
    need[:] = 7
    assert _adjacent(s, need, phase) == 0
    assert (need == 7).all()


@pytest.mark.parametrize("dim", [2, 3])
def test_masked_walk_keeps_every_sum_fix_rheo_reads(dim):
    """With fix rheo's mask (solids with no fluid partner left out) the fused walk gives exactly the
    unmasked bits for the gradients and divergence of every needed row and for vshift on every row."""
    s = _scene(dim, smoothing.QUINTIC, seed=5 + dim)
    n, nlocal = len(s["x"]), s["nlocal"]
    _solid_block(s)
    need = np.zeros(n, np.uint8)
    assert _adjacent(s, need, np.zeros(n, np.int32)) > 0
    shift_type = np.array([1, 1, 1], np.int32)
    common = dict(pairs=s["pairs"], x=s["x"], v=s["v"], rho=s["rho"], mass=s["mass"], nlocal=nlocal, dim=dim)
    out = {}
    for tag, mask in (("all", None), ("masked", need)):
        o = dict(gv=np.full((n, dim * dim), np.nan), gr=np.full((n, dim), np.nan), vs=np.full((n, 3), np.nan),
                 dv=np.full(n, np.nan), gc=np.full((n, 3), np.nan))
        pair_sums.pair_sums(gradients=(o["gv"], o["gr"]), need=mask,
                            vshift=(s["atype"], s["status"], s["mask"], 2, shift_type, o["vs"]),
                            divergence=(o["dv"], o["gc"]), **common)
        out[tag] = o
    rows = need[:nlocal] == 1
    for k in ("gv", "gr", "dv", "gc"):
        assert np.array_equal(out["masked"][k][:nlocal][rows], out["all"][k][:nlocal][rows]), k
    assert np.array_equal(out["masked"]["vs"][:nlocal], out["all"]["vs"][:nlocal])
    # the mask did leave something out: some unneeded row's divergence lacks pairs
    assert not np.array_equal(out["masked"]["dv"][:nlocal][~rows], out["all"]["dv"][:nlocal][~rows])


@pytest.mark.parametrize("dim", [2, 3])
def test_surface_rows_gradc_only_gives_the_normals_rows_their_bits(dim):
    """With ``divergence_rows`` the walk forms only the colour gradient, and only of the masked rows:
    those rows get exactly the full walk's bits (the surface normals read nothing else), divr is not
    touched, and the other parts are unchanged.  The mask is the rows the coordination labels make
    SURFACE (kernels.surface.surface_rows), checked against classify's labels."""
    from pshell.kernels import surface as ksurf
    s = _scene(dim, smoothing.QUINTIC, seed=21 + dim)
    n, nlocal = len(s["x"]), s["nlocal"]
    tab = s["pairs"]
    x = s["x"]
    d = np.sqrt(((x[:nlocal, None, :] - x[None, :, :]) ** 2).sum(axis=2))
    coord = np.zeros(n, np.int32)
    coord[:nlocal] = ((d < H) & (d > 0)).sum(axis=1)         # neighbours within h of each owned row
    zsurf, zsplash = int(np.median(coord[:nlocal])) + 1, int(coord[:nlocal].min()) + 1
    rows = np.full(n, 9, np.uint8)
    ksurf.surface_rows(coord, s["status"], s["mask"], 2, nlocal, n, zsurf, zsplash, rows)
    labels = s["status"].copy()
    ksurf.classify(coord, s["mask"], 2, nlocal, zsurf, zsplash, H, labels, np.zeros(n))
    assert np.array_equal(rows[:nlocal] == 1, (labels[:nlocal] & ksurf.SURFACE) != 0)
    assert not rows[nlocal:].any() and 0 < rows[:nlocal].sum() < nlocal
    shift_type = np.array([1, 1, 1], np.int32)
    common = dict(pairs=tab, x=s["x"], v=s["v"], rho=s["rho"], mass=s["mass"], nlocal=nlocal, dim=dim)
    out = {}
    for tag, drows in (("all", None), ("rows", rows)):
        o = dict(gv=np.full((n, dim * dim), np.nan), gr=np.full((n, dim), np.nan), vs=np.full((n, 3), np.nan),
                 dv=np.full(n, 5.0), gc=np.full((n, 3), np.nan))
        pair_sums.pair_sums(gradients=(o["gv"], o["gr"]), vshift=(s["atype"], s["status"], s["mask"], 2, shift_type,
                                                                 o["vs"]),
                            divergence=(o["dv"], o["gc"]), divergence_rows=drows, **common)
        out[tag] = o
    sel = rows[:nlocal] == 1
    assert np.array_equal(out["rows"]["gc"][:nlocal][sel], out["all"]["gc"][:nlocal][sel])
    assert np.count_nonzero(out["all"]["gc"][:nlocal][sel]) > 0
    for k in ("gv", "gr", "vs"):
        assert np.array_equal(out["rows"][k], out["all"][k]), k
    assert (out["rows"]["dv"] == 0.0).all()                   # zeroed as before, then left alone
    # the rows left out did lose their terms (the mask is what makes the walk cheaper)
    assert not np.array_equal(out["rows"]["gc"][:nlocal][~sel], out["all"]["gc"][:nlocal][~sel])


def test_velocity_gradient_alone_leaves_gradr_and_keeps_the_bits():
    """``density_gradient=False`` (fix rheo's pre_force for the kernels whose rho/damp reads no density
    gradient): gradv and the other parts get exactly the bits of the full walk, gradr is not touched."""
    s = _scene(2, smoothing.QUINTIC, seed=31)
    n, nlocal = len(s["x"]), s["nlocal"]
    shift_type = np.array([1, 1, 1], np.int32)
    common = dict(pairs=s["pairs"], x=s["x"], v=s["v"], rho=s["rho"], mass=s["mass"], nlocal=nlocal, dim=2)
    out = {}
    for flag in (True, False):
        o = dict(gv=np.full((n, 4), np.nan), gr=np.full((n, 2), 7.0), vs=np.full((n, 3), np.nan),
                 dv=np.full(n, np.nan), gc=np.full((n, 3), np.nan))
        pair_sums.pair_sums(gradients=(o["gv"], o["gr"]), density_gradient=flag,
                            vshift=(s["atype"], s["status"], s["mask"], 2, shift_type, o["vs"]),
                            divergence=(o["dv"], o["gc"]), **common)
        out[flag] = o
    for k in ("gv", "vs", "dv", "gc"):
        assert np.array_equal(out[False][k], out[True][k]), k
    assert (out[False]["gr"] == 7.0).all()
    assert np.count_nonzero(out[True]["gr"][:nlocal] != 7.0) > nlocal // 2
