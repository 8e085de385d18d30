"""Decks compared with LAMMPS 22 Jul 2025 update 4 for velocity set, compute nbond/atom, fix
wall/region, group dynamic and equal-style variables in fixes (shared by make_refs.py, which runs
LAMMPS, and tests/test_deck_extras_lammps.py, which runs pshell).  Plain Python, no imports.

A deck's line ``#CHECK tag [COLUMNS]`` marks a check point: LAMMPS writes the per-atom columns
``id x y z vx vy vz fx fy fz`` (without the forces in BEFORE_RUN cases) and the COLUMNS (c_ID
references) of every atom there; a line
``#VALUE tag NAME`` records the equal-style variable NAME.  pshell runs the deck in pieces between
the markers and compares at each one.
"""

BASE_COLUMNS = ("x", "y", "z", "vx", "vy", "vz", "fx", "fy", "fz")
#: cases checked before any run, where LAMMPS's forces are not defined yet: no force columns
BEFORE_RUN = ("velocity", "taylor_green")


def columns(name):
    """The per-atom columns compared at every check point of case ``name`` (after the ID)."""
    return BASE_COLUMNS[:6] if name in BEFORE_RUN else BASE_COLUMNS

VELOCITY = """units lj
dimension 2
boundary p p p
lattice sq 0.8
region box block 0 6 0 5 -0.5 0.5
create_box 1 box
create_atoms 1 box
mass 1 1.0
displace_atoms all random 0.1 0.1 0 135414 units box
group half id 1:15
variable ux atom -0.05*sin(2*PI*y/ly)*cos(2*PI*x/lx)
variable uy atom 0.05*sin(2*PI*x/lx)*cos(2*PI*y/ly)
variable e equal 0.3*lx
velocity all set v_ux v_uy 0.0 units box
#CHECK atom_vars
velocity half set v_uy NULL NULL units lattice sum yes
#CHECK atom_sum_lattice
velocity all set v_e 0.25 NULL units lattice
#CHECK equal_lattice
velocity half set NULL v_e NULL sum yes units box
#CHECK equal_sum_box
velocity all set 0.1 NULL 0.0 sum yes
#CHECK constant_sum
"""

# bonds of two types between a square lattice's neighbours; LAMMPS uses bond_style zero, pshell
# rheo/shell (the counts are topology only); newton_bond on (LAMMPS's default) and off agree
NBOND = """units lj
atom_style bond
dimension 2
boundary p p p
lattice sq 1.0
region box block 0 5 0 4 -0.5 0.5
create_box 2 box bond/types 2 extra/bond/per/atom 10 extra/special/per/atom 20
create_atoms 1 box
mass * 1.0
region left block 0 2.5 INF INF INF INF units box
group left region left
set group left type 2
group t1 type 1
group t2 type 2
pair_style zero 2.0
pair_coeff * *
BOND_STYLE
create_bonds many t1 all 1 0.9 1.1
create_bonds many t2 t2 2 1.3 1.5
compute a all nbond/atom
compute b all nbond/atom bond/type 1
compute c t2 nbond/atom bond/type 2
compute d all nbond/atom bond/type 7
run 0
#CHECK counts c_a c_b c_c c_d
"""
NBOND_BONDS = {"lammps": "bond_style zero\nbond_coeff *",
               "pshell": "bond_style rheo/shell t/form 1.0\nbond_coeff * 1.0 0.15 0.0"}

# like ice-cubes: a 2d block with its top face (4, yhi) open; atoms near one or two walls, near the
# open face (no contact), and outside the block beside a wall and above the open face (contact with
# the nearest point of a closed face: RegBlock::find_closest_point)
WALL_OPEN = """units lj
dimension 2
atom_style atomic
boundary m m p
region box block -5 5 -1 10 -0.01 0.01 units box
create_box 1 box
create_atoms 1 single -3.5 5.0 0.0 units box
create_atoms 1 single 3.7 0.2 0.0 units box
create_atoms 1 single 0.0 7.6 0.0 units box
create_atoms 1 single -4.3 5.0 0.0 units box
create_atoms 1 single -4.2 8.5 0.0 units box
create_atoms 1 single 3.5 0.6 0.0 units box
create_atoms 1 single 1.0 4.0 0.0 units box
mass 1 1.0
pair_style zero 1.0
pair_coeff * *
region wall block -4 4 0 8 -5 5 side in open 4 units box
velocity all set -0.3 -0.2 0.0 units box
fix 1 all nve
fix w all wall/region wall harmonic 1.5 1.0 1.0
fix 2 all enforce2d
variable ew equal f_w
variable fwx equal f_w[1]
variable fwy equal f_w[2]
timestep 0.05
run 0
#CHECK setup
#VALUE setup ew
run 1
#CHECK step1
#VALUE step1 ew
#VALUE step1 fwx
run 4
#CHECK step5
#VALUE step5 ew
#VALUE step5 fwy
"""

