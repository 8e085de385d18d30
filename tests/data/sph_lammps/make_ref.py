"""Make sph_run0.json: LAMMPS 22Jul2025u4 `run 0` forces, drho, gradv, heatflow, rho/sum and pair virial on
small disordered 2D clouds, for tests/test_sph_pair_rheo.py.

    LD_LIBRARY_PATH=/work/lmp/lib python3 make_ref.py /work/lmp/bin/lmp

Each case writes a deck (kept in a temporary directory), runs it on 1 rank and reads the dump
(`%.17g`).  Inputs (positions, velocities, rho, energies) are stored in the JSON too, so the test
does not depend on this generator's random numbers.
"""
import json, os, subprocess, sys, tempfile
import numpy as np

LMP = sys.argv[1] if len(sys.argv) > 1 else "lmp"
OUT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "sph_run0.json")


def cloud(seed, jitter):
    rng = np.random.default_rng(seed)
    X = np.array([[a * 0.9 + rng.uniform(-jitter, jitter), b * 0.9 + rng.uniform(-jitter, jitter)]
                  for a in range(4) for b in range(4)])
    n = len(X)
    return X, rng.uniform(-0.05, 0.05, (n, 2)), rng.uniform(0.9, 1.1, n), rng.uniform(2.0, 4.0, n)


def run(name, X, V, rho, E, pairargs, fixargs, thermal, ntypes=1, types=None, masses=(1.0,), extra=()):
    d = tempfile.mkdtemp(prefix="sph_ref_")
    n = len(X)
    types = types if types is not None else [1] * n
    lines = ["units lj", "dimension 2", "atom_style %s" % ("rheo/thermal" if thermal else "rheo"),
             "boundary f f p", "comm_modify vel yes", "newton off",
             "region box block -20 20 -20 20 -0.5 0.5", "create_box %d box" % ntypes]
    lines += ["create_atoms %d single %.17g %.17g 0.0 units box" % (types[k], X[k, 0], X[k, 1]) for k in range(n)]
    lines += ["mass %d %.17g" % (t + 1, m) for t, m in enumerate(masses)]
    for k in range(n):
        s = "set atom %d rheo/rho %.17g vx %.17g vy %.17g" % (k + 1, rho[k], V[k, 0], V[k, 1])
        if thermal:
            s += " sph/e %.17g" % E[k]
        lines.append(s)
    lines += ["pair_style rheo 3.0 " + pairargs, "pair_coeff * *", "fix 1 all rheo 3.0 " + fixargs,
              "fix 2 all rheo/viscosity * constant 0.1", "fix 3 all rheo/pressure * linear"] + list(extra)
    props = "rho drho pressure grad/v/xx grad/v/xy grad/v/yx grad/v/yy" + (" heatflow temperature" if thermal else "")
    lines += ["compute pa all rheo/property/atom " + props, "compute vir all pressure NULL virial",
              "thermo_style custom step c_vir[1] c_vir[2] c_vir[4]", "thermo_modify format float %.17g",
              "dump d all custom 1 %s/d.dump id fx fy c_pa[*]" % d, "dump_modify d format float %.17g sort id",
              "dump o all custom 1 %s/o.dump id" % d, "run 0"]
    open(d + "/in", "w").write("\n".join(lines) + "\n")
    out = subprocess.run([LMP, "-nocite", "-log", d + "/log", "-screen", "none", "-in", d + "/in"],
                         capture_output=True, text=True)
    if out.returncode:
        raise SystemExit(name + ": " + out.stdout[-2000:] + out.stderr[-2000:])
    rows = open(d + "/d.dump").read().split("ITEM: ATOMS")[-1].strip().splitlines()[1:]
    A = np.array([[float(t) for t in r.split()[1:]] for r in rows])
    order = [int(r.split()[0]) for r in open(d + "/o.dump").read().split("ITEM: ATOMS")[-1].strip().splitlines()[1:]]
    log = open(d + "/log").read().splitlines()
    k = [i for i, l in enumerate(log) if l.split()[:1] == ["Step"]][0]
    vir = [float(t) for t in log[k + 1].split()[1:4]]
    cols = ["fx", "fy"] + props.split()
    res = {c: A[:, i].tolist() for i, c in enumerate(cols)}
    res.update(local_order=order, x=X.tolist(), v=V.tolist(), rho_in=rho.tolist(), e=E.tolist(), type=list(types),
               masses=list(masses), pair=pairargs, fix=fixargs, thermal=thermal,
               pvirial_xx_yy_xy=vir, box_area=1600.0, deck=lines[:8] + ["..."] + lines[-12:])
    return res


X, V, rho, E = cloud(5, 0.2)
cases = {
    "quintic_av_rd": run("q", X, V, rho, E, "artificial/visc 0.7 rho/damp 0.3", "quintic 0", False),
    "quintic_harmonic": run("qh", X, V, rho, E, "artificial/visc 0.7 rho/damp 0.3 harmonic/means", "quintic 0", False),
    "rk1_av_rd": run("rk1", X, V, rho, E, "artificial/visc 0.7 rho/damp 0.3", "RK1 8", False),
    "rk2_av_rd": run("rk2", X, V, rho, E, "artificial/visc 0.7 rho/damp 0.3", "RK2 8", False),
    "wendland": run("w", X, V, rho, E, "artificial/visc 0.7 rho/damp 0.3", "wendland/c4 0", False),
    "rho_sum": run("rs", X, V, rho, E, "", "quintic 0 rho/sum", False),
    "thermal_2types": run("th", X, V, rho, E, "artificial/visc 0.05", "quintic 0 thermal", True, ntypes=2,
                          types=[1 + (k % 3 == 0) for k in range(16)], masses=(1.0, 2.0),
                          extra=["fix 4 all rheo/thermal conductivity 1 constant 0.3 conductivity 2 constant 0.7 "
                                 "specific/heat 1 constant 1.0 specific/heat 2 constant 1.5"]),
}
json.dump(cases, open(OUT, "w"), indent=0)
print("wrote", OUT)
