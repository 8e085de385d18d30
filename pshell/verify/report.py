"""Plots (matplotlib, Agg) and the markdown of docs/verification.md from the collected numbers."""

import datetime
import os
import platform
import subprocess

import numpy as np

from . import common, convergence as cv, stability as st
from ..machine import cpu_model
from .common import fmt

COLORS = {"osc_g0": "C0", "osc_g0.2": "C1", "lin_g0": "C2", "lin_g0.2": "C3", "brk_g0": "C4", "brk_g0.1": "C5",
          "block": "C6"}
LABELS = {"osc_g0": "oscillator, gamma 0", "osc_g0.2": "oscillator, gamma 0.2",
          "lin_g0": "linear oscillator, gamma 0", "lin_g0.2": "linear oscillator, gamma 0.2",
          "brk_g0": "breaking pair, gamma 0", "brk_g0.1": "breaking pair, gamma 0.1", "block": "oxidized block"}


LOAD_AT_START = os.getloadavg()[0]


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


# ---- machine ---------------------------------------------------------------------------------------------------
def machine():
    cpu = cpu_model()
    import h5py
    import mpi4py
    import numba
    from mpi4py import MPI

    from .. import __version__
    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=common.ROOT, capture_output=True,
                                text=True).stdout.strip()
        # the report's own outputs do not count: they change while it is written
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "--", ".",
                                ":!docs/verification.md", ":!docs/verification"], cwd=common.ROOT,
                               capture_output=True, text=True).stdout.strip()
        commit += " + uncommitted changes" if dirty else ""
    except OSError:
        commit = "unknown"
    return dict(cpu=cpu, cores=os.cpu_count(), load=LOAD_AT_START, date=datetime.datetime.now().strftime("%Y-%m-%d %H:%M"),
                pshell=__version__, commit=commit, numpy=np.__version__, numba=numba.__version__,
                mpi4py=mpi4py.__version__, h5py=h5py.__version__, python=platform.python_version(),
                mpi=" ".join(MPI.Get_library_version().splitlines()[0].split()), system=platform.platform())


