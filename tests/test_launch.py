"""Start-up checks (pshell/launch.py, pshell/io/parallel_hdf5.py): N singletons instead of one N-rank
job, an mpi4py that cannot load its MPI, and restart files at several ranks with a serial h5py.

The launcher environments are simulated by setting the variables each launcher sets (measured with
``mpirun -n 2 env`` for MPICH's Hydra and under Slurm 22.05 with ``srun`` for docs/jobs.md), so
no scheduler is needed.  The verdicts are fixed by what a correct launch is, not by pshell's output:
a world of 1 rank where the launcher started 2 processes is wrong; equal sizes are right.
"""

import os
import subprocess

import pytest
from mpi4py import MPI

import conftest
from pshell import cli, launch
from pshell.io import parallel_hdf5

COMM = MPI.COMM_WORLD

LAUNCHER_VARIABLES = ("OMPI_COMM_WORLD_SIZE", "OMPI_COMM_WORLD_RANK", "PMI_SIZE", "PMI_RANK", "PMI_FD",
                      "PMI_PORT", "PMIX_RANK", "MPI_LOCALNRANKS", "MPI_LOCALRANKID", "SLURM_STEP_NUM_TASKS",
                      "SLURM_NTASKS", "SLURM_NPROCS", "SLURM_PROCID", launch.ALLOW_VARIABLE)

DECK = """units lj
atom_style atomic
region box block 0 4 0 4 0 4 units box
create_box 1 box
create_atoms 1 single 1 1 1
mass 1 1.0
pair_style zero 1.0
pair_coeff * *
fix 1 all nve
run 10
"""

# (environment, MPI world size, expected: None = a correct launch, else a fragment of the message)
CASES = {
    "plain python": ({}, 1, None),
    "srun without MPI plugin, task 0": ({"SLURM_STEP_NUM_TASKS": "2", "SLURM_PROCID": "0"}, 1, "srun --mpi=pmi2"),
    "srun without MPI plugin, task 3": ({"SLURM_STEP_NUM_TASKS": "4", "SLURM_PROCID": "3"}, 1, "mpirun -n 4"),
    "srun --mpi=pmi2": ({"SLURM_STEP_NUM_TASKS": "2", "SLURM_PROCID": "1", "PMI_SIZE": "2", "PMI_RANK": "1"},
                        2, None),
    # mpirun in an allocation starts one proxy per node with srun: the step has 1 task, the job 2 ranks
    "mpirun proxies started by srun": ({"SLURM_STEP_NUM_TASKS": "1", "SLURM_PROCID": "0", "PMI_SIZE": "2",
                                        "PMI_RANK": "1", "MPI_LOCALNRANKS": "2"}, 2, None),
    "serial command in a batch script": ({"SLURM_NTASKS": "4", "SLURM_NPROCS": "4"}, 1, None),
    "hydra mpiexec of another MPI": ({"PMI_SIZE": "2", "PMI_RANK": "0"}, 1, "mpi4py's MPI"),
    "Open MPI mpirun, MPICH mpi4py": ({"OMPI_COMM_WORLD_SIZE": "3", "OMPI_COMM_WORLD_RANK": "2"}, 1, "3 processes"),
    "srun --mpi=pmix, no size variable": ({"PMIX_RANK": "1"}, 1, "2 processes"),
    "hydra, more ranks on other nodes": ({"MPI_LOCALNRANKS": "2"}, 4, None),
    "hydra, local ranks but a singleton": ({"MPI_LOCALNRANKS": "2", "MPI_LOCALRANKID": "1"}, 1, "2 processes"),
    "task farm on purpose": ({"SLURM_STEP_NUM_TASKS": "2", launch.ALLOW_VARIABLE: "1"}, 1, None),
    "unparsable values ignored": ({"SLURM_STEP_NUM_TASKS": "two", "PMI_SIZE": ""}, 1, None),
}


@pytest.mark.parametrize("name", CASES)
def test_world_mismatch_verdicts(name):
    env, size, fragment = CASES[name]
    message = launch.world_mismatch(size, env, "MPICH Version: 4.0.2")
    if fragment is None:
        assert message is None
    else:
        assert message is not None and fragment in message
        assert "\n" not in message


def test_only_the_launchers_rank_0_reports():
    assert launch.reports({"SLURM_PROCID": "0"}) and not launch.reports({"SLURM_PROCID": "1"})
    assert launch.reports({})          # no rank known: every process prints


