"""Section 7: physics of the RHEO SPH fluid (``fix rheo`` + ``pair_style rheo``) against analytic results.

* Poiseuille flow: the official deck's channel (status-1 wall atoms, ``fix addforce`` on the fluid),
  the measured velocity profile at times t against the analytic start-up solution of a channel of
  width H = 15 (walls midway between the last fluid row and the first wall row) and, at the end,
  against the steady parabola u(y) = f / (2 nu rho) ((H/2)^2 - y^2); the effective wall position of a
  fitted parabola.
* Hydrostatic column: a 2D column on a solid floor under ``fix gravity``; the pressure of
  ``compute rheo/property/atom pressure`` against rho0 g (h - y) as it settles.
* Momentum: a periodic fluid without walls or external force, total momentum against time with the
  default pair law (LAMMPS's single-volume form, not antisymmetric: RHEO_SPEC decision P1) and with
  ``conservative yes``.
* Rank agreement: the official poiseuille and dam-break decks (only ``run N`` changed) at 1, 2 and 4
  ranks, max difference of x, v and rho from the 1-rank run (worker jobs, :mod:`pshell.verify.worker`).

Every function here is collective; the runs use :class:`pshell.Simulation` on MPI.COMM_WORLD and
return gathered values broadcast to every rank.  Lengths, times, masses in lj units of the decks.
"""

import math
import os
import time

import numpy as np

from . import common

RHEO_REF = os.path.join(common.SHARED_REF, "rheo")
RANK_DECKS = {"poiseuille": os.path.join(RHEO_REF, "poiseuille", "in.rheo.poiseuille.short"),
              "dam-break": os.path.join(RHEO_REF, "dam-break", "in.rheo.dam.break.short")}
RANK_COUNTS = (1, 2, 4)
RANK_STEPS = 1000

# ---- deck text ---------------------------------------------------------------------------------------
# The official poiseuille deck (tests/data/lammps_shared/rheo/poiseuille), parameters as there.
POISEUILLE = """\
dimension 2
units lj
atom_style rheo
boundary p p p
comm_modify vel yes
region box block 0 20 -10 10 -0.01 0.01
create_box 2 box
lattice sq 1.0
region inner block INF INF -7.5 7.5 INF INF units box
region walls block INF INF -7.5 7.5 INF INF units box side out
create_atoms 2 region walls
create_atoms 1 region inner
group fluid type 1
group rig type 2
displace_atoms fluid random 0.1 0.1 0 135414 units box
mass * 1.0
set group all rheo/rho 1.0
set group all rheo/status 0
set group rig rheo/status 1
timestep 0.1
pair_style rheo 3.0 artificial/visc 1.0 rho/damp 0.15
pair_coeff * *
fix 1 all rheo 3.0 quintic 0 shift
fix 2 all rheo/viscosity * constant {eta}
fix 3 all rheo/pressure * linear
fix 4 rig setforce 0.0 0.0 0.0
fix 5 fluid addforce {fext} 0.0 0.0
fix 6 all enforce2d
thermo 0
run 0
"""
POIS = dict(eta=0.1, fext=1e-4, rho0=1.0, mass=1.0, half=7.5, dt=0.1)

# A column of fluid rows y = 0 .. {ny}-1 over a floor of three solid rows y = -3, -2, -1, periodic in x.
HYDROSTATIC = """\
dimension 2
units lj
atom_style rheo
boundary p f p
comm_modify vel yes
region box block 0 {nx} -3.5 {ytop} -0.01 0.01 units box
create_box 2 box
lattice sq 1.0
region fluid block INF INF -0.5 {yfl} INF INF units box
region floor block INF INF INF -0.5 INF INF units box
create_atoms 1 region fluid
create_atoms 2 region floor
group fluid type 1
group rig type 2
mass * 1.0
set group all rheo/rho 1.0
set group all rheo/status 0
set group rig rheo/status 1
{rows}timestep 0.1
pair_style rheo 3.0 artificial/visc 1.0 rho/damp 0.3
pair_coeff * *
fix 1 all rheo 3.0 quintic 0
fix 2 all rheo/viscosity * constant {eta}
fix 3 all rheo/pressure * linear
fix 4 all gravity {g} vector 0 -1 0
fix 5 rig setforce 0.0 0.0 0.0
fix 6 all enforce2d
compute p all rheo/property/atom pressure
thermo 0
run 0
"""
HYDRO = dict(nx=12, ny=24, g=1e-3, eta=1.0, rho0=1.0, cs=1.0)