# ---- plots -----------------------------------------------------------------------------------------------------
def plot_convergence(conv, path):
    plt = _plt()
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.8))
    styles = {1: ("-", "o"), 2: ("--", "s")}
    T = conv["table"]
    ax = axes[0]
    for scene in ("osc_g0", "osc_g0.2", "lin_g0", "lin_g0.2"):
        for n in conv["ranks"]:
            rows = T[(scene, n)]
            ls, mk = styles[n]
            ax.loglog([r["wall"] for r in rows], [r["pos_rel"] for r in rows], ls=ls, marker=mk, color=COLORS[scene],
                      ms=4, label=f"{LABELS[scene]}, {n} rank{'s' if n > 1 else ''}")
    ax.set_title("(a) two-particle oscillator at t = 10")
    ax.set_ylabel("position error / oscillation amplitude")
    ax = axes[1]
    for scene in ("brk_g0", "brk_g0.1"):
        for n in conv["ranks"]:
            rows = T[(scene, n)]
            ls, mk = styles[n]
            ax.loglog([r["wall"] for r in rows], [r["brk_time"] for r in rows], ls=ls, marker=mk,
                      color=COLORS[scene], ms=4, label=f"break time, {LABELS[scene][15:]}, {n}r")
            ax.loglog([r["wall"] for r in rows], [r["brk_mid"] for r in rows], ls=ls, marker="x",
                      color=COLORS[scene], ms=5, alpha=0.6, label=f"midpoint at break, {LABELS[scene][15:]}, {n}r")
    ax.set_title("(b) breaking pair: error at the break")
    ax.set_ylabel("|t_break - t_ref| (time), |x_mid - x_ref| (length)")
    ax = axes[2]
    for n in conv["ranks"]:
        rows = T[("block", n)]
        ls, mk = styles[n]
        ax.loglog([r["wall"] for r in rows], [r["pos"] for r in rows], ls=ls, marker=mk, color="C6", ms=4,
                  label=f"max |dx| at t = 2.3, {n}r")
        ax.loglog([r["wall"] for r in rows], [r["brk_time_max"] for r in rows], ls=ls, marker="^", color="C7", ms=4,
                  label=f"max break-time error, {n}r")
    ax.set_title("(c) oxidized block vs dt/16 run")
    ax.set_ylabel("error (length / time)")
    from matplotlib.ticker import NullFormatter
    for ax in axes:
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_xlabel("wall time of the run (s)")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=6.5, loc="best")
    fig.suptitle("Error against run time (solid: 1 rank, dashed: 2 ranks; dt halves along each line)", fontsize=11)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_convergence_dt(conv, path):
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.8))
    T = conv["table"]
    dts = np.array(cv.PAIR_LEVELS)
    ax = axes[0]
    for scene in ("osc_g0", "osc_g0.2", "lin_g0", "lin_g0.2", "brk_g0", "brk_g0.1"):
        rows = T[(scene, 1)]
        ax.loglog([r["dt"] for r in rows], [r["pos"] for r in rows], marker="o", ms=4, color=COLORS[scene],
                  label=f"{LABELS[scene]} (p = {conv['orders'][(scene, 1, 'pos')]:.2f})")
    for scene in ("osc_g0.2", "lin_g0.2"):
        ax.loglog(dts, conv["predicted"][scene], ls=":", color=COLORS[scene], lw=2,
                  label=f"modified-equation prediction, {LABELS[scene]}")
    ax.loglog(dts, 3e-2 * dts ** 2, color="k", lw=0.8, ls="--", label="slope 2")
    ax.loglog(dts, 3e-3 * dts, color="grey", lw=0.8, ls="-.", label="slope 1")
    ax.set_title("position error at the end time against dt (1 rank)")
    ax.set_ylabel("max |x - x_ref| (length)")
    ax = axes[1]
    for scene in ("brk_g0", "brk_g0.1"):
        rows = T[(scene, 1)]
        ax.loglog([r["dt"] for r in rows], [r["brk_time"] for r in rows], marker="o", ms=4, color=COLORS[scene],
                  label=f"break time, {LABELS[scene]}")
    rows = T[("block", 1)]
    ax.loglog([r["dt"] for r in rows], [r["brk_time_max"] for r in rows], marker="^", color="C7",
              label="block: max break-time error")
    ax.loglog([r["dt"] for r in rows], [r["pos"] for r in rows], marker="s", color="C6",
              label=f"block: max |dx| (p = {conv['orders'][('block', 1, 'pos')]:.2f})")
    ax.loglog(dts, dts, color="k", lw=0.8, ls="--", label="error = dt")
    ax.set_title("break times and the block against dt (1 rank)")
    ax.set_ylabel("error (time / length)")
    for ax in axes:
        ax.set_xlabel("dt")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_stability(stab, path):
    plt = _plt()
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch
    fig, axes = plt.subplots(1, 2, figsize=(13, 5.2))
    code = {"bounded": 0, "blown up": 1, "stopped": 2, "error": 2}
    cmap = ListedColormap(["#9ecae1", "#fdae6b", "#d62728"])
    for ax, scene in zip(axes, ("pair", "lattice")):
        d = stab[scene]
        grid = d["grid"]
        Ws = np.array([p["W"] for p in grid[0]])
        Gs = np.array([row[0]["G"] for row in grid])
        Z = np.array([[code[p["verdict"]] for p in row] for row in grid])
        We = np.concatenate(([Ws[0] - (Ws[1] - Ws[0]) / 2], (Ws[1:] + Ws[:-1]) / 2, [Ws[-1] + (Ws[1] - Ws[0]) / 2]))
        Ge = np.concatenate(([Gs[0] - (Gs[1] - Gs[0]) / 2], (Gs[1:] + Gs[:-1]) / 2, [Gs[-1] + (Gs[1] - Gs[0]) / 2]))
        ax.pcolormesh(We, Ge, Z, cmap=cmap, vmin=-0.5, vmax=2.5, shading="flat")
        # warned points: small dots
        for row in grid:
            for p in row:
                if st.warned(p):
                    ax.plot(p["W"], p["G"], ".", color="k", ms=2.5)
        ax.axvline(2.0, color="k", ls="--", lw=1.5)
        ax.axhline(2.0, color="k", ls="--", lw=1.5)
        s = d["s"]
        g = np.linspace(0, min(2.0 / s, Ge[-1]), 200)
        w = np.sqrt(np.maximum(4.0 / s - 2 * g, 0))
        ax.plot(w, g, color="navy", lw=2)
        if s > 1:
            ax.axhline(2.0 / s, color="navy", lw=1, ls=":")
        sn = d.get("s_net", 1.0)
        if sn > 1:
            gn = np.linspace(0, 2.0 / sn, 200)
            ax.plot(np.sqrt(np.maximum(4.0 / sn - 2 * gn, 0)), gn, color="k", ls="-.", lw=1.5)
        ax.set_xlim(We[0], We[-1])
        ax.set_ylim(Ge[0], Ge[-1])
        ax.set_xlabel("W = dt sqrt(2k/mu)")
        ax.set_ylabel("G = dt gamma/mu")
        title = ("two atoms, one bond" if scene == "pair" else
                 f"sc lattice 5x5x5, edge + face-diagonal bonds (s_max = {s:.3f})")
        ax.set_title(title, fontsize=10)
    handles = [Patch(color="#9ecae1", label="bounded (energy x <= 1e3 in 500 steps)"),
               Patch(color="#fdae6b", label="blown up (energy x > 1e3)"),
               Patch(color="#d62728", label="stopped by pshell (RunError: non-finite, left the box, bond too long)"),
               plt.Line2D([], [], color="k", ls="--", label="pshell warning thresholds W = 2, G = 2 (and W^2 + 2G = 4)"),
               plt.Line2D([], [], color="k", ls="-.", label=f"pshell network warning: W^2 + 2G = 4/{stab['lattice']['s_net']:g} (lattice)"),
               plt.Line2D([], [], color="k", marker=".", ls="", label="pshell warned at this point"),
               plt.Line2D([], [], color="navy", lw=2, label="linear theory: W^2 + 2G = 4/s (s = 1 for a pair)")]
    fig.legend(handles=handles, loc="lower center", ncol=3, fontsize=8)
    fig.tight_layout(rect=(0, 0.1, 1, 1))
    fig.savefig(path, dpi=110)
    plt.close(fig)


# ---- markdown --------------------------------------------------------------------------------------------------
def table(header, rows):
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for r in rows:
        out.append("| " + " | ".join(str(c) for c in r) + " |")
    return "\n".join(out)


