"""Restart files: one HDF5 file written collectively by all ranks (parallel HDF5, h5py ``mpio``).

Layout (version 3, documented for other readers in ``docs/restart-format.md``):

* root attributes ``format = "pshell-restart"``, ``version``, ``pshell_version``, ``step``, ``time``,
  ``dt``, ``units``, ``dimension``, ``atom_style``, ``natoms``, ``nbonds``, ``nprocs`` (ranks that
  wrote it), ``fields`` (JSON: the per-atom fields of ``/particles``, each with dtype, shape and
  flags, :meth:`pshell.state.fields.Field.spec`) and ``state`` (JSON: box, types and masses, groups,
  styles and coefficients, fix states, neighbour settings, cutoffs of the last neighbour build,
  energy/virial of the last force call);
* ``/particles``: every particle, sorted by tag, one compound row each: the scene's fields with the
  ``restart`` flag (:mod:`pshell.state.fields`; e.g. tag type mask x v f image mass xhold, plus xref
  for bond styles, status rho drho pressure viscosity for rheo, and coord rsurface of fix rheo);
* ``/bonds``: every bond, sorted by (tag1, tag2): tag1 tag2 btype r0 timer enabled fbond, plus
  ``slot``, the bond's row in its owner's table (so the same rank count restores the same order);
* ``/broken_records``: broken-bond records not yet published (columns of
  :data:`pshell.output.broken_log.LOG_DTYPE`).  Version 1 files (records without type, step, r0,
  strain) are still read: see :func:`_records_of`.  Files before version 3 have no ``fields``
  attribute: their particle columns are the fixed layout of their time (every field for every style,
  the RHEO phase in a separate ``phase`` column), which :func:`_particle_fields` maps onto this
  layout.

Writing: rows are redistributed so that rank r holds the r-th range of tags, sorted; datasets and
attributes are created collectively; each rank writes its slab at the offset of an exclusive scan.
The file is written under a temporary name (``NAME.tmpPID``) and renamed by rank 0 after every
rank closed it, so a crash or kill mid-write leaves the previous file intact (the next run in that
directory removes the temporary of a killed run, :mod:`pshell.io.outfiles`).  Writing changes
nothing in the run.

Faults: rank 0 first allocates the file's estimated size for real (so a full disk or a quota is
found before HDF5 is asked to write: HDF5 reports ENOSPC only at its final flush, on some ranks,
and h5py crashed on such a file); a write that fails anyway is reported on every rank as one line
naming the file and the step, the temporary file is removed and the previous file is untouched.

Reading works on any number of ranks: rank 0 first checks the file with the serial driver (so a
damaged, foreign or newer file gives one clear error on every rank, never a hang), then every rank
reads a slab and rows travel to their owners.  On the rank count that wrote the file the state is
rebuilt from the positions of the last neighbour build, which reproduces ghosts, lists and bond
order exactly: the continuation is bitwise identical to the uninterrupted run.
"""

import errno
import json
import os
import time

import h5py
import numpy as np

from .. import __version__
from ..errors import DeckError, RunError
from ..output.broken_log import from_layout_1
from . import h5close
from .outfiles import failure_reason, path_problem, remove_quietly, reserve_space, tmp_name
from ..state.box import Box
from ..state import fields as fl
from ..state.status import PHASECHECK, SURFACECHECK
from ..styles.broken_records import RECORD_DTYPE

FORMAT = "pshell-restart"
VERSION = 3               # 2: broken-bond records with type, step, time, r0, strain; 3: the field list
OVERHEAD_BYTES = 65536     # HDF5 superblock, object headers and attributes besides ``state``


def bond_file_dtype(bonds):
    """Row of the ``/bonds`` dataset: the table's persistent columns (core and the styles' history)
    and the row's slot in its rank's table."""
    return np.dtype(bonds.dtype.descr + [("slot", np.int64)])


