"""Smoke test of the verification report (``python -m pshell.verify``, pshell/verify/): the independent
reference integrator against the analytic oscillator, one convergence point of pshell against it, the
damped-error prediction, two stability points, and (serial suite only) one MPI worker launch.

Runs in the serial and in the 2-rank suite: the pshell runs are collective on MPI.COMM_WORLD.
"""

import math

import numpy as np
import pytest

from conftest import serial_only
from pshell.verify import common, convergence, fluid, reference, report, stability


@pytest.mark.parametrize("gamma", [0.0, 0.2, 2.0, 10.0])
def test_reference_integrator_matches_the_analytic_oscillator(gamma):
    """RK4 of the relative coordinate with the cubic term negligible (eps_c 1e6) against the analytic
    under-, critically and over-damped solutions; RK4 at h = 1e-3 over t = 3 is good to ~1e-13."""
    m = reference.PairModel(k=1.0, ec=1e6, gamma=gamma)
    r = reference.integrate(m, 3.0, 0.0, 0.1, h=1e-3)
    u, w = reference.linear_exact(3.0, m.omega, gamma / m.mu, 0.0, 0.1)
    assert r["t_break"] is None
    assert abs(r["u"] - u) < 1e-11 and abs(r["w"] - w) < 1e-10


def test_reference_locates_the_break():
    """Relative speed 0.4 breaks an eps_c 0.15 bond; the bisected break time does not depend on h."""
    m = reference.PairModel(k=1.0, ec=0.15)
    a = reference.integrate(m, 1.0, 0.0, 0.4, h=1e-3)
    b = reference.integrate(m, 1.0, 0.0, 0.4, h=5e-4)
    assert a["u_break"] == pytest.approx(0.15, abs=1e-15)
    assert abs(a["t_break"] - b["t_break"]) < 1e-11
    assert 0.40 < a["t_break"] < 0.41


def test_one_convergence_point(rundir):
    """The undamped oscillator at dt 0.05 and 0.025: errors as measured for the page (1.3e-4, 3.3e-5),
    ratio 4 (second order)."""
    ec, gamma, v1, v2, T = convergence.SCENES["osc_g0"]
    ref = convergence.pair_reference("osc_g0", h=1e-3)
    errs = []
    for dt in (0.05, 0.025):
        res = convergence.pair_job(dt=dt, ec=ec, gamma=gamma, v1=v1, v2=v2, T=T)
        assert res["steps"] == int(round(T / dt)) + 1 and not res["breaks"]
        errs.append(convergence.pair_errors("osc_g0", dict(res, dt=dt), ref)["pos"])
    assert 1e-4 < errs[0] < 2e-4
    assert errs[0] / errs[1] == pytest.approx(4.0, rel=0.05)


def test_damped_error_is_the_lagged_damping(rundir):
    """The damped linear oscillator's error equals the modified-equation prediction (within 10%)."""
    ec, gamma, v1, v2, T = convergence.SCENES["lin_g0.2"]
    dt = 0.0125
    res = convergence.pair_job(dt=dt, ec=ec, gamma=gamma, v1=v1, v2=v2, T=T)
    err = convergence.pair_errors("lin_g0.2", dict(res, dt=dt), convergence.pair_reference("lin_g0.2", h=1e-3))
    assert err["pos"] == pytest.approx(convergence.modified_equation_error("lin_g0.2", dt), rel=0.1)


def test_stability_points(rundir):
    """Bounded at W = 1.5, G = 0; at W = 1.5, G = 1 (W^2 + 2G = 4.25 > 4) it blows up although W < 2 and
    G < 2, and pshell's combined warning says so."""
    assert stability.point("pair", 1.5, 0.0, nsteps=200)["verdict"] == "bounded"
    p = stability.point("pair", 1.5, 1.0, nsteps=200)
    assert p["verdict"] != "bounded" and not p["warned_w"] and not p["warned_g"] and p["warned_c"]
    assert stability.predicted_stable(1.5, 0.0) and not stability.predicted_stable(1.5, 1.0)


