"""The simulation: state, styles, set-up, and the pieces of the timestep in the order of SPEC section 2.

One :class:`Simulation` exists per process; every rank holds one and they execute the same deck
commands in lockstep.  Attributes marked *rank-local* hold this rank's part only; the rest is the
same on all ranks.

The timestep itself is :class:`pshell.step.Step`, an ordered list of passes (LAMMPS's fix hooks in
deck order around the neighbour check, forces, reverse communication and outputs) built by
:meth:`Simulation.setup` at every run; ``python -m pshell --print-step DECK`` prints it.

Forces are state (SPEC 2): :meth:`Simulation.setup` recomputes them only if a command changed the
state since they were computed, so ``run 400`` and ``run 200`` twice are bitwise identical.
"""

import math

import re

import numpy as np

from .deck import limits
from .errors import DeckError, RunError
from .geometry.lattice import Lattice
from .kernels import integrate as kint
from .kernels import neighbor as kneigh
from .numbers import round_down
from .kernels.stability import timestep_excess
from .parallel.decomposition import Decomposition
from .parallel.exchange import Exchange
from .state.bonds import BondTable
from .state.particles import Particles
from .step import Step
from .timing import Timers
from .units import get_units

MAX_GROUPS = 63
TALLY_SIZE = 8  # pair energy, virial xx yy zz xy xz yz, bond energy
# a run-loop rebuild moves the brick planes when the most loaded rank has more than this times the mean
# (LAMMPS's fix balance is usually given 1.1)
BALANCE_THRESHOLD = 1.1


class NeighborSettings:
    """``neighbor`` / ``neigh_modify`` settings (skin in length units)."""

    def __init__(self, skin):
        self.skin = skin
        self.every = 1
        self.delay = 0
        self.check = True
        self.once = False


class Groups:
    """Group names and their mask bits (bit 0 is ``all``).  Same on all ranks."""

    def __init__(self):
        self.bits = {"all": 0}

    def bit(self, name, where="group"):
        if name not in self.bits:
            raise DeckError(f"unknown group '{name}' (defined: {', '.join(self.bits)})")
        return 1 << self.bits[name]

    def create(self, name):
        if name in self.bits:
            return 1 << self.bits[name]
        used = set(self.bits.values())
        free = next((b for b in range(MAX_GROUPS) if b not in used), None)
        if free is None:
            raise DeckError(f"too many groups (at most {MAX_GROUPS})")
        self.bits[name] = free
        return 1 << free


