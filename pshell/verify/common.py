"""Shared helpers of the verification report: deck text of the small scenes, in-process runs, state
gathering, and the launcher of the MPI worker (:mod:`pshell.verify.worker`).

Every in-process function here is collective: under ``mpirun -n N`` all ranks call it together and
all ranks get the same result (gathered by tag).
"""

import contextlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.normpath(os.path.join(HERE, "..", ".."))
SHARED_REF = os.path.join(ROOT, "tests", "data", "lammps_shared")   # copy of shared/ref/lammps
EXTRA_REF = os.path.join(ROOT, "tests", "data", "lammps")
EXAMPLES = os.path.join(ROOT, "examples")
OXIDIZE_DECK = os.path.join(EXAMPLES, "oxidize_tear_3d", "in.oxidize_tear")
SHEET_DECK = os.path.join(EXAMPLES, "sheet_tear_2d", "in.sheet_tear")
PYTHON = sys.executable


def world():
    from mpi4py import MPI
    return MPI.COMM_WORLD


def parallel():
    from ..parallel.comm import Parallel
    return Parallel(world())


def load_kernels():
    """Compile / load the numba kernels, rank 0 first (the on-disk cache is not safe for concurrent
    writers; the same order as the CLI)."""
    comm = world()
    if comm.Get_rank() != 0:
        comm.Barrier()
    from ..kernels import load_all
    load_all()
    if comm.Get_rank() == 0:
        comm.Barrier()


@contextlib.contextmanager
def scratch(prefix="pshell-verify-", keep=False):
    """A fresh directory shared by all ranks (made by rank 0), the working directory inside."""
    comm = world()
    path = tempfile.mkdtemp(prefix=prefix) if comm.Get_rank() == 0 else None
    path = comm.bcast(path)
    old = os.getcwd()
    os.chdir(path)
    try:
        yield path
    finally:
        comm.Barrier()
        os.chdir(old)
        if comm.Get_rank() == 0 and not keep:
            shutil.rmtree(path, ignore_errors=True)


class Live:
    """A pshell Session driven piece by piece (collective): ``do(text)`` runs deck text and returns
    the text of a pshell error that stopped it (None if it ran); the state can be read in between.
    ``warnings`` collects the WARNING texts pshell printed."""

    def __init__(self, variables=None, check=False):
        from ..session import Session
        self.session = Session(parallel(), logfile="none", echo="none", screen=False, check=check,
                               variables={k: [str(v)] for k, v in (variables or {}).items()})
        self.sim = self.session.sim
        self.warnings = []
        self.error = None
        self.wall = 0.0
        original = self.session.out.warning

        def capture(msg):
            self.warnings.append(msg)
            original(msg)

        self.session.out.warning = capture

    def do(self, text, name="verify.in", catch=True):
        from ..errors import PshellError
        comm = world()
        comm.Barrier()
        t0 = time.perf_counter()
        try:
            self.session.run_text(text, name)
        except PshellError as e:
            if not catch:
                raise
            self.error = str(e)
        comm.Barrier()
        self.wall += time.perf_counter() - t0
        return self.error

    def finish(self):
        if self.error is None:
            self.session.finish()
        else:
            self.session.close()


def run_text(text, variables=None, check=False, name="verify.in", catch=True):
    """Run deck ``text`` on MPI.COMM_WORLD in the current directory, quietly (no log, no screen), and
    finish the session (unpublished broken-bond records go to the log).  pshell errors (DeckError,
    RunError) are caught and returned in ``.error`` when ``catch``.  Returns the :class:`Live`."""
    live = Live(variables, check)
    live.do(text, name, catch)
    live.finish()
    return live


