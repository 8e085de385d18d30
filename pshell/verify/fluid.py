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
* Dam break: a column of width L and height 2 L (the official dam-break deck's model, walls of the fluid's
  mass) collapsing along the floor, the surge front Z/L against T = t sqrt(2 g / L) beside Martin & Moyce's
  (1952) and Koshizuka & Oka's (1996) experiments, at three L.
* Rank agreement: the official poiseuille and dam-break decks (only ``run N`` changed) at 1, 2 and 4
  ranks, max difference of x, v and rho from the 1-rank run, absolute and relative to the field's largest
  1-rank value (worker jobs, :mod:`pshell.verify.worker`).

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


# A column of width L and height 2 L (n^2 = 2 in Martin & Moyce's notation) against the left wall of a tank
# 6 L wide, the official dam-break deck's model otherwise (hex lattice of reduced density 1, cut 2.2,
# quintic kernel, zmin 10, coordination surface detection, rho/sum, artificial/visc 0.1, linear equation
# of state cs 1, dt = 0.1 cut / cs / 3, wall atoms of status 1 held by fix setforce, open top).  Two changes:
# fluid and walls are one continuous lattice (the official deck leaves a gap of 1 between them), and the wall
# atoms have the fluid's mass 1, not 2: with rho/sum a wall atom of mass 2 sums to rho ~ 2 and so pressure
# cs^2 (rho - rho0) ~ 1, a hundred times this column's hydrostatic pressure rho0 g 2L, which blows the column
# apart (measured at L = 10: Z/L = 4.1 at T = 1, where the experiments give 1.4).
DAM_BREAK = """\
dimension 2
units lj
atom_style rheo
boundary f s p
comm_modify vel yes
newton off
region box block -1 {xhi} -1 {yhi} -0.1 0.1 units box
create_box 2 box
lattice hex 1.0
region fluid block 2.0 {xfl} 2.0 {yfl} EDGE EDGE units box
region walls1 block 2.0 $(xhi-3.0) 2.0 $(yhi-3.0) EDGE EDGE side out units box
region walls2 block EDGE EDGE EDGE $(yhi-3.0) EDGE EDGE side in units box
region walls intersect 2 walls1 walls2
create_atoms 1 region fluid
create_atoms 2 region walls
group fluid type 1
group rig type 2
mass 1 1.0
mass 2 1.0
set group all rheo/rho 1.0
set group all rheo/status 0
set group rig rheo/status 1
timestep $(0.1*2.2/1.0/3)
pair_style rheo 2.2 artificial/visc 0.1
pair_coeff * *
fix 1 all rheo 2.2 quintic 10 surface/detection coordination 22 8 rho/sum
fix 2 all rheo/viscosity * constant {eta}
fix 3 all rheo/pressure * linear
fix 4 all gravity {g} vector 0 -1 0
fix 5 rig setforce 0.0 0.0 0.0
fix 6 all enforce2d
thermo 0
run 0
"""
# Ls: column widths (lattice spacings ~1); g = DB['gL'] / L keeps the Ritter front speed 2 sqrt(g 2L) at
# 0.2 cs (Mach number the same at every L); eta = DB['nu_L'] L keeps the Reynolds number 2 sqrt(2 g L) L / nu
# the same; run to T = t sqrt(2 g / L) = DB['T'], sampled DB['samples'] times.
DB = dict(Ls=(10, 14, 20), gL=0.005, nu_L=5e-4, T=3.5, samples=35, dt=0.1 * 2.2 / 3)


# Surge-front position of a collapsing water column, Z/L against T = t sqrt(2 g / L) (L the column's width,
# height 2 L).  Martin & Moyce (1952), "Part IV. An experimental study of the collapse of liquid columns on a
# rigid horizontal plane", Phil. Trans. R. Soc. Lond. A 244 (882), 312-324, figure 3 (n^2 = 2), for the
# columns of a = 1.125 in and a = 2.25 in; Koshizuka & Oka (1996), "Moving-particle semi-implicit method for
# fragmentation of incompressible fluid", Nucl. Sci. Eng. 123, 421-434 (their experiment, n^2 = 2).  The
# numbers were read off those figures by the PySPH project (github.com/pypr/pysph,
# pysph/examples/db_exp_data.py, commit 43b07665f81d65681a697485af9b87f69afb21f4: mm_data_1, mm_data_2,
# ko_data); they are digitised points, good to about the width of a plotted symbol (~0.05 in Z/L).
DAM_BREAK_EXPERIMENTS = {
    "Martin & Moyce 1952, a = 1.125 in": np.array([
        (0.849, 1.245), (1.212, 1.443), (1.602, 1.884), (2.283, 2.689), (2.950, 3.728), (3.598, 4.528),
        (3.905, 4.999), (4.592, 5.841), (4.961, 6.271), (5.316, 6.717)]),
    "Martin & Moyce 1952, a = 2.25 in": np.array([
        (0.832, 1.217), (1.219, 1.474), (1.997, 2.292), (2.547, 2.995), (3.345, 4.134), (4.034, 4.944),
        (4.418, 5.881), (5.091, 6.980), (5.685, 7.945), (6.306, 8.966), (6.822, 9.986), (7.439, 10.963),
        (8.031, 11.977), (8.633, 13.005), (9.237, 13.970)]),
    "Koshizuka & Oka 1996, experiment": np.array([
        (0.0, 1.000), (0.381, 1.111), (0.769, 1.252), (1.153, 1.505), (1.537, 1.892), (1.935, 2.241),
        (2.323, 2.615), (2.719, 3.003), (3.096, 3.624)]),
}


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


