"""The run's broken-bond log: every published block of broken-bond records appended to one file.

Written by rank 0 only.  Two formats, chosen by the file name:

* ``*.h5`` / ``*.hdf5`` (default ``broken_bonds.h5``): one HDF5 dataset ``/broken_bonds``, a table
  with named columns (compound dtype) ``id1 id2 type step time r0 strain x y z x_ref y_ref z_ref``;
  the attribute ``units`` of the dataset gives each column's unit, ``columns`` describes them, and
  the file attributes ``pshell_broken_log`` (layout version), ``unit_style``, ``dt`` (the timestep
  size at the last publication), ``pshell_version``, ``deck`` (the deck that wrote it),
  ``complete_through_step`` (every break up to and including this step is in the file),
  ``complete_rows`` (the rows that step covers) and ``blocks`` (publications so far).  Read it with
  plain h5py: ``h5py.File("broken_bonds.h5")["broken_bonds"][:]``, or with :func:`read_log`.
* ``*.csv``: a header line with the column names and units, ``#name=value`` lines with the same file
  attributes, then one line per record.

The file is created at the first publication that holds a record (under the temporary name
``NAME.tmpPID``, renamed when complete), then opened, appended to and closed at every publication
(and ``fsync``-ed), so a run killed at any moment leaves every block published before the kill
readable.  A fresh run starts a new file; a run continued from a restart appends to the existing
one, skipping records up to the file's ``complete_through_step`` (so records published, then carried
by a restart, are not logged twice).
Layout version 1 (pshell before the ``type step r0 strain`` columns; its ``time`` was the step) is
still read by :func:`read_log`, but a run does not append to it.

Faults: the rows of a block are written and flushed before ``complete_through_step`` (and
``complete_rows``, the rows that step covers) is updated, so the attributes never claim rows that
are not in the file.  Before an HDF5 append the space it needs is allocated for real
(:func:`pshell.io.outfiles.reserve_space`): HDF5 reports a full disk only when it flushes, and the
file can then neither be written nor closed.  A failed write raises OSError with a one-line message
naming the file, the step and what the file holds; the log then takes no more writes.
"""

import errno
import os
import time

import h5py
import numpy as np

from .. import __version__
from ..io import h5close
from ..io.outfiles import failure_reason, remove_quietly, reserve_space, tmp_name

LAYOUT_VERSION = 2
LOCK_WAIT = 60.0          # seconds an append waits for readers that hold the HDF5 file open
CHUNK_ROWS = 4096         # rows per HDF5 chunk of a new log
METADATA_BYTES = 16384    # upper bound of the HDF5 metadata one append adds (object header, heap)
CHUNK_INDEX_BYTES = 1024  # upper bound of the chunk-index (B-tree) bytes per new chunk (measured ~500)
COLUMNS = ("id1", "id2", "type", "step", "time", "r0", "strain", "x", "y", "z", "x_ref", "y_ref", "z_ref")
DESCRIPTION = {
    "id1": "lower atom id of the bond",
    "id2": "higher atom id of the bond",
    "type": "bond type the bond had when it broke",
    "step": "timestep number of the break",
    "time": "simulation time of the break",
    "r0": "equilibrium length of the bond (its length when it enabled)",
    "strain": "strain (r - r0) / r0 at the break (|strain| > eps_c of its type)",
    "x": "x of the pair midpoint at the break (minimum image, not wrapped)",
    "y": "y of the pair midpoint at the break",
    "z": "z of the pair midpoint at the break",
    "x_ref": "x of the midpoint of the two reference positions (positions when bond_style ran)",
    "y_ref": "y of the reference midpoint",
    "z_ref": "z of the reference midpoint",
}
LOG_DTYPE = np.dtype([("id1", np.int64), ("id2", np.int64), ("type", np.int32), ("step", np.int64)] +
                     [(c, np.float64) for c in COLUMNS[4:]])
FILE_ATTRS = ("unit_style", "dt", "pshell_version", "deck")
UNKNOWN_TYPE = -1         # type of a record read from a layout-1 file (it had no type column)