def clean_env(**extra):
    """This process's environment without any launcher variable (a subprocess of an MPI rank would
    inherit them), plus ``extra``."""
    env = {k: v for k, v in os.environ.items() if k not in LAUNCHER_VARIABLES}
    env.update({"PYTHONPATH": conftest.ROOT, "OMP_NUM_THREADS": "1", "NUMBA_NUM_THREADS": "1"})
    env.update(extra)
    return env


def run(args, env, cwd):
    return subprocess.run([conftest.PYTHON, "-m", "pshell"] + args, cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=120)


@conftest.serial_only()
@pytest.mark.parametrize("procid", ["0", "1"])
def test_srun_singletons_stop_before_any_output(tmp_path, procid):
    """Two copies started by srun without an MPI plugin: each exits 1 without opening an output file;
    only task 0 prints, one line."""
    (tmp_path / "in.deck").write_text(DECK)
    proc = run(["in.deck"], clean_env(SLURM_STEP_NUM_TASKS="2", SLURM_PROCID=procid, SLURM_NTASKS="2"), tmp_path)
    assert proc.returncode == 1
    lines = proc.stderr.splitlines()
    if procid == "0":
        assert len(lines) == 1 and lines[0].startswith("ERROR: srun started 2 tasks") and "srun --mpi=pmi2" in lines[0]
    else:
        assert lines == []
    assert proc.stdout == ""
    assert sorted(p.name for p in tmp_path.iterdir()) == ["in.deck"]      # no log.pshell, nothing else


@conftest.serial_only()
def test_pmi_singleton_named(tmp_path):
    """A Hydra-style launch (PMI_SIZE) whose processes come up as singletons."""
    (tmp_path / "in.deck").write_text(DECK)
    proc = run(["in.deck"], clean_env(PMI_SIZE="2", PMI_RANK="0"), tmp_path)
    assert proc.returncode == 1
    assert len(proc.stderr.splitlines()) == 1 and "mpiexec of mpi4py's MPI" in proc.stderr
    assert not (tmp_path / "log.pshell").exists()


