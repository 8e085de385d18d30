"""Section 3: extreme cases.  Each scenario is a collective job (run by :mod:`pshell.verify.worker` at
the rank counts listed in :data:`SCENARIOS`) that returns its measured numbers; :func:`describe`
turns them into the sentence of the page.  The same situations are pinned down as pytest tests in
tests/test_extreme_cases.py (written separately); this module re-measures them.

Unless stated: k = 1, m = 1, eps_c = 0.15, gamma = 0, dt = 0.01, the bond enabled at rest (r0 = 1)
before the velocities are set (see :func:`pshell.verify.common.pair_deck`).
"""

import math
import re

import numpy as np

from . import common


def _energy_pair(sim, k, ec=10.0):
    s = common.pair_state(sim)
    v = np.array(s["v"])
    u = s["r"] - 1.0
    return 0.5 * float((v ** 2).sum()) + k * u * u - k * u ** 4 / (2 * ec * ec)


# ---- scenarios ------------------------------------------------------------------------------------------
def eps_tiny():
    """eps_c = 1e-8: at rest the strain stays exactly 0 (bond holds); at relative speed 1e-5 the strain
    after one step is 1e-7 > 1e-8."""
    run = common.run_text(common.pair_deck(ec=1e-8, nsteps=1000))
    b = common.bonds(run.sim)
    rest = dict(btype=int(b["btype"][0]), enabled=int(b["enabled"][0]), r=common.pair_state(run.sim)["r"],
                error=run.error)
    run = common.run_text(common.pair_deck(ec=1e-8, nsteps=10, v2=(1e-5, 0, 0)))
    rec = common.broken_records()
    return dict(rest=rest, moving_break_step=int(rec["step"][0]) if len(rec) else None,
                strain_after_one_step=1e-5 * 0.01, nrecords=len(rec), error=run.error)


def eps_huge():
    """eps_c = 10: pulled at relative speed 1 (fix setforce keeps the velocities), breaks when
    r > 11 r0, i.e. 1000 steps after enabling; the 11-long bond must stay within the ghost reach."""
    run = common.run_text(common.pair_deck(ec=10.0, nsteps=1100, v1=(-0.5, 0, 0), v2=(0.5, 0, 0), setforce=True))
    rec = common.broken_records()
    step = int(rec["step"][0]) if len(rec) else None
    return dict(break_step=step, r_at_break=1.0 + (step - 1) * 0.01 if step else None,
                expected_step=1 + int(math.floor(10.0 / 0.01)) + 1, error=run.error, nrecords=len(rec))


def stiff_k():
    """k = 1e6 at dt 0.01 (W = 20): pshell warns and suggests a timestep; rerun at the suggested dt
    (W = 2, the marginal case) and at half of it, 2000 steps, relative speed 1e-3."""
    k = 1e6
    first = common.run_text(common.pair_deck(k=k, ec=10.0, dt=0.01, nsteps=200, v1=(-5e-4, 0, 0), v2=(5e-4, 0, 0)))
    m = re.search(r"use a timestep below ([0-9.eE+-]+)", " ".join(first.warnings))
    suggested = float(m.group(1)) if m else None
    out = dict(first_warnings=first.warnings, first_error=first.error, suggested=suggested, runs=[])
    for dt in ([suggested, 0.5 * suggested] if suggested else []):
        live = common.Live()
        live.do(common.pair_deck(k=k, ec=10.0, dt=dt, nsteps=0, v1=(-5e-4, 0, 0), v2=(5e-4, 0, 0)))
        e0 = _energy_pair(live.sim, k)
        err = live.do("run 2000")
        e1 = _energy_pair(live.sim, k) if not err else float("inf")
        live.finish()
        out["runs"].append(dict(dt=dt, W=dt * math.sqrt(2 * k / 0.5), warned=bool(live.warnings), error=err,
                                ratio=e1 / e0))
    return out


