"""C printf-style formats of thermo and dump columns (``thermo_modify format``, ``dump_modify
format``), checked when the command runs rather than at the first row written.

A column format holds exactly one conversion of a number, ``%[flags][width][.precision]C`` with C
one of ``d i`` (integers) or ``e E f F g G`` (floats), and optionally ``h``, ``l`` or ``L`` before C
(ignored); text around it is kept and ``%%`` is a literal percent sign.  Either kind of conversion
may be used for either kind of column (an integer conversion prints the value rounded).  ``%s``,
``%c``, ``%x``, a ``*`` width, a width or precision above 1000 and two conversions in one column are
errors.
"""

import re

from ..errors import DeckError

CONVERSION = re.compile(r"%(?:%|(?P<spec>[-+ 0#]*(?P<width>\d+|\*)?(?:\.(?P<prec>\d+|\*)?)?[hlL]?)(?P<conv>.?))")
NUMBER_CONVERSIONS = "diEeFfGg"
MAX_WIDTH = 1000     # field width and precision: more is a mistake (and %.99999999999f cannot be printed)
EXPECTED = "one conversion such as %d, %10.4f, %-12.6e or %g"


def check_column_format(fmt, what):
    """Return ``fmt`` if it is a valid format for one column, else raise DeckError naming ``what``
    (e.g. "thermo_modify format float") and the fault."""
    conversions = [m for m in CONVERSION.finditer(fmt) if m.group(0) != "%%"]
    if not conversions:
        raise DeckError(f"{what} '{fmt}' has no conversion: expected {EXPECTED}")
    if len(conversions) > 1:
        raise DeckError(f"{what} '{fmt}' has {len(conversions)} conversions: expected {EXPECTED} per column")
    m = conversions[0]
    if "*" in m.group("spec"):
        raise DeckError(f"{what} '{fmt}': a '*' width or precision is not supported: expected {EXPECTED}")
    for part in ("width", "prec"):
        if m.group(part) and m.group(part) != "*" and int(m.group(part)) > MAX_WIDTH:
            name = "width" if part == "width" else "precision"
            raise DeckError(f"{what} '{fmt}': {name} {m.group(part)} is more than {MAX_WIDTH}")
    conv = m.group("conv")
    if not conv or conv not in NUMBER_CONVERSIONS:
        shown = f"%{conv}" if conv else "a '%' at the end"
        raise DeckError(f"{what} '{fmt}': {shown} cannot print a number: expected {EXPECTED}")
    try:
        fmt % (1 if conv in "di" else 1.0)
    except (TypeError, ValueError) as e:
        raise DeckError(f"{what} '{fmt}': {e}: expected {EXPECTED}") from None
    return fmt


def check_line_format(text, what, ncolumns=None):
    """The words of a ``format line`` string, each a valid column format; more words than
    ``ncolumns`` (when known) is an error.  Returns the list of words."""
    words = text.split()
    if not words:
        raise DeckError(f"{what}: expected one format per column, got an empty string")
    for k, word in enumerate(words, 1):
        check_column_format(word, f"{what} (column {k})")
    if ncolumns is not None and len(words) > ncolumns:
        raise DeckError(f"{what} '{text}' has {len(words)} formats for {ncolumns} columns")
    return words


def check_column_number(word, what, ncolumns=None):
    """The column number N of ``format N FMT``: an integer 1..ncolumns (ncolumns when known)."""
    n = int(word)
    if n < 1 or (ncolumns is not None and n > ncolumns):
        limit = f"1..{ncolumns}" if ncolumns is not None else ">= 1"
        raise DeckError(f"{what}: column {word} is out of range {limit}")
    return n