# 3d: the inside of a block with INF z bounds (LAMMPS's 1e20), an atom near a corner (two contacts)
# and one near three faces; then the outside of a block (side out), atoms near a face, an edge and
# a corner (the clamped nearest point)
WALL_3D = """units lj
atom_style atomic
boundary f f f
region box block -6 6 -6 6 -6 6 units box
create_box 1 box
create_atoms 1 single 1.6 1.7 0.0 units box
create_atoms 1 single -1.5 0.0 0.0 units box
create_atoms 1 single 0.0 0.0 0.0 units box
create_atoms 1 single 4.5 4.6 4.7 units box
create_atoms 1 single 3.2 -5.0 0.1 units box
create_atoms 1 single -4.5 0.3 4.4 units box
mass 1 1.0
pair_style zero 1.0
pair_coeff * *
region inner block -2 2 -2 2 INF INF units box
region outer block -4 4 -4 4 -4 4 side out units box
group in id 1:3
group out id 4:6
velocity all set 0.2 0.1 -0.1 units box
fix 1 all nve
fix wi in wall/region inner harmonic 1.0 1.0 0.8
fix wo out wall/region outer harmonic 2.0 1.0 1.2
variable ei equal f_wi
variable eo equal f_wo
timestep 0.05
run 0
#CHECK setup
#VALUE setup ei
#VALUE setup eo
run 3
#CHECK step3
#VALUE step3 ei
#VALUE step3 eo
"""

# two dynamic groups (a variable with comparisons, && and ||; a region and a variable) that change as
# the atoms move, each pushed by an addforce, so the positions record when each group was updated;
# then a second run (its set-up re-assigns the groups between updates), a static copy and a dynamic
# group redefined
GROUP_DYNAMIC = """units lj
dimension 2
atom_style atomic
boundary p p p
lattice sq 1.0
region box block 0 6 0 5 -0.5 0.5
create_box 2 box
create_atoms 1 box
mass * 1.0
displace_atoms all random 0.3 0.3 0 4711 units box
set atom 7*9 type 2
velocity all set 0.3 0.2 0.0 units box
pair_style zero 1.0
pair_coeff * *
region r block 0 2.5 INF INF INF INF units box
variable sel atom "x>3.0 && y<2 || type==2"
group g dynamic all var sel every 3
group h dynamic all region r var sel every 2
variable ng equal count(g)
variable nh equal count(h)
#VALUE defined ng
fix 1 all nve
fix 2 g addforce 0.1 0.0 0.0
fix 3 h addforce 0.0 -0.05 0.0
fix 4 all enforce2d
timestep 0.5
run 7
#CHECK run7
#VALUE run7 ng
#VALUE run7 nh
run 2
#CHECK run9
#VALUE run9 ng
group h dynamic all var sel every 5
group g static
run 4
#CHECK run13
#VALUE run13 ng
#VALUE run13 nh
"""

# an atom crossing the periodic boundary: LAMMPS assigns the group from the wrapped position on a
# rebuild step (in the group at step 3, x = 6.05; out at step 4, x = 6.15 wrapped to 0.15 by the
# rebuild); the addforce in y while it is in the group records when that was
GROUP_WRAP = """units lj
dimension 2
atom_style atomic
boundary p p p
region box block 0 6 0 5 -0.5 0.5 units box
create_box 1 box
create_atoms 1 single 5.75 1.0 0.0 units box
create_atoms 1 single 3.0 3.0 0.0 units box
mass * 1.0
velocity all set 0.2 0.0 0.0 units box
pair_style zero 1.0
pair_coeff * *
variable s atom "x>6.0"
group h dynamic all var s every 1
fix 1 all nve
fix 2 h addforce 0.0 0.1 0.0
fix 3 all enforce2d
timestep 0.5
run 7
#CHECK run7
"""

