"""``fix ave/time``: time averages of global values, as LAMMPS's fix of that name.

Syntax::

    fix ID group ave/time Nevery Nrepeat Nfreq value1 value2 ... [keyword value ...]
      values:   c_ID, c_ID[i], c_ID[*], f_ID, f_ID[i], v_name   (global scalars; in mode vector,
                c_ID of a compute with a global vector: one row per element)
      keywords: mode scalar|vector, ave one|running|window M, start Nstart, off col,
                file FILE | append FILE, overwrite, format %g, title1 T, title2 T, title3 T

Every Nfreq steps the values are averaged over Nrepeat samples taken Nevery steps apart and ending
on that step (samples at Nfreq - (Nrepeat-1)*Nevery, ..., Nfreq).  ``ave one`` reports that average;
``running`` the mean of every such average since the fix was defined; ``window M`` the mean of the
last M of them.  Averaging starts at step Nstart; ``off col`` leaves column col (1-based) at its
last sample, unaveraged.  A sample on the step a run starts is taken at the run's set-up, as LAMMPS
does.  ``f_ID`` (one value) / ``f_ID[i]`` give the current result (0 before the first Nfreq step);
in mode vector with one value ``f_ID[i]`` is row i.  Global values are the same on every rank;
rank 0 writes the file.
"""

import re

import numpy as np

from ..deck.args import to_int
from ..deck.context import SimContext, compute_value
from ..deck.expression import ExpressionError
from ..errors import DeckError, NotImplementedInPshell, RunError
from .base import Fix, register

REF = re.compile(r"^([cfv])_([A-Za-z0-9_]+)(?:\[(\d+|\*)\])?$")
KEYWORDS = ("mode", "ave", "start", "off", "file", "append", "overwrite", "format", "title1", "title2", "title3")


