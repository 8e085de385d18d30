"""The pair table of one step: the pairs within the kernel cutoff h, with their distance and kernel
values, filled once per pre_force and read by every SPH pair pass until the positions change.

Every pair pass of fix rheo (the gradients at the new and, next step, at the old positions, the
shifting velocity, the surface divergence, pair rheo's forces, the conduction and energy gradient of
fix rheo/thermal) used to walk the neighbour lists, reject the pairs beyond h (a third of them with
the skin) and evaluate r, W' and, for the RK kernels, the corrected gradients again.  They now loop
over this table, which holds for owned row i, from ``start[i]`` to ``start[i + 1]``, first its
half-list pairs within h (both ends updated; ``mid[i]`` is where they end) and then its owned-ghost
complement pairs within h (owned end only), in the order of the lists, so every pass adds the same
terms in the same order as before: the results are bitwise those of the list walks.

Rank-local arrays (rows ``[0, nlocal)`` owned, ``[nlocal, nall)`` ghosts):

* ``start`` (nlocal + 1,) int64, ``mid`` (nlocal,) int64, ``j`` (npairs,) int32 the partner's row;
* ``r`` (length), ``wp = W'(r)`` (1/length^(dim+1)), ``wpr = W'/r`` (1/length^(dim+2)) of the
  uncorrected kernel; ``w = W(r)`` (1/length^dim) when a pass needs it (rho/sum, RK,
  scale/cross/type); ``ds`` (1/length^(dim+1)), the shifting velocity's radial factor
  (:func:`shift_factor`), with shifting;
* for the RK kernels, ``dwi``/``dwj`` (npairs, 3): the corrected ``dW_ij``/``dW_ji``, filled by
  :meth:`PairTable.correct` once the corrections of the step are known.  For the other kernels a
  pass forms ``dW_ij = dx W'/r`` itself (:func:`pair_gradient`), as LAMMPS does.

``planar``: the scene is 2D and every row (owned and ghost) has the same z, as in every 2D deck, whose
atoms start at z = 0 and which ``fix enforce2d`` keeps there.  Every dz is then an exact +0, and the
pair passes may leave out the terms it multiplies (``pair rheo``: :mod:`.pair_rheo`); the fill checks
it each time, so a scene whose atoms leave the plane gets the full form.

The table is valid from the pre_force that filled it until the positions next change (the drift of
the next step): the early gradients of initial_integrate (old x, previous corrections, RHEO_SPEC 2.1
step 1.4) read the previous pre_force's table.  :attr:`PairTable.token` says which neighbour build
and positions it belongs to.
"""

import math

import numba
import numpy as np

from ..jit import lazy_kernel, uidx, variants
from .rk import basis, cdot
from .smoothing import RK0, RK1, RK2, prefactors, w_of, wp_of


@numba.njit(inline="always", fastmath=False)
def _keep_within(planar, x, xi0, xi1, xi2, nbr, k0, k1, hsq, tj, tr, n, coord, count_partner):
    """The first pass of :func:`_fill_body` over list entries [k0, k1) of the row at (xi0, xi1, xi2):
    each entry's partner and r^2 go to slot ``n``, which advances only for an entry within h (``not
    r^2 >= h^2``); with ``count_partner`` (the half list) a kept partner's coordination is counted
    too.  With ``planar`` (every row at the same z) r^2 leaves out dz^2, an exact +0 there, which
    gives the same r^2.  Returns the next free slot."""
    for kk in range(k0, k1):
        j = nbr[uidx(kk)]
        uj = uidx(j)
        d0 = xi0 - x[uj, 0]
        d1 = xi1 - x[uj, 1]
        if planar:
            rsq = d0 * d0 + d1 * d1
        else:
            d2 = xi2 - x[uj, 2]
            rsq = d0 * d0 + d1 * d1 + d2 * d2
        un = uidx(n)
        tj[un] = j
        tr[un] = rsq
        kept = 0 if rsq >= hsq else 1
        if count_partner:
            coord[uj] += kept
        n += kept
    return n


