"""The Python snippets of docs/broken-bonds.md run as written, in order, on the logs of a small run of
the default scene (HDF5 log and CSV log), and say what the doc says they say."""

import os
import re

import pytest
from mpi4py import MPI

from lammps_refs import run_deck
from pshell.output.broken_log import read_log

COMM = MPI.COMM_WORLD
ROOT = os.path.join(os.path.dirname(__file__), "..")
DOC = os.path.join(ROOT, "docs", "broken-bonds.md")
SCENE = os.path.join(ROOT, "examples", "oxidize_tear_3d", "in.oxidize_tear")
SMALL = dict(nx=10, ny=5, nz=5, tform=0.25, nform=60, npull=400, vpull=0.5, nthermo=100, ndump=20)


def python_blocks(path):
    """The fenced ```python blocks of a markdown file, in order."""
    return re.findall(r"^```python\n(.*?)^```$", open(path).read(), flags=re.S | re.M)


def test_doc_snippets_run_on_a_small_run(rundir, capsys):
    pytest.importorskip("pandas")
    pytest.importorskip("matplotlib")
    deck = open(SCENE).read()
    assert deck.count("x/ref y/ref z/ref\n") == 1
    run_deck(SCENE, SMALL)
    run_deck(SCENE, SMALL, text=deck.replace("x/ref y/ref z/ref\n", "x/ref y/ref z/ref log broken.csv\n"))
    blocks = python_blocks(DOC)
    assert len(blocks) == 5
    if COMM.Get_rank() == 0:
        capsys.readouterr()
        namespace = {}
        for code in blocks:
            exec(compile(code, DOC, "exec"), namespace)
        printed = capsys.readouterr().out
        rec = read_log("broken_bonds.h5")
        assert f"{len(rec)} breaks in " in printed and "(lj units, dt = 0.005)" in printed
        assert os.path.getsize("breaks.png") > 0 and os.path.getsize("where.png") > 0
        df, csv = namespace["df"], namespace["csv"]
        assert len(df) == len(rec) == len(csv) > 0          # the CSV run is the same deterministic run
        assert sorted(df["type"].unique().tolist()) == [1, 2]
        assert (csv["step"].to_numpy() == rec["step"]).all() and (csv["time"].to_numpy() == rec["time"]).all()
    COMM.Barrier()
