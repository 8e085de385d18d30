"""Reading LAMMPS-style input decks: expressions, commands and their execution."""