@register("fix", "ave/time")
class FixAveTime(Fix):
    """Time-averaged global values (see the module docstring)."""

    evaluates_expressions = True

    def __init__(self, sim, fid, group, args):
        super().__init__(sim, fid, group, args)
        if len(args) < 4:
            raise DeckError("fix ave/time: expected Nevery Nrepeat Nfreq and at least one value")
        self.nevery = to_int(args[0], "Nevery")
        self.nrepeat = to_int(args[1], "Nrepeat")
        self.nfreq = to_int(args[2], "Nfreq")
        if self.nevery < 1 or self.nrepeat < 1 or self.nfreq < 1:
            raise DeckError("fix ave/time: Nevery, Nrepeat and Nfreq must be >= 1")
        if self.nfreq % self.nevery or (self.nrepeat - 1) * self.nevery >= self.nfreq:
            raise DeckError(f"fix ave/time: Nfreq ({self.nfreq}) must be a multiple of Nevery ({self.nevery}) "
                            f"and (Nrepeat-1)*Nevery < Nfreq")
        self.requested = []
        i = 3
        while i < len(args) and REF.match(args[i]):
            self.requested.append(args[i])
            i += 1
        if not self.requested:
            raise DeckError(f"fix ave/time: expected values c_ID, f_ID or v_name, got '{args[3]}'")
        self.mode, self.ave, self.nwindow, self.start = "scalar", "one", 0, 0
        self.off, self.file, self.append, self.overwrite, self.format = set(), None, False, False, " %g"
        self.titles = [None, None, None]
        self._keywords(args[i:])
        self.values = None            # resolved (kind, name, index) per column, at init
        self.result = None            # current output: (ncol,) or (nrows, ncol)
        self.sum = self.total = self.window = None
        self.irepeat, self.norm, self.iwindow, self.window_full = 0, 0, 0, False
        self.nvalid = self._next_valid(sim.step)
        self._header_written = False

    def _keywords(self, rest):
        i = 0
        while i < len(rest):
            kw = rest[i]
            if kw == "overwrite":
                self.overwrite = True
                i += 1
                continue
            if kw not in KEYWORDS:
                raise DeckError(f"fix ave/time: unknown keyword '{kw}' (expected {', '.join(KEYWORDS)})")
            if i + 1 >= len(rest):
                raise DeckError(f"fix ave/time: keyword '{kw}' needs a value")
            val = rest[i + 1]
            if kw == "mode":
                if val not in ("scalar", "vector"):
                    raise DeckError(f"fix ave/time mode: expected scalar or vector, got '{val}'")
                self.mode = val
            elif kw == "ave":
                if val not in ("one", "running", "window"):
                    raise DeckError(f"fix ave/time ave: expected one, running or window, got '{val}'")
                self.ave = val
                if val == "window":
                    if i + 2 >= len(rest):
                        raise DeckError("fix ave/time ave window: expected the number of Nfreq values M")
                    self.nwindow = to_int(rest[i + 2], "ave window M")
                    if self.nwindow < 1:
                        raise DeckError("fix ave/time ave window: M must be >= 1")
                    i += 1
            elif kw == "start":
                self.start = to_int(val, "start")
            elif kw == "off":
                self.off.add(to_int(val, "off column") - 1)
            elif kw in ("file", "append"):
                self.file, self.append = val, kw == "append"
            elif kw == "format":
                self.format = val if val[:1].isspace() else " " + val      # values stay apart
            else:
                self.titles[int(kw[-1]) - 1] = val
            i += 2

    # ---- schedule (LAMMPS's nextvalid) ------------------------------------------------------------------
    def _next_valid(self, step):
        """First step, at or after ``step``, on which a sample is taken."""
        nvalid = (step // self.nfreq) * self.nfreq + self.nfreq
        while nvalid < self.start:
            nvalid += self.nfreq
        if nvalid - self.nfreq == step and self.nrepeat == 1:
            nvalid = step
        else:
            nvalid -= (self.nrepeat - 1) * self.nevery
        if nvalid < step:
            nvalid += self.nfreq
        return nvalid

    # ---- set-up ------------------------------------------------------------------------------------------
    def init(self, sim):
        """Resolve the values (computes and fixes may be defined after this fix) and write the file
        header at the first run."""
        self.values = []
        for ref in self.requested:
            kind, name, idx = REF.match(ref).groups()
            if kind == "c":
                c = sim.computes.get(name)
                if c is None:
                    raise DeckError(f"fix {self.id} ave/time: no compute with ID '{name}'")
                if idx == "*":
                    if not c.vector_size:
                        raise DeckError(f"fix {self.id} ave/time: c_{name}[*] needs a compute with a global vector")
                    self.values.extend(("c", name, k) for k in range(1, c.vector_size + 1))
                    continue
                if self.mode == "vector":
                    if idx is not None or not c.vector_size:
                        raise DeckError(f"fix {self.id} ave/time mode vector: {ref} must be a compute with a "
                                        f"global vector (c_ID)")
                elif idx is None and not c.has_scalar:
                    raise DeckError(f"fix {self.id} ave/time: compute {name} has no global scalar; use c_{name}[i]")
            elif kind == "f":
                if sim.fix_by_id(name) is None:
                    raise DeckError(f"fix {self.id} ave/time: no fix with ID '{name}'")
                if idx == "*" or self.mode == "vector":
                    raise NotImplementedInPshell(f"fix ave/time {ref}", "give fix values one by one in mode scalar")
            else:
                try:
                    sim.variables.get(name)
                except KeyError:
                    raise DeckError(f"fix {self.id} ave/time: no variable '{name}'") from None
                if idx is not None or self.mode == "vector":
                    raise NotImplementedInPshell(f"fix ave/time {ref}", "variables are scalars here")
            self.values.append((kind, name, int(idx) if idx else None))
        if max(self.off, default=-1) >= len(self.values):
            raise DeckError(f"fix {self.id} ave/time: off column {max(self.off) + 1} is beyond the "
                            f"{len(self.values)} values")
        if self.file and not self._header_written:
            self._header_written = True
            sim.par.root_io(lambda: self._write(self._header(), "a" if self.append else "w"),
                            f"fix {self.id} ave/time file")

    def setup(self, sim):
        self.end_of_step(sim)

    # ---- sampling ----------------------------------------------------------------------------------------
    def _sample(self, sim):
        """Current values: (ncol,) in mode scalar, (nrows, ncol) in mode vector (collective)."""
        ctx = None
        cols = []
        for kind, name, idx in self.values:
            if kind == "c":
                c = sim.computes[name]
                v = c.vector(sim) if self.mode == "vector" else compute_value(sim, c, idx)
            elif kind == "f":
                v = sim.fix_by_id(name).value(sim, idx)
            else:
                ctx = ctx or SimContext(sim)
                try:
                    v = sim.variables.evaluate(name, ctx)
                except ExpressionError as e:
                    raise DeckError(f"fix {self.id} ave/time: {e}") from None
            if self.mode == "scalar" and isinstance(v, np.ndarray):
                raise DeckError(f"fix {self.id} ave/time: {kind}_{name} gives per-atom values, not a global one")
            cols.append(np.asarray(v, dtype=np.float64))
        if self.mode == "scalar":
            return np.array(cols)
        if len({len(c) for c in cols}) != 1:
            raise DeckError(f"fix {self.id} ave/time mode vector: the vectors have different lengths")
        return np.stack(cols, axis=1)

    def end_of_step(self, sim):
        if sim.step != self.nvalid:
            return
        sample = self._sample(sim)
        if self.irepeat == 0:
            self.sum = np.zeros_like(sample)
        off = sorted(self.off)
        keep = np.ones(sample.shape[-1], dtype=bool)
        keep[off] = False
        self.sum[..., keep] += sample[..., keep]
        self.sum[..., ~keep] = sample[..., ~keep]           # off columns: the last sample
        self.irepeat += 1
        if self.irepeat < self.nrepeat:
            self.nvalid += self.nevery
            return
        self.irepeat = 0
        self.nvalid = sim.step + self.nfreq - (self.nrepeat - 1) * self.nevery
        mean = self.sum.copy()
        mean[..., keep] /= self.nrepeat
        self._combine(sim, mean, keep)
        if self.file:
            text = self._rows(sim.step)
            if self.overwrite:
                sim.par.root_io(lambda: self._write(self._header() + text, "w"), f"fix {self.id} ave/time file",
                                RunError)
            else:
                sim.par.root_io(lambda: self._write(text, "a"), f"fix {self.id} ave/time file", RunError)

    def _combine(self, sim, mean, keep):
        """Fold this Nfreq step's average into the reported result (ave one / running / window)."""
        if self.total is None or self.total.shape != mean.shape:
            self.total = np.zeros_like(mean)
            self.window = np.zeros((max(self.nwindow, 1),) + mean.shape)
            self.norm, self.iwindow, self.window_full = 0, 0, False
        if sim.step >= self.start:
            if self.ave == "one":
                self.total[...] = mean
                self.norm = 1
            elif self.ave == "running":
                self.total += mean
                self.norm += 1
            else:
                self.total += mean
                if self.window_full:
                    self.total -= self.window[self.iwindow]
                self.window[self.iwindow] = mean
                self.iwindow += 1
                if self.iwindow == self.nwindow:
                    self.iwindow, self.window_full = 0, True
                self.norm = self.nwindow if self.window_full else self.iwindow
        self.total[..., ~keep] = self.norm * mean[..., ~keep]
        self.result = self.total / self.norm if self.norm else np.zeros_like(self.total)

    # ---- output ------------------------------------------------------------------------------------------
    def _names(self):
        out = []
        for kind, name, idx in self.values:
            out.append(f"{kind}_{name}" + (f"[{idx}]" if idx else ""))
        return out

    def _header(self):
        t1 = self.titles[0] or f"# Time-averaged data for fix {self.id}"
        if self.mode == "scalar":
            t2 = self.titles[1] or "# TimeStep " + " ".join(self._names())
            return f"{t1}\n{t2}\n"
        t2 = self.titles[1] or "# TimeStep Number-of-rows"
        t3 = self.titles[2] or "# Row " + " ".join(self._names())
        return f"{t1}\n{t2}\n{t3}\n"

    def _rows(self, step):
        r = self.result
        if self.mode == "scalar":
            return f"{step}" + "".join(self.format % v for v in r) + "\n"
        lines = [f"{step} {len(r)}"]
        lines += [f"{k + 1}" + "".join(self.format % v for v in row) for k, row in enumerate(r)]
        return "\n".join(lines) + "\n"

    def _write(self, text, mode):
        with open(self.file, mode) as fh:
            fh.write(text)

    # ---- f_ID references ---------------------------------------------------------------------------------
    def extensive_value(self, sim, index):
        """True if ``f_ID[index]`` averages an extensive compute value (``compute reduce sum``), which
        thermo then divides by the atom count under ``thermo_modify norm yes``, as LAMMPS does."""
        if self.values is None:
            return False
        k = 0 if (index is None or self.mode == "vector") else index - 1
        kind, name, _ = self.values[min(k, len(self.values) - 1)]
        return kind == "c" and name in sim.computes and sim.computes[name].extensive

    def value(self, sim, index):
        if self.mode == "vector":
            if len(self.requested) != 1 or index is None:
                raise NotImplementedInPshell(f"f_{self.id} of a fix ave/time in mode vector with several values",
                                             "f_ID[i] of a single vector value works")
            nrows = 0 if self.result is None else len(self.result)
            if self.result is None:
                return 0.0
            if not 1 <= index <= nrows:
                raise DeckError(f"f_{self.id}[{index}]: row out of range 1..{nrows}")
            return float(self.result[index - 1, 0])
        n = len(self.values) if self.values is not None else len(self.requested)
        if index is None:
            if n != 1:
                raise DeckError(f"f_{self.id}: fix ave/time has {n} values; use f_{self.id}[i]")
            index = 1
        if not 1 <= index <= n:
            raise DeckError(f"f_{self.id}[{index}]: index out of range 1..{n}")
        return 0.0 if self.result is None else float(self.result[index - 1])
