"""The one decorator all pshell kernels use."""

import numba


def kernel(signature):
    """Eagerly compile ``signature`` with on-disk caching, IEEE-exact arithmetic and no GIL."""
    return numba.njit(signature, cache=True, nogil=True, fastmath=False, boundscheck=False, error_model="numpy")