# equal-style variables in fix gravity (magnitude and direction) and fix wall/harmonic (position,
# scaled by the lattice spacing under the default units lattice, and epsilon), changing every step
FIX_VARIABLES = """units lj
dimension 2
atom_style atomic
boundary p f p
lattice sq 0.8
region box block 0 4 -1 4 -0.5 0.5
region inner block 0 4 0.5 3.5 -0.5 0.5
create_box 1 box
create_atoms 1 region inner
mass * 1.5
pair_style zero 1.0
pair_coeff * *
variable mag equal 0.01*(1+step)
variable gx equal 0.5*sin(step)
variable gy equal -1
variable wy equal 0.2+0.01*step
variable eps equal 1.0+0.1*step
fix 1 all nve
fix g all gravity v_mag vector v_gx v_gy 0
fix w all wall/harmonic ylo v_wy v_eps 1.0 1.0 yhi EDGE 1.0 1.0 1.2
fix 3 all enforce2d
variable eg equal f_g
variable ew equal f_w
variable ew1 equal f_w[1]
timestep 0.1
run 0
#CHECK setup
#VALUE setup eg
#VALUE setup ew
run 3
#CHECK step3
#VALUE step3 eg
#VALUE step3 ew
#VALUE step3 ew1
"""

# fix setforce with an atom-style variable, NULL, a number and the region keyword, after an addforce;
# f_ID[1..3] (the force before the reset)
SETFORCE = """units lj
atom_style atomic
region box block 0 10 0 10 0 10
create_box 1 box
create_atoms 1 single 1 1 1
create_atoms 1 single 5 5 5
create_atoms 1 single 8 8 8
mass 1 1.0
pair_style zero 1.0
pair_coeff * *
region half block 0 6 INF INF INF INF
variable fx atom 0.1*x
fix a all addforce 1.0 2.0 3.0
fix s all setforce v_fx NULL 0.5 region half
variable s1 equal f_s[1]
variable s3 equal f_s[3]
run 0
#CHECK setup
#VALUE setup s1
#VALUE setup s3
"""

# a sphere's inside (an atom near the surface, one at the centre: no contact) and outside
WALL_SPHERE = """units lj
atom_style atomic
boundary f f f
region box block -8 8 -8 8 -8 8 units box
create_box 1 box
create_atoms 1 single 0.0 0.0 0.0 units box
create_atoms 1 single 2.1 1.3 -0.4 units box
create_atoms 1 single -0.3 -2.6 1.0 units box
create_atoms 1 single 4.3 0.2 0.1 units box
create_atoms 1 single -3.1 -3.0 0.5 units box
mass 1 1.0
pair_style zero 1.0
pair_coeff * *
lattice sc 0.9
region ball sphere 0 0 0 3 units box
region shell sphere 0.1 0 0 3.6 side out
group in id 1:3
group out id 4:5
velocity all set 0.2 -0.1 0.3 units box
fix 1 all nve
fix wi in wall/region ball harmonic 1.0 1.0 1.0
fix wo out wall/region shell harmonic 2.0 1.0 1.5
variable ei equal f_wi
variable eo equal f_wo
timestep 0.05
run 0
#CHECK setup
#VALUE setup ei
#VALUE setup eo
run 3
#CHECK step3
#VALUE step3 ei
#VALUE step3 eo
"""

