"""Wall-clock timers per phase of the timestep, for the LAMMPS-style breakdown printed after a run."""

import time

SECTIONS = ("pair", "bond", "neigh", "comm", "output", "modify")


class Timers:
    """Accumulated seconds per section (rank-local); ``other`` is the rest of the loop time."""

    def __init__(self):
        self.total = dict.fromkeys(SECTIONS, 0.0)
        self._t0 = {}

    def reset(self):
        for k in self.total:
            self.total[k] = 0.0

    def start(self, name):
        self._t0[name] = time.perf_counter()

    def stop(self, name):
        self.total[name] += time.perf_counter() - self._t0[name]
