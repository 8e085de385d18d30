"""Time every compiled kernel call of one timestep of a deck, each re-run on copies of its own arguments.

    python benchmarks/kernel_calls.py DECK [--warm N] [--reps R] [--top K]

Runs the deck's set-up and ``N`` warm-up steps (default 20) serially, records each numba kernel call
of the next two steps with its arguments, and re-runs each recorded call ``R`` times (default 100)
on copies of them, printing the best time of each call (microseconds), the largest first, and their
sum. The best of many calls of one kernel on one state resolves changes of a few per cent within
one process; on this shared guest the same code's figures differ by up to a factor 2 from one
process to the next (docs/performance.md), so compare two kernels in one process.

What it measures is the kernels alone: the Python between them, the MPI exchanges and the
allocations of the step are not in the sum. Run it from the deck's directory when the deck reads
other files (molecule files).
"""

import argparse
import time

import numpy as np
from numba.core.registry import CPUDispatcher

from pshell.api import Simulation


def _copy(value):
    if isinstance(value, np.ndarray):
        return value.copy()
    if isinstance(value, tuple):
        return tuple(_copy(v) for v in value)
    return value


def record_calls(deck, warm):
    """The (dispatcher, args, kwargs) of every kernel call of the step after ``warm`` steps."""
    api = Simulation.from_file(deck, screen=False, log="none")
    api.command(f"run {warm}")
    original = CPUDispatcher.__call__
    calls = []

    def spy(self, *args, **kwargs):
        calls.append((self, args, kwargs))
        return original(self, *args, **kwargs)

    CPUDispatcher.__call__ = spy
    try:
        api.command("run 1")            # a run's set-up and thermo make calls a step does not
        one = len(calls)
        api.command("run 2")
    finally:
        CPUDispatcher.__call__ = original
    second = calls[one:]
    k = len(second) - one               # run 2 = the same set-up, thermo and one step more than run 1
    if k <= 0:
        return []
    # run 2 is [set-up, thermo, step 1, step 2, last thermo]: step 2 is the window of k calls, ending
    # before the last thermo's calls, whose dispatchers repeat those of the k calls before it
    for tail in range(0, len(second) - 2 * k + 1):
        end = len(second) - tail
        a, b = second[end - 2 * k:end - k], second[end - k:end]
        if [c[0] for c in a] == [c[0] for c in b]:
            return b
    return second[len(second) - k:]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("deck")
    ap.add_argument("--warm", type=int, default=20)
    ap.add_argument("--reps", type=int, default=100)
    ap.add_argument("--top", type=int, default=25)
    opt = ap.parse_args(argv)
    rows = []
    for dispatcher, args, kwargs in record_calls(opt.deck, opt.warm):
        args, kwargs = _copy(args), {k: _copy(v) for k, v in kwargs.items()}
        best = float("inf")
        for _ in range(opt.reps):
            t0 = time.perf_counter_ns()
            dispatcher(*args, **kwargs)
            best = min(best, time.perf_counter_ns() - t0)
        fn = dispatcher.py_func
        rows.append((best / 1e3, f"{fn.__module__.split('.')[-1]}.{fn.__qualname__}"))
    for us, name in sorted(rows, reverse=True)[: opt.top]:
        print(f"{us:9.1f} us  {name}")
    print(f"{len(rows)} calls a step, sum of their best times {sum(r[0] for r in rows):.1f} us")


if __name__ == "__main__":
    main()
