"""External force fields applied per atom (``fix gravity``), in LAMMPS's operation order."""

from .jit import kernel


@kernel("void(float64[:, ::1], float64[::1], int64[::1], int64, int64, float64[::1])")
def add_mass_times(f, mass, mask, groupbit, n, a):
    """f += m a for owned rows [0, n) in the group (``a`` (3,) an acceleration, length/time^2)."""
    a0 = a[0]
    a1 = a[1]
    a2 = a[2]
    for i in range(n):
        if mask[i] & groupbit:
            m = mass[i]
            f[i, 0] += m * a0
            f[i, 1] += m * a1
            f[i, 2] += m * a2


@kernel("void(float64[:, ::1], int64[::1], int64, int64, float64[::1], boolean[::1], float64[::1])")
def set_force(f, mask, groupbit, n, values, use, original):
    """``fix setforce`` with constant values: for owned rows [0, n) in the group, add the force to
    ``original`` (3,) in row order (as LAMMPS sums it), then set component d to ``values[d]`` where
    ``use[d]`` (force units)."""
    for i in range(n):
        if mask[i] & groupbit:
            for d in range(3):
                original[d] += f[i, d]
                if use[d]:
                    f[i, d] = values[d]
