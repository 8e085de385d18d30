"""Section 2: stability map over W = dt sqrt(2k/mu) and G = dt gamma/mu.

Two scenes, each run at every (W, G) of a grid (k = 1, m = 1, so mu = 1/2 for a bond, dt = W / 2,
gamma = G / W), in this process, serially:

* ``pair``: two atoms, one bond enabled at r0 = 1 at rest, then a relative speed of 1e-3;
* ``lattice``: a simple-cubic block of 5 x 5 x 5 atoms (spacing 1), every pair closer than 1.5 bonded
  (edges and face diagonals: a rigid lattice), all bonds enabled at rest, then random velocities
  (``velocity create 1e-6``).

eps_c = 10, so the bonds stay in their linear regime (strain ~1e-3) and never break.  After the
enabling step, 500 steps; a point is **blown up** if the energy (kinetic + the elastic energy of the
force law, computed here from the atom and bond tables) grew by more than 1e3, and **stopped** if
pshell stopped the run with its non-finite error; otherwise **bounded**.  The WARNING lines pshell
prints when the bonds enable are recorded at every point.

Linear theory of pshell's update (used to draw the predicted boundary; not used for the verdicts): the
damping force of a step uses the half-step velocity, so for one mode of frequency w and damping rate c
the update is the 2x2 map with trace 2 - W^2 - G and determinant 1 - G, stable iff
G < 2 and W^2 + 2 G < 4.  A lattice mode with eigenvalue lambda of the bond-stiffness matrix (per unit
2k/m) has W_mode^2 = W^2 s, G_mode = G s with s = lambda / 2, so the lattice is stable iff
W^2 + 2 G < 4 / s_max and G < 2 / s_max (s_max computed here from the lattice geometry with numpy).
"""

import numpy as np

from . import common

W_GRID = np.round(np.arange(0.05, 3.0, 0.1), 10)
G_GRID = np.round(np.linspace(0.0, 3.0, 26), 10)
W_FINE = np.round(np.arange(1.95, 2.0501, 0.005), 10)
# the lattice is about sqrt(5) times stiffer: a finer grid over the same thresholds
W_GRID_LAT = np.round(np.arange(0.02, 2.2, 0.06), 10)
G_GRID_LAT = np.round(np.arange(0.0, 2.17, 0.06), 10)
G_REPORT = (0.0, 0.12, 0.24, 0.36, 0.48, 0.96, 1.44, 1.92)
NSTEPS = 500
GROWTH = 1e3
EC = 10.0
LATTICE_N = 5


def _dt_gamma(W, G):
    dt = W / 2.0                 # sqrt(2k/mu) = 2 for k = 1, mu = 1/2
    gamma = G * 0.5 / dt         # G = dt gamma / mu
    return dt, gamma


def energy(sim, k=1.0, ec=EC):
    """Kinetic energy + elastic energy k dr^2 - k dr^4 / (2 r0^2 ec^2) of the live enabled bonds."""
    p = common.particles(sim)
    ke = 0.5 * float((p["mass"][:, None] * p["v"] ** 2).sum())
    b = common.bonds(sim)
    live = (b["btype"] > 0) & (b["enabled"] == 1)
    index = {int(t): i for i, t in enumerate(p["tag"])}
    i1 = np.array([index[int(t)] for t in b["tag1"][live]], dtype=np.int64)
    i2 = np.array([index[int(t)] for t in b["tag2"][live]], dtype=np.int64)
    if len(i1) == 0:
        return ke
    d = p["x"][i1] - p["x"][i2]
    if sim.box is not None:
        d = sim.box.minimum_image(d)
    dr = np.linalg.norm(d, axis=1) - b["r0"][live]
    r0 = b["r0"][live]
    return ke + float((k * dr * dr - k * dr ** 4 / (2 * r0 * r0 * ec * ec)).sum())


def pair_text(W, G, nsteps):
    dt, gamma = _dt_gamma(W, G)
    return common.pair_deck(k=1.0, ec=EC, gamma=gamma, dt=dt, nsteps=0, boundary="f f f", box=(-50, 50),
                            v1=(-0.0005, 0, 0), v2=(0.0005, 0, 0)), f"run {nsteps}\n"


