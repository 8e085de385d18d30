"""``fix print``: print a line with variables substituted every N steps, as LAMMPS's fix of that name.

Syntax::

    fix ID group print N "text with $x ${name} $(formula)" [file FILE | append FILE] [screen yes|no]
                                                          [title "first line of the file"]

Every N steps (and at the set-up of a run that starts on a multiple of N, as LAMMPS does) the
text is substituted as the ``print`` command does, then written to the screen and the log
(``screen no``: neither) and, with ``file`` / ``append``, to FILE, whose first line is the title
(default ``# Fix print output for fix ID``).  Quote the text so that ``$`` references are replaced
when it prints, not when the fix is defined.  Rank 0 writes.
"""

from ..deck.args import to_int, yes_no
from ..errors import DeckError, NotImplementedInPshell, RunError
from .base import Fix, register


@register("fix", "print")
class FixPrint(Fix):
    """A line of substituted text every N steps (see the module docstring)."""

    evaluates_expressions = True

    def __init__(self, sim, fid, group, args):
        super().__init__(sim, fid, group, args)
        if len(args) < 2:
            raise DeckError("fix print: expected N and the text to print")
        if args[0].startswith("v_"):
            raise NotImplementedInPshell("fix print v_name (steps from a variable)", "give N")
        self.every = to_int(args[0], "N")
        if self.every < 1:
            raise DeckError(f"fix print: N must be >= 1, got {self.every}")
        self.text = args[1]
        self.file, self.mode, self.screen, title = None, "w", True, f"# Fix print output for fix {fid}"
        i = 2
        while i < len(args):
            kw = args[i]
            if kw not in ("file", "append", "screen", "title"):
                raise DeckError(f"fix print: unknown keyword '{kw}' (expected file, append, screen or title)")
            if i + 1 >= len(args):
                raise DeckError(f"fix print: keyword '{kw}' needs a value")
            if kw in ("file", "append"):
                self.file, self.mode = args[i + 1], "w" if kw == "file" else "a"
            elif kw == "screen":
                self.screen = yes_no(args[i + 1], "fix print screen")
            else:
                title = args[i + 1]
            i += 2
        if self.file:
            sim.par.root_io(lambda: self._write(title, self.mode), f"fix {fid} print file")

    def _write(self, line, mode="a"):
        with open(self.file, mode) as fh:
            fh.write(line + "\n")

    def setup(self, sim):
        self.end_of_step(sim)

    def end_of_step(self, sim):
        if sim.step % self.every:
            return
        line = sim.deck.substitute_all(self.text)
        if self.screen:
            sim.out.print(line)
        if self.file:
            sim.par.root_io(lambda: self._write(line), f"fix {self.id} print file", RunError)
