"""Independent checks of pshell's parallel engine (migration, ghosts, half neighbour lists).

Used in-process by ``tests/test_parallel_engine.py`` (1 rank serially, 2 ranks under
``mpirun -n 2 pytest --with-mpi``) and as a script for 3 and 4 ranks::

    mpirun -n 3 python tests/mpi_scripts/engine_checks.py

which runs every scenario of :data:`SCENARIOS` on ``MPI.COMM_WORLD`` and prints one JSON object on
rank 0: ``{"nprocs": N, "results": {name: [problem, ...]}}`` (an empty list means the scenario passed).

Everything here is collective: all ranks call the same functions in the same order.  Expected values
come from brute force over the gathered global positions, never from numbers pshell computed.
"""

import itertools
import json
import os
import sys
from collections import Counter

import numpy as np
from mpi4py import MPI

HERE = os.path.dirname(os.path.abspath(__file__))
if os.path.dirname(HERE) not in sys.path:
    sys.path.insert(0, os.path.dirname(HERE))

from pshell.parallel.comm import Parallel  # noqa: E402
from pshell.session import Session  # noqa: E402

OWNED_DTYPE = np.dtype([("tag", np.int64), ("x", np.float64, (3,)), ("v", np.float64, (3,)),
                        ("image", np.int64, (3,)), ("rank", np.int64)])

# Position tolerance (length) when comparing a ghost's position with the owner's position plus an
# integer number of box lengths: ghosts are built by adding shifts of +-L once per periodic crossing,
# so they differ from the exact value by a few ulps of |x| + L (< 1e-13 for boxes below 100).
POS_TOL = 1e-9


def scenario_deck(sc, nsteps=0, dt=0.005):
    """Deck of scenario ``sc`` (a dict of :data:`SCENARIOS`), ending with ``run nsteps``.

    Default: a periodic ideal gas (``pair_style zero``: no forces, so every particle moves on a
    straight line) of ``natoms`` random particles with huge velocities: at ``temp`` 1e6 the r.m.s.
    speed is sqrt(3e6) ~ 1700, i.e. ~9 length units per step of 0.005, more than a box length, so
    particles cross several bricks and periodic boundaries per step.  ``lattice`` replaces the random
    particles by an fcc crystal at rest (positions exactly on brick and box faces).  Lists are rebuilt
    (and particles migrated) every step."""
    lo, hi = sc["lo"], sc["hi"]
    dim = sc.get("dimension", 3)
    seed = sc.get("seed", 12345)
    lines = ["units lj", f"dimension {dim}", "atom_style atomic", f"boundary {sc.get('boundary', 'p p p')}"]
    if sc.get("lattice"):
        lines += [f"lattice fcc {sc['lattice']}",
                  f"region box block {lo[0]} {hi[0]} {lo[1]} {hi[1]} {lo[2]} {hi[2]}",
                  "create_box 1 box", "create_atoms 1 box"]
    else:
        inner = sc.get("margin", 0.0)
        lines += [f"region box block {lo[0]} {hi[0]} {lo[1]} {hi[1]} {lo[2]} {hi[2]} units box",
                  f"region inner block {lo[0] + inner} {hi[0] - inner} {lo[1] + inner} {hi[1] - inner} "
                  f"{lo[2] + inner} {hi[2] - inner} units box",
                  "create_box 1 box", f"create_atoms 1 random {sc['natoms']} {seed} inner"]
    lines += ["mass 1 1.0", f"pair_style zero {sc['cut']}", "pair_coeff * *",
              f"neighbor {sc.get('skin', 0.3)} bin", "neigh_modify every 1 delay 0 check no"]
    temp = sc.get("temp", 1.0e6)
    if temp:
        lines.append(f"velocity all create {temp} {seed + 1} loop geom")
    lines += [f"timestep {dt}", "fix 1 all nve"]
    if dim == 2:
        lines.append("fix 2 all enforce2d")
    lines += ["thermo 0", f"run {nsteps}"]
    return "\n".join(lines) + "\n"


def make_session(comm=None):
    return Session(Parallel(comm or MPI.COMM_WORLD), logfile="none", echo="none", screen=False)


def gather_owned(sim):
    """Owned rows of every rank (tag, x, v, image, owning rank), sorted by tag, on every rank."""
    p = sim.particles
    n = p.nlocal
    rows = np.zeros(n, dtype=OWNED_DTYPE)
    rows["tag"] = p.tag[:n]
    rows["x"] = p.x[:n]
    rows["v"] = p.v[:n]
    rows["image"] = p.image[:n]
    rows["rank"] = sim.par.rank
    allrows = sim.par.allgather_rows(rows)
    return allrows[np.argsort(allrows["tag"], kind="stable")]


