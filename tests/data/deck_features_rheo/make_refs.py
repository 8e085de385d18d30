"""Write refs.npz: LAMMPS's atoms (id, type, x, y, z by ID) for each scene of cases.py.

Run with the LAMMPS 22 Jul 2025 update 4 wheel on 1 rank (LAMMPS's own IDs depend on the rank
count; pshell's must equal these at every rank count):

    LMP=/work/lmp/bin/lmp LD_LIBRARY_PATH=/work/lmp/lib python3 make_refs.py
"""

import os
import subprocess
import tempfile

import numpy as np

from cases import SCENES

HERE = os.path.dirname(os.path.abspath(__file__))


def lammps_atoms(deck):
    with tempfile.TemporaryDirectory() as tmp:
        with open(os.path.join(tmp, "in.scene"), "w") as fh:
            fh.write(deck + "mass * 1.0\nwrite_dump all custom atoms.dump id type x y z "
                            "modify format float %.17g sort id\n")
        subprocess.run([os.environ.get("LMP", "lmp"), "-in", "in.scene", "-log", "none", "-screen", "none"],
                       cwd=tmp, check=True)
        with open(os.path.join(tmp, "atoms.dump")) as fh:
            rows = fh.read().split("ITEM: ATOMS id type x y z")[1].split()
    table = np.array(rows, dtype=float).reshape(-1, 5)
    return table


if __name__ == "__main__":
    np.savez_compressed(os.path.join(HERE, "refs.npz"), **{name: lammps_atoms(deck) for name, deck in SCENES.items()})