@conftest.serial_only()
def test_a_correct_one_task_step_runs(tmp_path):
    """The check does not refuse a launch that is right: one srun task, one rank."""
    (tmp_path / "in.deck").write_text(DECK)
    proc = run(["in.deck"], clean_env(SLURM_STEP_NUM_TASKS="1", SLURM_PROCID="0", SLURM_NTASKS="4"), tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "Loop time" in (tmp_path / "log.pshell").read_text()


@conftest.serial_only()
def test_summary_reports_cpu_use_as_lammps(tmp_path):
    """After the performance lines, the CPU use of the loop in LAMMPS's words (its CPU time per second
    of loop time, in percent: at most 100 for one thread, allowing 10 % for MPI's helper threads and
    timer granularity; below 100 when the machine is shared)."""
    import re
    (tmp_path / "in.deck").write_text(DECK)
    proc = run(["in.deck"], clean_env(), tmp_path)
    assert proc.returncode == 0, proc.stderr
    lines = (tmp_path / "log.pshell").read_text().splitlines()
    k = next(i for i, ln in enumerate(lines) if ln.startswith("  (") and "atom-steps/s on" in ln)
    m = re.fullmatch(r"([\d.]+)% CPU use with 1 MPI tasks x 1 OpenMP threads", lines[k + 1])
    assert m and 0.0 < float(m.group(1)) <= 110.0, lines[k + 1]


@conftest.serial_only()
def test_mpi4py_without_its_library(tmp_path):
    """The binary mpi4py wheel without libmpi.so.12: one line naming the fix; --help still works."""
    fake = tmp_path / "fake"
    (fake / "mpi4py").mkdir(parents=True)
    (fake / "mpi4py" / "__init__.py").write_text("")
    (fake / "mpi4py" / "MPI.py").write_text(
        "raise ImportError('libmpi.so.12: cannot open shared object file: No such file or directory')\n")
    env = clean_env(PYTHONPATH=f"{fake}{os.pathsep}{conftest.ROOT}")
    proc = run(["-log", "none"], env, tmp_path)
    assert proc.returncode == 1
    lines = proc.stderr.splitlines()
    assert len(lines) == 1 and "libmpi.so.12" in lines[0] and "pip install mpich" in lines[0], proc.stderr
    proc = run(["--help"], env, tmp_path)
    assert proc.returncode == 0 and "usage: python -m pshell" in proc.stdout


def test_mpi_import_messages_name_the_fix():
    missing = ModuleNotFoundError("No module named 'mpi4py'", name="mpi4py")
    assert "pip install mpi4py mpich" in launch.mpi_import_message(missing)
    odd = ImportError("undefined symbol: MPI_Foo")
    assert "--no-binary=mpi4py" in launch.mpi_import_message(odd)


# ---- restart files need parallel HDF5 at more than one rank -----------------------------------------------

@pytest.mark.parametrize("text, found", [
    ("run 10\nwrite_restart a.h5\n", ("write_restart", 2)),
    ("read_restart a.h5\nrun 10\n", ("read_restart", 1)),
    ("restart 0\nrun 10 # write_restart in a comment\n", None),
    ("restart &\n  100 a.h5\nrun 10\n", ("restart", 1)),
    ("print 'write_restart'\n", None),
])
def test_first_restart_command(text, found):
    assert parallel_hdf5.first_restart_command(text) == found


@pytest.fixture
def serial_h5py(monkeypatch):
    """Make pshell believe h5py is a serial build (the package-index wheel)."""
    monkeypatch.setattr(parallel_hdf5, "h5py_has_mpi", lambda: False)


def test_restart_deck_refused_before_the_run_at_several_ranks(rundir, serial_h5py):
    """With a serial h5py, a deck ending in write_restart is refused before its first command at more
    than one rank (no log written, no step taken); at one rank it runs and writes the restart."""
    with open("in.deck", "w") as fh:
        fh.write(DECK + "write_restart end.h5\n")
    COMM.Barrier()
    rc = cli.main(["in.deck", "-log", "log.run"])
    COMM.Barrier()
    if COMM.Get_size() == 1:
        assert rc == 0 and os.path.exists("end.h5")
    else:
        assert rc == 1
        assert not os.path.exists("log.run") and not os.path.exists("end.h5")


SERIAL_H5PY_SITE = """import pshell.io.parallel_hdf5 as support
support.h5py_has_mpi = lambda: False   # as with the serial h5py wheel
"""


@conftest.serial_only()
@pytest.mark.parametrize("how", ["file", "stdin"])
def test_two_rank_restart_deck_refused_before_its_first_step(tmp_path, how):
    """mpirun -n 2 with a (simulated) serial h5py: the deck is refused with one line naming its
    write_restart line, before any step (no Loop time in the log), and writes no restart file."""
    site = tmp_path / "site"
    site.mkdir()
    (site / "sitecustomize.py").write_text(SERIAL_H5PY_SITE)
    (tmp_path / "in.deck").write_text(DECK + "write_restart end.h5\n")
    env = clean_env(PYTHONPATH=f"{site}{os.pathsep}{conftest.ROOT}", MPIEXEC_TIMEOUT="100")
    cmd = [conftest.mpirun(), "-n", "2", conftest.PYTHON, "-m", "pshell"] + (["in.deck"] if how == "file" else [])
    with open(tmp_path / "in.deck") as deck:
        proc = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=110,
                              stdin=deck if how == "stdin" else subprocess.DEVNULL)
    assert proc.returncode == 1
    errors = [line for line in proc.stderr.splitlines() if line.startswith("ERROR")]
    name = "in.deck" if how == "file" else "stdin"
    assert len(errors) == 1 and errors[0].startswith(f"ERROR: {name}:11: write_restart: restart files at 2 ranks")
    assert "Traceback" not in proc.stderr
    assert not (tmp_path / "end.h5").exists()
    log = tmp_path / "log.pshell"
    assert not log.exists() or "Loop time" not in log.read_text()


def test_restart_command_refused_when_reached_another_way(rundir, serial_h5py):
    """A restart command met at run time (here through include) is refused by the command itself."""
    from pshell.errors import DeckError
    from pshell.parallel.comm import Parallel
    from pshell.session import Session
    if COMM.Get_rank() == 0:
        with open("part.in", "w") as fh:
            fh.write("restart 5 every.h5\n")
    COMM.Barrier()
    session = Session(Parallel(COMM), logfile="none", echo="none", screen=False)
    text = DECK.replace("run 10\n", "include part.in\nrun 10\n")
    try:
        if COMM.Get_size() == 1:
            session.run_text(text, "in.deck")
            assert os.path.exists("every.h5.5")
        else:
            with pytest.raises(DeckError, match="restart files at 2 ranks need h5py built with parallel HDF5"):
                session.run_text(text, "in.deck")
    finally:
        session.close()


