"""External force fields and heat sources applied per atom (``fix gravity``, ``setforce``, ``addforce``,
``enforce2d``, ``wall/harmonic``, ``add/heat``), in LAMMPS's operation order."""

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


@kernel("void(float64[:, ::1], float64[:, ::1], int64[::1], int64, int64)")
def zero_z(v, f, mask, groupbit, n):
    """``fix enforce2d``: v_z = f_z = 0 for owned rows [0, n) in the group."""
    for i in range(n):
        if mask[i] & groupbit:
            v[i, 2] = 0.0
            f[i, 2] = 0.0


@kernel("void(float64[:, ::1], float64[:, ::1], int32[:, ::1], float64[::1], int64[::1], int64, int64, float64[::1], "
        "float64[::1])")
def add_force(f, x, image, prd, mask, groupbit, n, values, original):
    """``fix addforce`` with constant values: for owned rows [0, n) in the group, sum the force before
    the addition into ``original[1:4]`` and ``-values . x_unwrapped`` into ``original[0]`` (row order,
    as LAMMPS sums them; ``original`` zeroed here), then ``f += values`` (force units)."""
    for d in range(4):
        original[d] = 0.0
    v0 = values[0]
    v1 = values[1]
    v2 = values[2]
    for i in range(n):
        if mask[i] & groupbit:
            u0 = x[i, 0] + image[i, 0] * prd[0]
            u1 = x[i, 1] + image[i, 1] * prd[1]
            u2 = x[i, 2] + image[i, 2] * prd[2]
            original[0] -= v0 * u0 + v1 * u1 + v2 * u2
            original[1] += f[i, 0]
            original[2] += f[i, 1]
            original[3] += f[i, 2]
            f[i, 0] += v0
            f[i, 1] += v1
            f[i, 2] += v2


@kernel("int64(float64[:, ::1], float64[:, ::1], int64[::1], int64, int64, int64, float64, float64, float64, float64, "
        "float64[::1], int64)")
def harmonic_wall(f, x, mask, groupbit, n, dim, side, coord, epsilon, cutoff, tally, k):
    """One flat wall of ``fix wall/harmonic`` (FixWallHarmonic::wall_particle) on owned rows [0, n) in
    the group: ``delta`` = x - coord (``side`` -1, a lo wall) or coord - x (+1); where 0 < delta <
    cutoff, ``f[:, dim] -= side 2 epsilon (cutoff - delta)``, ``tally[0] += epsilon dr^2`` and
    ``tally[k] += fwall`` in row order, as LAMMPS sums them.  Returns the first row on or behind the
    wall (delta <= 0), or -1."""
    bad = -1
    for i in range(n):
        if not (mask[i] & groupbit):
            continue
        delta = x[i, dim] - coord if side < 0 else coord - x[i, dim]
        if delta >= cutoff:
            continue
        if delta <= 0.0:
            if bad < 0:
                bad = i
            continue
        dr = cutoff - delta
        fwall = side * 2.0 * epsilon * dr
        f[i, dim] -= fwall
        tally[0] += epsilon * dr * dr
        tally[k] += fwall
    return bad


@kernel("void(float64[::1], float64[::1], int64[::1], int64, int64, int64, float64, float64, int64)")
def add_heat(heatflow, temperature, mask, groupbit, n, linear, value, prefactor, overwrite):
    """``fix add/heat`` with a number for Q or Ttarget, owned rows [0, n) in the group (energy/time):
    ``constant`` (``linear`` 0) adds ``value``, ``linear`` adds ``prefactor (value - T)``; with
    ``overwrite`` 1 the row's heatflow is 0 first.  One pass instead of five numpy selections, the
    same operations per row."""
    for i in range(n):
        if mask[i] & groupbit:
            h = 0.0 if overwrite else heatflow[i]
            if linear:
                h += prefactor * (value - temperature[i])
            else:
                h += value
            heatflow[i] = h
