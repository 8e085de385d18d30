"""Everything that calls MPI: the world, the decomposition, migration and ghost exchange."""
from ..launch import import_mpi

import_mpi()   # mpi4py without its MPI library: a one-line ImportError naming the fix, not a bare one