# ---- writing ---------------------------------------------------------------------------------------------
def _by_tag_range(par, rows, key, maxkey):
    """Send rows to the rank owning their key's range (keys 1..maxkey split in equal ranges); sorted."""
    if par.size > 1:
        width = max(1, -(-maxkey // par.size))
        dest = np.minimum((rows[key] - 1) // width, par.size - 1).astype(np.int64)
        rows = par.alltoall_rows(rows, dest)
    return rows


def _write_slab(par, f, name, rows, dtype):
    """Collective dataset creation, then this rank's rows at its exclusive-scan offset."""
    total = int(par.sum(len(rows)))
    offset = par.exscan(len(rows))
    ds = f.create_dataset(name, shape=(total,), dtype=dtype)
    failed = None
    try:
        if len(rows):
            ds[offset:offset + len(rows)] = rows
    except (OSError, RuntimeError) as e:
        failed = e                 # every rank must learn of it before the next collective call
    finally:
        h5close.close(ds.id)
    if par.any(failed is not None):
        raise failed or OSError(errno.EIO, "another rank could not write its part")


def simulation_state(sim):
    """Everything besides the per-particle and per-bond rows, as plain data (same on all ranks)."""
    bs = sim.bond_style
    fixes = {f.id: {"style": f.style, "group": f.group, "args": f.args, "state": f.state()} for f in sim.fixes
             if f.style != "STORE/LOCAL"}
    fixes.update({fid: {"style": st, "group": g, "args": a, "state": s}
                  for fid, (st, g, a, s) in sim.saved_fix_states.items() if fid not in fixes})
    return {
        "box": sim.box.state(),
        "ntypes": sim.ntypes, "nbondtypes": sim.nbondtypes,
        "type_mass": sim.type_mass.tolist(), "type_mass_set": sim.type_mass_set.tolist(),
        "groups": sim.groups.bits,
        "maxtag": sim.maxtag,
        "pair": sim.pair.state() if sim.pair is not None else None,
        "bond": bs.state() if bs is not None else None,
        "records": ({"total_published": bs.records.total_published} if bs is not None else None),
        "fixes": fixes,
        "neighbor": {"skin": sim.neighbor.skin, "every": sim.neighbor.every, "delay": sim.neighbor.delay,
                     "check": sim.neighbor.check, "once": sim.neighbor.once},
        "comm": {"vel": sim.comm_vel, "cutoff": sim.comm_cutoff, "newton": sim.newton, "balance": sim.auto_balance},
        "special": {"newton_bond": sim.newton_bond, "lj": sim.special_lj, "coul": sim.special_coul},
        "lists": {"cutneigh": sim.cutneigh, "cutghost": sim.cutghost, "last_build": sim.last_build,
                  "nbuilds": sim.nbuilds, "valid": not sim.needs_rebuild},
        "forces_valid": sim.forces_valid,
        "tally": sim.par.sum(sim.virial_tally()).tolist(),
        "max_bond_created": sim.max_bond_created,
        "user_grid": sim.user_grid,
        "decomposition": {"grid": [int(g) for g in sim.decomp.grid], "settled": sim.decomp.settled,
                          "splits": [[float(f) for f in sp] for sp in sim.decomp.splits]},
    }


def write_restart(sim, path):
    """Write ``path`` collectively (temporary name, then rename).  Returns the seconds taken."""
    t0 = time.perf_counter()
    par = sim.par
    sim.require_box("write_restart")
    p, b = sim.particles, sim.bonds
    prows = _by_tag_range(par, p.pack(np.arange(p.nlocal), p.dtype("restart")), "tag", max(sim.maxtag, 1))
    prows = prows[np.argsort(prows["tag"], kind="stable")]
    brows = np.zeros(b.n, dtype=bond_file_dtype(b))
    for name in b.dtype.names:
        brows[name] = getattr(b, name)[:b.n]
    brows["slot"] = np.arange(b.n)
    brows = _by_tag_range(par, brows, "tag1", max(sim.maxtag, 1))
    brows = brows[np.lexsort((brows["tag2"], brows["tag1"]))]
    records = (sim.bond_style.records.unpublished() if sim.bond_style is not None
               else np.zeros(0, dtype=RECORD_DTYPE))
    state = json.dumps(simulation_state(sim))
    size = (OVERHEAD_BYTES + len(state) + int(par.sum(prows.nbytes)) + int(par.sum(brows.nbytes))
            + int(par.sum(records.nbytes)))
    tmp = par.bcast(tmp_name(path) if par.is_root else None)
    what = f"write_restart '{path}' at step {sim.step}"
    par.root_io(lambda: _prepare(path, size), what, RunError)
    error = None
    try:
        _write_file(sim, tmp, state, prows, brows, records)
    except (OSError, RuntimeError, ValueError) as e:
        error = " ".join(f"{what}: cannot write the file ({failure_reason(e)}); the temporary file was removed, "
                         f"'{path}' is as it was before".split())
    error = _first_error(par, error)
    if error:
        if par.is_root:
            remove_quietly(tmp)
        par.barrier()
        raise RunError(error)
    par.barrier()
    par.root_io(lambda: _commit(tmp, path), what, RunError)
    par.barrier()
    return time.perf_counter() - t0


def _commit(tmp, path):
    """Replace ``path`` by the complete temporary file (atomic on POSIX file systems); a failed
    rename removes the temporary file and leaves ``path`` as it was."""
    try:
        _rename(tmp, path)
    except OSError as e:
        remove_quietly(tmp)
        raise OSError(e.errno, f"cannot rename the complete temporary file onto it ({failure_reason(e)}); "
                               f"the temporary file was removed, '{path}' is as it was before") from None


def _prepare(path, nbytes):
    """Rank 0, before any HDF5 call: the name must be a file name in a writable directory, and the
    file's size must fit on the disk (allocated for real, then released)."""
    problem = path_problem(path)
    if problem:
        raise OSError(errno.EISDIR if os.path.isdir(path) else errno.EACCES, problem)
    try:
        reserve_space(path, nbytes)
    except OSError as e:
        raise OSError(e.errno, f"not enough space for the file: {e.strerror}; '{path}' is as it was "
                               f"before") from None


def _write_file(sim, tmp, state, prows, brows, records):
    """Collective: the HDF5 file ``tmp``.  No h5py object outlives the call, also on an error (h5py
    crashed at exit on a dataset left open by a failed close)."""
    par = sim.par
    kw = {"driver": "mpio", "comm": par.comm} if par.size > 1 else {}
    f = h5py.File(tmp, "w", **kw)
    try:
        f.attrs["format"] = FORMAT
        f.attrs["version"] = VERSION
        f.attrs["pshell_version"] = __version__
        f.attrs["step"] = sim.step
        f.attrs["time"] = sim.time
        f.attrs["dt"] = sim.dt
        f.attrs["units"] = sim.units.style
        f.attrs["dimension"] = sim.dimension
        f.attrs["atom_style"] = sim.atom_style or "atomic"
        f.attrs["natoms"] = int(par.sum(len(prows)))
        f.attrs["nbonds"] = int(par.sum(len(brows)))
        f.attrs["nprocs"] = par.size
        f.attrs["fields"] = json.dumps([fd.spec() for fd in sim.particles.fields.values() if fd.restart])
        f.attrs["state"] = state
        _write_slab(par, f, "particles", prows, sim.particles.dtype("restart"))
        _write_slab(par, f, "bonds", brows, brows.dtype)
        _write_slab(par, f, "broken_records", records, RECORD_DTYPE)
        f.flush()
    finally:
        h5close.close(f)


def _first_error(par, error):
    """The error of the lowest failing rank, on every rank (None if all wrote their part)."""
    if par.size == 1:
        return error
    return next((m for m in par.allgather(error) if m is not None), None)


def _rename(tmp, path):
    os.replace(tmp, path)


# ---- reading -------------------------------------------------------------------------------------------------
def check_file(path):
    """Serial validation on one rank: None if ``path`` is a pshell restart we can read, else the
    one-line reason."""
    if not os.path.exists(path):
        return f"read_restart: file '{path}' does not exist"
    if os.path.getsize(path) == 0:
        return f"read_restart: file '{path}' is empty (0 bytes)"
    try:
        with h5py.File(path, "r") as f:
            fmt = f.attrs.get("format")
            if fmt is None or (fmt.decode() if isinstance(fmt, bytes) else fmt) != FORMAT:
                return f"read_restart: '{path}' is an HDF5 file but not a pshell restart (no format attribute '{FORMAT}')"
            version = int(f.attrs.get("version", -1))
            if version > VERSION:
                return (f"read_restart: '{path}' has layout version {version}, newer than this pshell reads "
                        f"({VERSION}); use a newer pshell")
            if version < 1:
                return f"read_restart: '{path}' has an invalid layout version {version}"
            for name in ("particles", "bonds", "broken_records"):
                if name not in f:
                    return f"read_restart: '{path}' is incomplete: dataset '/{name}' is missing"
            n = f["particles"].shape[0]
            if n != int(f.attrs["natoms"]):
                return f"read_restart: '{path}' is inconsistent: {n} particle rows for {int(f.attrs['natoms'])} atoms"
            if n:
                f["particles"][n - 1]
            nb = f["bonds"].shape[0]
            if nb:
                f["bonds"][nb - 1]
            json.loads(f.attrs["state"])
    except (OSError, KeyError, ValueError) as e:
        reason = str(e).split("(")[0].strip() or type(e).__name__
        return f"read_restart: '{path}' is not a readable HDF5 file ({reason}); it may be truncated or damaged"
    return None


def _read_slab(par, ds):
    n = ds.shape[0]
    lo = n * par.rank // par.size
    hi = n * (par.rank + 1) // par.size
    return ds[lo:hi] if hi > lo else np.zeros(0, dtype=ds.dtype)


def read_restart(sim, path):
    """Replace the simulation's state by the file's (collective).  Returns (seconds, same_ranks)."""
    t0 = time.perf_counter()
    par = sim.par
    reason = check_file(path) if par.is_root else None
    reason = par.bcast(reason)
    if reason:
        raise DeckError(reason)
    if sim.box is not None:
        raise DeckError("read_restart must come before the simulation box is defined")
    kw = {"driver": "mpio", "comm": par.comm} if par.size > 1 else {}
    with h5py.File(path, "r", **kw) as f:
        attrs = {k: f.attrs[k] for k in f.attrs}
        state = json.loads(attrs["state"])
        prows = _read_slab(par, f["particles"])
        brows = _read_slab(par, f["bonds"])
        recs = _records_of(_read_slab(par, f["broken_records"]), attrs)
    same = int(attrs["nprocs"]) == par.size and state["lists"]["valid"]
    _apply_state(sim, attrs, state)
    for field in _particle_fields(attrs, prows):
        try:
            sim.particles.add_field(field)
        except ValueError as e:          # a field this pshell declares with another layout
            raise DeckError(f"read_restart: '{path}': {e}") from None
    # particles go where they were at the last neighbour build; bonds follow their tag1 particle
    mine = sim.exchange.distribute(prows, brows, where=prows["xhold"])
    if same:
        mine = mine[np.argsort(mine["slot"], kind="stable")]
    sim.bonds.append(mine)   # the file's columns; a history column it lacks starts at 0
    if sim.bond_style is not None:
        sim.bond_style.records.append(recs)
    sim.update_natoms()
    sim.maxtag = max(sim.maxtag, int(state["maxtag"]))
    sim.needs_rebuild = True
    sim.restore_from_hold = same
    sim.forces_valid = bool(state["forces_valid"])
    sim.from_restart = True
    return time.perf_counter() - t0, same


def _particle_fields(attrs, prows):
    """The per-atom fields of the file (besides the atom style's) in this pshell's layout.  A file
    before version 3 lists none: its columns were every field for every style, and the RHEO phase
    was a separate ``phase`` column, folded here into the phase bits of ``status`` (in place)."""
    if "fields" in attrs:
        return [fl.Field.from_spec(d) for d in json.loads(attrs["fields"])]
    names = prows.dtype.names
    if "phase" in names:
        prows["status"] = (prows["status"] & SURFACECHECK) | (prows["phase"] & PHASECHECK)
    wanted = fl.style_fields(str(attrs["atom_style"]))
    if fl.has_rheo(str(attrs["atom_style"])):
        wanted += tuple(f.name for f in fl.RHEO_SURFACE)
    return [fl.KNOWN[n] for n in names if n in wanted]


def _records_of(rows, attrs):
    """Unpublished broken-bond records of the file in this pshell's layout.  A version-1 file's
    records get type -1 (unknown), r0 and strain NaN, and the time of their step at the file's dt
    (exact unless ``timestep`` changed between the record's step and the file's)."""
    if int(attrs["version"]) >= 2:
        return rows
    out = from_layout_1(rows)
    out["time"] = float(attrs["time"]) - (int(attrs["step"]) - out["step"]) * float(attrs["dt"])
    return out


def _apply_state(sim, attrs, state):
    """Box, units, types, groups, styles and settings from the file (same on all ranks)."""
    from ..styles.base import lookup
    from ..units import get_units
    sim.units = get_units(str(attrs["units"]))
    sim.dimension = int(attrs["dimension"])
    sim.atom_style = str(attrs["atom_style"])
    sim.particles.set_style(sim.atom_style)
    sim.step = int(attrs["step"])
    sim.time = float(attrs["time"])
    sim.dt = float(attrs["dt"])
    sim.user_grid = state.get("user_grid")
    sim.set_ntypes(int(state["ntypes"]), int(state["nbondtypes"]))
    sim.type_mass = np.array(state["type_mass"])
    sim.type_mass_set = np.array(state["type_mass_set"], dtype=bool)
    box = Box.from_state(state["box"])
    sim.boundary = box.boundary
    sim.groups.bits = {k: int(v) for k, v in state["groups"].items()}
    sim.set_box(box)
    dec = state.get("decomposition")
    if dec is not None and list(dec["grid"]) == [int(g) for g in sim.decomp.grid]:
        # the writer's brick planes: ownership is rebuilt from xhold as the writer had it
        sim.decomp.set_splits(dec["splits"])
        sim.decomp.settled = bool(dec["settled"])
    nb = state["neighbor"]
    s = sim.neighbor
    s.skin, s.every, s.delay, s.check, s.once = nb["skin"], nb["every"], nb["delay"], nb["check"], nb["once"]
    sim.comm_vel = state["comm"]["vel"]
    sim.comm_cutoff = state["comm"]["cutoff"]
    sim.auto_balance = bool(state["comm"].get("balance", True))
    sim.newton = state["comm"]["newton"]
    if "special" in state:      # files before bpm/spring: LAMMPS's defaults
        sp = state["special"]
        sim.newton_bond, sim.special_lj, sim.special_coul = sp["newton_bond"], tuple(sp["lj"]), tuple(sp["coul"])
    lists = state["lists"]
    sim.cutneigh, sim.cutghost = lists["cutneigh"], lists["cutghost"]
    sim.last_build, sim.nbuilds = lists["last_build"], lists["nbuilds"]
    sim.max_bond_created = state["max_bond_created"]
    sim.tally[:] = 0.0
    sim._bond_virial_due = False
    if sim.par.is_root:
        saved = state["tally"]
        sim.tally[:len(saved)] = saved       # restarts written before the bond energy slot have 7
    if state["pair"] is not None:
        ps = state["pair"]
        sim.pair = lookup("pair", ps["style"])(sim, ps["args"])
        sim.pair.load_coeffs(ps["coeffs"])
    if state["bond"] is not None:
        bs = state["bond"]
        sim.bond_style = lookup("bond", bs["style"])(sim, bs["args"])
        sim.bond_style.load_state(bs)
        sim.bond_style.records.total_published = int(state["records"]["total_published"])
    sim.saved_fix_states = {fid: (v["style"], v["group"], v["args"], v["state"]) for fid, v in state["fixes"].items()}
