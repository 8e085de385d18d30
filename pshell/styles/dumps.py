"""Dumps in LAMMPS text format (OVITO and LAMMPS tools read them): ``custom`` (per atom) and
``local`` (per bond or per broken-bond record).  Data are gathered to rank 0, which writes.

``dump ID group custom N FILE field ...`` / ``dump ID group local N FILE field ...``; a ``*`` in FILE
becomes the step (one file per snapshot), otherwise snapshots are appended to one file.
``dump_modify ID sort id|off``, ``format float|int|line|N FMT``, ``header yes|no``, ``first yes|no``,
``every N``, ``flush yes|no``, ``append yes|no``, ``time yes|no`` (an ``ITEM: TIME`` line with the
simulation time before each ``ITEM: TIMESTEP``) and ``units yes|no`` (``ITEM: UNITS`` and the unit
style at the top of each file), as LAMMPS writes them.

The dump file (the name with ``*``, if any, as given) is claimed at the dump command (a directory
or an unwritable place is an error there; a second run writing it is refused: see
:mod:`pshell.io.outfiles`).  A snapshot that cannot be written (ENOSPC, EDQUOT, EIO) is cut off
again, so the file keeps only complete snapshots, and the run stops with one line naming the file,
the step and the last complete snapshot.
"""

import os
import re

import numpy as np

from ..deck import formats
from ..deck.args import to_int, yes_no
from ..deck.context import PERATOM, SimContext, check_column, compute_value
from ..deck.expression import ExpressionError
from ..errors import DeckError, NotImplementedInPshell, RunError
from .base import register

REF = re.compile(r"^([cfv])_([A-Za-z0-9_]+)(?:\[(\d+|\*)\])?$")
INT_FIELDS = {"id", "type", "ix", "iy", "iz", "proc", "index"}


