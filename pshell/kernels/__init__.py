"""Numba kernels: plain functions of arrays, no MPI, no Python objects.

Every kernel is compiled eagerly for one explicit signature and cached on disk (``cache=True``), so
the first import compiles and later imports load in well under a second.  Because numba's cache is
not safe when several processes write it at once, :func:`pshell.cli.main` imports this package on
rank 0 first and on the other ranks after a barrier.

Conventions: arrays are C-contiguous; ``x``, ``v``, ``f`` are (capacity, 3) float64 with the first
``nlocal`` rows owned and rows ``[nlocal, nall)`` ghosts; indices are int64 unless stated; no kernel
allocates inside its hot loop.  Floating-point arithmetic is written in a fixed order (no fastmath)
so results are reproducible bit for bit and match LAMMPS's operation order where stated.
"""


def load_all():
    """Import every kernel module (compiling or loading each kernel from the cache)."""
    from . import comm, integrate, neighbor, pair, shell, surface  # noqa: F401
