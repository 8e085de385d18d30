"""The scenes and ``velocity create`` commands compared with LAMMPS (shared by make_refs.py, which
runs LAMMPS, and tests/test_velocity_lammps.py, which runs pshell).  Plain Python, no imports."""

# Each scene makes a lattice, a group ``low`` (the lower half in y) and a temperature compute of it.
SCENES = {
    # 500 atoms, 3d, one mass
    "fcc": """units lj
atom_style atomic
lattice fcc 0.8442
region box block 0 5 0 5 0 5
create_box 1 box
create_atoms 1 box
mass 1 1.0
region low block INF INF INF 2.5 INF INF
""",
    # 24 atoms, 3d, two masses
    "sc": """units lj
atom_style atomic
lattice sc 1.0
region box block 0 4 0 3 0 2
create_box 2 box
create_atoms 1 box
region left block INF 1.9 INF INF INF INF
set region left type 2
mass 1 1.0
mass 2 3.0
region low block INF INF INF 1.4 INF INF
""",
    # 30 atoms, 2d
    "sq2d": """units lj
dimension 2
atom_style atomic
lattice sq 1.0
region box block 0 6 0 5 -0.5 0.5
create_box 1 box
create_atoms 1 box
mass 1 2.0
region low block INF INF INF 2.4 INF INF
""",
    # 6 atoms on a line: a singular inertia tensor (rot yes takes LAMMPS's principal-axes branch)
    "line": """units lj
atom_style atomic
lattice sc 1.0
region box block 0 6 0 1 0 1
create_box 1 box
create_atoms 1 box
mass 1 1.0
region low block INF 2.5 INF INF INF INF
""",
}
GROUPS = """group low region low
compute tlow low temp
"""
SEEDS = (87287, 4928459)

# case -> the commands after ``velocity all set 0 0 0 units box`` (T = 1.44); ``{seed}`` filled in
CASES = {
    "all_uniform": "velocity all create 1.44 {seed}",
    "all_gaussian_nomom": "velocity all create 1.44 {seed} dist gaussian mom no",
    "all_gaussian_rot": "velocity all create 1.44 {seed} loop all dist gaussian rot yes",
    "local_uniform": "velocity all create 1.44 {seed} loop local",
    "local_gaussian_rot": "velocity all create 1.44 {seed} loop local dist gaussian rot yes",
    "geom_uniform": "velocity all create 1.44 {seed} loop geom",
    "geom_gaussian_nomom": "velocity all create 1.44 {seed} loop geom dist gaussian mom no",
    "geom_uniform_rot": "velocity all create 1.44 {seed} loop geom rot yes",
    "sum": "velocity all set 0.1 -0.2 0.0 units box\nvelocity all create 1.44 {seed} loop geom sum yes",
    "temp": "velocity all create 1.44 {seed} temp tlow",
    "group_all": "velocity low create 1.44 {seed} loop all",
    "group_geom_gaussian_rot": "velocity low create 1.44 {seed} loop geom dist gaussian rot yes",
}
# the 500-atom scene is checked on fewer cases to keep the stored references small
FCC_CASES = ("all_uniform", "all_gaussian_nomom", "local_uniform", "geom_uniform", "geom_gaussian_nomom")
LINE_CASES = ("all_gaussian_rot", "local_gaussian_rot", "geom_uniform_rot", "group_geom_gaussian_rot")


def cases_of(scene):
    return {"fcc": FCC_CASES, "line": LINE_CASES}.get(scene, tuple(CASES))


def case_commands(case, seed):
    return "velocity all set 0 0 0 units box\n" + CASES[case].format(seed=seed) + "\n"


def key(scene, seed, case):
    return f"{scene}_{seed}_{case}"