def test_lattice_factor():
    """Nearest-neighbour bonds only: each axis is a free chain of 5, s_max = 2 sin^2(2 pi / 5)."""
    assert stability.lattice_smax(n=5, cut=1.1) == pytest.approx(2 * math.sin(2 * math.pi / 5) ** 2, rel=1e-12)


def test_markdown_helpers():
    assert report.table(["a", "b"], [[1, 2]]).splitlines() == ["| a | b |", "|---|---|", "| 1 | 2 |"]
    assert common.fmt(0.000123) == "1.23e-04" and common.fmt(0.5) == "0.5" and common.fmt(3) == "3"


@serial_only()
def test_worker_launch():
    """One job in ``mpirun -n 2 python -m pshell.verify.worker``: timed, result returned."""
    ec, gamma, v1, v2, _ = convergence.SCENES["osc_g0"]
    res, wall = common.launch([dict(name="p", func="pshell.verify.convergence:pair_job",
                                    kwargs=dict(dt=0.05, ec=ec, gamma=gamma, v1=v1, v2=v2, T=1.0))], 2, timeout=120)
    assert res[0]["error"] is None and res[0]["nprocs"] == 2
    assert res[0]["result"]["steps"] == 21 and res[0]["wall"] > 0


def test_poiseuille_start_up_solution():
    """The series is the start-up from rest: zero at t = 0 (200 terms leave ~4e-8 of u_max, bound 1e-6)
    and the parabola f/(2 nu) (a^2 - y^2) as t -> inf; it solves u_t = nu u_yy + f (finite differences,
    step 1e-3 in y and t: truncation ~1e-6 of the terms, bound 1e-4 of f)."""
    f, nu, a = 1e-4, 0.1, 7.5
    umax = f * a * a / (2 * nu)
    y = [-7.5, -3.0, 0.0, 2.0, 7.5]
    assert max(abs(u) for u in fluid.poiseuille_exact(y, 0.0, f, nu, a)) < 1e-6 * umax
    assert fluid.poiseuille_exact(0.0, math.inf, f, nu, a) == pytest.approx(umax, rel=1e-15)
    y0, t0, h = 2.0, 50.0, 1e-3
    u_t = (fluid.poiseuille_exact(y0, t0 + h, f, nu, a) - fluid.poiseuille_exact(y0, t0 - h, f, nu, a)) / (2 * h)
    u_yy = (fluid.poiseuille_exact(y0 + h, t0, f, nu, a) - 2 * fluid.poiseuille_exact(y0, t0, f, nu, a)
            + fluid.poiseuille_exact(y0 - h, t0, f, nu, a)) / h ** 2
    assert abs(u_t - nu * u_yy - f) < 1e-4 * f


def test_fluid_quick_path(rundir):
    """Short runs of the fluid checks.  Momentum: ``conservative yes`` pairs are equal and opposite, so the
    drift is summation round-off (~1e-17 of sum m|v| measured; bound 1e-13), while the default single-volume
    law drifts (2.1e-4 measured after 40 steps; bound 1e-6, far above round-off).  Poiseuille: after 100
    steps the profile follows the start-up solution (0.4% of u_max measured; bound 2%), far from the steady
    parabola (96%).  Hydrostatic column: the preset densities give p = rho0 g (h - y) at step 0 up to
    round-off (3e-15 of the floor pressure; bound 1e-12)."""
    assert fluid.momentum(True, nsteps=40, every=20)["rel_drift"] < 1e-13
    assert fluid.momentum(False, nsteps=40, every=20)["rel_drift"] > 1e-6
    p = fluid.poiseuille(nsteps=100, every=100)
    assert p["samples"][0]["err_transient"] < 0.02 and p["samples"][0]["err_steady"] > 0.5
    h = fluid.hydrostatic(nsteps=10, every=10)
    assert h["samples"][0]["err"] < 1e-12 and h["natoms"] == 12 * 27


