"""Velocity-Verlet half steps (``fix nve`` and ``fix rheo``), in LAMMPS's operation order."""

import numpy as np

from .jit import kernel


@kernel("void(float64[:, ::1], float64[:, ::1], float64[:, ::1], float64[::1], int64[::1], int64, int64, "
        "float64, float64)")
def initial_integrate(x, v, f, mass, mask, groupbit, n, dtf, dtv):
    """First half kick and drift of owned rows [0, n) in the group: v += dtf/m f; x += dtv v."""
    for i in range(n):
        if mask[i] & groupbit:
            dtfm = dtf / mass[i]
            v[i, 0] += dtfm * f[i, 0]
            v[i, 1] += dtfm * f[i, 1]
            v[i, 2] += dtfm * f[i, 2]
            x[i, 0] += dtv * v[i, 0]
            x[i, 1] += dtv * v[i, 1]
            x[i, 2] += dtv * v[i, 2]


@kernel("void(float64[:, ::1], float64[:, ::1], float64[:, ::1], float64[::1], int64, float64, float64)")
def initial_integrate_all(x, v, f, mass, n, dtf, dtv):
    """:func:`initial_integrate` for the group ``all`` (no mask read), the same arithmetic per element.
    The rows are addressed as flat arrays, which LLVM then vectorises (AVX-512 here): about half the time
    of the masked loop at 32,000 atoms (docs/performance.md)."""
    X = x.reshape(-1)
    V = v.reshape(-1)
    F = f.reshape(-1)
    for i in range(n):
        dtfm = dtf / mass[i]
        for c in range(3):
            V[3 * i + c] += dtfm * F[3 * i + c]
            X[3 * i + c] += dtv * V[3 * i + c]


@kernel("void(float64[:, ::1], float64[:, ::1], float64[::1], int64[::1], int64, int64, float64)")
def final_integrate(v, f, mass, mask, groupbit, n, dtf):
    """Second half kick of owned rows [0, n) in the group: v += dtf/m f."""
    for i in range(n):
        if mask[i] & groupbit:
            dtfm = dtf / mass[i]
            v[i, 0] += dtfm * f[i, 0]
            v[i, 1] += dtfm * f[i, 1]
            v[i, 2] += dtfm * f[i, 2]


@kernel("void(float64[:, ::1], float64[:, ::1], float64[::1], int64, float64)")
def final_integrate_all(v, f, mass, n, dtf):
    """:func:`final_integrate` for the group ``all`` (no mask read; flat rows, as :func:`initial_integrate_all`)."""
    V = v.reshape(-1)
    F = f.reshape(-1)
    for i in range(n):
        dtfm = dtf / mass[i]
        for c in range(3):
            V[3 * i + c] += dtfm * F[3 * i + c]


@kernel("int64(float64[:, ::1], float64[:, ::1], float64[:, ::1], int64)")
def first_nonfinite(x, v, f, n):
    """Row of the first owned particle with a NaN or infinite position, velocity or force, else -1."""
    for i in range(n):
        for d in range(3):
            if not (np.isfinite(x[i, d]) and np.isfinite(v[i, d]) and np.isfinite(f[i, d])):
                return i
    return -1


@kernel("float64(float64[:, ::1], float64[::1], int64[::1], int64, int64)")
def kinetic_energy_sum(v, mass, mask, groupbit, n):
    """Sum of m v^2 over owned rows in the group (mass length^2/time^2; twice the kinetic energy)."""
    s = 0.0
    for i in range(n):
        if mask[i] & groupbit:
            s += mass[i] * (v[i, 0] * v[i, 0] + v[i, 1] * v[i, 1] + v[i, 2] * v[i, 2])
    return s


@kernel("void(float64[:, ::1], float64[::1], int64[::1], int64, int64, float64[::1])")
def kinetic_tensor_sum(v, mass, mask, groupbit, n, out):
    """out = sums of m v_a v_b over owned rows in the group, as [xx, yy, zz, xy, xz, yz] (mass
    length^2/time^2; LAMMPS's ``compute temp`` vector before its mvv2e factor)."""
    t0 = 0.0
    t1 = 0.0
    t2 = 0.0
    t3 = 0.0
    t4 = 0.0
    t5 = 0.0
    for i in range(n):
        if mask[i] & groupbit:
            m = mass[i]
            t0 += m * v[i, 0] * v[i, 0]
            t1 += m * v[i, 1] * v[i, 1]
            t2 += m * v[i, 2] * v[i, 2]
            t3 += m * v[i, 0] * v[i, 1]
            t4 += m * v[i, 0] * v[i, 2]
            t5 += m * v[i, 1] * v[i, 2]
    out[0] = t0
    out[1] = t1
    out[2] = t2
    out[3] = t3
    out[4] = t4
    out[5] = t5