def particles(sim):
    """Owned particles of all ranks sorted by tag: dict of ``tag``, ``x`` (unwrapped), ``v``, ``mass``
    (numpy arrays, the same on every rank)."""
    p = sim.particles
    n = p.nlocal
    rows = np.zeros(n, dtype=[("tag", np.int64), ("x", np.float64, (3,)), ("v", np.float64, (3,)),
                              ("mass", np.float64)])
    rows["tag"] = p.tag[:n]
    x = p.x[:n].copy()
    if sim.box is not None:
        x += p.image[:n] * sim.box.prd
    rows["x"] = x
    rows["v"] = p.v[:n]
    rows["mass"] = p.mass[:n]
    allrows = sim.par.allgather_rows(rows)
    allrows = allrows[np.argsort(allrows["tag"], kind="stable")]
    return {k: allrows[k].copy() for k in ("tag", "x", "v", "mass")}


def bonds(sim):
    """All bonds of all ranks sorted by (tag1, tag2): dict of ``tag1 tag2 btype r0 timer enabled``."""
    b = sim.bonds
    n = b.n
    rows = np.zeros(n, dtype=[("tag1", np.int64), ("tag2", np.int64), ("btype", np.int32),
                              ("r0", np.float64), ("timer", np.float64), ("enabled", np.int8)])
    for k in rows.dtype.names:
        rows[k] = getattr(b, k)[:n]
    allrows = sim.par.allgather_rows(rows)
    allrows = allrows[np.lexsort((allrows["tag2"], allrows["tag1"]))]
    return {k: allrows[k].copy() for k in rows.dtype.names}


def broken_records(path="broken_bonds.h5"):
    """The broken-bond log of the last run in this directory (pshell.output.broken_log.read_log)."""
    from ..output.broken_log import read_log
    world().Barrier()
    if not os.path.exists(path):
        return np.zeros(0, dtype=[("id1", np.int64), ("id2", np.int64), ("time", np.int64)])
    return read_log(path)


def fmt(x, digits=3):
    """Short scientific formatting for the page."""
    if x is None:
        return "-"
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    x = float(x)
    if not np.isfinite(x):
        return str(x)
    if x == 0:
        return "0"
    if 1e-3 <= abs(x) < 1e4:
        return f"{x:.{digits}g}"
    return f"{x:.{max(digits - 1, 1)}e}"


# ---- deck text of the two-particle scenes -------------------------------------------------------------
def pair_deck(k=1.0, ec=0.15, gamma=0.0, dt=0.01, nsteps=100, x1=(-0.5, 0.0, 0.0), x2=(0.5, 0.0, 0.0),
              v1=(0.0, 0.0, 0.0), v2=(0.0, 0.0, 0.0), tform=0.0, enable_first=True, box=(-20, 20),
              boundary="f f f", law="soften", processors=None, setforce=False, extra="", after=""):
    """Two atoms (ids 1, 2, mass 1) joined by one rheo/shell bond; only the bond acts (pair_style zero).

    ``enable_first``: a ``run 1`` at rest first enables the bond with ``r0`` = the initial distance
    (exactly: nothing moves), then the velocities are set and ``run nsteps`` starts the clean initial
    value problem r(0) = r0, dr/dt(0) = (v2 - v1).x.  ``extra`` is inserted before the first run,
    ``after`` after the last one."""
    lo, hi = box if isinstance(box[0], (int, float)) else (None, None)
    region = (f"region box block {lo} {hi} {lo} {hi} {lo} {hi}" if lo is not None else
              "region box block " + " ".join(f"{a} {b}" for a, b in box))
    lines = [
        "units lj", "dimension 3", "atom_style bond", f"boundary {boundary}",
    ]
    if processors:
        lines.append(f"processors {processors}")
    lines += [
        region, "create_box 1 box bond/types 1",
        "create_atoms 1 single {} {} {} units box".format(*x1),
        "create_atoms 1 single {} {} {} units box".format(*x2),
        "mass 1 1.0", "pair_style zero 1.5", "pair_coeff * *",
        f"bond_style rheo/shell t/form {float(tform)!r} law {law}",
        f"bond_coeff 1 {float(k)!r} {float(ec)!r} {float(gamma)!r}",
        "create_bonds single/bond 1 1 2",
        "fix 1 all nve",
    ]
    if setforce:
        lines.append("fix 2 all setforce 0.0 0.0 0.0")
    lines += [f"timestep {float(dt)!r}", "thermo 0"]
    if extra:
        lines.append(extra)
    vel = ["set atom 1 vx {!r} vy {!r} vz {!r}".format(*map(float, v1)),
           "set atom 2 vx {!r} vy {!r} vz {!r}".format(*map(float, v2))]
    if enable_first:
        lines += ["run 1"] + vel
    else:
        lines += vel
    lines.append(f"run {int(nsteps)}")
    if after:
        lines.append(after)
    return "\n".join(lines) + "\n"


