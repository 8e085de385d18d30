"""Formulas of LAMMPS "equal" and "atom" style variables: parsing and evaluation.

A deck line such as ::

    variable ramp equal 0.5*(1-cos(PI*step/v_nramp))
    variable hot  atom  ternary(vx^2+vy^2+vz^2 > 4*c_t, 1, 0)

carries a formula.  :func:`parse` turns the formula into an immutable tree once; the tree is then
evaluated as often as needed (every timestep, say) by :meth:`Expression.evaluate`, which walks the
tree and does no text processing.  The module has its own tokenizer and recursive-descent parser;
Python's ``eval``/``exec``/``compile`` and the ``ast`` module are never used.

Grammar
-------
In EBNF (``{ }`` repeats, ``[ ]`` is optional); whitespace may appear between any two tokens::

    expression := or
    or         := xor { "||" xor }
    xor        := and { "|^" and }
    and        := equality { "&&" equality }
    equality   := relation { ("==" | "!=") relation }
    relation   := sum { ("<" | "<=" | ">" | ">=") sum }
    sum        := product { ("+" | "-") product }
    product    := unary { ("*" | "/" | "%") unary }
    unary      := ("-" | "!") unary | power
    power      := primary [ "^" unary ]
    primary    := number | "PI" | "(" expression ")"
                | math-function "(" expression { "," expression } ")"
                | group-function "(" group-ID [ "," word ] ")"
                | ("c_" | "f_" | "v_") ID [ "[" integer "]" ]
                | name "[" expression "]"
                | name

*number* is ``3``, ``3.``, ``.5``, ``1e-3``, ``2.5E+10``; *name* is a letter or underscore
followed by letters, digits and underscores; an *ID* after ``c_``/``f_``/``v_`` and a *group-ID*
are letters, digits and underscores and may start with a digit (``c_1``, ``f_2[1]``,
``count(1)``).

Precedence, lowest first:

=====  ==================  ==============================================
level  operators           notes
=====  ==================  ==============================================
1      ``||``              logical or, left-associative
2      ``|^``              logical exclusive or, left-associative
3      ``&&``              logical and, left-associative
4      ``==`` ``!=``       left-associative
5      ``<`` ``<=`` ``>``  ``>=`` too; left-associative
6      ``+`` ``-``         left-associative
7      ``*`` ``/`` ``%``   ``%`` is C ``fmod``; left-associative
8      unary ``-`` ``!``   prefix
9      ``^``               power, right-associative
=====  ==================  ==============================================

Unary minus binds more loosely than ``^``, and the exponent of ``^`` is itself a unary expression:
``-2^2`` is -4, ``2^3^2`` is 512, ``2^-1`` is 0.5, ``2^-2^2`` is 2^(-(2^2)).

Primaries
---------
``PI``
    The constant pi.
math functions
    ``sqrt(x) exp(x) ln(x) log(x)`` (log is base 10), ``abs(x)``, ``sin(x) cos(x) tan(x)``,
    ``asin(x) acos(x) atan(x) atan2(y,x)``, ``floor(x) ceil(x) round(x)`` (halves round toward
    +infinity, as LAMMPS does: ``round(-2.5)`` is -2), ``min(a,b) max(a,b)`` (``a<b ? a : b`` and
    ``a>b ? a : b``), ``ternary(c,a,b)`` (``a`` if ``c`` is non-zero, else ``b``).
group functions
    ``count(g) mass(g) gyration(g) ke(g)``, ``xcm(g,dim) vcm(g,dim) fcm(g,dim)`` with dim one
    of ``x y z``, and ``bound(g,ext)`` with ext one of ``xmin xmax ymin ymax zmin zmax``.  The
    arguments are words, not expressions; they are checked when the formula is parsed.  A name
    followed by ``(`` is always a function call, so ``mass(all)`` is a group function while
    ``mass[3]`` is the mass of atom 3 and a bare ``mass`` is a keyword.
references
    ``c_ID``, ``f_ID``, ``v_name``, optionally with a 1-based integer literal index ``[i]``.
atom values
    ``name[expr]`` (``x[2]``, ``vx[v_n]``): the per-atom quantity ``name`` of the atom whose ID is
    ``expr``; ``expr`` must give a single integral value.
keywords
    Any other bare name: thermo keywords (``step``, ``temp``, ...) and per-atom names (``x``,
    ``type``, ...), resolved by the context.

Semantics
---------
Every value is an IEEE 754 float64.  Comparisons and logical operators give 1.0 or 0.0; any non-zero
value, NaN included, counts as true.  All operands and all function arguments are evaluated (no
short-circuit, ``ternary`` included), as in LAMMPS.  ``+ - *`` follow IEEE 754 (overflow gives
+-inf, ``inf-inf`` gives NaN), and so do ``exp`` and ``^`` on overflow.  NaN operands propagate.
These raise :class:`ExpressionError` when the formula is evaluated: ``/`` or ``%`` by zero, ``%``
of an infinite value, zero to a negative power, a negative finite base to a non-integer finite
power, ``sqrt`` of a negative value, ``ln``/``log`` of a value <= 0, ``asin``/``acos`` outside
[-1, 1], ``sin``/``cos``/``tan`` of an infinite value.

Equal style (``peratom=False``) computes with Python floats and the :mod:`math` module and returns a
float; a per-atom quantity anywhere in it is an error.  Atom style (``peratom=True``) computes
sub-expressions that involve per-atom quantities with numpy ufuncs on float64 arrays, the others as
in equal style, and returns an array of ``ctx.nlocal`` values (a constant result is broadcast).
Each array element is computed independently of its position and of the array length, so results
do not depend on the domain decomposition.  numpy's vectorised ``exp``, ``log``, ``tan``, ``^``
... may differ from the :mod:`math` module in the last bit, so the same formula evaluated in the
two styles can differ by one unit in the last place.  In atom style an error names the first
offending local index.

Context protocol
----------------
The caller passes a context object ``ctx`` with:

``ctx.nlocal``
    Number of per-atom rows on this rank.
``ctx.keyword(name)``
    Float (thermo keyword) or 1-D array of length ``nlocal`` (per-atom name); KeyError if unknown.
``ctx.atom_by_id(name, tag)``
    Float, the quantity ``name`` of the atom with ID ``tag`` (an int); KeyError for an unknown
    name, ValueError (with a message) for a missing atom.
``ctx.reference(kind, name, index)``
    Float or 1-D array for ``c_``/``f_``/``v_`` references; ``kind`` is ``'c'``, ``'f'`` or ``'v'``,
    ``name`` has no prefix, ``index`` is None or a 1-based int; KeyError if the ID is unknown.
``ctx.group_function(fname, args)``
    Float; ``args`` is the list of stripped argument words, e.g. ``['all', 'x']``; KeyError for an
    unknown group.

These KeyErrors and the ValueError of ``atom_by_id`` become :class:`ExpressionError` (the
ValueError is kept as ``__cause__``); any other exception raised by the context propagates
unchanged.  ``$x`` and ``${x}`` substitution is done before a formula gets here;
``c_ID[i][j]``, the constants ``version``/``on``/``off``/..., special functions and region
arguments of group functions are not supported.

Limits: parentheses, unary operators, powers, function arguments and atom-ID brackets may nest
:data:`MAX_NESTING` levels deep; a long run of operators of one precedence (``1+1+...+1``) is
evaluated in a loop and has no limit.
"""

