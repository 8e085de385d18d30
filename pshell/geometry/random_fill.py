"""The points of LAMMPS's ``create_atoms T random N SEED REGION`` (``CreateAtoms::add_random``),
bit for bit.

One RanPark(SEED) stream, warmed up by 30 draws, the same on every rank: each candidate is
``lo + u (hi - lo)`` along x, y, z in turn (in 2d z is then set to 0), over the
box narrowed to the region's extent; an atom takes candidates until one lies in the region, or
gives up after ``maxtry`` (1000) and is skipped.  Positions in box units; no communication.
"""

import numpy as np

from ..errors import DeckError
from ..random_park import RanPark

WARMUP = 30
MAXTRY = 1000


def random_points(seed, count, box, region, dimension, maxtry=MAXTRY):
    """(points (m, 3) in creation order, number of atoms skipped) for ``count`` atoms; ``region``
    None (LAMMPS's NULL) is the whole box."""
    lo, hi = box.lo.astype(np.float64).copy(), box.hi.astype(np.float64).copy()
    ext = None if region is None else region.bbox()
    if ext is not None:
        lo, hi = np.maximum(lo, ext[0]), np.minimum(hi, ext[1])
    if np.any(lo > hi):
        raise DeckError(f"create_atoms random: region {region.id} does not overlap the box")
    from ..kernels import deposit as kdep     # compiled only by decks that use create_atoms random
    gen = RanPark(seed)
    for _ in range(WARMUP):
        gen.uniform()
    state = np.array([gen.state()], dtype=np.int64)
    carry = np.array([0, count, 0], dtype=np.int64)
    got = []
    batch = max(64, min(1 << 20, 2 * count))
    while carry[1] > 0:
        cand = np.zeros((batch, 3))
        kdep.draw_points(state, lo, hi, cand)
        if dimension == 2:
            cand[:, 2] = 0.0          # the 22Jul2025u4 binary puts 2d points at z = 0 (newer sources: mid-box)
        picked = np.zeros(batch, dtype=np.int64)
        inside = np.ones(batch, dtype=bool) if region is None else np.ascontiguousarray(region.contains(cand))
        k = kdep.walk_tries(inside, maxtry, carry, picked)
        got.append(cand[picked[:k]])
    return (np.concatenate(got) if got else np.zeros((0, 3))), int(carry[2])
