"""Stability limits of velocity Verlet with half-step damping, per bond and per atom of a bond network.

A pair with W = dt*omega (omega^2 = k_eff/mu) and G = dt*gamma/mu is stable while W^2 + 2G < 4
(W < 2 undamped, G < 2 without stiffness; measured in docs/verification.md section 2).  For an atom
holding several bonds, omega^2 <= 2 lambda_max(K_i) / m_i with K_i = sum over its bonds of
k_eff n n^T (since (n.(u_i - u_j))^2 <= 2 (n.u_i)^2 + 2 (n.u_j)^2), exact for an isolated pair of
equal masses; the damping is bounded the same way with gamma in place of k_eff.
"""

import math

import numba

from .jit import kernel


@numba.vectorize(["float64(float64, float64)"], cache=True, nopython=True)
def timestep_excess(w, g):
    """Factor s by which the current timestep exceeds the limit of W^2 + 2G < 4 (s >= 1: unstable;
    dt/s is the limit).  W and G scale with dt, so 1/s is the positive root x of W^2 x^2 + 2 G x = 4,
    s = (G + sqrt(G^2 + 4 W^2)) / 4.  A ufunc: works on numpy arrays and inside kernels."""
    return 0.25 * (g + math.sqrt(g * g + 4.0 * w * w))


@kernel("void(float64[:, ::1], int64[::1], int64[::1], int32[::1], int64, float64[::1], float64[::1], "
        "float64[:, ::1])")
def bond_stiffness_tensors(x, i1, i2, btype, nb, kstiff, gdamp, out):
    """Per row, the sums over its live bonds (type > 0, pending ones included: they will act) of
    ``kstiff[type] n n^T`` and ``gdamp[type] n n^T`` (n the bond's unit vector), as the six unique
    components xx yy zz xy xz yz each: ``out[row, 0:6]`` stiffness (force/length), ``out[row, 6:12]``
    damping (mass/time).  ``out`` must be zero on entry; ghost rows get partial sums (fold them back to
    their owners with a reverse communication)."""
    for b in range(nb):
        t = btype[b]
        if t <= 0:
            continue
        p = i1[b]
        q = i2[b]
        d0 = x[p, 0] - x[q, 0]
        d1 = x[p, 1] - x[q, 1]
        d2 = x[p, 2] - x[q, 2]
        rsq = d0 * d0 + d1 * d1 + d2 * d2
        if rsq == 0.0:
            continue
        ks = kstiff[t] / rsq
        gs = gdamp[t] / rsq
        for row in (p, q):
            out[row, 0] += ks * d0 * d0
            out[row, 1] += ks * d1 * d1
            out[row, 2] += ks * d2 * d2
            out[row, 3] += ks * d0 * d1
            out[row, 4] += ks * d0 * d2
            out[row, 5] += ks * d1 * d2
            out[row, 6] += gs * d0 * d0
            out[row, 7] += gs * d1 * d1
            out[row, 8] += gs * d2 * d2
            out[row, 9] += gs * d0 * d1
            out[row, 10] += gs * d0 * d2
            out[row, 11] += gs * d1 * d2


@kernel("float64(float64[:, ::1], int64, int64)")
def largest_eigenvalue(t, row, off):
    """Largest eigenvalue of the symmetric 3x3 matrix stored as xx yy zz xy xz yz in
    ``t[row, off:off + 6]`` (closed form of O. K. Smith, CACM 4 (1961) 168)."""
    a00, a11, a22 = t[row, off], t[row, off + 1], t[row, off + 2]
    a01, a02, a12 = t[row, off + 3], t[row, off + 4], t[row, off + 5]
    p1 = a01 * a01 + a02 * a02 + a12 * a12
    if p1 == 0.0:
        return max(a00, max(a11, a22))
    q = (a00 + a11 + a22) / 3.0
    b00, b11, b22 = a00 - q, a11 - q, a22 - q
    p = math.sqrt((b00 * b00 + b11 * b11 + b22 * b22 + 2.0 * p1) / 6.0)
    det = (b00 * (b11 * b22 - a12 * a12) - a01 * (a01 * b22 - a12 * a02) + a02 * (a01 * a12 - b11 * a02))
    r = det / (2.0 * p * p * p)
    r = min(1.0, max(-1.0, r))
    return q + 2.0 * p * math.cos(math.acos(r) / 3.0)


@kernel("void(float64[:, ::1], float64[::1], int64, float64, float64[::1])")
def worst_atom(tensors, mass, n, dt, out):
    """Over rows ``[0, n)``: the largest :func:`timestep_excess` of the per-atom bound, with
    W = dt sqrt(2 lambda_max(K) / m) and G = 2 dt lambda_max(C) / m (``tensors`` from
    :func:`bond_stiffness_tensors`, folded).  ``out`` = (excess, W, G, row); row -1 if n = 0."""
    out[0] = 0.0
    out[1] = 0.0
    out[2] = 0.0
    out[3] = -1.0
    for i in range(n):
        lk = largest_eigenvalue(tensors, i, 0)
        if lk <= 0.0:
            continue
        w = dt * math.sqrt(2.0 * lk / mass[i])
        g = 2.0 * dt * max(largest_eigenvalue(tensors, i, 6), 0.0) / mass[i]
        s = timestep_excess(w, g)
        if s > out[0]:
            out[0] = s
            out[1] = w
            out[2] = g
            out[3] = i


@kernel("float64(int64[::1], int64[::1], int32[::1], int64, float64[::1], float64[::1], float64[::1], float64)")
def worst_bond(i1, i2, btype, nb, mass, kstiff, gdamp, dt):
    """Over the live bonds ``[0, nb)`` (type > 0), the largest of W/2, G/2 and (W^2 + 2G)/4 with
    W = dt sqrt(k_eff/mu), G = dt gamma/mu: >= 1 exactly when one of the per-bond warnings of
    :meth:`pshell.simulation.Simulation.stability_probe` fires for that bond."""
    worst = 0.0
    for b in range(nb):
        t = btype[b]
        if t <= 0:
            continue
        m1 = mass[i1[b]]
        m2 = mass[i2[b]]
        mu = m1 * m2 / (m1 + m2)
        w = dt * math.sqrt(kstiff[t] / mu)
        g = dt * gdamp[t] / mu
        worst = max(worst, max(0.5 * w, max(0.5 * g, 0.25 * (w * w + 2.0 * g))))
    return worst
