"""Deck loops as in LAMMPS: ``label``, ``jump``, ``next``.

``label ID`` marks a place and does nothing when run.  ``jump FILE [ID]`` continues with FILE (``SELF``:
the current deck text from its start) at the line after ``label ID``.  ``next V ...`` moves index and
loop variables to their next value; when one runs out it is deleted and the next ``jump`` is skipped,
so ``label loop`` ... ``next a`` / ``jump SELF loop`` runs the body once per value of ``a``.
"""

from ..errors import DeckError
from . import command


@command("label")
def label(deck, args):
    if len(args) != 1:
        raise DeckError("label: expected one label ID")


@command("jump")
def jump(deck, args):
    if len(args) not in (1, 2):
        raise DeckError("jump: expected a file name (or SELF) and optionally a label ID")
    deck.jump(args[0], args[1] if len(args) == 2 else None)


@command("next")
def next_(deck, args):
    if deck.sim.variables.next(args):
        deck.skip_jump = True
