"""Commands about the deck itself: variable, print, if, include, log, echo."""

import re

from ..deck.expression import ExpressionError, parse
from ..errors import DeckError
from . import command

COMPARE = re.compile(r"^\s*(\S+)\s*(==|!=|<=|>=|<|>)\s*(\S+)\s*$")


@command("variable")
def variable(deck, args):
    deck.sim.variables.define(args)


@command("print")
def print_(deck, args):
    """``print "text" [file F] [append F] [screen yes|no]``"""
    if not args:
        raise DeckError("print: expected the text to print")
    text = deck.substitute_all(args[0])
    i, fname, mode, screen = 1, None, "w", True
    while i < len(args):
        if args[i] in ("file", "append") and i + 1 < len(args):
            fname, mode = args[i + 1], ("w" if args[i] == "file" else "a")
            i += 2
        elif args[i] == "screen" and i + 1 < len(args) and args[i + 1] in ("yes", "no"):
            screen = args[i + 1] == "yes"
            i += 2
        else:
            raise DeckError(f"print: unexpected '{args[i]}' (expected file, append or screen)")
    deck.out.print(text, screen=screen)
    if fname:
        def write():
            with open(fname, mode) as fh:
                fh.write(text + "\n")
        deck.par.root_io(write, "print")


def evaluate_condition(deck, text):
    """Boolean of an ``if`` condition: a formula, or a string comparison such as ``abc == abc``."""
    text = deck.substitute_all(text)
    try:
        return parse(text).evaluate(deck.ctx) != 0.0
    except ExpressionError as err:
        m = COMPARE.match(text)
        if m and m.group(2) in ("==", "!="):
            a, op, b = m.groups()
            return (a == b) if op == "==" else (a != b)
        raise DeckError(f"if: cannot evaluate condition '{text}': {err}") from None


@command("if")
def if_(deck, args):
    """``if "cond" then "cmd" ... [elif "cond" "cmd" ...] [else "cmd" ...]``"""
    if len(args) < 3 or args[1] != "then":
        raise DeckError('if: expected if "condition" then "command" ...')
    branches = []
    cond, i = args[0], 2
    cmds = []
    while i < len(args) and args[i] not in ("elif", "else"):
        cmds.append(args[i])
        i += 1
    branches.append((cond, cmds))
    while i < len(args):
        if args[i] == "elif":
            if i + 1 >= len(args):
                raise DeckError("if: 'elif' needs a condition")
            cond, cmds, i = args[i + 1], [], i + 2
            while i < len(args) and args[i] not in ("elif", "else"):
                cmds.append(args[i])
                i += 1
            branches.append((cond, cmds))
        else:
            branches.append((None, list(args[i + 1:])))
            if not branches[-1][1]:
                raise DeckError("if: 'else' needs at least one command")
            break
    for cond, cmds in branches:
        if cond is None or evaluate_condition(deck, cond):
            deck.run_branch(cmds)
            return


@command("include")
def include(deck, args):
    if len(args) != 1:
        raise DeckError("include: expected one file name")
    deck.run_file(args[0])


@command("log")
def log(deck, args):
    if len(args) not in (1, 2) or (len(args) == 2 and args[1] != "append"):
        raise DeckError("log: expected a file name (or none) and optionally 'append'")
    deck.out.open_log(args[0], append=len(args) == 2)


@command("echo")
def echo(deck, args):
    if len(args) != 1 or args[0] not in ("none", "screen", "log", "both"):
        raise DeckError("echo: expected none, screen, log or both")
    deck.out.echo = args[0]

