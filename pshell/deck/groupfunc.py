"""Group functions of formulas: ``count mass xcm vcm fcm bound gyration ke`` (collective; global
values; ``xcm`` and ``gyration`` use unwrapped coordinates and ``bound`` the stored (wrapped)
ones, as LAMMPS's Group class does)."""

import numpy as np

from ..errors import DeckError

DIMS = {"x": 0, "y": 1, "z": 2}


def _members(sim, group):
    p = sim.particles
    n = p.nlocal
    return np.flatnonzero(p.mask[:n] & sim.groups.bit(group))


def _unwrapped(sim, idx):
    p = sim.particles
    return p.x[idx] + p.image[idx] * sim.box.prd


def _mass_and_center(sim, group):
    p = sim.particles
    idx = _members(sim, group)
    m = p.mass[idx]
    acc = np.zeros(4)
    acc[0] = m.sum()
    acc[1:] = (m[:, None] * _unwrapped(sim, idx)).sum(axis=0)
    acc = sim.par.sum(acc)
    return acc[0], (acc[1:] / acc[0] if acc[0] > 0 else np.zeros(3))


def evaluate(sim, fname, args):
    sim.require_box(f"group function {fname}()")
    p = sim.particles
    group = args[0]
    idx = _members(sim, group)
    if fname == "count":
        return float(sim.par.sum(len(idx)))
    if fname == "mass":
        return float(sim.par.sum(float(p.mass[idx].sum())))
    if fname == "ke":
        v = p.v[idx]
        ke = 0.5 * sim.units.mvv2e * float((p.mass[idx] * (v * v).sum(axis=1)).sum())
        return float(sim.par.sum(ke))
    if fname == "xcm":
        return float(_mass_and_center(sim, group)[1][DIMS[args[1]]])
    if fname in ("vcm", "fcm"):
        arr = p.v if fname == "vcm" else p.f
        m = p.mass[idx]
        acc = np.zeros(4)
        acc[0] = m.sum()
        acc[1:] = ((m[:, None] if fname == "vcm" else 1.0) * arr[idx]).sum(axis=0)
        acc = sim.par.sum(acc)
        if fname == "fcm":
            return float(acc[1 + DIMS[args[1]]])
        return float(acc[1 + DIMS[args[1]]] / acc[0]) if acc[0] > 0 else 0.0
    if fname == "bound":
        d = DIMS[args[1][0]]
        xu = p.x[idx, d]
        if args[1].endswith("min"):
            return float(sim.par.min(float(xu.min()) if len(xu) else np.inf))
        return float(sim.par.max(float(xu.max()) if len(xu) else -np.inf))
    if fname == "gyration":
        mtot, xc = _mass_and_center(sim, group)
        d = _unwrapped(sim, idx) - xc
        rg2 = float(sim.par.sum(float((p.mass[idx] * (d * d).sum(axis=1)).sum())))
        return float(np.sqrt(rg2 / mtot)) if mtot > 0 else 0.0
    raise DeckError(f"unknown group function '{fname}'")