def section_convergence(conv):
    T, O, refs = conv["table"], conv["orders"], conv["refs"]
    n2 = conv["ranks"][-1]
    L = []
    L.append("## 1. Error against run time\n")
    L.append(
        "Fixed physical end times: every level runs `run N` with N = T/dt, dt halving from level to level. "
        "The pair scenes (k = 1, m = 1, so sqrt(2k/mu) = 2; r0 = 1) enable the bond at rest in a `run 1` and then "
        "start from r = r0 with the relative speed given; their reference is computed in "
        "`pshell/verify/reference.py` without any pshell code: a classical RK4 integration of the relative "
        "coordinate, mu u'' = 2k(-u + u^3/(r0^2 eps_c^2)) - gamma u', at h = 1e-4 with the break located by "
        "bisection inside the step, and for the linear scenes the analytic damped-oscillator solution. "
        "The oxidized block is `examples/oxidize_tear_3d/in.oxidize_tear` (-var nx 10 ny 5 nz 5 tform 0.25 "
        "vpull 0.5; its `timestep` line made a variable, nform = 0.3/dt, npull = 2.0/dt) against the same deck "
        f"at dt = 0.005/16 = {cv.BLOCK_REF_DT} ({conv['block_ref']['steps']} steps, 1 rank, "
        f"{conv['block_ref']['natoms']} atoms, {conv['block_ref']['nbroken']} broken-bond records of "
        f"{conv['block_ref']['npairs']} distinct pairs). Every level runs at 1 and at {n2} ranks, each run timed "
        "inside an MPI job between barriers (`pshell/verify/worker.py`), so the wall time excludes MPI start-up "
        "and kernel loading.\n")
    rows = []
    for scene, (ec, gamma, v1, v2, Tend) in cv.SCENES.items():
        rows.append([f"`{scene}`", LABELS[scene], ec, gamma, f"{v2 - v1:g}", Tend, refs[scene]["how"]])
    L.append(table(["scene", "what", "eps_c", "gamma", "relative speed", "T", "reference"], rows))
    L.append("\n![error against wall time](verification/convergence.png)\n")
    L.append("![error against dt](verification/convergence_dt.png)\n")
    L.append("### Observed orders (least-squares slope of log error against log dt, all levels)\n")
    rows = []
    for scene in cv.SCENES:
        r = [f"`{scene}`", f"{O[(scene, 1, 'pos')]:.2f}", f"{O[(scene, 1, 'vel')]:.2f}"]
        if scene.startswith("brk"):
            r += [f"{O[(scene, 1, 'brk_time')]:.2f}", f"{O[(scene, 1, 'brk_mid')]:.2f}"]
        else:
            r += ["-", "-"]
        diff = max(abs(a.get("pos", 0) - b.get("pos", 0)) for a, b in zip(T[(scene, 1)], T[(scene, n2)]))
        r += [fmt(T[(scene, 1)][0]["pos"]), fmt(T[(scene, 1)][-1]["pos"]), fmt(diff)]
        rows.append(r)
    b1, b2 = T[("block", 1)], T[("block", n2)]
    rows.append(["`block`", f"{O[('block', 1, 'pos')]:.2f}", "-", f"{O[('block', 1, 'brk_time_max')]:.2f} (max)", "-",
                 fmt(b1[0]["pos"]), fmt(b1[-1]["pos"]),
                 fmt(max(abs(a["pos"] - b["pos"]) for a, b in zip(b1, b2)))])
    L.append(table(["scene", "order: positions at T", "velocities at T", "break time", "midpoint at break",
                    f"error at dt = {cv.PAIR_LEVELS[0]:g} (block {cv.BLOCK_DTS[0]:g})",
                    f"error at dt = {cv.PAIR_LEVELS[-1]:g} (block {cv.BLOCK_DTS[-1]:g})",
                    f"max difference of the error, 1 vs {n2} ranks"], rows))
    ou, od = O[("osc_g0", 1, "pos")], O[("osc_g0.2", 1, "pos")]
    lu, ld = O[("lin_g0", 1, "pos")], O[("lin_g0.2", 1, "pos")]
    pred = conv["predicted"]["osc_g0.2"]
    ratio = [r["pos"] / p for r, p in zip(T[("osc_g0.2", 1)], pred)]
    pred_l = conv["predicted"]["lin_g0.2"]
    ratio_l = [r["pos"] / p for r, p in zip(T[("lin_g0.2", 1)], pred_l)]
    L.append(f"""
**Undamped bonds: second order.** Velocity Verlet is second order, and pshell shows it: order {ou:.2f}
in positions for the nonlinear oscillator and {lu:.2f} for the linear one (velocities
{O[('osc_g0', 1, 'vel')]:.2f} and {O[('lin_g0', 1, 'vel')]:.2f}).

**Damped bonds: first order.** With gamma > 0 the order drops to {od:.2f} (nonlinear) and {ld:.2f} (linear).
The damping force of step n+1 is computed with the half-step velocity v(n+1/2) (SPEC 2, phase 5), which
lags the position by dt/2: the scheme is a consistent second-order scheme for u'' + c u'(t - dt/2) + ... = 0
(c = gamma/mu), whose modified equation is (1 - c dt/2) mu u'' = F(u) - gamma u': the damping makes the
effective mass smaller by the factor 1 - G/2 (G = dt gamma/mu), which shifts the frequency by
omega c dt / 4, an O(dt) error. Solving that modified equation (with the reference integrator) predicts
the measured errors: measured / predicted = {', '.join(f'{x:.3f}' for x in ratio)} (nonlinear, dt from
{cv.PAIR_LEVELS[0]:g} down) and {', '.join(f'{x:.3f}' for x in ratio_l)} (linear): the first-order error is
entirely this lag, with a coefficient proportional to gamma/mu (the same lag is why G = 2 is the damping
limit: the effective mass vanishes there, see section 2). The undamped part of the error stays second order
underneath it.

**Break times: first order, quantised.** A bond breaks in the first step whose strain exceeds eps_c, so the
recorded break time is the reference time rounded up to the step grid plus the O(dt^2) trajectory error:
(t_break - t_ref)/dt = {', '.join(f"{r['brk_time_over_dt']:.2f}" for r in T[('brk_g0', 1)])} (gamma 0) and
{', '.join(f"{r['brk_time_over_dt']:.2f}" for r in T[('brk_g0.1', 1)])} (gamma 0.1) over the levels: always
in [0, 1), so the error is below one step but not a smooth power of dt (the fitted slopes,
{O[('brk_g0', 1, 'brk_time')]:.2f} and {O[('brk_g0.1', 1, 'brk_time')]:.2f}, only describe the envelope). The
midpoint at the break is the centre of mass (moving at 0.2) at that step, so its error is 0.2 times the
break-time error. After the break the undamped pair keeps second order ({O[('brk_g0', 1, 'pos')]:.2f}): the soften
law's force is zero at the break strain, so breaking one step late costs almost nothing; with damping the
force jumps by gamma |u'| at the break, and the position error inherits the quantised break time
(order {O[('brk_g0.1', 1, 'pos')]:.2f}, not monotonic).

**Oxidized block: first order.** Positions at t = 2.3 converge with order {O[('block', 1, 'pos')]:.2f}
({fmt(b1[0]['pos'])} at dt {cv.BLOCK_DTS[0]:g} to {fmt(b1[-1]['pos'])} at dt {cv.BLOCK_DTS[-1]:g}): all bonds are
damped (gamma 0.2), bonds are created and enabled on the step grid (t/form 0.25 is not a multiple of every
dt), and breaks are quantised. The largest break-time difference is one step at every level
({', '.join(fmt(r['brk_time_max']) for r in b1)}), the first break is at t = {fmt(b1[0]['first_break'])} at every dt
(error {fmt(b1[0]['first_break_err'])}), and the broken bonds are the same at every level: numbers
{', '.join(str(r['nbroken']) for r in b1)} against {b1[0]['nbroken_ref']} in the reference,
pairs only in the run / only in the reference: {', '.join(f"{r['only_here']}/{r['only_ref']}" for r in b1)}.

**1 vs {n2} ranks.** The errors at {n2} ranks equal those at 1 rank (last column above); the {n2}-rank runs are
slower here because these scenes are tiny (2 to 396 atoms) and every step pays communication.
""")
    # detail tables
    L.append("<details><summary>All levels (errors at 1 rank; wall times at 1 and " f"{n2} ranks)</summary>\n")
    for scene in cv.SCENES:
        rows = []
        for a, b in zip(T[(scene, 1)], T[(scene, n2)]):
            r = [f"{a['dt']:g}", a.get("steps", "-"), fmt(a.get("pos")), fmt(a.get("pos_rel")), fmt(a.get("vel"))]
            if scene.startswith("brk"):
                r += [fmt(a.get("t_break"), 6), fmt(a.get("brk_time")), fmt(a.get("brk_mid"))]
            r += [fmt(a["wall"]), fmt(b["wall"])]
            rows.append(r)
        head = ["dt", "steps", "max abs(dx)", "abs(dx) / amplitude", "abs(dv)"]
        if scene.startswith("brk"):
            head += [f"t_break (ref {refs[scene]['t_break']:.6f})", "break-time error", "midpoint error"]
        head += ["wall 1 rank (s)", f"wall {n2} ranks (s)"]
        L.append(f"\n`{scene}` ({LABELS[scene]}):\n")
        L.append(table(head, rows))
    rows = [[f"{a['dt']:g}", a["steps"], fmt(a["pos"]), fmt(a["brk_time_max"]), fmt(a["brk_time_median"]),
             fmt(a["first_break_err"]), f"{a['nbroken']} / {a['nbroken_ref']}", f"{a['only_here']} / {a['only_ref']}",
             fmt(a["wall"]), fmt(b["wall"])] for a, b in zip(b1, b2)]
    L.append("\n`block` (oxidized block against the dt/16 run):\n")
    L.append(table(["dt", "steps", "max abs(dx) at t = 2.3", "max break-time error", "median break-time error",
                    "first-break error", "records (run / ref)", "pairs only in run / only in ref",
                    "wall 1 rank (s)", f"wall {n2} ranks (s)"], rows))
    L.append("\n</details>\n")
    return "\n".join(L)


