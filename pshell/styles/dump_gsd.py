"""``dump ID group gsd N FILE [value ...]``: a binary trajectory with bonds, in the GSD format with
the HOOMD schema (the ``gsd`` package), which OVITO, MDAnalysis, freud and HOOMD-blue read.

A pshell extension (LAMMPS has no gsd dump).  Every ``N`` steps the group's particles and the live
bonds (type > 0) between them are gathered to rank 0, which appends one frame: the file is opened,
the frame written, the file closed, so every frame written before a crash stays readable.  Memory
on rank 0 grows with the group (as for ``dump custom``); the gather is one Gatherv of particles and
one of bonds per frame.

Each frame holds only standard HOOMD-schema chunks for the configuration, particles and bonds,
written in every frame (no reliance on frame-0 defaults), plus pshell's extras under ``log/``:

============================== ======================================================================
configuration/step             timestep number
configuration/dimensions       2 or 3 (``dimension``)
configuration/box              Lx Ly Lz 0 0 0 (Lz = 0 in 2D, as the schema and HOOMD want)
particles/N, types, typeid     types named "1".."ntypes"; typeid = type - 1
particles/mass                 per-particle mass
particles/position             wrapped into the box, which the schema centres on the origin:
                               position = x - (lo + hi) / 2 (float32; z = 0 in 2D)
particles/image                image flags after that wrap
particles/velocity             velocity (float32)
bonds/N, types, typeid, group  live bonds (pending and enabled) with both ends in the group;
                               types "1".."nbondtypes"; group = the particles' rows in this frame
log/particles/id               the pshell atom id of each row (rows are in ascending id order)
log/particles/VALUE            each per-atom value asked for (float64), named as in the deck
log/time, log/dt               simulation time of the frame and the timestep size (time units)
log/box_lo, log/box_hi         bounds of the frame's box in pshell's coordinates (length; below)
log/units, log/pshell_version  the unit style (lj or si) and the writer's version (strings)
============================== ======================================================================

The schema's box is periodic in every dimension (HOOMD, freud and OVITO treat it so).  Along a
non-periodic dimension the frame's box is therefore pshell's box widened to hold every particle (a
shrink-wrapped box lags its particles between neighbour-list builds; the schema requires every
position inside the box) and then by the ghost cutoff on each side, so that no two particles are
within interaction range through the box face; ``log/box_lo`` and ``log/box_hi`` give that box.  No per-bond values are logged: ``gsd.hoomd.read_log`` needs every log
chunk to keep its shape from frame to frame, and the number of bonds changes.
"""

import numpy as np

from .. import __version__
from ..errors import DeckError
from .base import register
from .dumps import DumpCustom

KEYWORDS = ("every", "first", "append")      # dump_modify keywords that apply to this style


def _load_gsd():
    """The ``gsd.fl`` module, or a DeckError saying how to install it (same on every rank)."""
    try:
        import gsd.fl
        import gsd.version
    except ImportError:
        raise DeckError("dump gsd needs the Python package gsd: pip install gsd") from None
    return gsd


@register("dump", "gsd")
class DumpGSD(DumpCustom):
    """Per-frame particles, bonds and metadata of the group in a GSD (HOOMD schema) file."""

    min_fields = 0

    def __init__(self, sim, did, group, args):
        self.gsd = _load_gsd()
        super().__init__(sim, did, group, args)

    def modify(self, args):
        i = 0
        while i < len(args):
            if args[i] not in KEYWORDS:
                raise DeckError(f"dump_modify {self.id}: '{args[i]}' does not apply to dump gsd (it accepts "
                                f"{', '.join(KEYWORDS)}; particles are always in id order and every frame "
                                f"carries its time and units)")
            i += 2
        super().modify(args)

    def write(self, sim):
        """Gather and append one frame (collective; rank 0 writes)."""
        self.last_step = sim.step
        frame = self.gather_frame(sim)
        sim.par.root_io(lambda: self._write_frame(sim, frame), f"dump {self.id}")

    # ---- gathering (collective) ----------------------------------------------------------------------
    def gather_frame(self, sim):
        """Rank 0: (particle rows sorted by tag, bond rows); None elsewhere."""
        p, b = sim.particles, sim.bonds
        n = p.nlocal
        sel = (p.mask[:n] & self.groupbit) != 0
        values = self.columns(sim)[sel]
        rows = np.zeros(int(sel.sum()), dtype=[("tag", np.int64), ("type", np.int32), ("mass", np.float64),
                                               ("x", np.float64, 3), ("v", np.float64, 3), ("image", np.int32, 3),
                                               ("values", np.float64, (values.shape[1],))])
        rows["tag"] = p.tag[:n][sel]
        rows["type"] = p.type[:n][sel]
        rows["mass"] = p.mass[:n][sel]
        rows["x"] = p.x[:n][sel]
        rows["v"] = p.v[:n][sel]
        rows["image"] = p.image[:n][sel]
        rows["values"] = values
        live = np.flatnonzero(b.btype[:b.n] > 0)
        bonds = np.zeros(len(live), dtype=[("tag1", np.int64), ("tag2", np.int64), ("btype", np.int32)])
        for name in bonds.dtype.names:
            bonds[name] = getattr(b, name)[live]
        rows = sim.par.gather_rows(rows)
        bonds = sim.par.gather_rows(bonds)
        if rows is None:
            return None
        return rows[np.argsort(rows["tag"], kind="stable")], bonds

    # ---- writing (rank 0) ------------------------------------------------------------------------------
    def _write_frame(self, sim, frame):
        rows, bonds = frame
        fname = self.file.replace("*", str(sim.step))
        fresh = "*" in self.file or not (self._opened or self.append)
        self._opened = True
        chunks = frame_chunks(sim, rows, bonds, self.fields)
        gsd = self.gsd
        try:
            with gsd.fl.open(name=fname, mode="w" if fresh else "a", application=f"pshell {__version__}",
                             schema="hoomd", schema_version=[1, 4]) as f:
                for name, data in chunks:
                    f.write_chunk(name, data)
                f.end_frame()
        except RuntimeError as e:             # gsd reports a foreign or damaged file this way
            raise OSError(f"cannot append a frame to '{fname}': {e}") from None


