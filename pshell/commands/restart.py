"""Restart commands: write_restart, restart, read_restart (SPEC 8; file layout in
:mod:`pshell.io.restart` and docs/restart-format.md).  The files named are claimed when the
command runs (a directory or an unwritable place is an error at that line; a second run writing
them is refused, :mod:`pshell.io.outfiles`)."""

import numpy as np

from ..deck.args import to_int
from ..errors import DeckError
from ..io import restart as rio
from ..io.parallel_hdf5 import require_parallel_hdf5
from . import command


def _name(template, step):
    return template.replace("*", str(step))


@command("write_restart")
def write_restart(deck, args):
    if len(args) != 1:
        raise DeckError("write_restart: expected one file name (a * becomes the step)")
    require_parallel_hdf5(deck.par.size)
    sim = deck.sim
    path = _name(args[0], sim.step)
    deck.out.claims.claim(path, "write_restart")
    sec = rio.write_restart(sim, path)
    deck.out.print(f"Wrote restart file {path} at step {sim.step} ({sim.natoms} atoms, {sec:.3g} s)")


class RestartWriter:
    """``restart N FILE [FILE2]``: a restart every N steps during runs (not on a run's first step).
    One name: a * becomes the step, or (as in LAMMPS) ``.STEP`` is appended; two names alternate."""

    def __init__(self, every, files):
        self.every = every
        self.files = files
        self.next_file = 0

    def maybe_write(self, sim):
        if sim.step == sim.run_first or sim.step % self.every:
            return
        name = self.files[self.next_file]
        if len(self.files) == 1 and "*" not in name:
            name = f"{name}.{sim.step}"
        path = _name(name, sim.step)
        sec = rio.write_restart(sim, path)
        self.next_file = (self.next_file + 1) % len(self.files)
        sim.out.print(f"Wrote restart file {path} at step {sim.step} ({sec:.3g} s)")


@command("restart")
def restart(deck, args):
    if not args:
        raise DeckError("restart: expected N FILE [FILE2] (or restart 0)")
    n = to_int(args[0], "restart interval")
    sim = deck.sim
    if n == 0:
        if len(args) != 1:
            raise DeckError("restart 0 takes no file names")
        sim.restart_writer = None
        return
    if n < 0 or len(args) not in (2, 3):
        raise DeckError("restart: expected a positive interval N and one or two file names")
    require_parallel_hdf5(deck.par.size)
    for name in args[1:]:
        deck.out.claims.claim(name, "restart")
    sim.restart_writer = RestartWriter(n, args[1:])


@command("read_restart")
def read_restart(deck, args):
    if len(args) != 1:
        raise DeckError("read_restart: expected one file name")
    require_parallel_hdf5(deck.par.size)
    sim = deck.sim
    sec, same = rio.read_restart(sim, args[0])
    _check_inside_fixed_faces(sim, args[0])
    how = "exact continuation" if same else "redistributed over a different rank count"
    deck.out.print(f"Reading restart file {args[0]}: step {sim.step}, {sim.natoms} atoms, "
                   f"{int(sim.par.sum(sim.bonds.n))} bonds ({how}, {sec:.3g} s)")


def _check_inside_fixed_faces(sim, path):
    """An atom of the file beyond a fixed (``f``) face of its box is an error at every rank count,
    naming the atom of lowest ID (collective)."""
    p, box = sim.particles, sim.box
    x, tags = p.x[:p.nlocal], p.tag[:p.nlocal]
    worst = None
    for d in range(box.dimension):
        for side, outside in ((0, x[:, d] < box.lo[d]), (1, x[:, d] > box.hi[d])):
            if box.boundary[d][side] != "f" or not np.any(outside):
                continue
            k = int(np.flatnonzero(outside)[np.argmin(tags[outside])])
            if worst is None or tags[k] < worst[0]:
                worst = (int(tags[k]), d, side, float(x[k, d]))
    found = [w for w in sim.par.allgather(worst) if w is not None]
    if found:
        tag, d, side, value = min(found)
        bound = box.hi[d] if side else box.lo[d]
        raise DeckError(f"read_restart {path}: atom {tag} has {'xyz'[d]} = {value:.10g}, outside the fixed "
                        f"{'xyz'[d]}{'hi' if side else 'lo'} face at {bound:.10g}")