def section_stability(stab):
    P, Lt = stab["pair"], stab["lattice"]
    s = Lt["s"]
    fine = stab["fine"]["points"]
    last_ok = max([p["W"] for p in fine if p["verdict"] == "bounded"], default=None)
    first_bad = min([p["W"] for p in fine if p["verdict"] != "bounded"], default=None)
    warn_first = min([p["W"] for p in fine if p["warned_w"]], default=None)
    fl = stab["fine_lattice"]
    s_net = Lt["s_net"]
    l_ok = max([p["W"] for p in fl["points"] if p["verdict"] == "bounded"], default=None)
    l_bad = min([p["W"] for p in fl["points"] if p["verdict"] != "bounded"], default=None)
    def first(r):
        if r["first_unstable"] is None:
            return "none unstable"
        if r["last_stable"] is None:
            return "all (none bounded)"
        return fmt(r["first_unstable"])

    rows = []
    lat = {round(r["G"], 6): r for r in Lt["rows"]}
    for a in P["rows"]:
        b = lat.get(round(a["G"], 6))
        rows.append([f"{a['G']:.2f}", first(a), fmt(a["predicted"]) if a["predicted"] > 0 else "none",
                     first(b) if b else "-", (fmt(b["predicted"]) if b["predicted"] > 0 else "none") if b else "-"])
    ap, al = P["agreement"], Lt["agreement"]
    # W=0.05 column: G boundary
    col = [row[0] for row in P["grid"]]
    g_ok = max([p["G"] for p in col if p["verdict"] == "bounded"])
    g_bad = min([p["G"] for p in col if p["verdict"] != "bounded"])
    # silent examples
    silent = [p for row in P["grid"] for p in row
              if p["verdict"] != "bounded" and not st.warned(p)]
    ex = min(silent, key=lambda p: p["W"] ** 2 + 2 * p["G"]) if silent else None
    silent_note = (f" (e.g. W = {fmt(ex['W'])}, G = {fmt(ex['G'])}, W^2 + 2G = {fmt(ex['W'] ** 2 + 2 * ex['G'])}, "
                   f"within one grid cell of the boundary)" if ex else "")
    text = f"""## 2. Stability map

W = dt sqrt(2k/mu) and G = dt gamma/mu are swept on grids (k = 1, m = 1, dt = W/2, gamma = G/W) for two atoms
with one bond ({P['nW']} x {P['nG']} points: W {st.W_GRID[0]:g} to {st.W_GRID[-1]:g} step 0.1, G 0 to 3 step 0.12;
r0 = 1, relative speed 1e-3) and ({Lt['nW']} x {Lt['nG']} points: W {st.W_GRID_LAT[0]:g} to {st.W_GRID_LAT[-1]:g},
G 0 to {st.G_GRID_LAT[-1]:g}, step 0.06) for a simple-cubic block of 5 x 5 x 5 atoms with every pair closer than 1.5
bonded (edges and face diagonals, a rigid lattice; random velocities from `velocity create 1e-6`).
eps_c = 10 keeps the bonds linear and unbroken. After the enabling step, 500 steps; **blown up** = the
energy (kinetic + elastic, computed in the verify module) grew by more than 1e3; **stopped** = pshell stopped
with its non-finite (or bond-too-long) error. Both maps run serially in this process
({P['wall']:.0f} s and {Lt['wall']:.0f} s).

![stability map](verification/stability.png)

Linear theory of pshell's update (derived in `pshell/verify/stability.py`, not used for the verdicts): one
mode is the map with trace 2 - W^2 - G and determinant 1 - G, stable iff **W^2 + 2G < 4 and G < 2**. This is the
modified equation of section 1 again: the half-step velocity in the damping shrinks the effective mass by
1 - G/2, so the effective W^2 is W^2 / (1 - G/2), and W_eff < 2 is W^2 + 2G < 4.
A lattice mode of stiffness eigenvalue lambda (units 2k/m) has W_mode^2 = s W^2, G_mode = s G with
s = lambda/2 (s = 1 for a pair); for this lattice s_max = {s:.4f} (numpy eigenvalues of its bond-stiffness
matrix), so it is stable iff W^2 + 2G < {4 / s:.4f} and G < {2 / s:.4f}.

pshell warns when a bond enables with W >= 2, G >= 2, or W^2 + 2G >= 4 (the pair boundary), and, at every
neighbour rebuild and run set-up, when the bonds one atom holds together break the same rule (the network check:
W^2 and G scaled by the largest eigenvalue of the sum of n n^T over the atom's bonds, {s_net:g} for a bulk atom of
this lattice; printed only when no single bond warns). First unstable W of the grid row
(pair W step 0.1, lattice W step 0.06) and the theory:

| G | pair: first unstable W | pair: theory sqrt(4 - 2G) | lattice: first unstable W | lattice: theory sqrt(4/s - 2G) |
|---|---|---|---|---|
""" + "\n".join("| " + " | ".join(str(c) for c in r) + " |" for r in rows) + f"""

* **Verdicts against linear theory**: {ap['match']}/{ap['n']} pair points and {al['match']}/{al['n']} lattice points agree
  (the others lie within one grid cell of the boundary, where the growth over 500 steps stays below 1e3).
* **Warnings** follow those rules at {ap['warn_rule_ok']}/{ap['n'] - ap['ties']} pair and
  {al['warn_rule_ok']}/{al['n'] - al['ties']} lattice points ({ap['ties']} and {al['ties']} more lie exactly on a
  warning boundary, where round-off decides).
* **Undamped pair: the warning sits at the boundary.** Fine sweep of W at G = 0 (step 0.005): last bounded
  W = {fmt(last_ok, 4)}, first blown up W = {fmt(first_bad, 4)}; pshell's Verlet warning starts at
  W = {fmt(warn_first, 4)}. At exactly W = 2 the two eigenvalues are -1 (marginal, amplitude grows linearly) and
  pshell warns; section 3 shows the dt the warning suggests is this marginal dt.
* **Damping alone: the warning sits at the boundary.** At W = {st.W_GRID[0]:g} the last bounded G is {g_ok:.2f}
  and the first unstable {g_bad:.2f} (theory: G < 2 - W^2/2 = {2 - st.W_GRID[0] ** 2 / 2:.4f}).
* **Damping and stiffness interact: the boundary is W^2 + 2G = 4, inside the rectangle W < 2, G < 2** of
  SPEC 10's two separate tests: at G = 0.96 the pair is unstable from W = {first(P['rows'][5])} of the grid
  (theory sqrt(2.08) = 1.44), not 2. pshell therefore also warns at W^2 + 2G >= 4 (with the timestep that
  brings the worst bond back inside): {ap['silent_blowup']} of the {ap['n']} pair points blow up without a
  warning{silent_note}.
* **Lattices are stiffer than their stiffest bond; the network check covers them.** The per-bond numbers use
  mu of one bond, but an atom with several bonds feels their sum: this lattice blows up from W = {fmt(l_bad, 4)}
  (last bounded {fmt(l_ok, 4)}, fine sweep step 0.01; theory 2/sqrt(s_max) = {fmt(fl['predicted'], 4)}), a factor
  {2 / fl['predicted']:.2f} in dt below the per-bond limit W = 2. At G = 0 the network check warns from
  W = 2/sqrt({s_net:g}) = {2 / np.sqrt(s_net):.4f} (every point of the fine sweep, which starts at {fmt(fl['points'][0]['W'], 4)},
  warned: {'yes' if all(st.warned(p) for p in fl['points']) else 'NO'}), conservative by {100 * (1 - np.sqrt(s / s_net)):.0f} % in dt, because
  the per-atom bound 2 lambda_max(K_i)/m >= omega^2 ignores how neighbours move together): {al['silent_blowup']} of
  {al['n']} lattice points blow up without a warning and {al['warned_bounded']} warned points stay bounded.
"""
    return text