def frame_chunks(sim, rows, bonds, fields):
    """(name, array) of one frame in the HOOMD schema for particle ``rows`` (sorted by tag) and
    ``bonds`` (gathered rows of the bond table), see the module docstring (rank 0)."""
    box = sim.box
    two_d = sim.dimension == 2
    x, image = wrap(box, rows["x"], rows["image"])
    lo, hi = box.lo.copy(), box.hi.copy()
    pad = max(sim.cutghost, 0.0)
    for k in range(3):                     # non-periodic: every particle inside, none in range across
        if not box.periodic[k]:
            lo[k] = min(lo[k], x[:, k].min(initial=lo[k])) - pad
            hi[k] = max(hi[k], x[:, k].max(initial=hi[k])) + pad
    length = (hi - lo).astype(np.float32)
    position = (x - 0.5 * (lo + hi)).astype(np.float32)
    half = 0.5 * length
    position = np.clip(position, -half, np.nextafter(half, np.float32(0.0)))    # float32 rounding at +L/2
    velocity = rows["v"].astype(np.float32)
    if two_d:
        length[2] = 0.0
        position[:, 2] = 0.0
        velocity[:, 2] = 0.0
        image[:, 2] = 0
    tags = rows["tag"]
    at1 = np.searchsorted(tags, bonds["tag1"])
    at2 = np.searchsorted(tags, bonds["tag2"])
    n = len(tags)
    inside = (at1 < n) & (at2 < n)
    inside[inside] &= (tags[at1[inside]] == bonds["tag1"][inside]) & (tags[at2[inside]] == bonds["tag2"][inside])
    bonds = bonds[inside]
    chunks = [
        ("configuration/step", np.array([sim.step], dtype=np.uint64)),
        ("configuration/dimensions", np.array([sim.dimension], dtype=np.uint8)),
        ("configuration/box", np.array([length[0], length[1], length[2], 0.0, 0.0, 0.0], dtype=np.float32)),
        ("particles/N", np.array([n], dtype=np.uint32)),
        ("particles/types", type_names(sim.ntypes)),
        ("particles/typeid", (rows["type"] - 1).astype(np.uint32)),
        ("particles/mass", rows["mass"].astype(np.float32)),
        ("particles/position", position),
        ("particles/velocity", velocity),
        ("particles/image", image.astype(np.int32)),
        ("bonds/N", np.array([len(bonds)], dtype=np.uint32)),
        ("bonds/typeid", (bonds["btype"] - 1).astype(np.uint32)),
        ("bonds/group", np.stack([at1[inside], at2[inside]], axis=1).astype(np.uint32).reshape(len(bonds), 2)),
        ("log/particles/id", tags.astype(np.int64)),
    ]
    if sim.nbondtypes:                     # an empty types matrix does not read back: leave it out
        chunks.append(("bonds/types", type_names(sim.nbondtypes)))
    chunks += [(f"log/particles/{f}", np.ascontiguousarray(rows["values"][:, k])) for k, f in enumerate(fields)]
    chunks += [
        ("log/time", np.array([sim.time], dtype=np.float64)),
        ("log/dt", np.array([sim.dt], dtype=np.float64)),
        ("log/box_lo", lo),
        ("log/box_hi", hi),
        ("log/units", sim.units.style),
        ("log/pshell_version", __version__),
    ]
    return chunks


def wrap(box, x, image):
    """Positions (n, 3) wrapped into the box along periodic dimensions and the matching image
    flags (copies; between neighbour-list builds particles may sit slightly outside)."""
    x = x.copy()
    image = image.copy()
    for k in range(3):
        if box.periodic[k]:
            shift = np.floor((x[:, k] - box.lo[k]) / box.prd[k])
            x[:, k] -= shift * box.prd[k]
            image[:, k] += shift.astype(np.int32)
    return x, image


def type_names(ntypes):
    """HOOMD ``types`` chunk: names "1".."ntypes" as null-terminated rows of an int8 matrix."""
    names = [str(t).encode() for t in range(1, ntypes + 1)]
    width = max((len(s) for s in names), default=0) + 1
    out = np.zeros((len(names), width), dtype=np.int8)
    for i, s in enumerate(names):
        out[i, :len(s)] = np.frombuffer(s, dtype=np.int8)
    return out