class Dump:
    """Common settings and the writing of one snapshot (rank 0)."""

    default_float = "%g"
    min_fields = 1

    def __init__(self, sim, did, group, args):
        if len(args) < 2 + self.min_fields:
            raise DeckError(f"dump {did}: expected N FILE{' and at least one field' if self.min_fields else ''}")
        self.id = did
        self.group = group
        self.groupbit = sim.groups.bit(group)
        self.every = to_int(args[0], "dump interval")
        if self.every < 1:
            raise DeckError(f"dump {did}: interval must be >= 1, got {self.every}")
        self.file = args[1]
        self.fields = list(args[2:])
        self.sort = False
        self.header = True
        self.first = False
        self.flush = True
        self.append = False
        self.time_header = False
        self.units_header = False
        self.format_float = None
        self.format_int = None
        self.format_line = None
        self.format_col = {}
        self.last_step = -1
        self._opened = False
        self.last_complete = None      # step of the last snapshot known complete in the file (rank 0)
        sim.out.claims.claim(self.file, f"dump {did}")

    def modify(self, args):
        i = 0
        while i < len(args):
            kw = args[i]
            if i + 1 >= len(args):
                raise DeckError(f"dump_modify {self.id}: keyword '{kw}' needs a value")
            val = args[i + 1]
            if kw == "sort":
                if val == "id":
                    self.sort = True
                elif val == "off":
                    self.sort = False
                else:
                    raise NotImplementedInPshell(f"dump_modify sort {val}", "supported: id, off")
                i += 2
            elif kw == "format":
                if val == "none":
                    self.format_float = self.format_int = self.format_line = None
                    self.format_col = {}
                    i += 2
                    continue
                if i + 2 >= len(args):
                    raise DeckError(f"dump_modify {self.id} format {val}: expected a format string")
                fmt = args[i + 2]
                where = f"dump_modify {self.id} format {val}"
                ncol = None if any("[*]" in f for f in self.fields) else len(self.fields)
                if val == "float":
                    self.format_float = formats.check_column_format(fmt, where)
                elif val == "int":
                    self.format_int = formats.check_column_format(fmt, where)
                elif val == "line":
                    self.format_line = formats.check_line_format(fmt, where, ncol)
                elif val.isdigit():
                    self.format_col[formats.check_column_number(val, where, ncol)] = formats.check_column_format(fmt, where)
                else:
                    raise DeckError(f"dump_modify format: expected float, int, line or N, got '{val}'")
                i += 3
            elif kw in ("header", "first", "flush", "append"):
                setattr(self, kw, yes_no(val, f"dump_modify {kw}"))
                i += 2
            elif kw in ("time", "units"):
                setattr(self, f"{kw}_header", yes_no(val, f"dump_modify {kw}"))
                i += 2
            elif kw == "every":
                if val.startswith("v_"):
                    raise NotImplementedInPshell("dump_modify every v_name (a variable interval)",
                                                 "give the interval as a number")
                self.every = to_int(val, "every")
                if self.every < 1:
                    raise DeckError("dump_modify every must be >= 1")
                i += 2
            else:
                raise NotImplementedInPshell(f"dump_modify {kw}")

    def init(self, sim):
        """At run set-up (and before a write_dump): resolve references to computes and fixes, which
        may be defined after the dump (collective)."""

    def due(self, sim):
        on_grid = sim.step % self.every == 0 or (self.first and sim.step == sim.run_first)
        return on_grid and sim.step != self.last_step

    def column_formats(self):
        fmts = []
        for k, f in enumerate(self.fields):
            fmt = self.format_col.get(k + 1)
            if fmt is None and self.format_line is not None and k < len(self.format_line):
                fmt = self.format_line[k]
            if fmt is None:
                fmt = (self.format_int or "%d") if f in INT_FIELDS else (self.format_float or self.default_float)
            fmts.append(fmt)
        return fmts

    def write(self, sim):
        """Gather and write one snapshot (collective)."""
        self.last_step = sim.step
        data = self.gather(sim)
        sim.par.root_io(lambda: self._write_snapshot(sim, data), f"dump {self.id}", RunError)

    def _write_snapshot(self, sim, data):
        """Rank 0: write the snapshot; on a failure cut the file back to its last complete snapshot
        and raise OSError with the one-line story."""
        fname = self.file.replace("*", str(sim.step))
        new_file = not self._opened or "*" in self.file
        mode = "a" if (self._opened and "*" not in self.file) or (self.append and not self._opened) else "w"
        size0 = os.path.getsize(fname) if mode == "a" and os.path.exists(fname) else 0
        try:
            self._write_text(sim, data, fname, mode, new_file)
        except OSError as e:
            try:
                if mode == "a":
                    os.truncate(fname, size0)
                else:
                    os.unlink(fname)
            except OSError:
                pass
            reason = e.strerror or str(e)
            if "*" in self.file:
                safe = "the snapshot's file was removed; the files of earlier steps are complete"
            elif mode == "a":
                last = f"through step {self.last_complete}" if self.last_complete is not None else "before this run"
                safe = f"the file was cut back to its complete snapshots ({last})"
            else:
                safe = "the partial file was removed"
            raise OSError(e.errno, f"cannot write '{fname}' at step {sim.step} ({reason}); {safe}") from None
        self._opened = True
        if "*" not in self.file:
            self.last_complete = sim.step

    def _write_text(self, sim, data, fname, mode, new_file):
        """Rank 0: append (or write) the snapshot ``data`` to ``fname``."""
        fmts = self.column_formats()
        box = sim.box
        bnd = " ".join("".join(b) for b in box.boundary)
        with open(fname, mode) as fh:
            if self.header:
                if self.units_header and new_file:
                    fh.write(f"ITEM: UNITS\n{sim.units.style}\n")
                if self.time_header:
                    fh.write(f"ITEM: TIME\n{sim.time:.16g}\n")
                fh.write(f"ITEM: TIMESTEP\n{sim.step}\n")
                fh.write(f"ITEM: {self.count_label}\n{len(data)}\n")
                fh.write(f"ITEM: BOX BOUNDS {bnd}\n")
                for d in range(3):
                    fh.write(f"{box.lo[d]:-1.16e} {box.hi[d]:-1.16e}\n")
                fh.write(f"ITEM: {self.rows_label} {' '.join(self.fields)}\n")
            if len(data):
                fh.write(format_rows(fmts, data, self.row_trailer))