# A periodic square of fluid, disordered positions, random velocities; no walls, no external force.
MOMENTUM = """\
dimension 2
units lj
atom_style rheo
boundary p p p
comm_modify vel yes
region box block 0 {n} 0 {n} -0.01 0.01 units box
create_box 1 box
lattice sq 1.0
create_atoms 1 region box
displace_atoms all random 0.2 0.2 0 4821 units box
mass * 1.0
set group all rheo/rho 1.0
set group all rheo/status 0
velocity all create 0.01 87287 loop geom
timestep 0.1
pair_style rheo 3.0 artificial/visc 1.0 rho/damp 0.3{extra}
pair_coeff * *
fix 1 all rheo 3.0 quintic 0{shift}
fix 2 all rheo/viscosity * constant 0.1
fix 3 all rheo/pressure * linear
fix 4 all enforce2d
thermo 0
run 0
"""
MOM = dict(n=16, nsteps=600, every=50)
MOMENTUM_CASES = {"default": (False, False), "conservative yes": (True, False),
                  "conservative yes, shift": (True, True)}      # (conservative, shift)


def _sim(text):
    from .. import Simulation
    return Simulation.from_text(text, log="none", screen=False)


def _gather(sim, names):
    """{name: array} of every atom sorted by id, on every rank."""
    out = {name: sim.gather(name) for name in names}
    return common.world().bcast(out)


# ---- Poiseuille -----------------------------------------------------------------------------------------
def poiseuille_exact(y, t, f, nu, a, nterms=200):
    """Start-up flow from rest of a channel -a < y < a, body force per mass f, kinematic viscosity nu:
    u = f/(2 nu) [(a^2 - y^2) - sum_k 4 (-1)^k / (a l_k^3) cos(l_k y) exp(-nu l_k^2 t)], l_k = (2k+1) pi/(2a).
    ``t = inf`` gives the steady parabola."""
    y = np.asarray(y, dtype=float)
    u = a * a - y * y
    if np.isfinite(t):
        for k in range(nterms):
            lk = (2 * k + 1) * math.pi / (2 * a)
            u = u - 4 * (-1) ** k / (a * lk ** 3) * np.cos(lk * y) * math.exp(-nu * lk * lk * t)
    return f / (2 * nu) * u


def bin_profile(y, vx, edges):
    """Mean y and mean vx of the atoms in each bin of ``edges`` (bins with atoms only)."""
    idx = np.digitize(y, edges) - 1
    ok = [(idx == b).any() for b in range(len(edges) - 1)]
    yb = np.array([y[idx == b].mean() for b in range(len(edges) - 1) if ok[b]])
    ub = np.array([vx[idx == b].mean() for b in range(len(edges) - 1) if ok[b]])
    return yb, ub


