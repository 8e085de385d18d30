"""Invariant mode (``python -m pshell --check``): verifications every step, off by default.

Each check is collective and raises :class:`~pshell.errors.RunError` naming what broke:

* every particle is owned by exactly one rank (tags are unique and their number is the atom count);
* every bond is owned once, by the rank owning its lower tag, and its partner row holds that tag;
  no two live bonds of one type join the same pair;
* live bonds = live bonds at the start of the run + created - broken - deleted, counted globally;
* the pair and bond forces sum to zero (Newton's third law; tolerance 1e-10 of the summed force
  magnitudes plus 1e-300), so the total momentum changes only through forces set by fixes; skipped
  (with one warning) when the pair style's law is not momentum-conserving (pair rheo's default).

They cost an all-to-all of tags and several reductions per step: use them in tests and debugging.
"""

import numpy as np

from .errors import RunError


class InvariantChecker:
    """Holds the per-run baseline (live bond count) and the bond event counters (rank-local)."""

    def __init__(self, sim):
        self.sim = sim
        self.baseline = None
        self.created = 0
        self.broken = 0
        self.deleted = 0
        self.steps_checked = 0

    # counters fed by the engine (rank-local)
    def bonds_created(self, n):
        self.created += n

    def bonds_broken(self, n):
        self.broken += n

    def bonds_deleted(self, n):
        self.deleted += n

    def start_run(self, sim):
        self.baseline = self._live(sim)
        self.created = self.broken = self.deleted = 0

    def _live(self, sim):
        b = sim.bonds
        return int(sim.par.sum(int(np.count_nonzero(b.btype[:b.n] > 0))))

    def after_forces(self, sim):
        """Newton's third law of the pair + bond forces (before fixes edit them), unless the pair
        style's law does not conserve momentum (pair rheo's default form: equal and opposite forces
        only with ``conservative yes``)."""
        if sim.pair is not None and not sim.pair.conserves_momentum():
            sim.warn_once("check momentum", "--check: the pair style's forces are not equal and opposite "
                          "(pair rheo without conservative yes, as LAMMPS's), so the momentum check is skipped")
            return
        p = sim.particles
        f = p.f[:p.nlocal]
        tot = sim.par.sum(np.concatenate([f.sum(axis=0), [np.abs(f).sum()]]))
        if np.any(np.abs(tot[:3]) > 1e-10 * tot[3] + 1e-300):
            raise RunError(f"--check: step {sim.step}: pair and bond forces sum to {tot[:3].tolist()} "
                           f"(sum of magnitudes {tot[3]:.6g}); momentum is not conserved")

    def check(self, sim):
        par, p, b = sim.par, sim.particles, sim.bonds
        n = p.nlocal
        msg = None
        # ownership: tags are unique across ranks and number natoms
        tags = p.tag[:n]
        width = max(1, -(-max(sim.maxtag, 1) // par.size))
        dest = np.minimum((tags - 1) // width, par.size - 1).astype(np.int64)
        got = np.sort(par.alltoall_rows(tags.astype(np.int64), dest))
        if len(got) > 1 and np.any(got[1:] == got[:-1]):
            msg = f"particle {int(got[1:][got[1:] == got[:-1]][0])} is owned by more than one rank"
        total = int(par.sum(n))
        if msg is None and total != sim.natoms:
            msg = f"{total} particles are owned, but the system has {sim.natoms}"
        par.check(msg and f"--check: step {sim.step}: {msg}")
        # bonds: owner, partner, uniqueness of live bonds
        nb = b.n
        i1, i2 = b.i1[:nb], b.i2[:nb]
        if nb:
            # a broken bond (type 0) may have its partner out of reach (i2 = -1)
            bad = (i1 < 0) | (i1 >= n) | ((i2 < 0) & (b.btype[:nb] > 0))
            if not np.any(bad):
                bad = (p.tag[i1] != b.tag1[:nb]) | ((i2 >= 0) & (p.tag[i2] != b.tag2[:nb]))
            if np.any(bad):
                k = int(np.flatnonzero(bad)[0])
                msg = (f"bond {int(b.tag1[k])}-{int(b.tag2[k])} is not owned by the owner of atom "
                       f"{int(b.tag1[k])} or its partner row is wrong")
            live = b.btype[:nb] > 0
            if msg is None and np.any(live):
                key = np.stack([b.tag1[:nb][live], b.tag2[:nb][live], b.btype[:nb][live]], axis=1)
                uniq = np.unique(key, axis=0)
                if len(uniq) < len(key):
                    msg = "two live bonds of one type join the same pair"
        par.check(msg and f"--check: step {sim.step}: {msg}")
        counts = par.sum(np.array([self.created, self.broken, self.deleted], dtype=np.int64))
        live_now = self._live(sim)
        expected = self.baseline + int(counts[0]) - int(counts[1]) - int(counts[2])
        if live_now != expected:
            raise RunError(f"--check: step {sim.step}: {live_now} live bonds, but {self.baseline} at the start "
                           f"+ {int(counts[0])} created - {int(counts[1])} broken - {int(counts[2])} deleted "
                           f"= {expected}")
        self.steps_checked += 1