def overdamped():
    """gamma = 10 (damping ratio gamma / (2 sqrt(2 k mu)) = 5, G = 0.2): u = r - r0 from a relative speed
    0.1 rises once and creeps back without crossing zero; compared with the analytic over-damped
    solution.  And gamma = 110 (G = 2.2 >= 2): the explicit damping blows up."""
    from .reference import linear_exact
    gamma, dt = 10.0, 0.01
    live = common.Live()
    live.do(common.pair_deck(ec=10.0, gamma=gamma, dt=dt, nsteps=0, v1=(-0.05, 0, 0), v2=(0.05, 0, 0)))
    us, errs, errs_mod = [], [], []
    f = 1.0 - 0.5 * dt * gamma / 0.5                 # modified equation of the lagged damping (section 1)
    for n in range(1, 301):
        live.do("run 1")
        u = common.pair_state(live.sim)["r"] - 1.0
        us.append(u)
        ue, _ = linear_exact(n * dt, 2.0, gamma / 0.5, 0.0, 0.1)
        um, _ = linear_exact(n * dt, 2.0 / math.sqrt(f), gamma / 0.5 / f, 0.0, 0.1)
        errs.append(abs(u - ue))
        errs_mod.append(abs(u - um))
    live.finish()
    over = common.run_text(common.pair_deck(ec=10.0, gamma=110.0, dt=dt, nsteps=300, v1=(-0.05, 0, 0),
                                            v2=(0.05, 0, 0)))
    return dict(zeta=gamma / (2 * math.sqrt(2 * 1.0 * 0.5)), G=dt * gamma / 0.5, umin=min(us), umax=max(us),
                uend=us[-1], sign_changes=int(np.sum(np.diff(np.sign(us)) != 0)), maxerr=max(errs),
                maxerr_mod=max(errs_mod),
                big_G=dt * 110.0 / 0.5, big_warnings=over.warnings, big_error=over.error)


def coincident():
    """Atoms 1e-9 apart when the bond enables (r0 = 1e-9), and exactly coincident."""
    run = common.run_text(common.pair_deck(x1=(0, 0, 0), x2=(1e-9, 0, 0), nsteps=100))
    b = common.bonds(run.sim)
    st = common.pair_state(run.sim)
    near = dict(r0=float(b["r0"][0]), enabled=int(b["enabled"][0]), btype=int(b["btype"][0]), r=st["r"],
                finite=bool(np.isfinite(np.array(st["x"])).all() and np.isfinite(np.array(st["v"])).all()),
                error=run.error)
    run = common.run_text(common.pair_deck(x1=(0, 0, 0), x2=(1e-9, 0, 0), nsteps=10, v2=(1e-3, 0, 0)))
    rec = common.broken_records()
    near_moving = dict(break_step=int(rec["step"][0]) if len(rec) else None, error=run.error)
    run = common.run_text(common.pair_deck(x1=(0, 0, 0), x2=(0, 0, 0), nsteps=10))
    return dict(near=near, near_moving=near_moving, exact_error=run.error)


def tform_zero():
    """t/form 0 with create_bonds: nothing at run set-up (``run 0``), enabled at the first tick."""
    live = common.Live()
    live.do(common.pair_deck(nsteps=0, enable_first=False, v1=(-0.01, 0, 0), v2=(0.01, 0, 0)))
    b0 = common.bonds(live.sim)
    live.do("run 1")
    b1 = common.bonds(live.sim)
    r1 = common.pair_state(live.sim)["r"]
    live.finish()
    return dict(after_run0=int(b0["enabled"][0]), after_step1=int(b1["enabled"][0]), r0=float(b1["r0"][0]),
                r_step1=r1, error=live.error)


def at_break_strain():
    """r0 = 1, then atom 2 moved to r = 1.2 exactly with eps_c = 0.2 (fix setforce: nothing moves):
    strain 0.19999999999999996 is not > 0.2; then r = 1.2000001 breaks on the next step."""
    live = common.Live()
    live.do(common.pair_deck(ec=0.2, nsteps=0, setforce=True))
    live.do("set atom 2 x 0.7\nrun 100")
    b = common.bonds(live.sim)
    r = common.pair_state(live.sim)["r"]
    held = dict(btype=int(b["btype"][0]), r=r, strain=(r - float(b["r0"][0])) / float(b["r0"][0]))
    live.do("set atom 2 x 0.7000001\nrun 5")
    live.finish()
    rec = common.broken_records()
    return dict(held=held, over_break_step=int(rec["step"][0]) if len(rec) else None,
                error=live.error, repr_strain=repr(held["strain"]))