import math
import operator
import re
from collections import namedtuple

import numpy as np

__all__ = ["ExpressionError", "Expression", "parse", "evaluate"]

MAX_NESTING = 32


class ExpressionError(Exception):
    """Bad expression.  ``str(e)`` is one line: what was expected or went wrong, and where.

    Parse errors give a 1-based column (the end of the text counts as one past its last character),
    e.g. ``expected ')' but found end of expression at column 13 of 'sqrt(2*(x+1)'``; evaluation
    errors quote the formula, e.g. ``division by zero in '1/(step-step)'``.
    """


class _EvalError(Exception):
    """An evaluation failure without the formula text; :meth:`Expression.evaluate` adds it.

    ``joiner`` goes between the message and the quoted formula.
    """

    def __init__(self, message, joiner=" in "):
        super().__init__(message)
        self.message = message
        self.joiner = joiner


def _fmt(value):
    """Short text of a number for messages: ``-1`` for -1.0, ``0.5``, ``inf``."""
    text = repr(float(value))
    return text[:-2] if text.endswith(".0") else text


def _check(mask, describe, *operands):
    """Raise _EvalError if any element of ``mask`` is true (array-style evaluation).

    ``describe(*values)`` builds the message from the operand values at the first true element;
    when the mask is an array the local index is appended.
    """
    if np.any(mask):
        if np.ndim(mask):
            i = int(np.argmax(mask))
            values = [v[i] if isinstance(v, np.ndarray) else v for v in operands]
            raise _EvalError(f"{describe(*values)} (local index {i})")
        raise _EvalError(describe(*operands))


