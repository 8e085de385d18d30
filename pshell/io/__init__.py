"""Files: LAMMPS text dumps (reading), data files, restarts."""