def _all_agree(par, problems):
    """Every rank's problems, merged (same list on all ranks)."""
    merged = []
    for r, lst in enumerate(par.allgather(problems)):
        merged += [f"rank {r}: {m}" for m in lst]
    return merged


# ---- migration -----------------------------------------------------------------------------------------
def check_migration(sim, before, elapsed):
    """Problems (list of strings, same on all ranks) with the particle set after a run of ``elapsed``
    time units started from the gathered state ``before`` (no forces: straight lines).

    * every tag owned exactly once, count unchanged, tag set unchanged;
    * each particle owned by the rank whose brick contains it;
    * unwrapped position x + image L equals x0 + image0 L + v0 * elapsed, velocity unchanged:
      migration and wrapping carried every field with the particle.
    """
    par, box, dec = sim.par, sim.box, sim.decomp
    problems = []
    p = sim.particles
    n = p.nlocal
    # locally: owned particles lie in this brick (closed interval: a wrapped coordinate may equal lo)
    x = p.x[:n]
    tol = 1e-12 * np.max(np.abs(box.prd))
    outside = np.any((x < dec.sublo - tol) | (x > dec.subhi + tol), axis=1)
    if np.any(outside):
        i = int(np.flatnonzero(outside)[0])
        problems.append(f"owns tag {int(p.tag[i])} at {x[i].tolist()} outside its brick "
                        f"{dec.sublo.tolist()}..{dec.subhi.tolist()}")
    if np.any((x < box.lo) | (x >= box.hi)):
        problems.append("an owned position is not wrapped into [lo, hi)")
    problems = _all_agree(par, problems)
    after = gather_owned(sim)
    tags = after["tag"]
    counts = Counter(tags.tolist())
    dup = sorted(t for t, c in counts.items() if c > 1)
    if dup:
        problems.append(f"tags owned more than once: {dup[:10]}")
    if len(after) != len(before):
        problems.append(f"particle count changed: {len(before)} -> {len(after)}")
    lost = sorted(set(before["tag"].tolist()) - set(tags.tolist()))
    new = sorted(set(tags.tolist()) - set(before["tag"].tolist()))
    if lost:
        problems.append(f"tags lost: {lost[:10]}")
    if new:
        problems.append(f"tags appeared: {new[:10]}")
    if problems:
        return problems
    L = box.prd
    xu0 = before["x"] + before["image"] * L
    xu = after["x"] + after["image"] * L
    expect = xu0 + before["v"] * elapsed
    # tolerance: each of the nsteps drifts adds dt*v with a rounding of ~1e-16 |x|, and each wrap
    # subtracts L (another ulp); |x| stays below ~|v| elapsed + L ~ 1e3 here, so the accumulated
    # error is < 1e-10; 1e-8 relative to that scale still catches a lost or doubled wrap (error L).
    scale = np.max(np.abs(expect)) + np.max(L)
    err = np.max(np.abs(xu - expect)) if len(xu) else 0.0
    if err > 1e-8 * scale:
        k = int(np.argmax(np.max(np.abs(xu - expect), axis=1)))
        problems.append(f"unwrapped position of tag {int(tags[k])} is {xu[k].tolist()}, "
                        f"expected {expect[k].tolist()} (x0 + v t)")
    if not np.array_equal(after["v"], before["v"]):
        problems.append("velocities changed although no force acts")
    return problems


# ---- ghosts and half lists -----------------------------------------------------------------------------
def image_range(cut, prd, periodic, dimension=3):
    """Integer image offsets (k, 3) that can bring a particle within ``cut`` of any point in the box
    (no images along z in 2d)."""
    ranges = []
    for d in range(3):
        if periodic[d] and d < dimension:
            m = int(np.ceil(cut / prd[d])) + 1
            ranges.append(range(-m, m + 1))
        else:
            ranges.append(range(0, 1))
    return np.array(list(itertools.product(*ranges)), dtype=np.int64)


def brute_neighbors(gx, gtag, xi, cut, prd, images):
    """All (tag, image) with |gx[j] + image prd - xi| < cut, excluding the zero displacement;
    returns (keys as tuples, displacements)."""
    d = gx[None, :, :] + (images * prd)[:, None, :] - xi[None, None, :]   # (nimg, N, 3)
    r2 = np.einsum("ijk,ijk->ij", d, d)
    sel = (r2 < cut * cut) & (r2 > 0.0)
    ii, jj = np.nonzero(sel)
    keys = [(int(gtag[j]), *map(int, images[i])) for i, j in zip(ii, jj)]
    return keys, d[ii, jj]


def local_image(x_row, g_row, prd):
    """Integer image (3,) of a local row relative to its owner's wrapped position."""
    return np.rint((x_row - g_row) / prd).astype(np.int64)