def section_extremes(rows):
    out = ["## 3. Extreme cases\n",
           "Each scenario below is run fresh by `pshell/verify/extremes.py` (in `mpirun -n N python -m "
           "pshell.verify.worker` jobs at the rank counts shown); the sentence is built from the measured "
           "numbers. Unless stated: k = 1, m = 1, eps_c = 0.15, gamma = 0, dt = 0.01, bond enabled at rest "
           "(r0 = 1). The same situations are pinned down as pytest tests in tests/test_extreme_cases.py.\n"]
    out.append(table(["case", "ranks", "measured outcome", "wall (s)"],
                     [[t, n, text.replace("|", "\\|"), fmt(w)] for t, n, text, w in rows]))
    return "\n".join(out)


def event_status(r):
    """Per pair: same / same with t/form - dt / differs."""
    def split(text):
        return dict(part.split(": ", 1) for part in (text or "").split("; ") if ": " in part)
    ours, theirs, shifted = split(r["events"]), split(r["lammps_events"]), split(r.get("events_shifted"))
    out = []
    for pair in sorted(set(ours) | set(theirs)):
        if ours.get(pair) == theirs.get(pair):
            out.append(f"{pair} same")
        elif shifted and shifted.get(pair) == theirs.get(pair):
            out.append(f"{pair} same with t/form - dt")
        else:
            out.append(f"{pair} differs")
    return ", ".join(out)


