"""The sampler of Random Optimization (see `tracking`): one-to-one assignments drawn from
each marker's match probabilities, stored as the most probable assignment plus the draws
that differ from it, and the least-loss one kept."""

from __future__ import annotations

import threading
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from trrg_bt.sensors.markers.tracking import ReferenceMarkers

_DENSE_DRAW_ABOVE = 0.1  # markers this likely to differ from the mode are drawn densely
_MAX_CONFLICT_ROUNDS = 32
_NOBODY = np.iinfo(np.int64).max  # "no marker yet" in the first-claimant table


@dataclass(frozen=True)
class MatchingProblem:
    """One frame's matching problem. Slots: the candidates, then "no match" (last)."""

    ref: ReferenceMarkers
    ref_c: np.ndarray  # (s,) complex reference positions
    cur_c: np.ndarray  # (k,) complex current positions
    cand_ext: np.ndarray  # (s, C + 1) current index per slot, k for none / "no match"
    probability: np.ndarray  # (s, C + 1) normalised p_ij
    prior_c: np.ndarray  # (s,) complex displacement the sampling is centred on
    k_mismatch: float


@dataclass(frozen=True)
class _Mode:
    """The most probable conflict-free assignment, which every sample is stored against."""

    slot: np.ndarray  # (s,) chosen slot
    matched: np.ndarray  # (s,) bool
    owner: np.ndarray  # (k + 1,) reference marker holding each current marker, -1 if none
    disp: np.ndarray  # (s,) complex d_i, filled
    edge: np.ndarray  # (E + 1,) |d_i - d_n| per neighbour pair, then 0
    slot_disp: np.ndarray  # (s * (C + 1),) complex u_j - u'_i per slot, NaN for "no match"


def fill_unmatched(
    disp: np.ndarray, matched: np.ndarray, neighbours: np.ndarray, prior_c
) -> np.ndarray:
    """The paper's d_i of unmatched markers: the mean d of their matched neighbours (the
    prior where there is none). `disp` (complex) is read for matched markers only."""
    out = disp.copy()
    todo = np.flatnonzero(~matched)
    if len(todo):
        nb = neighbours[todo]
        ok = matched[nb]  # the padding is the marker itself: unmatched, so left out
        n_ok = ok.sum(axis=1)
        total = np.where(ok, disp[nb], 0).sum(axis=1)
        out[todo] = np.where(n_ok > 0, total / np.maximum(n_ok, 1), prior_c[todo])
    return out


def random_optimization(p: MatchingProblem, n_samples: int, rng) -> np.ndarray:
    """Draw `n_samples` one-to-one assignments; return the least-loss one as a match array."""
    n_ref, width = p.probability.shape
    n_cur = len(p.cur_c)
    row_base = np.arange(n_ref) * width
    cand_flat = p.cand_ext.ravel()
    slot_disp = np.append(p.cur_c, np.nan)[cand_flat] - np.repeat(p.ref_c, width)

    slot = _mode_slots(p.probability, cand_flat, row_base, n_cur)
    j = cand_flat[row_base + slot]
    matched = j < n_cur
    owner = np.full(n_cur + 1, -1)
    owner[j[matched]] = np.flatnonzero(matched)
    disp = fill_unmatched(slot_disp[row_base + slot], matched, p.ref.neighbours, p.prior_c)
    edge = np.zeros(len(p.ref.edges) + 1)  # the last, 0, for the padding of `incident`
    edge[:-1] = np.abs(disp[p.ref.edges[:, 0]] - disp[p.ref.edges[:, 1]])
    mode = _Mode(slot, matched, owner, disp, edge, slot_disp)

    try:
        draws = _draw_deviations(p.probability, slot, row_base, n_samples, rng)
        # Each sample's random order: a random ranking of the markers, rotated per sample.
        order = _Order(rng.permutation(n_ref), rng.integers(0, n_ref, n_samples))
        _one_to_one(p, mode, draws, order, rng)
        best = int(np.argmin(_loss_change(p, mode, draws)))
        draws.release()
    except BaseException:
        _SCRATCH.discard()
        raise
    chosen = draws.sample == best
    slot = slot.copy()
    slot[draws.marker[chosen]] = draws.slot[chosen]
    match = cand_flat[row_base + slot]
    return np.where(match < n_cur, match, -1)