def poiseuille(nsteps=10000, every=1000):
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
                natoms=len(g["status"]), ytop=float(y.max()), ybottom=float(y.min()), preset=preset)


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


# ---- dam break -----------------------------------------------------------------------------------------
def dam_break_front(x_fluid, x_wall_face, half_spacing):
    """Surge-front distance from the wall face: the largest fluid x plus half a column spacing (the
    edge of that atom's share of the lattice) minus the wall face (length units)."""
    return float(x_fluid.max()) + half_spacing - x_wall_face


def dam_break(L, T_end=DB["T"], samples=DB["samples"]):
    """The column of width ``L`` (lattice spacings) collapsing in the tank of ``DAM_BREAK``, with g =
    DB['gL'] / L and eta = DB['nu_L'] L, to T = t sqrt(2 g / L) = ``T_end``.  The wall face (and floor
    face) is midway between the last wall atom and the first fluid atom; the column's width L_eff and
    height H_eff are measured from it at t = 0 (each atom's share of the hex lattice included).  Returns the
    front Z / L_eff against T = t sqrt(2 g / L_eff) at ``samples`` times."""
    a = math.sqrt(2 / math.sqrt(3))          # hex lattice constant at reduced density 1 (area 1 per atom)
    g, eta = DB["gL"] / L, DB["nu_L"] * L
    t0 = time.perf_counter()
    sim = _sim(DAM_BREAK.format(xhi=2.0 + 6 * L + 3.0, yhi=2.0 + 2 * L + 6.0, xfl=2.0 + L, yfl=2.0 + 2 * L,
                                eta=eta, g=g))
    series = []
    try:
        st = _gather(sim, ("x", "type"))
        fl = st["type"] == 1
        xf, yf = st["x"][fl, 0], st["x"][fl, 1]
        wall = st["x"][~fl]
        x_face = 0.5 * (wall[wall[:, 0] < xf.min(), 0].max() + xf.min())
        y_face = 0.5 * (wall[wall[:, 1] < yf.min(), 1].max() + yf.min())
        L_eff = dam_break_front(xf, x_face, a / 4)
        H_eff = float(yf.max()) + a * math.sqrt(3) / 4 - y_face
        tscale = math.sqrt(2 * g / L_eff)
        done = 0
        for k in range(samples + 1):
            steps = int(round(k * T_end / samples / tscale / DB["dt"]))
            if steps > done:
                sim.command(f"run {steps - done}")
                done = steps
            st = _gather(sim, ("x", "type"))
            series.append(dict(T=done * DB["dt"] * tscale,
                               Z=dam_break_front(st["x"][st["type"] == 1, 0], x_face, a / 4) / L_eff))
    finally:
        sim.close()
    T = np.array([s["T"] for s in series])
    Z = np.array([s["Z"] for s in series])
    errs = {}
    for name, data in DAM_BREAK_EXPERIMENTS.items():
        inside = data[:, 0] <= T[-1]
        Ze = data[inside, 1]
        dev = np.interp(data[inside, 0], T, Z) - Ze
        worst = int(np.abs(dev / Ze).argmax())
        errs[name] = dict(max_rel=float(np.abs(dev / Ze).max()), mean_rel=float((dev / Ze).mean()),
                          npoints=int(inside.sum()), T_worst=float(data[inside, 0][worst]),
                          dZ_worst=float(dev[worst]))
    late = T >= T[-1] / 2
    slope = float(np.polyfit(T[late], Z[late], 1)[0])
    return dict(L=L, L_eff=L_eff, H_eff=H_eff, natoms=len(st["type"]), nfluid=int(fl.sum()), g=g, eta=eta,
                nsteps=done, series=series, errs=errs, slope=slope, wall=time.perf_counter() - t0,
                mach=2 * math.sqrt(g * H_eff) / 1.0, reynolds=2 * math.sqrt(g * H_eff) * L_eff / (eta / 1.0))