def lattice_text(W, G, nsteps, n=LATTICE_N):
    dt, gamma = _dt_gamma(W, G)
    setup = f"""units lj
dimension 3
atom_style bond
boundary s s s
lattice sc 1.0
region box block -1 {n} -1 {n} -1 {n}
create_box 1 box bond/types 1
region body block -0.25 {n - 0.75} -0.25 {n - 0.75} -0.25 {n - 0.75}
create_atoms 1 region body
mass 1 1.0
pair_style zero 1.6
pair_coeff * *
bond_style rheo/shell t/form 0 log none
bond_coeff 1 1.0 {float(EC)!r} {float(gamma)!r}
create_bonds many all all 1 0.9 1.5
fix 1 all nve
timestep {float(dt)!r}
thermo 0
run 1
velocity all create 1e-6 4928459 dist gaussian
run 0
"""
    return setup, f"run {nsteps}\n"


def point(scene, W, G, nsteps=NSTEPS):
    """One (W, G) point: verdict, energy ratio, whether pshell warned (per bond: verlet / damping /
    combined; network)."""
    setup, go = (pair_text if scene == "pair" else lattice_text)(W, G, nsteps)
    live = common.Live()
    err = live.do(setup)
    if err:
        raise RuntimeError(f"stability {scene} set-up failed: {err}")
    e0 = energy(live.sim)
    err = live.do(go)
    warned_w = any("Verlet is unstable for this bond" in w for w in live.warnings)
    warned_g = any("the explicit damping is unstable" in w for w in live.warnings)
    warned_c = any("stiffness and damping together" in w for w in live.warnings)
    warned_n = any("the bonds it holds give" in w for w in live.warnings)
    if err:
        verdict, ratio = "stopped", float("inf")
    else:
        with np.errstate(all="ignore"):
            e1 = energy(live.sim)
        ratio = e1 / e0 if e0 > 0 else float("nan")
        verdict = "blown up" if not np.isfinite(ratio) or ratio > GROWTH else "bounded"
    live.finish()
    return dict(W=float(W), G=float(G), verdict=verdict, ratio=ratio, warned_w=warned_w, warned_g=warned_g,
                warned_c=warned_c, warned_n=warned_n, error=err)


def lattice_smax(n=LATTICE_N, cut=1.5):
    """Largest eigenvalue / 2 of the bond-stiffness matrix of the lattice (units 2k/m): the factor s of
    the module docstring (1 for a single pair)."""
    pts = np.array([(i, j, k) for i in range(n) for j in range(n) for k in range(n)], dtype=float)
    N = len(pts)
    K = np.zeros((3 * N, 3 * N))
    for a in range(N):
        for b in range(a + 1, N):
            d = pts[a] - pts[b]
            r = np.linalg.norm(d)
            if 0.9 <= r <= cut:
                e = np.outer(d, d) / (r * r)
                K[3 * a:3 * a + 3, 3 * a:3 * a + 3] += e
                K[3 * b:3 * b + 3, 3 * b:3 * b + 3] += e
                K[3 * a:3 * a + 3, 3 * b:3 * b + 3] -= e
                K[3 * b:3 * b + 3, 3 * a:3 * a + 3] -= e
    return float(np.linalg.eigvalsh(K).max()) / 2.0


def lattice_network_factor(n=LATTICE_N, cut=1.5):
    """Largest per-atom eigenvalue of sum_bonds n n^T over the atoms of the lattice: the factor by which
    pshell's network check raises W^2 and G above the per-bond values (1 for a single pair; 6 for a bulk
    atom with 6 edge and 12 face-diagonal bonds).  Computed here from the lattice geometry."""
    pts = np.array([(i, j, k) for i in range(n) for j in range(n) for k in range(n)], dtype=float)
    worst = 0.0
    for a in range(len(pts)):
        d = pts - pts[a]
        r = np.linalg.norm(d, axis=1)
        e = d[(r >= 0.9) & (r <= cut)] / r[(r >= 0.9) & (r <= cut), None]
        worst = max(worst, float(np.linalg.eigvalsh(e.T @ e).max()))
    return worst


def warned(p):
    return p["warned_w"] or p["warned_g"] or p["warned_c"] or p["warned_n"]