def periodic_rank():
    """A bond across the periodic x boundary that is also the boundary between the first and the last
    rank (``processors * 1 1``, box 0..20): oscillating and drifting 2000 steps, against the same pair
    in the middle of the box; then a breaking run: its record's reference midpoint."""
    box = [(0, 20), (-5, 5), (-5, 5)]
    v1, v2 = (0.35, 0, 0), (0.25, 0, 0)                       # x1 - x2 = +0.5 (min image): oscillates, drifts 0.3
    kw = dict(box=box, boundary="p f f", processors="* 1 1", nsteps=2000, v1=v1, v2=v2)
    live = common.Live()
    live.do(common.pair_deck(x1=(0.25, 0, 0), x2=(19.75, 0, 0), **dict(kw, nsteps=0)))
    nown = live.sim.par.allgather(int(live.sim.particles.nlocal))
    live.do("run 2000")
    sc = common.pair_state(live.sim)
    live.finish()
    mid = common.run_text(common.pair_deck(x1=(10.25, 0, 0), x2=(9.75, 0, 0), **kw))
    sm = common.pair_state(mid.sim)
    xc, xm = np.array(sc["x"]), np.array(sm["x"])
    # the crossing pair is the middle pair shifted by -10, modulo the box length 20
    d = xc - (xm - np.array([10.0, 0, 0]))
    d[:, 0] -= 20.0 * np.round(d[:, 0] / 20.0)
    diff = float(np.abs(d).max())
    cross = live
    brk = common.run_text(common.pair_deck(x1=(0.25, 0, 0), x2=(19.75, 0, 0), box=box, boundary="p f f",
                                           processors="* 1 1", nsteps=300, v1=(0.2, 0, 0), v2=(-0.2, 0, 0)))
    rec = common.broken_records()
    return dict(r_cross=sc["r"], r_mid=sm["r"], max_dx=diff, drift=sc["xcm"] - 0.0, owned_at_start=nown, errors=[cross.error, mid.error, brk.error],
                record=[float(rec["x"][0]), float(rec["x_ref"][0]), int(rec["step"][0])] if len(rec) else None,
                x=xc.tolist())


def many_breaks(n=33):
    """A simple-cubic block n^3 with every nearest-neighbour pair bonded (3 n^2 (n-1) bonds, eps_c 0.01),
    enabled at rest, then a uniform dilation velocity field (strain 0.02 per step): every bond breaks
    in one step.  Records counted in the log; the breaking step timed against a quiet step."""
    import time
    text = f"""units lj
dimension 3
atom_style bond
boundary s s s
lattice sc 1.0
region box block -1 {n} -1 {n} -1 {n}
create_box 1 box bond/types 1
region body block -0.25 {n - 0.75} -0.25 {n - 0.75} -0.25 {n - 0.75}
create_atoms 1 region body
mass 1 1.0
pair_style zero 1.1
pair_coeff * *
bond_style rheo/shell t/form 0 store/local brk 1000 id1 id2 time x y z
bond_coeff 1 1.0 0.01 0.0
create_bonds many all all 1 0.9 1.1
fix 1 all nve
timestep 0.01
thermo 0
run 1
"""
    live = common.Live()
    live.do(text)
    nbonds = int(live.sim.par.sum(int(live.sim.bonds.n)))
    comm = common.world()
    comm.Barrier()
    t0 = time.perf_counter()
    live.do("run 10")
    quiet = (time.perf_counter() - t0) / 10
    v = 2.0 * (n - 1) / 2
    live.do("\n".join(f"velocity all ramp v{d} {-v} {v} {d} 0 {n - 1} sum yes units box" for d in "xyz"))
    t0 = time.perf_counter()
    live.do("run 1")
    t_break = time.perf_counter() - t0
    step = int(live.sim.step)
    live.finish()
    rec = common.broken_records()
    pairs = {(int(a), int(b)) for a, b in zip(rec["id1"], rec["id2"])}
    return dict(natoms=int(live.sim.natoms), nbonds=nbonds, nrecords=len(rec), unique=len(pairs),
                steps=sorted({int(t) for t in rec["step"]}), step=step, quiet_step=quiet, break_step=t_break,
                error=live.error)