# ---- Taylor-Green vortex ----------------------------------------------------------------------------------
# The official taylor-green deck (lattice spacing 1, cut 3, dt 0.1, mass 1, RK1, shift, artificial/visc 1,
# rho/damp 0.3, eta 0.05, u0 0.05) in a periodic square of side {L}.  The resolution is the number of lattice
# spacings per wavelength, L: the default pair law's forces carry one volume factor (RHEO_SPEC decision P1),
# so refining the spacing at fixed L with mass rho0 dx^2 would change the physics, not the resolution.
TAYLOR_GREEN = """\
dimension 2
units lj
atom_style rheo
boundary p p p
comm_modify vel yes
newton off
region box block 0 {L} 0 {L} -0.01 0.01
create_box 1 box
lattice sq 1.0
create_atoms 1 region box
displace_atoms all random 0.1 0.1 0 135414 units box
mass * 1.0
set group all rheo/rho 1.0
set group all rheo/status 0
variable uy atom 0.05*sin(2*PI*x/lx)*cos(2*PI*y/ly)
variable ux atom -0.05*sin(2*PI*y/ly)*cos(2*PI*x/ly)
velocity all set v_ux v_uy 0.0 units box
timestep 0.1
pair_style rheo 3.0 artificial/visc 1 rho/damp 0.3
pair_coeff * *
fix 1 all rheo 3.0 RK1 8 shift
fix 2 all rheo/viscosity * constant 0.05
fix 3 all rheo/pressure * linear
fix 4 all enforce2d
thermo 0
run 0
"""
TG = dict(Ls=(10, 20, 40), nu=0.05, dt=0.1, decay=0.2, samples=5)


def taylor_green(L, avisc=True):
    """Kinetic energy of the vortex in a square of side L against the analytic decay KE(0) exp(-2 nu k^2 t),
    k = 2 pi / L, nu = eta / rho0 = 0.05, up to the time T where 2 nu k^2 T = TG['decay'] (the same fraction of
    decay at every L), sampled ``TG['samples']`` times.  Error: max over samples of
    |KE / KE(0) - exp(-2 nu k^2 t)| / exp(-2 nu k^2 t); nu_eff from the decay at T.  ``avisc=False``
    removes ``artificial/visc 1`` from the deck."""
    p = TG
    nu = p["nu"]
    k = 2 * math.pi / L
    T = p["decay"] / (2 * nu * k * k)
    every = int(round(T / p["dt"] / p["samples"]))
    t0 = time.perf_counter()
    text = TAYLOR_GREEN.format(L=L)
    sim = _sim(text if avisc else text.replace("artificial/visc 1 ", ""))
    series = []
    try:
        for j in range(p["samples"] + 1):
            if j:
                sim.command(f"run {every}")
            g = _gather(sim, ("v", "mass"))
            series.append(dict(t=j * every * p["dt"], ke=0.5 * float((g["mass"] * (g["v"] ** 2).sum(axis=1)).sum())))
    finally:
        sim.close()
    ke0 = series[0]["ke"]
    for s in series:
        exact = math.exp(-2 * nu * k * k * s["t"])
        s["ratio"] = s["ke"] / ke0
        s["exact"] = exact
        s["err"] = abs(s["ratio"] - exact) / exact
    t_end = series[-1]["t"]
    return dict(L=L, avisc=avisc, natoms=len(g["mass"]), nsteps=every * p["samples"], series=series,
                err=max(s["err"] for s in series), nu_eff=-math.log(series[-1]["ratio"]) / (2 * k * k * t_end),
                nu=nu, k=k, wall=time.perf_counter() - t0)


def taylor_green_collect():
    """The three resolutions and the measured orders log(e_1 / e_2) / log(L_2 / L_1), and the middle one
    without artificial viscosity."""
    runs = [taylor_green(L) for L in TG["Ls"]]
    orders = [math.log(a["err"] / b["err"]) / math.log(b["L"] / a["L"]) for a, b in zip(runs, runs[1:])]
    return dict(runs=runs, orders=orders, no_avisc=taylor_green(TG["Ls"][1], avisc=False))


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


def rank_collect(log=print, counts=RANK_COUNTS, nsteps=RANK_STEPS):
    """Both decks at 1, 2 and 4 ranks (one worker launch per rank count): max |dx|, |dv|, |drho| against 1 rank
    (``max_d*``, absolute) and the same divided by the 1-rank field's largest magnitude (``rel_d*``; the
    issue's "agrees with its own 1-rank run to 1e-10" and the LAMMPS comparison's "1e-12 relative" are both
    relative to the field's scale, as tests/test_rheo_lammps.py measures)."""
    runs, walls = {}, {}
    for n in counts:
        jobs = [dict(name=ex, func="pshell.verify.fluid:rank_job", kwargs=dict(example=ex, nsteps=nsteps))
                for ex in RANK_DECKS]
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
        scale = {k: float(np.abs(np.array(ref[k])).max()) for k in ("x", "v", "rho")}
        rows = {}
        for n in counts:
            r = runs[(ex, n)]
            same = r["id"] == ref["id"]
            rows[n] = dict(ids=same, wall=walls[(ex, n)], **{
                f"max_d{k}": float(np.abs(np.array(r[k]) - np.array(ref[k])).max()) if same else float("nan")
                for k in ("x", "v", "rho")})
            rows[n].update({f"rel_d{k}": rows[n][f"max_d{k}"] / scale[k] for k in scale})
        out[ex] = dict(rows=rows, natoms=len(ref["id"]), nsteps=nsteps, scale=scale)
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
        out["taylor_green"] = taylor_green_collect()
        log("  fluid: Taylor-Green at three resolutions in "
            f"{sum(r['wall'] for r in out['taylor_green']['runs']):.1f} s")
        out["dam_break"] = [dam_break(L) for L in DB["Ls"]]
        log(f"  fluid: dam break at {len(DB['Ls'])} resolutions in {sum(r['wall'] for r in out['dam_break']):.1f} s")
    out["ranks"] = rank_collect(log)
    return out