@numba.njit(inline="always", fastmath=False)
def _fill_body(kernel_id, need_w, need_shift, x, nlocal, nall, start, nbr, start2, nbr2, h, pre_w, pre_wp, coord,
               tstart, tmid, tj, tr, tw, twp, twpr, tds):
    """Two passes.  The first walks the lists and keeps the candidates within h without a branch on the
    distance: it writes every candidate's row and r^2 at the next free slot and advances the slot only
    for a kept one (a candidate beyond h is overwritten by the next), so the CPU has no jump to
    mispredict on the third to half of the candidates that the skin brings in (which it otherwise
    mispredicts often in a disordered fluid).  The kept test is ``not rsq >= h^2``, the old branch's,
    NaN included.  The second pass takes r, W', W'/r and W of the kept pairs in one flat loop with no
    branch, which LLVM vectorises (sqrt and the divisions are correctly rounded in a vector lane too).
    The same values in the same slots as one pass with the branch: bitwise (docs/performance.md).
    With ``need_shift`` it also takes the shifting velocity's radial factor of each pair (:func:`shift_factor`).
    Returns (pairs kept, whether every row [0, nall) has the same z: :attr:`PairTable.planar`)."""
    hsq = h * h
    cutthird = h / 3.0
    w0 = w_of(kernel_id, cutthird, h, pre_w)
    w0_4 = w0 * w0 * w0 * w0
    planar = True       # every row [0, nall) at the same z (a NaN z is not)
    z0 = x[0, 2] if nall > 0 else 0.0
    for i in range(nall):
        coord[i] = 0
        if not x[i, 2] == z0:
            planar = False
    n = 0
    if planar:
        n = _kept_rows(True, x, nlocal, start, nbr, start2, nbr2, hsq, coord, tstart, tmid, tj, tr)
    else:
        n = _kept_rows(False, x, nlocal, start, nbr, start2, nbr2, hsq, coord, tstart, tmid, tj, tr)
    for m in range(n):
        r = math.sqrt(tr[m])
        wp = wp_of(kernel_id, r, h, pre_wp)
        tr[m] = r
        twp[m] = wp
        twpr[m] = wp / r
        if need_w or need_shift:
            w = w_of(kernel_id, r, h, pre_w)
            if need_w:
                tw[m] = w
            if need_shift:
                tds[m] = shift_factor(w, wp, r, cutthird, w0_4)
    return n, planar


@numba.njit(inline="always", fastmath=False)
def _kept_rows(planar, x, nlocal, start, nbr, start2, nbr2, hsq, coord, tstart, tmid, tj, tr):
    """The first pass of :func:`_fill_body` over every owned row; returns the number of pairs kept."""
    n = 0
    for i in range(nlocal):
        tstart[i] = n
        n0 = n
        xi0 = x[i, 0]
        xi1 = x[i, 1]
        xi2 = x[i, 2]
        n = _keep_within(planar, x, xi0, xi1, xi2, nbr, start[i], start[i + 1], hsq, tj, tr, n, coord, True)
        tmid[i] = n
        n = _keep_within(planar, x, xi0, xi1, xi2, nbr2, start2[i], start2[i + 1], hsq, tj, tr, n, coord, False)
        coord[i] += n - n0
    tstart[nlocal] = n
    return n


@numba.njit(inline="always", fastmath=False)
def shift_factor(w, wp, r, cutthird, w0_4):
    """The radial factor ``-2 (h/3) (1 + W^4 / (5 W(h/3)^4)) W' / r`` of a pair's term in the shifting
    velocity (RHEO_SPEC 3.9 pass 1; 1/length^(dim+1)), in LAMMPS's operation order; ``w0_4`` is
    W(h/3)^4."""
    rinv = 1 / r
    w4 = w * w * w * w / w0_4
    return -2 * cutthird * (1 + 0.2 * w4) * wp * rinv


@variants
def _fill_for(kernel_id, need_w, need_shift):
    @lazy_kernel
    def run(x, nlocal, nall, start, nbr, start2, nbr2, h, pre_w, pre_wp, coord, tstart, tmid, tj, tr, tw, twp, twpr,
            tds):
        return _fill_body(kernel_id, need_w, need_shift, x, nlocal, nall, start, nbr, start2, nbr2, h, pre_w, pre_wp,
                          coord, tstart, tmid, tj, tr, tw, twp, twpr, tds)
    return run