def test_missing_parallel_hdf5_message_is_one_line(serial_h5py):
    assert parallel_hdf5.missing_parallel_hdf5(1) is None
    message = parallel_hdf5.missing_parallel_hdf5(2)
    assert "\n" not in message and "HDF5_MPI=ON" in message and "1 rank" in message



@conftest.serial_only()
def test_python_interface_gets_the_same_reason(tmp_path):
    """Importing pshell's MPI layer from Python with an mpi4py that cannot load its library raises an
    ImportError whose message names the fix."""
    fake = tmp_path / "fake"
    (fake / "mpi4py").mkdir(parents=True)
    (fake / "mpi4py" / "__init__.py").write_text("")
    (fake / "mpi4py" / "MPI.py").write_text("raise ImportError('libmpi.so.12: cannot open shared object file')\n")
    proc = subprocess.run([conftest.PYTHON, "-c", "import pshell.parallel"], env=clean_env(PYTHONPATH=f"{fake}{os.pathsep}{conftest.ROOT}"),
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 1
    last = proc.stderr.strip().splitlines()[-1]
    assert last.startswith("pshell.launch.MpiUnavailable: mpi4py cannot load an MPI library") and "pip install mpich" in last


# ---- jobs/slurm.sbatch picks a launcher that makes one MPI job ----------------------------------------------

FAKE_SRUN = """#!/bin/sh
if [ "$1" = --mpi=list ]; then echo "MPI plugin types are..."; for p in $FAKE_PLUGINS; do echo "	$p"; done; exit 0; fi
echo "srun $*" >> "$FAKE_LOG"
"""
FAKE_MPIRUN = """#!/bin/sh
echo "mpirun $*" >> "$FAKE_LOG"
"""
FAKE_SCONTROL = """#!/bin/sh
echo "MpiDefault              = $FAKE_MPIDEFAULT"
"""


@conftest.serial_only()
@pytest.mark.parametrize("plugins, mpi_default, mpi_type, launcher, expected", [
    ("none pmi2 pmix", "none", "", "", "srun --mpi=pmi2 "),         # Slurm's default configuration
    ("none cray_shasta", "none", "", "", "mpirun -n 2 "),            # no pmi2: mpirun in the allocation
    ("none pmi2", "pmix", "", "", "srun "),                          # the site chose a plugin
    ("none pmi2", "none", "pmix", "", "srun "),                      # the user chose one
    ("none pmi2", "none", "", "mpirun", "mpirun -n 2 "),             # forced
])
def test_slurm_script_launcher(tmp_path, plugins, mpi_default, mpi_type, launcher, expected):
    """With fake srun/scontrol/mpirun recording their arguments, the batch script's launch line is the
    one that gives a single 2-rank MPI job under each Slurm configuration."""
    fake = tmp_path / "bin"
    venv = tmp_path / "venv"
    (venv / "bin").mkdir(parents=True)
    fake.mkdir()
    (venv / "bin" / "activate").write_text("")
    for name, text in (("srun", FAKE_SRUN), ("mpirun", FAKE_MPIRUN), ("scontrol", FAKE_SCONTROL)):
        (fake / name).write_text(text)
        (fake / name).chmod(0o755)
    (tmp_path / "in.deck").write_text(DECK)
    env = clean_env(PATH=f"{fake}{os.pathsep}{os.environ['PATH']}", PSHELL_VENV=str(venv), PSHELL_WARMUP="no",
                    NUMBA_CACHE_DIR=str(tmp_path / "cache"), SLURM_NTASKS="2", FAKE_PLUGINS=plugins,
                    FAKE_MPIDEFAULT=mpi_default, FAKE_LOG=str(tmp_path / "launch.log"))
    if mpi_type:
        env["SLURM_MPI_TYPE"] = mpi_type
    if launcher:
        env["PSHELL_LAUNCHER"] = launcher
    proc = subprocess.run(["bash", os.path.join(conftest.ROOT, "jobs", "slurm.sbatch"), "in.deck"], cwd=tmp_path,
                          env=env, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    lines = (tmp_path / "launch.log").read_text().splitlines()
    assert lines == [f"{expected}{venv}/bin/python -m pshell in.deck"]
