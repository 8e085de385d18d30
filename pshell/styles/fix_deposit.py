"""``fix ID group deposit N type M seed keyword values ...``: insert an atom or a molecule every M
steps, N times (LAMMPS ``fix_deposit.cpp``, same random numbers, positions, velocities, IDs, bonds).

Keywords: ``region ID`` (required; side in, with a finite extent inside the box), ``mol ID`` (a
template of the ``molecule`` command; ``type`` is then an offset added to its types), ``near R``,
``attempt Q`` (default 10), ``rate V``, ``vx|vy|vz lo hi``, ``id max|next``, ``global lo hi``,
``local lo hi delta``, ``orient rx ry rz``, ``gaussian xmid ymid zmid sigma``, ``target tx ty tz``,
``units lattice|box`` (default lattice: near, vx.., global/local, rate, gaussian, target in lattice
spacings).  ``molfrac`` (one template only), ``rigid``, ``shake``, ``var``/``set`` are refused by name.

The generator is one RanPark(seed) with 30 warm-up draws, the same on every rank; each attempt
draws, in LAMMPS's order: a point of the region's bounding box until the region contains it
(gaussian: around the centre), [global/local: the height above the highest atom], [mol: the
template choice, 3d: a random axis, the angle], then after a successful overlap test the
velocity.  A molecule is rotated about its geometric centre, which is placed at the point;
positions are remapped into periodic dimensions (image flags kept).  IDs are ``maxID + 1 ...``
with maxID the largest ID present (``id max``) or the one after the last insertion (``id next``),
so they do not depend on the rank count; each atom goes to the rank owning its position, each
template bond to the owner of its lower-ID atom.  In 2d the z of the point is drawn from the
region's z extent like LAMMPS (the template has z = 0), so deposited atoms keep that small z.

Insertion steps are ``first + k M`` (first = the step after the fix is defined) up to N successes;
the fix asks for a neighbour rebuild on such a step (``post_integrate``) and inserts in
``pre_exchange``, before atoms are wrapped and migrated.  An unsuccessful insertion (all attempts
overlap) warns once and counts nothing (LAMMPS).  ``f_ID`` is the number of insertions so far.
State (generator, counters) is kept by restart files; redefining the fix with other arguments
starts afresh, as in LAMMPS.
"""

import math

import numpy as np

from ..commands.molecule import add_molecules, check_types, template
from ..commands.setup import add_atoms
from ..deck.args import positive, to_float, to_int
from ..errors import DeckError, NotImplementedInPshell
from ..geometry.molecule import place, remap, rotation
from ..random_park import RanPark, check_seed
from .base import Fix, register

WARMUP = 30          # LAMMPS warms the generator up 30 times after seeding
NWORDS = {"region": 1, "mol": 1, "near": 1, "attempt": 1, "rate": 1, "vx": 2, "vy": 2, "vz": 2, "id": 1,
          "global": 2, "local": 3, "orient": 3, "gaussian": 4, "target": 3, "units": 1}
REFUSED = {"molfrac": "one molecule template per fix (no molecule sets)", "rigid": "pshell has no rigid bodies",
           "shake": "pshell has no fix shake", "var": "give the region instead", "set": "give the region instead"}


