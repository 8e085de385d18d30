"""pair_style rheo kernel (pshell/kernels/sph/pair_rheo.py): forces, drho and virial, and the conduction
fix rheo/thermal adds over the same pairs (pshell/kernels/sph/thermal.py).

References: the independent formulas of tests/sph_kernel_reference.py (RHEO_SPEC 3.7, 3.4, 3.12, P1), and
LAMMPS 22Jul2025u4 `run 0` dumps in tests/data/sph_lammps/sph_run0.json (made by make_ref.py there).
"""

import json
import os

import numpy as np
import pytest

import sph_kernel_reference as ref
from pshell.kernels import neighbor as kneigh
from pshell.kernels.sph import density, gradients, pair_rheo, pairs, rk, smoothing as S, thermal
from pshell.kernels.surface import coordination
from test_sph_kernels import H, setup_cloud, split_with_ghosts, table

DATA = os.path.join(os.path.dirname(__file__), "data", "sph_lammps", "sph_run0.json")
CV_TYPE = np.array([0.0, 1.0, 1.5])      # specific heat by type


def scene(dim, kern, seed=1, solid=False, ntypes=2):
    x, v, rho, mass, lists, corr = setup_cloud(dim, kern, zmin=4, seed=seed)
    n = len(x)
    rng = np.random.default_rng(seed + 50)
    types = (1 + (np.arange(n) % ntypes)).astype(np.int32)
    status = np.zeros(n, np.int32)
    if solid:
        status[rng.permutation(n)[: n // 3]] = 1              # a third solid, scattered
        status[::5] |= 4                                      # surface-class bits must not matter
    rho0 = np.array([0.0, 1.0, 1.05])[: ntypes + 1]
    csq = np.array([0.0, 1.0, 1.7])[: ntypes + 1]
    P = csq[types] * (rho - rho0[types])
    eta = rng.uniform(0.05, 0.2, n)
    gv = np.zeros((n, dim * dim))
    gr = np.zeros((n, dim))
    gradients.gradients(pairs=table(x, lists, corr, dim), x=x, v=v, rho=rho, mass=mass, nlocal=n, dim=dim, gradv=gv,
                        gradr=gr)
    # T, kappa per atom, cv per atom (fix rheo/thermal's cv is per type: these are its values by type)
    thermal = (rng.uniform(0.5, 2.0, n), rng.uniform(0.1, 0.8, n), CV_TYPE[types])
    return dict(x=x, v=v, rho=rho, mass=mass, lists=lists, corr=corr, types=types, status=status, rho0=rho0,
                csq=csq, P=P, eta=eta, gv=gv, gr=gr, thermal=thermal, n=n, dim=dim)


def run_kernel(s, nlocal=None, lists=None, **opt):
    """pair rheo's f, drho and virial of scene ``s``, and with ``thermal=True`` fix rheo/thermal's
    conduction over the same pairs as a rate of T (heatflow / (m cv): LAMMPS's form, decision P2).

    Both virial forms are always asked for, as in :func:`test_against_lammps_run0`: the kernel's
    switches are compile-time constants, and one set of switches per option set keeps the number of
    compiled variants (several seconds each on an empty cache) down."""
    n = s["n"]
    nlocal = n if nlocal is None else nlocal
    f = np.zeros((n, 3))
    drho = np.zeros(n)
    vir = np.zeros(6)
    tab = table(s["x"], lists if lists is not None else s["lists"], opt.pop("corr", s["corr"]), s["dim"], nlocal)
    do_thermal = opt.pop("thermal", False)
    pair_rheo.pair_rheo(pairs=tab, x=s["x"], v=s["v"], rho=s["rho"], mass=s["mass"], type=s["types"],
                        status=s["status"], pressure=s["P"], viscosity=s["eta"], rho0=s["rho0"], csq=s["csq"],
                        gradv=s["gv"], gradr=s["gr"], nlocal=nlocal, dim=s["dim"], f=f, drho=drho, virial=vir,
                        virial_lammps=np.zeros(6), **opt)
    rate = None
    if do_thermal:
        T, kap, cv = s["thermal"]
        hf = np.zeros(n)
        thermal.conduction(pairs=tab, x=s["x"], rho=s["rho"], mass=s["mass"], temperature=T, conductivity=kap,
                           atype=s["types"], rho0=s["rho0"], cv=CV_TYPE[:len(s["rho0"])], nlocal=nlocal, dim=s["dim"],
                           harmonic_means=opt.get("harmonic_means", False), heatflow=hf)
        rate = hf / (s["mass"] * cv)
    return f, drho, rate, vir


def reference(s, kern, **opt):
    C, C0, ok, _ = ref.corrections(kern, s["x"], s["mass"] / s["rho"], H, s["dim"], 4)
    if kern in (ref.RK1, ref.RK2):
        C = s["corr"].cmat
    thermal = s["thermal"] if opt.pop("thermal", False) else None
    return ref.pair(kern, s["x"], s["v"], s["rho"], s["mass"], s["types"], s["status"], s["P"], s["eta"],
                    s["rho0"], np.sqrt(s["csq"][s["types"]]), s["gv"], s["gr"], H, s["dim"], C, C0, ok,
                    av=opt.get("artificial_visc"), rd=opt.get("rho_damp"), harmonic=opt.get("harmonic_means", False),
                    conservative=opt.get("conservative", False), thermal=thermal)


def close(got, want, rtol):
    assert np.abs(got - want).max() <= rtol * np.abs(want).max(), np.abs(got - want).max() / np.abs(want).max()


OPTIONS = [dict(), dict(artificial_visc=0.7, rho_damp=0.3),
           dict(artificial_visc=0.7, rho_damp=0.3, harmonic_means=True),
           dict(rho_damp=0.2, conservative=True, artificial_visc=0.4)]


# every option set on the quintic, every kernel with rho/damp and artificial/visc, and the conservative
# law on an RK kernel (where dW_ji != -dW_ij); the options are compile-time switches of the kernel, so
# the full product would compile 40 variants
CASES = ([(ref.QUINTIC, i) for i in range(len(OPTIONS))] + [(k, 1) for k in (ref.WENDLAND, ref.RK0, ref.RK1, ref.RK2)]
         + [(ref.RK1, 3)])


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("kern,iopt", CASES)
def test_pair_matches_reference(dim, kern, iopt):
    s = scene(dim, kern, solid=True)
    opt = dict(OPTIONS[iopt])
    f, drho, hf, _ = run_kernel(s, thermal=True, **opt)
    F, D, HF = reference(s, kern, thermal=True, **opt)
    # same pair order and formulas, re-associated in places (q/r^2 vs q*rinv*rinv, numpy vector forms):
    # a few ulp of the largest term
    close(f, F, 1e-14)
    close(hf, HF, 1e-14)
    if "rho_damp" in opt:
        close(drho, D, 1e-14)
    else:
        assert not drho.any()


@pytest.mark.parametrize("kern", [ref.QUINTIC, ref.RK1])
def test_planar_table_gives_the_full_forms_values(kern):
    """A 2D table whose rows share one z is planar, and pair rheo on it (z terms left out) gives the
    values of the full form (the same table with the flag off): bitwise in x and y, and f_z zero in
    both (there it is a sum of +-0).  A row off the plane, or a 3D table, turns the flag off."""
    s = scene(2, kern, solid=True)
    tab = table(s["x"], s["lists"], s["corr"], 2)
    assert tab.planar
    opt = dict(artificial_visc=0.1, rho_damp=0.05)
    out = {}
    for planar in (True, False):
        tab.planar = planar
        f = np.zeros((s["n"], 3))
        drho = np.zeros(s["n"])
        vir = np.zeros(6)
        pair_rheo.pair_rheo(pairs=tab, x=s["x"], v=s["v"], rho=s["rho"], mass=s["mass"], type=s["types"],
                            status=s["status"], pressure=s["P"], viscosity=s["eta"], rho0=s["rho0"], csq=s["csq"],
                            gradv=s["gv"], gradr=s["gr"], nlocal=s["n"], dim=2, f=f, drho=drho, virial=vir, **opt)
        out[planar] = (f, drho, vir)
    (f1, d1, v1), (f0, d0, v0) = out[True], out[False]
    assert np.abs(f1[:, :2]).max() > 0
    assert np.array_equal(f1[:, :2], f0[:, :2]) and np.array_equal(d1, d0) and np.array_equal(v1, v0)
    assert not f1[:, 2].any() and not f0[:, 2].any()
    x = s["x"].copy()
    x[7, 2] = 1e-9
    assert not table(x, s["lists"], s["corr"], 2).planar
    s3 = scene(3, kern)
    assert not table(s3["x"], s3["lists"], s3["corr"], 3).planar


def test_fluid_solid_logic():
    s = scene(2, ref.QUINTIC, solid=True)
    solid = (s["status"] & 3) != 0
    f, drho, _, _ = run_kernel(s, artificial_visc=0.5, rho_damp=0.3)
    # a solid atom with only solid neighbours gets no force; rho/damp acts only between fluids
    s_all = dict(s, status=np.ones(s["n"], np.int32))
    f2, d2, _, _ = run_kernel(s_all, artificial_visc=0.5, rho_damp=0.3)
    assert not f2.any() and not d2.any()
    assert np.abs(f[solid]).max() > 0                # solids next to fluids are pushed
    # switching one solid's neighbours does not change the drho of solids: they get none
    assert not drho[solid].any()


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("kern", [ref.QUINTIC, ref.RK1])
def test_conservative_conserves_momentum(dim, kern):
    s = scene(dim, kern, solid=True)
    f, _, _, _ = run_kernel(s, **OPTIONS[3])
    scale = np.abs(f).max()
    # every pair adds +F and -F: the total is a sum of cancelling terms, zero to a few ulp of the largest
    assert np.abs(f.sum(axis=0)).max() <= 1e-14 * scale * s["n"] ** 0.5
    # the LAMMPS law does not conserve it when the densities differ (RHEO_SPEC section 4 item 1)
    f1, _, _, _ = run_kernel(s, **OPTIONS[1])
    assert np.abs(f1.sum(axis=0)).max() > 1e-6 * np.abs(f1).max()


def test_virial_of_conservative_law_is_sum_dx_f():
    s = scene(2, ref.QUINTIC)
    _, _, _, vir = run_kernel(s, **OPTIONS[3])
    # per-pair virial dx (x) F computed from single-pair lists
    n = s["n"]
    want = np.zeros(6)
    for (i, j) in ref.pairs(s["x"], H):
        start = np.zeros(n + 1, np.int64)
        start[i + 1:] = 1
        f, _, _, _ = run_kernel(s, lists=(start, np.array([j], np.int32), np.zeros(n + 1, np.int64),
                                          np.zeros(1, np.int32)), **OPTIONS[3])
        d = s["x"][i] - s["x"][j]
        fi = f[i]
        want += [d[0] * fi[0], d[1] * fi[1], d[2] * fi[2], d[0] * fi[1], d[0] * fi[2], d[1] * fi[2]]
    close(vir, want, 1e-13)          # the same terms summed in another order


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("kern", [ref.QUINTIC, ref.RK1])
def test_complement_list_gives_single_list_forces(dim, kern):
    s = scene(dim, kern, solid=True)
    f, drho, hf, vir = run_kernel(s, thermal=True, artificial_visc=0.7, rho_damp=0.3)
    n = s["n"]
    perm = np.random.default_rng(11).permutation(n)
    t = {k: (s[k][perm].copy() if isinstance(s[k], np.ndarray) and s[k].shape[:1] == (n,) else s[k])
         for k in ("x", "v", "rho", "mass", "types", "status", "P", "eta", "gv", "gr")}
    t.update(rho0=s["rho0"], csq=s["csq"], n=n, dim=dim, thermal=tuple(a[perm].copy() for a in s["thermal"]))
    corr = s["corr"]
    t["corr"] = rk.KernelCorrections(kernel_id=corr.kernel_id, cmat=corr.cmat[perm].copy() if corr.cmat.shape[0] == n
                                     else corr.cmat, c0=corr.c0[perm].copy() if corr.c0.shape[0] == n else corr.c0,
                                     corrected=corr.corrected[perm].copy() if corr.corrected.shape[0] == n
                                     else corr.corrected)
    no = n // 2
    gl = split_with_ghosts(t["x"], dim, no)
    f2, d2, h2, vir2 = run_kernel(t, nlocal=no, lists=gl, thermal=True, artificial_visc=0.7, rho_damp=0.3)
    # owned sums: the same terms in another order
    close(f2[:no], f[perm][:no], 1e-14)
    close(d2[:no], drho[perm][:no], 1e-14)
    close(h2[:no], hf[perm][:no], 1e-14)
    # the other half as a second "rank": the two per-end virials add up to the single-list one
    rest = np.concatenate([np.arange(no, n), np.arange(no)])
    u = {k: (v[rest].copy() if isinstance(v, np.ndarray) and v.shape[:1] == (n,) else v) for k, v in t.items()
         if k not in ("thermal", "corr")}
    u.update(thermal=tuple(a[rest].copy() for a in t["thermal"]))
    c = t["corr"]
    u["corr"] = rk.KernelCorrections(kernel_id=c.kernel_id, cmat=c.cmat[rest].copy() if c.cmat.shape[0] == n
                                     else c.cmat, c0=c.c0[rest].copy() if c.c0.shape[0] == n else c.c0,
                                     corrected=c.corrected[rest].copy() if c.corrected.shape[0] == n
                                     else c.corrected)
    x = u["x"]
    tag = np.concatenate([2 * np.arange(n - no) + 1, 2 * np.arange(1, no + 1)])     # the tags of split_with_ghosts
    nb = n - no
    start = np.zeros(nb + 1, np.int64)
    start2 = np.zeros(nb + 1, np.int64)
    nbr = np.zeros(n * n, np.int32)
    nbr2 = np.zeros(n * n, np.int32)
    kneigh.build_half_list(x, tag.astype(np.int64), nb, n, H, dim, x.min(axis=0) - 1, x.max(axis=0) + 1,
                           np.full(3, 100, np.int64), start, nbr, start2, nbr2, np.zeros(1, np.int64))
    _, _, _, vir3 = run_kernel(u, nlocal=nb, lists=(start, nbr, start2, nbr2), thermal=True, artificial_visc=0.7,
                               rho_damp=0.3)
    close(vir2 + vir3, vir, 1e-13)


# ---------------------------------------------------------------- LAMMPS 22Jul2025u4 run 0

def lammps_cases():
    with open(DATA) as fh:
        return json.load(fh)


@pytest.mark.parametrize("name", ["quintic_av_rd", "quintic_harmonic", "rk1_av_rd", "rk2_av_rd", "wendland",
                                  "rho_sum", "thermal_2types"])
def test_against_lammps_run0(name):
    c = lammps_cases()[name]
    X = np.array(c["x"])
    n = len(X)
    x = np.zeros((n, 3))
    x[:, :2] = X
    v = np.zeros((n, 3))
    v[:, :2] = np.array(c["v"])
    typ = np.array(c["type"], np.int32)
    mass = np.array([0.0] + c["masses"])[typ]
    rho = np.array(c["rho_in"])
    # the half list oriented as LAMMPS's (i = the lower local index of its 1-rank atom order), which
    # only the orientation-dependent LAMMPS virial needs
    pos = {t - 1: p for p, t in enumerate(c["local_order"])}
    start = np.zeros(n + 1, np.int64)
    nb = []
    for i in range(n):
        nb += [j for j in range(n) if pos[j] > pos[i]]
        start[i + 1] = len(nb)
    lists = dict(start=start, nbr=np.array(nb, np.int32), start2=np.zeros(n + 1, np.int64),
                 nbr2=np.zeros(1, np.int32))
    kname, zmin = c["fix"].split()[:2]
    kid = S.KERNEL_IDS[kname]
    if "rho/sum" in c["fix"]:
        rho = np.zeros(n)
        density.rho_sum(pairs=pairs.from_lists(kernel_id=kid, x=x, nlocal=n, h=H, dim=2, **lists), mass=mass, nlocal=n,
                        nall=n, self_mass=False, rho=rho)
        np.testing.assert_allclose(rho, c["rho"], rtol=1e-15)     # a sum of 16 positive terms, reordered
    corr = rk.KernelCorrections.allocate(kid, n, 2)
    if kid in (S.RK1, S.RK2):
        coord = np.zeros(n, np.int32)
        coordination(x, n, n, lists["start"], lists["nbr"], lists["start2"], lists["nbr2"], H, coord)
        assert coord.min() >= int(zmin)          # every atom corrected: LAMMPS's stale-gradient path (P3) unused
        assert rk.rk_coefficients(pairs=pairs.from_lists(kernel_id=kid, x=x, nlocal=n, h=H, dim=2, **lists), x=x,
                                  rho=rho, mass=mass, nlocal=n, dim=2, zmin=int(zmin), coord=coord, cmat=corr.cmat,
                                  c0=corr.c0, corrected=corr.corrected) == 0
    gv = np.zeros((n, 4))
    gr = np.zeros((n, 2))
    tab = pairs.from_lists(kernel_id=kid, x=x, nlocal=n, h=H, dim=2, corrections=corr, **lists)
    gradients.gradients(pairs=tab, x=x, v=v, rho=rho, mass=mass, nlocal=n, dim=2, gradv=gv, gradr=gr)
    P = rho - 1.0                                 # rheo/pressure linear, c = 1, rho0 = 1
    pa = c["pair"].split()
    opt = dict(artificial_visc=float(pa[pa.index("artificial/visc") + 1]) if "artificial/visc" in pa else None,
               rho_damp=float(pa[pa.index("rho/damp") + 1]) if "rho/damp" in pa else None,
               harmonic_means="harmonic/means" in pa)
    f = np.zeros((n, 3))
    drho = np.zeros(n)
    vl = np.zeros(6)
    pair_rheo.pair_rheo(pairs=tab, x=x, v=v, rho=rho, mass=mass, type=typ, status=np.zeros(n, np.int32),
                        pressure=P, viscosity=np.full(n, 0.1), rho0=np.ones(3), csq=np.ones(3), gradv=gv, gradr=gr,
                        nlocal=n, dim=2, f=f, drho=drho, virial=np.zeros(6), virial_lammps=vl, **opt)
    if c["thermal"]:
        kap = np.where(typ == 1, 0.3, 0.7)
        cv = CV_TYPE[typ]
        T = np.array(c["e"]) / (mass * cv)
        np.testing.assert_allclose(T, c["temperature"], rtol=1e-15)
        hf = np.zeros(n)
        thermal.conduction(pairs=tab, x=x, rho=rho, mass=mass, temperature=T, conductivity=kap, atype=typ,
                           rho0=np.ones(3), cv=CV_TYPE, nlocal=n, dim=2, harmonic_means=opt["harmonic_means"],
                           heatflow=hf)
        # LAMMPS adds the rate of T, pshell m cv times it (P2): one more rounding
        close(hf / (mass * cv), np.array(c["heatflow"]), 1e-14)
    # RK2: LAMMPS sums M over its full list in bin order; cond(M) ~ 1e3 amplifies the reordering of the
    # moment sums into the coefficients.  Others: summation order only (LAMMPS's pair order differs).
    tol = 1e-12 if kid == S.RK2 else 1e-14
    close(f[:, :2], np.array([c["fx"], c["fy"]]).T, tol)
    close(gv, np.array([c["grad/v/xx"], c["grad/v/xy"], c["grad/v/yx"], c["grad/v/yy"]]).T, tol)
    if opt["rho_damp"] is not None:
        close(drho, np.array(c["drho"]), tol)
    # thermo press's pair virial (compute pressure NULL virial times the 2D box area)
    want = np.array(c["pvirial_xx_yy_xy"]) * c["box_area"]
    close(vl[[0, 1, 3]], want, 1e-12)            # LAMMPS prints 17 digits of a small residual of larger terms


def test_per_atom_sound_speed():
    # rheo/pressure ideal/gas: c^2 per atom replaces the per-type value in cs_ave = (c_i + c_j)/2
    s = scene(2, ref.QUINTIC)
    csq_atom = np.random.default_rng(9).uniform(0.5, 2.0, s["n"])
    f, _, _, _ = run_kernel(s, artificial_visc=0.9, rho_damp=0.3, csq_atom=csq_atom)    # rho/damp: no force
    C, C0, ok, _ = ref.corrections(ref.QUINTIC, s["x"], s["mass"] / s["rho"], H, 2, 4)
    F = ref.pair(ref.QUINTIC, s["x"], s["v"], s["rho"], s["mass"], s["types"], s["status"], s["P"], s["eta"],
                 s["rho0"], np.sqrt(csq_atom), s["gv"], s["gr"], H, 2, C, C0, ok, av=0.9)[0]
    close(f, F, 1e-14)                                   # reassociation only
    f2, _, _, _ = run_kernel(s, artificial_visc=0.9, rho_damp=0.3)
    assert np.abs(f2 - F).max() > 1e-6 * np.abs(F).max()  # the per-atom values are used
