"""Section 1: error against run time.

Scenes (fixed physical end times, ``run N`` with ``N = T / dt``; dt halves from level to level):

* ``osc``: two atoms, one enabled bond (k 1, m 1, so sqrt(2k/mu) = 2), r(0) = r0 = 1, relative speed
  0.1 (amplitude 1/3 of the break strain eps_c 0.15, the cubic term of the soften law matters),
  undamped (gamma 0) and damped (gamma 0.2), T = 10, against the RK4 reference of
  :mod:`pshell.verify.reference` at h = 1e-4;
* ``lin``: the same with eps_c 10 and relative speed 1e-3 (linear regime), against the analytic
  damped-oscillator solution;
* ``brk``: atom 2 launched at 0.4 from rest (relative speed 0.4, above the 0.212 the soften law can
  hold), gamma 0 and 0.1, T = 2: break time and midpoint of the pair at the break against the RK4
  reference with the break located by bisection;
* ``block``: examples/oxidize_tear_3d/in.oxidize_tear (nx 10 ny 5 nz 5 tform 0.25 vpull 0.5, 0.3 time
  units of oxidation and 2.0 of pulling) at five dt against the same deck at dt/16 (0.005/16, 1 rank).

Every run happens at 1 and at 2 ranks, in :mod:`pshell.verify.worker` jobs that time each run.
"""

import math
import re

import numpy as np

from . import common, reference

K = 1.0
T_OSC = 10.0
T_BRK = 2.0
PAIR_LEVELS = [0.1 / 2 ** j for j in range(8)]
BLOCK_DTS = [0.02, 0.01, 0.005, 0.0025, 0.00125]
BLOCK_REF_DT = 0.005 / 16
BLOCK_VARS = dict(nx=10, ny=5, nz=5, tform=0.25, vpull=0.5)
BLOCK_T_FORM, BLOCK_T_PULL = 0.3, 2.0

SCENES = {
    # name: (eps_c, gamma, v1, v2, T)
    "osc_g0": (0.15, 0.0, -0.05, 0.05, T_OSC),
    "osc_g0.2": (0.15, 0.2, -0.05, 0.05, T_OSC),
    "lin_g0": (10.0, 0.0, -0.0005, 0.0005, T_OSC),
    "lin_g0.2": (10.0, 0.2, -0.0005, 0.0005, T_OSC),
    "brk_g0": (0.15, 0.0, 0.0, 0.4, T_BRK),
    "brk_g0.1": (0.15, 0.1, 0.0, 0.4, T_BRK),
}


# ---- jobs (collective; run by the worker) ----------------------------------------------------------------
def pair_job(dt, ec, gamma, v1, v2, T, check=False):
    """The pair scene at ``dt``: state at T (after the enabling step), break records, warnings."""
    n = int(round(T / dt))
    text = common.pair_deck(k=K, ec=ec, gamma=gamma, dt=dt, nsteps=n, v1=(v1, 0, 0), v2=(v2, 0, 0))
    run = common.run_text(text, check=check)
    if run.error:
        return dict(error=run.error)
    out = common.pair_state(run.sim)
    rec = common.broken_records()
    out["breaks"] = [[int(r["id1"]), int(r["id2"]), int(r["step"]), float(r["x"])] for r in rec]
    out["steps"] = int(run.sim.step)
    out["warnings"] = run.warnings
    out["wall_deck"] = run.wall
    if check:
        out["steps_checked"] = int(run.sim.checks.steps_checked)
    return out


def block_deck_text():
    """The example deck with its timestep made a variable (``${vdt}``)."""
    text = open(common.OXIDIZE_DECK).read()
    new, n = re.subn(r"^(timestep\s+)\S+", r"\g<1>${vdt}", text, flags=re.M)
    if n != 1:
        raise RuntimeError(f"{common.OXIDIZE_DECK}: expected one timestep command, found {n}")
    return new


def block_vars(dt):
    nform, npull = int(round(BLOCK_T_FORM / dt)), int(round(BLOCK_T_PULL / dt))
    return dict(BLOCK_VARS, vdt=repr(dt), nform=nform, npull=npull, nthermo=10 ** 9, ndump=nform + npull)


def block_job(dt, check=False):
    """The oxidized block at ``dt``: final positions by tag and the broken-bond records."""
    run = common.run_text(block_deck_text(), variables=block_vars(dt), check=check, name="in.oxidize_tear")
    if run.error:
        return dict(error=run.error)
    p = common.particles(run.sim)
    rec = common.broken_records()
    out = dict(tag=p["tag"].tolist(), x=p["x"].tolist(), steps=int(run.sim.step), wall_deck=run.wall,
               records=[[int(r["id1"]), int(r["id2"]), int(r["step"])] for r in rec], natoms=len(p["tag"]),
               warnings=run.warnings)
    if check:
        out["steps_checked"] = int(run.sim.checks.steps_checked)
    return out


