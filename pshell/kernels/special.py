"""Special-bond (1-2) weights of neighbour-list entries, as LAMMPS's special bits (RHEO_SPEC P14).

LAMMPS marks a neighbour entry (i, j) as 1-2 when tag j is in i's special list (every copy of j);
a pair style reads ``factor_lj = special_lj[1]`` for it.  pshell's 1-2 pairs are the live bonds
(type > 0) of the bond types that enter special lists (every type but rheo/shell's: oxidation
shells never do).  :class:`SpecialWeights` keeps one float64 weight per entry of the half list and of
its owned-ghost complement, built at every list build by :func:`entry_weights` (a look-up among the
sorted bonded ``(tag, tag)`` keys of the entry's lower tag), and returns a broken bond's entries to
weight 1 as LAMMPS's ``fix update/special/bonds`` does: at the next force call after the break (its
``pre_force``), the pair force of the breaking call itself still having weight 0.

Key of a pair: ``min(tag) * base + max(tag)`` with ``base = maxtag + 1`` (int64; tags are below
3e9, so keys fit).  All arrays are rank-local.
"""

import numpy as np

from .jit import kernel, uidx

_CSR = "int64[::1], int32[::1]"


@kernel("void(int64[::1], int64, int64[::1])")
def _key_offsets(keys, base, first):
    for n in range(keys.shape[0]):
        first[uidx(keys[n] // base + 1)] += 1
    for t in range(1, first.shape[0]):
        first[t] += first[t - 1]


def key_offsets(keys, base):
    """(base + 1,) int64: ``first[t]`` is the index in the sorted ``keys`` of the first key whose lower
    tag is t or more, so the keys of the pairs whose lower tag is t are ``keys[first[t]:first[t + 1]]``
    (rank-local; O(keys + base))."""
    first = np.zeros(int(base) + 1, dtype=np.int64)
    _key_offsets(keys, int(base), first)
    return first


@kernel("void(int64[::1], int64, " + _CSR + ", int64, int64[::1], int64[::1], int64, float64, float64[::1])")
def entry_weights(tag, nlocal, start, nbr, npair, keys, first, base, w12, out):
    """out[k] = w12 if entry k of the CSR list (start, nbr) of rows [0, nlocal) joins a bonded pair
    (its key is in the sorted ``keys``), else 1.0; ``npair`` = start[nlocal] entries.  ``first`` from
    :func:`key_offsets`: an entry looks only at the keys of its lower tag (a few: its bonds), in
    ascending order, instead of searching all of them."""
    for i in range(nlocal):
        ti = tag[i]
        for kk in range(start[i], start[i + 1]):
            uk = uidx(kk)
            tj = tag[uidx(nbr[uk])]
            a = min(ti, tj)
            key = a * base + max(ti, tj)
            w = 1.0
            for q in range(first[uidx(a)], first[uidx(a + 1)]):
                kq = keys[uidx(q)]
                if kq >= key:
                    if kq == key:
                        w = w12
                    break
            out[uk] = w


@kernel("void(int64[::1], int64[::1], int64, " + _CSR + ", float64[::1], int64[::1], int64[::1], int64)")
def release_pairs(tag, tagmap, nlocal, start, nbr, w, t1, t2, npairs):
    """Set to 1.0 the weights ``w`` of the entries of list (start, nbr) between an owned row of tag
    t1[m] and any copy of tag t2[m], and between an owned row of t2[m] and any copy of t1[m] (LAMMPS's
    pre_force of fix update/special/bonds for broken bonds)."""
    for m in range(npairs):
        for side in range(2):
            a = t1[m] if side == 0 else t2[m]
            b = t2[m] if side == 0 else t1[m]
            if a >= tagmap.shape[0]:
                continue
            i = tagmap[a]               # owned rows come first, so an owned copy is the head of the chain
            if i < 0 or i >= nlocal:
                continue
            for kk in range(start[i], start[i + 1]):
                if tag[nbr[kk]] == b:
                    w[kk] = 1.0


class SpecialWeights:
    """Per-entry 1-2 weights of the scene's two lists (rank-local arrays; :meth:`build` and
    :meth:`sync` are collective on more than one rank).

    ``special_type[t]`` is True for the bond types that enter special lists; ``w12`` the 1-2 lj weight
    (``special_bonds lj`` first value).  ``half`` and ``complement`` hold the weights of the entries of
    :meth:`Simulation.neighbor_pairs` and :meth:`Simulation.ghost_pairs`; valid after :meth:`build`.
    """

    def __init__(self, special_type, w12):
        self.special_type = np.asarray(special_type, dtype=bool)
        self.w12 = float(w12)
        self.half = np.ones(0)
        self.complement = np.ones(0)
        self.valid = False
        self._broken = []           # (tag1, tag2) arrays of bonds broken since the last sync

    def bonded_keys(self, sim):
        """Sorted int64 keys of the live special-type bonds any of whose copies this rank's lists can
        hold: the local table's, plus (on more than one rank) those other ranks hold whose tag2 end is
        a ghost there, i.e. whose pair crosses a rank boundary (collective)."""
        b, p = sim.bonds, sim.particles
        n = b.n
        bt = b.btype[:n]
        live = (bt > 0) & self.special_type[np.maximum(bt, 0)]
        base = np.int64(sim.maxtag + 1)
        t1, t2 = b.tag1[:n][live], b.tag2[:n][live]
        keys = np.minimum(t1, t2) * base + np.maximum(t1, t2)
        if sim.par.size > 1:
            cross = b.i2[:n][live] >= p.nlocal
            keys = np.concatenate((keys, sim.par.allgather_rows(keys[cross])))
        # sorted and deduplicated; not np.unique, which took 76 ms for the 60,000 keys of the BPM impact
        # example (numpy 2.4, at every rebuild) against 6 ms for this sort and mask
        keys = np.sort(keys)
        if len(keys) > 1:
            keys = keys[np.concatenate(([True], keys[1:] != keys[:-1]))]
        return keys, base

    def build(self, sim):
        """Weights of every entry of the lists just built (collective on more than one rank)."""
        p = sim.particles
        keys, base = self.bonded_keys(sim)
        start, nbr = sim.neighbor_pairs()
        start2, nbr2 = sim.ghost_pairs()
        n1, n2 = int(start[p.nlocal]), int(start2[p.nlocal])
        if len(self.half) < n1:
            self.half = np.ones(len(nbr))
        if len(self.complement) < n2:
            self.complement = np.ones(len(nbr2))
        first = key_offsets(keys, base)
        entry_weights(p.tag, p.nlocal, start, nbr, n1, keys, first, int(base), self.w12, self.half)
        entry_weights(p.tag, p.nlocal, start2, nbr2, n2, keys, first, int(base), self.w12, self.complement)
        self._broken = []
        self.valid = True

    def broke(self, tag1, tag2):
        """Record bonds that broke in this force call (rank-local tag arrays); their weights return
        to 1 at the next :meth:`sync`, i.e. from the next force call on."""
        if len(tag1) and self.special_type.any():
            self._broken.append((np.array(tag1, dtype=np.int64), np.array(tag2, dtype=np.int64)))

    def has_breaks(self):
        """Whether bonds broke on this rank since the last :meth:`sync` (rank-local)."""
        return len(self._broken) > 0

    def sync(self, sim):
        """Before a force call: build the weights if the lists are new to this object, else release
        the pairs of the bonds broken since the last call on any rank (collective on more than one
        rank: whether any rank has breaks rides the step's neighbour check,
        :meth:`pshell.simulation.Simulation.take_special_breaks`, else one reduction; a gather only
        when some rank has breaks)."""
        anywhere = sim.take_special_breaks()
        if not self.valid:
            self.build(sim)
            return
        local = self._broken
        self._broken = []
        if sim.par.size > 1:
            if anywhere is None:
                anywhere = sim.par.any(len(local) > 0)
            if not anywhere:
                return
            rows = np.concatenate([np.stack(pr, axis=1) for pr in local]) if local else np.zeros((0, 2), np.int64)
            flat = sim.par.allgather_rows(rows.reshape(-1))
            pairs = [(flat[0::2].copy(), flat[1::2].copy())]
        else:
            pairs = local
        p = sim.particles
        start, nbr = sim.neighbor_pairs()
        start2, nbr2 = sim.ghost_pairs()
        for t1, t2 in pairs:
            release_pairs(p.tag, sim.tagmap, p.nlocal, start, nbr, self.half, t1, t2, len(t1))
            release_pairs(p.tag, sim.tagmap, p.nlocal, start2, nbr2, self.complement, t1, t2, len(t1))


def special_bond_types(sim):
    """Boolean (nbondtypes + 1,) mask of the bond types whose bonds enter special lists: every type but
    those computed by rheo/shell (RHEO_SPEC P14); all False without a bond style."""
    mask = np.zeros(sim.nbondtypes + 1, dtype=bool)
    bond = sim.bond_style
    if bond is None:
        return mask
    subs = bond.styles if bond.style == "hybrid" else [bond]
    mask[1:] = True
    for s in subs:
        if s.style == "rheo/shell":
            mask[s.owns.astype(bool)] = False
    mask[0] = False
    return mask