def poiseuille(nsteps=15000, every=1000):
    """The channel run in pieces of ``every`` steps: at each sample the row-binned fluid profile and its
    error (max over rows of |u - u_exact| / u_max, u_max = f a^2 / (2 nu)) against the start-up solution
    and against the steady parabola.  Returns the samples, the final profile, and the parabola fitted to
    it by least squares, u = c (a_eff^2 - y^2), whose a_eff is the effective wall position."""
    p = POIS
    nu = p["eta"] / p["rho0"]
    f = p["fext"] / p["mass"]
    a = p["half"]
    umax = f * a * a / (2 * nu)
    t0 = time.perf_counter()
    sim = _sim(POISEUILLE.format(eta=p["eta"], fext=p["fext"]))
    edges = np.arange(-7.5, 7.6, 1.0)       # one bin per fluid row of the square lattice
    samples = []
    try:
        for k in range(nsteps // every):
            sim.command(f"run {every}")
            g = _gather(sim, ("x", "v", "status"))
            fl = g["status"] & 1 == 0
            y, u = bin_profile(g["x"][fl, 1], g["v"][fl, 0], edges)
            t = (k + 1) * every * p["dt"]
            samples.append(dict(t=t, err_transient=float(np.abs(u - poiseuille_exact(y, t, f, nu, a)).max() / umax),
                                err_steady=float(np.abs(u - poiseuille_exact(y, math.inf, f, nu, a)).max() / umax)))
        vwall = float(np.abs(g["v"][~fl]).max())
    finally:
        sim.close()
    A = np.stack([np.ones_like(y), -y * y], axis=1)
    (c0, c), *_ = np.linalg.lstsq(A, u, rcond=None)
    a_eff = math.sqrt(c0 / c)
    return dict(samples=samples, y=y.tolist(), u=u.tolist(), umax=umax, a=a, nu=nu, f=f, a_eff=a_eff,
                nu_eff=f / (2 * c), vwall=vwall, wall=time.perf_counter() - t0, nsteps=nsteps, dt=p["dt"],
                natoms=len(g["status"]))


# ---- hydrostatic column -------------------------------------------------------------------------------
def hydrostatic_rows(ny, h, g, rho0, cs):
    """``set`` commands giving fluid row k (y = k) the density of the linear equation of state in
    hydrostatic balance, rho = rho0 (1 + g (h - k) / cs^2)."""
    return "".join(f"region row{k} block INF INF {k - 0.5} {k + 0.5} INF INF units box\n"
                   f"set region row{k} rheo/rho {rho0 * (1 + g * (h - k) / cs ** 2)!r}\n" for k in range(ny))


def hydrostatic(nsteps=3000, every=250, preset=True):
    """The column under gravity: at each sample the largest |p - rho0 g (h - y)| over the fluid atoms below
    the top three rows (the free surface's truncated kernel is excluded), relative to the floor pressure
    rho0 g h, with h the free surface (top row + dx/2), and the fluid's kinetic energy.  ``preset``: start
    from the hydrostatic density of every row (else from rho0 everywhere, which rings as a standing sound
    wave).  At the end the pressure of every fluid atom against its y and a straight line fitted to it
    below the top three rows (slope -rho0 g_fit, zero at h_fit)."""
    p = HYDRO
    ny = p["ny"]
    h = ny - 0.5
    t0 = time.perf_counter()
    rows = hydrostatic_rows(ny, h, p["g"], p["rho0"], p["cs"]) if preset else ""
    sim = _sim(HYDROSTATIC.format(nx=p["nx"], ytop=ny + 10, yfl=ny - 0.5, eta=p["eta"], g=p["g"], rows=rows))
    pfloor = p["rho0"] * p["g"] * h
    samples = []
    try:
        for k in range(nsteps // every + 1):
            if k:
                sim.command(f"run {every}")
            g = _gather(sim, ("x", "v", "status", "mass", "c_p"))
            fl = g["status"] & 1 == 0
            y, pr = g["x"][fl, 1], g["c_p"][fl]
            inner = y < h - 3.0
            ke = 0.5 * float((g["mass"][fl] * (g["v"][fl] ** 2).sum(axis=1)).sum())
            samples.append(dict(t=k * every * 0.1,
                                err=float(np.abs(pr[inner] - p["rho0"] * p["g"] * (h - y[inner])).max() / pfloor),
                                ke=ke, vmax=float(np.abs(g["v"][fl]).max())))
    finally:
        sim.close()
    A = np.stack([np.ones_like(y[inner]), y[inner]], axis=1)
    (b, m), *_ = np.linalg.lstsq(A, pr[inner], rcond=None)
    return dict(samples=samples, y=y.tolist(), p=pr.tolist(), h=h, g=p["g"], rho0=p["rho0"], pfloor=pfloor,
                g_fit=float(-m / p["rho0"]), h_fit=float(-b / m), wall=time.perf_counter() - t0, nsteps=nsteps,
                natoms=len(g["status"]), ytop=float(y.max()), preset=preset)


# ---- momentum -------------------------------------------------------------------------------------------
def momentum(conservative, shift=False, nsteps=MOM["nsteps"], every=MOM["every"]):
    """Total momentum sum m v of the periodic fluid every ``every`` steps (2D: x and y), with the
    default pair law or ``conservative yes``, with or without ``fix rheo ... shift`` (whose velocity
    update v += dt vshift . grad v is LAMMPS's and conserves nothing); its largest drift |P(t) - P(0)|,
    also relative to sum m |v| at the start."""
    t0 = time.perf_counter()
    sim = _sim(MOMENTUM.format(n=MOM["n"], extra=" conservative yes" if conservative else "",
                               shift=" shift" if shift else ""))
    series = []
    try:
        for k in range(nsteps // every + 1):
            if k:
                sim.command(f"run {every}")
            g = _gather(sim, ("v", "mass"))
            P = (g["mass"][:, None] * g["v"]).sum(axis=0)[:2]
            if k == 0:
                scale = float((g["mass"] * np.linalg.norm(g["v"], axis=1)).sum())
                P0 = P
            series.append(dict(step=k * every, dPx=float(P[0] - P0[0]), dPy=float(P[1] - P0[1])))
    finally:
        sim.close()
    drift = max(math.hypot(s["dPx"], s["dPy"]) for s in series)
    return dict(series=series, scale=scale, drift=drift, rel_drift=drift / scale, natoms=len(g["mass"]),
                wall=time.perf_counter() - t0)


# ---- rank agreement (worker jobs) ---------------------------------------------------------------------
def deck_with_run(path, nsteps):
    """The deck's text with its last ``run N`` replaced by ``run nsteps`` (the only change)."""
    lines = open(path).read().splitlines()
    runs = [i for i, line in enumerate(lines) if line.split()[:1] == ["run"]]
    if not runs:
        raise RuntimeError(f"{path}: expected a run command")
    lines[runs[-1]] = f"run {int(nsteps)}"
    return "\n".join(lines) + "\n"


def rank_job(example, nsteps=RANK_STEPS):
    """Worker job: the official deck ``example`` run ``nsteps`` steps; x (unwrapped), v, rho of every atom
    sorted by id (lists, the same on every rank)."""
    sim = _sim(deck_with_run(RANK_DECKS[example], nsteps))
    try:
        g = {"id": sim.gather("id"), "x": sim.gather("x"), "image": sim.gather("image"), "v": sim.gather("v"),
             "rho": sim.gather("rho")}
        prd = sim.engine.box.prd
    finally:
        sim.close()
    g = common.world().bcast(g)
    x = g["x"] + g["image"] * np.asarray(prd)
    return dict(id=g["id"].tolist(), x=x.tolist(), v=g["v"].tolist(), rho=g["rho"].tolist())


def rank_collect(log=print):
    """Both decks at 1, 2 and 4 ranks (one worker launch per rank count): max |dx|, |dv|, |drho| against 1 rank."""
    runs, walls = {}, {}
    for n in RANK_COUNTS:
        jobs = [dict(name=ex, func="pshell.verify.fluid:rank_job", kwargs=dict(example=ex)) for ex in RANK_DECKS]
        res, wall = common.launch(jobs, n, label="fluid-ranks")
        for r in res:
            if r["result"] is None:
                raise RuntimeError(f"{r['name']} at {n} ranks: {r['error']}")
            runs[(r["name"], n)] = r["result"]
            walls[(r["name"], n)] = r["wall"]
        log(f"  fluid ranks: both decks at {n} ranks in {wall:.1f} s")
    out = {}
    for ex in RANK_DECKS:
        ref = runs[(ex, 1)]
        rows = {}
        for n in RANK_COUNTS:
            r = runs[(ex, n)]
            same = r["id"] == ref["id"]
            rows[n] = dict(ids=same, wall=walls[(ex, n)], **{
                f"max_d{k}": float(np.abs(np.array(r[k]) - np.array(ref[k])).max()) if same else float("nan")
                for k in ("x", "v", "rho")})
        out[ex] = dict(rows=rows, natoms=len(ref["id"]), nsteps=RANK_STEPS)
    return out


# ---- all of it ----------------------------------------------------------------------------------------
def collect(log=print):
    out = {}
    with common.scratch(prefix="pshell-verify-fluid-"):
        out["poiseuille"] = poiseuille()
        log(f"  fluid: Poiseuille in {out['poiseuille']['wall']:.1f} s")
        out["hydrostatic"] = hydrostatic()
        log(f"  fluid: hydrostatic column in {out['hydrostatic']['wall']:.1f} s")
        out["momentum"] = {case: momentum(*MOMENTUM_CASES[case]) for case in MOMENTUM_CASES}
        log("  fluid: momentum of both pair laws in "
            f"{sum(m['wall'] for m in out['momentum'].values()):.1f} s")
    out["ranks"] = rank_collect(log)
    return out