def section_lammps(rows, lammps_csv):
    out = ["## 4. LAMMPS comparison\n",
           "pshell runs each deck in this process (serially) with the variables of the reference; its per-step atom "
           "dump is compared with LAMMPS's stored outputs (`a_two_particle/*.csv`, `b_timer/atoms_*.csv`, "
           "`tests/data/lammps/atoms_ox_free_*.dump`): the largest |difference| over all steps and atoms of positions, "
           "velocities and the applied forces. Decks whose bond comes from `create_bonds` are also run with "
           "`-var tform` lowered by one dt (0.49; 0.99 for b1), which moves pshell's enabling step onto LAMMPS's. "
           "Event steps come from both codes' bond dumps and an added `nbond/shell` column (enabled bonds per atom) "
           "in the atom dump; LAMMPS's are in `docs/verification/lammps_events.csv`, made with "
           "`.venv/bin/python -m pshell.verify.lammps_compare --lammps /work/lmp` (LAMMPS 22 Jul 2025 update 4, the "
           "`lammps==2025.7.22.4.0` wheel, serial). Those fresh LAMMPS runs reproduce the stored reference "
           f"trajectories with a largest difference of {lammps_csv}. Explanations cite SPEC sections and "
           "[Where pshell differs from LAMMPS](commands.md#where-pshell-differs-from-lammps).\n"]
    trows = []
    for r in rows:
        u = r["unchanged"]
        sh = r.get("shifted")
        trows.append([f"`{r['name']}`", f"{fmt(u['dx'])} / {fmt(u['dv'])} / {fmt(u['df'])}",
                      (f"{fmt(sh['dx'])} / {fmt(sh['dv'])} / {fmt(sh['df'])} (t/form {r['shift_tform']:g})"
                       if sh else "-"),
                      u["steps"], r["events"], r["lammps_events"],
                      event_status(r),
                      r["explain"]])
    out.append(table(["deck", "max abs diff x / v / f, deck unchanged", "same, t/form - dt", "steps",
                      "pshell events", "LAMMPS events", "events", "why"], trows))
    mx = max(max(r["unchanged"]["dx"], r["unchanged"]["dv"], r["unchanged"]["df"]) for r in rows)
    sh = [max(r["shifted"]["dx"], r["shifted"]["dv"], r["shifted"]["df"]) for r in rows if "shifted" in r]
    ox = [max(r["unchanged"]["dx"], r["unchanged"]["dv"], r["unchanged"]["df"]) for r in rows if "shifted" not in r]
    out.append(f"""
Summary: where the enabling step is the same in both codes (oxidation decks, b3, and every create_bonds deck
with t/form - dt) the largest difference over all steps is {fmt(max(sh + ox))} (positions, velocities and forces:
pshell does the same operations in the same order, so the numbers agree bit for bit). With the decks unchanged the
largest difference is {fmt(mx)} (`a3_free_brk`, forces: the one-step later enabling of SPEC 3 gives a different
r0 and so a different free trajectory; under `fix setforce` (a1) positions and velocities do not depend on the
bond and agree exactly).
""")
    return "\n".join(out)


def near_tie_sentences(rk):
    """One sentence per break that moved to another step at some rank count, with its measured strain margins."""
    out = []
    for name, d in rk.items():
        for n, r in d["rows"].items():
            for t in r.get("near_ties", []):
                steps = t["steps"]
                m1 = ", ".join(f"{fmt(m)} at step {s}" for m, s in zip(t["margin1"], steps) if m is not None)
                mn = ", ".join(f"{fmt(m)} at step {s}" for m, s in zip(t["marginN"], steps) if m is not None)
                out.append(f"`{name}` at {n} ranks: bond {t['id1']}-{t['id2']} breaks at step {t['step1']} on 1 rank "
                           f"and at step {t['stepN']} on {n} ranks; its strain minus eps_c (= {t['eps_c']}) is {m1} "
                           f"on 1 rank and {mn} on {n} ranks, while the two runs' positions of its atoms differ by "
                           f"{fmt(t['dx'])} at those steps.")
    return out


def ranks_discussion(rk):
    """What holds across rank counts, built from the measured rows."""
    L = []
    exact = [name for name, d in rk.items() if all(r["max_dx"] == 0 for r in d["rows"].values())]
    inexact = {name: max((r["max_dx"], n) for n, r in d["rows"].items()) for name, d in rk.items() if name not in exact}
    if exact:
        L.append(f"{', '.join(f'`{e}`' for e in exact)} agree{'s' if len(exact) == 1 else ''} bit for bit at every "
                 f"rank count.")
    for name, (dx, n) in inexact.items():
        L.append(f"`{name}` agrees to round-off that its tear amplifies (final positions up to {fmt(dx)} apart, at "
                 f"{n} ranks): the sum of the bond forces on an atom is taken in a different order when its bonds "
                 f"are split between ranks (SPEC 9 promises agreement to round-off, not bitwise).")
    ties = near_tie_sentences(rk)
    nbad = sum(len(r.get("differing", [])) for d in rk.values() for r in d["rows"].values())
    if not nbad:
        L.append("Every record (which bond, which step) is identical at every rank count.")
    else:
        L.append(f"Records are identical except {nbad} break(s) that happened on another step. The break test "
                 f"|r - r0| / r0 > eps_c is the same at every rank count, but it reads positions that differ between "
                 f"decompositions by the round-off above, so a bond whose strain passes eps_c by less than that "
                 f"difference can break one step earlier or later. Measured (`pshell/verify/ranks.py` re-runs the "
                 f"deck at 1 and N ranks and dumps both atoms of each such bond every step):")
        L += [f"* {t}" for t in ties]
    return "\n".join(L)