@register("fix", "deposit")
class FixDeposit(Fix):
    """See the module docstring.  All methods are collective (every rank draws the same numbers)."""

    def __init__(self, sim, fid, group, args):
        super().__init__(sim, fid, group, args)
        if len(args) < 4:
            raise DeckError("fix deposit: expected N type M seed, then keywords (region is required)")
        self.ninsert = int(positive(to_int(args[0], "fix deposit N"), "fix deposit N", allow_zero=True))
        self.ntype = to_int(args[1], "fix deposit type")
        self.nfreq = int(positive(to_int(args[2], "fix deposit M"), "fix deposit M"))
        self.seed = to_int(args[3], "fix deposit seed")
        check_seed(self.seed, "fix deposit")
        o = self._options(sim, args[4:])
        box = sim.box
        if self.mol is None and not 1 <= self.ntype <= sim.ntypes:
            raise DeckError(f"fix deposit: atom type {self.ntype} is out of range 1..{sim.ntypes}")
        if self.mol is not None:
            check_types(sim, self.mol, self.ntype, "fix deposit")
        if self.region is None:
            raise DeckError("fix deposit: a region is required (region ID)")
        if not self.region.interior:
            raise DeckError(f"fix deposit: region {self.region.id} must be side in")
        ext = self.region.bbox()
        if ext is None:
            raise DeckError(f"fix deposit: region {self.region.id} has no finite extent (an INF bound)")
        self.lo_ext, self.hi_ext = (np.asarray(e, dtype=np.float64) for e in ext)
        if np.any(self.lo_ext < box.lo) or np.any(self.hi_ext > box.hi):
            raise DeckError(f"fix deposit: region {self.region.id} extends outside the simulation box")
        # lengths and speeds in lattice spacings unless units box (LAMMPS scales them once, here)
        sx, sy, sz = sim.lattice.spacing() if o["units"] == "lattice" else (1.0, 1.0, 1.0)
        up = sy if sim.dimension == 2 else sz
        self.lo_h, self.hi_h, self.rate = o["lo"] * up, o["hi"] * up, o["rate"] * up
        self.deltasq = (o["delta"] * o["delta"]) * (sx * sx)     # grouped as LAMMPS: deltasq *= xscale*xscale
        self.nearsq = (o["near"] * o["near"]) * (sx * sx)
        self.vlo = np.array([o["vx"][0] * sx, o["vy"][0] * sy, o["vz"][0] * sz])
        self.vhi = np.array([o["vx"][1] * sx, o["vy"][1] * sy, o["vz"][1] * sz])
        self.mid = np.array(o["gaussian"][:3]) * (sx, sy, sz)
        self.sigma = o["gaussian"][3] * sx
        self.target = None if o["target"] is None else np.array(o["target"]) * (sx, sy, sz)
        self.orient = o["orient"]
        self.random = RanPark(self.seed)
        for _ in range(WARMUP):
            self.random.uniform()
        self.maxtag_all = self._find_maxid(sim) if self.idnext else 0
        self.next_step = sim.step + 1
        self.nfirst = self.next_step - self.nfreq
        self.ninserted = 0
        self.warned = False

    def _options(self, sim, words):
        o = {"near": 0.0, "attempt": 10, "rate": 0.0, "vx": (0.0, 0.0), "vy": (0.0, 0.0), "vz": (0.0, 0.0),
             "lo": 0.0, "hi": 0.0, "delta": 0.0, "units": "lattice", "gaussian": (0.0, 0.0, 0.0, 1.0),
             "target": None, "orient": None}
        self.region, self.mol, self.idnext, self.mode_height, self.gaussian = None, None, False, None, False
        i = 0
        while i < len(words):
            kw = words[i]
            if kw in REFUSED:
                raise NotImplementedInPshell(f"fix deposit {kw}", REFUSED[kw])
            if kw not in NWORDS:
                raise DeckError(f"fix deposit: unknown keyword '{kw}'")
            vals = words[i + 1:i + 1 + NWORDS[kw]]
            if len(vals) < NWORDS[kw]:
                raise DeckError(f"fix deposit {kw}: expected {NWORDS[kw]} value(s), got {len(vals)}")
            i += 1 + NWORDS[kw]
            if kw == "region":
                if vals[0] not in sim.regions:
                    raise DeckError(f"fix deposit: unknown region '{vals[0]}'")
                self.region = sim.regions[vals[0]]
            elif kw == "mol":
                self.mol = template(sim, vals[0], "fix deposit")
            elif kw == "id":
                if vals[0] not in ("max", "next"):
                    raise DeckError(f"fix deposit id: expected max or next, got '{vals[0]}'")
                self.idnext = vals[0] == "next"
            elif kw == "units":
                if vals[0] not in ("box", "lattice"):
                    raise DeckError(f"fix deposit units: expected box or lattice, got '{vals[0]}'")
                o["units"] = vals[0]
            elif kw == "attempt":
                o["attempt"] = int(positive(to_int(vals[0], "fix deposit attempt"), "fix deposit attempt"))
            elif kw == "near":
                o["near"] = positive(to_float(vals[0], "fix deposit near"), "fix deposit near", allow_zero=True)
            elif kw == "rate":
                o["rate"] = to_float(vals[0], "fix deposit rate")
            elif kw in ("vx", "vy", "vz"):
                o[kw] = tuple(to_float(v, f"fix deposit {kw}") for v in vals)
            elif kw in ("global", "local"):
                self.mode_height = kw
                o["lo"], o["hi"] = (to_float(v, f"fix deposit {kw}") for v in vals[:2])
                if kw == "local":
                    o["delta"] = to_float(vals[2], "fix deposit local delta")
            elif kw == "gaussian":
                o["gaussian"] = tuple(to_float(v, "fix deposit gaussian") for v in vals)
                self.gaussian = True
            elif kw == "target":
                o["target"] = tuple(to_float(v, "fix deposit target") for v in vals)
            elif kw == "orient":
                r = [to_float(v, "fix deposit orient") for v in vals]
                if sim.dimension == 2 and (r[0] != 0.0 or r[1] != 0.0):
                    raise DeckError("fix deposit orient: in 2d the axis must be 0 0 rz")
                if not any(r):
                    raise DeckError("fix deposit orient: the axis must not be zero")
                o["orient"] = r
        self.maxattempt = o["attempt"]
        return o

    # ---- the run -----------------------------------------------------------------------------------
    def init(self, sim):
        """LAMMPS's setup_pre_exchange: the next insertion step after the current one."""
        if self.ninserted < self.ninsert:
            self.next_step = self.nfirst + ((sim.step - self.nfirst) // self.nfreq) * self.nfreq + self.nfreq
        else:
            self.next_step = None
        if self.mol is not None:
            sim.max_bond_created = max(sim.max_bond_created, self.mol.longest_bond())

    def post_integrate(self, sim):
        if sim.step == self.next_step:
            sim.request_rebuild()

    def pre_exchange(self, sim):
        if sim.step != self.next_step:
            return
        natom = self._insert(sim)
        if natom:
            self.ninserted += 1
            self.maxtag_all += natom
        elif not self.warned:
            self.warned = True
            sim.out.warning("One or more particle depositions were unsuccessful")
        self.next_step = self.next_step + self.nfreq if self.ninserted < self.ninsert else None

    def _find_maxid(self, sim):
        p = sim.particles
        return int(sim.par.max(int(p.tag[:p.nlocal].max()) if p.nlocal else 0))

    def _point(self, sim, offset):
        """A random point of the region (the molecule's centre), before the height adjustment."""
        u = self.random
        reg = self.region
        while True:
            if self.gaussian:
                c = np.array([self.mid[d] + u.gaussian() * self.sigma for d in range(3)])
            else:
                c = np.array([self.lo_ext[d] + u.uniform() * (self.hi_ext[d] - self.lo_ext[d]) for d in range(3)])
            if reg.contains(c[None, :])[0]:
                break
        c[1 if sim.dimension == 2 else 2] += offset
        return c

    def _insert(self, sim):
        from ..kernels import deposit as kdep     # compiled only by scenes that deposit
        """One insertion with up to ``attempt`` tries; returns the number of atoms inserted (0 on failure)."""
        p, box, u = sim.particles, sim.box, self.random
        if not self.idnext:
            self.maxtag_all = self._find_maxid(sim)
        offset = (sim.step - self.nfirst) * sim.dt * self.rate if self.rate else 0.0
        periodic = kdep.periodic_flags(box)
        prd = np.ascontiguousarray(box.prd, dtype=np.float64)
        dim = 1 if sim.dimension == 2 else 2
        n = p.nlocal
        for _ in range(self.maxattempt):
            coord = self._point(sim, offset)
            if self.mode_height is not None:
                top = kdep.highest(p.x, n, dim, float(box.lo[dim]), coord, int(self.mode_height == "local"),
                                   self.deltasq, periodic, prd)
                coord[dim] = float(sim.par.max(top)) + self.lo_h + u.uniform() * (self.hi_h - self.lo_h)
            if self.mol is None:
                coords, image = coord[None, :].copy(), np.zeros((1, 3), dtype=np.int32)
            else:
                u.uniform()                                   # the template choice (one template)
                if sim.dimension == 3:
                    axis = self.orient if self.orient else [u.uniform() - 0.5, u.uniform() - 0.5, u.uniform() - 0.5]
                else:
                    axis = [0.0, 0.0, 1.0]
                theta = u.uniform() * 2.0 * math.pi
                coords, image = remap(place(rotation(axis, theta), self.mol.dx, coord), box)
            coords = np.ascontiguousarray(coords)
            if sim.par.max(kdep.any_closer(coords, p.x, n, self.nearsq, periodic, prd)):
                continue
            v = np.array([self.vlo[d] + u.uniform() * (self.vhi[d] - self.vlo[d]) for d in range(3)])
            if self.target is not None:
                speed = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
                dl = self.target - coord
                rsq = dl[0] * dl[0] + dl[1] * dl[1] + dl[2] * dl[2]
                if rsq > 0.0:
                    v = dl * math.sqrt(1.0 / rsq) * speed
            self._add(sim, coords, image, v)
            return len(coords)
        return 0

    def _add(self, sim, coords, image, v):
        """Create the atoms (IDs maxtag_all + 1 ...) and, for a molecule, its bonds."""
        extra = {"v": np.broadcast_to(v, coords.shape), "mask": 1 | self.groupbit}
        if self.mol is None:
            extra.update(image=image, xref=coords + image * sim.box.prd)
            add_atoms(sim, coords, self.ntype, extra, first=self.maxtag_all + 1, in_step=True)
        else:
            add_molecules(sim, coords, image, self.mol, self.ntype, extra, first=self.maxtag_all + 1, in_step=True)

    # ---- output and restarts ---------------------------------------------------------------------------
    def value(self, sim, index):
        if index is not None:
            raise DeckError(f"f_{self.id} (fix deposit) is a scalar: use it without an index")
        return float(self.ninserted)

    def state(self):
        return {"args": self.args, "random": self.random.state(), "ninserted": self.ninserted,
                "nfirst": self.nfirst, "maxtag_all": self.maxtag_all, "warned": self.warned}

    def load_state(self, s):
        if s["args"] != self.args:
            return                     # another deposit under the same ID starts afresh (LAMMPS)
        self.random.reset(s["random"])
        self.ninserted, self.nfirst = int(s["ninserted"]), int(s["nfirst"])
        self.maxtag_all, self.warned = int(s["maxtag_all"]), bool(s["warned"])
