"""``fix rheo ... interface/reconstruct`` (RHEO_SPEC 3.11, pshell.kernels.sph.interface).

* The reconstruction kernel against a direct double loop written here from RHEO_SPEC 3.11 (chi, the
  solid density from the fluid pressure and the relative accelerations), on a random 2D cloud.
* tests/data/interface_lammps/in.interface_channel (README there): a periodic 2D channel between
  two walls, the top wall sliding, with shifting, rho/damp, artificial viscosity and surface
  detection, against LAMMPS 22Jul2025u4's 1-rank dump after 1, 10 and 100 steps, serially and at 2
  ranks (atoms by ID, decision P10).
* 2 ranks against 1 rank, a restart in the middle continuing bitwise (fp_store is in the file), and
  the one-line refusals.
"""

import os

import numpy as np
import pytest
from mpi4py import MPI

from pshell import Simulation
from pshell.errors import DeckError, NotImplementedInPshell
from pshell.io.dumpfile import read_dump

HERE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "data", "interface_lammps")
COMM = MPI.COMM_WORLD


def channel(run=None, dump=None, deck="channel"):
    """The reference deck ``in.interface_<deck>`` without its LAMMPS-only output lines, with pshell's
    own dump (every step) and ``run`` instead of its run."""
    lines = []
    with open(os.path.join(HERE, f"in.interface_{deck}")) as fh:
        for line in fh.read().splitlines():
            if line.startswith("dump "):
                columns = line.split()[6:]        # LAMMPS's reference columns
            if line.startswith(("variable           ref_next", "dump", "run")):
                continue
            lines.append(line)
    if dump:
        lines.append(f"dump ours all custom 1 {dump} {' '.join(columns)}")
        lines.append("dump_modify ours format float %.17g sort id")
    if run is not None:
        lines.append(f"run {run}")
    return "\n".join(lines) + "\n"


# ---- the reconstruction against a direct sum -------------------------------------------------------------

def _quintic_w(r, h):
    """LAMMPS's 2D quintic W (RHEO_SPEC 3.2), written out independently."""
    s = 3.0 * r / h
    w = np.where(s <= 3.0, (3.0 - s) ** 5, 0.0)
    w -= np.where(s <= 2.0, 6.0 * (2.0 - s) ** 5, 0.0)
    w += np.where(s <= 1.0, 15.0 * (1.0 - s) ** 5, 0.0)
    return w * 7.0 / (478.0 * np.pi) * 9.0 / (h * h)


def test_reconstruction_matches_a_direct_double_loop():
    """chi_i = sum_same W / sum_all W, and for a solid s with fluid neighbours f
    rho_s = max(0.1, rho(sum_f W (p_f - rho_f (a_s - a_f).dx) / sum_f W)) with the linear law
    rho(p) = p/c^2 + rho0; a solid without fluid neighbours gets rho0.  Tolerance 1e-13 relative:
    the same sums in another order (round-off ~1e-16 per term, ~30 terms)."""
    from pshell.kernels.sph import interface as kiface
    from pshell.kernels.sph.pairs import from_lists
    from pshell.kernels.sph.smoothing import QUINTIC, prefactors

    rng = np.random.default_rng(7)
    h, csq, rho0 = 2.5, 4.0, 1.3
    n = 60
    x = np.zeros((n, 3))
    x[:, :2] = rng.uniform(0.0, 8.0, (n, 2))
    x[50:, :2] = rng.uniform(20.0, 22.0, (10, 2))   # a solid cluster with no fluid neighbours
    status = np.where(x[:, 0] < 3.0, 1, 0).astype(np.int32)
    status[50:] = 1
    rho = rng.uniform(0.9, 1.1, n)
    fp = rng.normal(0.0, 0.3, (n, 3))
    fp[:, 2] = 0.0
    pairs = [(i, j) for i in range(n) for j in range(i + 1, n) if np.sum((x[i] - x[j]) ** 2) < h * h]
    start = np.zeros(n + 1, dtype=np.int64)
    for i, _ in pairs:
        start[i + 1] += 1
    start = np.cumsum(start).astype(np.int64)
    nbr = np.array([j for _, j in pairs], dtype=np.int32)
    table = from_lists(kernel_id=QUINTIC, x=x, nlocal=n, start=start, nbr=nbr, start2=np.zeros(n + 1, dtype=np.int64),
                       nbr2=np.zeros(0, dtype=np.int32), h=h, dim=2, need_w=False)
    pnow = csq * (rho - rho0)
    got_rho, chi = rho.copy(), np.zeros(n)
    norm, normwf = np.zeros(n), np.zeros(n)
    kiface.reconstruct(pairs=table, x=x, status=status, rho=got_rho, pnow=pnow, fp_store=fp, nlocal=n,
                       pre_w=prefactors(QUINTIC, h, 2)[0], chi=chi, norm=norm, normwf=normwf)
    kiface.finish(rho=got_rho, normwf=normwf, status=status, atype=np.ones(n, dtype=np.int32), nlocal=n,
                  rho0=np.array([0.0, rho0]), density_of=lambda p, rows, out: np.copyto(out, p / csq + rho0))

    want_chi, want_rho = np.zeros(n), rho.copy()
    for i in range(n):
        dx = x[i] - x
        r = np.sqrt(np.sum(dx * dx, axis=1))
        near = (r < h) & (np.arange(n) != i)
        w = _quintic_w(r, h)
        same = near & (status == status[i])
        want_chi[i] = np.sum(w[same]) / np.sum(w[near])
        if status[i]:
            fl = near & (status == 0)
            if fl.any():
                dot = np.sum((fp[i] - fp[fl]) * dx[fl], axis=1)
                pw = np.sum(w[fl] * (pnow[fl] - rho[fl] * dot)) / np.sum(w[fl])
                want_rho[i] = max(0.1, pw / csq + rho0)
            else:
                want_rho[i] = rho0
    assert np.allclose(chi, want_chi, rtol=1e-13, atol=0)
    assert np.allclose(got_rho, want_rho, rtol=1e-13, atol=0)
    assert np.all(got_rho[50:] == rho0) and 0.2 < chi[status == 1][:5].min() < 1.0


