"""Wall-clock timers per phase of the timestep, for the LAMMPS-style breakdown printed after a run."""

import time

SECTIONS = ("pair", "bond", "neigh", "comm", "output", "modify")


class Timers:
    """Accumulated seconds per section (rank-local); ``other`` is the rest of the loop time.

    Names other than :data:`SECTIONS` are *parts*: finer timers that run inside a section (the SPH
    passes of fix rheo inside ``modify``), printed in their own table after the breakdown and not
    subtracted from ``other``.  A part is created by its first ``start``."""

    def __init__(self):
        self.total = dict.fromkeys(SECTIONS, 0.0)
        self._t0 = {}

    def reset(self):
        for k in self.total:
            self.total[k] = 0.0

    def parts(self):
        """The part names, in the order they were first started."""
        return [k for k in self.total if k not in SECTIONS]

    def start(self, name):
        self._t0[name] = time.perf_counter()
        if name not in self.total:
            self.total[name] = 0.0

    def stop(self, name):
        self.total[name] += time.perf_counter() - self._t0[name]
