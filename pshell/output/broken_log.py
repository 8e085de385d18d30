"""The run's broken-bond log: every published block of broken-bond records appended to one file.

Written by rank 0 only.  Two formats, chosen by the file name:

* ``*.h5`` / ``*.hdf5`` (default ``broken_bonds.h5``): one HDF5 dataset ``/broken_bonds``, a table
  with named columns (compound dtype) ``id1 id2 time x y z x_ref y_ref z_ref``; the attribute
  ``units`` of the dataset gives each column's unit, ``columns`` describes them, and the file
  attributes ``pshell_broken_log`` (layout version), ``complete_through_step`` (every break up to and
  including this step is in the file) and ``blocks`` (publications so far).  Read it with plain h5py:
  ``h5py.File("broken_bonds.h5")["broken_bonds"][:]``.
* ``*.csv``: a header line with the column names and units, then one line per record.

The file is created at the first publication that holds a record, then opened, appended to and
closed at every publication (and ``fsync``-ed), so a run killed
at any moment leaves every block published before the kill readable.  A fresh run starts a new file;
a run continued from a restart appends to the existing one, skipping records up to the file's
``complete_through_step`` (so records published, then carried by a restart, are not logged twice).
"""

import errno
import os
import time

import h5py
import numpy as np

LAYOUT_VERSION = 1
LOCK_WAIT = 60.0          # seconds an append waits for readers that hold the HDF5 file open
COLUMNS = ("id1", "id2", "time", "x", "y", "z", "x_ref", "y_ref", "z_ref")
DESCRIPTION = {
    "id1": "lower atom id of the bond",
    "id2": "higher atom id of the bond",
    "time": "timestep number of the break",
    "x": "x of the pair midpoint at the break (minimum image, not wrapped)",
    "y": "y of the pair midpoint at the break",
    "z": "z of the pair midpoint at the break",
    "x_ref": "x of the midpoint of the two reference positions (positions when bond_style ran)",
    "y_ref": "y of the reference midpoint",
    "z_ref": "z of the reference midpoint",
}
LOG_DTYPE = np.dtype([("id1", np.int64), ("id2", np.int64), ("time", np.int64)] +
                     [(c, np.float64) for c in COLUMNS[3:]])


def units_of(unit_style):
    length = "sigma" if unit_style == "lj" else "m"
    return {"id1": "", "id2": "", "time": "step", **{c: length for c in COLUMNS[3:]}}


class BrokenBondLog:
    """Appends published blocks to one file (call methods on rank 0 only)."""

    def __init__(self, path, unit_style, continuing):
        self.path = path
        self.csv = path.lower().endswith(".csv")
        self.units = units_of(unit_style)
        self.continuing = continuing and os.path.exists(path)
        self.started = False
        self.complete_through = -1

    def _start(self):
        """First write of this process: a new file, or (continuing a restart) the existing one."""
        self.started = True
        if self.continuing:
            self.complete_through = self._read_complete_through()
            return
        tmp = self.path + ".tmp"
        if self.csv:
            with open(tmp, "w") as fh:
                fh.write(",".join(f"{c}[{self.units[c]}]" if self.units[c] else c for c in COLUMNS) + "\n")
        else:
            with h5py.File(tmp, "w") as f:
                f.attrs["pshell_broken_log"] = LAYOUT_VERSION
                f.attrs["complete_through_step"] = -1
                f.attrs["blocks"] = 0
                ds = f.create_dataset("broken_bonds", shape=(0,), maxshape=(None,), dtype=LOG_DTYPE,
                                      chunks=(4096,))
                ds.attrs["units"] = [self.units[c] for c in COLUMNS]
                ds.attrs["columns"] = [f"{c}: {DESCRIPTION[c]}" for c in COLUMNS]
        os.replace(tmp, self.path)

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

    def write(self, block, through_step):
        """Append ``block`` (records with the fields of RECORD_DTYPE, sorted) and mark the file
        complete through ``through_step``."""
        rows = np.zeros(len(block), dtype=LOG_DTYPE)
        for c in COLUMNS:
            rows[c] = block[c.replace("_ref", "/ref")]
        if not self.started:
            if not len(rows):      # no file until the first break
                return
            self._start()
        rows = rows[rows["time"] > self.complete_through]
        if self.csv:
            with open(self.path, "a") as fh:
                for r in rows.tolist():
                    fh.write(f"{r[0]},{r[1]},{r[2]}," + ",".join(f"{v:.17g}" for v in r[3:]) + "\n")
                fh.write(f"#complete_through_step={through_step}\n")
                fh.flush()
                os.fsync(fh.fileno())
        else:
            with self._open_for_append() as f:
                ds = f["broken_bonds"]
                n0 = ds.shape[0]
                if len(rows):
                    ds.resize((n0 + len(rows),))
                    ds[n0:] = rows
                f.attrs["complete_through_step"] = through_step
                f.attrs["blocks"] = int(f.attrs.get("blocks", 0)) + 1
                f.flush()
        self.complete_through = through_step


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


def _is_lock_conflict(exc):
    """True for HDF5's 'unable to lock file' (another process holds the file open)."""
    return getattr(exc, "errno", None) in (errno.EAGAIN, errno.EWOULDBLOCK) or "unable to lock file" in str(exc)


def read_log(path):
    """All records of a broken-bond log (HDF5 or CSV) as a LOG_DTYPE array."""
    if path.lower().endswith(".csv"):
        lines = [ln for ln in open(path).read().splitlines()[1:] if ln and not ln.startswith("#")]
        out = np.zeros(len(lines), dtype=LOG_DTYPE)
        for k, ln in enumerate(lines):
            w = ln.split(",")
            out[k] = (int(w[0]), int(w[1]), int(w[2]), *map(float, w[3:]))
        return out
    with h5py.File(path, "r") as f:
        return f["broken_bonds"][:]
