"""Deck variables (the ``variable`` command) and ``$`` substitution.

Same on all ranks.  Styles:

* ``index V1 V2 ...`` -- a list of strings, the first is current; a later definition of an existing
  index variable is ignored (so ``-var`` on the command line overrides the deck, as in LAMMPS).
* ``loop N [pad]`` / ``loop N1 N2 [pad]`` -- like index with values 1..N or N1..N2 (``pad``: zero-padded to
  one width); also ignored if it exists.
* ``next NAME ...`` moves index and loop variables on; an exhausted one is deleted.
* ``string TEXT`` -- one string, may be redefined.
* ``equal EXPR`` -- a formula evaluated when used (global value).
* ``atom EXPR`` -- a per-atom formula evaluated when used (rank-local array over owned atoms).
* ``internal VALUE`` -- a number, may be redefined.
* ``NAME delete`` removes a variable.
"""

from ..errors import DeckError, NotImplementedInPshell
from .expression import ExpressionError, parse
from .limits import MAX_VARIABLE_DEPTH

MAX_LOOP = 2**31 - 1

LAMMPS_ONLY_STYLES = ("world", "universe", "uloop", "getenv", "file", "atomfile", "python", "timer",
                      "vector", "format")


class Variable:
    def __init__(self, name, style, values=None, expr=None):
        self.name = name
        self.style = style
        self.values = values or []
        self.which = 0
        self.expr = expr


class Variables:
    """All variables of the deck; evaluation goes through an expression context (collective for
    formulas that reduce over atoms)."""

    def __init__(self, cmdline=None):
        self.table = {}
        self.active = []      # names of the variables being evaluated, outermost first
        for name, value in (cmdline or {}).items():
            values = value if isinstance(value, (list, tuple)) else [value]
            self.table[name] = Variable(name, "index", list(values))

    def define(self, args):
        """The ``variable`` command, ``args`` after the command word."""
        if not args:
            raise DeckError("variable: expected a name and a style")
        name = args[0]
        if not name.replace("_", "a").isalnum():
            raise DeckError(f"variable: name '{name}' must be letters, digits and underscores")
        if len(args) == 2 and args[1] == "delete":
            self.table.pop(name, None)
            return
        if len(args) < 2:
            raise DeckError(f"variable {name}: expected a style (index, loop, string, equal, atom, internal)")
        style, rest = args[1], args[2:]
        old = self.table.get(name)
        if style in ("index", "loop"):
            if old is not None:
                return
            if style == "index":
                if not rest:
                    raise DeckError(f"variable {name} index: expected at least one value")
                self.table[name] = Variable(name, "index", list(rest))
            else:
                self.table[name] = Variable(name, "index", loop_values(name, rest))
            return
        if old is not None and old.style != style:
            raise DeckError(f"variable {name}: cannot redefine a(n) {old.style} variable as {style}")
        if style == "string":
            if len(rest) != 1:
                raise DeckError(f"variable {name} string: expected one value (quote it if it has spaces), "
                                f"got {len(rest)}")
            self.table[name] = Variable(name, "string", [rest[0]])
        elif style in ("equal", "atom"):
            if not rest:
                raise DeckError(f"variable {name} {style}: expected a formula")
            text = " ".join(rest)
            try:
                expr = parse(text)
            except ExpressionError as e:
                raise DeckError(f"variable {name}: {e}") from None
            self.table[name] = Variable(name, style, expr=expr)
        elif style == "internal":
            if len(rest) != 1:
                raise DeckError(f"variable {name} internal: expected one number")
            try:
                value = float(rest[0])
            except ValueError:
                raise DeckError(f"variable {name} internal: expected a number, got '{rest[0]}'") from None
            self.table[name] = Variable(name, "internal", [value])
        elif style in LAMMPS_ONLY_STYLES:
            raise NotImplementedInPshell(f"variable style {style}")
        else:
            raise DeckError(f"variable {name}: unknown style '{style}' (expected index, loop, string, "
                            f"equal, atom or internal)")

    def next(self, names):
        """The ``next`` command: move each index/loop variable in ``names`` to its next value.  A
        variable with no values left is deleted; returns True if any was (the deck then skips its next
        ``jump``, which ends a loop)."""
        if not names:
            raise DeckError("next: expected one or more variable names")
        exhausted = False
        for name in names:
            var = self.table.get(name)
            if var is None:
                raise DeckError(f"next: no variable '{name}'")
            if var.style != "index":
                raise DeckError(f"next: variable '{name}' is {var.style}-style; next works on index and loop "
                                f"variables")
        for name in names:
            var = self.table[name]
            var.which += 1
            if var.which >= len(var.values):
                del self.table[name]
                exhausted = True
        return exhausted

    def get(self, name):
        if name not in self.table:
            raise KeyError(name)
        return self.table[name]

    def evaluate(self, name, ctx):
        """Value of a variable for an expression: float (index/string/internal/equal) or per-atom
        array (atom).  Raises KeyError if undefined, ExpressionError if it refers to itself (directly
        or through other variables) or variables nest deeper than MAX_VARIABLE_DEPTH."""
        var = self.get(name)
        if name in self.active:
            chain = self.active[self.active.index(name):] + [name]
            raise ExpressionError(f"circular reference {' -> '.join(chain)} (a variable may not refer to itself)")
        if len(self.active) >= MAX_VARIABLE_DEPTH:
            raise ExpressionError(f"variables nested deeper than {MAX_VARIABLE_DEPTH} levels "
                                  f"({self.active[0]} -> ... -> {self.active[-1]} -> {name})")
        self.active.append(name)
        try:
            return self._value(var, ctx)
        finally:
            self.active.pop()

    @staticmethod
    def _value(var, ctx):
        if var.style == "equal":
            return var.expr.evaluate(ctx, peratom=False)
        if var.style == "atom":
            return var.expr.evaluate(ctx, peratom=True)
        if var.style == "internal":
            return var.values[0]
        text = var.values[var.which]
        try:
            return float(text)
        except ValueError:
            try:
                return parse(text).evaluate(ctx)
            except ExpressionError:
                raise ExpressionError(f"variable '{var.name}' holds '{text}', not a number") from None

    def as_text(self, name, ctx):
        """Text substituted for ``$name`` / ``${name}``."""
        var = self.get(name)
        if var.style in ("index", "string"):
            return var.values[var.which]
        if var.style == "atom":
            raise DeckError(f"cannot substitute atom-style variable '{name}' into a command")
        return format_number(self.evaluate(name, ctx))


