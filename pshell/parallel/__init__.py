"""Everything that calls MPI: the world, the decomposition, migration and ghost exchange."""