def predicted_stable(W, G, s=1.0):
    return (W * W + 2 * G) * s < 4.0 and G * s < 2.0


def sweep(scene, Ws, Gs, log=None):
    grid = []
    for G in Gs:
        row = [point(scene, W, G) for W in Ws]
        grid.append(row)
    return grid


def boundary_rows(grid, s, Gs_report=G_REPORT):
    """Per G row: smallest unstable W observed, and predicted sqrt(4/s - 2G)."""
    out = []
    for g in Gs_report:
        found = [row for row in grid if abs(row[0]["G"] - g) < 1e-9]
        if not found:
            continue
        row = found[0]
        G = row[0]["G"]
        unstable = [p["W"] for p in row if p["verdict"] != "bounded"]
        stable = [p["W"] for p in row if p["verdict"] == "bounded"]
        lim = 4.0 / s - 2 * G
        out.append(dict(G=G, first_unstable=min(unstable) if unstable else None,
                        last_stable=max([w for w in stable if not unstable or w < min(unstable)], default=None),
                        predicted=float(np.sqrt(lim)) if lim > 0 else 0.0,
                        warn_from=2.0))
    return out


def agreement(grid, s, s_net=1.0):
    """Counts: points where the verdict matches linear theory; points unstable without any warning;
    points with a warning that stayed bounded; and whether the warnings match pshell's rules exactly:
    per bond W >= 2, G >= 2, or otherwise W^2 + 2G >= 4; network (only when no bond warns)
    s_net (W^2 + 2G) >= 4 with ``s_net`` from :func:`lattice_network_factor`."""
    n = match = silent_blowup = warned_bounded = warn_rule_ok = ties = 0
    for row in grid:
        for p in row:
            n += 1
            stable = p["verdict"] == "bounded"
            match += stable == predicted_stable(p["W"], p["G"], s)
            silent_blowup += (not stable) and not warned(p)
            warned_bounded += stable and warned(p)
            c = p["W"] ** 2 + 2 * p["G"]
            if min(abs(c - 4.0), abs(c * s_net - 4.0), abs(p["W"] - 2.0), abs(p["G"] - 2.0)) < 1e-9:
                ties += 1           # exactly on a boundary: round-off decides, either outcome is right
                continue
            combined = c >= 4.0 and p["W"] < 2.0 and p["G"] < 2.0
            network = c * s_net >= 4.0 and c < 4.0
            warn_rule_ok += ((p["warned_w"] == (p["W"] >= 2.0)) and (p["warned_g"] == (p["G"] >= 2.0))
                             and (p["warned_c"] == combined) and (p["warned_n"] == network))
    return dict(n=n, match=match, silent_blowup=silent_blowup, warned_bounded=warned_bounded,
                warn_rule_ok=warn_rule_ok, ties=ties)


def collect(log=print):
    import time
    out = {}
    s_lat, net_lat = lattice_smax(), lattice_network_factor()
    for scene, s, s_net, Ws, Gs in (("pair", 1.0, 1.0, W_GRID, G_GRID),
                                    ("lattice", s_lat, net_lat, W_GRID_LAT, G_GRID_LAT)):
        t0 = time.perf_counter()
        grid = sweep(scene, Ws, Gs)
        out[scene] = dict(grid=grid, s=s, s_net=s_net, agreement=agreement(grid, s, s_net),
                          wall=time.perf_counter() - t0,
                          rows=boundary_rows(grid, s), nW=len(Ws), nG=len(Gs))
        log(f"  stability: {scene} {len(Ws)} x {len(Gs)} points in {out[scene]['wall']:.1f} s")
    t0 = time.perf_counter()
    fine = [point("pair", W, 0.0) for W in W_FINE]
    out["fine"] = dict(points=fine, wall=time.perf_counter() - t0)
    # the lattice at G = 0 on a fine W grid around its predicted boundary
    wl = 2.0 / np.sqrt(s_lat)
    Wl = np.round(np.arange(wl - 0.045, wl + 0.05, 0.01), 10)
    out["fine_lattice"] = dict(points=[point("lattice", W, 0.0) for W in Wl], predicted=wl)
    return out
