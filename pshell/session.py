"""A session: one Simulation with its deck executor, output and variables (one per process)."""

from .commands import COMMANDS, KNOWN_LAMMPS
from .deck.reader import Deck
from .deck.variables import Variables
from .output.screen import Output
from .output.thermo import Thermo
from .simulation import Simulation


class Session:
    """Everything ``python -m pshell`` sets up; also the entry point for tests and scripts::

        s = Session(par, logfile="none", echo="none")
        s.run_text("units lj ...", "inline")
    """

    def __init__(self, par, logfile="log.pshell", echo="log", screen=True, variables=None, check=False):
        self.par = par
        self.out = Output(par, logfile=logfile, echo=echo, screen=screen)
        self.sim = Simulation(par, self.out)
        self.out.current_step = lambda: self.sim.step
        self.sim.variables = Variables(variables)
        self.sim.thermo = Thermo(self.sim)
        if check:
            from .checks import InvariantChecker
            self.sim.checks = InvariantChecker(self.sim)
        self.deck = Deck(self.sim, COMMANDS, KNOWN_LAMMPS)

    def run_file(self, path, label=None):
        self.deck.run_file(path, label)

    def run_text(self, text, name="<text>"):
        self.deck.run_text(text, name)

    def finish(self):
        """Normal end of the deck (collective): log unpublished broken-bond records, close files."""
        if self.sim.bond_style is not None:
            self.sim.bond_style.finish(self.sim)
        self.out.flush()
        self.out.raise_faults()
        self.close()

    def close(self):
        """Close the outputs and free the MPI requests of the ghost exchange (rank-local)."""
        if self.sim.exchange is not None:
            self.sim.exchange.release()
        self.out.close()