@numba.njit(inline="always", fastmath=False)
def _correct_body(kernel_id, dim, x, nlocal, tstart, tj, tw, twpr, h, cmat, c0, corrected, dwi, dwj):
    """dW_ij and dW_ji of every pair (module doc), from the pair's uncorrected W (the quintic for the RK
    ids) and W'/r.  The plain gradient is ``dx W'/r`` (and its negative for ji), as LAMMPS evaluates it.
    RK0: a corrected side is scaled by its C0.  RK1/RK2: a corrected side is ``W sum_b C[1+a][b]
    H_b(+-dx)`` (RHEO_SPEC 3.2 step 6, :func:`pshell.kernels.sph.rk.basis`), an uncorrected side keeps
    the plain gradient (P3).  Written out in this loop rather than in a helper returning the six
    values: that helper ran the Taylor-Green state 1.5-2 times slower (docs/performance.md)."""
    order = 1 if kernel_id == RK1 else 2
    mdim = 1 + dim if kernel_id == RK1 else 1 + dim + dim * (dim + 1) // 2     # rk_shape's, a constant
    hinv = 1.0 / h
    hsqinv = hinv * hinv
    for i in range(nlocal):
        ci = corrected[i] != 0
        for kk in range(tstart[i], tstart[i + 1]):
            uk = uidx(kk)
            uj = uidx(tj[uk])
            d0 = x[i, 0] - x[uj, 0]
            d1 = x[i, 1] - x[uj, 1]
            d2 = x[i, 2] - x[uj, 2]
            g = twpr[uk]
            a0 = d0 * g
            a1 = d1 * g
            a2 = d2 * g
            b0 = -d0 * g
            b1 = -d1 * g
            b2 = -d2 * g
            cj = corrected[uj] != 0
            if kernel_id == RK0:
                if ci:
                    c = c0[i]
                    a0 = c * a0
                    a1 = c * a1
                    a2 = c * a2
                if cj:
                    c = c0[uj]
                    b0 = c * b0
                    b1 = c * b1
                    b2 = c * b2
            elif ci or cj:
                w = tw[uk]
                if ci:
                    hb = basis(order, dim, d0, d1, d2, hinv, hsqinv)
                    a0 = cdot(cmat, i, 1, hb, mdim) * w
                    a1 = cdot(cmat, i, 2, hb, mdim) * w
                    a2 = cdot(cmat, i, 3, hb, mdim) * w if dim == 3 else 0.0
                if cj:
                    hb = basis(order, dim, -d0, -d1, -d2, hinv, hsqinv)
                    b0 = cdot(cmat, uj, 1, hb, mdim) * w
                    b1 = cdot(cmat, uj, 2, hb, mdim) * w
                    b2 = cdot(cmat, uj, 3, hb, mdim) * w if dim == 3 else 0.0
            dwi[uk, 0] = a0
            dwi[uk, 1] = a1
            dwi[uk, 2] = a2
            dwj[uk, 0] = b0
            dwj[uk, 1] = b1
            dwj[uk, 2] = b2


@variants
def _correct_for(kernel_id, dim):
    @lazy_kernel
    def run(x, nlocal, tstart, tj, tw, twpr, h, cmat, c0, corrected, dwi, dwj):
        _correct_body(kernel_id, dim, x, nlocal, tstart, tj, tw, twpr, h, cmat, c0, corrected, dwi, dwj)
    return run


@numba.njit(inline="always", fastmath=False)
def pair_gradient(kernel_id, x, i, j, kk, wpr, dwi, dwj):
    """(dx, dW_ij, dW_ji) of table row ``kk`` (pair i, j): nine floats, dx = x_i - x_j.  The values of
    :meth:`PairTable.correct` for the same pair: the stored corrected vectors for the RK kernels,
    ``+-dx W'/r`` otherwise."""
    d0 = x[i, 0] - x[j, 0]
    d1 = x[i, 1] - x[j, 1]
    d2 = x[i, 2] - x[j, 2]
    if kernel_id == RK0 or kernel_id == RK1 or kernel_id == RK2:
        return (d0, d1, d2, dwi[kk, 0], dwi[kk, 1], dwi[kk, 2], dwj[kk, 0], dwj[kk, 1], dwj[kk, 2])
    g = wpr[kk]
    return (d0, d1, d2, d0 * g, d1 * g, d2 * g, -d0 * g, -d1 * g, -d2 * g)


@numba.njit(inline="always", fastmath=False)
def add_virial(virial, k, w0, w1, w2, w3, w4, w5):
    """virial[k:k + 6] += (w0, ..., w5): a pass's six virial sums, kept in registers over its pairs,
    stored once at its end."""
    virial[k] += w0
    virial[k + 1] += w1
    virial[k + 2] += w2
    virial[k + 3] += w3
    virial[k + 4] += w4
    virial[k + 5] += w5