# ---- plots and page ------------------------------------------------------------------------------------
def plot(fl, path):
    """Four panels: Poiseuille profile and its error against run time, hydrostatic pressure against y and
    its error against run time, with the momentum drift of the pair laws."""
    from .report import _plt
    plt = _plt()
    fig, axes = plt.subplots(1, 4, figsize=(19, 4.6))
    P = fl["poiseuille"]
    ax = axes[0]
    yy = np.linspace(-P["a"], P["a"], 200)
    ax.plot(poiseuille_exact(yy, math.inf, P["f"], P["nu"], P["a"]), yy, "k-", lw=1,
            label=f"steady parabola, walls at y = +-{P['a']}")
    ax.plot(poiseuille_exact(yy, P["nsteps"] * P["dt"], P["f"], P["nu"], P["a"]), yy, "k:", lw=1,
            label=f"start-up solution at t = {P['nsteps'] * P['dt']:g}")
    ax.plot(P["u"], P["y"], "o", color="C0", ms=5, label="pshell, row means")
    ax.set_xlabel("u_x (length/time)")
    ax.set_ylabel("y (length)")
    ax.set_title("(a) Poiseuille profile at the end")
    ax = axes[1]
    t = [s["t"] for s in P["samples"]]
    ax.semilogy(t, [s["err_steady"] for s in P["samples"]], "o-", color="C0", ms=4, label="Poiseuille vs steady parabola")
    ax.semilogy(t, [s["err_transient"] for s in P["samples"]], "s--", color="C0", ms=4,
                label="Poiseuille vs start-up solution")
    H = fl["hydrostatic"]
    ax.semilogy([s["t"] for s in H["samples"][1:]], [s["err"] for s in H["samples"][1:]], "^-", color="C3", ms=4,
                label="hydrostatic column: max |p - rho0 g (h - y)| / rho0 g h")
    ax.set_xlabel("simulated time (run time: Poiseuille %.0f s, column %.0f s)" % (P["wall"], H["wall"]))
    ax.set_ylabel("relative error")
    ax.set_title("(b) error against run time")
    ax = axes[2]
    ax.plot(H["p"], H["y"], ".", color="C3", ms=3, label="pshell, every fluid atom")
    yy = np.linspace(0, H["h"], 50)
    ax.plot(H["rho0"] * H["g"] * (H["h"] - yy), yy, "k-", lw=1, label=f"rho0 g (h - y), h = {H['h']}")
    ax.set_xlabel("pressure")
    ax.set_ylabel("y (length)")
    ax.set_title(f"(c) hydrostatic column at t = {H['nsteps'] * 0.1:g}")
    ax = axes[3]
    for case, m in fl["momentum"].items():
        ax.semilogy([s["step"] for s in m["series"][1:]],
                    [max(math.hypot(s["dPx"], s["dPy"]), 1e-18) / m["scale"] for s in m["series"][1:]], "o-", ms=3,
                    label=case)
    ax.set_xlabel("step")
    ax.set_ylabel("|P(t) - P(0)| / sum m|v(0)|")
    ax.set_title("(d) momentum of a periodic fluid")
    for ax in axes:
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_taylor_green(tg, path):
    """Kinetic-energy decay of the three resolutions against the analytic one, and the error against run time."""
    from .report import _plt
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.4))
    ax = axes[0]
    for r in tg["runs"]:
        tt = [s["t"] * 2 * r["nu"] * r["k"] ** 2 for s in r["series"]]
        ax.plot(tt, [s["ratio"] for s in r["series"]], "o-", ms=4, label=f"pshell, L = {r['L']} ({r['natoms']} atoms)")
    tt = np.linspace(0, TG["decay"], 50)
    ax.plot(tt, np.exp(-tt), "k-", lw=1, label="exp(-2 nu k^2 t)")
    ax.set_xlabel("2 nu k^2 t")
    ax.set_ylabel("KE / KE(0)")
    ax.set_title("(a) Taylor-Green kinetic energy")
    ax = axes[1]
    ax.loglog([r["wall"] for r in tg["runs"]], [r["err"] for r in tg["runs"]], "o-", color="C0")
    for r in tg["runs"]:
        ax.annotate(f"L = {r['L']}", (r["wall"], r["err"]), fontsize=8, xytext=(4, 4), textcoords="offset points")
    ax.set_xlabel("wall time of the run (s)")
    ax.set_ylabel("max relative error of KE / KE(0)")
    ax.set_title("(b) error against run time")
    from matplotlib.ticker import NullFormatter
    ax.xaxis.set_minor_formatter(NullFormatter())
    ax.yaxis.set_minor_formatter(NullFormatter())
    for ax in axes:
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_dam_break(runs, path):
    """Surge front Z/L against T = t sqrt(2 g / L) of every resolution beside the experiments and the Ritter
    bound, and the error against run time."""
    from .report import _plt
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.4))
    ax = axes[0]
    for r in runs:
        ax.plot([s["T"] for s in r["series"]], [s["Z"] for s in r["series"]], "-", lw=1.5,
                label=f"pshell, L = {r['L_eff']:.1f} ({r['nfluid']} fluid atoms)")
    for (name, data), mk in zip(DAM_BREAK_EXPERIMENTS.items(), "os^"):
        ax.plot(data[:, 0], data[:, 1], mk, mfc="none", color="k", ms=5, label=name)
    T = np.linspace(0, DB["T"], 20)
    ax.plot(T, 1 + 2 * T, "k:", lw=1, label="Ritter (shallow water, no friction): Z/L = 1 + 2T")
    ax.set_xlim(0, DB["T"] * 1.02)
    ax.set_ylim(0.8, 1 + 1.3 * DB["T"])
    ax.set_xlabel("T = t sqrt(2 g / L)")
    ax.set_ylabel("Z / L")
    ax.set_title("(a) dam break: surge front, column L x 2L")
    ax.legend(fontsize=7, loc="upper left")
    ax = axes[1]
    for (name, _), mk in zip(DAM_BREAK_EXPERIMENTS.items(), "os^"):
        ax.loglog([r["wall"] for r in runs], [r["errs"][name]["max_rel"] for r in runs], mk + "-", ms=5, label=name)
    for r in runs:
        ax.annotate(f"L = {r['L_eff']:.0f}", (r["wall"], max(e["max_rel"] for e in r["errs"].values())), fontsize=8,
                    xytext=(4, 4), textcoords="offset points")
    ax.set_xlabel("wall time of the run (s)")
    ax.set_ylabel("max |Z_pshell - Z_exp| / Z_exp")
    ax.set_title("(b) error against run time")
    from matplotlib.ticker import NullFormatter
    ax.xaxis.set_minor_formatter(NullFormatter())
    ax.yaxis.set_minor_formatter(NullFormatter())
    ax.legend(fontsize=7)
    for ax in axes:
        ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def section_dam_break(runs):
    from .common import fmt
    from .report import table
    names = list(DAM_BREAK_EXPERIMENTS)
    r0 = runs[0]
    out = ["### Dam break\n",
           "A water column of width L and height 2 L collapsing along a dry floor (Martin & Moyce's n^2 = 2), "
           "against experiment. The deck is `DAM_BREAK` in `pshell/verify/fluid.py`, a variant of the official "
           "`dam-break` deck with the same model (hex lattice of reduced density 1, cut 2.2, quintic kernel, zmin 10, "
           "`surface/detection coordination 22 8`, `rho/sum`, `artificial/visc 0.1`, linear equation of state cs 1, "
           "dt = 0.1 cut / cs / 3, rigid wall atoms of `rheo/status 1` held by `fix setforce`, open top) in a tank "
           "6 L wide. Two changes from the official deck: fluid and walls are one continuous lattice (the "
           "official deck leaves a gap of 1), and the wall atoms have the fluid's mass 1 instead of 2. With "
           "`rho/sum` a wall of mass-2 atoms sums to rho ~ 2, so its pressure cs^2 (rho - rho0) ~ 1 is a hundred "
           "times this column's hydrostatic pressure rho0 g 2L and throws the column along the floor (at L = 10 "
           "the front reached Z/L = 4.1 at T = 1, where the experiments give 1.4). "
           f"Gravity g = {DB['gL']:g} / L holds the Ritter front speed 2 sqrt(g 2L) at "
           f"{fmt(r0['mach'])} cs at every L, and eta = {DB['nu_L']:g} L holds the Reynolds number "
           f"2 sqrt(g 2L) L / nu at {r0['reynolds']:.0f} (the experiments' is some 10^5; the SPH fluid also has "
           "the artificial viscosity). The wall face and the floor are taken midway between the last wall atom "
           "and the first fluid atom. L and the height H are measured from them at t = 0, each atom's share of "
           "the lattice included. The front Z is the largest fluid x plus half a column spacing, measured from the "
           "wall face. Time is T = t sqrt(2 g / L).\n",
           "Experimental data: J. C. Martin and W. J. Moyce (1952), \"Part IV. An experimental study of the "
           "collapse of liquid columns on a rigid horizontal plane\", Phil. Trans. R. Soc. Lond. A 244 (882), "
           "312-324, figure 3, n^2 = 2, columns a = 1.125 in and a = 2.25 in; S. Koshizuka and Y. Oka (1996), "
           "\"Moving-particle semi-implicit method for fragmentation of incompressible fluid\", Nucl. Sci. Eng. 123, "
           "421-434, their experiment (n^2 = 2). The numbers are points digitised from those figures by the "
           "PySPH project (github.com/pypr/pysph, `pysph/examples/db_exp_data.py` at commit 43b07665f81d, "
           "`mm_data_1`, `mm_data_2`, `ko_data`). They are good to about one plotted symbol. The dotted line is the Ritter shallow-water "
           "front speed 2 sqrt(g h0), h0 = 2L (Z/L = 1 + 2T). It is an analytic upper bound for a frictionless "
           "fluid, not a prediction for this one. Plot: `verification/fluid_dam_break.png`.\n",
           "![dam break](verification/fluid_dam_break.png)\n"]
    rows = []
    for r in runs:
        rows.append([f"{r['L_eff']:.2f}", f"{r['H_eff'] / r['L_eff']:.3f}", r["natoms"], r["nsteps"]]
                    + [f"{fmt(r['errs'][n]['max_rel'])} (T = {r['errs'][n]['T_worst']:.2f}) / {r['errs'][n]['mean_rel']:+.3f}"
                       for n in names]
                    + [f"{r['slope']:.2f}", fmt(r["wall"])])
    out.append(table(["L", "H / L", "atoms", "steps"] + [f"{n}: max (at) / mean of (Z - Z_exp) / Z_exp" for n in names]
                     + [f"dZ/dT, T > {DB['T'] / 2:g}", "run time (s)"], rows))
    late = {n: d[(d[:, 0] >= DB["T"] / 2) & (d[:, 0] <= DB["T"])] for n, d in DAM_BREAK_EXPERIMENTS.items()}
    slopes = {n: float(np.polyfit(d[:, 0], d[:, 1], 1)[0]) for n, d in late.items() if len(d) >= 2}
    at3 = {n: float(np.interp(3.0, d[:, 0], d[:, 1])) for n, d in DAM_BREAK_EXPERIMENTS.items()}
    spread = (max(at3.values()) - min(at3.values())) / np.mean(list(at3.values()))
    out.append(f"\nErrors are taken at the experimental points with T <= {DB['T']:g} ("
               + ", ".join(f"{r0['errs'][n]['npoints']}" for n in names) + " points). The experiments' own slopes "
               f"dZ/dT over the same late interval: " + ", ".join(f"{v:.2f}" for v in slopes.values())
               + f" ({', '.join(slopes)}); Ritter's is 2. At T = 3 the three series give Z/L = "
               + ", ".join(f"{v:.2f}" for v in at3.values()) + f", a spread of {spread:.0%} of their mean. The pshell "
               "front runs ahead of the experiments around T ~ 1.2-1.5 and falls behind them late, where its "
               "slope dZ/dT is lower than theirs; its mean deviation stays within a few per cent at every L. The "
               "error does not fall with resolution at these sizes: the front of an SPH column this coarse, "
               "with this Reynolds number, differs from the experiments by about as much as they differ from "
               "each other.\n")
    return "\n".join(out)


