"""Independent Python reference of the RHEO SPH formulas (RHEO_SPEC 3.2-3.4, 3.7, 3.12), written from the
spec in the style of the black-box oracle (ref/lammps/rheo/blackbox), for tests/test_sph_*.py.

Plain loops over all pairs i < j of one list of atoms (no ghosts), scalar arithmetic (numpy's dot
may fuse multiply-adds, which the kernels do not), numpy's inverse for the RK moment matrices.
"""

import math

import numpy as np

QUINTIC, RK0, RK1, RK2, WENDLAND = "quintic", "RK0", "RK1", "RK2", "wendland/c4"


def w_wp(kern, r, h, dim):
    """(W, W') of the quintic spline or Wendland C4 for cutoff h."""
    if kern == WENDLAND:
        sig = 9.0 / (math.pi * h * h) if dim == 2 else 495.0 / (32.0 * math.pi * h ** 3)
        s = r / h
        if s >= 1.0:
            return 0.0, 0.0
        w = sig * (1 - s) ** 6 * (1 + 6 * s + 35.0 / 3.0 * s * s)
        wp = sig / h * ((1 - s) ** 6 * (6 + 70.0 / 3.0 * s) - 6 * (1 - s) ** 5 * (1 + 6 * s + 35.0 / 3.0 * s * s))
        return w, wp
    sig = 7.0 / (478.0 * math.pi) * 9.0 / (h * h) if dim == 2 else 27.0 / (120.0 * math.pi) / h ** 3
    s = 3.0 * r / h
    w = wp = 0.0
    for c, s0 in ((1.0, 3.0), (-6.0, 2.0), (15.0, 1.0)):
        if s <= s0:
            w += c * (s0 - s) ** 5
            wp += -5.0 * c * (s0 - s) ** 4
    return sig * w, sig * 3.0 / h * wp


def pairs(x, h):
    n = len(x)
    return [(i, j) for i in range(n) for j in range(i + 1, n) if _rsq(x[i] - x[j]) < h * h]


def _rsq(d):
    return d[0] * d[0] + d[1] * d[1] + d[2] * d[2]


def basis(d, h, dim, order):
    H = [1.0] + [d[a] / h for a in range(dim)]
    if order == 2:
        H += [0.5 * d[a] * d[a] / (h * h) for a in range(dim)]
        H += [d[a] * d[b] / (h * h) for a in range(dim) for b in range(a + 1, dim)]
    return np.array(H)


def corrections(kern, x, vol, h, dim, zmin):
    """(C, C0, ok, coord) per atom: C[i] (ncor, mdim) from numpy's inverse of M_i."""
    n = len(x)
    order = {RK1: 1, RK2: 2}.get(kern, 0)
    mdim = len(basis(np.zeros(3), h, dim, order)) if order else 1
    ncor = 1 + order * dim if order else 1
    C = np.zeros((n, ncor, mdim))
    C0 = np.zeros(n)
    ok = np.zeros(n, bool)
    coord = np.zeros(n, int)
    for i in range(n):
        M = np.zeros((mdim, mdim))
        for j in range(n):
            d = x[i] - x[j]
            if j == i or _rsq(d) >= h * h:
                continue
            coord[i] += 1
            w = w_wp(QUINTIC, math.sqrt(_rsq(d)), h, dim)[0]
            H = basis(d, h, dim, order) if order else np.ones(1)
            M += np.outer(H, H) * w * vol[j]
        if coord[i] < zmin:
            continue
        ok[i] = True
        if not order:
            C0[i] = 1.0 / M[0, 0]
            continue
        Minv = np.linalg.inv(M)
        C[i, 0] = Minv[:, 0]
        for b in range(dim):
            C[i, 1 + b] = -Minv[:, 1 + b] / h
            if order == 2:
                C[i, 1 + dim + b] = Minv[:, 1 + dim + b] / (h * h)
    return C, C0, ok, coord


def dw(kern, i, j, d, r, h, dim, C, C0, ok):
    """(dW_ij, dW_ji, W') with the P3 fallback and pshell's RK0 (C0 times the plain gradient)."""
    w, wp = w_wp(WENDLAND if kern == WENDLAND else QUINTIC, r, h, dim)
    plain_ij = np.array([d[a] * (wp / r) for a in range(3)])
    out = []
    for (k, dd, plain) in ((i, d, plain_ij), (j, -d, -plain_ij)):
        if kern == RK0 and ok[k]:
            out.append(C0[k] * plain)
        elif kern in (RK1, RK2) and ok[k]:
            H = basis(dd, h, dim, 1 if kern == RK1 else 2)
            g = np.zeros(3)
            for a in range(dim):
                g[a] = w * sum(C[k, 1 + a, b] * H[b] for b in range(len(H)))
            out.append(g)
        else:
            out.append(plain)
    return out[0], out[1], wp