class Simulation:
    """All state of a pshell run on this rank, and the run loop."""

    def __init__(self, par, out):
        self.par = par
        self.out = out
        self.units = get_units("lj")
        self.dimension = 3
        self.boundary = [("p", "p")] * 3
        self.atom_style = None
        self.box = None
        self.decomp = None
        self.exchange = None
        self.particles = Particles()          # rank-local
        self.bonds = BondTable()              # rank-local
        self.natoms = 0
        self.maxtag = 0
        self.ntypes = 0
        self.nbondtypes = 0
        self.type_mass = np.zeros(1)
        self.type_mass_set = np.zeros(1, dtype=bool)
        self.groups = Groups()
        self.regions = {}
        self.molecules = {}                   # molecule templates by ID (pshell.geometry.molecule), same on all ranks
        self.lattice = Lattice.from_args(["none", "1.0"], "lj", 3)   # LAMMPS's default lattice
        self.pair = None
        self.bond_style = None
        self.fixes = []
        self.computes = {}
        self.dumps = []
        self.variables = None                 # set by the deck executor
        self.thermo = None                    # set by the deck executor
        self.deck_name = ""                   # the outermost deck run (set by the deck executor)
        self.restart_writer = None
        self.dt = self.units.dt
        self.step = 0
        self.time = 0.0
        self.neighbor = NeighborSettings(self.units.skin)
        self.comm_vel = False
        self.comm_cutoff = 0.0
        self.nbuilds = 0
        self.run_wall_start = 0.0
        self.newton = True
        self.newton_bond = True
        self.lost = "error"                   # thermo_modify lost: error, warn or ignore
        self.lost_bond = "error"              # thermo_modify lost/bond: bonds to lost atoms
        self.special_lj = (0.0, 0.0, 0.0)     # special_bonds weights of 1-2, 1-3, 1-4 pairs (LAMMPS defaults)
        self.special_coul = (0.0, 0.0, 0.0)
        self.special = None                   # per-entry 1-2 weights (kernels.special), set by a pair style's init
        self.user_grid = None
        self.auto_balance = True        # comm_modify balance yes|no (Simulation._balance)
        # neighbour list (rank-local)
        self.nbr_start = np.zeros(1, dtype=np.int64)
        self.nbr = np.zeros(1024, dtype=np.int32)
        self.nbr2_start = np.zeros(1, dtype=np.int64)
        self.nbr2 = np.zeros(1024, dtype=np.int32)
        self.cutneigh = 0.0
        self.cutghost = 0.0
        self.last_build = -1
        self.tagmap = np.full(1, -1, dtype=np.int64)
        self.sametag = np.zeros(1, dtype=np.int64)
        # dirty flags: see invalidate()
        self.needs_rebuild = True
        self.restore_from_hold = False
        self.forces_valid = False
        self.tally = np.zeros(TALLY_SIZE)     # rank-local energy/virial of the last force call: read local_tally()
        self._bond_virial_due = False         # the bond style's share of tally not added yet
        self.virial_wanted = True             # this force call forms the pair virial (virial_due)
        self._virial_every_step = True        # something may read it between thermo steps (setup)
        self._expression_fixes = []           # fixes with evaluates_expressions (setup)
        self._force_riders = []               # fixes whose force_reverse_rider rides the forces' reverse (setup)
        self._virial_skipped = False          # a pair style left its virial out of tally this call
        self.timers = Timers()
        self.running = False
        self.run_first = 0
        self.run_last = 0
        self.warned = set()
        self.local_error = None
        self.from_restart = False             # state came from read_restart (logs append)
        self.max_bond_created = 0.0           # longest distance at which a bond was created (length)
        self.saved_fix_states = {}            # fix ID -> (style, group, args, state) from a restart file
        self._stability = None                # per bond type: worst dt*omega and dt*gamma/mu this step
        self._pending = None                  # end-of-step flags awaiting the next reduction
        self._special_breaks = None           # whether any rank has special-list breaks to sync (reduced), or None
        self._flags = np.zeros(0)             # their buffer, reused every step
        self._head = np.zeros(2)              # neighbour-check slots when no flags are pending
        self._pending_step = 0
        self._rebuild_requested = False       # a fix asked for a rebuild on this step (request_rebuild)
        self.passes = None                    # the timestep's passes, built at set-up (pshell.step)
        self.print_step_only = False          # --print-step: the first run prints its passes and stops
        self.checks = None                    # invariant checker (--check)

    # ---- set-up helpers ------------------------------------------------------------------------------
    def require_box(self, what):
        if self.box is None:
            raise DeckError(f"{what} needs a simulation box (create_box, read_data or read_restart first)")

    def set_box(self, box):
        """Install a new box and its decomposition (collective)."""
        self.box = box
        self.decomp = Decomposition(self.par, box, self.user_grid)
        if self.exchange is not None:
            self.exchange.release()
        self.exchange = Exchange(self.par, self.decomp, self.particles)
        self.invalidate()

    def invalidate(self, rebuild=True, forces=True):
        """Mark the state as changed by a command: ghosts/lists must be rebuilt and/or forces
        recomputed at the next run's set-up."""
        if rebuild:
            self.needs_rebuild = True
            self.restore_from_hold = False
        if forces:
            self.forces_valid = False

    def set_ntypes(self, ntypes, nbondtypes):
        self.ntypes = ntypes
        self.nbondtypes = nbondtypes
        self.type_mass = np.zeros(ntypes + 1)
        self.type_mass_set = np.zeros(ntypes + 1, dtype=bool)

    def update_natoms(self):
        """Recount atoms and the largest tag (collective)."""
        p = self.particles
        n = p.nlocal
        self.natoms = int(self.par.sum(n))
        self.maxtag = int(self.par.max(int(p.tag[:n].max()) if n else 0))

    def fix_by_style(self, style):
        return [f for f in self.fixes if f.style == style]

    def fix_by_id(self, fid):
        return next((f for f in self.fixes if f.id == fid), None)

    def compute_is_read(self, cid):
        """Whether anything can read compute ``cid``: a ``c_ID`` in the thermo columns, a dump's
        fields, a fix's, compute's or variable's arguments (a conservative text search, same on every
        rank).  A compute defined and never read need not have its inputs prepared."""
        pattern = re.compile(r"\bc_" + re.escape(cid) + r"\b")
        texts = list(self.thermo.keywords) if self.thermo is not None else []
        texts += [w for d in self.dumps for w in d.fields]
        texts += [str(a) for f in self.fixes for a in f.args]
        texts += [str(a) for c in self.computes.values() if c.id != cid for a in c.args]
        for var in (self.variables.table.values() if self.variables is not None else ()):
            texts += [str(a) for a in var.values] + ([str(var.expr)] if var.expr is not None else [])
        return any(pattern.search(t) for t in texts)

    def virial_every_step(self):
        """Whether the pair virial may be read at any step (collective verdict, same on every rank): a
        ``v_name`` among any fix's arguments or a dump's fields (a variable may use press or a compute
        of it).  Conservative, like :meth:`compute_is_read`."""
        if any(any("v_" in str(a) for a in f.args) for f in self.fixes):
            return True
        return any(str(w).startswith("v_") for d in self.dumps for w in d.fields)

    def virial_due(self):
        """Whether this step's force call must form the pair virial, LAMMPS's ``vflag``: on the steps
        with thermo output or a restart file, on every step when :meth:`virial_every_step`, and when a
        fix evaluating deck expressions of its own (print, ave/time, a dynamic group) may evaluate them
        at the end of this step or before the next step's forces (``Fix.evaluates_at`` of this step or
        of the next; a dynamic group ``every 10`` evaluates at the post_integrate of steps 10, 20, ...,
        so the force calls of steps 9, 10, 19, 20, ... form it).  The styles that honour it (pair rheo, rheo/solid)
        leave the virial out otherwise, and :meth:`virial_tally` then refuses to be read, so a reader
        the rule missed fails loudly instead of printing a wrong pressure."""
        s = self.step
        if self._virial_every_step or self.thermo is None or self.thermo.due(s):
            return True
        if any(f.evaluates_at(s) or f.evaluates_at(s + 1) for f in self._expression_fixes):
            return True
        w = self.restart_writer
        return w is not None and s != self.run_first and s % w.every == 0

    def warn_once(self, key, message):
        """Print a warning on rank 0 the first time ``key`` is seen (all ranks must agree on it)."""
        if key not in self.warned:
            self.warned.add(key)
            self.out.warning(message)

    # ---- cutoffs -------------------------------------------------------------------------------------------
    def interaction_cutoff(self):
        """Largest distance any local computation needs between a particle and a neighbour (length)."""
        cut = self.pair.cutoff() if self.pair else 0.0
        for f in self.fixes:
            cut = max(cut, f.neighbor_cutoff())
        return cut

    def bond_reach(self):
        """Longest bond that can exist (length): largest creation distance times (1 + max eps_c)."""
        return self.bond_style.reach(self) if self.bond_style else 0.0

    def required_cutoffs(self, min_cut=0.0):
        """(neighbour-list cutoff, ghost cutoff) the current styles need, skin included (length)."""
        skin = self.neighbor.skin
        cutneigh = max(self.interaction_cutoff(), min_cut) + skin
        cutghost = max(cutneigh, self.bond_reach() + skin, self.comm_cutoff)
        return cutneigh, cutghost

    def ensure_lists(self, min_cut=0.0):
        """Make ghosts, bond partners and neighbour lists valid for the current styles (collective).

        Lists still valid and large enough are kept as they are (so consecutive runs continue
        bitwise); a changed state rebuilds them with exactly the cutoffs required.
        """
        self.require_box("this command")
        cutneigh, cutghost = self.required_cutoffs(min_cut)
        fits = cutneigh <= self.cutneigh and cutghost <= self.cutghost
        if not fits or self.needs_rebuild:
            limits.check_ghost_layer(self, cutneigh, cutghost)
        if self.restore_from_hold and fits:
            self.rebuild(from_hold=True)
        elif self.needs_rebuild:
            self.cutneigh, self.cutghost = cutneigh, cutghost
            self.rebuild()
        elif not fits:
            self.cutneigh, self.cutghost = max(cutneigh, self.cutneigh), max(cutghost, self.cutghost)
            self.rebuild()

    # ---- rebuild -------------------------------------------------------------------------------------------
    def rebuild(self, from_hold=False, in_run=False):
        """Wrap, migrate, sort, rebuild ghosts, tag map, bond partners and the neighbour list.

        Collective.  A rebuild of the run loop (``in_run``) moves the brick planes to the atoms when the
        ranks' loads differ by more than :data:`BALANCE_THRESHOLD`; one outside the loop only the first
        time (:meth:`_balance`).  With ``from_hold`` (after ``read_restart`` on the same rank count) ownership,
        ghosts and lists are rebuilt from the positions of the last build (``xhold``) without
        wrapping, reproducing the writer's state exactly; current positions are then restored.
        """
        p, t = self.particles, self.timers
        t.start("neigh")
        if self.bond_style is not None and not from_hold:
            self._widen_ghosts_for_bonds()
        if len(self.tagmap) < self.maxtag + 1:
            self.tagmap = np.full(self.maxtag + 1 + 1024, -1, dtype=np.int64)
        else:
            kneigh.clear_tag_map(p.tag, p.nall, self.tagmap)
        if from_hold:
            p.x, p.xhold = p.xhold, p.x
        else:
            self._apply_boundaries()
            self._balance(in_run)
        t.stop("neigh")
        t.start("comm")
        self.exchange.migrate(self.bonds)
        t.stop("comm")
        t.start("neigh")
        p.sort_local_by_tag()
        if not from_hold:
            self.bonds.sort()
        t.stop("neigh")
        t.start("comm")
        self.exchange.borders(self.cutghost)
        t.stop("comm")
        t.start("neigh")
        if len(self.sametag) < p.capacity:
            self.sametag = np.zeros(p.capacity, dtype=np.int64)
        kneigh.build_tag_map(p.tag, p.nall, self.tagmap, self.sametag)
        self._resolve_bonds()
        self._build_neighbor_list()
        if from_hold:
            p.x, p.xhold = p.xhold, p.x
            t.stop("neigh")
            t.start("comm")
            self.exchange.forward("x")
            t.stop("comm")
            t.start("neigh")
        else:
            p.xhold[:p.nlocal] = p.x[:p.nlocal]
        self.last_build = self.step
        self.nbuilds += 1
        self.needs_rebuild = False
        self.restore_from_hold = False
        t.stop("neigh")
        if self.bond_style is not None:
            t.start("bond")
            self.bond_style.check_network(self)
            t.stop("bond")

    def _balance(self, in_run):
        """Move the brick planes to the quantiles of the atoms (pshell decision, docs/architecture.md)
        when the most loaded rank has more than BALANCE_THRESHOLD times the mean: considered at the
        first build for the atoms and at every rebuild of the run loop, never at the set-up of a
        later run, so that a run continued from a restart (which rebuilds there) makes the decisions
        of the uninterrupted run.  Collective."""
        dec, p = self.decomp, self.particles
        if not self.auto_balance or self.par.size == 1 or self.natoms == 0 or (dec.settled and not in_run):
            return
        dec.settled = True
        if dec.imbalance(p.nlocal, self.natoms) > BALANCE_THRESHOLD:
            dec.set_splits(dec.balanced_splits(p.x[:p.nlocal], self.cutghost))

    def _widen_ghosts_for_bonds(self):
        """A pending bond of a type no oxidation fix limits can outgrow the static reach: widen the
        ghost cutoff to cover it, or stop if it spans more than half a periodic box (or the whole
        box), which no ghost layer can reach sensibly (collective)."""
        p, b, box = self.particles, self.bonds, self.box
        out = np.zeros(1)
        n = kneigh.longest_bond(p.x, b.i1, b.i2, b.btype, b.n, np.ascontiguousarray(box.prd, dtype=np.float64),
                                np.asarray(box.periodic, dtype=np.bool_), out)
        longest = float(out[0]) if n >= 0 else 0.0
        glob = self.par.max(longest)
        need = glob * self.bond_style.max_stretch() + self.neighbor.skin
        if need <= self.cutghost:
            return
        limit = min([0.5 * box.prd[d] for d in range(box.dimension) if box.periodic[d]] +
                    [float(np.linalg.norm(box.prd[:box.dimension]))])
        if glob > limit:
            msg = None
            if n >= 0 and longest == glob:
                why = ("a pending bond with no oxidation cutoff has no length limit: give its type a fix "
                       "rheo/oxidation or delete it" if not b.enabled[n] else
                       "an enabled bond this long means the dynamics blew up: check the timestep and the forces")
                msg = (f"bond {int(b.tag1[n])}-{int(b.tag2[n])} is {longest:.6g} long at step {self.step}, more "
                       f"than the box allows ({limit:.6g}); {why}")
            self.par.check(msg)
            self.par.check("a bond is too long (reported by another rank)")
        self.cutghost = need

    def _apply_boundaries(self):
        """Shrink-wrap the box, wrap periodic positions (updating image flags), and stop with the
        particle's tag if one left through a fixed boundary, or delete it with ``thermo_modify lost
        ignore|warn`` (:meth:`_lose`, first: the shrink-wrapped sides then follow the atoms left, as
        LAMMPS resets the box after the exchange that loses them).  Collective."""
        p, box = self.particles, self.box
        if self.lost != "error":
            outside = np.zeros(p.nlocal, dtype=bool)
            for d in range(box.dimension):
                lower, upper = box.boundary[d]
                if lower == "f":
                    outside |= p.x[:p.nlocal, d] < box.lo[d]
                if upper == "f":
                    outside |= p.x[:p.nlocal, d] > box.hi[d]
            if self.par.any(bool(outside.any())):
                self._lose(outside)
        n = p.nlocal
        x = p.x[:n]
        if box.shrink_wrapped():
            lo = self.par.min(x.min(axis=0) if n else np.full(3, np.inf))
            hi = self.par.max(x.max(axis=0) if n else np.full(3, -np.inf))
            small = 1.0e-4 * (box.initial_hi - box.initial_lo)   # not the current length: a flat
            # dimension would otherwise shrink by 1e-4 at every rebuild
            for d in range(box.dimension):
                lower, upper = box.boundary[d]
                if lower in "sm" and np.isfinite(lo[d]):
                    box.lo[d] = lo[d] - small[d] if lower == "s" else min(lo[d] - small[d], box.initial_lo[d])
                if upper in "sm" and np.isfinite(hi[d]):
                    box.hi[d] = hi[d] + small[d] if upper == "s" else max(hi[d] + small[d], box.initial_hi[d])
        message = None
        names = "xyz"
        for d in range(box.dimension):
            col = x[:, d]
            if box.periodic[d]:
                L = box.prd[d]
                shift = np.floor((col - box.lo[d]) / L)
                far = np.abs(shift) > 2 ** 30
                if message is None and np.any(far):
                    i = int(np.flatnonzero(far)[0])
                    message = (f"particle {int(p.tag[i])} moved {abs(shift[i]):.3g} box lengths along "
                               f"{names[d]} since the last rebuild (step {self.step}); the dynamics has blown up")
                    shift[far] = 0
                shift[~np.isfinite(shift)] = 0              # reported below as non-finite
                moved = shift != 0
                if np.any(moved):
                    col[moved] -= shift[moved] * L
                    np.maximum(col, box.lo[d], out=col)
                    p.image[:n, d] += shift.astype(np.int32)
                    over = col >= box.hi[d]          # x just below lo rounds to hi when shifted up
                    if np.any(over):
                        col[over] -= L
                        np.maximum(col, box.lo[d], out=col)
                        p.image[:n, d][over] += 1
            else:
                out_lo = col < box.lo[d]
                out_hi = col > box.hi[d]
                if message is None and (np.any(out_lo) or np.any(out_hi)):
                    i = int(np.flatnonzero(out_lo | out_hi)[0])
                    side = f"{names[d]}lo" if out_lo[i] else f"{names[d]}hi"
                    bound = box.lo[d] if out_lo[i] else box.hi[d]
                    message = (f"particle {int(p.tag[i])} left the box through the fixed boundary {side} "
                               f"({names[d]} = {col[i]:.10g}, bound {bound:.10g}) at step {self.step}")
        if not np.all(np.isfinite(x)):
            i = int(np.flatnonzero(~np.all(np.isfinite(x), axis=1))[0])
            message = f"particle {int(p.tag[i])} has a non-finite position at step {self.step}"
        self.par.check(message)

    def _lose(self, outside):
        """Delete the owned rows ``outside`` (beyond a fixed boundary) and the bond rows of every rank
        that join a lost atom: broken ones silently, live ones with ``thermo_modify lost/bond
        ignore|warn`` (with ``error`` a live one stops the run, naming it, as LAMMPS's "Bond atoms
        missing").  Collective: the lost tags are gathered on every rank."""
        p, b = self.particles, self.bonds
        n = p.nlocal
        lost = self.par.allgather_rows(p.tag[:n][outside].astype(np.int64))
        nb = b.n
        gone = np.isin(b.tag1[:nb], lost) | np.isin(b.tag2[:nb], lost)
        live = gone & (b.btype[:nb] > 0)
        message = None
        if live.any() and self.lost_bond == "error":
            m = int(np.flatnonzero(live)[0])
            message = (f"bond {int(b.tag1[m])}-{int(b.tag2[m])} joins an atom lost through a fixed boundary at "
                       f"step {self.step} (use thermo_modify lost/bond ignore to drop such bonds)")
        self.par.check(message)
        nbonds = int(self.par.sum(int(np.count_nonzero(live))))
        if gone.any():
            b.keep(~gone)
        p.keep_local(~outside)
        before = self.natoms
        self.natoms -= len(lost)
        if self.lost == "warn":
            self.out.warning(f"Lost atoms: original {before} current {self.natoms} (step {self.step})")
        if nbonds and self.lost_bond == "warn":
            self.out.warning(f"{nbonds} bonds to lost atoms dropped (step {self.step})")

    def _resolve_bonds(self):
        p, b = self.particles, self.bonds
        missing = np.zeros(8, dtype=np.int64)
        nmiss = kneigh.resolve_bonds(p.x, self.tagmap, self.sametag, b.tag1, b.n, b.tag2, b.btype, b.i1, b.i2,
                                     missing, p.nlocal)
        if not self.par.any(nmiss > 0):
            return
        # describe the first missing bond: find the partner's position wherever it is owned
        pairs = [(int(b.tag1[m]), int(b.tag2[m])) for m in missing[:min(nmiss, 8)]]
        allpairs = sorted(set(pr for lst in self.par.allgather(pairs) for pr in lst))
        t1, t2 = allpairs[0]
        pos = np.zeros((2, 3))
        found = np.zeros(2)
        for k, tg in enumerate((t1, t2)):
            row = self.tagmap[tg] if tg < len(self.tagmap) else -1
            if 0 <= row < p.nlocal:
                pos[k] = p.x[row]
                found[k] = 1
        pos = self.par.sum(pos)
        found = self.par.sum(found)
        if found[0] and found[1]:
            dist = float(np.linalg.norm(self.box.minimum_image(pos[0] - pos[1])))
            what = (f"atoms {t1} and {t2} are {dist:.6g} apart, beyond the ghost cutoff "
                    f"{self.cutghost:.6g}")
        else:
            gone = t1 if not found[0] else t2
            what = f"atom {gone} does not exist"
        raise RunError(f"bond {t1}-{t2} cannot be computed at step {self.step}: {what}")

    def _build_neighbor_list(self):
        p = self.particles
        nlocal, nall = p.nlocal, p.nall
        if len(self.nbr_start) < nlocal + 1:
            self.nbr_start = np.zeros(nlocal + 1 + 256, dtype=np.int64)
            self.nbr2_start = np.zeros(nlocal + 1 + 256, dtype=np.int64)
        if nall:
            lo = p.x[:nall].min(axis=0)
            hi = p.x[:nall].max(axis=0)
        else:
            lo = hi = np.zeros(3)
        cut = max(self.cutneigh, 1e-12)
        ext = np.maximum(hi - lo, 0.0)
        nb = np.maximum(1, (ext / cut).astype(np.int64))
        if self.dimension == 2:
            nb[2] = 1
        limit = 4 * nall + 1000          # bins cost memory: particles spread far apart share bins
        while int(np.prod(nb)) > limit:
            k = int(np.argmax(nb))
            nb[k] = max(1, nb[k] // 2)
        n2 = np.zeros(1, dtype=np.int64)
        while True:
            npair = kneigh.build_half_list(p.x, p.tag, nlocal, nall, self.cutneigh, self.dimension, lo, hi, nb,
                                           self.nbr_start, self.nbr, self.nbr2_start, self.nbr2, n2)
            if npair <= len(self.nbr) and n2[0] <= len(self.nbr2):
                break
            if npair > len(self.nbr):
                self.nbr = np.zeros(int(npair * 1.2) + 1024, dtype=np.int32)
            if n2[0] > len(self.nbr2):
                self.nbr2 = np.zeros(int(n2[0] * 1.2) + 1024, dtype=np.int32)
        if self.special is not None:
            self.special.build(self)

    def neighbor_pairs(self):
        """(start, nbr) CSR half list of the owned rows (rank-local; see kernels.neighbor)."""
        return self.nbr_start, self.nbr

    def ghost_pairs(self):
        """(start, nbr) CSR of the owned-ghost pairs that the half list leaves to the ghost's owner
        (rank-local): with :meth:`neighbor_pairs` they give every neighbour of each owned row."""
        return self.nbr2_start, self.nbr2

    def request_rebuild(self):
        """Ask for a neighbour rebuild on this step (rank-local call; any rank asking is enough).

        A fix calls it in a hook before the step's ``neighbor`` pass (``initial_integrate``,
        ``post_integrate``), like LAMMPS's ``next_reneighbor = ntimestep``; it overrides the
        ``neigh_modify`` criterion and rides the step's one collective (:meth:`rebuild_due`)."""
        self._rebuild_requested = True

    def rebuild_due(self):
        """Apply the ``neigh_modify`` criterion (collective): True if the lists must be rebuilt now,
        or if a fix on any rank called :meth:`request_rebuild` since the last check.

        The same reduction carries the previous step's end-of-step flags (see
        :meth:`end_of_step_checks`), so a step costs one collective."""
        s = self.neighbor
        since = self.step - self.last_build
        p = self.particles
        disp = kneigh.max_displacement_sq(p.x, p.xhold, p.nlocal)
        if since < s.delay or (since % s.every) != 0 or s.once:
            flag = 0.0
        elif not s.check:
            flag = 1.0
        else:
            flag = 1.0 if disp > 0.25 * s.skin * s.skin else 0.0
        if self._rebuild_requested:
            self._rebuild_requested = False
            flag = 1.0
        # the two head slots of the pending end-of-step flags (or of a bare head) carry this check
        pending, self._pending = self._pending, None
        head = self._head if pending is None else pending
        head[0] = flag
        head[1] = 0.0 if math.isfinite(disp) else 1.0
        red = self.par.max(head)
        if pending is not None:
            self._special_breaks = bool(red[3])
            if red[2] or np.count_nonzero(red[4:]):
                self._handle_step_flags(red)
        if red[1]:
            self._raise_nonfinite()
        return bool(red[0])

    def _raise_nonfinite(self):
        p = self.particles
        i = kint.first_nonfinite(p.x, p.v, p.f, p.nlocal)
        msg = None
        if i >= 0:
            msg = (f"particle {int(p.tag[i])} has a non-finite position, velocity or force at step "
                   f"{self.step} (x = {p.x[i].tolist()}, v = {p.v[i].tolist()}, f = {p.f[i].tolist()}); "
                   f"the timestep is probably too large for the stiffest interaction")
        self.par.check(msg)
        self.par.check("non-finite value detected on another rank")

    # ---- forces --------------------------------------------------------------------------------------
    def compute_forces(self, tick):
        """Zero forces, apply the pair and bond styles, fold ghost forces back (the ``forces`` and
        ``reverse comm`` passes of a timestep; at set-up with ``tick`` False)."""
        self.apply_force_styles(tick)
        self.reverse_forces(tick)

    def apply_force_styles(self, tick=True):
        """Zero forces (and the other ``clear`` fields) and the energy/virial tally, apply the pair and bond styles (rank-local, with
        point-to-point messages inside the styles); ``tick`` False at set-up (bond timers do not
        advance)."""
        p, t = self.particles, self.timers
        p.force_clear()
        self.tally[:] = 0.0
        self.virial_wanted = not tick or self.virial_due()
        self._virial_skipped = False
        if self.pair is not None:
            t.start("pair")
            self.pair.compute(self)
            t.stop("pair")
        if self.bond_style is not None:
            t.start("bond")
            self.bond_style.compute(self, tick)
            self._bond_virial_due = True
            t.stop("bond")

    def ghost_forces(self):
        """Whether the force styles may leave forces in ghost rows (a bond style, or a pair style that
        says so: :meth:`pshell.styles.pair.Pair.ghost_forces`); the same on every rank."""
        return self.bond_style is not None or (self.pair is not None and self.pair.ghost_forces())

    def reverse_forces(self, tick=True):
        """Sum the ghosts' forces onto their owners, when a force style left any there (otherwise no
        message, and the ghost rows of ``f`` hold nothing anyone reads), with the per-row sums of the
        fixes' ``force_reverse_rider`` in the same message; invariants after the forces (--check)."""
        riders = tuple(f.force_reverse_rider(self) for f in self._force_riders)
        names = (("f",) if self.ghost_forces() else ()) + riders
        if names:
            t = self.timers
            t.start("comm")
            self.exchange.reverse(names if len(names) > 1 else names[0])
            t.stop("comm")
        if tick and self.checks is not None:
            self.checks.after_forces(self)

    def local_tally(self):
        """Rank-local [pair energy, virial xx yy zz xy xz yz, bond energy] of the last force call (energy
        units).

        The bond style's virial and energy are added the first time they are asked for after the
        force call, from the positions and bond forces of that call (bitwise what an inline tally
        gives): most steps print no pressure.  Positions change only in a timestep, after the next
        force call has reset the tally, or in a deck command, before which :meth:`settle` completes
        it."""
        if self._bond_virial_due:
            self._bond_virial_due = False
            self.bond_style.add_virial(self)
        return self.tally

    def tally_pair_virial(self, virial):
        """A pair style's virial (6,) [xx, yy, zz, xy, xz, yz] (energy units, rank-local) into the tally
        when this force call forms it (``virial_wanted``); otherwise the style left it out, and
        :meth:`virial_tally` refuses to be read until the next force call."""
        if self.virial_wanted:
            self.tally[1:7] += virial
        else:
            self._virial_skipped = True

    def virial_tally(self):
        """:meth:`local_tally` for a reader of the virial (pressure, restart files): refused when the
        last force call left the pair virial out, so a reader :meth:`virial_due` missed fails loudly
        instead of giving a wrong pressure."""
        if self._virial_skipped:
            raise RuntimeError(f"pshell: the pressure of step {self.step} was asked for, but that step's force "
                               f"call left the pair virial out (Simulation.virial_due missed a reader); "
                               f"please report this deck")
        return self.local_tally()

    def settle(self):
        """Complete what was left for later from the last force call (rank-local): called before every
        deck command, which may change the positions it depends on."""
        self.local_tally()

    # ---- run -----------------------------------------------------------------------------------------------
    def setup(self):
        """Prepare a run (collective): validate styles, size cutoffs, rebuild and compute forces only
        if the state changed since they were last valid."""
        self.require_box("run")
        if self.natoms == 0:
            self.update_natoms()
        for m in range(1, self.ntypes + 1):
            if not self.type_mass_set[m]:
                raise DeckError(f"no mass set for atom type {m} (use the mass command)")
        self.special = None
        if self.pair is not None:
            self.pair.init(self)
        for f in self.fixes:
            f.init(self)
        if self.bond_style is not None:
            self.bond_style.init(self)
        self.passes = Step(self)
        self._virial_every_step = self.virial_every_step()
        self._expression_fixes = [f for f in self.fixes if f.evaluates_expressions]
        self._force_riders = [f for f in self.fixes if f.force_reverse_rider is not None and f.implements("post_force")]
        builds = self.nbuilds
        self.ensure_lists()
        if self.bond_style is not None and self.nbuilds == builds:
            self.bond_style.check_network(self)   # the timestep may have changed since the last build
        groups = [f for f in self.fixes if getattr(f, "setup_group", None) is not None]
        if self.forces_valid and groups and self.par.any(any([f.setup_group(self) for f in groups])):
            self.forces_valid = False   # a dynamic group changed: its post_force fixes must act anew
        if not self.forces_valid:
            # a command such as velocity changed owned rows without a rebuild: refresh the ghosts
            self.exchange.forward(self.passes.ghost_fields if len(self.passes.ghost_fields) > 2 else ("x", "v"))
            self.passes.hooks["pre_force"].run_untimed()
            self.compute_forces(tick=False)
            for f in groups:
                f.setup_group(self)     # LAMMPS's FixGroup::setup: after the forces, before post_force
            self.passes.hooks["post_force"].run_untimed()
            error, self.local_error = self.local_error, None
            self.par.check(error)       # a style's error in the set-up forces stops every rank here
            self.forces_valid = True
        for f in self.fixes:
            f.setup(self)

    def stability_probe(self, btypes, w, g):
        """Record, per bond type, the worst W = dt*sqrt(k_eff/mu), G = dt*gamma/mu and W^2 + 2G of
        bonds that enabled this step (rank-local; reduced with the next step's collective).

        Velocity Verlet with the damping taken at the half-step velocity is stable for a pair while
        W^2 + 2G < 4: W < 2 undamped, G < 2 without stiffness (measured in docs/verification.md)."""
        if self._stability is None:
            self._stability = np.zeros((4, self.nbondtypes + 1))
        np.maximum.at(self._stability[0], btypes, w)
        np.maximum.at(self._stability[1], btypes, g)
        np.maximum.at(self._stability[2], btypes, w * w + 2.0 * g)
        np.maximum.at(self._stability[3], btypes, timestep_excess(w, g))

    def end_of_step_checks(self):
        """End-of-step checks: an error raised by a style on any rank, and the stability limits of
        newly enabled bonds (SPEC 10).  The flags are reduced with the next step's neighbour check
        (or by :meth:`flush_checks` after the last step), so they cost no extra collective; then
        invariants (--check)."""
        # [neighbour head (2), error, special-list breaks to sync, stability (4, nt + 1)]
        size = 4 + 4 * (self.nbondtypes + 1)
        flags = self._flags
        if len(flags) != size:
            flags = self._flags = np.zeros(size)
        flags[:2] = 0.0
        flags[2] = 1.0 if self.local_error else 0.0
        flags[3] = 1.0 if self.special is not None and self.special.has_breaks() else 0.0
        if self._stability is not None:
            flags[4:] = self._stability.ravel()
            self._stability = None
        else:
            flags[4:] = 0.0
        self._pending = flags
        self._pending_step = self.step
        if self.checks is not None:
            self.checks.check(self)

    def flush_checks(self):
        """Reduce and act on end-of-step flags still pending (collective; after a run's last step)."""
        pending, self._pending = self._pending, None
        if pending is not None:
            self._handle_step_flags(self.par.max(pending))

    def take_special_breaks(self):
        """Whether any rank recorded special-list breaks before this step's neighbour check, as its
        reduction carried them (same on every rank), or None when no reduction carried them since the
        last call (the caller reduces it itself).  Read once: :meth:`SpecialWeights.sync`."""
        known, self._special_breaks = self._special_breaks, None
        return known

    def _handle_step_flags(self, flags):
        """Act on reduced end-of-step flags (the layout of :meth:`end_of_step_checks`)."""
        nt = self.nbondtypes
        step = self._pending_step
        if flags[2]:
            error, self.local_error = self.local_error, None
            self.par.check(error)
        stab = flags[4:].reshape(4, nt + 1)
        for t in range(1, nt + 1):
            w, g, c, shrink = stab[0, t], stab[1, t], stab[2, t], stab[3, t]
            if w >= 2.0:
                self.warn_once(("verlet", t),
                               f"bond type {t}: dt*sqrt(k_eff/mu) = {w:.4g} >= 2 at step {step}: velocity "
                               f"Verlet is unstable for this bond; use a timestep below "
                               f"{round_down(self.dt * 2.0 / w)}")
            if g >= 2.0:
                self.warn_once(("damping", t),
                               f"bond type {t}: dt*gamma/mu = {g:.4g} >= 2 at step {step}: the explicit "
                               f"damping is unstable; use a timestep below {round_down(self.dt * 2.0 / g)}")
            if c >= 4.0 and w < 2.0 and g < 2.0:
                self.warn_once(("combined", t),
                               f"bond type {t}: (dt*sqrt(k_eff/mu))^2 + 2 dt*gamma/mu = {c:.4g} >= 4 at step "
                               f"{step}: stiffness and damping together make velocity Verlet unstable; use a "
                               f"timestep below {round_down(self.dt / shrink)}")