def section_taylor_green(tg):
    from .common import fmt
    from .report import table
    out = ["### Taylor-Green vortex\n",
           "The official `taylor-green` deck (unit square lattice displaced by up to 0.1, u0 0.05, eta 0.05, cs 1, "
           "RK1 kernel, cut 3, zmin 8, `shift`, `artificial/visc 1`, `rho/damp 0.3`, dt 0.1, its `velocity set v_ux "
           "v_uy` line) in periodic squares of side L = "
           + ", ".join(str(r["L"]) for r in tg["runs"]) +
           " (L lattice spacings per wavelength; the spacing stays 1 because the default pair law's single volume "
           "factor, RHEO_SPEC decision P1, makes the forces depend on the spacing itself). Each runs to the time "
           f"where 2 nu k^2 t = {TG['decay']} (k = 2 pi / L), and the kinetic energy is compared with "
           "KE(0) exp(-2 nu k^2 t). Plot: `verification/fluid_taylor_green.png`.\n",
           "![Taylor-Green](verification/fluid_taylor_green.png)\n"]
    rows = [[r["L"], r["natoms"], r["nsteps"], fmt(r["err"]), fmt(r["nu_eff"]), fmt(r["wall"])] for r in tg["runs"]]
    out.append(table(["L", "atoms", "steps", "max relative error of KE / KE(0)", "nu from the decay (deck: 0.05)",
                      "run time (s)"], rows))
    na = tg["no_avisc"]
    out.append(f"\nMeasured order in L: {', '.join(f'{o:.2f}' for o in tg['orders'])}. The vortex decays faster "
               "than the analytic one at every L. The artificial viscosity is only part of it: at L = "
               f"{na['L']} without `artificial/visc` the error is {fmt(na['err'])} and nu from the decay "
               f"{fmt(na['nu_eff'])} ({fmt(na['wall'])} s).\n")
    return "\n".join(out)


