"""The ``run`` command: set-up, the timestep loop (:class:`pshell.step.Step`), and the LAMMPS-style summary."""

import time

import numpy as np

from ..deck.args import to_int, yes_no
from ..deck.limits import MAX_RUN_STEPS, MAX_STEP
from ..errors import DeckError, NotImplementedInPshell
from ..timing import SECTIONS
from . import command


@command("run")
def run(deck, args):
    """``run N [upto] [pre yes|no] [post yes|no]``"""
    if not args:
        raise DeckError("run: expected a number of steps")
    sim = deck.sim
    n = to_int(args[0], "number of steps")
    upto = False
    post = True
    i = 1
    while i < len(args):
        if args[i] == "upto":
            upto = True
            i += 1
        elif args[i] in ("pre", "post") and i + 1 < len(args):
            flag = yes_no(args[i + 1], args[i])
            if args[i] == "post":
                post = flag
            i += 2
        elif args[i] in ("start", "stop", "every"):
            raise NotImplementedInPshell(f"run {args[i]}")
        else:
            raise DeckError(f"run: unexpected '{args[i]}'")
    nsteps = n - sim.step if upto else n
    if nsteps < 0:
        raise DeckError(f"run {n} upto: the current step {sim.step} is already past {n}" if upto else
                        f"expected a number of steps >= 0, got {n}")
    if nsteps > MAX_RUN_STEPS:
        raise DeckError(f"{nsteps} steps in one run is more than the limit {MAX_RUN_STEPS} (2^31 - 1, as in "
                        f"LAMMPS); split it into several run commands")
    if sim.step + nsteps > MAX_STEP:
        raise DeckError(f"the run would end at step {sim.step + nsteps}, beyond the last step {MAX_STEP} "
                        f"(2^63 - 1) a step counter can hold")
    if sim.print_step_only:
        from ..step import StepPrinted, print_step   # here: pshell.step imports the styles, which import this
        print_step(sim, f"at its first run ('run {' '.join(args)}')")
        raise StepPrinted()
    run_steps(sim, nsteps, post)


def run_steps(sim, nsteps, post=True):
    """Set up, run ``nsteps`` timesteps of the scene's passes with their outputs, print the summary
    (collective)."""
    out = sim.out
    sim.run_first = sim.step
    sim.run_last = sim.step + nsteps
    sim.setup()
    for c in sim.computes.values():
        c.init(sim)
    for d in sim.dumps:
        d.init(sim)
    sim.thermo.validate()
    if sim.checks is not None:
        sim.checks.start_run(sim)
    sim.timers.reset()
    builds0 = sim.nbuilds
    out.print(f"Setting up Verlet run ...\n  Unit style    : {sim.units.style}\n  Current step  : {sim.step}\n"
              f"  Time step     : {sim.dt:g}")
    sim.running = True
    sim.run_wall_start = time.perf_counter()
    cpu0 = time.process_time()
    try:
        sim.thermo.header()
        sim.passes.run(nsteps)
        loop = time.perf_counter() - sim.run_wall_start
        cpu = time.process_time() - cpu0
        sim.thermo.footer()
    finally:
        sim.running = False
    if post:
        summary(sim, nsteps, loop, sim.nbuilds - builds0, cpu)
    out.flush()


def _print_parts(sim, loop):
    """The finer timers inside the sections (pshell only; collective: every rank has the same parts,
    since the passes that start them are the same on every rank)."""
    names = sim.timers.parts()
    if not names:
        return
    times = np.array([sim.timers.total[s] for s in names])
    mins, maxs, avgs = sim.par.min(times), sim.par.max(times), sim.par.sum(times) / sim.par.size
    out = sim.out
    out.print("Parts of the sections above (pshell):")
    out.print("Part             |  min time  |  avg time  |  max time  | %total")
    out.print("-----------------------------------------------------------------")
    for k, name in enumerate(names):
        pct = 100.0 * avgs[k] / loop if loop > 0 else 0.0
        out.print(f"{name:<17}| {mins[k]:<10.5g} | {avgs[k]:<10.5g} | {maxs[k]:<10.5g} |{pct:6.2f}")
    out.print("")


def summary(sim, nsteps, loop, nbuilds, cpu):
    """Loop time, performance, CPU use and the timing breakdown, as LAMMPS prints them (collective).

    ``cpu`` is this rank's CPU time of the loop (s); the CPU use is its average over the ranks per
    second of loop time, as LAMMPS's: below 100 % the process waited for a core (a shared machine),
    and time spent waiting in MPI counts as CPU time."""
    par, out = sim.par, sim.out
    natoms = sim.natoms
    out.print(f"Loop time of {loop:g} on {par.size} procs for {nsteps} steps with {natoms} atoms\n")
    if loop > 0 and nsteps > 0:
        sps = nsteps / loop
        per_day = sps * sim.dt * 86400.0
        unit = "tau/day" if sim.units.style == "lj" else "s/day"
        asps = sps * natoms
        aunit, aval = ("Matom-step/s", asps / 1e6) if asps >= 1e6 else ("katom-step/s", asps / 1e3)
        out.print(f"Performance: {per_day:.3f} {unit}, {sps:.3f} timesteps/s, {aval:.3f} {aunit}")
        out.print(f"  ({asps:.6g} atom-steps/s on {par.size} MPI ranks)")
        out.print(f"{100.0 * par.sum(cpu) / par.size / loop:.1f}% CPU use with {par.size} MPI tasks x 1 OpenMP "
                  f"threads\n")
    times = np.array([sim.timers.total[s] for s in SECTIONS])
    mins, maxs, avgs = par.min(times), par.max(times), par.sum(times) / par.size
    other = max(loop - float(avgs.sum()), 0.0)
    out.print("MPI task timing breakdown:")
    out.print("Section |  min time  |  avg time  |  max time  |%varavg| %total")
    out.print("---------------------------------------------------------------")
    for k, s in enumerate(SECTIONS):
        var = 100.0 * (maxs[k] - mins[k]) / avgs[k] if avgs[k] > 0 else 0.0
        pct = 100.0 * avgs[k] / loop if loop > 0 else 0.0
        out.print(f"{s.capitalize():<8}| {mins[k]:<10.5g} | {avgs[k]:<10.5g} | {maxs[k]:<10.5g} |{var:6.1f} |{pct:6.2f}")
    out.print(f"{'Other':<8}|            | {other:<10.5g} |            |       |"
              f"{(100.0 * other / loop if loop > 0 else 0.0):6.2f}\n")
    _print_parts(sim, loop)
    p = sim.particles
    counts = np.array([p.nlocal, p.nghost, int(sim.nbr_start[p.nlocal]) if p.nlocal else 0], dtype=np.float64)
    cmin, cmax, csum = par.min(counts), par.max(counts), par.sum(counts)
    for k, name in enumerate(("Nlocal", "Nghost", "Neighs")):
        out.print(f"{name + ':':<20}{csum[k] / par.size:g} ave {cmax[k]:g} max {cmin[k]:g} min")
    out.print(f"\nTotal # of neighbors = {int(csum[2])}")
    if natoms:
        out.print(f"Ave neighs/atom = {csum[2] / natoms:g}")
    out.print(f"Neighbor list builds = {nbuilds}")
    b = sim.bonds
    live = int(par.sum(int(np.count_nonzero(b.btype[:b.n] > 0))))
    if sim.bond_style is not None:
        out.print(f"Bonds of type > 0 = {live}")
        out.print(sim.bond_style.records.summary(sim))