def check_ghosts(sim, cut=None):
    """Problems (same list on all ranks) with the owned+ghost rows after a rebuild.

    For every owned particle i: the multiset of (tag, periodic image) of all particles within ``cut``
    (default: the ghost cutoff) by brute force over the gathered global positions and all periodic
    images must equal the multiset of rows (owned or ghost) this rank holds within ``cut`` of i; the
    positions of those rows must be the owner's position plus that image times the box length.
    """
    par, box = sim.par, sim.box
    p = sim.particles
    cut = sim.cutghost if cut is None else cut
    prd = box.prd
    g = gather_owned(sim)
    gx, gtag = g["x"], g["tag"]
    index_of = {int(t): k for k, t in enumerate(gtag)}
    images = image_range(cut, prd, box.periodic, box.dimension)
    problems = []
    n, nall = p.nlocal, p.nall
    X = p.x[:nall]
    T = p.tag[:nall]
    for i in range(n):
        xi = X[i]
        want, _ = brute_neighbors(gx, gtag, xi, cut, prd, images)
        d = X - xi
        r2 = np.einsum("ij,ij->i", d, d)
        rows = np.flatnonzero(r2 < cut * cut)
        have = []
        for j in rows:
            if j == i:
                continue
            k = index_of.get(int(T[j]))
            if k is None:
                problems.append(f"row {j} holds tag {int(T[j])}, which nobody owns")
                continue
            img = local_image(X[j], gx[k], prd)
            exact = gx[k] + img * prd
            if np.max(np.abs(X[j] - exact)) > POS_TOL:
                problems.append(f"ghost of tag {int(T[j])} at {X[j].tolist()} is not an image of its "
                                f"owner's position {gx[k].tolist()}")
            have.append((int(T[j]), *map(int, img)))
        cw, ch = Counter(want), Counter(have)
        if cw != ch:
            missing = sorted((cw - ch).elements())
            extra = sorted((ch - cw).elements())
            problems.append(f"owned tag {int(T[i])} at {xi.tolist()}: within {cut:.6g} "
                            f"{len(want)} expected, {len(have)} present; missing (tag, image) "
                            f"{missing[:5]}, extra/duplicated {extra[:5]}")
        if len(problems) > 20:
            break
    return _all_agree(par, problems)


def _canonical(a, b, img):
    """Key of the pair (a, b + img): ordered by tag; a particle and its own image by the sign of img."""
    img = tuple(int(v) for v in img)
    neg = tuple(-v for v in img)
    if a < b:
        return (a, b) + img
    if a > b:
        return (b, a) + neg
    return (a, a) + max(img, neg)


def brute_pairs(gx, gtag, cut, prd, images):
    """Canonical keys of every pair closer than ``cut`` (each once), by brute force."""
    keys = []
    for a in range(len(gtag)):
        d = gx[None, a:, :] + (images * prd)[:, None, :] - gx[a][None, None, :]
        r2 = np.einsum("ijk,ijk->ij", d, d)
        ii, jj = np.nonzero((r2 < cut * cut) & (r2 > 0.0))
        for i, j in zip(ii, jj):
            key = _canonical(int(gtag[a]), int(gtag[a + j]), images[i])
            if gtag[a] == gtag[a + j] and key[2:] != tuple(int(v) for v in images[i]):
                continue   # self image: count the +img / -img pair once
            keys.append(key)
    return keys


def check_half_list(sim, expect_per_atom=None):
    """Problems (same on all ranks) with the union of all ranks' half neighbour lists: every pair
    closer than the neighbour cutoff (brute force, all periodic images) appears exactly once, and
    no other pair appears.  ``expect_per_atom`` (a perfect lattice): the brute force itself must find
    that many neighbours per particle."""
    par, box = sim.par, sim.box
    p = sim.particles
    cut = sim.cutneigh
    prd = box.prd
    g = gather_owned(sim)
    gx, gtag = g["x"], g["tag"]
    index_of = {int(t): k for k, t in enumerate(gtag)}
    start, nbr = sim.neighbor_pairs()
    mine = []
    for i in range(p.nlocal):
        for j in nbr[start[i]:start[i + 1]]:
            k = index_of[int(p.tag[j])]
            img = local_image(p.x[j], gx[k], prd)
            mine.append(_canonical(int(p.tag[i]), int(p.tag[j]), img))
    listed = Counter(k for lst in par.allgather(mine) for k in lst)
    want = Counter(brute_pairs(gx, gtag, cut, prd, image_range(cut, prd, box.periodic, box.dimension)))
    problems = []
    twice = sorted(k for k, c in listed.items() if c > 1)
    if twice:
        problems.append(f"{len(twice)} pairs listed more than once, e.g. {twice[:5]}")
    missing = sorted((want - listed).elements())
    extra = sorted((listed - want).elements())
    if missing:
        problems.append(f"{len(missing)} pairs within {cut:.6g} missing from all lists, e.g. {missing[:5]}")
    if extra:
        problems.append(f"{len(extra)} listed pairs not within {cut:.6g} (or duplicated), e.g. {extra[:5]}")
    if sum(want.values()) == 0:
        problems.append("scenario has no pairs at all: the check is vacuous")
    if expect_per_atom is not None and 2 * sum(want.values()) != expect_per_atom * len(gtag):
        problems.append(f"brute force found {2 * sum(want.values()) / len(gtag)} neighbours per particle, "
                        f"the lattice has {expect_per_atom}")
    return problems


