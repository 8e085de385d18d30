"""Thermo output: the column header, one row every N steps and on the last step, and the
end-of-run summary, laid out like LAMMPS's so that existing log parsers read it.

Values are computed collectively (every rank takes part in the reductions); rank 0 prints.
"""

import re
import time

import numpy as np

from ..deck import formats
from ..deck.context import SimContext, compute_value
from ..deck.expression import ExpressionError
from ..errors import DeckError, NotImplementedInPshell
from . import thermo_keywords as tk

STYLE_ONE = ["step", "temp", "epair", "emol", "etotal", "press"]
STYLE_YAML = ["step", "temp", "ke", "pe", "ebond", "eangle", "edihed", "eimp", "evdwl", "ecoul", "elong", "press"]
LINES = ("one", "yaml")          # thermo_modify line: one row per line, or LAMMPS's YAML block
REF = re.compile(r"^([cfv])_([A-Za-z0-9_]+)(?:\[(\d+)\])?$")


def c_format(fmt, value):
    """Apply a C printf-style format (``%.15g``, ``%10d``) to a number."""
    try:
        if re.search(r"%[-+ 0#]*\d*[di]", fmt):
            return fmt % int(round(value))
        return fmt % value
    except (TypeError, ValueError) as e:
        raise DeckError(f"thermo_modify format '{fmt}' cannot format {value!r}: {e}") from None


