"""Smoke test of the verification report (``python -m pshell.verify``, pshell/verify/): the independent
reference integrator against the analytic oscillator, one convergence point of pshell against it, the
damped-error prediction, two stability points, and (serial suite only) one MPI worker launch.

Runs in the serial and in the 2-rank suite: the pshell runs are collective on MPI.COMM_WORLD.
"""

import math

import pytest

from conftest import serial_only
from pshell.verify import common, convergence, reference, report, stability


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