def expand_wildcards(sim, fields, local):
    """``c_ID[*]`` / ``f_ID[*]`` -> one field per column, as LAMMPS writes them in the header.  Called
    when a run starts, so the compute or fix may be defined later in the deck than the dump (a
    ``store/local`` fix exists only once its bond style is set)."""
    out = []
    for f in fields:
        m = REF.match(f)
        if not m or m.group(3) != "*":
            out.append(f)
            continue
        kind, name = m.group(1), m.group(2)
        obj = sim.computes.get(name) if kind == "c" else sim.fix_by_id(name)
        if obj is None:
            raise DeckError(f"{f}: no {'compute' if kind == 'c' else 'fix'} with ID '{name}'")
        ncol = obj.local_cols if local else getattr(obj, "peratom_cols", 0)
        if ncol:
            out.extend(f"{kind}_{name}[{k}]" for k in range(1, ncol + 1))
        else:
            out.append(f"{kind}_{name}")
    return out


INT_FORMAT = re.compile(r"%[-+ 0#]*\d*[di]$")


def format_rows(fmts, data, trailer=""):
    """Text of ``data`` (rows, ncol floats) with one C format per column, one line per row.

    Integer formats get the values as ints.  Formatting goes through one ``%`` per row over Python
    lists, several times faster than formatting value by value."""
    line = " ".join(fmts) + trailer + "\n"
    int_cols = [k for k, f in enumerate(fmts) if INT_FORMAT.search(f)]
    if int_cols:
        obj = data.astype(object)
        for k in int_cols:
            obj[:, k] = np.rint(data[:, k]).astype(np.int64).tolist()
        rows = obj.tolist()
    else:
        rows = data.tolist()
    return "".join(line % tuple(r) for r in rows)


def _gather_matrix(sim, mat):
    """Gather a rank-local float matrix (rows, ncol) to rank 0 in rank order."""
    ncol = mat.shape[1]
    dt = np.dtype([("v", np.float64, (ncol,))]) if ncol else np.dtype([("v", np.float64, (1,))])
    rows = np.zeros(len(mat), dtype=dt)
    if ncol:
        rows["v"] = mat
    out = sim.par.gather_rows(rows)
    return None if out is None else out["v"].reshape(len(out), max(ncol, 1))[:, :ncol]


