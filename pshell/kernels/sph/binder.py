"""Keyword-only calls of SPH kernels (DESIGN.md item 4).

``by_name(kernel)`` wraps an eagerly compiled kernel so that every argument must be passed by its
parameter name: a call with a missing, extra or positional argument raises ``TypeError`` before the
kernel runs, so two swapped floats of the same type cannot compile silently.  The compiled kernel
stays reachable as ``.kernel`` for callers inside other numba code.

The wrapper is a generated function with the kernel's parameters as keyword-only parameters, so
CPython itself binds and checks the names: a step makes a dozen of these calls, and a wrapper that
compared the keyword set and built the argument list in Python cost 2-3 us each
(docs/performance.md).
"""

import functools
import inspect


def by_name(kernel):
    names = tuple(inspect.signature(kernel.py_func).parameters)
    params = ", ".join(names)
    namespace = {"_kernel": kernel}
    exec(f"def call(*, {params}):\n    return _kernel({params})\n", namespace)
    call = functools.wraps(kernel.py_func)(namespace["call"])
    call.kernel = kernel
    call.names = names
    return call
