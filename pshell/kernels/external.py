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
