"""``mpirun -n N python -m pshell.verify.worker JOBS.json RESULTS.json``: run verification jobs collectively.

On a shared machine the busy-waiting of blocking MPI calls can make a 2-rank job 100 times slower
when another process takes a core (measured here: 29 ms instead of 0.05 ms per step of a two-atom
scene).  pshell waits politely (non-blocking calls and short sleeps) when its ranks outnumber the
cores, and ``PSHELL_POLITE_WAIT=1/0`` forces the choice.  Unless that variable is set, this worker
probes both modes with a 30-step run every few seconds (multi-rank jobs that do not oversubscribe)
and runs the next jobs in the faster one; each result records the mode (``polite``).

``JOBS.json`` is a list of ``{"name": ..., "func": "pshell.verify.module:function", "kwargs": {...}}``.
Every rank calls each function with the same arguments, in a fresh scratch directory; the function
returns a JSON-serialisable value (the same on every rank).  The wall time of each job is measured
between barriers, so it excludes the launch of the MPI job and the loading of the kernels.  Rank 0
writes ``[{"name", "wall", "result", "error"}]`` to ``RESULTS.json``.  A pshell error that stops a job
(DeckError, RunError) is reported in ``error``; any other exception aborts the MPI job.
"""

import importlib
import json
import sys
import time
import traceback


def resolve(spec):
    module, func = spec.split(":")
    return getattr(importlib.import_module(module), func)


PROBE_EVERY = 5.0      # seconds between probes of the waiting mode


def _probe():
    """Seconds for a 30-step two-atom run in each waiting mode (collective); rank 0's numbers decide."""
    import os
    from mpi4py import MPI

    from .common import pair_deck, run_text
    out = {}
    for polite in (False, True):
        os.environ["PSHELL_POLITE_WAIT"] = "1" if polite else "0"
        run = run_text(pair_deck(nsteps=30, v1=(-0.05, 0, 0), v2=(0.05, 0, 0)))
        out[polite] = run.wall
    return MPI.COMM_WORLD.bcast(out)


def main(argv):
    from mpi4py import MPI

    from ..errors import PshellError
    from .common import load_kernels, scratch
    comm = MPI.COMM_WORLD
    load_kernels()
    with open(argv[0]) as fh:
        jobs = json.load(fh)
    import os
    results = []
    adaptive = (comm.Get_size() > 1 and "PSHELL_POLITE_WAIT" not in os.environ
                and comm.Get_size() <= (os.cpu_count() or 1))
    last_probe = -1e9
    polite = None
    for job in jobs:
        func = resolve(job["func"])
        if adaptive and time.perf_counter() - last_probe > PROBE_EVERY:
            with scratch(prefix="pshell-verify-probe-"):
                t = _probe()
            polite = t[True] < t[False]
            os.environ["PSHELL_POLITE_WAIT"] = "1" if polite else "0"
            last_probe = time.perf_counter()
        error = None
        out = None
        with scratch(prefix="pshell-verify-job-"):
            comm.Barrier()
            t0 = time.perf_counter()
            try:
                out = func(**job.get("kwargs", {}))
            except PshellError as e:
                error = str(e)
            except Exception:
                sys.stderr.write(f"[rank {comm.Get_rank()}] job {job.get('name')} failed:\n{traceback.format_exc()}")
                sys.stderr.flush()
                comm.Abort(1)
            comm.Barrier()
            wall = time.perf_counter() - t0
        results.append({"name": job.get("name"), "wall": wall, "result": out, "error": error,
                        "nprocs": comm.Get_size(), "polite": polite})
    if comm.Get_rank() == 0:
        with open(argv[1], "w") as fh:
            json.dump(results, fh)
    comm.Barrier()
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