# --- operations: a scalar (Python float) and an array (numpy float64) implementation each ---------

_Op = namedtuple("_Op", "scalar array")


def _truth(test, array_test):
    """An operation that gives 1.0 where ``test`` holds and 0.0 elsewhere."""
    return _Op(lambda *a: 1.0 if test(*a) else 0.0,
               lambda *a: array_test(*a).astype(np.float64))


def _divide(a, b):
    if b == 0.0:
        raise _EvalError("division by zero")
    return a / b


def _divide_array(a, b):
    _check(b == 0.0, lambda a, b: "division by zero", a, b)
    return np.divide(a, b)


def _modulo_infinite(a, b):
    return f"{_fmt(a)} % {_fmt(b)}: the left operand of '%' must be finite"


def _modulo(a, b):
    if b == 0.0:
        raise _EvalError("modulo by zero")
    if abs(a) == math.inf:
        raise _EvalError(_modulo_infinite(a, b))
    return math.fmod(a, b)


def _modulo_array(a, b):
    _check(b == 0.0, lambda a, b: "modulo by zero", a, b)
    _check(abs(a) == math.inf, _modulo_infinite, a, b)
    return np.fmod(a, b)


def _power_invalid(a, b):
    reason = "zero to a negative power" if a == 0.0 else "negative base to a non-integer power"
    base = f"({_fmt(a)})" if a < 0.0 else _fmt(a)
    return f"{base}^{_fmt(b)}: {reason}"


def _power(a, b):
    if (a == 0.0 and b < 0.0) or (-math.inf < a < 0.0 and math.isfinite(b) and b != math.floor(b)):
        raise _EvalError(_power_invalid(a, b))
    try:
        return math.pow(a, b)
    except OverflowError:
        # |a|^b overflowed with an integral b (non-integral b and a < 0 was rejected above)
        return -math.inf if a < 0.0 and math.fmod(b, 2.0) != 0.0 else math.inf


def _power_array(a, b):
    bad = ((a == 0.0) & (b < 0.0)) | (
        (a < 0.0) & (a > -math.inf) & np.isfinite(b) & (np.floor(b) != b))
    _check(bad, _power_invalid, a, b)
    return np.power(a, b)


_BINARY = {
    "||": _truth(lambda a, b: a != 0.0 or b != 0.0, np.logical_or),
    "|^": _truth(lambda a, b: (a != 0.0) != (b != 0.0), np.logical_xor),
    "&&": _truth(lambda a, b: a != 0.0 and b != 0.0, np.logical_and),
    "==": _truth(operator.eq, np.equal),
    "!=": _truth(operator.ne, np.not_equal),
    "<": _truth(operator.lt, np.less),
    "<=": _truth(operator.le, np.less_equal),
    ">": _truth(operator.gt, np.greater),
    ">=": _truth(operator.ge, np.greater_equal),
    "+": _Op(operator.add, np.add),
    "-": _Op(operator.sub, np.subtract),
    "*": _Op(operator.mul, np.multiply),
    "/": _Op(_divide, _divide_array),
    "%": _Op(_modulo, _modulo_array),
    "^": _Op(_power, _power_array),
}

_UNARY = {
    "-": _Op(operator.neg, np.negative),
    "!": _truth(lambda a: a == 0.0, np.logical_not),
}

# binary operator levels from lowest to highest precedence; all left-associative ('^' is separate)
_LEVELS = (("||",), ("|^",), ("&&",), ("==", "!="), ("<", "<=", ">", ">="), ("+", "-"),
           ("*", "/", "%"))


# --- math functions -------------------------------------------------------------------------------

def _checked(name, scalar, array, bad, requirement):
    """A one-argument function that raises where ``bad(x)`` holds (x float or array)."""
    def describe(x):
        return f"{name}({_fmt(x)}): argument must be {requirement}"

    def checked_scalar(x):
        if bad(x):
            raise _EvalError(describe(x))
        return scalar(x)

    def checked_array(x):
        _check(bad(x), describe, x)
        return array(x)

    return _Op(checked_scalar, checked_array)


