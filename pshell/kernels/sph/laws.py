"""Deck arguments of ``fix rheo/pressure`` and ``fix rheo/viscosity``: the law ids, per-type tables
and their parsers, in plain Python (no numba), so that a fix checks its arguments without compiling
the SPH kernels (:mod:`.eos` and :mod:`.viscosity` evaluate the laws).  Per-type tables have length
ntypes+1 (slot 0 unused).  Errors are one-line :class:`~pshell.errors.DeckError`.
"""

from collections import namedtuple

import numpy as np

from ...deck.args import bounds, positive, to_float
from ...errors import DeckError

# ---- equations of state (RHEO_SPEC 3.5) -------------------------------------------------------------
NONE = 0
LINEAR = 1
CUBIC = 2
TAIT_WATER = 3
TAIT_GENERAL = 4
IDEAL_GAS = 5

STYLES = {"linear": LINEAR, "tait/water": TAIT_WATER, "tait/general": TAIT_GENERAL, "cubic": CUBIC,
          "ideal/gas": IDEAL_GAS}
# style word -> number of values it takes ("background" is an add-on, not a law)
_NVALUES = {"linear": 0, "tait/water": 0, "tait/general": 1, "cubic": 1, "ideal/gas": 1, "background": 1}

EosTable = namedtuple("EosTable", "style c_cubic tpower gamma pbackground background invertible variable_csq law")
EosTable.__doc__ = """Per-type EOS parameters (arrays of length ntypes+1, slot 0 unused).

style int32 law id; c_cubic the cubic coefficient (1/density^2); tpower the tait/general exponent;
gamma the ideal/gas ratio; pbackground the background pressure; background int (1 when any
``background`` was given, as LAMMPS's background_flag); invertible (no type uses cubic);
variable_csq (some type uses ideal/gas: c^2 per atom); law the one law id of every type, or -1 when
the types use different laws (the kernels compile the one law alone, :mod:`.eos`)."""


def parse_pressure(args, ntypes, has_esph):
    """Parse the arguments after ``rheo/pressure`` (type range, style, values, ...) into an
    :class:`EosTable`.  ``has_esph``: the atom style carries the energy esph (ideal/gas needs it).
    Raises :class:`~pshell.errors.DeckError` with a one-line message."""
    if not args:
        raise DeckError("expected <types> <style> [args] ... (styles: " + ", ".join(_NVALUES) + ")")
    n1 = ntypes + 1
    style = np.zeros(n1, np.int32)
    c_cubic = np.zeros(n1)
    tpower = np.zeros(n1)
    gamma = np.zeros(n1)
    pbackground = np.zeros(n1)
    background = 0
    k = 0
    while k < len(args):
        lo, hi = bounds(args[k], ntypes, "atom type range")
        if k + 1 >= len(args):
            raise DeckError(f"expected a pressure style after types '{args[k]}'")
        word = args[k + 1]
        if word not in _NVALUES:
            raise DeckError(f"unknown pressure style '{word}' for types '{args[k]}' "
                            f"(expected {', '.join(_NVALUES)})")
        nv = _NVALUES[word]
        if k + 2 + nv > len(args):
            raise DeckError(f"expected a value after '{word}' for types '{args[k]}'")
        sl = slice(lo, hi + 1)
        if word == "tait/general":
            tpower[sl] = positive(to_float(args[k + 2], "the tait/general exponent"), "the tait/general exponent")
        elif word == "cubic":
            c_cubic[sl] = to_float(args[k + 2], "the cubic coefficient")
        elif word == "ideal/gas":
            if not has_esph:
                raise DeckError("pressure style ideal/gas needs atom property esph (atom_style rheo/thermal)")
            g = to_float(args[k + 2], "the ideal/gas gamma")
            if g <= 1.0:
                raise DeckError(f"the ideal/gas gamma must be > 1, got {g:g}")
            gamma[sl] = g
        elif word == "background":
            pbackground[sl] = to_float(args[k + 2], "the background pressure")
            background = 1
        if word != "background":
            style[sl] = STYLES[word]
        k += 2 + nv
    for t in range(1, n1):
        if style[t] == NONE:
            raise DeckError(f"no pressure style for atom type {t} (every type needs linear, tait/water, "
                            "tait/general, cubic or ideal/gas)")
    laws = set(style[1:].tolist())
    return EosTable(style, c_cubic, tpower, gamma, pbackground, background,
                    bool(not (style == CUBIC).any()), bool((style == IDEAL_GAS).any()),
                    laws.pop() if len(laws) == 1 else -1)


# ---- viscosity laws (RHEO_SPEC 3.6; NONE as above) ---------------------------------------------------
CONSTANT = 1
POWER = 2

ViscosityTable = namedtuple("ViscosityTable", "style eta gd0 K npow tau0 constant evolve")
ViscosityTable.__doc__ = """Per-type viscosity parameters (arrays of length ntypes+1, slot 0 unused):
style int32 law id, eta, gd0, K, npow, tau0; constant (some type is constant: post_neighbor writes
eta[type]); evolve (some type is power: pre_force updates and forwards viscosity)."""

_USAGE = "expected <types> constant <eta> | <types> power <eta> <gd0> <K> <n> ..."


def _value(word, what, allow_zero=False):
    return positive(to_float(word, what), what, allow_zero)


def parse_viscosity(args, ntypes):
    """Parse ``<types> <law> values ...`` into a :class:`ViscosityTable`; one-line DeckError on bad input."""
    if not args:
        raise DeckError(_USAGE)
    n1 = ntypes + 1
    style = np.zeros(n1, np.int32)
    eta = np.zeros(n1)
    gd0 = np.zeros(n1)
    K = np.zeros(n1)
    npow = np.zeros(n1)
    tau0 = np.zeros(n1)
    k = 0
    while k < len(args):
        lo, hi = bounds(args[k], ntypes, "atom type range")
        if k + 1 >= len(args):
            raise DeckError(f"expected a viscosity law (constant or power) after types '{args[k]}'")
        word = args[k + 1]
        sl = slice(lo, hi + 1)
        if word == "constant":
            if k + 3 > len(args):
                raise DeckError(f"expected <eta> after 'constant' for types '{args[k]}'")
            eta[sl] = _value(args[k + 2], "the viscosity", allow_zero=True)
            style[sl] = CONSTANT
            k += 3
        elif word == "power":
            if k + 6 > len(args):
                raise DeckError(f"expected <eta> <gd0> <K> <n> after 'power' for types '{args[k]}'")
            e = _value(args[k + 2], "the power viscosity eta", allow_zero=True)
            g = _value(args[k + 3], "the power critical strain rate gd0")
            kk = _value(args[k + 4], "the power consistency K", allow_zero=True)
            nn = _value(args[k + 5], "the power exponent n")
            style[sl] = POWER
            eta[sl] = e
            gd0[sl] = g
            K[sl] = kk
            npow[sl] = nn
            tau0[sl] = e * g - kk * g ** nn
            k += 6
        else:
            raise DeckError(f"unknown viscosity law '{word}' for types '{args[k]}' (expected constant or power)")
    for t in range(1, n1):
        if style[t] == NONE:
            raise DeckError(f"no viscosity law for atom type {t}")
    return ViscosityTable(style, eta, gd0, K, npow, tau0, bool((style == CONSTANT).any()),
                          bool((style == POWER).any()))
