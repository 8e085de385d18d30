"""Make refs.npz: LAMMPS's numbers at every check point of cases.py.

Run from this directory with a python that has numpy and the reference LAMMPS (22 Jul 2025 update 4,
the ``lammps==2025.7.22.4.0`` wheel's ``lmp`` in a venv named by LMP_VENV):

    LMP_VENV=/work/lmp python make_refs.py

Each case runs on 1 rank.  At ``#CHECK tag COLS`` LAMMPS writes ``write_dump all custom ... id x y
z vx vy vz fx fy fz COLS`` with %.17g (stored sorted by atom ID as key name__tag__atoms, columns
without the ID); at ``#VALUE tag NAME`` it prints ``$(v_NAME:%.20g)`` (stored as a 1-element
array name__tag__NAME).
"""

import os
import re
import subprocess
import tempfile

import numpy as np

from cases import CASES, columns, deck, key, pieces

VENV = os.environ.get("LMP_VENV", "/work/lmp")


def run_case(name, workdir):
    lines, dumps, values = [], {}, []
    for commands, (kind, tag, extra) in pieces(deck(name, "lammps")):
        lines.append(commands)
        if kind == "CHECK":
            f = f"{tag}.txt"
            dumps[tag] = f
            lines.append(f"write_dump all custom {f} id {' '.join(columns(name) + extra)} "
                         f"modify format float %.17g\n")
        else:
            lines.append(f'print "VALUE {tag} {extra[0]} $(v_{extra[0]}:%.20g)"\n')
            values.append((tag, extra[0]))
    with open(os.path.join(workdir, "in.deck"), "w") as fh:
        fh.write("".join(lines))
    env = dict(os.environ, LD_LIBRARY_PATH=os.path.join(VENV, "lib"))
    out = subprocess.run([os.path.join(VENV, "bin", "lmp"), "-in", "in.deck", "-log", "none", "-echo", "none"],
                         cwd=workdir, env=env, capture_output=True, text=True, timeout=120)
    if out.returncode:
        raise RuntimeError(f"{name}: LAMMPS failed: {out.stdout[-2000:]}")
    out = out.stdout
    refs = {}
    for tag, f in dumps.items():
        a = np.atleast_2d(np.loadtxt(os.path.join(workdir, f), skiprows=9))
        refs[key(name, tag)] = a[np.argsort(a[:, 0])]
    for tag, var in values:
        m = re.search(rf"^VALUE {tag} {var} (\S+)$", out, re.M)
        refs[key(name, tag, var)] = np.array([float(m.group(1))])
    return refs


def main():
    refs = {}
    for name in CASES:
        with tempfile.TemporaryDirectory() as d:
            refs.update(run_case(name, d))
    np.savez_compressed("refs.npz", **refs)
    print(f"wrote {len(refs)} arrays to refs.npz")


if __name__ == "__main__":
    main()