class Thermo:
    """``thermo``, ``thermo_style`` and ``thermo_modify`` settings and output."""

    def __init__(self, sim):
        self.sim = sim
        self.every = 0
        self.keywords = list(STYLE_ONE)
        self._modify_defaults()
        self.last_row = None        # (wall time, step, time) of the previous row, for tpcpu/spcpu
        self.last_values = {}       # {column header: value} of the last row printed (Python API)

    def _modify_defaults(self):
        """thermo_modify's settings as LAMMPS's new Thermo object has them (a thermo_style command
        replaces that object, so it restores every one of them)."""
        self.line = "one"
        self.norm = self.sim.units.style == "lj"
        self.norm_set = False
        self.format_line = None
        self.format_int = None
        self.format_float = None
        self.format_col = {}
        self.flush = False
        self.sim.lost = self.sim.lost_bond = "error"

    def set_style(self, args):
        if not args:
            raise DeckError("thermo_style: expected one, multi or custom")
        if args[0] in ("one", "yaml"):
            if len(args) > 1:
                raise DeckError(f"thermo_style {args[0]}: takes no keywords (use custom)")
            self.keywords = list(STYLE_ONE if args[0] == "one" else STYLE_YAML)
        elif args[0] == "custom":
            if len(args) < 2:
                raise DeckError("thermo_style custom: expected at least one keyword")
            for kw in args[1:]:
                if kw not in tk.KEYWORDS and not REF.match(kw):
                    raise DeckError(f"thermo_style custom: unknown keyword '{kw}'")
            self.keywords = list(args[1:])
        elif args[0] == "multi":
            raise NotImplementedInPshell("thermo_style multi", "use one, yaml or custom")
        else:
            raise DeckError(f"thermo_style: expected one, yaml or custom, got '{args[0]}'")
        self._modify_defaults()
        self.line = "yaml" if args[0] == "yaml" else "one"

    def modify(self, args):
        i = 0
        while i < len(args):
            kw = args[i]
            if kw == "norm":
                self.norm = _yesno(args, i, "thermo_modify norm")
                self.norm_set = True
                i += 2
            elif kw == "flush":
                self.flush = _yesno(args, i, "thermo_modify flush")
                i += 2
            elif kw == "format":
                if i + 2 >= len(args) + 1 or i + 1 >= len(args):
                    raise DeckError("thermo_modify format: expected line|int|float|N and a format")
                what = args[i + 1]
                if what == "none":
                    self.format_line = self.format_int = self.format_float = None
                    self.format_col = {}
                    i += 2
                    continue
                if i + 2 >= len(args):
                    raise DeckError(f"thermo_modify format {what}: expected a format string")
                fmt = args[i + 2]
                where = f"thermo_modify format {what}"
                if what == "line":
                    self.format_line = formats.check_line_format(fmt, where, len(self.keywords))
                elif what == "int":
                    self.format_int = formats.check_column_format(fmt, where)
                elif what == "float":
                    self.format_float = formats.check_column_format(fmt, where)
                elif what.isdigit():
                    col = formats.check_column_number(what, where, len(self.keywords))
                    self.format_col[col] = formats.check_column_format(fmt, where)
                else:
                    raise DeckError(f"thermo_modify format: expected line, int, float, N or none, got '{what}'")
                i += 3
            elif kw == "line":
                if i + 1 >= len(args) or args[i + 1] not in LINES + ("multi",):
                    raise DeckError("thermo_modify line: expected one or yaml")
                if args[i + 1] == "multi":
                    raise NotImplementedInPshell("thermo_modify line multi", "use one or yaml")
                self.line = args[i + 1]
                i += 2
            elif kw in ("lost", "lost/bond"):
                if i + 1 >= len(args) or args[i + 1] not in ("error", "warn", "ignore"):
                    raise DeckError(f"thermo_modify {kw}: expected error, warn or ignore")
                setattr(self.sim, "lost" if kw == "lost" else "lost_bond", args[i + 1])
                i += 2
            elif kw in ("warn", "temp", "press", "every"):
                raise NotImplementedInPshell(f"thermo_modify {kw}")
            else:
                raise DeckError(f"thermo_modify: unknown keyword '{kw}'")

    # ---- evaluation -----------------------------------------------------------------------------------
    def validate(self):
        """Check that every referenced compute, fix and variable exists (at run set-up)."""
        sim = self.sim
        for kw in self.keywords:
            m = REF.match(kw)
            if not m:
                continue
            kind, name, _ = m.groups()
            if kind == "c" and name not in sim.computes:
                raise DeckError(f"thermo keyword {kw}: no compute with ID '{name}'")
            if kind == "f" and sim.fix_by_id(name) is None:
                raise DeckError(f"thermo keyword {kw}: no fix with ID '{name}'")
            if kind == "v":
                try:
                    sim.variables.get(name)
                except KeyError:
                    raise DeckError(f"thermo keyword {kw}: no variable '{name}'") from None

    def values(self):
        """Current values of all columns (collective)."""
        return [self.value_of(kw) for kw in self.keywords]

    def value_of(self, kw):
        """Current value of one thermo keyword ``kw`` (a keyword of :mod:`thermo_keywords`, ``c_ID``,
        ``c_ID[i]``, ``f_ID``, ``f_ID[i]`` or ``v_name``) as a thermo column would print it, extensive
        values normalised under ``thermo_modify norm yes`` (collective; same on all ranks)."""
        sim = self.sim
        m = REF.match(kw)
        if m is None:
            try:
                return tk.value(sim, kw, self.norm)
            except KeyError:
                raise DeckError(f"unknown thermo keyword '{kw}'") from None
        kind, name, idx = m.groups()
        idx = int(idx) if idx else None
        if kind == "c":
            c = sim.computes.get(name)
            if c is None:
                raise DeckError(f"thermo keyword {kw}: no compute with ID '{name}'")
            v = compute_value(sim, c, idx)
            if isinstance(v, np.ndarray):
                raise DeckError(f"thermo keyword {kw}: compute {name} gives per-atom values, not a global one")
            if c.extensive and self.norm and sim.natoms:
                v /= sim.natoms
            return v
        if kind == "f":
            fix = sim.fix_by_id(name)
            if fix is None:
                raise DeckError(f"thermo keyword {kw}: no fix with ID '{name}'")
            v = fix.value(sim, idx)
            extensive = getattr(fix, "extensive_value", None)     # fix ave/time of an extensive compute
            if extensive is not None and extensive(sim, idx) and self.norm and sim.natoms:
                v /= sim.natoms
            return v
        try:
            v = sim.variables.evaluate(name, SimContext(sim))
        except KeyError:
            raise DeckError(f"thermo keyword {kw}: no variable '{name}'") from None
        except ExpressionError as e:
            raise DeckError(f"thermo keyword {kw}: {e}") from None
        if isinstance(v, np.ndarray):
            raise DeckError(f"thermo keyword {kw}: atom-style variable cannot be printed by thermo")
        return v

    def _is_int(self, kw):
        return kw in tk.INT_KEYWORDS

    def header(self):
        """Column names (``one``), or the start of LAMMPS's YAML block (``yaml``)::

            ---
            keywords: ['Step', 'Temp', ]
            data:
        """
        self.last_row = None
        names = [tk.HEADERS.get(kw, kw) for kw in self.keywords]
        if self.line == "yaml":
            self.sim.out.print("---\nkeywords: [" + "".join(f"'{n}', " for n in names) + "]\ndata:")
            return
        cols = [f"{n:^10} " if self._is_int(kw) else f"{n:^14} " for kw, n in zip(self.keywords, names)]
        self.sim.out.print("".join(cols).rstrip())

    def footer(self):
        """End of a run's thermo block: ``...`` closes the YAML document (nothing for ``one``)."""
        if self.line == "yaml":
            self.sim.out.print("...")

    def row(self):
        """One row of values (collective; rank 0 prints).  ``yaml``: ``  - [v1, v2, ]`` with LAMMPS's
        YAML defaults %d and %.15g unless thermo_modify format says otherwise."""
        vals = self.values()
        yaml = self.line == "yaml"
        parts = []
        for k, (kw, v) in enumerate(zip(self.keywords, vals)):
            fmt = self.format_col.get(k + 1)
            if fmt is None and self.format_line is not None and k < len(self.format_line):
                fmt = self.format_line[k]
            if fmt is None:
                fmt = self.format_int if self._is_int(kw) else self.format_float
            if fmt is None and yaml:
                fmt = "%d" if self._is_int(kw) else "%.15g"
            if fmt is not None:
                parts.append(c_format(fmt, v) + (", " if yaml else " "))
            elif self._is_int(kw):
                parts.append(f"{int(v):10d} ")
            else:
                parts.append(f"{v:<14.8g} ")
        text = "  - [" + "".join(parts) + "]" if yaml else "".join(parts).rstrip()
        self.sim.out.print(text)
        self.last_values = {tk.HEADERS.get(kw, kw): v for kw, v in zip(self.keywords, vals)}
        self.last_row = (time.perf_counter(), self.sim.step, self.sim.time)
        if self.flush:
            self.sim.out.flush()
        self.sim.out.raise_faults()

    def due(self, step):
        """True if a row is printed at ``step`` (every N steps, plus first and last of the run)."""
        sim = self.sim
        return step == sim.run_first or step == sim.run_last or (self.every > 0 and step % self.every == 0)


def _yesno(args, i, what):
    if i + 1 >= len(args) or args[i + 1] not in ("yes", "no"):
        raise DeckError(f"{what}: expected yes or no")
    return args[i + 1] == "yes"
