"""Global thermo quantities by LAMMPS keyword (collective; same value on all ranks).

Energies follow LAMMPS: ``ke`` = kinetic energy through the temperature's degrees of freedom
(``dof = dimension * N - dimension``), ``pe`` = pair + bond energy of the last force evaluation
(shell bonds contribute 0, bpm/spring bonds their spring energy), ``press`` from the kinetic term
and the pair + bond virial, ``pxx`` ... ``pyz`` its tensor (LAMMPS ``compute pressure``: the kinetic
tensor sum m v_a v_b, without the degrees-of-freedom correction of ``press``, plus the virial, over
the volume).  Extensive keywords are divided by the atom count when ``thermo_modify norm yes`` (the
lj default).
"""

import time

import numpy as np

from ..kernels import integrate as kint

INT_KEYWORDS = {"step", "elapsed", "elaplong", "atoms", "bonds", "nbuild"}
EXTENSIVE = {"pe", "ke", "etotal", "evdwl", "ecoul", "epair", "ebond", "eangle", "edihed", "eimp", "emol",
             "elong", "etail", "enthalpy"}
HEADERS = {"step": "Step", "elapsed": "Elapsed", "elaplong": "Elaplong", "dt": "Dt", "time": "Time",
           "cpu": "CPU", "tpcpu": "T/CPU", "spcpu": "S/CPU", "cpuremain": "CPULeft", "atoms": "Atoms",
           "temp": "Temp", "press": "Press", "pxx": "Pxx", "pyy": "Pyy", "pzz": "Pzz", "pxy": "Pxy",
           "pxz": "Pxz", "pyz": "Pyz",
           "pe": "PotEng", "ke": "KinEng", "etotal": "TotEng", "evdwl": "E_vdwl", "ecoul": "E_coul",
           "epair": "E_pair", "ebond": "E_bond", "eangle": "E_angle", "edihed": "E_dihed", "eimp": "E_impro",
           "emol": "E_mol", "elong": "E_long", "bonds": "Bonds", "vol": "Volume", "lx": "Lx", "ly": "Ly",
           "lz": "Lz", "xlo": "Xlo", "xhi": "Xhi", "ylo": "Ylo", "yhi": "Yhi", "zlo": "Zlo", "zhi": "Zhi",
           "fmax": "Fmax", "fnorm": "Fnorm", "density": "Density", "nbuild": "Nbuild"}


def dof(sim):
    """Degrees of freedom of the default temperature (LAMMPS ``compute temp``)."""
    return sim.dimension * sim.natoms - sim.dimension


def temperature(sim):
    p = sim.particles
    mv2 = sim.par.sum(kint.kinetic_energy_sum(p.v, p.mass, p.mask, 1, p.nlocal))
    n = dof(sim)
    return sim.units.mvv2e * mv2 / (n * sim.units.boltz) if n > 0 else 0.0


def kinetic(sim):
    return temperature(sim) * 0.5 * dof(sim) * sim.units.boltz


def tally(sim):
    """Global [pair energy, virial xx yy zz xy xz yz, bond energy] of the last force evaluation."""
    return sim.par.sum(sim.local_tally())


def potential(sim):
    t = tally(sim)
    return float(t[0] + t[7])


def pair_energy(sim):
    return float(tally(sim)[0])


def bond_energy(sim):
    return float(tally(sim)[7])


def pressure(sim):
    d = sim.dimension
    vir = sim.par.sum(sim.virial_tally())
    trace = vir[1] + vir[2] + (vir[3] if d == 3 else 0.0)
    n = dof(sim)
    t = temperature(sim)
    return (n * sim.units.boltz * t + trace) / d / sim.box.volume * sim.units.nktv2p


PRESSURE_TENSOR = ("pxx", "pyy", "pzz", "pxy", "pxz", "pyz")


def pressure_component(sim, name):
    """One component of the pressure tensor (pressure units; LAMMPS ``compute pressure`` vector): in
    2D the z components are 0 and ``pxy`` is the only off-diagonal one, as LAMMPS."""
    c = PRESSURE_TENSOR.index(name)
    if sim.dimension == 2 and c in (2, 4, 5):
        return 0.0
    p = sim.particles
    ke = np.zeros(6)
    kint.kinetic_tensor_sum(p.v, p.mass, p.mask, 1, p.nlocal, ke)
    both = sim.par.sum(np.concatenate((ke, sim.virial_tally()[1:7])))
    return (both[c] * sim.units.mvv2e + both[6 + c]) / sim.box.volume * sim.units.nktv2p