def fifty_bonds_text(workaround=True):
    n = 50
    pts = []
    for i in range(n):
        z = 1 - 2 * (i + 0.5) / n
        rho = math.sqrt(1 - z * z)
        phi = i * math.pi * (3 - math.sqrt(5))
        pts.append((rho * math.cos(phi), rho * math.sin(phi), z))
    lines = ["units lj", "dimension 3", "atom_style bond", "boundary f f f",
             "region box block -10 10 -10 10 -10 10", "create_box 1 box bond/types 1",
             "create_atoms 1 single 0 0 0 units box"]
    lines += [f"create_atoms 1 single {x!r} {y!r} {z!r} units box" for x, y, z in pts]
    lines += ["mass 1 1.0", "pair_style zero 1.5", "pair_coeff * *", "bond_style rheo/shell t/form 0",
              "bond_coeff 1 1.0 0.15 0.1"]
    lines += [f"create_bonds single/bond 1 1 {j}" for j in range(2, n + 2)]
    lines += ["fix 1 all nve", "timestep 0.01", "thermo 0", "compute nb all nbond/atom", "run 1",
              "velocity all create 0.001 87287 dist gaussian"]
    if workaround:
        # work-around of the stale-ghost-velocity bug (see velocity_ghosts): force a ghost rebuild
        lines.append("displace_atoms all move 0 0 0 units box")
    lines.append("run 2000")
    return "\n".join(lines) + "\n"


def fifty_bonds():
    """One atom bonded to 50 atoms on a unit sphere around it (Fibonacci points), gamma 0.1, random
    velocities; 2000 steps.  Bonds per atom, momentum, positions (compared across rank counts), also
    without the work-around of the stale-ghost-velocity bug."""
    stale = common.run_text(fifty_bonds_text(workaround=False))
    x_stale = common.particles(stale.sim)["x"].tolist()
    run = common.run_text(fifty_bonds_text())
    b = common.bonds(run.sim)
    p = common.particles(run.sim)
    hub = int(np.count_nonzero(((b["tag1"] == 1) | (b["tag2"] == 1)) & (b["btype"] > 0)))
    enabled = int(np.count_nonzero((b["enabled"] == 1) & (b["btype"] > 0)))
    mom = float(np.abs((p["mass"][:, None] * p["v"]).sum(axis=0)).max())
    rec = common.broken_records()
    return dict(hub_bonds=hub, enabled=enabled, momentum=mom, nbroken=len(rec), x=p["x"].tolist(),
                x_stale=x_stale, error=run.error)


def shrink_line():
    """(Found here) two atoms on the x axis in a shrink-wrapped box, rebuilding every step."""
    from ..output import thermo_keywords
    live = common.Live()
    live.do(common.pair_deck(boundary="s s s", nsteps=0, v1=(-0.001, 0, 0), v2=(0.001, 0, 0)))
    before = float(live.sim.box.prd[1])
    nb = live.sim.nbuilds
    live.do("neigh_modify every 1 delay 0 check no\nrun 5")
    after = float(live.sim.box.prd[1])
    with np.errstate(all="ignore"):
        try:
            press = repr(float(thermo_keywords.pressure(live.sim)))
        except Exception as e:              # a ZeroDivisionError would be a finding too
            press = f"{type(e).__name__}"
    out = dict(ly_before=before, ly_after=after, volume=float(live.sim.box.volume), pressure=press,
               rebuilds=int(live.sim.nbuilds - nb), error=live.error)
    live.finish()
    return out


def oscillator_on(x_center=0.0, nsteps=1000):
    """The undamped oscillator of section 1 (relative speed 0.1) centred at ``x_center``: final positions
    and which ranks own the atoms (used for 'all atoms on one rank' and 'more ranks than atoms')."""
    run = common.run_text(common.pair_deck(x1=(x_center - 0.5, 0, 0), x2=(x_center + 0.5, 0, 0),
                                           v1=(-0.05, 0, 0), v2=(0.05, 0, 0), nsteps=nsteps, gamma=0.2,
                                           processors="* 1 1"))
    owned = run.sim.par.allgather(int(run.sim.particles.nlocal))
    st = common.pair_state(run.sim)
    return dict(x=st["x"], v=st["v"], owned=owned, error=run.error)