# the Lennard-Jones wall laws (sigma 1.1, so the powers of sigma matter) on a block, three groups
WALL_LJ = """units lj
atom_style atomic
boundary f f f
region box block -5 5 -5 5 -5 5 units box
create_box 1 box
create_atoms 1 single 3.3 0.1 0.0 units box
create_atoms 1 single -2.77 3.41 0.0 units box
create_atoms 1 single 2.9 -3.2 3.05 units box
create_atoms 1 single -3.1 -0.2 0.4 units box
create_atoms 1 single 0.3 3.0 -3.2 units box
create_atoms 1 single 1.2 -2.6 0.0 units box
mass 1 1.0
pair_style zero 1.0
pair_coeff * *
region b block -4 4 -4 4 -4.5 4.5 units box
group g1 id 1 2
group g2 id 3 4
group g3 id 5 6
velocity all set 0.05 -0.02 0.01 units box
fix 1 all nve
fix w1 g1 wall/region b lj93 1.3 1.1 2.5
fix w2 g2 wall/region b lj126 0.7 1.1 2.0
fix w3 g3 wall/region b lj1043 0.9 1.1 2.2
variable e1 equal f_w1
variable e2 equal f_w2
variable e3 equal f_w3
timestep 0.002
run 0
#CHECK setup
#VALUE setup e1
#VALUE setup e2
#VALUE setup e3
run 3
#CHECK step3
#VALUE step3 e1
#VALUE step3 e2
#VALUE step3 e3
"""

# the ice-cube deck's wall, gravity and enforce2d on its fluid block (pair zero, no RHEO): the
# official lines ``region wall block EDGE EDGE EDGE EDGE -5 5 side in open 4 units box`` and
# ``fix wall/region wall harmonic 1.0 1.0 1.0``; the bottom row and the side columns start at the
# cutoff, sink into it and are pushed back
ICE_WALL = """dimension 2
units lj
atom_style atomic
boundary m m p
comm_modify vel yes
newton off
region box block -25 25 0 100 -0.01 0.01 units box
create_box 1 box
region fluid block $(xlo+1) $(xhi-1) $(ylo+1) $(ylo+30) EDGE EDGE units box
lattice sq 1.0
create_atoms 1 region fluid
mass * 1.0
timestep 0.1
pair_style zero 3.0
pair_coeff * *
region wall block EDGE EDGE EDGE EDGE -5 5 side in open 4 units box
velocity all set 0.001 -0.002 0.0 units box
fix 1 all nve
fix 5 all wall/region wall harmonic 1.0 1.0 1.0
fix 6 all gravity 2e-4 vector 0 -1 0
fix 8 all enforce2d
variable ew equal f_5
run 20
#CHECK run20
#VALUE run20 ew
run 80
#CHECK run100
"""

# the Taylor-Green deck's set-up and its velocity line, unchanged but for atom_style atomic (no RHEO)
TAYLOR_GREEN = """dimension 2
units lj
atom_style atomic
boundary p p p
comm_modify vel yes
newton off
variable n equal 1.0
variable cut equal 3.0
region box block 0 40 0 40 -0.01 0.01
create_box 1 box
lattice sq ${n}
create_atoms 1 region box
displace_atoms all random 0.1 0.1 0 135414 units box
variable rho0 equal 1.0
variable mp equal ${rho0}/${n}
variable cs equal 1.0
mass * ${mp}
variable u0 equal 0.05
variable uy atom  ${u0}*sin(2*PI*x/lx)*cos(2*PI*y/ly)
variable ux atom -${u0}*sin(2*PI*y/ly)*cos(2*PI*x/ly)
velocity all set v_ux v_uy 0.0 units box
#CHECK velocity
"""

CASES = {"taylor_green": TAYLOR_GREEN, "ice_wall": ICE_WALL, "wall_lj": WALL_LJ, "wall_sphere": WALL_SPHERE, "setforce": SETFORCE, "fix_variables": FIX_VARIABLES,
         "velocity": VELOCITY, "nbond": NBOND, "wall_open": WALL_OPEN, "wall_3d": WALL_3D,
         "group_dynamic": GROUP_DYNAMIC, "group_wrap": GROUP_WRAP}


def deck(name, code):
    """The deck of case ``name`` for ``code`` ('lammps' or 'pshell')."""
    text = CASES[name]
    if name == "nbond":
        text = text.replace("BOND_STYLE", NBOND_BONDS[code])
    return text


def pieces(text):
    """[(commands before the marker, ('CHECK', tag, columns) or ('VALUE', tag, name))] in order."""
    out, cur = [], []
    for line in text.splitlines():
        if line.startswith("#CHECK ") or line.startswith("#VALUE "):
            words = line[1:].split()
            out.append(("\n".join(cur) + "\n", (words[0], words[1], tuple(words[2:]))))
            cur = []
        else:
            cur.append(line)
    return out


def key(name, tag, what="atoms"):
    return f"{name}__{tag}__{what}"