def _mode_slots(probability, cand_flat, row_base, n_cur) -> np.ndarray:
    """Each marker's most probable slot; where several want one current marker the most
    probable keeps it and the others take their next best."""
    weight = probability
    while True:
        slot = np.argmax(weight, axis=1)
        j = cand_flat[row_base + slot]
        count = np.bincount(j, minlength=n_cur + 1)
        if count[:n_cur].max(initial=0) <= 1:
            return slot
        if weight is probability:
            weight = probability.copy()
        shared = np.flatnonzero((count[j] > 1) & (j < n_cur))
        order = np.lexsort((shared, -weight.ravel()[row_base[shared] + slot[shared]], j[shared]))
        grouped = j[shared][order]
        losers = shared[order][1:][grouped[1:] == grouped[:-1]]
        weight.ravel()[row_base[losers] + slot[losers]] = 0.0


class _ScratchTables(threading.local):
    """Lookup tables of samples x markers, kept between calls (one set per thread) and
    handed out filled with their fill value: allocating ~1 MB afresh each call costs more
    in page faults than the sampling does. Whoever writes entries restores them."""

    def __init__(self) -> None:
        self.tables: dict[str, np.ndarray] = {}

    def table(self, name: str, size: int, dtype, fill) -> np.ndarray:
        table = self.tables.get(name)
        if table is None or len(table) < size:
            table = np.full(size, fill, dtype=dtype)
            self.tables[name] = table
        return table

    def discard(self) -> None:
        """Forget every table (after a call stopped half-way and left entries behind)."""
        self.tables.clear()


_SCRATCH = _ScratchTables()


class _Draws:
    """The draws that differ from the mode: entry k says that in sample `sample[k]`,
    marker `marker[k]` took slot `slot[k]`. `at[sample * s + marker]` is the entry's
    index, -1 where the sample keeps the mode's choice (a scratch table: `release` it)."""

    def __init__(self, sample, marker, slot, at, n_ref, n_samples):
        self.sample, self.marker, self.slot, self.at, self.n_ref = sample, marker, slot, at, n_ref
        self.n_samples = n_samples

    def release(self) -> None:
        """The scratch table back to all -1."""
        self.at[self.sample * self.n_ref + self.marker] = -1

    def add(self, sample, marker, slot) -> np.ndarray:
        """New entries (for pairs that have none); returns their indices."""
        index = np.arange(len(self.sample), len(self.sample) + len(sample))
        self.sample = np.concatenate([self.sample, sample])
        self.marker = np.concatenate([self.marker, marker])
        self.slot = np.concatenate([self.slot, np.full(len(sample), slot, self.slot.dtype)])
        self.at[sample * self.n_ref + marker] = index
        return index

    def keep(self, mask) -> None:
        self.at[self.sample[~mask] * self.n_ref + self.marker[~mask]] = -1
        self.sample, self.marker, self.slot = self.sample[mask], self.marker[mask], self.slot[mask]
        self.at[self.sample * self.n_ref + self.marker] = np.arange(len(self.sample))


def _draw_deviations(probability, mode_slot, row_base, n_samples, rng) -> _Draws:
    """The draws that differ from the mode: per marker, how many samples differ
    (binomial), which (uniform) and what they took (the other slots' probabilities), the
    law of independent draws per sample."""
    n_ref, width = probability.shape
    differ = np.maximum(1.0 - probability.ravel()[row_base + mode_slot], 0.0)
    keys = []
    dense = np.flatnonzero(differ > _DENSE_DRAW_ABOVE)
    if len(dense):
        hit_row, hit_sample = np.nonzero(rng.random((len(dense), n_samples)) < differ[dense, None])
        keys.append(hit_sample * n_ref + dense[hit_row])
        differ[dense] = 0.0
    count = rng.binomial(n_samples, differ)
    # A marker's few differing samples are drawn with replacement and a repeat (chance
    # ~count^2 / 2 n_samples) merged: a negligible loss of draws.
    keys.append(
        rng.integers(0, n_samples, int(count.sum())) * n_ref + np.repeat(np.arange(n_ref), count)
    )
    keys = np.concatenate(keys)
    at = _SCRATCH.table("entry", n_samples * n_ref, np.int64, -1)
    index = np.arange(len(keys))
    at[keys] = index
    keys = keys[at[keys] == index]  # one of each repeat survives
    at[keys] = index[: len(keys)]
    sample, marker = np.divmod(keys, n_ref)
    weight = np.take(probability, marker, axis=0)
    weight.ravel()[np.arange(len(marker)) * width + mode_slot[marker]] = 0.0
    return _Draws(sample, marker, _draw_slots(weight, rng), at, n_ref, n_samples)


