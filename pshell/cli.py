"""Command line: ``python -m pshell [DECK] [-var NAME VALUE] ... [-log FILE] [-echo screen|log|both|none]
[-screen none] [--check] [--print-step] [--debug] [--version] [--help]``.

Without DECK the deck on standard input runs (``python -m pshell < in.deck``; under mpirun rank 0
reads it and broadcasts it), and without one there either (a terminal, an empty or closed input)
the built-in default scene (``pshell/scenes/oxidize_tear.in``).  Works the same under
``mpirun -n N`` and ``python -m mpi4py -m pshell``.  Errors print one line (``ERROR: file:line:
command: what was expected``) and every rank exits with status 1; an unexpected exception on one rank
prints its traceback and aborts the MPI job, so nothing hangs.  Before any output file is opened,
:mod:`pshell.launch` stops a launch that cannot be right (mpi4py without its MPI library, or N
singletons where the launcher asked for one N-rank job) and a deck with restart commands is refused at
more than one rank when h5py has no parallel HDF5 (:mod:`pshell.io.parallel_hdf5`).
"""

import sys
import time
from importlib import resources

USAGE = """usage: python -m pshell [DECK] [options]

Runs a LAMMPS-style input deck (rheo/shell bonds, fix rheo/oxidation, ...) on all MPI ranks.
Without DECK, runs the deck on standard input (python -m pshell < in.deck), or the built-in
default scene if standard input is a terminal or empty.

options:
  -var NAME VALUE       define an index variable (overrides the deck's index variable NAME)
  -in DECK              the deck (same as giving DECK as the first argument)
  -log FILE             log file (default log.pshell; 'none' for no log)
  -echo MODE            echo deck lines to: screen, log, both or none (default log)
  -screen none          no screen output (the log is still written)
  --check               verify invariants every step (ownership, bonds, momentum); slower
  --print-step          execute the deck up to its first run, print the ordered passes of that run's
                        timestep (fix hooks in deck order, neighbour check, forces, outputs), exit
  --debug               show Python tracebacks for deck errors
  --version             pshell's version and the stack it runs on (MPI, parallel HDF5, numba)
  -h, --help            this help
"""


DEFAULT_SCENE = "oxidize_tear.in"


class UsageError(Exception):
    """A bad command line (printed once, by rank 0, with the usage)."""


def parse_args(argv):
    opts = {"deck": None, "vars": {}, "log": "log.pshell", "echo": "log", "screen": True, "check": False,
            "debug": False, "help": False, "version": False, "print_step": False}
    i = 0
    while i < len(argv):
        a = argv[i]
        if a in ("-h", "--help", "-help"):
            opts["help"] = True
            i += 1
        elif a in ("-var", "-v"):
            if i + 2 >= len(argv) or argv[i + 1] in OPTIONS or argv[i + 2] in OPTIONS:
                raise UsageError(f"pshell: {a} needs a name and a value\n\n{USAGE}")
            opts["vars"][argv[i + 1]] = [argv[i + 2]]
            i += 3
        elif a in ("-in", "-i"):
            if i + 1 >= len(argv) or opts["deck"] is not None:
                raise UsageError(f"pshell: {a} needs one deck file (and only one deck may be given)\n\n{USAGE}")
            opts["deck"] = argv[i + 1]
            i += 2
        elif a in ("-log", "-l", "-echo", "-e", "-screen", "-sc"):
            if i + 1 >= len(argv) or argv[i + 1] in OPTIONS:
                raise UsageError(f"pshell: {a} needs a value\n\n{USAGE}")
            key = {"-l": "-log", "-e": "-echo", "-sc": "-screen"}.get(a, a)[1:]
            val = argv[i + 1]
            if key == "echo" and val not in ("screen", "log", "both", "none"):
                raise UsageError(f"pshell: -echo expects screen, log, both or none, got '{val}'")
            if key == "screen":
                if val != "none":
                    raise UsageError("pshell: -screen supports only 'none'")
                opts["screen"] = False
            else:
                opts[key] = val
            i += 2
        elif a == "--check":
            opts["check"] = True
            i += 1
        elif a == "--print-step":
            opts["print_step"] = True
            i += 1
        elif a == "--debug":
            opts["debug"] = True
            i += 1
        elif a == "--version":
            opts["version"] = True
            i += 1
        elif a.startswith("-") and opts["deck"] is None and a not in ("-",):
            raise UsageError(f"pshell: unknown option '{a}'\n\n{USAGE}")
        elif opts["deck"] is None:
            opts["deck"] = a
            i += 1
        else:
            raise UsageError(f"pshell: unexpected argument '{a}'\n\n{USAGE}")
    return opts


def version_report(nranks):
    """pshell's version and what it runs on, as printed by ``--version`` (for bug reports and for
    checking a cluster installation: h5py must be built with MPI for parallel restarts)."""
    import platform

    import h5py
    import mpi4py
    import numba
    import numpy
    from mpi4py import MPI

    from . import __version__
    from .machine import describe
    mpi_lib = " ".join(MPI.Get_library_version().splitlines()[0].split())
    parallel = h5py.get_config().mpi
    return "\n".join([
        f"pshell {__version__}",
        f"  Python {platform.python_version()}, numpy {numpy.__version__}, numba {numba.__version__}",
        f"  mpi4py {mpi4py.__version__} on {mpi_lib}; {nranks} rank{'s' if nranks != 1 else ''} in this job",
        f"  h5py {h5py.__version__} on HDF5 {h5py.version.hdf5_version}, "
        + ("built with MPI (parallel restarts work)" if parallel else
           "NOT built with MPI: restarts need h5py built against parallel HDF5 (see README)"),
        f"  machine: {describe()}",
    ])