def section_ranks(rk, chk):
    out = ["## 5. Rank-count agreement\n",
           "Every deck in `examples/`, run as `mpirun -n N .venv/bin/python -m pshell DECK -var ...` at N = 1, 2, 3 "
           "and 4 (3 and 4 oversubscribe the 2 cores), each deck with one line added after its `dump_modify 1 sort id`: "
           "`dump_modify 1 format float %.17g` (the decks dump with %g, whose 6 digits would hide any round-off "
           "difference). Compared with 1 rank: the final positions (last snapshot of the atom dump, by id), the "
           "integer columns of every thermo line (step, atoms, bonds), and the broken-bond records of "
           "`broken_bonds.h5` (id1, id2, step; midpoints).\n"]
    rows = []
    for name, d in rk.items():
        v = " ".join(f"{k} {val}" for k, val in d["variables"].items())
        for n, r in d["rows"].items():
            rows.append([f"`{name}` ({d['natoms']} atoms; {v})" if n == 1 else "", n, fmt(r["max_dx"]),
                         "yes" if r["thermo_counts_equal"] else "no", r["thermo_rows"],
                         "yes" if r["records_identical"] else "no", f"{r['nrec']} / {r['nrec_ref']}", fmt(r["rec_dx"]),
                         fmt(r["wall"])])
    out.append(table(["deck", "ranks", "max abs(dx) final positions vs 1 rank", "thermo counts identical",
                      "thermo lines", "records identical (id1 id2 step)", "records (N / 1 rank)",
                      "max midpoint difference", "wall incl. MPI start (s)"], rows))
    out.append("\n" + ranks_discussion(rk) + "\n")
    out.append("## 6. Invariant mode (`--check`)\n")
    rows = []
    for name, d in rk.items():
        c = d["check"]
        rows.append([f"`{name}` (CLI, `mpirun -n 2 ... --check`)",
                     "passed (exit 0)" if c["returncode"] == 0 else f"FAILED (exit {c['returncode']}): {c['stderr']}",
                     "-", fmt(c.get("max_dx")), fmt(c["wall"]) + f" (plain: {fmt(d['rows'][2]['wall'])})"])
    for name, c in chk.items():
        rows.append([f"`{name}` of section 1 (in-process, 2 ranks, dt {'0.005' if name == 'block' else '0.0125'})",
                     "passed" if "error" not in c else f"FAILED: {c['error']}",
                     f"{c.get('steps_checked')} of {c.get('steps')}", fmt(c.get("max_dx")),
                     f"{fmt(c.get('wall_check'))} (plain: {fmt(c.get('wall_plain'))})"])
    out.append("Every step the checks verify particle ownership, bond ownership and the live-bond balance "
               "(created - broken - deleted), and Newton's third law of the pair and bond forces "
               "(`pshell/checks.py`). They must pass and must not change the trajectory:\n")
    out.append(table(["scene", "result", "steps checked", "max abs(dx) vs the run without --check", "wall (s)"], rows))
    return "\n".join(out)


def waiting_note():
    multi = [l for l in common.LAUNCHES if 1 < l["nprocs"] <= (os.cpu_count() or 1)]
    if not multi:
        return ""
    n = sum(l["jobs"] for l in multi)
    p = sum(l["polite"] for l in multi)
    return (f"Multi-rank jobs of the worker (not oversubscribing) probe pshell's two MPI waiting modes every 5 s "
            f"and run in the faster one (`PSHELL_POLITE_WAIT`, see `pshell/verify/worker.py`): this time {p} of {n} "
            f"such jobs ran with polite waiting. 3 and 4 ranks always wait politely (pshell's own rule).")


def header(m, total, cmdline):
    return f"""# Verification of pshell

This page is generated. To regenerate it and its plots (`docs/verification/*.png`) from fresh runs:

    {cmdline}

It runs everything it needs (its own `mpirun -n 1/2/3/4` jobs included) and prints how long it took. LAMMPS
is not needed: LAMMPS's numbers come from the stored references and `docs/verification/lammps_events.csv`
(section 4 says how that file was made).

| | |
|---|---|
| generated | {m['date']} |
| run time of the report | **{total:.0f} s** ({total / 60:.1f} min) |
| machine | {m['cpu']}, {m['cores']} cores, {m['system']} |
| pshell | {m['pshell']} (git {m['commit']}) |
| Python / numpy / numba / mpi4py / h5py | {m['python']} / {m['numpy']} / {m['numba']} / {m['mpi4py']} / {m['h5py']} |
| MPI | {m['mpi']} |

Wall times are noisy: the machine is shared with other test runs, the two cores are also used by the
MPI jobs of this report, and 3 or 4 ranks oversubscribe them; a 2-rank job that busy-waits can become 100
times slower when another process takes a core. Errors and event steps do not depend on the load.
Load average (1 min) at the start: {m['load']:.2f}. {waiting_note()}
"""


def summary(conv, stab, lam, rk, ext):
    O = conv["orders"]
    s = stab["lattice"]["s"]
    fl = stab["fine_lattice"]
    l_bad = min([p["W"] for p in fl["points"] if p["verdict"] != "bounded"], default=None)
    s_net = stab["lattice"]["s_net"]
    al = stab["lattice"]["agreement"]
    sh = [max(r["shifted"]["dx"], r["shifted"]["dv"], r["shifted"]["df"]) for r in lam if "shifted" in r]
    ox = [max(r["unchanged"]["dx"], r["unchanged"]["dv"], r["unchanged"]["df"]) for r in lam if "shifted" not in r]
    worst = max((r["max_dx"], name, n) for name, d in rk.items() for n, r in d["rows"].items())
    recs = all(r["records_identical"] for d in rk.values() for r in d["rows"].values())
    moved = sum(len(r.get("differing", [])) for d in rk.values() for r in d["rows"].values())
    # the margins at the first of the two steps, where one run breaks the bond and the other does not
    tie = max((abs(m) for d in rk.values() for r in d["rows"].values() for t in r.get("near_ties", [])
               for m in (t["margin1"][0], t["marginN"][0]) if m is not None), default=None)
    r1 = ext.get(("velocity_ghosts", 1), {}).get("result") or {}
    r2 = ext.get(("velocity_ghosts", 2), {}).get("result") or {}
    bug = ""
    if r1 and r2 and (r2["velocity"] != r2["set"] or r1["periodic_velocity"] != r1["periodic_set"]):
        bug = ("* **Bug found while writing this report** (section 3, the rows marked found here, and Findings): after a `velocity` "
               "command the set-up force of the next run uses stale ghost velocities in the damping term, so damped "
               "scenes depend on the decomposition and on periodic images.\n")
    return f"""## Summary

* **Convergence** (section 1): undamped bonds second order (positions {O[('osc_g0', 1, 'pos')]:.2f} nonlinear,
  {O[('lin_g0', 1, 'pos')]:.2f} linear); damped bonds first order ({O[('osc_g0.2', 1, 'pos')]:.2f},
  {O[('lin_g0.2', 1, 'pos')]:.2f}), entirely explained by the half-step velocity in the damping (modified equation,
  measured/predicted error -> 1.00); break times below one step at every dt (first order, quantised); the oxidized
  block converges with order {O[('block', 1, 'pos')]:.2f} in positions, break times within one step, the same
  broken bonds at every dt. Errors at 2 ranks equal those at 1 rank.
* **Stability** (section 2): the undamped pair blows up exactly where pshell warns (W = 2) and pure damping at
  G = 2; combined, the boundary is W^2 + 2G = 4, where pshell warns as well; a rigid lattice blows up from
  W = {fmt(l_bad, 3)} (s_max = {s:.2f}), below the per-bond limit; pshell's network check warns from
  W = {2 / np.sqrt(s_net):.3f} (per-atom bound, {al['silent_blowup']} silent blow-ups on the lattice map).
* **LAMMPS** (section 4): bit-for-bit agreement (largest difference {fmt(max(sh + ox))}) wherever both codes enable
  on the same step; the remaining differences are the documented one-step enabling offset of `create_bonds`
  bonds and pshell keeping pending bonds with a solid end.
* **Ranks** (section 5): records identical at 1-4 ranks: {'yes' if recs else f'all but {moved} break(s) that moved by a step, each within {fmt(tie)} of eps_c'}; largest final-position
  difference {fmt(worst[0])} (`{worst[1]}`, {worst[2]} ranks).
{bug}"""


