"""Pair-force kernels over the half neighbour list (each pair once; ghost forces folded back by
reverse communication)."""

from .jit import kernel


@kernel("void(float64[:, ::1], float64[:, ::1], int32[::1], int64, int64[::1], int32[::1], int64, "
        "float64[::1], float64[::1], float64[::1], float64[::1], float64[::1], float64[::1], float64[::1])")
def lj_cut(x, f, atype, nlocal, start, nbr, ntypes, cutsq, lj1, lj2, lj3, lj4, offset, tally):
    """Lennard-Jones 12-6 with a cutoff, LAMMPS ``pair lj/cut`` arithmetic.

    Per-type-pair tables are flattened ``[(ti * (ntypes+1) + tj)]``.  ``tally`` (7,) accumulates
    [energy, virial xx, yy, zz, xy, xz, yz] for the pairs computed here (energy in energy units).
    """
    nt = ntypes + 1
    for i in range(nlocal):
        xi0 = x[i, 0]
        xi1 = x[i, 1]
        xi2 = x[i, 2]
        ti = atype[i] * nt
        fi0 = 0.0
        fi1 = 0.0
        fi2 = 0.0
        for k in range(start[i], start[i + 1]):
            j = nbr[k]
            delx = xi0 - x[j, 0]
            dely = xi1 - x[j, 1]
            delz = xi2 - x[j, 2]
            rsq = delx * delx + dely * dely + delz * delz
            t = ti + atype[j]
            if rsq < cutsq[t]:
                r2inv = 1.0 / rsq
                r6inv = r2inv * r2inv * r2inv
                forcelj = r6inv * (lj1[t] * r6inv - lj2[t])
                fpair = forcelj * r2inv
                fi0 += delx * fpair
                fi1 += dely * fpair
                fi2 += delz * fpair
                f[j, 0] -= delx * fpair
                f[j, 1] -= dely * fpair
                f[j, 2] -= delz * fpair
                tally[0] += r6inv * (lj3[t] * r6inv - lj4[t]) - offset[t]
                tally[1] += delx * delx * fpair
                tally[2] += dely * dely * fpair
                tally[3] += delz * delz * fpair
                tally[4] += delx * dely * fpair
                tally[5] += delx * delz * fpair
                tally[6] += dely * delz * fpair
        f[i, 0] += fi0
        f[i, 1] += fi1
        f[i, 2] += fi2
