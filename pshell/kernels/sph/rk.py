"""Reproducing-kernel corrections of ``fix rheo`` (RHEO_SPEC 3.2, decisions P3 and P4) and the pair gradient.

All arrays are rank-local (rows ``[0, nlocal)`` owned, ``[nlocal, nall)`` ghosts; see the package doc).
Lengths in the units of ``x``; W in 1/length^dim, W' and dW in 1/length^(dim+1); volumes ``V = m/rho``.

- :func:`rk_coefficients` fills, for the owned rows, the RK1/RK2 coefficients ``C`` (``(nall, ncor, mdim)``)
  from the moment matrix ``M_i = sum_j H H^T W_ij V_j`` (upper triangle accumulated, then mirrored,
  inverted by a Cholesky factorisation and inverse in the operation order of reference LAPACK's
  dpotrf/dpotrf2 and dpotri/dtrti2/dlauu2, which LAMMPS's bundled linalg is), or the RK0 coefficient
  ``C0_i = 1/sum_j W_ij V_j``; ``corrected[i]`` says whether atom i uses them.  The caller forwards
  ``C``/``C0`` and ``corrected`` to the ghosts before any pair gradient is taken.
- :func:`basis` and :func:`cdot` form a corrected kernel gradient ``W sum_b C[1+a][b] H_b(dx)``;
  :meth:`pshell.kernels.sph.pairs.PairTable.correct` evaluates it once per pair and step for every
  pass.

RK0 (P4): pshell's RK0 is the zeroth-order (Shepard) kernel ``W^0_ij = C0_i W_ij``, so
``sum_j W^0_ij V_j = 1`` exactly over the neighbours (j != i, as LAMMPS sums).  Its gradient is
``dW_ij = C0_i * dx * W'/r`` (C0 held constant over the support: the corrected kernel's gradient
without the gradient of C0), ``dW_ji = C0_j * (-dx) * W'/r``.  The W that rho/sum and shifting use
stays the plain quintic for every kernel id, as in LAMMPS (RHEO_SPEC section 4 item 5); the returned
W' is always the uncorrected one (rho/damp order 0 and vshift use it).  LAMMPS's own RK0 equals the
quintic (item 4): a deck comparing with LAMMPS uses ``quintic``.

P3: an uncorrected side (coordination < zmin or a failed factorisation) takes the plain gradient of
the same pair, ``dx * W'/r``, instead of the stale vector LAMMPS reuses (section 4 item 3).
"""

import math

import numba
import numpy as np

from ..jit import lazy_kernel, uidx, variants
from .interface import row_volumes
from .smoothing import QUINTIC, RK0, RK1, RK2, WENDLAND_C4

MDIM_MAX = 10


def rk_shape(kernel_id, dim):
    """(ncor, mdim) of the coefficient array ``C`` for an RK1/RK2 kernel in ``dim`` dimensions."""
    if kernel_id == RK1:
        return 1 + dim, 1 + dim
    if kernel_id == RK2:
        return 1 + 2 * dim, 1 + dim + dim * (dim + 1) // 2
    raise ValueError("rk_shape: kernel id %d has no RK1/RK2 coefficients" % kernel_id)