def _draw_slots(weight, rng) -> np.ndarray:
    """One categorical draw per row of (unnormalised) slot weights."""
    cum = np.cumsum(weight, axis=1)
    u = rng.random(len(weight)) * cum[:, -1]
    return np.count_nonzero(u[:, None] >= cum[:, :-1], axis=1).astype(np.int64)


def _unique(keys: np.ndarray) -> np.ndarray:
    """Sorted distinct keys (np.unique without its overhead on small int arrays)."""
    keys = np.sort(keys)
    if len(keys) > 1:
        keys = keys[np.r_[True, keys[1:] != keys[:-1]]]
    return keys


@dataclass(frozen=True)
class _Order:
    """Marker r's place in sample k's order: rank[(r + offset[k]) % s]."""

    rank: np.ndarray
    offset: np.ndarray

    def place(self, sample: np.ndarray, marker: np.ndarray) -> np.ndarray:
        return self.rank[(marker + self.offset[sample]) % len(self.rank)]


def _one_to_one(p: MatchingProblem, mode: _Mode, draws: _Draws, order: _Order, rng) -> None:
    """Make every sample one-to-one: where markers of a sample claim the same current
    marker (a differing draw against the mode's holder, or two differing draws), the one
    earlier in the sample's random order keeps it and the others draw again from their
    candidates still free in that sample."""
    n_ref, width = p.probability.shape
    n_cur = len(p.cur_c)
    per_sample = n_cur + 1
    cand_flat = p.cand_ext.ravel()
    ej = cand_flat[draws.marker * width + draws.slot]
    claim = np.flatnonzero(ej < n_cur)
    cs, ci, cj = draws.sample[claim], draws.marker[claim], ej[claim]
    owner = mode.owner[cj]
    # The mode's holder still holds the marker unless it differs in that sample.
    held = np.flatnonzero((owner >= 0) & (draws.at[cs * n_ref + np.maximum(owner, 0)] < 0))
    t_s = np.concatenate([cs, cs[held]])
    t_r = np.concatenate([ci, owner[held]])
    t_key = t_s * per_sample + np.concatenate([cj, cj[held]])
    place = order.place(t_s, t_r)
    first = _SCRATCH.table("first", len(order.offset) * per_sample, np.int64, _NOBODY)
    np.minimum.at(first, t_key, place)
    lost = np.flatnonzero(first[t_key] != place)
    first[t_key] = _NOBODY
    if len(lost) == 0:
        return
    # Losing holders become differing draws ("no match" until drawn again), once each.
    holder = _unique((t_s * n_ref + t_r)[lost[lost >= len(claim)]])
    added = draws.add(*np.divmod(holder, n_ref), width - 1)
    redo = np.concatenate([claim[lost[lost < len(claim)]], added])
    for _ in range(_MAX_CONFLICT_ROUNDS):
        _redraw(p, mode, draws, redo, rng)
        # Draws from what was free can only clash with each other.
        rj = cand_flat[draws.marker[redo] * width + draws.slot[redo]]
        redo, rj = redo[rj < n_cur], rj[rj < n_cur]
        key = draws.sample[redo] * per_sample + rj
        place = order.place(draws.sample[redo], draws.marker[redo])
        np.minimum.at(first, key, place)
        redo = redo[first[key] != place]
        first[key] = _NOBODY
        if len(redo) == 0:
            break
    else:  # out of rounds: the last losers go unmatched, which always fits
        draws.slot[redo] = width - 1
    draws.keep(draws.slot != mode.slot[draws.marker])