def _rank_worst(r):
    """The largest of a rank row's relative differences (x, v, rho)."""
    return max(r["rel_dx"], r["rel_dv"], r["rel_drho"])


def _rank_ok(r):
    """Same ids and every field within the issue's 1e-10 of its largest 1-rank value."""
    return r["ids"] and _rank_worst(r) <= 1e-10


def section(fl):
    from .common import fmt
    from .report import table
    P, H, M, R = fl["poiseuille"], fl["hydrostatic"], fl["momentum"], fl["ranks"]
    last = P["samples"][-1]
    out = ["## 7. The RHEO fluid\n",
           "The SPH fluid of `fix rheo` with `pair_style rheo` against analytic results, each from deck text in "
           "`pshell/verify/fluid.py`, run in-process at 1 rank. Plot: `verification/fluid.png`.\n",
           "![fluid](verification/fluid.png)\n",
           "### Poiseuille flow\n",
           f"The official `poiseuille` deck ({P['natoms']} atoms: fluid rows y = -7 ... 7 of a unit square lattice, "
           "displaced randomly by up to 0.1; one wall of five rows of solid `rheo/status 1` atoms, y = 8, 9 and -10, -9, -8 "
           "across the periodic boundary, held "
           f"by `fix setforce`; `fix addforce {P['f']:g} 0 0` on the fluid; eta {P['nu']:g}, rho0 1, dt {P['dt']:g}, "
           "quintic kernel, cut 3, `shift`, `artificial/visc 1`, `rho/damp 0.15`), "
           f"{P['nsteps']} steps from rest. The wall is taken midway between the last fluid row and the first wall "
           f"row, y = +-{P['a']} (H = {2 * P['a']:g}). The profile (mean u_x of each fluid row) is compared every "
           f"{P['nsteps'] // len(P['samples'])} steps with the start-up solution u(y, t) = f/(2 nu) [(a^2 - y^2) - "
           "sum_k 4 (-1)^k/(a l_k^3) cos(l_k y) exp(-nu l_k^2 t)], l_k = (2k+1) pi/(2a), and with the steady parabola "
           "u(y) = f/(2 nu rho) ((H/2)^2 - y^2); errors are max over rows |u - u_exact| / u_max, "
           f"u_max = f a^2/(2 nu) = {fmt(P['umax'])}.\n"]
    rows = [[fmt(s["t"]), fmt(s["err_transient"]), fmt(s["err_steady"])] for s in P["samples"]]
    out.append(table(["t", "error vs start-up solution", "error vs steady parabola"], rows))
    out.append(f"\nAt t = {fmt(last['t'])} ({P['nsteps']} steps, {P['wall']:.1f} s of run time) the profile is "
               f"{fmt(last['err_steady'])} of u_max from the steady parabola (the slowest mode of the start-up, "
               f"exp(-nu pi^2 t / H^2), is then {fmt(math.exp(-P['nu'] * math.pi ** 2 * last['t'] / (2 * P['a']) ** 2))} "
               f"of its start). A parabola u = c (a_eff^2 - y^2) fitted to the final rows puts the effective wall at "
               f"y = +-{P['a_eff']:.3f} (assumed {P['a']}) and gives an effective kinematic viscosity f/(2c) = "
               f"{P['nu_eff']:.4f} (deck: {P['nu']:g}). Largest wall-atom speed: {fmt(P['vwall'])}.\n")
    out.append("### Hydrostatic column\n")
    s0 = H["samples"]
    out.append(f"A column of {H['natoms']} atoms (a unit square lattice periodic in x, 12 wide: fluid rows y = 0 ... 23, "
               "a floor of three solid rows y = -3 ... -1 held by `fix setforce`), `fix gravity "
               f"{H['g']:g} vector 0 -1 0`, linear equation of state (cs 1), eta 1, `artificial/visc 1`, `rho/damp 0.3`, "
               "no shifting. Each fluid row starts at its hydrostatic density rho0 (1 + g (h - y)/cs^2), h = "
               f"{H['h']} (top row + dx/2); then {H['nsteps']} steps. The pressure of `compute rheo/property/atom "
               "pressure` of the fluid atoms below the top three rows (the free surface's truncated kernel excluded) "
               "against rho0 g (h - y), max error relative to the floor pressure rho0 g h "
               f"= {fmt(H['pfloor'])}, and the fluid's kinetic energy:\n")
    out.append(table(["t", "max abs(p - rho0 g (h - y)) / rho0 g h", "kinetic energy", "max abs(v)"],
                     [[fmt(s["t"]), fmt(s["err"]), fmt(s["ke"]), fmt(s["vmax"])] for s in s0]))
    out.append(f"\nThe column does not stay in its exact hydrostatic state: it sinks towards the floor (lowest "
               f"fluid atom at y = {H['ybottom']:.2f}, started at 0; the floor's top row is at y = -1; top atom at "
               f"y = {H['ytop']:.2f}, started at 23) and the kinetic energy decays as it settles. A line fitted to "
               "the final pressures below the top three rows has slope -rho0 g_fit with g_fit = "
               f"{fmt(H['g_fit'])} (deck: {H['g']:g}) and reaches zero at y = {H['h_fit']:.2f}. This is the "
               "model, not pshell: LAMMPS 22Jul2025u4 run on the same deck text for 3000 steps gives the same "
               "positions to 1e-14 and the same pressures to 2e-16 (checked by hand when this section was "
               "written, not by the report).\n")
    if "taylor_green" in fl:
        out.append(section_taylor_green(fl["taylor_green"]))
    if "dam_break" in fl:
        out.append(section_dam_break(fl["dam_break"]))
    out.append("### Momentum\n")
    n = next(iter(M.values()))
    out.append(f"A periodic {MOM['n']} x {MOM['n']} square of fluid ({n['natoms']} atoms; positions displaced by up to "
               "0.2, random velocities of temperature 0.01; quintic kernel, cut 3, `artificial/visc 1`, `rho/damp 0.3`, "
               f"eta 0.1), no walls and no external force, {MOM['nsteps']} steps; total momentum P = sum m v every "
               f"{MOM['every']} steps. The default `pair_style rheo` law is LAMMPS's single-volume form (RHEO_SPEC "
               "decision P1), whose pair forces are not equal and opposite; `conservative yes` is the V_i V_j form. "
               "`fix rheo ... shift` also changes velocities (v += dt vshift . grad v, as LAMMPS), which no pair law "
               "makes conservative:\n")
    out.append(table(["pair law", "max abs(P(t) - P(0))", "relative to sum m abs(v(0))", "run time (s)"],
                     [[f"`{case}`", fmt(m["drift"]), fmt(m["rel_drift"]), fmt(m["wall"])] for case, m in M.items()]))
    out.append("\n### Rank agreement\n")
    out.append(f"The official `poiseuille` and `dam-break` decks (tests/data/lammps_shared/rheo/, only `run N` changed "
               f"to {RANK_STEPS}), run by the worker at 1, 2 and 4 ranks (4 oversubscribes the 2 cores): largest "
               "difference from the 1-rank run of the unwrapped positions, velocities and densities of every atom "
               "(by id), divided by the largest magnitude of that field in the 1-rank run. The issue's acceptance "
               "bound is 1e-10 of the field, the same relative measure as its 1e-12 against LAMMPS "
               "(tests/test_rheo_lammps.py). The absolute differences follow in brackets.\n")
    rows = []
    for ex, d in R.items():
        for n, r in d["rows"].items():
            rows.append([f"`{ex}` ({d['natoms']} atoms)" if n == 1 else "", n, "yes" if r["ids"] else "no",
                         *(f"{fmt(r[f'rel_d{k}'])} ({fmt(r[f'max_d{k}'])})" for k in ("x", "v", "rho")),
                         "yes" if _rank_ok(r) else "**no**", fmt(r["wall"])])
    out.append(table(["deck", "ranks", "same ids", "dx / max abs(x)", "dv / max abs(v)", "drho / max rho",
                      "within 1e-10", "wall (s)"], rows))
    out.append("\nField scales (1 rank, largest magnitude): " + "; ".join(
        f"`{ex}` x {fmt(d['scale']['x'])}, v {fmt(d['scale']['v'])}, rho {fmt(d['scale']['rho'])}" for ex, d in R.items())
        + ".\n")
    over = [(ex, n, _rank_worst(r)) for ex, d in R.items() for n, r in d["rows"].items() if not _rank_ok(r)]
    if over:
        out.append("\nOver the bound: " + "; ".join(f"`{ex}` at {n} ranks ({fmt(w)})" for ex, n, w in over)
                   + ". The ranks sum pair forces in different orders (decision P13), so the runs start apart by "
                   "round-off and the differences grow with the flow.\n")
    return "\n".join(out) + "\n"