def _load_kernels(par):
    """Import (compile or load from cache) the numba kernels on rank 0 first, then on the others:
    numba's on-disk cache is not safe against several processes writing it at once."""
    if par.rank != 0:
        par.barrier()
    from .kernels import load_all
    load_all()
    if par.rank == 0:
        par.barrier()


OPTIONS = ("-h", "--help", "-help", "-var", "-v", "-in", "-i", "-log", "-l", "-echo", "-e", "-screen", "-sc",
           "--check", "--print-step", "--debug", "--version")


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    try:
        opts, usage_error = parse_args(argv), None
    except UsageError as e:
        opts, usage_error = None, str(e)
    from . import launch
    try:
        MPI = launch.import_mpi()
    except launch.LaunchError as e:
        if opts is not None and opts["help"]:
            print(USAGE)
            return 0
        return launch.fail(str(e))

    rank = MPI.COMM_WORLD.Get_rank()
    if opts is not None and opts["version"] and not opts["help"]:
        if rank == 0:
            print(version_report(MPI.COMM_WORLD.Get_size()))
        return 0
    if usage_error or opts["help"]:
        if rank == 0:
            if usage_error:
                sys.stderr.write(usage_error + "\n")
            else:
                print(USAGE)
        return 2 if usage_error else 0
    try:
        launch.check_world(MPI.COMM_WORLD)
    except launch.LaunchError as e:
        return launch.fail(str(e))

    from .deck.reader import stdin_deck
    from .errors import PshellError
    from .io.parallel_hdf5 import check_deck_file, check_deck_text
    from .parallel.comm import Parallel
    par = Parallel(MPI.COMM_WORLD)
    _install_abort_hook(par)
    _load_kernels(par)
    from .session import Session
    from .step import StepPrinted, print_step

    session = None
    try:
        if opts["deck"] is not None:
            check_deck_file(par, opts["deck"])
        session = Session(par, logfile=opts["log"], echo=opts["echo"], screen=opts["screen"],
                          variables=dict(opts["vars"]), check=opts["check"])
        session.out.claims.clean_directory(".")
        session.sim.print_step_only = opts["print_step"]
        stdin = stdin_deck(par) if opts["deck"] is None else None
        if stdin is not None:
            check_deck_text(par, stdin, "stdin")
            session.run_text(stdin, "stdin")
        elif opts["deck"] is None:
            with resources.as_file(resources.files("pshell") / "scenes" / DEFAULT_SCENE) as path:
                session.out.print(f"pshell: no deck given, running the built-in default scene {DEFAULT_SCENE} "
                                  f"({path})")
                session.run_file(str(path), label=DEFAULT_SCENE)
        else:
            session.run_file(opts["deck"])
        if opts["print_step"]:      # the deck has no run: the passes a run would execute now
            print_step(session.sim, "at the end of the deck (it has no run)")
            session.close()
        else:
            session.finish()
    except StepPrinted:             # --print-step stopped the deck at its first run
        session.close()
    except PshellError as e:
        if opts["debug"]:
            import traceback
            traceback.print_exc()
        if session is not None:
            session.out.error(str(e))
        elif par.is_root:
            _write_stderr(f"ERROR: {e}\n")
        _stop_together(par)
        if session is not None:
            _save_broken_bond_records(session)
            session.close()
        from .io.h5close import exit_if_poisoned
        exit_if_poisoned(1)
        return 1
    except KeyboardInterrupt:
        _write_stderr("ERROR: interrupted\n")
        if session is not None:
            session.out.claims.release()
        par.comm.Abort(130)
    except BaseException:
        if session is not None:
            session.out.claims.release()    # the traceback is printed (and the job aborted) by the hook
        raise
    return 0


def _write_stderr(text):
    """Write an error line; a standard error that cannot be written (full disk) is not an error."""
    try:
        sys.stderr.write(text)
        sys.stderr.flush()
    except OSError:
        pass


def _install_abort_hook(par):
    """An exception escaping on one rank must not leave the others waiting in a collective."""
    if par.size == 1:
        return
    previous = sys.excepthook

    def hook(kind, value, tb):
        previous(kind, value, tb)
        sys.stderr.write(f"pshell: unexpected error on rank {par.rank}; aborting all ranks\n")
        sys.stderr.flush()
        par.comm.Abort(1)

    sys.excepthook = hook


def _save_broken_bond_records(session):
    """After an error every rank reached: log the broken-bond records not yet published, so a run
    that stops (a blow-up, a lost particle) still leaves every break it made in the log."""
    from .errors import PshellError
    sim = session.sim
    if sim.bond_style is None:
        return
    try:
        sim.bond_style.finish(sim)
    except PshellError as e:
        session.out.warning(f"broken-bond records could not be logged: {e}")


def _stop_together(par, seconds=5.0):
    """After an error: if every rank reaches this point (the error was collective) return, else abort
    the job so the ranks still waiting in a collective do not hang."""
    if par.size == 1:
        return
    req = par.comm.Ibarrier()
    deadline = time.monotonic() + seconds
    while not req.Test():
        if time.monotonic() > deadline:
            _write_stderr(f"pshell: rank {par.rank} stopped on an error the other ranks did not see; "
                          f"aborting all ranks\n")
            par.comm.Abort(1)
        time.sleep(0.01)