def jobs(include_reference=True):
    ec, gamma, v1, v2, T = SCENES["osc_g0"]
    out = [dict(name="warm-up", func="pshell.verify.convergence:pair_job",
                kwargs=dict(dt=0.01, ec=ec, gamma=gamma, v1=v1, v2=v2, T=1.0))]
    for scene, (ec, gamma, v1, v2, T) in SCENES.items():
        for dt in PAIR_LEVELS:
            out.append(dict(name=f"{scene}@{dt!r}", func="pshell.verify.convergence:pair_job",
                            kwargs=dict(dt=dt, ec=ec, gamma=gamma, v1=v1, v2=v2, T=T)))
    for dt in BLOCK_DTS:
        out.append(dict(name=f"block@{dt!r}", func="pshell.verify.convergence:block_job", kwargs=dict(dt=dt)))
    if include_reference:
        out.append(dict(name="block_ref", func="pshell.verify.convergence:block_job", kwargs=dict(dt=BLOCK_REF_DT)))
    return out


# ---- references and errors --------------------------------------------------------------------------
def pair_reference(scene, h=1e-4):
    """Reference solution of a pair scene: RK4 (osc, brk) or analytic (lin); also the reference's own
    error estimate (RK4 at h against h/2, or RK4 against the analytic solution for lin)."""
    ec, gamma, v1, v2, T = SCENES[scene]
    model = reference.PairModel(k=K, ec=ec, gamma=gamma)
    w0 = v2 - v1
    vcm = 0.5 * (v1 + v2)
    if scene.startswith("lin"):
        u, w = reference.linear_exact(T, model.omega, gamma / model.mu, 0.0, w0)
        rk = reference.integrate(model, T, 0.0, w0, h=h)
        return dict(u=u, w=w, t_break=None, vcm=vcm, self_error=abs(rk["u"] - u) / 2,
                    how=f"analytic (the cubic term it drops moves u(T) by {abs(rk['u'] - u):.1e})", amplitude=w0 / model.omega)
    a = reference.integrate(model, T, 0.0, w0, h=h)
    b = reference.integrate(model, T, 0.0, w0, h=h / 2)
    err = abs(a["u"] - b["u"]) / 2
    if a["t_break"] is not None:
        err = max(err, abs(a["t_break"] - b["t_break"]))
    return dict(a, vcm=vcm, self_error=err, how=f"RK4 h = {h:g} (vs h/2: {err:.1e})", amplitude=w0 / model.omega)


def pair_errors(scene, res, ref):
    """Errors of one pshell pair run against the reference: position error (max over atoms at T),
    velocity error, and for breaking scenes the break-time and break-midpoint errors."""
    ec, gamma, v1, v2, T = SCENES[scene]
    dt = res["dt"]
    r0 = 1.0
    xcm = ref["vcm"] * T - 0.0
    x1 = xcm - 0.5 * (r0 + ref["u"])
    x2 = xcm + 0.5 * (r0 + ref["u"])
    x = np.array(res["x"])
    out = dict(pos=max(abs(x[0, 0] - x1), abs(x[1, 0] - x2)))
    vrel = np.array(res["v"])[1, 0] - np.array(res["v"])[0, 0]
    out["vel"] = abs(vrel - ref["w"]) / 2
    out["pos_rel"] = out["pos"] / abs(ref["amplitude"])
    if ref.get("t_break") is not None:
        if not res["breaks"]:
            out.update(t_break=None, brk_time=float("nan"), brk_mid=float("nan"))
        else:
            step = res["breaks"][0][2]
            tb = (step - 1) * dt                    # step 1 is the enabling run
            out["t_break"] = tb
            out["brk_time"] = abs(tb - ref["t_break"])
            out["brk_time_over_dt"] = (tb - ref["t_break"]) / dt
            out["brk_mid"] = abs(res["breaks"][0][3] - ref["vcm"] * ref["t_break"])
    return out


def fit_order(dts, errs, floor=0.0):
    """Least-squares slope of log(err) against log(dt), over the points with err > 100 * floor."""
    d = np.array([a for a, e in zip(dts, errs) if e is not None and np.isfinite(e) and e > 100 * floor and e > 0])
    e = np.array([e for e in errs if e is not None and np.isfinite(e) and e > 100 * floor and e > 0])
    if len(d) < 2:
        return float("nan")
    return float(np.polyfit(np.log(d), np.log(e), 1)[0])


def block_errors(res, ref):
    """Block run against the reference run: positions at the end, break times, broken-bond sets."""
    assert res["tag"] == ref["tag"]
    dx = float(np.abs(np.array(res["x"]) - np.array(ref["x"])).max())
    dt, dtr = res["dt"], ref["dt"]

    def first_breaks(records, step_dt):
        out = {}
        for a, b, t in records:
            out.setdefault((a, b), t * step_dt)
        return out

    A, B = first_breaks(res["records"], dt), first_breaks(ref["records"], dtr)
    common_pairs = set(A) & set(B)
    tdiff = [abs(A[k] - B[k]) for k in common_pairs]
    firstA = min(A.values()) if A else None
    firstB = min(B.values()) if B else None
    return dict(pos=dx, brk_time_max=max(tdiff) if tdiff else float("nan"),
                brk_time_median=float(np.median(tdiff)) if tdiff else float("nan"),
                first_break=firstA, first_break_err=abs(firstA - firstB) if firstA is not None else float("nan"),
                nbroken=len(res["records"]), nbroken_ref=len(ref["records"]),
                only_here=len(set(A) - set(B)), only_ref=len(set(B) - set(A)), npairs=len(A))