def _exp(x):
    try:
        return math.exp(x)
    except OverflowError:
        return math.inf


def _integral(function):
    """math.floor/math.ceil as float -> float, passing inf and NaN through as numpy does."""
    return lambda x: float(function(x)) if math.isfinite(x) else x


def _round(x):
    if not math.isfinite(x):
        return x
    low = math.floor(x)
    return float(math.ceil(x) if x - low >= 0.5 else low)


def _round_array(x):
    low = np.floor(x)
    return np.where(x - low >= 0.5, np.ceil(x), low)


def _negative(x):
    return x < 0.0


def _not_positive(x):
    return x <= 0.0


def _outside_unit(x):
    return abs(x) > 1.0


def _infinite(x):
    return abs(x) == math.inf


# name -> (number of arguments, operation)
_FUNCTIONS = {
    "sqrt": (1, _checked("sqrt", math.sqrt, np.sqrt, _negative, ">= 0")),
    "exp": (1, _Op(_exp, np.exp)),
    "ln": (1, _checked("ln", math.log, np.log, _not_positive, "> 0")),
    "log": (1, _checked("log", math.log10, np.log10, _not_positive, "> 0")),
    "abs": (1, _Op(math.fabs, np.abs)),
    "sin": (1, _checked("sin", math.sin, np.sin, _infinite, "finite")),
    "cos": (1, _checked("cos", math.cos, np.cos, _infinite, "finite")),
    "tan": (1, _checked("tan", math.tan, np.tan, _infinite, "finite")),
    "asin": (1, _checked("asin", math.asin, np.arcsin, _outside_unit, "in [-1, 1]")),
    "acos": (1, _checked("acos", math.acos, np.arccos, _outside_unit, "in [-1, 1]")),
    "atan": (1, _Op(math.atan, np.arctan)),
    "atan2": (2, _Op(math.atan2, np.arctan2)),
    "floor": (1, _Op(_integral(math.floor), np.floor)),
    "ceil": (1, _Op(_integral(math.ceil), np.ceil)),
    "round": (1, _Op(_round, _round_array)),
    "min": (2, _Op(lambda a, b: a if a < b else b, lambda a, b: np.where(a < b, a, b))),
    "max": (2, _Op(lambda a, b: a if a > b else b, lambda a, b: np.where(a > b, a, b))),
    "ternary": (3, _Op(lambda c, a, b: a if c != 0.0 else b,
                       lambda c, a, b: np.where(c != 0.0, a, b))),
}

# group function -> allowed second arguments (empty: the function takes only the group)
_DIMS = ("x", "y", "z")
_GROUP_FUNCTIONS = {
    "count": (), "mass": (), "gyration": (), "ke": (),
    "xcm": _DIMS, "vcm": _DIMS, "fcm": _DIMS,
    "bound": ("xmin", "xmax", "ymin", "ymax", "zmin", "zmax"),
}

_REFERENCE_KINDS = {"c": "compute", "f": "fix", "v": "variable"}


# --- tree nodes -----------------------------------------------------------------------------------

def _leaf(value, label, ctx, peratom):
    """A value from the context as a float or, in atom style, a float64 array of length nlocal."""
    if isinstance(value, np.ndarray) and value.ndim:
        if not peratom:
            raise _EvalError(f"per-atom quantity '{label}' in an equal-style expression", " ")
        if value.shape != (ctx.nlocal,):
            raise _EvalError(f"per-atom quantity '{label}' has shape {value.shape}, "
                             f"expected ({ctx.nlocal},)")
        return np.asarray(value, dtype=np.float64)
    return float(value)


class _Node:
    """A tree node; ``value(ctx, peratom)`` returns a float or (atom style only) a float64 array."""

    __slots__ = ()


class _Constant(_Node):
    __slots__ = ("number",)

    def __init__(self, number):
        self.number = number

    def value(self, ctx, peratom):
        return self.number


class _Keyword(_Node):
    __slots__ = ("name",)

    def __init__(self, name):
        self.name = name

    def value(self, ctx, peratom):
        try:
            result = ctx.keyword(self.name)
        except KeyError:
            raise _EvalError(f"unknown name '{self.name}'") from None
        return _leaf(result, self.name, ctx, peratom)


