"""LAMMPS's Marsaglia generator (``RanMars``, RANMAR of F. James, Comp. Phys. Comm. 60, 329 (1990)),
reproduced bit for bit: LAMMPS draws the orientations of ``create_atoms ... mol`` molecules from it.

One generator per object (rank-local state), a few draws per molecule at set-up; numbers are
dimensionless, uniform in (0, 1).
"""

from .errors import DeckError

LARGEST_SEED = 900000000


class RanMars:
    """``RanMars(seed)`` with LAMMPS's initialisation (including its one discarded draw) and ``uniform()``."""

    def __init__(self, seed):
        if not 1 <= seed <= LARGEST_SEED:
            raise DeckError(f"the Marsaglia random seed must be an integer in 1..{LARGEST_SEED}, got {seed}")
        ij = (seed - 1) // 30082
        kl = (seed - 1) - 30082 * ij
        i = (ij // 177) % 177 + 2
        j = ij % 177 + 2
        k = (kl // 169) % 178 + 1
        l = kl % 169
        self.u = [0.0] * 98
        for ii in range(1, 98):
            s, t = 0.0, 0.5
            for _ in range(24):
                m = ((i * j) % 179) * k % 179
                i, j, k = j, k, m
                l = (53 * l + 1) % 169
                if (l * m) % 64 >= 32:
                    s = s + t
                t = 0.5 * t
            self.u[ii] = s
        self.c = 362436.0 / 16777216.0
        self.cd = 7654321.0 / 16777216.0
        self.cm = 16777213.0 / 16777216.0
        self.i97, self.j97 = 97, 33
        self.uniform()

    def uniform(self):
        """A number in [0, 1)."""
        u = self.u
        uni = u[self.i97] - u[self.j97]
        if uni < 0.0:
            uni += 1.0
        u[self.i97] = uni
        self.i97 -= 1
        if self.i97 == 0:
            self.i97 = 97
        self.j97 -= 1
        if self.j97 == 0:
            self.j97 = 97
        self.c -= self.cd
        if self.c < 0.0:
            self.c += self.cm
        uni -= self.c
        if uni < 0.0:
            uni += 1.0
        return uni