# ---- the section --------------------------------------------------------------------------------------------
def collect(ranks=(1, 2), log=print):
    """Run everything, return the numbers for the page (the reference runs once, at 1 rank)."""
    results = {}
    launches = {}
    for n in ranks:
        res, wall = common.launch(jobs(include_reference=(n == ranks[0])), n, label="convergence")
        launches[n] = wall
        results[n] = {r["name"]: r for r in res}
        log(f"  convergence: {len(res)} runs at {n} rank(s) in {wall:.1f} s")
    refs = {scene: pair_reference(scene) for scene in SCENES}
    block_ref = dict(results[ranks[0]]["block_ref"]["result"], dt=BLOCK_REF_DT)
    block_ref_wall = results[ranks[0]]["block_ref"]["wall"]
    table = {}
    for n in ranks:
        for scene in SCENES:
            rows = []
            for dt in PAIR_LEVELS:
                r = results[n][f"{scene}@{dt!r}"]
                if r["error"] or r["result"].get("error"):
                    rows.append(dict(dt=dt, wall=r["wall"], error=r["error"] or r["result"]["error"]))
                    continue
                res = dict(r["result"], dt=dt)
                rows.append(dict(dt=dt, wall=r["wall"], steps=res["steps"], **pair_errors(scene, res, refs[scene])))
            table[(scene, n)] = rows
        rows = []
        for dt in BLOCK_DTS:
            r = results[n][f"block@{dt!r}"]
            res = dict(r["result"], dt=dt)
            rows.append(dict(dt=dt, wall=r["wall"], steps=res["steps"], **block_errors(res, block_ref)))
        table[("block", n)] = rows
    orders = {}
    for (scene, n), rows in table.items():
        dts = [r["dt"] for r in rows]
        if scene == "block":
            for key in ("pos", "brk_time_max", "first_break_err"):
                orders[(scene, n, key)] = fit_order(dts, [r.get(key) for r in rows])
        else:
            floor = refs[scene]["self_error"]
            orders[(scene, n, "pos")] = fit_order(dts, [r.get("pos") for r in rows], floor)
            orders[(scene, n, "vel")] = fit_order(dts, [r.get("vel") for r in rows], floor)
            if scene.startswith("brk"):
                orders[(scene, n, "brk_time")] = fit_order(dts, [r.get("brk_time") for r in rows])
                orders[(scene, n, "brk_mid")] = fit_order(dts, [r.get("brk_mid") for r in rows])
    predicted = {}
    for scene in ("osc_g0.2", "lin_g0.2"):
        predicted[scene] = [modified_equation_error(scene, dt) for dt in PAIR_LEVELS]
    return dict(table=table, orders=orders, refs=refs, predicted=predicted, launches=launches, ranks=list(ranks),
                block_ref=dict(dt=BLOCK_REF_DT, wall=block_ref_wall, nbroken=len(block_ref["records"]),
                               natoms=block_ref["natoms"], steps=block_ref["steps"],
                               npairs=len({(a, b) for a, b, _ in block_ref["records"]})))


def modified_equation_error(scene, dt, h=1e-3):
    """Predicted error of the damped update.  The damping force of step n+1 uses the half-step velocity
    v(t - dt/2), so the scheme is a consistent second-order method for u'' + c u'(t - dt/2) = ...,
    i.e. for the modified equation (1 - c dt/2) mu u'' = F(u) - gamma u' (c = gamma/mu; the effective
    mass shrinks by G/2, G = c dt).  Its solution differs from the true one by O(c dt): this returns the
    position error of one atom at T predicted by it, |u_mod(T) - u(T)| / 2."""
    ec, gamma, v1, v2, T = SCENES[scene]
    mu = 0.5
    f = 1.0 - 0.5 * gamma / mu * dt
    if scene.startswith("lin"):
        w = math.sqrt(2 * K / mu)
        u, _ = reference.linear_exact(T, w, gamma / mu, 0.0, v2 - v1)
        um, _ = reference.linear_exact(T, w / math.sqrt(f), gamma / mu / f, 0.0, v2 - v1)
        return abs(um - u) / 2
    true = reference.integrate(reference.PairModel(k=K, ec=ec, gamma=gamma), T, 0.0, v2 - v1, h=h)
    mod = reference.integrate(reference.PairModel(k=K / f, ec=ec, gamma=gamma / f), T, 0.0, v2 - v1, h=h)
    return abs(mod["u"] - true["u"]) / 2
