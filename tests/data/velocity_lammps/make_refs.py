"""Make refs.npz: LAMMPS's velocities for every (scene, seed, case) of cases.py, by atom ID.

Run from this directory with a python that has numpy, and the reference LAMMPS (22 Jul 2025 update 4,
``pip install lammps==2025.7.22.4.0 mpich`` in a venv outside the checkout) named by LMP_VENV:

    LMP_VENV=/work/lmp python make_refs.py

Each scene runs on 1 rank; after each case ``write_dump ... id vx vy vz`` with %.17g is read back.
refs.npz holds one (N, 3) float64 array [vx, vy, vz] per key scene_seed_case, row k for atom ID k+1
(every scene has the IDs 1..N).
"""

import os
import subprocess
import tempfile

import numpy as np

from cases import GROUPS, SCENES, SEEDS, case_commands, cases_of, key

VENV = os.environ.get("LMP_VENV", "/work/lmp")


def run_scene(scene, seed, workdir):
    deck = [SCENES[scene], GROUPS]
    files = {}
    for case in cases_of(scene):
        name = f"{case}.txt"
        files[case] = os.path.join(workdir, name)
        deck.append(case_commands(case, seed))
        deck.append(f"write_dump all custom {name} id vx vy vz modify format float %.17g\n")
    path = os.path.join(workdir, "in.deck")
    with open(path, "w") as fh:
        fh.write("".join(deck))
    env = dict(os.environ, LD_LIBRARY_PATH=os.path.join(VENV, "lib"))
    subprocess.run([os.path.join(VENV, "bin", "lmp"), "-in", "in.deck", "-log", "none", "-echo", "none"],
                   cwd=workdir, env=env, check=True, stdout=subprocess.DEVNULL, timeout=120)
    out = {}
    for case, f in files.items():
        a = np.loadtxt(f, skiprows=9)
        a = a[np.argsort(a[:, 0])]
        assert np.array_equal(a[:, 0], np.arange(1, len(a) + 1)), f"{scene}: IDs are not 1..N"
        out[key(scene, seed, case)] = a[:, 1:]
    return out


def main():
    refs = {}
    for scene in SCENES:
        for seed in SEEDS:
            with tempfile.TemporaryDirectory() as d:
                refs.update(run_scene(scene, seed, d))
    np.savez_compressed("refs.npz", **refs)
    print(f"wrote {len(refs)} arrays to refs.npz")


if __name__ == "__main__":
    main()
