"""Read GSD files with OVITO and freud and print what they saw as JSON (run by tests/test_dump_gsd.py
with the Python named by PSHELL_VIEWER_PYTHON, which has ovito, freud and gsd installed)."""

import json
import sys

import freud
import gsd.hoomd
import numpy as np
from ovito.io import import_file


def with_ovito(path):
    pipe = import_file(path)
    frames = []
    for k in range(pipe.source.num_frames):
        d = pipe.compute(k)
        bonds = d.particles.bonds
        frames.append(dict(timestep=int(d.attributes["Timestep"]), time=float(d.attributes["time"]),
                           particles=int(d.particles.count), bonds=int(bonds.count if bonds is not None else 0),
                           is2D=bool(d.cell.is2D), first_position=[float(v) for v in d.particles.positions[0]],
                           c_nb_sum=float(np.sum(d.particles["c_nb"]))))
    return dict(frames=pipe.source.num_frames, per_frame=frames)


def with_freud(path):
    frame = gsd.hoomd.open(path)[-1]
    box = freud.box.Box.from_box(frame.configuration.box, dimensions=int(frame.configuration.dimensions))
    pos = frame.particles.position
    a, c = frame.bonds.group[:, 0], frame.bonds.group[:, 1]
    return dict(is2D=bool(box.is2D), L=[float(v) for v in box.L],
                bond_lengths=[float(v) for v in box.compute_distances(pos[a], pos[c])])


if __name__ == "__main__":
    print(json.dumps({p: dict(ovito=with_ovito(p), freud=with_freud(p)) for p in sys.argv[1:]}))