def test_correct_v_is_lammps_formula():
    """correct_v = (v_s - v_f) max(2h(chi_s - 1/2), 0) / max(2h(chi_f - 1/2), sqrt(3)/12 h),
    exactly (the same operations)."""
    from pshell.kernels.sph.interface import correct_v
    h = 3.0
    wall_max = np.sqrt(3.0) / 12.0 * h
    for chi_s, chi_f in ((0.9, 0.7), (0.3, 0.8), (0.8, 0.5), (1.0, 0.52)):
        got = correct_v.py_func(0.02, 0.0, 0.0, 0.5, -0.25, 0.0, chi_s, chi_f, h, wall_max)
        pref = max(2 * h * (chi_s - 0.5), 0.0) / max(2 * h * (chi_f - 0.5), wall_max)
        assert got == ((0.02 - 0.5) * pref, (0.0 + 0.25) * pref, 0.0)


# ---- against LAMMPS ----------------------------------------------------------------------------------------

def _run_with_dump(name, deck):
    """Run 100 steps of a reference deck on all ranks with a dump every step; rank 0 gets the snapshots."""
    Simulation.from_text(channel(run=100, dump=name, deck=deck), log="none", screen=False).close()
    COMM.Barrier()
    return {s: (c, r) for s, c, r in read_dump(name)} if COMM.rank == 0 else None


@pytest.mark.parametrize("deck", ["channel", "dam", "thermal"])
def test_deck_matches_lammps_after_1_10_100_steps(rundir, deck):
    """x, v, f, rho, chi (and energy, temperature) against LAMMPS's dump
    (tests/data/interface_lammps/interface_DECK.lammps.dump) to 1e-12 of each field's largest
    magnitude: pshell sums the pairs in its own order (decision P13), round-off of ~1e-16 per sum
    that the flow amplifies slowly over 100 steps (measured at most 8e-14); a per-element relative
    tolerance would be meaningless for the components that are zero to round-off (walls at rest).
    The status words are identical."""
    ours = _run_with_dump("ours.dump", deck)
    if ours is None:
        return
    ref = {s: (c, r) for s, c, r in read_dump(os.path.join(HERE, f"interface_{deck}.lammps.dump"))}
    for step in (1, 10, 100):
        cols, a = ours[step]
        rcols, b = ref[step]
        assert np.array_equal(a[:, cols.index("id")], b[:, rcols.index("id")])
        assert len(cols) == len(rcols) and cols[:8] == rcols[:8]
        for k, name in enumerate(rcols):          # LAMMPS's colname: rho, chi, status, energy, ...
            if name in ("id", "type", "status"):
                assert np.array_equal(a[:, k], b[:, k]), f"step {step}: {name} differs"
                continue
            scale = np.max(np.abs(b[:, k]))
            err = np.max(np.abs(a[:, k] - b[:, k])) / scale
            assert err < 1e-12, f"step {step}: {name} differs from LAMMPS by {err:.2e} of its largest value"


