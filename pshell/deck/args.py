"""Parsing of command arguments with messages that say what was expected."""

import math

from ..errors import DeckError


def to_float(word, what):
    """A finite float; ``what`` names the argument in the error ("timestep size")."""
    try:
        value = float(word)
    except (TypeError, ValueError):
        raise DeckError(f"expected a number for {what}, got '{word}'") from None
    if not math.isfinite(value):
        raise DeckError(f"expected a finite number for {what}, got '{word}'")
    return value


INT64_MAX = 2**63 - 1


def to_int(word, what):
    """An integer that fits 64 bits: decimal digits exactly, or a float form with an integer value
    (``1e6``); NaN, INF, fractions and numbers beyond +-(2^63 - 1) are errors."""
    try:
        v = int(word)
    except (TypeError, ValueError):
        try:
            f = float(word)
        except (TypeError, ValueError):
            raise DeckError(f"expected an integer for {what}, got '{word}'") from None
        if not f.is_integer():
            raise DeckError(f"expected an integer for {what}, got '{word}'")
        v = int(f)
    if abs(v) > INT64_MAX:
        raise DeckError(f"{what} {word} is too large: expected at most {INT64_MAX} (2^63 - 1) in size")
    return v


def positive(value, what, allow_zero=False):
    if value < 0 or (value == 0 and not allow_zero):
        raise DeckError(f"{what} must be {'>= 0' if allow_zero else '> 0'}, got {value:g}")
    return value


def bounds(word, nmax, what):
    """LAMMPS type ranges: ``n``, ``*``, ``n*``, ``*n``, ``m*n`` -> inclusive (lo, hi) within 1..nmax."""
    if "*" in word:
        a, _, b = word.partition("*")
        lo = to_int(a, what) if a else 1
        hi = to_int(b, what) if b else nmax
    else:
        lo = hi = to_int(word, what)
    if lo < 1 or hi > nmax or lo > hi:
        raise DeckError(f"{what} '{word}' is out of range 1..{nmax}")
    return lo, hi


def yes_no(word, what):
    if word not in ("yes", "no"):
        raise DeckError(f"expected yes or no for {what}, got '{word}'")
    return word == "yes"


def need(args, n, usage):
    """At least ``n`` arguments, else an error quoting the usage."""
    if len(args) < n:
        raise DeckError(f"expected {usage}")


def exactly(args, n, usage):
    if len(args) != n:
        raise DeckError(f"expected {usage} ({n} argument{'s' if n != 1 else ''}), got {len(args)}")
