#!/usr/bin/env bash
# Regenerates the extra LAMMPS references in this folder with the real LAMMPS (SPEC: the
# lammps==2025.7.22.4.0 wheel).  Usage: LMP=/path/to/venv tests/data/lammps/make_refs.sh
# The deck is tests/data/lammps_shared/a_two_particle/in.two_particle (a copy of shared/ref/lammps), unchanged.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
lmp=${LMP:?set LMP to a venv with lammps==2025.7.22.4.0 and mpich}
deck=${DECK:-$here/../lammps_shared/a_two_particle/in.two_particle}
cd "$here"
run() { LD_LIBRARY_PATH="$lmp/lib" "$lmp/bin/lmp" -in "$deck" -screen none -log none -var tag "$1" "${@:2}"; }
# bonds made by fix rheo/oxidation, free dynamics
run ox_free_brk  -var oxgrp all -var mode free -var v0 0.2  -var gam 0.1 -var nstep 300
run ox_free_osc  -var oxgrp all -var mode free -var v0 0.05 -var gam 0.0 -var nstep 600
run ox_free_damp -var oxgrp all -var mode free -var v0 0.05 -var gam 0.5 -var nstep 600
rm -f bond_*.dump