# ---- rank counts and restarts ------------------------------------------------------------------------------

FIELDS = ("x", "v", "f", "rho", "fp_store", "status")


def _state(engine):
    """Every atom's migrating fields sorted by ID (all ranks), and chi (the reference compute's
    second column) on rank 0."""
    p = engine.particles
    rows = engine.par.allgather_rows(p.pack(np.arange(p.nlocal)))
    return rows[np.argsort(rows["tag"])]


@pytest.mark.mpi(min_size=2)
def test_two_ranks_agree_with_one_rank(rundir):
    """The channel for 100 steps on all ranks and on rank 0 alone: x, v, f, rho and fp_store to 1e-10
    of each field's largest value (pair sums in another order across the rank border, decision P13),
    chi likewise, status identical."""
    from pshell.parallel.comm import Parallel
    from pshell.session import Session
    world = Simulation.from_text(channel(run=100), log="none", screen=False)
    a = _state(world.engine)
    chi_a = world.gather("c_prop[2]")
    world.close()
    if COMM.rank != 0:
        return
    alone = Session(Parallel(MPI.COMM_SELF), logfile="none", echo="none", screen=False)
    alone.run_text(channel(run=100), "alone.in")
    b = _state(alone.sim)
    p = alone.sim.particles
    chi_b = p.chi[:p.nlocal][np.argsort(p.tag[:p.nlocal])]
    alone.close()
    for name in FIELDS[:-1]:
        scale = np.max(np.abs(b[name]))
        assert np.max(np.abs(a[name] - b[name])) <= 1e-10 * scale, name
    assert np.max(np.abs(chi_a - chi_b)) <= 1e-10
    assert np.array_equal(a["status"], b["status"])


def test_restart_in_the_middle_continues_bitwise(rundir):
    """run 60 == run 30, write_restart, read_restart with the fixes redefined, run 30: every migrating
    field bitwise (fp_store, carried from one step to the next, is in the restart file)."""
    one = Simulation.from_text(channel(run=60), log="none", screen=False)
    a = _state(one.engine)
    one.close()
    first = Simulation.from_text(channel(run=30) + "write_restart iface.h5\n", log="none", screen=False)
    fixes = "\n".join(f"fix {f.id} {f.group} {f.style} {' '.join(f.args)}" for f in first.engine.fixes)
    dt = first.engine.dt
    first.close()
    two = Simulation.from_text(f"read_restart iface.h5\ntimestep {dt!r}\n{fixes}\nrun 30\n", log="none",
                               screen=False)
    b = _state(two.engine)
    two.close()
    for name in FIELDS:
        assert np.array_equal(a[name], b[name]), f"{name} differs after the restart"
    assert np.any(a["fp_store"] != 0.0)


# ---- refusals ----------------------------------------------------------------------------------------------

@pytest.mark.parametrize("change, error, match", [
    (("fix                3 all rheo/pressure * linear", "fix 3 all rheo/pressure * cubic 1.0"), DeckError,
     r"fix 1 rheo interface/reconstruct needs an invertible equation of state: fix 3 rheo/pressure uses cubic"),
    (("quintic 0 shift", "RK1 0 shift"), NotImplementedInPshell, r"interface/reconstruct with kernel RK1"),
    (("quintic 0 shift", "quintic 0 shift scale/cross/type 0.5 0.1 0.0"), NotImplementedInPshell,
     r"interface/reconstruct with shift scale/cross/type"),
    (("rho/damp ${Dr}", "rho/damp ${Dr} conservative yes"), DeckError,
     r"pair rheo conservative yes cannot be combined with fix 1 rheo interface/reconstruct"),
])
def test_bad_combinations_give_one_line_errors(rundir, change, error, match):
    text = channel(run=1).replace(*change)
    with pytest.raises(error, match=match) as info:
        Simulation.from_text(text, log="none", screen=False)
    assert "\n" not in str(info.value)


def test_chi_without_interface_is_refused(rundir):
    text = channel(run=1, dump="chi.dump").replace(" interface/reconstruct", "")
    with pytest.raises(DeckError, match=r"compute prop rheo/property/atom chi needs fix rheo \.\.\. "
                                        r"interface/reconstruct") as info:
        Simulation.from_text(text, log="none", screen=False)
    assert "\n" not in str(info.value)