class _Reference(_Node):
    __slots__ = ("kind", "name", "index", "label")

    def __init__(self, kind, name, index, label):
        self.kind, self.name, self.index, self.label = kind, name, index, label

    def value(self, ctx, peratom):
        try:
            result = ctx.reference(self.kind, self.name, self.index)
        except KeyError:
            raise _EvalError(f"unknown {_REFERENCE_KINDS[self.kind]} '{self.name}'") from None
        return _leaf(result, self.label, ctx, peratom)


class _AtomValue(_Node):
    """``name[index]``: a per-atom quantity of the atom whose ID is the value of ``index``."""

    __slots__ = ("name", "index")

    def __init__(self, name, index):
        self.name, self.index = name, index

    def value(self, ctx, peratom):
        tag = self.index.value(ctx, peratom)
        if isinstance(tag, np.ndarray):
            raise _EvalError(f"the atom ID in {self.name}[...] is a per-atom quantity; "
                             "it must be a single value")
        if not tag.is_integer():
            raise _EvalError(f"atom ID {_fmt(tag)} in {self.name}[...] is not an integer")
        if abs(tag) > 2.0 ** 63:
            raise _EvalError(f"atom ID {_fmt(tag)} in {self.name}[...] is beyond 2^63")
        tag = int(tag)
        try:
            return float(ctx.atom_by_id(self.name, tag))
        except KeyError:
            raise _EvalError(f"unknown per-atom name '{self.name}' in {self.name}[{tag}]") from None
        except ValueError as error:
            raise _EvalError(f"{self.name}[{tag}]: {error}") from error


class _GroupCall(_Node):
    __slots__ = ("function", "args")

    def __init__(self, function, args):
        self.function, self.args = function, args

    def value(self, ctx, peratom):
        try:
            return float(ctx.group_function(self.function, list(self.args)))
        except KeyError:
            raise _EvalError(f"unknown group '{self.args[0]}' in "
                             f"{self.function}({','.join(self.args)})") from None


class _Apply(_Node):
    """An operator or math function applied to sub-trees.

    The scalar implementation runs when all operand values are floats, the array one otherwise.
    """

    __slots__ = ("op", "operands")

    def __init__(self, op, operands):
        self.op, self.operands = op, operands

    def value(self, ctx, peratom):
        values = [node.value(ctx, peratom) for node in self.operands]
        if peratom and any(isinstance(v, np.ndarray) for v in values):
            return self.op.array(*values)
        return self.op.scalar(*values)


class _Chain(_Node):
    """A run of left-associative operators of one precedence level, ``a op1 b op2 c ...``, evaluated
    left to right in a loop, so a formula of many terms costs no recursion.  Same order of
    evaluation and the same results as nested two-operand nodes."""

    __slots__ = ("first", "rest")

    def __init__(self, first, rest):
        self.first, self.rest = first, rest

    def value(self, ctx, peratom):
        acc = self.first.value(ctx, peratom)
        for op, node in self.rest:
            value = node.value(ctx, peratom)
            if peratom and (isinstance(acc, np.ndarray) or isinstance(value, np.ndarray)):
                acc = op.array(acc, value)
            else:
                acc = op.scalar(acc, value)
        return acc


# --- tokenizer and parser -------------------------------------------------------------------------

_Token = namedtuple("_Token", "kind text pos")   # kind: 'number', 'name', 'op' or 'end'

_TOKEN = re.compile(r"""
    (?P<number> (?:\d+\.?\d*|\.\d+) (?:[eE][+-]?\d+)? )
  | (?P<name>   [A-Za-z_]\w* )
  | (?P<op>     \|\| | \|\^ | && | == | != | <= | >= | [-+*/%^<>!()\[\],] )
""", re.VERBOSE | re.ASCII)
_SPACE = re.compile(r"\s*")
_REFERENCE = re.compile(r"([cfv])_(\w*)", re.ASCII)
_WORD = re.compile(r"\w+", re.ASCII)


def _tokenize(text):
    tokens = []
    pos = _SPACE.match(text).end()
    while pos < len(text):
        match = _TOKEN.match(text, pos)
        if match is None:
            raise ExpressionError(f"unexpected character '{text[pos]}' at column {pos + 1} "
                                  f"of '{text}'")
        tokens.append(_Token(match.lastgroup, match.group(), pos))
        pos = _SPACE.match(text, match.end()).end()
    tokens.append(_Token("end", "", len(text)))
    return tokens