def pair_state(sim):
    """Relative coordinate and centre of mass of atoms 1 and 2 along x: (r, dr/dt, xcm, vcm, x1, x2)."""
    p = particles(sim)
    x, v = p["x"], p["v"]
    d = x[1] - x[0]
    r = float(np.linalg.norm(d))
    rdot = float(np.dot(d, v[1] - v[0]) / r) if r > 0 else 0.0
    return dict(r=r, rdot=rdot, xcm=float(0.5 * (x[0, 0] + x[1, 0])), vcm=float(0.5 * (v[0, 0] + v[1, 0])),
                x=x.tolist(), v=v.tolist())


# ---- the MPI worker -----------------------------------------------------------------------------------
LAUNCHES = []   # one entry per worker launch: label, nprocs, wall, jobs, jobs run with polite waiting


def launch(jobs, nprocs, timeout=900, label="jobs"):
    """Run ``jobs`` (list of dicts ``{"name", "func": "module:function", "kwargs"}``) in one
    ``mpirun -n nprocs python -m pshell.verify.worker`` and return (results, wall seconds of the whole
    launch).  Each result: ``{"name", "wall", "result", "error"}`` (``wall`` measured inside the job,
    between barriers)."""
    tmp = tempfile.mkdtemp(prefix=f"pshell-verify-{label}-n{nprocs}-")
    src, dst = os.path.join(tmp, "jobs.json"), os.path.join(tmp, "results.json")
    with open(src, "w") as fh:
        json.dump(jobs, fh)
    cmd = [PYTHON, "-m", "pshell.verify.worker", src, dst]
    if nprocs >= 1:
        cmd = [shutil.which("mpirun") or "mpirun", "-n", str(nprocs)] + cmd
    env = dict(os.environ)
    env["MPIEXEC_TIMEOUT"] = str(timeout)
    env["PYTHONPATH"] = ROOT + os.pathsep + env.get("PYTHONPATH", "")
    t0 = time.perf_counter()
    try:
        proc = subprocess.run(cmd, cwd=tmp, capture_output=True, text=True, timeout=timeout + 30, env=env)
        wall = time.perf_counter() - t0
        if proc.returncode != 0 or not os.path.exists(dst):
            raise RuntimeError(f"worker at {nprocs} ranks failed (exit {proc.returncode}):\n"
                               f"{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}")
        with open(dst) as fh:
            results = json.load(fh)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    LAUNCHES.append(dict(label=label, nprocs=nprocs, wall=wall, jobs=len(results),
                         polite=sum(1 for r in results if r.get("polite"))))
    return results, wall


def run_cli(args, nprocs, cwd, timeout=600):
    """``mpirun -n nprocs python -m pshell ARGS`` in ``cwd``; returns (CompletedProcess, wall seconds)."""
    cmd = [shutil.which("mpirun") or "mpirun", "-n", str(nprocs), PYTHON, "-m", "pshell"] + list(args)
    env = dict(os.environ)
    env["MPIEXEC_TIMEOUT"] = str(timeout)
    env["PYTHONPATH"] = ROOT + os.pathsep + env.get("PYTHONPATH", "")
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=timeout + 30, env=env)
    return proc, time.perf_counter() - t0
