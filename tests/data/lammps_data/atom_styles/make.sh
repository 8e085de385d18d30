#!/bin/bash
# Regenerates the data.* files here with the LAMMPS binary (22 Jul 2025 update 4):
#   LMP="env LD_LIBRARY_PATH=/work/lmp/lib /work/lmp/bin/lmp" ./make.sh
# data.<style>: 4 atoms of a 2x2x1 sc lattice (type 2 for atom 4), velocities (0.5, -0.25, 0.125), displaced by
# (0.1, 0.2, 0.3), atom 3 with image flags (1, -1, 0); rheo styles: atom 1 rheo/status 1, atom 2 rheo/rho 2.5;
# thermal styles: atom 2 sph/e 3.25, atom 3 sph/e -0.125; bond styles: one bond 1-2.
# data.rheo_surface(_set): in.rheo_surface (surface detection sets status 16 = SURFACE) before and after
# `set ... rheo/status`, which overwrites the whole status word.
LMP=${LMP:-lmp}
for st in "hybrid rheo/thermal bond" "hybrid bond rheo/thermal" "hybrid rheo bond" "hybrid bond rheo" "rheo" "rheo/thermal"; do
tag=$(echo $st | tr ' /' '_-')
cat > in.tmp <<EOF
units lj
atom_style $st
boundary p p p
lattice sc 1.0
region box block 0 2 0 2 0 1
create_box 2 box $( [[ "$st" == *bond* ]] && echo "bond/types 1 extra/bond/per/atom 2")
create_atoms 1 box
mass * 1.0
set atom 4 type 2
set atom 1 rheo/status 1
set atom 2 rheo/rho 2.5
$( [[ "$st" == *thermal* ]] && echo "set atom 2 sph/e 3.25
set atom 3 sph/e -0.125")
velocity all set 0.5 -0.25 0.125
$( [[ "$st" == *bond* ]] && echo "create_bonds single/bond 1 1 2")
displace_atoms all move 0.1 0.2 0.3
set atom 3 image 1 -1 0
write_data data.$tag
EOF
$LMP -in in.tmp -log none -screen none
done
rm -f in.tmp
$LMP -in in.rheo_surface -log none -screen none
mv data.s1 data.rheo_surface; mv data.s2 data.rheo_surface_set