@register("dump", "custom")
class DumpCustom(Dump):
    """Per-atom snapshot of the group."""

    count_label = "NUMBER OF ATOMS"
    rows_label = "ATOMS"
    row_trailer = ""

    def __init__(self, sim, did, group, args):
        super().__init__(sim, did, group, args)
        self.requested = list(self.fields)
        for f in self.fields:
            if f not in PERATOM and f != "proc" and not REF.match(f):
                raise DeckError(f"dump {did} {self.style}: unknown field '{f}'")

    def init(self, sim):
        self.fields = expand_wildcards(sim, self.requested, local=False)

    def columns(self, sim):
        p = sim.particles
        n = p.nlocal
        ctx = None
        cols = []
        for f in self.fields:
            if f == "proc":
                cols.append(np.full(n, float(sim.par.rank)))
                continue
            if f in PERATOM:
                cols.append(PERATOM[f](p, sim.box, n))
                continue
            kind, name, idx = REF.match(f).groups()
            if kind == "c":
                if name not in sim.computes:
                    raise DeckError(f"dump {self.id}: no compute with ID '{name}'")
                c = sim.computes[name]
                if idx == "*":
                    arr = c.peratom(sim)
                    cols.extend(arr.T if arr.ndim == 2 else [arr])
                    continue
                v = compute_value(sim, c, int(idx) if idx else None)
            elif kind == "f":
                fix = sim.fix_by_id(name)
                if fix is None:
                    raise DeckError(f"dump {self.id}: no fix with ID '{name}'")
                check_column(fix, kind, int(idx) if idx not in (None, "*") else None, "peratom", f"dump {self.id}")
                v = fix.peratom(sim)
                if v.ndim == 2:
                    v = v[:, int(idx) - 1] if idx and idx != "*" else v[:, 0]
            else:
                ctx = ctx or SimContext(sim)
                try:
                    v = sim.variables.evaluate(name, ctx)
                except ExpressionError as e:
                    raise DeckError(f"dump {self.id}: {e}") from None
            if not isinstance(v, np.ndarray):
                v = np.full(n, float(v))
            cols.append(np.asarray(v, dtype=np.float64))
        return np.stack(cols, axis=1) if cols else np.zeros((n, 0))

    def gather(self, sim):
        p = sim.particles
        n = p.nlocal
        sel = (p.mask[:n] & self.groupbit) != 0
        mat = self.columns(sim)[sel]
        tags = p.tag[:n][sel].astype(np.float64)
        full = _gather_matrix(sim, np.column_stack([tags, mat]))
        if full is None:
            return None
        if self.sort:
            full = full[np.argsort(full[:, 0], kind="stable")]
        return full[:, 1:]


@register("dump", "local")
class DumpLocal(Dump):
    """Local rows (bonds, broken-bond records) from computes and fixes with local output."""

    count_label = "NUMBER OF ENTRIES"
    rows_label = "ENTRIES"
    row_trailer = " "

    def __init__(self, sim, did, group, args):
        super().__init__(sim, did, group, args)
        self.requested = list(self.fields)
        for f in self.fields:
            if f != "index" and not REF.match(f):
                raise DeckError(f"dump {did} local: unknown field '{f}' (expected index, c_ID[i] or f_ID[i])")

    def init(self, sim):
        self.fields = expand_wildcards(sim, self.requested, local=True)

    def gather(self, sim):
        cols = []
        nrow = None
        for f in self.fields:
            if f == "index":
                cols.append(None)
                continue
            kind, name, idx = REF.match(f).groups()
            if kind == "c":
                obj = sim.computes.get(name)
                if obj is None or not obj.has_local:
                    raise DeckError(f"dump {self.id}: compute '{name}' does not exist or has no local output")
            elif kind == "f":
                obj = sim.fix_by_id(name)
                if obj is None:
                    raise DeckError(f"dump {self.id}: no fix with ID '{name}'")
            else:
                raise DeckError(f"dump {self.id} local: variables have no local values")
            check_column(obj, kind, int(idx) if idx not in (None, "*") else None, "local", f"dump {self.id}")
            data = obj.local(sim)
            if data.ndim == 1:
                part = [data]
            elif idx == "*":
                part = list(data.T)
            else:
                part = [data[:, int(idx or 1) - 1]]
            for col in part:
                if nrow is not None and len(col) != nrow:
                    raise DeckError(f"dump {self.id}: local columns of different lengths ({nrow} and {len(col)})")
                nrow = len(col)
                cols.append(col)
        nrow = nrow or 0
        mat = np.stack([c for c in cols if c is not None], axis=1) if any(c is not None for c in cols) \
            else np.zeros((nrow, 0))
        full = _gather_matrix(sim, mat)
        if full is None:
            return None
        out = []
        k = 0
        for c in cols:
            if c is None:
                out.append(np.arange(1, len(full) + 1, dtype=np.float64))
            else:
                out.append(full[:, k])
                k += 1
        return np.stack(out, axis=1) if out else np.zeros((len(full), 0))
