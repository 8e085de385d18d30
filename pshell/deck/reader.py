"""Reading and executing LAMMPS-style decks.

Parsing rules (LAMMPS "Parsing rules"): a line ending in ``&`` continues on the next; text from an
unquoted ``#`` is a comment; ``$x``, ``${name}`` and ``$(formula)`` (optionally ``$(formula:%fmt)``)
are replaced by variable values, except inside quotes; the line is split into words at whitespace,
with ``"..."``, ``'...'`` and ``\"\"\"...\"\"\"`` grouping words (the quotes are removed).  The
``if`` and ``print`` commands substitute inside their quoted arguments themselves, when they run.

Files are read on rank 0 and broadcast, so every rank executes the same commands.  Every error is
raised as a :class:`~pshell.errors.DeckError` carrying ``file:line: command``.

A deck text, and the commands of an ``if`` branch, are held as a list of logical lines with the
position of the next one (:class:`Frame`).  Included files and if-branches are pushed on a stack of
frames and run from it, not by recursion, so their nesting depth is limited only by
:data:`~pshell.deck.limits.MAX_NESTING` (a file that includes itself stops there).

Loops (LAMMPS's ``label`` / ``jump`` / ``next``): ``jump`` moves the position of the innermost deck
text (``SELF``) or replaces the text by another file's, at the line after ``label ID`` when a label is
given; an if-branch the jump is in runs its remaining commands first.  ``next`` that
exhausts a variable makes the next ``jump`` a no-op, which ends the loop.  A deck on standard input
is read whole on rank 0 (:func:`stdin_deck`), so ``jump SELF`` works there too.
"""

import re
import select
import sys

from ..errors import DeckError, PshellError
from .context import SimContext
from .expression import ExpressionError, parse
from .formats import check_column_format
from .limits import MAX_NESTING
from .variables import format_number

NAME_CHARS = re.compile(r"[A-Za-z0-9_]")
MAX_JUMPS = 100000        # jumps per deck: more means an endless loop (a next whose variable never runs out)
STDIN_WAIT = 1.0          # seconds rank 0 waits for the first byte of a deck on a piped standard input


def logical_lines(text):
    """Join ``&`` continuations (and lines inside triple quotes); yields (line, first line number)."""
    out = []
    buf, start, in_triple = "", None, False
    for lineno, raw in enumerate(text.splitlines(), 1):
        if start is None:
            start = lineno
        line = raw.rstrip("\r")
        if raw.count('"""') % 2:
            in_triple = not in_triple
        if in_triple:
            buf += line + "\n"
            continue
        stripped = line.rstrip()
        if stripped.endswith("&") and not _in_comment(stripped):
            buf += stripped[:-1] + " "
            continue
        out.append((buf + line, start))
        buf, start = "", None
    if buf:
        out.append((buf, start))
    return out


def _in_comment(line):
    """True if the trailing ``&`` of ``line`` sits inside a comment."""
    return strip_comment(line).rstrip() != line.rstrip()


def strip_comment(line):
    """Remove text from the first ``#`` that is not inside quotes."""
    quote = None
    i = 0
    while i < len(line):
        if line.startswith('"""', i):
            quote = None if quote == '"""' else ('"""' if quote is None else quote)
            i += 3
            continue
        c = line[i]
        if quote is None and c == "#":
            return line[:i]
        if c in "'\"" and (quote is None or quote == c):
            quote = None if quote == c else c
        i += 1
    return line


def split_words(line):
    """Split at whitespace; quotes group and are removed.  Unbalanced quotes are an error."""
    words, i, n = [], 0, len(line)
    while i < n:
        while i < n and line[i].isspace():
            i += 1
        if i >= n:
            break
        for q in ('"""', '"', "'"):
            if line.startswith(q, i):
                end = line.find(q, i + len(q))
                if end < 0:
                    raise DeckError(f"unbalanced quote {q} in: {line.strip()}")
                words.append(line[i + len(q):end])
                i = end + len(q)
                break
        else:
            j = i
            while j < n and not line[j].isspace():
                j += 1
            words.append(line[i:j])
            i = j
    return words


class Frame:
    """One deck text or ``if`` branch being executed (rank-local, same on all ranks): its logical lines
    (line, line number) and the index of the next one to run.  A branch (``where`` given) reports every
    error at the ``if`` line ``where``; a deck text at ``name:line``."""

    def __init__(self, name, text=None, commands=None, where=None):
        self.name = name
        self.lines = logical_lines(text) if commands is None else [(c, None) for c in commands]
        self.where = where
        self.pos = 0

    @property
    def is_file(self):
        return self.where is None

    def next_line(self):
        """(line, where) of the next line, and advance."""
        line, lineno = self.lines[self.pos]
        self.pos += 1
        return line, self.where or f"{self.name}:{lineno}"

    def label_index(self, label):
        """Index of the line after ``label LABEL`` (the first one), or -1.  Labels match as written,
        without variable substitution."""
        for k, (line, _) in enumerate(self.lines):
            words = strip_comment(line).split()
            if len(words) == 2 and words[0] == "label" and words[1] == label:
                return k + 1
        return -1


