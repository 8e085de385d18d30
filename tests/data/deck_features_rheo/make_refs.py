"""Write refs.npz: LAMMPS's atoms (id, type, x, y, z by ID) for each scene of cases.py, and for each
force-fix scene the forces and positions (id, fx, fy, fz, x, y, z) after ``run 0`` and the fixes' global values.

Run with the LAMMPS 22 Jul 2025 update 4 wheel on 1 rank (LAMMPS's own IDs depend on the rank
count; pshell's must equal these at every rank count):

    LMP=/work/lmp/bin/lmp LD_LIBRARY_PATH=/work/lmp/lib python3 make_refs.py
"""

import os
import subprocess
import tempfile

import numpy as np

from cases import FIX_SCENES, SCENES

HERE = os.path.dirname(os.path.abspath(__file__))


def run_lammps(deck, columns, thermo=None):
    """(atoms table sorted by ID with ``columns``, thermo values after run 0 or None)."""
    tail = "mass * 1.0\n" if thermo is None else (f"thermo_style custom step {' '.join(thermo)}\n"
                                                  "thermo_modify format float %.17g\nrun 0\n")
    tail += f"write_dump all custom atoms.dump {columns} modify format float %.17g sort id\n"
    with tempfile.TemporaryDirectory() as tmp:
        with open(os.path.join(tmp, "in.scene"), "w") as fh:
            fh.write(deck + tail)
        subprocess.run([os.environ.get("LMP", "lmp"), "-in", "in.scene", "-log", "log.lammps", "-screen", "none"],
                       cwd=tmp, check=True)
        with open(os.path.join(tmp, "atoms.dump")) as fh:
            rows = fh.read().split(f"ITEM: ATOMS {columns}")[1].split()
        values = None
        if thermo is not None:
            with open(os.path.join(tmp, "log.lammps")) as fh:
                lines = fh.read().splitlines()
            head = [k for k, line in enumerate(lines) if line.split()[:1] == ["Step"]][-1]   # the run 0
            values = np.array(lines[head + 1].split()[1:], dtype=float)
    return np.array(rows, dtype=float).reshape(-1, len(columns.split())), values


if __name__ == "__main__":
    refs = {name: run_lammps(deck, "id type x y z")[0] for name, deck in SCENES.items()}
    for name, (deck, thermo) in FIX_SCENES.items():
        refs[name], refs[name + "/values"] = run_lammps(deck, "id fx fy fz x y z", thermo)
    np.savez_compressed(os.path.join(HERE, "refs.npz"), **refs)