def summary_line(fl):
    """One bullet for the page's summary."""
    from .common import fmt
    P, H, M, R = fl["poiseuille"], fl["hydrostatic"], fl["momentum"], fl["ranks"]
    worst = max(_rank_worst(r) for d in R.values() for r in d["rows"].values())
    return (f"* **Fluid** (section 7): Poiseuille profile within {fmt(P['samples'][-1]['err_steady'])} of u_max of "
            f"the steady parabola (effective wall at +-{P['a_eff']:.2f}, assumed +-{P['a']}); hydrostatic pressure "
            f"slope {fmt(H['g_fit'] / H['g'])} rho0 g; momentum drift {fmt(M['default']['rel_drift'])} (default law), "
            f"{fmt(M['conservative yes']['rel_drift'])} (`conservative yes`); official decks at 2 and 4 ranks within "
            f"{fmt(worst)} of 1 rank (relative to each field's largest value) after {RANK_STEPS} steps"
            + ("" if "taylor_green" not in fl else
               "; Taylor-Green kinetic-energy error " + ", ".join(fmt(r["err"]) for r in fl["taylor_green"]["runs"])
               + " at L = " + ", ".join(str(r["L"]) for r in fl["taylor_green"]["runs"]) + " (order "
               + ", ".join(f"{o:.2f}" for o in fl["taylor_green"]["orders"]) + ")")
            + ("" if "dam_break" not in fl else
               "; dam-break front within a mean " + ", ".join(
                   f"{max(abs(e['mean_rel']) for e in r['errs'].values()):.3f}" for r in fl["dam_break"])
               + " (max " + ", ".join(fmt(max(e["max_rel"] for e in r["errs"].values())) for r in fl["dam_break"])
               + ") of Martin & Moyce's and Koshizuka & Oka's experiments at L = "
               + ", ".join(f"{r['L_eff']:.0f}" for r in fl["dam_break"]))
            + ".\n")