def _arguments(count):
    return f"{count} argument{'' if count == 1 else 's'}"


class _Parser:
    """Recursive-descent parser over the token list; collects references as it goes."""

    def __init__(self, text):
        self.text = text
        self.tokens = _tokenize(text)
        self.i = 0
        self.depth = 0
        self.references = []

    # token helpers

    def peek(self):
        return self.tokens[self.i]

    def advance(self):
        token = self.tokens[self.i]
        self.i += 1
        return token

    def at(self, *ops):
        token = self.tokens[self.i]
        return token.kind == "op" and token.text in ops

    def fail(self, message, pos):
        raise ExpressionError(f"{message} at column {pos + 1} of '{self.text}'")

    @staticmethod
    def found(token):
        return "end of expression" if token.kind == "end" else f"'{token.text}'"

    def expect(self, op):
        token = self.peek()
        if not self.at(op):
            self.fail(f"expected '{op}' but found {self.found(token)}", token.pos)
        return self.advance()

    # grammar

    def parse(self):
        if self.peek().kind == "end":
            raise ExpressionError(f"empty expression '{self.text}'")
        root = self.expression()
        token = self.peek()
        if token.kind != "end":
            self.fail(f"expected an operator or end of expression but found {self.found(token)}",
                      token.pos)
        return root

    def expression(self, level=0):
        if level == len(_LEVELS):
            return self.unary()
        node = self.expression(level + 1)
        rest = []
        while self.at(*_LEVELS[level]):
            op = _BINARY[self.advance().text]
            rest.append((op, self.expression(level + 1)))
        return _Chain(node, tuple(rest)) if rest else node

    def nested(self, parse, token):
        """``parse()`` one level deeper (a parenthesis, a unary operator, a power, function
        arguments); deeper than MAX_NESTING levels is an error, so parsing and evaluation stay far
        from Python's recursion limit."""
        if self.depth >= MAX_NESTING:
            self.fail(f"formula nested deeper than {MAX_NESTING} levels", token.pos)
        self.depth += 1
        try:
            return parse()
        finally:
            self.depth -= 1

    def unary(self):
        if self.at(*_UNARY):
            token = self.advance()
            return _Apply(_UNARY[token.text], (self.nested(self.unary, token),))
        base = self.primary()
        if self.at("^"):
            token = self.advance()
            return _Apply(_BINARY["^"], (base, self.nested(self.unary, token)))
        return base

    def primary(self):
        token = self.advance()
        if token.kind == "number":
            return _Constant(float(token.text))
        if token.kind == "name":
            reference = _REFERENCE.fullmatch(token.text)
            if reference:
                return self.reference(token, *reference.groups())
            if self.at("("):
                return self.call(token)
            if token.text == "PI":
                return _Constant(math.pi)
            if self.at("["):
                return self.atom_value(token)
            self.references.append(("keyword", token.text, None))
            return _Keyword(token.text)
        if token.kind == "op" and token.text == "(":
            node = self.nested(self.expression, token)
            self.expect(")")
            return node
        self.fail(f"expected a number, name or '(' but found {self.found(token)}", token.pos)

    def reference(self, token, kind, name):
        if not name:
            self.fail(f"expected an ID after '{kind}_'", token.pos + 2)
        index = None
        if self.at("["):
            self.advance()
            number = self.advance()
            if number.kind != "number" or not number.text.isdigit() or int(number.text) < 1:
                self.fail(f"expected a positive integer index but found {self.found(number)}",
                          number.pos)
            index = int(number.text)
            self.expect("]")
        self.references.append((kind, name, index))
        label = token.text if index is None else f"{token.text}[{index}]"
        return _Reference(kind, name, index, label)

    def atom_value(self, token):
        opening = self.advance()
        slot = len(self.references)
        index = self.nested(self.expression, opening)
        closing = self.expect("]")
        if isinstance(index, _Constant):
            if not index.number.is_integer():
                self.fail(f"expected an integer atom ID but found '{_fmt(index.number)}'",
                          opening.pos + 1)
            listed = int(index.number)
        else:
            listed = self.text[opening.pos + 1:closing.pos].strip()
        self.references.insert(slot, ("atom_id", token.text, listed))
        return _AtomValue(token.text, index)

    def call(self, token):
        name = token.text
        if name in _GROUP_FUNCTIONS:
            return self.group_call(token)
        if name not in _FUNCTIONS:
            self.fail(f"unknown function '{name}'", token.pos)
        nargs, op = _FUNCTIONS[name]
        self.advance()
        args = []
        if not self.at(")"):
            args.append(self.nested(self.expression, token))
            while self.at(","):
                self.advance()
                args.append(self.nested(self.expression, token))
        self.expect(")")
        if len(args) != nargs:
            self.fail(f"function '{name}' takes {_arguments(nargs)}, got {len(args)}", token.pos)
        return _Apply(op, tuple(args))

    def group_call(self, token):
        name = token.text
        opening = self.advance()
        while not self.at(")"):
            if self.advance().kind == "end":
                self.fail(f"expected ')' after the arguments of '{name}' but found end of "
                          "expression", len(self.text))
        closing = self.advance()
        args = []                                 # (word, position) pairs
        start = opening.pos + 1
        for piece in self.text[start:closing.pos].split(","):
            args.append((piece.strip(), start + len(piece) - len(piece.lstrip())))
            start += len(piece) + 1
        choices = _GROUP_FUNCTIONS[name]
        nargs = 2 if choices else 1
        if len(args) != nargs:
            self.fail(f"function '{name}' takes {_arguments(nargs)}, got {len(args)}", token.pos)
        group, pos = args[0]
        if not _WORD.fullmatch(group):
            self.fail(f"expected a group ID but found {repr(group) if group else 'nothing'}", pos)
        if choices and args[1][0] not in choices:
            word, pos = args[1]
            self.fail(f"expected one of {', '.join(choices)} but found "
                      f"{repr(word) if word else 'nothing'}", pos)
        words = tuple(word for word, _ in args)
        self.references.append(("group", group, name))
        return _GroupCall(name, words)