def velocity_ghosts():
    """Found while writing this report: after a ``velocity`` command (which does not mark ghosts for
    rebuild) the force of the next run's set-up uses stale ghost velocities in the damping term.  Two
    atoms (one per rank at 2 ranks; or across a periodic boundary, where even 1 rank uses a ghost image),
    gamma 0.5, bond enabled at rest, then relative speed 0.1 given by ``velocity GROUP set``, or by
    ``set atom`` (which rebuilds ghosts); x of atom 1 after one step."""
    out = {}
    box = [(0, 20), (-5, 5), (-5, 5)]
    for geometry, kw, sign in (("", dict(), -1.0),
                               ("periodic_", dict(x1=(0.25, 0, 0), x2=(19.75, 0, 0), box=box, boundary="p f f"), 1.0)):
        base = common.pair_deck(gamma=0.5, nsteps=0, extra="group one id 1\ngroup two id 2", **kw)
        v = 0.05 * sign
        for key, cmd in (("velocity", f"velocity one set {v} 0 0 units box\nvelocity two set {-v} 0 0 units box"),
                         ("set", f"set atom 1 vx {v}\nset atom 2 vx {-v}")):
            live = common.Live()
            live.do(base)
            live.do(cmd + "\nrun 1")
            out[geometry + key] = common.pair_state(live.sim)["x"][0][0]
            live.finish()
    # the oxidize example (velocity ramp before its second run) with and without the work-around
    text = open(common.OXIDIZE_DECK).read()
    fixed, n = re.subn(r"^(velocity\s+all\s+ramp[^\n]*)$", r"\g<1>\ndisplace_atoms all move 0 0 0 units box", text,
                       flags=re.M)
    v = dict(nx=10, ny=5, nz=5, tform=0.25, nform=60, npull=400, vpull=0.5, nthermo=10 ** 9, ndump=460)
    xs = [common.particles(common.run_text(t, variables=v).sim)["x"] for t in (text, fixed)]
    out["example_dx"] = float(np.abs(xs[0] - xs[1]).max()) if n == 1 else None
    return out


def fixed_boundary():
    """An atom (pending bond, no force) moving at speed 1 towards the fixed wall x = 2."""
    run = common.run_text(common.pair_deck(box=(-2, 2), x2=(1.5, 0, 0), v2=(1.0, 0, 0), tform=100.0,
                                           enable_first=False, nsteps=200))
    return dict(error=run.error)


SCENARIOS = [
    # (key, title, function, kwargs, rank counts)
    ("eps_tiny", "eps_c = 1e-8", "eps_tiny", {}, [1]),
    ("eps_huge", "eps_c = 10", "eps_huge", {}, [1, 2]),
    ("stiff_k", "k = 1e6 and the suggested dt", "stiff_k", {}, [1]),
    ("overdamped", "over-damped bond", "overdamped", {}, [1]),
    ("coincident", "almost (1e-9) and exactly coincident atoms at enabling", "coincident", {}, [1]),
    ("tform_zero", "t/form = 0", "tform_zero", {}, [1]),
    ("at_break_strain", "a bond exactly at the break strain", "at_break_strain", {}, [1]),
    ("periodic_rank", "a bond crossing a periodic and a rank boundary at once", "periodic_rank", {}, [1, 2]),
    ("many_breaks", "104,544 bonds breaking in one step", "many_breaks", {}, [1, 2]),
    ("fifty_bonds", "an atom with 50 bonds", "fifty_bonds", {}, [1, 2]),
    ("one_rank", "all atoms on one rank", "oscillator_on", {"x_center": 5.0}, [1, 2]),
    ("more_ranks", "more ranks than atoms", "oscillator_on", {}, [1, 3, 4]),
    ("fixed_boundary", "an atom leaving a fixed boundary", "fixed_boundary", {}, [1, 2]),
    ("velocity_ghosts", "(found here) damping at run set-up after a `velocity` command", "velocity_ghosts", {}, [1, 2]),
    ("shrink_line", "(found here) a shrink-wrapped box around atoms on a line", "shrink_line", {}, [1]),
]


def jobs_for(nprocs):
    return [dict(name=key, func=f"pshell.verify.extremes:{func}", kwargs=kw)
            for key, _, func, kw, ranks in SCENARIOS if nprocs in ranks]


def collect(log=print):
    counts = sorted({n for *_, ranks in SCENARIOS for n in ranks})
    results = {}
    for n in counts:
        res, wall = common.launch(jobs_for(n), n, label="extremes")
        for r in res:
            results[(r["name"], n)] = r
        log(f"  extremes: {len(res)} scenarios at {n} rank(s) in {wall:.1f} s")
    return results


def _max_dx(a, b):
    return float(np.abs(np.array(a) - np.array(b)).max())