def findings(ext_results):
    """Numbered findings; the bug items are stated only if the re-measured numbers still show them."""
    items = []
    f1 = ext_results.get(("fifty_bonds", 1), {}).get("result") or {}
    f2 = ext_results.get(("fifty_bonds", 2), {}).get("result") or {}
    fifty = fifty_ok = None
    if f1 and f2:
        fifty = float(np.abs(np.array(f1["x_stale"]) - np.array(f2["x_stale"])).max())
        fifty_ok = float(np.abs(np.array(f1["x"]) - np.array(f2["x"])).max())
    r1 = ext_results.get(("velocity_ghosts", 1), {}).get("result") or {}
    r2 = ext_results.get(("velocity_ghosts", 2), {}).get("result") or {}
    if r1 and r2:
        if r2["velocity"] != r2["set"] or r1["periodic_velocity"] != r1["periodic_set"]:
            items.append(
                f"**Stale ghost velocities in the set-up force after `velocity` (bug).** `velocity` calls "
                f"`sim.invalidate(rebuild=False, forces=True)` (pshell/commands/modify.py); the next run's set-up "
                f"recomputes the forces without refreshing the ghosts, so the damping term of every bond whose "
                f"partner is a ghost uses the partner's velocity from before the command. Two atoms, gamma 0.5, "
                f"bond enabled at rest, then relative speed 0.1 given by `velocity one set` / `velocity two set`: "
                f"x1 after one step is {r2['velocity']!r} at 2 ranks (one atom per rank) against {r1['velocity']!r} "
                f"at 1 rank, and {r1['periodic_velocity']!r} against {r1['periodic_set']!r} on 1 rank when the pair "
                f"straddles a periodic boundary; the set-up damping force is half what it should be. With "
                f"`set atom ... vx` (which marks a rebuild) every case gives the right value. Damped scenes that set "
                f"velocities with `velocity` right before `run` therefore depend on the decomposition (the 50-bond "
                f"scene of section 3 differs by {fmt(fifty)} between 1 and 2 ranks without the work-around "
                f"`displace_atoms all move 0 0 0`, {fmt(fifty_ok)} with it). The examples are not affected (adding the work-around to the oxidize "
                f"deck changes its result at 2 ranks by {fmt(r2.get('example_dx'))}): a command that marks a rebuild "
                f"(there: `group`) between the previous run and `run` refreshes the ghosts at set-up; the bug needs "
                f"`velocity` to be the only change since the last run.")
        else:
            items.append("The stale-ghost-velocity problem after `velocity` (found while writing this report) is "
                         "no longer present: all cases agree.")
    items.append("**Per-bond stability warnings miss lattices; the network check is a bound** (section 2): the "
                 "per-bond rule (W >= 2, G >= 2, W^2 + 2G >= 4) is exact for a pair, but an atom with many bonds has "
                 "a lower limit. The network check, added after this report first showed silent lattice blow-ups, "
                 "applies the rule to each atom's summed bond stiffness; it is never late, but early by the factor "
                 "between the per-atom bound and the lattice's true largest mode (8 % in dt for the simple-cubic "
                 "lattice here).")
    ext_k = ext_results.get(("stiff_k", 1), {}).get("result") or {}
    msg = ext_k.get("first_error") or ""
    if "pending bond" in msg:
        items.append(f"**Misleading text of the bond-too-long error.** A bond enabled at step 1 that blew up "
                     f"(k = 1e6, dt 0.01, section 3) stops the run with \"{msg}\": the advice is about pending "
                     f"bonds, but this bond is enabled; a timestep hint would fit.")
    sw = ext_results.get(("shrink_line", 1), {}).get("result") or {}
    if sw and sw.get("ly_after", 1.0) < 1e-10:
        items.append(f"**A shrink-wrapped dimension with no extent collapses.** Two atoms on the x axis in "
                     f"`boundary s s s`: the box's y length is {fmt(sw['ly_before'])} after set-up and "
                     f"{fmt(sw['ly_after'])} after {sw['rebuilds']} more rebuilds (each rebuild pads by 1e-4 of the "
                     f"current length, not of the initial one), the volume {fmt(sw['volume'])}, and the thermo "
                     f"pressure {sw['pressure']}. LAMMPS refuses such a box (\"Cannot use neighbor bins - box size "
                     f"<< cutoff\"). Harmless for the bonds; the stability map of this report uses fixed boundaries "
                     f"for the pair.")
    return "## Findings\n\n" + "\n".join(f"{k}. {t}" for k, t in enumerate(items, 1)) + "\n"