def bond_count(sim):
    b = sim.bonds
    return int(sim.par.sum(int(np.count_nonzero(b.btype[:b.n] > 0))))


def _fmax(sim):
    p = sim.particles
    m = float(np.abs(p.f[:p.nlocal]).max()) if p.nlocal else 0.0
    return sim.par.max(m)


def _fnorm(sim):
    p = sim.particles
    return float(np.sqrt(sim.par.sum(float((p.f[:p.nlocal] ** 2).sum()))))


def _cpu(sim):
    """Wall seconds since the run started, the largest over the ranks (so every rank takes the same
    branch in a deck formula that reads it; collective)."""
    return sim.par.max(time.perf_counter() - sim.run_wall_start) if sim.running else 0.0


def _rate(sim, per):
    """Simulated time (``per="time"``) or timesteps (``"step"``) per wall second since the previous
    thermo row of this run (0 on the first row), as LAMMPS's tpcpu / spcpu."""
    last = sim.thermo.last_row if sim.thermo is not None else None
    if not sim.running or last is None:
        return 0.0
    wall = sim.par.max(time.perf_counter() - last[0])
    if wall <= 0:
        return 0.0
    return ((sim.time - last[2]) if per == "time" else (sim.step - last[1])) / wall


def _cpuremain(sim):
    """Estimated wall seconds left in this run: time so far scaled by the steps left over the steps
    done (LAMMPS's cpuremain; 0 at the run's first step)."""
    done = sim.step - sim.run_first
    if not sim.running or done <= 0:
        return 0.0
    return _cpu(sim) * (sim.run_last - sim.step) / done


KEYWORDS = {
    "step": lambda s: s.step,
    "elapsed": lambda s: s.step - s.run_first,
    "elaplong": lambda s: s.step - s.run_first,
    "dt": lambda s: s.dt,
    "time": lambda s: s.time,
    "cpu": _cpu,
    "tpcpu": lambda s: _rate(s, "time"),
    "spcpu": lambda s: _rate(s, "step"),
    "cpuremain": _cpuremain,
    "atoms": lambda s: s.natoms,
    "temp": temperature,
    "press": pressure,
    **{name: (lambda s, n=name: pressure_component(s, n)) for name in PRESSURE_TENSOR},
    "pe": potential,
    "ke": kinetic,
    "etotal": lambda s: potential(s) + kinetic(s),
    "evdwl": pair_energy,
    "epair": pair_energy,
    "ecoul": lambda s: 0.0,
    "ebond": bond_energy,
    "eangle": lambda s: 0.0,
    "edihed": lambda s: 0.0,
    "eimp": lambda s: 0.0,
    "emol": lambda s: 0.0,
    "elong": lambda s: 0.0,
    "bonds": bond_count,
    "vol": lambda s: s.box.volume,
    "lx": lambda s: float(s.box.prd[0]),
    "ly": lambda s: float(s.box.prd[1]),
    "lz": lambda s: float(s.box.prd[2]),
    "xlo": lambda s: float(s.box.lo[0]),
    "xhi": lambda s: float(s.box.hi[0]),
    "ylo": lambda s: float(s.box.lo[1]),
    "yhi": lambda s: float(s.box.hi[1]),
    "zlo": lambda s: float(s.box.lo[2]),
    "zhi": lambda s: float(s.box.hi[2]),
    "fmax": _fmax,
    "fnorm": _fnorm,
    "density": lambda s: s.par.sum(float(s.particles.mass[:s.particles.nlocal].sum())) / s.box.volume,
    "nbuild": lambda s: s.nbuilds,
}


def value(sim, name, normalize=None):
    """Value of thermo keyword ``name``; KeyError if unknown.  ``normalize`` (default: the thermo
    setting) divides extensive energies by the atom count."""
    if name not in KEYWORDS:
        raise KeyError(name)
    if name not in ("step", "elapsed", "elaplong", "dt", "time", "cpu", "tpcpu", "spcpu", "cpuremain"):
        sim.require_box(f"thermo keyword '{name}'")
    v = KEYWORDS[name](sim)
    if normalize is None:
        normalize = sim.thermo.norm if sim.thermo is not None else False
    if normalize and name in EXTENSIVE and sim.natoms:
        v = v / sim.natoms
    return v