def describe(results):
    """Rows (title, ranks, measured outcome) for the page, built from the measured numbers."""
    f = common.fmt
    rows = []
    R = {k: (v["result"] if v["result"] is not None else {"error": v["error"]}) for k, v in results.items()}
    W = {k: v["wall"] for k, v in results.items()}
    for key, title, _, _, ranks in SCENARIOS:
        r = R[(key, 1)]
        if key == "eps_tiny":
            rest = r["rest"]
            text = (f"At rest for 1000 steps the bond stays enabled (type {rest['btype']}, r = {rest['r']!r}: "
                    f"strain exactly 0, not > 1e-8). At relative speed 1e-5 the strain after one step is "
                    f"{r['strain_after_one_step']:.0e} > 1e-8: broken at step {r['moving_break_step']} (enabled at "
                    f"step 1), {r['nrecords']} record.")
        elif key == "eps_huge":
            r2 = R[(key, 2)]
            text = (f"Pulled at relative speed 1: breaks at step {r['break_step']} (r = {f(r['r_at_break'], 6)} > 11 r0; "
                    f"expected first step past r = 11: {r['expected_step']}); 2 ranks: step {r2['break_step']}, "
                    f"error: {r2['error'] or 'none'} (the 11-long bond stays within the ghost reach, "
                    f"(1 + eps_c) x creation distance).")
        elif key == "stiff_k":
            runs = r["runs"]
            parts = [f"dt {f(x['dt'], 4)} (W = {f(x['W'], 4)}): {'warned' if x['warned'] else 'no warning'}, "
                     + (f"stopped: {x['error']}" if x["error"] else f"energy ratio after 2000 steps {f(x['ratio'])}")
                     for x in runs]
            text = (f"dt 0.01 (W = 20): pshell warns \"{r['first_warnings'][0] if r['first_warnings'] else 'nothing'}\"; "
                    f"the run {'stops: ' + r['first_error'] if r['first_error'] else 'completes'}. "
                    f"Rerun at the suggested dt and half of it: " + "; ".join(parts) + ".")
        elif key == "overdamped":
            text = (f"gamma 10 (damping ratio {f(r['zeta'])}, G = {f(r['G'])}): u = r - r0 rises to {f(r['umax'])} "
                    f"and decays to {f(r['uend'])} at t = 3 with {r['sign_changes']} sign changes (min u = {f(r['umin'])}); "
                    f"max |u - u_analytic| = {f(r['maxerr'])} over 300 steps ({f(100 * r['maxerr'] / r['umax'], 2)}% of the peak: "
                    f"the first-order error of the lagged damping; against the modified equation of section 1, "
                    f"(1 - G/2) mu u'' = ..., the difference is {f(r['maxerr_mod'])}). gamma 110 (G = {f(r['big_G'])}): "
                    f"warning \"{r['big_warnings'][0] if r['big_warnings'] else 'none'}\"; "
                    f"{'stopped: ' + r['big_error'] if r['big_error'] else 'ran to the end'}.")
        elif key == "coincident":
            nr = r["near"]
            text = (f"r = 1e-9: the bond enables with r0 = {nr['r0']!r}, stays enabled at rest for 100 steps, all "
                    f"values finite: {nr['finite']}; moving apart at 1e-3 it breaks at step "
                    f"{r['near_moving']['break_step']} (strain 1e4). r = 0: pshell stops: \"{r['exact_error']}\".")
        elif key == "tform_zero":
            text = (f"After `run 0` (set-up only) the bond is pending (enabled = {r['after_run0']}); after the first "
                    f"step enabled = {r['after_step1']} with r0 = {r['r0']!r} = the distance at step 1 "
                    f"({r['r_step1']!r}).")
        elif key == "at_break_strain":
            h = r["held"]
            text = (f"r = {h['r']!r}, r0 = 1: strain {r['repr_strain']} is not > 0.2, the bond holds for 100 steps "
                    f"(type {h['btype']}); at r = 1.2000001 it breaks at step {r['over_break_step']} (the next step).")
        elif key == "periodic_rank":
            r2 = R[(key, 2)]
            rec = r2["record"]
            text = (f"2 ranks, atoms owned {r2['owned_at_start']} (one each side of the periodic/rank boundary): after "
                    f"2000 steps (the pair oscillates and drifts {f(r2['drift'], 3)} in x through the boundary) positions differ "
                    f"from the same pair in the middle of the box (shifted by half a box) by {f(r2['max_dx'])} (1 rank: {f(r['max_dx'])}); 1 vs 2 ranks: "
                    f"{f(_max_dx(r['x'], r2['x']))}. Breaking run: record at step {rec[2]}, midpoint x = "
                    f"{f(rec[0], 6)}, x/ref = {f(rec[1], 6)} (the reference atoms sat at 0.25 and 19.75: the "
                    f"minimum-image midpoint 0, not 10).")
        elif key == "many_breaks":
            r2 = R[(key, 2)]
            text = (f"{r['natoms']} atoms, {r['nbonds']} bonds; one step breaks {r['nrecords']} "
                    f"({r['unique']} distinct pairs, all at step {r['steps']}); that step took {f(r['break_step'])} s "
                    f"(incl. run set-up) against {f(r['quiet_step'])} s for a quiet step. 2 ranks: {r2['nrecords']} "
                    f"records, {r2['unique']} distinct, step {r2['steps']}, {f(r2['break_step'])} s.")
        elif key == "fifty_bonds":
            r2 = R[(key, 2)]
            text = (f"The hub holds {r['hub_bonds']} bonds ({r['enabled']} enabled after 2000 steps, {r['nbroken']} "
                    f"broken); total momentum {f(r['momentum'])}; 1 vs 2 ranks max |dx| = "
                    f"{f(_max_dx(r['x'], r2['x']))} (without the work-around described in the `velocity` row below: "
                    f"{f(_max_dx(r['x_stale'], r2['x_stale']))}).")
        elif key == "one_rank":
            r2 = R[(key, 2)]
            text = (f"Pair at x = 4.5, 5.5 at 2 ranks: atoms per rank {r2['owned']}; final positions vs 1 rank: "
                    f"max |dx| = {f(_max_dx(r['x'], r2['x']))}, max |dv| = {f(_max_dx(r['v'], r2['v']))}.")
        elif key == "more_ranks":
            parts = [f"{n} ranks: atoms per rank {R[(key, n)]['owned']}, max |dx| vs 1 rank "
                     f"{f(_max_dx(r['x'], R[(key, n)]['x']))}" for n in ranks[1:]]
            text = "; ".join(parts) + "."
        elif key == "velocity_ghosts":
            r2 = R[(key, 2)]
            text = (f"x of atom 1 after one step; atoms at -0.5, 0.5 (on two ranks at 2 ranks): `velocity`: 1 rank "
                    f"{r['velocity']!r}, 2 ranks {r2['velocity']!r}; `set atom`: {r['set']!r} and {r2['set']!r}. "
                    f"Atoms at 0.25, 19.75 across the periodic x boundary: `velocity`: 1 rank {r['periodic_velocity']!r}, "
                    f"2 ranks {r2['periodic_velocity']!r}; `set atom`: {r['periodic_set']!r} and {r2['periodic_set']!r}. "
                    + ("Where the partner is a ghost (another rank, or a periodic image even on 1 rank) the set-up force "
                       "after `velocity` used the ghost's velocity from before the command (0): half the damping force. "
                       "Work-around used in this report: `displace_atoms all move 0 0 0` after `velocity`. "
                       f"The oxidize example with that line added after its `velocity all ramp`: max |dx| "
                       f"{f(r2['example_dx'])} at 2 ranks (unaffected: its `group` commands mark a rebuild "
                       "after the first run)."
                       if r2["velocity"] != r2["set"] or r["periodic_velocity"] != r["periodic_set"] else
                       "All agree: no stale ghost velocities."))
        elif key == "shrink_line":
            text = (f"`boundary s s s`, atoms on the x axis, rebuild every step: box y length {f(r['ly_before'])} after "
                    f"set-up, {f(r['ly_after'])} after {r['rebuilds']} rebuilds; volume {f(r['volume'])}; thermo "
                    f"pressure {r['pressure']}; run error: {r['error'] or 'none'}.")
        elif key == "fixed_boundary":
            r2 = R[(key, 2)]
            text = f"1 rank: \"{r['error']}\"; 2 ranks: \"{r2['error']}\"."
        rows.append((title, ", ".join(str(n) for n in ranks), text,
                     sum(W[(key, n)] for n in ranks)))
    return rows
