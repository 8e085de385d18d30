"""LAMMPS's Park-Miller random number generator (``RanPark``), reproduced bit for bit.

LAMMPS draws the random numbers of ``velocity create``, ``displace_atoms random`` and
``create_atoms random`` from the minimal-standard Park-Miller generator (multiplier 16807, modulus
2^31 - 1, Schrage's factorisation), with Marsaglia's polar method for Gaussian numbers and a
Jenkins one-at-a-time hash of (seed, coordinates) to reseed per atom (``RanPark::reset(int,
double*)``).  The same seed therefore gives the same numbers in pshell as in LAMMPS, to the last bit
(the Gaussian's ``sqrt(-2 log(r)/r)`` goes through the C library's ``log``; a different libm can move
it by an ulp).

Two layers:

* :class:`RanPark`, one generator with LAMMPS's methods, for a few draws (rank-local state);
* vectorised numba kernels that draw triples (3 numbers per atom) the way LAMMPS's per-atom loops
  do: :func:`triples_by_tag` (one stream over the IDs 1..N, LAMMPS ``velocity loop all``),
  :func:`triples_in_sequence` (one stream in a given order, ``loop local``) and
  :func:`triples_by_coordinate` (reseeded from each atom's coordinates, ``loop geom`` and
  ``displace_atoms random``).  They take and return rank-local arrays and do no communication.

All numbers are dimensionless: uniform in (0, 1), Gaussian with mean 0 and variance 1.
"""

import struct

import numpy as np

from .errors import DeckError
from .kernels.jit import kernel

IA = 16807
IM = 2147483647
AM = 1.0 / IM
IQ = 127773
IR = 2836
LARGEST_SEED = IM - 1          # IM itself is a fixed point of the recurrence (all zeros)
UNIFORM, GAUSSIAN = 0, 1       # the ``dist`` argument of the kernels


@kernel("float64(int64[::1])")
def _uniform(state):
    """Advance the seed ``state[0]`` once (Schrage's method, no overflow) and return AM * seed."""
    seed = state[0]
    k = seed // IQ
    seed = IA * (seed - k * IQ) - IR * k
    if seed < 0:
        seed += IM
    state[0] = seed
    return AM * seed


@kernel("float64(int64[::1], float64[::1])")
def _gaussian(state, spare):
    """Marsaglia's polar method as in RanPark::gaussian: pairs of numbers, the second kept in
    ``spare[1]`` while ``spare[0]`` is 1."""
    if spare[0] != 0.0:
        spare[0] = 0.0
        return spare[1]
    while True:
        v1 = 2.0 * _uniform(state) - 1.0
        v2 = 2.0 * _uniform(state) - 1.0
        rsq = v1 * v1 + v2 * v2
        if rsq < 1.0 and rsq != 0.0:
            break
    fac = np.sqrt(-2.0 * np.log(rsq) / rsq)
    spare[1] = v1 * fac
    spare[0] = 1.0
    return v2 * fac


@kernel("int64(uint8[::1], uint8[::1])")
def _coordinate_seed(ibase_bytes, coord_bytes):
    """RanPark::reset(ibase, coord): the Jenkins one-at-a-time hash of the seed's 4 bytes and the 24
    bytes of three doubles (each byte as a signed char, as on x86), keeping 27 bits (LAMMPS masks
    with 0x7ffffff); 0 becomes 1."""
    h = 0
    for k in range(ibase_bytes.shape[0] + coord_bytes.shape[0]):
        b = np.int64(ibase_bytes[k]) if k < ibase_bytes.shape[0] else np.int64(coord_bytes[k - ibase_bytes.shape[0]])
        if b > 127:
            b -= 256
        h = (h + b) & 0xFFFFFFFF
        h = (h + (h << 10)) & 0xFFFFFFFF
        h ^= h >> 6
    h = (h + (h << 3)) & 0xFFFFFFFF
    h ^= h >> 11
    h = (h + (h << 15)) & 0xFFFFFFFF
    seed = h & 0x7FFFFFF
    return seed if seed != 0 else 1


@kernel("void(int64[::1], float64[::1], int64, float64[::1])")
def _triple(state, spare, dist, out):
    """Three numbers in LAMMPS's per-atom order: u - 0.5 for ``dist`` UNIFORM, Gaussians otherwise."""
    for d in range(3):
        out[d] = _uniform(state) - 0.5 if dist == UNIFORM else _gaussian(state, spare)