def units_of(unit_style):
    """Unit of each column in ``unit_style`` (lj: sigma, tau; si: m, s)."""
    length, time_unit = ("sigma", "tau") if unit_style == "lj" else ("m", "s")
    positions = {c: length for c in COLUMNS[7:]}
    return {"id1": "", "id2": "", "type": "", "step": "step", "time": time_unit, "r0": length, "strain": "",
            **positions}


class BrokenBondLog:
    """Appends published blocks to one file (call methods on rank 0 only)."""

    def __init__(self, path, unit_style, continuing, dt=0.0, deck=""):
        self.path = path
        self.csv = path.lower().endswith(".csv")
        self.units = units_of(unit_style)
        self.attrs = {"unit_style": unit_style, "dt": float(dt), "pshell_version": __version__, "deck": deck or ""}
        self.dt = float(dt)       # timestep size of the next publication (set by the caller)
        self.continuing = continuing and os.path.exists(path)
        self.started = False
        self.complete_through = -1
        self.nrows = 0                 # rows in the file, all complete
        self.chunk_rows = CHUNK_ROWS
        self.row_bytes = LOG_DTYPE.itemsize
        self.failed = False            # a write failed: the file takes no more writes

    def _start(self):
        """First write of this process: a new file, or (continuing a restart) the existing one."""
        if self.continuing:
            self._resume()
        else:
            self._create()
        self.started = True

    def check_appendable(self):
        """Raise OSError unless a continued run can append to the existing file: it must have this
        layout (a layout-1 log lacks the type, step, r0 and strain columns)."""
        if not self.continuing:
            return
        version = _layout_of(self.path)
        if version != LAYOUT_VERSION:
            raise OSError(errno.EINVAL, f"'{self.path}' has broken-bond log layout {version}, this pshell "
                                        f"appends layout {LAYOUT_VERSION} only (its columns differ): move it "
                                        f"aside, or give bond_style rheo/shell another 'log FILE'")

    def _read_complete_through(self):
        if self.csv:
            last = -1
            with open(self.path) as fh:
                next(fh, None)
                for line in fh:
                    if line.startswith("#complete_through_step="):
                        last = int(line.split("=", 1)[1])
            return last
        with h5py.File(self.path, "r") as f:
            return int(f.attrs.get("complete_through_step", -1))

    def _create(self):
        """A new, empty log under a temporary name, renamed onto the log's name when complete."""
        tmp = tmp_name(self.path)
        try:
            if self.csv:
                with open(tmp, "w") as fh:
                    fh.write(",".join(f"{c}[{self.units[c]}]" if self.units[c] else c for c in COLUMNS) + "\n")
                    fh.write(f"#pshell_broken_log={LAYOUT_VERSION}\n")
                    fh.write("".join(f"#{k}={self.attrs[k]}\n" for k in FILE_ATTRS))
            else:
                reserve_space(self.path, METADATA_BYTES)
                f, ds = h5py.File(tmp, "w"), None
                try:
                    f.attrs["pshell_broken_log"] = LAYOUT_VERSION
                    f.attrs["complete_through_step"] = -1
                    f.attrs["complete_rows"] = 0
                    f.attrs["blocks"] = 0
                    for k in FILE_ATTRS:
                        f.attrs[k] = self.attrs[k]
                    ds = f.create_dataset("broken_bonds", shape=(0,), maxshape=(None,), dtype=LOG_DTYPE,
                                          chunks=(CHUNK_ROWS,))
                    ds.attrs["units"] = [self.units[c] for c in COLUMNS]
                    ds.attrs["columns"] = [f"{c}: {DESCRIPTION[c]}" for c in COLUMNS]
                    f.flush()
                finally:
                    _close_all(ds, f)
            os.replace(tmp, self.path)
        except BaseException:
            remove_quietly(tmp)
            raise

    def _resume(self):
        """Continue the existing log: where it is complete, its size, and (HDF5) its chunking.
        Rows past ``complete_rows`` (left by a failed append of an older run) are cut off."""
        if self.csv:
            self.complete_through, self.nrows = self._read_csv_marks()
            return
        with h5py.File(self.path, "r") as f:
            ds = f["broken_bonds"]
            self.complete_through = int(f.attrs.get("complete_through_step", -1))
            self.nrows = int(f.attrs.get("complete_rows", ds.shape[0]))
            self.chunk_rows = ds.chunks[0] if ds.chunks else CHUNK_ROWS
            self.row_bytes = ds.dtype.itemsize
            extra = ds.shape[0] > self.nrows
            ds = None
        if extra:
            with h5py.File(self.path, "a") as f:
                f["broken_bonds"].resize((self.nrows,))

    def _read_csv_marks(self):
        """(complete_through_step, records before that mark) of the CSV log."""
        last, rows, done = -1, 0, 0
        with open(self.path) as fh:
            next(fh, None)
            for line in fh:
                if line.startswith("#complete_through_step="):
                    last, done = int(line.split("=", 1)[1]), rows
                elif line.strip() and not line.startswith("#"):
                    rows += 1
        return last, done

    def write(self, block, through_step):
        """Append ``block`` (records of LOG_DTYPE, sorted) and mark the file complete through
        ``through_step``; the file's ``dt`` becomes ``self.dt``.  A failure raises OSError with the
        one-line story (file, step, what the file holds); after it the log takes no more writes."""
        if self.failed:
            return
        rows = np.asarray(block, dtype=LOG_DTYPE)
        try:
            if not self.started:
                if not len(rows):      # no file until the first break
                    return
                self._start()
            rows = rows[rows["step"] > self.complete_through]
            if self.csv:
                self._append_csv(rows, through_step)
            else:
                self._append_h5(rows, through_step)
        except (OSError, RuntimeError) as e:
            self.failed = True
            raise OSError(getattr(e, "errno", None) or errno.EIO, self._failure(e, through_step)) from None
        self.complete_through = through_step
        self.nrows += len(rows)

    def _failure(self, exc, step):
        """The one-line message of a failed write of the block of ``step``."""
        reason = failure_reason(exc)
        if not self.started:
            return (f"'{self.path}': cannot create the log for the block of step {step} ({reason}); "
                    f"no log file was written (no temporary file is left)")
        held = (f"is complete through step {self.complete_through} ({self.nrows} records)"
                if self.complete_through >= 0 else "holds no records yet")
        return (f"'{self.path}': cannot append the block of step {step} ({reason}); the file "
                f"{held}, later breaks are not in it")

    def _append_csv(self, rows, through_step):
        """Append the rows and the completion marker; a failed write is cut off again."""
        size0 = os.path.getsize(self.path)
        try:
            with open(self.path, "a") as fh:
                if self.dt != self.attrs["dt"]:
                    fh.write(f"#dt={self.dt}\n")
                for r in rows.tolist():
                    fh.write(f"{r[0]},{r[1]},{r[2]},{r[3]}," + ",".join(f"{v:.17g}" for v in r[4:]) + "\n")
                fh.write(f"#complete_through_step={through_step}\n")
                fh.flush()
                os.fsync(fh.fileno())
        except OSError:
            try:
                os.truncate(self.path, size0)
            except OSError:
                pass
            raise
        self.attrs["dt"] = self.dt

    def _append_h5(self, rows, through_step):
        """Reserve the space, write and flush the rows, then update the completion attributes."""
        chunks_before = -(-self.nrows // self.chunk_rows)
        chunks_after = -(-(self.nrows + len(rows)) // self.chunk_rows)
        new_chunks = chunks_after - chunks_before
        reserve_space(self.path, new_chunks * (self.chunk_rows * self.row_bytes + CHUNK_INDEX_BYTES)
                      + METADATA_BYTES)
        f = self._open_for_append()
        ds = None
        try:
            ds = f["broken_bonds"]
            n0 = ds.shape[0]
            if len(rows):
                ds.resize((n0 + len(rows),))
                ds[n0:] = rows
            f.flush()                 # the rows are in the file (this raises if they are not) ...
            h5close.close(ds.id)
            ds = None
            f.attrs["complete_through_step"] = through_step      # ... before the attributes say so
            f.attrs["complete_rows"] = n0 + len(rows)
            f.attrs["blocks"] = int(f.attrs.get("blocks", 0)) + 1
            f.attrs["dt"] = self.dt
            f.flush()
        finally:
            _close_all(ds, f)
        self.attrs["dt"] = self.dt

    def _open_for_append(self):
        """The HDF5 log opened for appending.  A process reading the file (h5py's default file
        locking) blocks writers while it holds the file open: wait for it, with growing pauses, up to
        LOCK_WAIT seconds, so that watching the log during a run cannot stop the run."""
        deadline = time.monotonic() + LOCK_WAIT
        pause = 0.005
        while True:
            try:
                return h5py.File(self.path, "a")
            except OSError as e:
                if not _is_lock_conflict(e):
                    raise
                if time.monotonic() > deadline:
                    raise OSError(errno.EAGAIN, f"'{self.path}' stayed locked by another process for "
                                                f"{LOCK_WAIT:g} s (a reader holding it open? read a live log "
                                                f"with h5py.File(path, 'r', locking=False))") from None
                time.sleep(pause)
                pause = min(2.0 * pause, 0.5)


def _close_all(ds, f):
    """Close the dataset ``ds`` (if any), then the file ``f``; an object whose close fails is kept
    alive by :mod:`pshell.io.h5close` (freeing it would crash the process)."""
    try:
        if ds is not None and ds.id.valid:
            h5close.close(ds.id)
    finally:
        h5close.close(f)


def _is_lock_conflict(exc):
    """True for HDF5's 'unable to lock file' (another process holds the file open)."""
    return getattr(exc, "errno", None) in (errno.EAGAIN, errno.EWOULDBLOCK) or "unable to lock file" in str(exc)


def _layout_of(path):
    """Layout version of an existing log (1 for files written before the attribute was 2)."""
    if path.lower().endswith(".csv"):
        with open(path) as fh:
            header = fh.readline().strip().split(",")
        return LAYOUT_VERSION if [h.split("[")[0] for h in header] == list(COLUMNS) else 1
    with h5py.File(path, "r") as f:
        return int(f.attrs.get("pshell_broken_log", 1))


def from_layout_1(old):
    """Layout-1 records (a log's, or a layout-1 restart's ``/broken_records`` with ``x/ref`` names;
    ``time`` was the step and there was no type, r0 or strain) in LOG_DTYPE: ``type`` =
    UNKNOWN_TYPE, ``r0`` ``strain`` ``time`` = NaN."""
    out = np.zeros(len(old), dtype=LOG_DTYPE)
    out["type"] = UNKNOWN_TYPE
    out["step"] = old["time"]
    for c in ("time", "r0", "strain"):
        out[c] = np.nan
    for c in COLUMNS[7:]:
        out[c] = old[c if c in old.dtype.names else c.replace("_ref", "/ref")]
    return out


def read_log(path):
    """All complete records of a broken-bond log (HDF5 or CSV, layout 1 or 2) as a LOG_DTYPE array."""
    if path.lower().endswith(".csv"):
        with open(path) as fh:
            lines = fh.read().splitlines()
        names = [h.split("[")[0] for h in lines[0].split(",")]
        rows = [ln.split(",") for ln in lines[1:] if ln and not ln.startswith("#")]
        table = np.zeros(len(rows), dtype=[(c, np.float64) for c in names])
        for k, w in enumerate(rows):
            table[k] = tuple(float(v) for v in w)
        if "step" not in names:
            return from_layout_1(table)
        return table.astype(LOG_DTYPE)
    with h5py.File(path, "r") as f:
        ds = f["broken_bonds"]
        rows = ds[:int(f.attrs.get("complete_rows", ds.shape[0]))]
    return rows if "step" in rows.dtype.names else from_layout_1(rows)
