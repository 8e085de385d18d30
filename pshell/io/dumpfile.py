"""Reading LAMMPS text dump files (``dump custom`` / ``dump local``), for tests and analysis."""

import gzip

import numpy as np


def read_dump(path):
    """All snapshots of a text dump as a list of ``(step, columns, rows)``; rows is a float64 array
    (n, len(columns)).  Works for per-atom (ATOMS) and local (ENTRIES) dumps, plain or gzipped
    (``.gz``)."""
    snaps = []
    with (gzip.open(path, "rt") if str(path).endswith(".gz") else open(path)) as fh:
        lines = fh.read().splitlines()
    i = 0
    while i < len(lines):
        if not lines[i].startswith("ITEM: TIMESTEP"):
            i += 1
            continue
        step = int(lines[i + 1])
        n = int(lines[i + 3])
        j = i + 4
        while not (lines[j].startswith("ITEM: ATOMS") or lines[j].startswith("ITEM: ENTRIES")):
            j += 1
        cols = lines[j].split()[2:]
        rows = np.array([[float(w) for w in lines[j + 1 + k].split()] for k in range(n)]).reshape(n, len(cols))
        snaps.append((step, cols, rows))
        i = j + 1 + n
    return snaps
