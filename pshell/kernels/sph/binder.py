"""Keyword-only calls of SPH kernels (DESIGN.md item 4).

``by_name(kernel)`` wraps an eagerly compiled kernel so that every argument must be passed by its
parameter name: a call with a missing, extra or positional argument raises ``TypeError`` before the
kernel runs, so two swapped floats of the same type cannot compile silently.  The compiled kernel
stays reachable as ``.kernel`` for callers inside other numba code.
"""

import functools
import inspect


def by_name(kernel):
    names = tuple(inspect.signature(kernel.py_func).parameters)
    expected = frozenset(names)

    @functools.wraps(kernel.py_func)
    def call(**kwargs):
        if kwargs.keys() != expected:
            missing = sorted(expected - kwargs.keys())
            extra = sorted(kwargs.keys() - expected)
            raise TypeError(f"{kernel.py_func.__name__}: missing {missing}, unexpected {extra}")
        return kernel(*[kwargs[n] for n in names])

    call.kernel = kernel
    call.names = names
    return call
