"""Start-up checks of how pshell was launched, made before any output file is opened.

Two ways a launch goes wrong without any error from MPI itself:

* **mpi4py cannot load its MPI library** (the binary wheel from the package index looks for
  ``libmpi.so.12``, which many systems do not have): :func:`import_mpi` turns the ImportError into
  one line saying which package or rebuild fixes it.
* **N singletons instead of one N-rank job**: ``srun`` under Slurm's default ``MpiDefault=none``, or a
  launcher belonging to another MPI than the one mpi4py loads, starts N processes that each see an
  MPI world of size 1.  Each would run the whole simulation and write the same files.
  :func:`world_mismatch` compares the world's size with what the launcher asked for, read from the
  variables launchers set in each process's environment:

  ========================= ================================================================
  variable                  set by
  ========================= ================================================================
  ``OMPI_COMM_WORLD_SIZE``  Open MPI's ``mpirun`` (with ``OMPI_COMM_WORLD_RANK``)
  ``PMI_SIZE``              MPICH/Intel MPI ``mpiexec`` (Hydra), ``srun --mpi=pmi2``
  ``MPI_LOCALNRANKS``       Hydra: ranks started on this node (a lower bound for the size)
  ``SLURM_STEP_NUM_TASKS``  ``srun``: tasks of this job step (with ``SLURM_PROCID``)
  ``PMI_RANK``, ``PMIX_RANK``, ``SLURM_PROCID``, ``MPI_LOCALRANKID``  a rank; >= size means a singleton
  ========================= ================================================================

  The MPI launcher's own variables win over Slurm's: ``mpirun`` inside an allocation may start its
  node proxies with ``srun`` (one task per node), so the step's task count is not the MPI size then.
  ``SLURM_NTASKS`` of the allocation alone is not a mismatch: a serial command in a batch script is
  a legitimate single process.

Setting ``PSHELL_ALLOW_SINGLETONS=1`` skips the size check, for task farms that start independent
serial runs on purpose (each in its own directory).
"""

import os
import sys

ALLOW_VARIABLE = "PSHELL_ALLOW_SINGLETONS"

MPI4PY_REBUILD = "MPICC=mpicc pip install --no-binary=mpi4py --no-cache-dir --force-reinstall mpi4py"


class LaunchError(Exception):
    """A launch that cannot give a correct run; the message is one line naming the fix."""


class MpiUnavailable(LaunchError, ImportError):
    """mpi4py is missing or cannot load its MPI library (raised when :mod:`pshell.parallel` is
    imported, so the Python interface gets the same one-line reason as the command line)."""


def import_mpi():
    """``mpi4py.MPI``, initialised; raises :class:`MpiUnavailable` with the fix when it cannot load."""
    try:
        from mpi4py import MPI
    except ImportError as e:
        raise MpiUnavailable(mpi_import_message(e)) from None
    return MPI


def mpi_import_message(exc):
    """One line for an ImportError of ``mpi4py`` / ``mpi4py.MPI`` (``exc``)."""
    text = " ".join(str(exc).split())
    if getattr(exc, "name", None) == "mpi4py" or "No module named 'mpi4py'" in text:
        return ("pshell needs mpi4py, which is not installed: pip install mpi4py mpich "
                "(or, for your own MPI, " + MPI4PY_REBUILD + ")")
    if "libmpi" in text or "cannot open shared object" in text:
        return (f"mpi4py cannot load an MPI library ({text}): pip install mpich "
                f"(an MPI from the package index; or install pshell with its extra: pip install '.[mpi]'), "
                f"or rebuild mpi4py against your MPI: {MPI4PY_REBUILD}")
    return f"mpi4py cannot be imported ({text}): reinstall it against your MPI: {MPI4PY_REBUILD}"


def _int(env, name):
    value = env.get(name, "").strip()
    try:
        return int(value)
    except ValueError:
        return None


def launcher_request(env):
    """What the launcher asked for, read from ``env`` (a mapping like ``os.environ``): ``(size,
    source, rank)``, the number of processes it started as one MPI job and the variable saying so
    (None, None when no launcher variable is set), and this process's rank in it (None if unknown)."""
    size, source = None, None
    for name in ("OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "SLURM_STEP_NUM_TASKS", "MPI_LOCALNRANKS"):
        value = _int(env, name)
        if value is not None and value > 0:
            size, source = value, name
            break
    rank = None
    for name in ("OMPI_COMM_WORLD_RANK", "PMI_RANK", "PMIX_RANK", "SLURM_PROCID", "MPI_LOCALRANKID"):
        value = _int(env, name)
        if value is not None:
            rank = value
            break
    return size, source, rank


def world_mismatch(world_size, env, mpi_library=""):
    """One line describing a launch whose MPI world (``world_size`` ranks) is not what the launcher
    asked for, with the fix; None when they agree or nothing says otherwise.  ``mpi_library`` is the
    first line of ``MPI.Get_library_version()``, named in the message."""
    if env.get(ALLOW_VARIABLE, "") not in ("", "0"):
        return None
    size, source, rank = launcher_request(env)
    if source == "MPI_LOCALNRANKS" and world_size >= size:
        size = world_size                        # a lower bound only: more ranks on other nodes
    if size is None and rank is not None and rank >= world_size:
        size, source = rank + 1, "a launcher rank variable"
    if size is None or size == world_size:
        return None
    got = ("each process is a separate 1-rank MPI job" if world_size == 1 else
           f"MPI sees {world_size} ranks")
    allow = f" (independent serial runs on purpose: {ALLOW_VARIABLE}=1)"
    if source == "SLURM_STEP_NUM_TASKS":
        return (f"srun started {size} tasks but {got}, so each would run the whole simulation: srun has no "
                f"MPI plugin for this MPI (Slurm's default MpiDefault=none); launch with 'srun --mpi=pmi2' "
                f"('srun --mpi=list' shows the plugins) or with 'mpirun -n {size}' inside the allocation{allow}")
    lib = f" ({mpi_library})" if mpi_library else ""
    return (f"the launcher started {size} processes ({source}) but {got}: mpi4py's MPI{lib} is not the MPI "
            f"of this mpirun/mpiexec; use the mpiexec of mpi4py's MPI, or rebuild mpi4py against this "
            f"launcher's MPI: {MPI4PY_REBUILD}{allow}")


def check_world(comm, env=None):
    """Raise :class:`LaunchError` if ``comm`` (MPI.COMM_WORLD) is not the job the launcher started."""
    from mpi4py import MPI
    env = os.environ if env is None else env
    library = " ".join(MPI.Get_library_version().splitlines()[0].split())
    problem = world_mismatch(comm.Get_size(), env, library)
    if problem:
        raise LaunchError(problem)


def reports(env=None):
    """True if this process should print a launch error: the launcher's rank 0, or every process
    when the launcher gives no rank (so that N singletons print one line, not N)."""
    _, _, rank = launcher_request(os.environ if env is None else env)
    return rank is None or rank == 0


def fail(message):
    """Print the one-line launch error (once per launch) and return the exit status 1."""
    if reports():
        sys.stderr.write(f"ERROR: {message}\n")
        sys.stderr.flush()
    return 1