# ---- scenarios -----------------------------------------------------------------------------------------
# neighbour (and ghost) cutoff = pair cutoff ``cut`` + ``skin`` (0.3)
SCENARIOS = {
    # ordinary box, not starting at 0: cutoff 1.5 well below half the box and the brick widths
    "gas": dict(lo=(-3.0, -2.5, 0.0), hi=(9.0, 5.5, 7.0), natoms=150, cut=1.2),
    # cutoff 2.8 > half box (1.5 .. 1.7): a particle sees several images of its neighbours
    "tiny_half": dict(lo=(0.0, 0.0, 0.0), hi=(3.0, 3.2, 3.4), natoms=25, cut=2.5),
    # cutoff 2.6 > box length 2.0 .. 2.2: images of images, and of the particle itself
    "tiny_whole": dict(lo=(0.5, 0.5, 0.5), hi=(2.5, 2.6, 2.7), natoms=8, cut=2.3),
    # long box: at 4 ranks (grid 4x1x1) the brick width 4 is below the ghost cutoff 4.5, so ghosts
    # come from two bricks away (multi-hop), while the cutoff stays below half the box in x (8)
    "long": dict(lo=(0.0, 0.0, 0.0), hi=(16.0, 4.0, 4.2), natoms=60, cut=4.2),
    # fcc crystal at rest, 4x4x3 cells: lattice planes lie exactly on the box faces and, at 2 and 4
    # ranks (grids 2x1x1, 2x2x1), on the brick faces; neighbour cutoff 1.3 between the first (1.19)
    # and second (1.68) neighbour shells, so each particle has exactly 12 neighbours
    "lattice": dict(lo=(0, 0, 0), hi=(4, 4, 3), lattice=0.8442, cut=1.2, skin=0.1, temp=0),
    # non-periodic y (fixed) and shrink-wrapped z; particles start 0.5 from the walls and move
    # ~0.03 in the 3 steps (temp 1), so none leaves
    "walls": dict(lo=(0.0, 0.0, 0.0), hi=(6.0, 7.0, 5.0), natoms=80, cut=2.0, boundary="p f s",
                  margin=0.5, temp=1.0),
    # 2d, periodic x y, cutoff 2.8 close to the y length 3
    "flat": dict(lo=(0.0, 0.0, -0.5), hi=(6.0, 3.0, 0.5), natoms=40, cut=2.5, dimension=2),
}


def run_scenario(name, nsteps=3, comm=None):
    """Run scenario ``name`` (``nsteps`` steps, lists rebuilt and particles migrated every step)
    and check it; returns {"migrate": problems, "ghosts": problems, "half_list": problems}.

    The state at the end of the run is the one of the last rebuild (it happens after the drift, and
    no force moves the particles afterwards), so ghosts and lists can be checked against the current
    positions."""
    sc = SCENARIOS[name]
    s = make_session(comm)
    s.run_text(scenario_deck(sc, nsteps=0), f"{name}_setup")
    sim = s.sim
    before = gather_owned(sim)
    s.run_text(f"run {nsteps}\n", f"{name}_run")
    out = {"migrate": check_migration(sim, before, nsteps * sim.dt)}
    if sim.last_build != sim.step:
        out["ghosts"] = ["the last step did not rebuild the lists (neigh_modify every 1 check no)"]
    else:
        out["ghosts"] = check_ghosts(sim)
    out["half_list"] = check_half_list(sim, expect_per_atom=12 if sc.get("lattice") else None)
    s.close()
    return out


def main():
    comm = MPI.COMM_WORLD
    from pshell.cli import _load_kernels   # rank 0 compiles/loads the numba cache first
    _load_kernels(Parallel(comm))
    names = sys.argv[1:] or list(SCENARIOS)
    results = {name: run_scenario(name) for name in names}
    if comm.Get_rank() == 0:
        print(json.dumps({"nprocs": comm.Get_size(), "results": results}))
        sys.stdout.flush()


if __name__ == "__main__":
    main()