def grad(kern, x, v, rho, mass, h, dim, C, C0, ok, field_e=None):
    n = len(x)
    vol = mass / rho
    gv = np.zeros((n, dim, dim))
    gr = np.zeros((n, dim))
    ge = np.zeros((n, dim))
    for (i, j) in pairs(x, h):
        d = x[i] - x[j]
        r = math.sqrt(_rsq(d))
        wij, wji, _ = dw(kern, i, j, d, r, h, dim, C, C0, ok)
        for a in range(dim):
            for b in range(dim):
                gv[i, a, b] -= (v[i, a] - v[j, a]) * vol[j] * wij[b]
                gv[j, a, b] += (v[i, a] - v[j, a]) * vol[i] * wji[b]
            gr[i, a] -= (rho[i] - rho[j]) * vol[j] * wij[a]
            gr[j, a] += (rho[i] - rho[j]) * vol[i] * wji[a]
            if field_e is not None:
                ge[i, a] -= (field_e[i] - field_e[j]) * vol[j] * wij[a]
                ge[j, a] += (field_e[i] - field_e[j]) * vol[i] * wji[a]
    return gv.reshape(n, dim * dim), gr, ge


def pair(kern, x, v, rho, mass, types, status, P, eta, rho0, cs, gv, gr, h, dim, C, C0, ok, av=None, rd=None,
         harmonic=False, conservative=False, thermal=None):
    """Forces, drho, heatflow of pair rheo (RHEO_SPEC 3.7, 3.4 rho/damp, 3.12; P1 conservative)."""
    n = len(x)
    vol = mass / rho
    F = np.zeros((n, 3))
    drho = np.zeros(n)
    hf = np.zeros(n)
    lap = 1 if kern in (RK1, RK2) else 0
    gv = gv.reshape(n, dim, dim)
    for (i, j) in pairs(x, h):
        d = x[i] - x[j]
        rsq = _rsq(d)
        r = math.sqrt(rsq)
        wij, wji, wp = dw(kern, i, j, d, r, h, dim, C, C0, ok)
        fi, fj = (status[i] & 3) == 0, (status[j] & 3) == 0
        if thermal is not None:
            T, kap, cv = thermal
            ai = kap[i] / (rho0[types[i]] * cv[i])
            aj = kap[j] / (rho0[types[j]] * cv[j])
            aa = 2 * ai * aj / (ai + aj) if harmonic else 0.5 * (ai + aj)
            q = 2.0 * aa * (T[i] - T[j]) / rsq
            hf[i] += (d @ wij) * q * vol[j]
            hf[j] += (d @ wji) * q * vol[i]
        if fi or fj:
            fp = P[i] + P[j]
            e = 2 * eta[i] * eta[j] / (eta[i] + eta[j]) if harmonic else 0.5 * (eta[i] + eta[j])
            dv = v[i] - v[j]
            if av is not None:
                du = dv.copy()
                for a in range(dim):
                    for b in range(dim):
                        du[a] -= 0.5 * (gv[i, a, b] + gv[j, a, b]) * d[b]
                mu = (du[0] * d[0] + du[1] * d[1] + du[2] * d[2]) * (3.0 / h)
                mu = min(0.0, mu / (rsq * (3.0 / h) ** 2 + 0.01))
                fp += av * (-2.0 * 0.5 * (cs[i] + cs[j]) * mu + mu * mu) * (rho[i] + rho[j])
            if conservative:
                g = 0.5 * (wij - wji)
                Fp = -fp * vol[i] * vol[j] * g + 2 * e * vol[i] * vol[j] * dv * (d @ g) / rsq
                F[i] += Fp
                F[j] -= Fp
            else:
                F[i] += -fp * vol[j] * wij + 2 * e * vol[j] * dv * (d @ wij) / rsq
                F[j] -= fp * vol[i] * wji - 2 * e * vol[i] * dv * (d @ wji) / rsq
        if rd is not None and fi and fj:
            if lap:
                psi = rho[j] - rho[i] + 0.5 * sum((gr[i, a] + gr[j, a]) * d[a] for a in range(dim))
                drho[i] += 2 * rd * psi * (-(d @ wij) / rsq) * vol[j]
                drho[j] += 2 * rd * (-psi) * ((d @ wji) / rsq) * vol[i]
            else:
                D = 2 * rd * ((rho[j] - rho0[types[j]]) - (rho[i] - rho0[types[i]])) * wp / r
                drho[i] -= D * vol[j]
                drho[j] += D * vol[i]
    return F, drho, hf


def cloud(dim, n_side, spacing, jitter, seed):
    """A disordered lattice: n_side^dim points at ``spacing`` with uniform jitter, as (n, 3)."""
    rng = np.random.default_rng(seed)
    axes = [np.arange(n_side) * spacing] * dim + [np.zeros(1)] * (3 - dim)
    g = np.array(np.meshgrid(*axes, indexing="ij")).reshape(3, -1).T
    g[:, :dim] += rng.uniform(-jitter, jitter, (len(g), dim))
    return np.ascontiguousarray(g)


def all_owned_lists(n):
    """Half list i < j over n owned atoms, empty complement."""
    start = np.zeros(n + 1, np.int64)
    nbr = []
    for i in range(n):
        nbr += list(range(i + 1, n))
        start[i + 1] = len(nbr)
    return start, np.array(nbr + [0], np.int32), np.zeros(n + 1, np.int64), np.zeros(1, np.int32)
