"""The decorators all pshell kernels use.

* :func:`kernel`: eager compilation for one signature, at import.
* :func:`variants` with :func:`lazy_kernel`: a kernel whose switches (kernel id, dimension, optional
  terms) are constants of the compiled code, one compiled variant per tuple of switches.  A generic
  loop that tests ``if dim == 3`` or ``if do_virial`` on every pair runs about twice as slowly as the
  same loop with those tests decided at compile time (the SPH gradient pass on the dam break: 1.17
  against 0.56 ms), and gives the same bits.  The body is an ``inline="always"`` function taking the
  switches first; a factory decorated with :func:`variants` defines a :func:`lazy_kernel` that calls
  the body with the factory's arguments, which numba reads as literals::

      @variants
      def _sum_for(dim, squared):
          @lazy_kernel
          def run(x, out):
              _sum_body(dim, squared, x, out)
          return run

  A variant compiles at its first call (a second or two) and is then cached on disk, keyed by the
  switch values, so only the variants a scene uses are ever compiled.
"""

import functools

import numba
import numpy as np


def kernel(signature):
    """Eagerly compile ``signature`` with on-disk caching, IEEE-exact arithmetic and no GIL."""
    return numba.njit(signature, cache=True, nogil=True, fastmath=False, boundscheck=False, error_model="numpy")


def lazy_kernel(fn):
    """Compile ``fn`` at its first call (for the argument types of that call), with the flags of
    :func:`kernel`; used inside a :func:`variants` factory."""
    return numba.njit(cache=True, nogil=True, fastmath=False, boundscheck=False, error_model="numpy")(fn)


def variants(factory):
    """Memoise ``factory(*switches) -> kernel`` (module doc): one kernel object per tuple of switches,
    which must be hashable plain values (ints, bools, floats)."""
    return functools.lru_cache(maxsize=None)(factory)


@numba.njit(inline="always")
def uidx(i):
    """``i``, a row, slot or type index known to be >= 0, as an unsigned integer to index arrays with.

    numba indexes an array with a signed integer through a wraparound select (``i < 0`` gives
    ``i + n``), so every ``x[j]`` in a pair loop costs a sign test and keeps the array's length live
    (in a pass over many arrays, spilled to the stack and reloaded per pair); an unsigned index has
    neither.  The values and so the results are the same.  Compare and do arithmetic with the signed
    value: numba types a mix of int64 and uint64 as float64."""
    return np.uint64(i)
