"""Decks whose atoms pshell must place exactly as LAMMPS does (positions by ID, types).

Each scene is the geometry part of a LAMMPS fluid example (examples/rheo: taylor-green, poiseuille,
dam-break, balloon) with ``atom_style atomic``, or a scene that exercises one more path (3d fcc
displacement in lattice units with periodic wrap, hex displacement in lattice units, unions and
intersections with ``side out`` and an ``open`` sub-region on a ``sq`` lattice).  Run by make_refs.py under LAMMPS and by
tests/test_deck_features_rheo.py under pshell; both must end with the same atoms.
"""

TAYLOR_GREEN = """
dimension 2
units lj
boundary p p p
region box block 0 40 0 40 -0.01 0.01
create_box 1 box
lattice sq 1.0
create_atoms 1 region box
displace_atoms all random 0.1 0.1 0 135414 units box
"""

POISEUILLE = """
dimension 2
units lj
boundary p p p
region box block 0 20 -10 10 -0.01 0.01
create_box 2 box
lattice sq 1.0
region inner block INF INF -7.5 7.5 INF INF units box
region walls block INF INF -7.5 7.5 INF INF units box side out
create_atoms 2 region walls
create_atoms 1 region inner
group fluid type 1
displace_atoms fluid random 0.1 0.1 0 135414 units box
"""

DAM_BREAK = """
dimension 2
units lj
boundary f s p
variable dx equal 3.0
region box block -1 150 -1 80 -0.1 0.1 units box
create_box 2 box
lattice hex 1
region fluid block $(xlo+v_dx+1.0) $(xlo+40.0) $(ylo+v_dx+1.0) $(yhi-20.0) EDGE EDGE units box
region walls1 block $(xlo+v_dx) $(xhi-v_dx) $(ylo+v_dx) $(yhi-v_dx) EDGE EDGE side out units box
region walls2 block EDGE EDGE EDGE $(yhi-v_dx) EDGE EDGE side in units box
region walls intersect 2 walls1 walls2
create_atoms 1 region fluid
create_atoms 2 region walls
"""

BALLOON = """
dimension 2
units lj
boundary m m p
region box block -40 40 0 80 -0.01 0.01 units box
create_box 2 box
region fluid sphere -10 40 0 30 units box side in
lattice hex 1.0
create_atoms 1 region fluid
region shell sphere -10 40 0 27 units box side out
group shell region shell
set group shell type 2
"""

FCC_LATTICE_UNITS = """
units lj
boundary p p p
lattice fcc 0.8442
region box block 0 4 0 4 0 4
create_box 1 box
create_atoms 1 box
displace_atoms all random 0.3 0.2 0.1 4821 units lattice
"""

HEX_LATTICE_UNITS = """
dimension 2
units lj
boundary p s p
lattice hex 0.7
region box block 0 6 0 4 -0.5 0.5
create_box 1 box
create_atoms 1 box
displace_atoms all random 0.2 0.15 0 99 units lattice
"""

UNION_SQ = """
dimension 2
units lj
boundary p p p
lattice sq 0.8
region box block 0 12 0 12 -0.5 0.5
create_box 4 box
region left sphere 5 6 0 3
region right block 6 10 2 9 INF INF
region rightopen block 6 10 2 9 INF INF open 1 open 3
region both union 2 left right
region neither union 2 left right side out
region lens intersect 2 left right
region notlens intersect 2 left right side out
region leftonly intersect 2 left rightopen
create_atoms 1 region both
create_atoms 2 region neither
group lens region lens
set group lens type 3
group leftonly region leftonly
group notlens region notlens
group leftnotlens intersect leftonly notlens
set group leftnotlens type 4
"""


def bounds_scene(boundary):
    """A hex box whose top lattice row lies on the upper y bound, and a block region whose faces
    pass through lattice points: which of them create_atoms keeps."""
    return f"""
dimension 2
units lj
boundary {boundary}
lattice hex 1.0
region box block 0 8 -0.5 5 -0.5 0.5
create_box 2 box
create_atoms 1 box
region faces block 1 4 1 3 INF INF
set region faces type 2
region inner block 5 7 0 3 INF INF
create_atoms 2 region inner
"""


SCENES = {"taylor-green": TAYLOR_GREEN, "poiseuille": POISEUILLE, "dam-break": DAM_BREAK, "balloon": BALLOON,
          "fcc-lattice-units": FCC_LATTICE_UNITS, "hex-lattice-units": HEX_LATTICE_UNITS, "union-sq": UNION_SQ,
          "bounds-f": bounds_scene("p f p"), "bounds-m": bounds_scene("p m p"), "bounds-s": bounds_scene("f s p")}


# Force fixes: LAMMPS's forces and positions after ``run 0`` (no pair style) and the fixes' global values.
FIXES_2D = """
dimension 2
units lj
boundary p m p
lattice hex 1.0
region box block 0 8 -0.5 5 -0.5 0.5
create_box 2 box
create_atoms 1 box
displace_atoms all random 0.3 0.3 0 777 units box
mass 1 1.5
region half block INF 4 INF INF INF INF
set region half type 2
mass 2 0.5
group two type 2
variable fx atom 0.01*x
variable fy equal 0.002*step+0.003
variable e atom -0.005*x*x
fix g all gravity 1e-3 vector 0.3 -1 0
fix s two gravity 2e-3 spherical 0 150
fix a two addforce v_fx v_fy 0.0 energy v_e
fix b all addforce 1e-4 -2e-4 0 region half
fix w all wall/harmonic ylo EDGE 2.0 1.0 1.3 yhi 5.0 2.0 1.0 1.1 units lattice
"""

FIXES_3D = """
units lj
boundary p p f
lattice fcc 0.8
region box block 0 2 0 2 -0.1 2.1
create_box 1 box
create_atoms 1 box
displace_atoms all random 0.1 0.1 0.1 31 units box
mass 1 2.0
fix g1 all gravity 0.5 spherical 30 60
fix g2 all gravity 0.25 chute 20
fix a all addforce 0.1 0.2 -0.3
fix w all wall/harmonic zlo -0.3 1.0 1.0 1.0 zhi EDGE 0.5 1.0 0.8 units box
"""

#: scene -> (deck, fix values read after run 0, as thermo keywords)
FIX_SCENES = {"fixes-2d": (FIXES_2D, ["f_g", "f_s", "f_a", "f_a[1]", "f_a[2]", "f_b", "f_b[1]", "f_b[2]",
                                      "f_w", "f_w[1]", "f_w[2]"]),
              "fixes-3d": (FIXES_3D, ["f_g1", "f_g2", "f_a", "f_a[1]", "f_a[3]", "f_w", "f_w[1]", "f_w[2]"]),
              # 10 velocity-Verlet steps: the fixes act in every step, the equal-style force grows with step
              "fixes-2d-run": (FIXES_2D + "fix n all nve\ntimestep 0.05\nrun 10\n",
                               ["f_g", "f_a", "f_a[1]", "f_a[2]", "f_b", "f_w", "f_w[1]", "f_w[2]"])}