class PairTable:
    """The pairs within h of one rank and one step (module doc).  ``kernel_id`` and ``dim`` of the
    scene's fix rheo; ``need_w``: also store W(r); ``need_shift``: also store the shifting velocity's
    radial factor (:func:`shift_factor`)."""

    def __init__(self, kernel_id, h, dim, need_w, need_shift=False):
        self.kernel_id = kernel_id
        self.h = float(h)
        self.dim = dim
        self.need_w = bool(need_w)
        self.need_shift = bool(need_shift)
        self.pre_w, self.pre_wp = prefactors(kernel_id, h, dim)
        self.corrects = kernel_id in (RK0, RK1, RK2)
        self.n = 0
        self.nlocal = 0
        self.nall = 0           # rows [0, nall) of the positions it was filled from
        self.planar = False     # 2D with every row [0, nall) at the same z (module doc)
        self.token = None
        self._alloc(0, 0)

    def _alloc(self, nrows, cap):
        self.start = np.zeros(nrows + 1, dtype=np.int64)
        self.mid = np.zeros(max(nrows, 1), dtype=np.int64)
        self.j = np.zeros(max(cap, 1), dtype=np.int32)
        self.r = np.zeros(max(cap, 1))
        self.wp = np.zeros(max(cap, 1))
        self.wpr = np.zeros(max(cap, 1))
        self.w = np.zeros(max(cap, 1) if self.need_w else 1)
        self.ds = np.zeros(max(cap, 1) if self.need_shift else 1)
        shape = (max(cap, 1), 3) if self.corrects else (1, 3)
        self.dwi = np.zeros(shape)
        self.dwj = np.zeros(shape)

    def fill(self, *, x, nlocal, nall, start, nbr, start2, nbr2, coord, token):
        """Fill from the half list (start, nbr) and its complement (start2, nbr2) at positions ``x``
        (rows [0, nall) read), and count each owned row's neighbours within h into ``coord`` (rows
        [0, nall), int32; fix rheo's coordination; ghost rows get partial counts nothing reads).
        ``token`` identifies the positions (kept in :attr:`token`)."""
        cap = len(nbr) + len(nbr2)
        if self.start.shape[0] < nlocal + 1 or self.j.shape[0] < cap:
            # room for some growth, so that the table is not reallocated at every neighbour build
            self._alloc(max(int(1.2 * nlocal), self.start.shape[0] - 1), max(int(1.2 * cap), self.j.shape[0]))
        run = _fill_for(self.kernel_id, self.need_w, self.need_shift)
        n, planar = run(x, nlocal, nall, start, nbr, start2, nbr2, self.h, self.pre_w, self.pre_wp, coord,
                        self.start, self.mid, self.j, self.r, self.w, self.wp, self.wpr, self.ds)
        self.n = int(n)
        self.planar = self.dim == 2 and bool(planar)
        self.nlocal = nlocal
        self.nall = nall
        self.token = token

    def correct(self, *, x, corrections):
        """The corrected gradients of every pair (RK kernels; nothing to do for the others), from the
        kernel corrections of this step (:class:`pshell.kernels.sph.rk.KernelCorrections`, ghost rows
        current)."""
        if not self.corrects:
            return
        self.require_w("PairTable.correct")      # the RK1/RK2 gradients are W times a polynomial
        c = corrections
        _correct_for(self.kernel_id, self.dim)(x, self.nlocal, self.start, self.j, self.w, self.wpr, self.h, c.cmat,
                                               c.c0, c.corrected, self.dwi, self.dwj)

    def require_w(self, what):
        """Stop a pass that reads W on a table filled without it (a programming error, not a deck's)."""
        if not self.need_w:
            raise ValueError(f"{what}: the pair table has no W (PairTable(..., need_w=True))")

    def require_shift(self, what):
        """Stop a pass that reads the shift factor on a table filled without it (a programming error)."""
        if not self.need_shift:
            raise ValueError(f"{what}: the pair table has no shift factor (PairTable(..., need_shift=True))")

    def arrays(self):
        """(start, mid, j, r, w, wp, wpr, dwi, dwj): the tuple the pair passes take."""
        return (self.start, self.mid, self.j, self.r, self.w, self.wp, self.wpr, self.dwi, self.dwj)


def from_lists(*, kernel_id, x, nlocal, start, nbr, start2, nbr2, h, dim, corrections=None, need_w=True,
               need_shift=True):
    """A filled (and, with ``corrections``, corrected) table of rows [0, nlocal) of ``x`` (for tests and
    tools; the solver keeps one table per fix and refills it)."""
    table = PairTable(kernel_id, h, dim, need_w, need_shift)
    table.fill(x=x, nlocal=nlocal, nall=x.shape[0], start=start, nbr=nbr, start2=start2, nbr2=nbr2,
               coord=np.zeros(x.shape[0], dtype=np.int32), token=None)
    if corrections is not None:
        table.correct(x=x, corrections=corrections)
    return table