@kernel("void(int64, int64, int64[::1], int64, float64[:, ::1])")
def _triples_by_tag(seed, ntags, tags, dist, out):
    state = np.array([seed], dtype=np.int64)
    spare = np.zeros(2)
    order = np.argsort(tags)
    row = np.zeros(3)
    j = 0
    for tag in range(1, ntags + 1):
        _triple(state, spare, dist, row)
        while j < order.shape[0] and tags[order[j]] == tag:
            out[order[j], 0] = row[0]
            out[order[j], 1] = row[1]
            out[order[j], 2] = row[2]
            j += 1
        if j == order.shape[0]:
            break


@kernel("void(int64, int64, int64, float64[:, ::1])")
def _triples_in_sequence(seed, warmup, dist, out):
    state = np.array([seed], dtype=np.int64)
    spare = np.zeros(2)
    for _ in range(warmup):
        _uniform(state)
    for i in range(out.shape[0]):
        _triple(state, spare, dist, out[i])


@kernel("void(uint8[::1], uint8[:, ::1], int64, float64[:, ::1])")
def _triples_by_coordinate(ibase_bytes, coord_bytes, dist, out):
    state = np.zeros(1, dtype=np.int64)
    spare = np.zeros(2)
    for i in range(out.shape[0]):
        state[0] = _coordinate_seed(ibase_bytes, coord_bytes[i])
        for _ in range(5):
            _uniform(state)
        spare[0] = 0.0
        _triple(state, spare, dist, out[i])


def check_seed(seed, what):
    """A RanPark seed must be an integer in 1..2^31-2 (LAMMPS takes a C int > 0)."""
    if not 1 <= seed <= LARGEST_SEED:
        raise DeckError(f"{what}: the random seed must be an integer in 1..{LARGEST_SEED}, got {seed}")


def _ibase_bytes(seed):
    return np.frombuffer(struct.pack("<i", seed), dtype=np.uint8).copy()


def triples_by_tag(seed, natoms, tags, dist):
    """(len(tags), 3) numbers: one stream started at ``seed`` draws a triple for each ID 1..natoms
    in turn, and each atom gets the triple of its ID (LAMMPS ``velocity create ... loop all``).
    ``tags`` are the rank-local IDs (each in 1..natoms); every rank walks the whole stream, so the
    result does not depend on the decomposition.  Time O(natoms), memory O(len(tags))."""
    out = np.zeros((len(tags), 3))
    _triples_by_tag(int(seed), int(natoms), np.ascontiguousarray(tags, dtype=np.int64), int(dist), out)
    return out


def triples_in_sequence(seed, count, dist, warmup=0):
    """(count, 3) numbers: one stream started at ``seed``, ``warmup`` uniform draws discarded, then
    ``count`` triples in order (LAMMPS ``velocity create ... loop local`` uses seed + rank, warm-up
    100)."""
    out = np.zeros((int(count), 3))
    _triples_in_sequence(int(seed), int(warmup), int(dist), out)
    return out


def triples_by_coordinate(seed, x, dist):
    """(n, 3) numbers: for each row of the (n, 3) float64 positions ``x``, the generator is reseeded
    from ``seed`` and the 24 bytes of the position (RanPark::reset(seed, x), 5 warm-up draws), then
    draws one triple.  Equal positions give equal numbers whatever the rank (LAMMPS ``loop geom``)."""
    coords = np.ascontiguousarray(x, dtype=np.float64).reshape(-1, 3)
    out = np.zeros((coords.shape[0], 3))
    _triples_by_coordinate(_ibase_bytes(int(seed)), coords.view(np.uint8).reshape(-1, 24), int(dist), out)
    return out


class RanPark:
    """One LAMMPS RanPark generator (rank-local state): ``uniform()``, ``gaussian()``, ``reset(seed)``
    and ``reset(ibase, coord)`` with LAMMPS's results."""

    def __init__(self, seed):
        check_seed(seed, "RanPark")
        self._state = np.array([seed], dtype=np.int64)
        self._spare = np.zeros(2)

    def uniform(self):
        """A number in (0, 1)."""
        return float(_uniform(self._state))

    def gaussian(self):
        """A normal number (mean 0, variance 1)."""
        return float(_gaussian(self._state, self._spare))

    def reset(self, seed, coord=None):
        """Restart at ``seed``, or, with ``coord`` (3 floats), at the hash of (seed, coord) followed
        by 5 warm-up draws, as RanPark::reset(ibase, coord)."""
        if coord is None:
            check_seed(seed, "RanPark")
            self._state[0] = seed
        else:
            xb = np.ascontiguousarray(coord, dtype=np.float64).reshape(3).view(np.uint8)
            self._state[0] = _coordinate_seed(_ibase_bytes(int(seed)), xb)
            for _ in range(5):
                _uniform(self._state)
        self._spare[0] = 0.0

    def state(self):
        """The current seed (RanPark::state)."""
        return int(self._state[0])