def loop_values(name, rest):
    """Values of ``variable NAME loop N [pad]`` (1..N) or ``loop N1 N2 [pad]`` (N1..N2), as strings;
    ``pad`` zero-pads them to the width of the last one, as LAMMPS does."""
    pad = bool(rest) and rest[-1] == "pad"
    nums = rest[:-1] if pad else rest
    if len(nums) not in (1, 2) or not all(w.isdigit() for w in nums):
        raise DeckError(f"variable {name} loop: expected N or N1 N2 (positive integers) and optionally pad, "
                        f"got '{' '.join(rest)}'")
    lo, hi = (1, int(nums[0])) if len(nums) == 1 else (int(nums[0]), int(nums[1]))
    if lo < 1 or hi < lo:
        raise DeckError(f"variable {name} loop: expected 1 <= N1 <= N2, got {lo} {hi}")
    if hi > MAX_LOOP:
        raise DeckError(f"variable {name} loop: {hi} is more than the limit {MAX_LOOP} (2^31 - 1, as in LAMMPS)")
    return LoopValues(lo, hi, len(str(hi)) if pad else 0)


class LoopValues:
    """The values of a ``loop`` variable, lo .. hi as strings zero-padded to ``width``, made when asked
    for (a ``loop 1000000000`` costs no memory).  Supports ``len()`` and indexing like a list."""

    def __init__(self, lo, hi, width):
        self.lo, self.hi, self.width = lo, hi, width

    def __len__(self):
        return self.hi - self.lo + 1

    def __getitem__(self, k):
        if not 0 <= k < len(self):
            raise IndexError(k)
        return str(self.lo + k).zfill(self.width)


def format_number(value):
    """Numbers substituted into commands, formatted as LAMMPS does (%.15g)."""
    return f"{value:.15g}"


def variable_style(sim, name, allowed, what):
    """The style of deck variable ``name`` (without ``v_``), which must be one of ``allowed``
    (e.g. ``("equal",)``); a one-line DeckError naming ``what`` (the command) otherwise.  Same on
    all ranks."""
    try:
        style = sim.variables.get(name).style
    except KeyError:
        raise DeckError(f"{what}: variable '{name}' does not exist") from None
    if style not in allowed:
        raise DeckError(f"{what}: variable '{name}' must be {' or '.join(allowed)}-style, it is {style}-style")
    return style


def evaluate_variable(sim, name, ctx, what):
    """Value of variable ``name`` in context ``ctx``: a float (equal-style, global, same on all
    ranks) or a float array over the owned atoms (atom-style, rank-local); a formula error becomes a
    one-line DeckError naming ``what``."""
    try:
        return sim.variables.evaluate(name, ctx)
    except ExpressionError as e:
        raise DeckError(f"{what}: {e}") from None
