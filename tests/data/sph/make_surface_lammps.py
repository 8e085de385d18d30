"""Make surface_lammps.txt: LAMMPS 22Jul2025u4 run 0 of a 2D disordered cloud with
``surface/detection divergence 1.6 8`` and ``shift`` (positions as in the black-box surf_check.py,
seed 11, plus two splash atoms).  Usage: LMP_BIN=/work/lmp/bin/lmp LMP_LIB=/work/lmp/lib python3
make_surface_lammps.py (writes next to this file).  Columns: x y vx vy rho, then LAMMPS's
coordination surface surface/r surface/divr surface/n/x surface/n/y shift/v/x shift/v/y status."""
import os
import subprocess
import tempfile

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
rng = np.random.default_rng(11)
X = [[a + rng.uniform(-0.1, 0.1), b + rng.uniform(-0.1, 0.1)] for a in range(9) for b in range(7)]
X += [[12.0, 3.0], [12.6, 3.2]]
X = np.array(X)
n = len(X)
V = rng.uniform(-0.05, 0.05, (n, 2))
rho = rng.uniform(0.95, 1.05, n)
lines = ["units lj", "dimension 2", "atom_style rheo", "boundary f f p", "comm_modify vel yes", "newton off",
         "region box block -20 20 -20 20 -0.5 0.5", "create_box 1 box"]
lines += ["create_atoms 1 single %.17g %.17g 0.0 units box" % (x[0], x[1]) for x in X] + ["mass * 1.0"]
lines += ["set atom %d rheo/rho %.17g vx %.17g vy %.17g" % (k + 1, rho[k], V[k][0], V[k][1]) for k in range(n)]
lines += ["pair_style rheo 3.0", "pair_coeff * *",
          "fix 1 all rheo 3.0 quintic 0 shift surface/detection divergence 1.6 8",
          "fix 2 all rheo/viscosity * constant 0.1", "fix 3 all rheo/pressure * linear",
          "compute c all rheo/property/atom coordination surface surface/r surface/divr surface/n/x surface/n/y "
          "shift/v/x shift/v/y status",
          "dump d all custom 1 surf.dump id c_c[*]", "dump_modify d format float %.17g sort id", "run 0"]
work = tempfile.mkdtemp(prefix="sph_surf_")
open(os.path.join(work, "surf.in"), "w").write("\n".join(lines) + "\n")
env = dict(os.environ, LD_LIBRARY_PATH=os.environ.get("LMP_LIB", ""))
subprocess.run([os.environ.get("LMP_BIN", "lmp"), "-nocite", "-log", "none", "-screen", "none", "-in", "surf.in"],
               env=env, cwd=work, check=True)
txt = open(os.path.join(work, "surf.dump")).read().split("ITEM: ATOMS")[-1].strip().splitlines()[1:]
L = np.array([[float(t) for t in line.split()[1:]] for line in txt])
out = np.column_stack([X, V, rho, L])
np.savetxt(os.path.join(HERE, "surface_lammps.txt"), out, fmt="%.17g",
           header="made by make_surface_lammps.py (LAMMPS 22Jul2025u4); columns: x y vx vy rho coordination "
                  "surface surface/r surface/divr surface/n/x surface/n/y shift/v/x shift/v/y status")
