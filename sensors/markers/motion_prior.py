"""The motion prior of marker tracking: where each reference marker is expected in the
current frame (a consensus shift or affine fit of the frame's roll, torsion and stretch),
so that the sampling is spent on the residual, not on the bulk motion."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from trrg_bt.sensors.markers.points import as_points, small_median

if TYPE_CHECKING:
    from trrg_bt.sensors.markers.tracking import ReferenceMarkers

_PRIOR_SUBSET = 64  # reference markers the motion prior is fitted to
_SHIFT_EXPLAINS = 0.9  # of the prior pairs: the shift is taken without trying triples
_PRIOR_ROUNDS = 3  # rounds of matching the subset again around the affine fit, at most
# Triples of prior pairs for the consensus fit (indices taken modulo the number of pairs).
_TRIPLES = np.random.default_rng(20240917).integers(0, 1 << 20, (24, 3))


def motion_prior(ref: ReferenceMarkers, ref_c, cur, cur_c, tree, prior) -> np.ndarray:
    """Where each reference marker is expected now (complex).

    A spread subset of the markers is matched to the nearest current marker within half a
    spacing. Near half a pitch part of these pairs are one grid step off, so the fits are
    chosen by consensus: "translation" is the shift most pairs agree with (to half a
    spacing); "affine" is the best of that shift and affine maps through random triples of
    pairs (the one most pairs agree with, to a tenth of a spacing), refitted to the pairs it
    explains; while it explains less than 80 % of its pairs the subset is matched again
    around it and refitted (3 times at most). Either prior is then moved by a grid step if
    that makes it smaller."""
    gate = 0.5 * ref.spacing_px
    inlier_px = 0.25 * ref.spacing_px
    subset = np.arange(0, len(ref), max(1, len(ref) // _PRIOR_SUBSET))
    _, nearest = tree.query(ref.xy[subset], k=1, distance_upper_bound=gate)
    found = nearest < len(cur)
    if not found.any():
        return ref_c
    source, target = ref.xy[subset[found]], cur_c[nearest[found]]
    moved = target - ref_c[subset[found]]
    support = (np.abs(moved[:, None] - moved[None, :]) < gate).sum(axis=1)
    agree = np.abs(moved - moved[np.argmax(support)]) < gate
    shift = complex(small_median(moved.real[agree]), small_median(moved.imag[agree]))
    if prior != "affine":
        return _nearest_lattice_alternative(ref, ref_c, ref_c + shift)
    inlier = _consensus_affine(source, target, moved, shift, 0.1 * ref.spacing_px, ref.spacing_px)
    fit = _robust_affine(source, target, inlier, ref.spacing_px)
    for _ in range(_PRIOR_ROUNDS):
        if fit is None:
            break
        predicted = _apply_affine(fit, ref.xy[subset])
        if np.mean(np.abs(predicted[found] - cur_c[nearest[found]]) < inlier_px) >= 0.8:
            break
        _, nearest = tree.query(as_points(predicted), k=1, distance_upper_bound=gate)
        found = nearest < len(cur)
        target = cur_c[nearest[found]]
        inlier = np.abs(target - predicted[found]) < inlier_px
        fit = _robust_affine(ref.xy[subset[found]], target, inlier, ref.spacing_px)
    predicted = ref_c + shift if fit is None else _apply_affine(fit, ref.xy)
    return _nearest_lattice_alternative(ref, ref_c, predicted)


def _consensus_affine(source, target, moved, shift, inlier_px, spacing_px) -> np.ndarray:
    """The pairs explained (to `inlier_px`) by whichever explains most: the shift, or an
    affine map through one of `_PRIOR_TRIPLES` fixed pseudo-random triples of pairs. The
    triples are not tried where the shift alone explains nine pairs in ten."""
    best = np.abs(moved - shift) < inlier_px
    m = len(source)
    if m < 6 or np.count_nonzero(best) >= _SHIFT_EXPLAINS * m:  # the refit does the rest
        return best
    triple = _TRIPLES[:, :3] % m
    design = np.stack([np.ones((len(triple), 3)), source[triple, 0], source[triple, 1]], axis=2)
    spread = np.abs(np.linalg.det(design)) > spacing_px**2  # triangles of a pitch or more
    if not spread.any():
        return best
    coef = np.linalg.solve(design[spread], target[triple[spread]][..., None])[..., 0]
    fitted = coef[:, :1] + coef[:, 1:2] * source[:, 0] + coef[:, 2:] * source[:, 1]
    explained = np.abs(fitted - target) < inlier_px
    count = explained.sum(axis=1)
    return explained[np.argmax(count)] if count.max() > best.sum() else best


def _nearest_lattice_alternative(ref: ReferenceMarkers, ref_c, predicted) -> np.ndarray:
    """Near half a pitch, a motion and the same motion plus one grid step fit the markers
    equally well (all but those at the edges). Keep the smaller, as p_ij does. The grid
    steps: the median neighbour offset (both signs, about a spacing long) in each 45 deg
    sector that holds at least a tenth of them."""
    mean = complex(np.mean(predicted - ref_c))
    if abs(mean) < 0.4 * ref.spacing_px or len(ref.edges) == 0:
        return predicted
    steps = _grid_steps(ref, ref_c)
    if not steps:
        return predicted
    step = min(steps, key=lambda candidate: abs(mean + candidate))
    return predicted + step if abs(mean + step) < abs(mean) else predicted


def _grid_steps(ref: ReferenceMarkers, ref_c) -> list[complex]:
    """The grid steps of `_nearest_lattice_alternative`, kept in `ref.grid_steps`."""
    if ref.grid_steps:
        return ref.grid_steps[0]
    offset = ref_c[ref.edges[:, 1]] - ref_c[ref.edges[:, 0]]
    offset = np.concatenate([offset, -offset])
    offset = offset[np.abs(np.abs(offset) - ref.spacing_px) < 0.15 * ref.spacing_px]
    sector = np.floor(np.angle(offset) / (np.pi / 4) + 0.5).astype(np.int64) % 8
    count = np.bincount(sector, minlength=8)
    steps = [
        complex(small_median(offset.real[sector == k]), small_median(offset.imag[sector == k]))
        for k in np.flatnonzero(count >= 0.1 * len(offset))
    ]
    ref.grid_steps.append(steps)
    return steps


def _robust_affine(source, target_c, inlier, spacing_px):
    """Affine map source (m, 2) -> target (complex), fitted to the `inlier` pairs, then
    once more with Cauchy weights (1.5 px) on all. Returns (centre, target centre, the
    2 complex coefficients) or None if the pairs do not fix it (too few, too clustered)."""
    weight = np.where(inlier, 1.0, 1e-3)
    for refit in (False, True):
        total = weight.sum()
        if np.count_nonzero(weight > 0.5) < 6:
            return None
        centre = weight @ source / total
        aim = weight @ target_c / total
        x, y = (source - centre).T
        t = target_c - aim
        sxx, syy, sxy = weight @ (x * x), weight @ (y * y), weight @ (x * y)
        det = sxx * syy - sxy * sxy
        if not det > (spacing_px**2 / 4 * total) ** 2:
            return None
        bx, by = weight @ (x * t), weight @ (y * t)
        coef = ((syy * bx - sxy * by) / det, (sxx * by - sxy * bx) / det)
        if refit:
            break
        residual = aim + x * coef[0] + y * coef[1] - target_c
        weight = 1.0 / (1.0 + (residual.real**2 + residual.imag**2) / 2.25)
    return centre, aim, coef


def _apply_affine(fit, xy) -> np.ndarray:
    centre, aim, coef = fit
    return aim + (xy[:, 0] - centre[0]) * coef[0] + (xy[:, 1] - centre[1]) * coef[1]