# --- public API -----------------------------------------------------------------------------------

class Expression:
    """A parsed formula (an immutable tree).  Parse once, evaluate many times.

    ``Expression(text)`` is the same as ``parse(text)`` and raises :class:`ExpressionError` for a
    malformed formula.
    """

    __slots__ = ("_text", "_root", "_references")

    def __init__(self, text):
        parser = _Parser(text)
        self._root = parser.parse()
        self._text = text
        self._references = tuple(dict.fromkeys(parser.references))

    @property
    def text(self):
        """The formula as given."""
        return self._text

    def __repr__(self):
        return f"Expression({self._text!r})"

    def evaluate(self, ctx, peratom=False):
        """Evaluate against the context ``ctx`` (see the module docstring for its protocol).

        Equal style (``peratom=False``) returns a Python float and raises ExpressionError
        ("per-atom quantity 'x' in an equal-style expression '...'") if any term is per-atom.
        Atom style (``peratom=True``) returns a new 1-D float64 array of length ``ctx.nlocal``;
        scalar results are broadcast.  Evaluation errors (division by zero, domain errors, unknown
        names or IDs, missing atoms) raise ExpressionError.
        """
        try:
            if not peratom:
                return self._root.value(ctx, False)
            with np.errstate(all="ignore"):
                result = self._root.value(ctx, True)
        except _EvalError as error:
            raise ExpressionError(f"{error.message}{error.joiner}'{self._text}'") \
                from error.__cause__
        if isinstance(result, np.ndarray):
            return np.array(result, dtype=np.float64)
        return np.full(ctx.nlocal, result, dtype=np.float64)

    def references(self):
        """The references in the formula as ``(kind, name, index)`` tuples, in order of first
        appearance and without repeats, so that callers can validate them before a run.

        ``('c'|'f'|'v', ID, index-or-None)`` for compute, fix and variable references;
        ``('keyword', name, None)`` for bare names; ``('atom_id', name, index)`` for ``name[...]``,
        where index is the int for an integer literal and otherwise the bracketed source text
        (references inside it are listed too); ``('group', group-ID, function-name)`` for group
        functions.
        """
        return list(self._references)


def parse(text):
    """Parse a formula into an :class:`Expression`; raises :class:`ExpressionError`."""
    return Expression(text)


def evaluate(text, ctx, peratom=False):
    """Parse and evaluate in one go: ``parse(text).evaluate(ctx, peratom)``."""
    return parse(text).evaluate(ctx, peratom)