@numba.njit(inline="always", fastmath=False)
def basis(order, dim, d0, d1, d2, hinv, hsqinv):
    """H(dx) of RHEO_SPEC 3.2 step 1 in LAMMPS's operation order (``dx * (1/h)``), as a 10-tuple whose
    entries past mdim are 0.0.  A tuple, not a scratch array, so that with mdim a constant of the
    variant the compiler keeps H in registers and unrolls the sums over it: the corrected-gradient
    pass ran 4 times faster that way on the Taylor-Green state (docs/performance.md)."""
    if dim == 2:
        if order == 2:
            return (1.0, d0 * hinv, d1 * hinv, 0.5 * d0 * d0 * hsqinv, 0.5 * d1 * d1 * hsqinv, d0 * d1 * hsqinv,
                    0.0, 0.0, 0.0, 0.0)
        return (1.0, d0 * hinv, d1 * hinv, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    if order == 2:
        return (1.0, d0 * hinv, d1 * hinv, d2 * hinv, 0.5 * d0 * d0 * hsqinv, 0.5 * d1 * d1 * hsqinv,
                0.5 * d2 * d2 * hsqinv, d0 * d1 * hsqinv, d0 * d2 * hsqinv, d1 * d2 * hsqinv)
    return (1.0, d0 * hinv, d1 * hinv, d2 * hinv, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


@numba.njit(inline="always", fastmath=False)
def _moment_add(mom, i, hb, mdim, w, vj):
    """Upper triangle (row by row) of M_i += H H^T w V_j, in LAMMPS's order ``H_a * H_b * w * vj``."""
    k = 0
    for a in range(mdim):
        for b in range(a, mdim):
            mom[i, k] += hb[a] * hb[b] * w * vj
            k += 1


@numba.njit(fastmath=False)
def potrf_upper(a, n):
    """Cholesky ``A = U^T U`` of reference LAPACK's dpotrf for n < 64, i.e. the recursive dpotrf2
    (split n1 = n/2, dtrsm, dsyrk, recurse), in its operation order.  ``a[i, j]`` is Fortran's
    A(i+1, j+1); only the upper triangle is read and written.  Returns LAPACK's info (0 = success,
    k > 0 = the leading minor of order k is not positive definite)."""
    return potrf_upper_ws(a, n, np.empty((2 * MDIM_MAX + 2, 3), dtype=np.int64))


@numba.njit(inline="always", fastmath=False)
def potrf_upper_ws(a, n, stack):
    """:func:`potrf_upper` with the caller's (2 MDIM_MAX + 2, 3) int64 work array (one allocation per
    pass instead of one per atom).  Inlined, as :func:`potri_upper`, so that in the corrections pass
    n is the variant's constant mdim and the loops are compiled for it: the factorisation and
    inverse of the Taylor-Green state's 1600 RK1 rows took 177 us as calls and 114 us inlined, the
    same operations (docs/performance.md)."""
    top = 0
    stack[0, 0] = 0
    stack[0, 1] = n
    stack[0, 2] = 0
    while top >= 0:
        off = stack[top, 0]
        m = stack[top, 1]
        stage = stack[top, 2]
        if m == 1:
            aii = a[off, off]
            if aii <= 0.0 or aii != aii:
                return off + 1
            a[off, off] = math.sqrt(aii)
            top -= 1
            continue
        n1 = m // 2
        n2 = m - n1
        if stage == 0:
            stack[top, 2] = 1
            top += 1
            stack[top, 0] = off
            stack[top, 1] = n1
            stack[top, 2] = 0
        elif stage == 1:
            # dtrsm('L', 'U', 'T', 'N'): A12 := inv(U11^T) A12
            for jj in range(n2):
                j = off + n1 + jj
                for ii in range(n1):
                    i = off + ii
                    temp = a[i, j]
                    for kk in range(ii):
                        k = off + kk
                        temp = temp - a[k, i] * a[k, j]
                    temp = temp / a[i, i]
                    a[i, j] = temp
            # dsyrk('U', 'T', alpha -1, beta 1): A22 := A22 - A12^T A12 (upper)
            for jj in range(n2):
                j = off + n1 + jj
                for ii in range(jj + 1):
                    i = off + n1 + ii
                    temp = 0.0
                    for ll in range(n1):
                        k = off + ll
                        temp = temp + a[k, i] * a[k, j]
                    a[i, j] = -1.0 * temp + a[i, j]
            stack[top, 2] = 2
            top += 1
            stack[top, 0] = off + n1
            stack[top, 1] = n2
            stack[top, 2] = 0
        else:
            top -= 1
    return 0


@numba.njit(inline="always", fastmath=False)
def potri_upper(a, n):
    """Inverse from the Cholesky factor as reference LAPACK's dpotri for n < 64: dtrti2 (inv(U),
    upper, non-unit, with dtrmv and dscal) then dlauu2 (inv(U) inv(U)^T, with ddot and dgemv), in their
    operation order.  Upper triangle of ``a`` in, upper triangle of the inverse out.  Returns info
    (k > 0: U[k-1, k-1] is zero)."""
    for i in range(n):
        if a[i, i] == 0.0:
            return i + 1
    # dtrti2
    for j in range(n):
        a[j, j] = 1.0 / a[j, j]
        ajj = -a[j, j]
        # dtrmv('U', 'N', 'N', j, A, x = A[0:j, j])
        for j2 in range(j):
            if a[j2, j] != 0.0:
                temp = a[j2, j]
                for i in range(j2):
                    a[i, j] = a[i, j] + temp * a[i, j2]
                a[j2, j] = a[j2, j] * a[j2, j2]
        for i in range(j):
            a[i, j] = ajj * a[i, j]
    # dlauu2
    for i in range(n):
        aii = a[i, i]
        if i < n - 1:
            dot = 0.0
            for k in range(i, n):
                dot = dot + a[i, k] * a[i, k]
            a[i, i] = dot
            # dgemv('N', i, n-i-1, 1, A[0:i, i+1:n], x = A[i, i+1:n], beta = aii, y = A[0:i, i])
            if i > 0:
                if aii != 1.0:
                    for r in range(i):
                        a[r, i] = aii * a[r, i]
                for jj in range(i + 1, n):
                    temp = 1.0 * a[i, jj]
                    for r in range(i):
                        a[r, i] = a[r, i] + temp * a[r, jj]
        else:
            for r in range(i + 1):
                a[r, i] = aii * a[r, i]
    return 0


@numba.njit(inline="always", fastmath=False)
def _rk_coefficients_body(kernel_id, dim, x, rho, mass, nlocal, nall, pairs, h, zmin, coord, mom, cmat, c0, corrected):
    tstart, tmid, pj, tr, tw, twp, twpr, dwi, dwj = pairs
    hinv = 1.0 / h
    hsqinv = hinv * hinv
    order = 0
    mdim = 1
    if kernel_id == RK1:          # mdim as rk_shape gives it, a constant of each variant
        order = 1
        mdim = 1 + dim
    elif kernel_id == RK2:
        order = 2
        mdim = 1 + dim + dim * (dim + 1) // 2
    ntri = mdim * (mdim + 1) // 2
    for i in range(nall):
        for k in range(ntri):
            mom[i, k] = 0.0
    vol = row_volumes(False, mass, rho, nall)      # the RK kernels never run with interface/reconstruct
    for i in range(nlocal):
        vi = vol[i]
        mid = tmid[i]
        for kk in range(tstart[i], tstart[i + 1]):
            uk = uidx(kk)
            uj = uidx(pj[uk])
            w = tw[uk]
            vj = vol[uj]
            both = kk < mid
            if order == 0:
                mom[i, 0] += w * vj
                if both:
                    mom[uj, 0] += w * vi
            else:
                d0 = x[i, 0] - x[uj, 0]
                d1 = x[i, 1] - x[uj, 1]
                d2 = x[i, 2] - x[uj, 2]
                _moment_add(mom, i, basis(order, dim, d0, d1, d2, hinv, hsqinv), mdim, w, vj)
                if both:
                    _moment_add(mom, uj, basis(order, dim, -d0, -d1, -d2, hinv, hsqinv), mdim, w, vi)
    nfail = 0
    a = np.zeros((mdim, mdim))
    stack = np.empty((2 * MDIM_MAX + 2, 3), dtype=np.int64)
    for i in range(nlocal):
        corrected[i] = 0
        if coord[i] < zmin:
            continue
        if order == 0:
            if mom[i, 0] > 0.0:
                c0[i] = 1.0 / mom[i, 0]
                corrected[i] = 1
            else:
                nfail += 1
            continue
        k = 0
        for p in range(mdim):
            for q in range(p, mdim):
                a[p, q] = mom[i, k]
                k += 1
        if potrf_upper_ws(a, mdim, stack) != 0 or potri_upper(a, mdim) != 0:
            nfail += 1
            continue
        for p in range(mdim):
            for q in range(p + 1, mdim):
                a[q, p] = a[p, q]
        for p in range(mdim):
            cmat[i, 0, p] = a[p, 0]
            for b in range(dim):
                cmat[i, 1 + b, p] = -a[p, b + 1] * hinv
                if order == 2:
                    cmat[i, 1 + dim + b, p] = a[p, b + 1 + dim] * hsqinv
        corrected[i] = 1
    return nfail


@variants
def _rk_coefficients_for(kernel_id, dim):
    @lazy_kernel
    def run(x, rho, mass, nlocal, nall, pairs, h, zmin, coord, mom, cmat, c0, corrected):
        return _rk_coefficients_body(kernel_id, dim, x, rho, mass, nlocal, nall, pairs, h, zmin, coord, mom, cmat, c0,
                                     corrected)
    return run


def rk_coefficients(*, pairs, x, rho, mass, nlocal, dim, zmin, coord, cmat, c0, corrected, work=None):
    """Fill the RK0 (``c0``) or RK1/RK2 (``cmat``) corrections of the owned rows; returns the number of
    owned atoms with coordination >= zmin whose moment matrix could not be factorised (the caller
    warns, like LAMMPS's "Failed DPOTRF2 decomposition").

    ``pairs`` the step's :class:`pshell.kernels.sph.pairs.PairTable` (with W; its kernel id and h are
    the fix's), ``x`` (nall, 3), ``rho`` (nall,) mass density, ``mass`` (nall,) per-atom mass: all rows,
    ghosts included (V_j of a ghost neighbour).  ``coord`` (nlocal,) coordination (filled with the
    table), ``zmin`` the fix rheo threshold, ``dim`` 2 or 3.  Outputs for rows ``[0, nlocal)``:
    ``cmat`` (nall, ncor, mdim) of :func:`rk_shape` (RK1/RK2; pass a (1, 1, 1) array for RK0; row 0
    dimensionless, rows 1..dim in 1/length, RK2's rows dim+1..2dim in 1/length^2), ``c0`` (nall,)
    dimensionless (RK0; any length-1 array otherwise), ``corrected`` (nall,) int32, 1 where atom i
    uses its corrections.  :class:`KernelCorrections` allocates all three.  Ghost rows are not
    touched: forward them before a pair pass.  ``work`` is an optional (nall, mdim(mdim+1)/2) float64
    scratch array.
    """
    kernel_id, h = pairs.kernel_id, pairs.h
    pairs.require_w("rk_coefficients")
    if kernel_id not in (RK0, RK1, RK2):
        raise ValueError("rk_coefficients: kernel id %d has no corrections" % kernel_id)
    nall = x.shape[0]
    mdim = 1 if kernel_id == RK0 else rk_shape(kernel_id, dim)[1]
    ntri = mdim * (mdim + 1) // 2
    if kernel_id != RK0 and cmat.shape[1:] != rk_shape(kernel_id, dim):
        raise ValueError("rk_coefficients: cmat must have shape (nall, %d, %d)" % rk_shape(kernel_id, dim))
    if work is None or work.shape[0] < nall or work.shape[1] < ntri:
        work = np.zeros((nall, ntri))
    run = _rk_coefficients_for(kernel_id, dim)
    return run(x, rho, mass, nlocal, nall, pairs.arrays(), h, int(zmin), coord, work, cmat, c0, corrected)


@numba.njit(inline="always", fastmath=False)
def cdot(cmat, i, row, hb, mdim):
    """sum_b C_i[row][b] H_b from 0.0, in LAMMPS's order."""
    s = 0.0
    for b in range(mdim):
        s += cmat[i, row, b] * hb[b]
    return s


class KernelCorrections:
    """The per-atom correction arrays a pair pass reads (all rows, ghosts forwarded): ``kernel_id``,
    ``cmat`` (nall, ncor, mdim), ``c0`` (nall,), ``corrected`` (nall,) int32.  :meth:`none` gives the
    dummies for QUINTIC and WENDLAND_C4."""

    __slots__ = ("kernel_id", "cmat", "c0", "corrected")

    def __init__(self, *, kernel_id, cmat, c0, corrected):
        self.kernel_id = kernel_id
        self.cmat = cmat
        self.c0 = c0
        self.corrected = corrected

    @classmethod
    def none(cls, kernel_id):
        if kernel_id not in (QUINTIC, WENDLAND_C4):
            raise ValueError("KernelCorrections.none: kernel id %d needs corrections" % kernel_id)
        return cls(kernel_id=kernel_id, cmat=np.zeros((1, 1, 1)), c0=np.zeros(1),
                   corrected=np.zeros(1, dtype=np.int32))

    @classmethod
    def allocate(cls, kernel_id, nall, dim):
        """Zeroed arrays for ``nall`` rows (nothing corrected yet)."""
        if kernel_id in (QUINTIC, WENDLAND_C4):
            return cls.none(kernel_id)
        shape = (nall, 1, 1) if kernel_id == RK0 else (nall,) + rk_shape(kernel_id, dim)
        return cls(kernel_id=kernel_id, cmat=np.zeros(shape), c0=np.zeros(nall),
                   corrected=np.zeros(nall, dtype=np.int32))