def _redraw(p: MatchingProblem, mode: _Mode, draws: _Draws, redo, rng) -> None:
    """The entries `redo` drawn again among the candidates free in their sample: not
    claimed by another entry, nor held by a mode holder that has no entry there."""
    n_ref, width = p.probability.shape
    n_cur = len(p.cur_c)
    per_sample = n_cur + 1
    ej = p.cand_ext.ravel()[draws.marker * width + draws.slot]
    ej[redo] = n_cur
    claimed = draws.sample * per_sample + ej
    taken = _SCRATCH.table("taken", draws.n_samples * per_sample, bool, False)
    taken[claimed] = True
    ls, lr = draws.sample[redo], draws.marker[redo]
    cand = p.cand_ext[lr, :-1]
    owner = mode.owner[cand]
    has_entry = draws.at[ls[:, None] * n_ref + np.maximum(owner, 0)] >= 0
    held = (owner >= 0) & (owner != lr[:, None]) & ~has_entry
    held |= taken[ls[:, None] * per_sample + cand] | (cand == n_cur)  # padding: never free
    taken[claimed] = False
    weight = np.take(p.probability, lr, axis=0)
    weight[:, :-1] *= ~held
    draws.slot[redo] = _draw_slots(weight, rng)


def _loss_change(p: MatchingProblem, mode: _Mode, draws: _Draws) -> np.ndarray:
    """Each sample's loss minus the mode's, from the edges its differing draws touch."""
    n_ref, width = p.probability.shape
    n_samples = draws.n_samples
    ref = p.ref
    es, ei = draws.sample, draws.marker
    flat = ei * width + draws.slot
    e_matched = p.cand_ext.ravel()[flat] < len(p.cur_c)
    # Markers whose d changes: the differing ones (entries), then the neighbours of theirs
    # that the mode leaves unmatched (their d is filled from their neighbours).
    at = draws.at
    nb = ref.neighbours[ei]
    extra = (es[:, None] * n_ref + nb)[~mode.matched[nb] & (nb != ei[:, None])]
    if len(extra):
        extra = _unique(extra[at[extra] < 0])
    extra_s, extra_r = np.divmod(extra, n_ref)
    d_s = np.concatenate([es, extra_s])
    d_r = np.concatenate([ei, extra_r])
    d_matched = np.concatenate([e_matched, np.zeros(len(extra), dtype=bool)])
    d_disp = np.concatenate([mode.slot_disp[flat], mode.disp[extra_r]])
    at[extra] = np.arange(len(es), len(d_s))
    d_nb = ref.neighbours[d_r]
    n_at = at[d_s[:, None] * n_ref + d_nb]
    at[extra] = -1
    in_n = n_at >= 0
    todo = np.flatnonzero(~d_matched)
    if len(todo):  # fill the unmatched from their neighbours as matched in that sample
        nbu, in_u, u_at = d_nb[todo], in_n[todo], n_at[todo]
        ok = np.where(in_u, d_matched[u_at], mode.matched[nbu])
        ok &= nbu != d_r[todo, None]
        value = np.where(ok, np.where(in_u, d_disp[u_at], mode.disp[nbu]), 0)
        n_ok = ok.sum(axis=1)
        d_disp[todo] = np.where(
            n_ok > 0, value.sum(axis=1) / np.maximum(n_ok, 1), p.prior_c[d_r[todo]]
        )
    unmatched_change = mode.matched[ei].astype(float) - e_matched
    change = p.k_mismatch * np.bincount(es, unmatched_change, n_samples)
    if len(ref.edges):
        # Edges from each changed marker; an edge between two changed ones is seen from
        # both ends, so each end counts half. (The padding, the marker itself, adds 0.)
        other = np.where(in_n, d_disp[n_at], mode.disp[d_nb])
        term = np.abs(d_disp[:, None] - other) - mode.edge[ref.incident[d_r]]
        term *= 1.0 - 0.5 * in_n
        change += 2.0 * np.bincount(d_s, term.sum(axis=1), n_samples)
    return change