def test_dam_break_quick(rundir):
    """The column of width 10 to T = 1.  By construction Z/L = 1 at t = 0 (round-off), and the hex lattice's
    rows (0.93 apart) leave the height within 10% of 2 L (1.914 measured).  The front advances, behind the
    Ritter bound Z/L = 1 + 2T of frictionless shallow water, and at T = 1 within 25% of Koshizuka & Oka's
    experiment (4% measured: the coarse column's error; the bound catches a wrong model, e.g. the official
    deck's mass-2 walls, whose pressure throws the front to Z/L = 4.1 by T = 1)."""
    r = fluid.dam_break(10, T_end=1.0, samples=2)
    Z = [s["Z"] for s in r["series"]]
    assert abs(Z[0] - 1) < 1e-12 and r["series"][0]["T"] == 0
    assert abs(r["H_eff"] / r["L_eff"] - 2) < 0.2
    assert Z[0] < Z[1] < Z[2] and all(z < 1 + 2 * s["T"] for z, s in zip(Z[1:], r["series"][1:]))
    ko = fluid.DAM_BREAK_EXPERIMENTS["Koshizuka & Oka 1996, experiment"]
    T = r["series"][-1]["T"]
    assert abs(Z[-1] / np.interp(T, ko[:, 0], ko[:, 1]) - 1) < 0.25
    assert r["errs"]["Koshizuka & Oka 1996, experiment"]["npoints"] == 3     # T = 0, 0.381, 0.769 <= T


@serial_only()
def test_fluid_section_and_plot(rundir, tmp_path):
    """The fluid section and its plots from short runs (ranks: both decks 2 steps at 1 and 2 ranks, which
    agree to round-off: bound 1e-12 of each field's largest value, and the relative measure is the absolute
    one over that value)."""
    fl = dict(poiseuille=fluid.poiseuille(nsteps=200, every=100), hydrostatic=fluid.hydrostatic(nsteps=20, every=10),
              momentum={c: fluid.momentum(*fluid.MOMENTUM_CASES[c], nsteps=20, every=10) for c in fluid.MOMENTUM_CASES},
              ranks=fluid.rank_collect(log=lambda msg: None, counts=(1, 2), nsteps=2),
              dam_break=[fluid.dam_break(10, T_end=1.0, samples=2)])
    for d in fl["ranks"].values():
        row = d["rows"][2]
        assert row["ids"] and max(row[k] for k in ("rel_dx", "rel_dv", "rel_drho")) < 1e-12
        for k in ("x", "v", "rho"):
            assert row[f"rel_d{k}"] == row[f"max_d{k}"] / d["scale"][k] and d["scale"][k] > 0
    text = fluid.section(fl) + fluid.summary_line(fl)
    assert "## 7. The RHEO fluid" in text and "| `dam-break` (3046 atoms) | 1 |" in text
    assert "### Dam break" in text and "Martin & Moyce" in text
    fluid.plot(fl, str(tmp_path / "fluid.png"))
    assert (tmp_path / "fluid.png").stat().st_size > 10000
    fluid.plot_dam_break(fl["dam_break"], str(tmp_path / "fluid_dam_break.png"))
    assert (tmp_path / "fluid_dam_break.png").stat().st_size > 10000


def test_taylor_green_quick(rundir):
    """The official deck's vortex at L = 10 (100 atoms, 50 steps).  At t = 0 the kinetic energy is the
    analytic field's, sum m u0^2 (sin^2 ky cos^2 kx + sin^2 kx cos^2 ky) / 2 = N u0^2 / 4 on the lattice
    (the 0.1 displacements change it by ~(0.1 k)^2 ~ 0.4%; bound 2%); then it decays, faster than
    exp(-2 nu k^2 t) (measured 0.459 relative error at L = 10; bounds 0.1 and 0.9: the excess decay of the
    under-resolved vortex, not round-off)."""
    r = fluid.taylor_green(10)
    assert r["series"][0]["ke"] == pytest.approx(r["natoms"] * 0.05 ** 2 / 4, rel=0.02)
    ratios = [s["ratio"] for s in r["series"]]
    assert all(a > b for a, b in zip(ratios, ratios[1:]))
    assert all(s["ratio"] < s["exact"] for s in r["series"][1:]) and 0.1 < r["err"] < 0.9