def stdin_deck(par, wait=STDIN_WAIT):
    """The deck on rank 0's standard input, broadcast to every rank; None if there is none (collective).

    There is none when standard input is a terminal, is closed or empty (``< /dev/null``, a batch
    job), or is a pipe with nothing in it after ``wait`` seconds: under ``mpirun`` rank 0's standard
    input is always a pipe from the launcher, which stays empty while it is a terminal nobody types
    into.  Otherwise it is read to the end."""
    def read():
        stream = sys.stdin
        try:
            if stream is None or stream.isatty():
                return None
            fd = stream.fileno()
        except (OSError, ValueError):        # no real standard input (closed, or replaced by pytest)
            return None
        ready, _, _ = select.select([fd], [], [], wait)
        if not ready:
            return None
        text = stream.buffer.read().decode("utf-8")
        return text if text.strip() else None
    return par.bcast(par.root_io(read, "standard input"))


class Deck:
    """Executes deck lines on a Simulation; ``commands`` maps names to handlers ``f(deck, args)``."""

    def __init__(self, sim, commands, known_lammps):
        self.sim = sim
        self.par = sim.par
        self.out = sim.out
        self.commands = commands
        self.known_lammps = known_lammps
        self.ctx = SimContext(sim)
        sim.deck = self           # for styles that substitute variables when they run (fix print)
        self.where = None
        self.frames = []          # deck texts and if-branches being run, innermost last
        self.skip_jump = False    # set by a next that exhausted a variable: the next jump is skipped
        self.njumps = 0

    # ---- files ---------------------------------------------------------------------------------------
    def read_text(self, path):
        """Text of ``path`` read on rank 0 and broadcast; a missing or unreadable file is a DeckError
        on all ranks."""
        def read():
            with open(path, encoding="utf-8") as fh:
                return fh.read()
        return self.par.bcast(self.par.root_io(read, f"cannot open '{path}'"))

    def run_file(self, path, label=None):
        text = self.read_text(path)
        self.run_text(text, label or path)

    def run_text(self, text, name):
        """Execute the lines of ``text`` (``name`` labels them in messages).  Called while a deck runs
        (``include``), the text is pushed on the stack and runs next, before the rest of the line that
        included it; :meth:`_run_frames` runs every pushed text and if-branch without recursion."""
        if not self.frames:
            self.sim.deck_name = name          # the outermost deck, named in the broken-bond log
        self.push(Frame(name, text), "include")

    def run_branch(self, commands):
        """Execute the commands of an ``if`` branch (each a deck line) before the rest of the deck; their
        errors name the ``if`` line."""
        self.push(Frame(None, commands=commands, where=self.where), "if")

    def push(self, frame, kind):
        """Run ``frame`` before the rest of the current text or branch; ``kind`` ("include" or "if")
        names the command in the error when the nesting is too deep.  With nothing running yet (a
        deck's first text, a single command from Python), it runs now."""
        if len(self.frames) >= MAX_NESTING:
            raise DeckError(f"{kind}: files and if-commands nested deeper than {MAX_NESTING} levels "
                            f"(does {'a file include itself' if kind == 'include' else 'an if run itself'}?)")
        self.frames.append(frame)
        if len(self.frames) == 1:
            self._run_frames()

    def _run_frames(self):
        """Execute the innermost frame line by line until no frame is left; an error empties the stack."""
        try:
            while self.frames:
                top = self.frames[-1]
                if top.pos >= len(top.lines):
                    self.frames.pop()
                    continue
                self.execute(*top.next_line())
        finally:
            self.frames.clear()

    def jump(self, path, label=None):
        """The ``jump`` command: continue the current deck text at its start (``path`` SELF) or with the
        file ``path`` in its place, at the line after ``label LABEL`` if given (collective)."""
        if self.skip_jump:
            self.skip_jump = False
            return
        files = [f for f in self.frames if f.is_file]
        if not files:
            raise DeckError("jump works inside a deck file or deck text, not in a single command")
        self.njumps += 1
        if self.njumps > MAX_JUMPS:
            raise DeckError(f"more than {MAX_JUMPS} jumps: an endless loop? (a loop ends when a next command "
                            f"runs out of values)")
        frame = files[-1]          # an if-branch the jump is in finishes its remaining commands first
        if path != "SELF":
            target = Frame(path, self.read_text(path))
            frame.name, frame.lines = target.name, target.lines
        frame.pos = 0
        if label is not None:
            pos = frame.label_index(label)
            if pos < 0:
                raise DeckError(f"label '{label}' not found in {frame.name}")
            frame.pos = pos

    # ---- one line --------------------------------------------------------------------------------------
    def execute(self, line, where):
        """Substitute, split and run one logical line; errors get ``where`` and the command name."""
        saved = self.where
        self.where = where
        command = None
        try:
            text = strip_comment(line)
            if not text.strip():
                return
            self.out.echo_line(line.rstrip())
            first = text.split(None, 1)[0]
            command = first if "$" not in first else None
            subst = self.substitute(text)
            if subst != text:
                self.out.echo_line(subst.rstrip())
            words = split_words(subst)
            if not words:
                return
            command, args = words[0], words[1:]
            handler = self.commands.get(command)
            if handler is None:
                if command in self.known_lammps:
                    raise DeckError(f"pshell does not implement the command '{command}'")
                raise DeckError(f"unknown command '{command}'")
            self.sim.settle()
            handler(self, args)
        except PshellError as e:
            if e.where is None:
                named = command and not e.message.startswith(command)
                e.where = f"{where}: {command}" if named else where
            raise
        finally:
            self.where = saved

    # ---- substitution ------------------------------------------------------------------------------------
    def substitute(self, text):
        """Replace ``$x``, ``${name}``, ``$(formula[:fmt])`` outside quotes."""
        out, i, n, quote = [], 0, len(text), None
        while i < n:
            if text.startswith('"""', i):
                quote = None if quote == '"""' else ('"""' if quote is None else quote)
                out.append('"""')
                i += 3
                continue
            c = text[i]
            if c in "'\"" and (quote is None or quote == c):
                quote = None if quote == c else c
                out.append(c)
                i += 1
                continue
            if c != "$" or quote is not None:
                out.append(c)
                i += 1
                continue
            value, i = self._expand(text, i)
            out.append(value)
        return "".join(out)

    def substitute_all(self, text):
        """Substitution that also works inside quotes (used by ``if`` and ``print``)."""
        out, i = [], 0
        while i < len(text):
            if text[i] == "$":
                value, i = self._expand(text, i)
                out.append(value)
            else:
                out.append(text[i])
                i += 1
        return "".join(out)

    def _expand(self, text, i):
        """Expand the ``$`` reference starting at ``text[i]``; returns (value, next index)."""
        n = len(text)
        if i + 1 >= n:
            raise DeckError("'$' at end of line: expected a variable name")
        nxt = text[i + 1]
        if nxt == "{":
            end = text.find("}", i + 2)
            if end < 0:
                raise DeckError("unbalanced '${': expected '}'")
            name = text[i + 2:end]
            return self._variable_text(name), end + 1
        if nxt == "(":
            depth, j = 0, i + 1
            while j < n:
                if text[j] == "(":
                    depth += 1
                elif text[j] == ")":
                    depth -= 1
                    if depth == 0:
                        break
                j += 1
            if j >= n:
                raise DeckError("unbalanced '$(': expected ')'")
            body = text[i + 2:j]
            fmt = None
            m = re.match(r"^(.*):(%[-+ 0#]*\d*(?:\.\d+)?[eEfgGdi])$", body, re.S)
            if m:
                body, fmt = m.group(1), check_column_format(m.group(2), f"immediate variable $({text[i + 2:j]})")
            elif re.search(r":%\S*$", body):
                raise DeckError(f"immediate variable $({body}): '{body[body.rindex(':') + 1:]}' is not a number "
                                f"format (expected e.g. %g, %.6f, %10.4e or %d)")
            try:
                val = parse(body).evaluate(self.ctx)
            except ExpressionError as e:
                raise DeckError(f"immediate variable $({body}): {e}") from None
            text_val = (fmt % val) if fmt else format_number(val)
            return text_val, j + 1
        if NAME_CHARS.match(nxt):
            return self._variable_text(nxt), i + 2
        raise DeckError(f"invalid '$' reference '${nxt}': expected $x, ${{name}} or $(formula)")

    def _variable_text(self, name):
        try:
            return self.sim.variables.as_text(name, self.ctx)
        except KeyError:
            raise DeckError(f"substitution for undefined variable '{name}'") from None
        except ExpressionError as e:
            raise DeckError(f"variable '{name}': {e}") from None
