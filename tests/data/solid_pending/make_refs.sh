#!/usr/bin/env bash
# Regenerates the LAMMPS references of this folder from the deck in.solid_pending with the real LAMMPS
# (22 Jul 2025 update 4, the lammps==2025.7.22.4.0 wheel; SPEC.md).  Usage: LMP=/path/to/venv ./make_refs.sh
# Writes bonds_<tag>.csv (step,atom1,atom2: every bond of type > 0 at the end of each step, from dump local),
# atoms_<tag>.csv (step,id,x,y,z,vx,vy,vz,fx,fy,fz) and builds_<tag>.txt (LAMMPS's neighbour-list build count).
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
lmp=${LMP:?set LMP to a venv with lammps==2025.7.22.4.0 and mpich}
cd "$here"
tmp=$(mktemp -d)
run() {
  (cd "$tmp" && LD_LIBRARY_PATH="$lmp/lib" "$lmp/bin/lmp" -in "$here/in.solid_pending" -screen none \
     -log "log.$1" -var tag "$1" "${@:2}")
  awk 'BEGIN{print "step,atom1,atom2"} /ITEM: TIMESTEP/{e=0; getline; s=$1; next} /ITEM: ENTRIES/{e=1; next}
       /ITEM:/{e=0} e && NF==4 {a=$3; b=$4; if (a>b) {t=a; a=b; b=t}; print s "," a "," b}' \
       "$tmp/bond_$1.dump" > "bonds_$1.csv"
  awk 'BEGIN{print "step,id,x,y,z,vx,vy,vz,fx,fy,fz"} /ITEM: TIMESTEP/{e=0; getline; s=$1; next} /ITEM: ATOMS/{e=1; next}
       /ITEM:/{e=0} e {printf "%s", s; for (i=1;i<=NF;i++) printf ",%s", $i; print ""}' \
       "$tmp/atoms_$1.dump" > "atoms_$1.csv"
  grep "Neighbor list builds" "$tmp/log.$1" > "builds_$1.txt"
}
run ox                                                     # bonds made by fix rheo/oxidation
run create -var oxgrp none -var create yes   # bonds made by create_bonds before the run
rm -rf "$tmp"
