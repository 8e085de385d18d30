"""The Python blocks of docs/outputs.md run as written on the outputs of small runs of both examples
(tear.gsd, sheet.gsd), each in a Python that has the modules the block imports: this one, or
PSHELL_VIEWER_PYTHON (a Python with ovito and freud, not installed in pshell's venv)."""

import os
import re
import subprocess
import sys

import pytest

from conftest import serial_only
from lammps_refs import run_deck

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DOC = os.path.join(ROOT, "docs", "outputs.md")
TEAR = os.path.join(ROOT, "examples", "oxidize_tear_3d", "in.oxidize_tear")
SHEET = os.path.join(ROOT, "examples", "sheet_tear_2d", "in.sheet_tear")
BLOCKS = re.findall(r"^```python\n(.*?)^```$", open(DOC).read(), flags=re.S | re.M)
VIEWERS = os.environ.get("PSHELL_VIEWER_PYTHON")


def _python_for(code):
    """A Python that imports every top-level module ``code`` imports, or None."""
    modules = set(re.findall(r"^(?:import|from) (\w+)", code, flags=re.M))
    probe = "; ".join(f"import {m}" for m in sorted(modules))
    for python in (sys.executable, VIEWERS):
        if python and subprocess.run([python, "-c", probe], capture_output=True, timeout=120).returncode == 0:
            return python
    return None


@pytest.fixture(scope="module")
def outputs(tmp_path_factory):
    here = os.getcwd()
    d = tmp_path_factory.mktemp("outputs")
    os.chdir(d)
    try:
        run_deck(TEAR, dict(nx=10, ny=5, nz=5, tform=0.25, nform=60, npull=400, vpull=0.5))
        run_deck(SHEET, dict(nx=20, ny=8, nsteps=300, ndump=100))
    finally:
        os.chdir(here)
    return d


def test_doc_has_the_blocks():
    assert len(BLOCKS) == 4


@serial_only()
@pytest.mark.parametrize("k", range(len(BLOCKS)))
def test_doc_block_runs(outputs, k):
    code = BLOCKS[k]
    python = _python_for(code)
    if python is None:
        pytest.skip("no Python here has the modules this block imports (set PSHELL_VIEWER_PYTHON)")
    env = dict(os.environ, PYTHONPATH=ROOT)
    out = subprocess.run([python, "-c", code], cwd=outputs, capture_output=True, text=True, timeout=300, env=env)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip()                     # every block prints what it read
