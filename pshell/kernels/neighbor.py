"""Cell-list neighbour search: a half list over owned particles, each pair stored exactly once
across all ranks.

Pair ownership rule (decomposition independent): a pair of two owned particles is stored once (row
``i < j``, owned rows being sorted by tag); a pair of an owned particle ``i`` and a ghost ``j`` is
stored on this rank only if ``tag[i] < tag[j]`` (the rank owning the lower tag keeps it), or, for a
particle and its own periodic image, if the image lies lexicographically above.  Contributions to
ghosts are folded back by reverse communication.
"""

import numpy as np

from .jit import kernel, uidx


@kernel("int64(float64[:, ::1], int64[::1], int64, int64, float64, int64, float64[::1], float64[::1], "
        "int64[::1], int64[::1], int32[::1], int64[::1], int32[::1], int64[::1])")
def build_half_list(x, tag, nlocal, nall, cut, dimension, lo, hi, nbin_max, start, nbr, start2, nbr2, n2):
    """Fill CSR ``start`` (nlocal+1) / ``nbr`` with pairs closer than ``cut`` (length), and CSR
    ``start2`` / ``nbr2`` with the owned-ghost pairs the ownership rule leaves to the other rank
    (the ghost has the lower tag): with both, a per-particle count or minimum over all neighbours of
    an owned particle needs no reverse communication.

    Bins of width >= ``cut`` cover [lo, hi] (the extent of all rows, owned and ghost).  Returns the
    number of pairs of the first list and writes that of the second to ``n2[0]``; if either exceeds
    its array, only the starts are meaningful and the caller retries with larger arrays.
    """
    cap2 = nbr2.shape[0]
    npair2 = 0
    cutsq = cut * cut
    nb = np.ones(3, dtype=np.int64)
    width = np.ones(3)
    for d in range(dimension):
        ext = hi[d] - lo[d]
        n = int(ext / cut) if cut > 0.0 else 1
        if n < 1:
            n = 1
        if n > nbin_max[d]:
            n = nbin_max[d]
        nb[d] = n
        width[d] = ext / n if ext > 0.0 else 1.0
    nbins = nb[0] * nb[1] * nb[2]
    binof = np.empty(nall, dtype=np.int64)
    count = np.zeros(nbins + 1, dtype=np.int64)
    for i in range(nall):
        b = 0
        for d in range(dimension - 1, -1, -1):
            c = int((x[i, d] - lo[d]) / width[d])
            if c < 0:
                c = 0
            elif c >= nb[d]:
                c = nb[d] - 1
            b = b * nb[d] + c
        binof[i] = b
        count[b + 1] += 1
    for b in range(nbins):
        count[b + 1] += count[b]
    order = np.empty(nall, dtype=np.int64)
    fill = count[:nbins].copy()
    for i in range(nall):
        b = binof[i]
        order[fill[b]] = i
        fill[b] += 1
    cap = nbr.shape[0]
    npair = 0
    rz = 1 if dimension == 3 else 0
    for i in range(nlocal):
        start[i] = npair
        start2[i] = npair2
        b = binof[i]
        cx = b % nb[0]
        cy = (b // nb[0]) % nb[1]
        cz = b // (nb[0] * nb[1])
        xi0 = x[i, 0]
        xi1 = x[i, 1]
        xi2 = x[i, 2]
        ti = tag[i]
        for dz in range(-rz, rz + 1):
            bz = cz + dz
            if bz < 0 or bz >= nb[2]:
                continue
            for dy in range(-1, 2):
                by = cy + dy
                if by < 0 or by >= nb[1]:
                    continue
                for dx in range(-1, 2):
                    bx = cx + dx
                    if bx < 0 or bx >= nb[0]:
                        continue
                    bb = (bz * nb[1] + by) * nb[0] + bx
                    for k in range(count[bb], count[bb + 1]):
                        j = order[uidx(k)]
                        uj = uidx(j)
                        mine = True
                        if j < nlocal:
                            if j <= i:
                                continue
                        else:
                            tj = tag[uj]
                            if tj < ti:
                                mine = False
                            elif tj == ti:
                                # own periodic image: keep the one lying lexicographically above
                                if x[uj, 0] != xi0:
                                    mine = x[uj, 0] > xi0
                                elif x[uj, 1] != xi1:
                                    mine = x[uj, 1] > xi1
                                else:
                                    mine = x[uj, 2] > xi2
                        d0 = xi0 - x[uj, 0]
                        d1 = xi1 - x[uj, 1]
                        d2 = xi2 - x[uj, 2]
                        if d0 * d0 + d1 * d1 + d2 * d2 < cutsq:
                            if mine:
                                if npair < cap:
                                    nbr[uidx(npair)] = j
                                npair += 1
                            else:
                                if npair2 < cap2:
                                    nbr2[uidx(npair2)] = j
                                npair2 += 1
    start[nlocal] = npair
    start2[nlocal] = npair2
    n2[0] = npair2
    return npair


@kernel("float64(float64[:, ::1], float64[:, ::1], int64)")
def max_displacement_sq(x, xhold, n):
    """Largest squared displacement of rows [0, n) since the last build (length^2); NaN if any
    position is NaN (so one pass per step also detects a blown-up run)."""
    m = 0.0
    for i in range(n):
        d0 = x[i, 0] - xhold[i, 0]
        d1 = x[i, 1] - xhold[i, 1]
        d2 = x[i, 2] - xhold[i, 2]
        r = d0 * d0 + d1 * d1 + d2 * d2
        if r != r:
            return r
        if r > m:
            m = r
    return m


@kernel("void(int64[::1], int64, int64[::1], int64[::1])")
def build_tag_map(tag, nall, tagmap, sametag):
    """``tagmap[t]`` = lowest row holding tag t (owned before ghosts); ``sametag[i]`` chains the
    other rows with the same tag (-1 ends the chain).  ``tagmap`` must be all -1 on entry."""
    for i in range(nall - 1, -1, -1):
        t = tag[i]
        sametag[i] = tagmap[t]
        tagmap[t] = i


@kernel("void(int64[::1], int64, int64[::1])")
def clear_tag_map(tag, nall, tagmap):
    """Reset the entries of ``tagmap`` set by :func:`build_tag_map` for rows [0, nall)."""
    for i in range(nall):
        tagmap[tag[i]] = -1


@kernel("int64(float64[:, ::1], int64[::1], int64[::1], int64[::1], int64, int64[::1], int32[::1], "
        "int64[::1], int64[::1], int64[::1], int64)")
def resolve_bonds(x, tagmap, sametag, tag1, nb, tag2, btype, i1, i2, missing, nlocal):
    """Local rows of each bond: ``i1`` the owned row of tag1, ``i2`` the copy of tag2 nearest to it.

    Bonds whose tag1 is not owned here, or live bonds (type > 0) whose tag2 has no copy, get -1 and
    their index is written to ``missing``; returns how many.  A broken bond (type 0) acts on nothing,
    so its partner may be anywhere: without a copy it gets ``i2 = -1`` and is not missing.
    """
    nmiss = 0
    for b in range(nb):
        a = tagmap[tag1[b]]
        if a < 0 or a >= nlocal:
            i1[b] = -1
            i2[b] = -1
            if nmiss < missing.shape[0]:
                missing[nmiss] = b
            nmiss += 1
            continue
        i1[b] = a
        best = -1
        bestd = 0.0
        j = tagmap[tag2[b]]
        while j >= 0:
            d0 = x[a, 0] - x[j, 0]
            d1 = x[a, 1] - x[j, 1]
            d2 = x[a, 2] - x[j, 2]
            r = d0 * d0 + d1 * d1 + d2 * d2
            if best < 0 or r < bestd:
                best = j
                bestd = r
            j = sametag[j]
        i2[b] = best
        if best < 0 and btype[b] > 0:
            if nmiss < missing.shape[0]:
                missing[nmiss] = b
            nmiss += 1
    return nmiss


@kernel("int64(float64[:, ::1], int64[::1], int64[::1], int32[::1], int64, float64[::1], boolean[::1], "
        "float64[::1])")
def longest_bond(x, i1, i2, btype, nb, prd, periodic, out):
    """The longest live bond (type > 0) of rows [0, nb): returns its row (-1: none) and puts its
    length in out[0] (length; the minimum image where periodic, ``d -= L rint(d / L)`` as
    ``Box.minimum_image``; an unresolved bond counts 0).  The first longest, and the first NaN if any,
    as ``np.argmax`` over the lengths in row order (rank-local)."""
    best = -1
    longest = 0.0
    for n in range(nb):
        if btype[n] <= 0:
            continue
        a = i1[n]
        b = i2[n]
        r = 0.0
        if a >= 0 and b >= 0:
            ua = uidx(a)
            ub = uidx(b)
            rsq = 0.0
            for k in range(3):
                d = x[ua, k] - x[ub, k]
                if periodic[k]:
                    d -= prd[k] * np.rint(d / prd[k])
                rsq += d * d          # from 0.0: the same bits as numpy's row sum of d*d
            r = np.sqrt(rsq)
        if best < 0 or r > longest or (r != r and longest == longest):
            best = n
            longest = r
            if r != r:
                break
    out[0] = longest
    return best
