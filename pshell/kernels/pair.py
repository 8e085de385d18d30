"""Pair-force kernels over the half neighbour list (each pair once; ghost forces folded back by
reverse communication)."""

from .jit import kernel, uidx


@kernel("void(float64[:, ::1], float64[:, ::1], int32[::1], int64, int64[::1], int32[::1], int64, "
        "float64[::1], float64[::1], float64[::1], float64[::1], float64[::1], float64[::1], float64[::1])")
def lj_cut(x, f, atype, nlocal, start, nbr, ntypes, cutsq, lj1, lj2, lj3, lj4, offset, tally):
    """Lennard-Jones 12-6 with a cutoff, LAMMPS ``pair lj/cut`` arithmetic.

    Per-type-pair tables are flattened ``[(ti * (ntypes+1) + tj)]``.  ``tally`` (7,) accumulates
    [energy, virial xx, yy, zz, xy, xz, yz] for the pairs computed here (energy in energy units).
    """
    nt = ntypes + 1
    eng = 0.0
    vxx = 0.0
    vyy = 0.0
    vzz = 0.0
    vxy = 0.0
    vxz = 0.0
    vyz = 0.0
    for i in range(nlocal):
        xi0 = x[i, 0]
        xi1 = x[i, 1]
        xi2 = x[i, 2]
        ti = atype[i] * nt
        fi0 = 0.0
        fi1 = 0.0
        fi2 = 0.0
        for k in range(start[i], start[i + 1]):
            uj = uidx(nbr[uidx(k)])
            delx = xi0 - x[uj, 0]
            dely = xi1 - x[uj, 1]
            delz = xi2 - x[uj, 2]
            rsq = delx * delx + dely * dely + delz * delz
            t = uidx(ti + atype[uj])
            # branch-free: which neighbours lie inside the cutoff is irregular, and a mispredicted
            # branch per pair cost more than computing the pairs outside (measured: 33 vs 18 ms for
            # 1.25 million pairs); multiplying by 1.0 keeps the inside pairs' bits unchanged
            inside = 1.0 if rsq < cutsq[t] else 0.0
            r2inv = 1.0 / rsq
            r6inv = r2inv * r2inv * r2inv
            forcelj = r6inv * (lj1[t] * r6inv - lj2[t])
            fpair = forcelj * r2inv * inside
            fi0 += delx * fpair
            fi1 += dely * fpair
            fi2 += delz * fpair
            f[uj, 0] -= delx * fpair
            f[uj, 1] -= dely * fpair
            f[uj, 2] -= delz * fpair
            eng += (r6inv * (lj3[t] * r6inv - lj4[t]) - offset[t]) * inside
            vxx += delx * delx * fpair
            vyy += dely * dely * fpair
            vzz += delz * delz * fpair
            vxy += delx * dely * fpair
            vxz += delx * delz * fpair
            vyz += dely * delz * fpair
        f[i, 0] += fi0
        f[i, 1] += fi1
        f[i, 2] += fi2
    tally[0] += eng
    tally[1] += vxx
    tally[2] += vyy
    tally[3] += vzz
    tally[4] += vxy
    tally[5] += vxz
    tally[6] += vyz
