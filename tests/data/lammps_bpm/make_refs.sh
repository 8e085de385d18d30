#!/usr/bin/env bash
# Regenerates the bpm/spring LAMMPS references in this folder with LAMMPS 22 Jul 2025 update 4.
# Usage: LMP=/path/to/lammps (holding bin/lmp and lib/) tests/data/lammps_bpm/make_refs.sh
# (this project's machine: LMP=/work/lmp).  The deck in.bpm_lattice is run unchanged by the tests.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
lmp=${LMP:?set LMP to a LAMMPS 22Jul2025u4 install (bin/lmp, lib/)}
cd "$here"
run() { LD_LIBRARY_PATH="$lmp/lib" "$lmp/bin/lmp" -in in.bpm_lattice -screen none -log none -var tag "$@"; }
run base
run smooth_no -var opts "smooth no"
run normalize -var opts "normalize yes" -var k 0.8
run nobreak -var opts "break no smooth no" -var temp 0.002 -var ecrit 0.5
run nobreak_over -var opts "break no smooth no" -var ecrit 0.02
run periodic -var bc "p p p" -var lo 0 -var hi 4 -var gam 0.3
run volume -var opts "volume/factor yes" -var av 0.6
run volume_periodic -var opts "volume/factor yes" -var av 0.6 -var bc "p p p" -var lo 0 -var hi 4 -var gam 0.3
run overlay -var opts "overlay/pair yes" -var pair "lj/cut 1.2" -var pcoeff "* * 0.02 0.9" -var special "lj/coul 1.0 1.0 1.0"
