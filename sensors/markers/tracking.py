"""Each reference-frame marker matched to where it is in the current frame.

While a roller turns, markers leave and enter the image every frame, so matching each
marker to its nearest neighbour breaks down at large motion and at the edges. `track` is
the Random Optimization matcher of the TRRG paper (section "Marker Tracking");
`track_nearest` the nearest-neighbour matcher it is compared with; `reference_markers`
prepares a reference frame that many frames are matched against.

Random Optimization as `track` runs it (s reference markers u'_i, k current markers u_j):

    p_ij   = 1 - sigmoid(|c_i - u_j| - T)       current markers j near c_i
    p_i,-1 = 1 - sigmoid(T)                     "no match"
    d_i    = u_{m_i} - u'_i                     if matched, else the mean d of the
                                                matched markers in N_i
    L      = sum_i sum_{n in N_i} |d_i - d_n| + K_mismatch * #unmatched

N_i: the reference markers within the neighbour radius of u'_i. `samples` one-to-one
assignments are drawn, each marker taking m_i from its normalised p_i. in a random order
(a current marker already taken is out), and the least-L one is returned. Where the paper
leaves a choice open, or this implementation departs from it:

- The centre c_i. The paper centres p_ij on the reference position (c_i = u'_i), fine while
  the motion stays well under T. The default `prior="affine"` centres it on u'_i moved by
  a consensus affine fit of the frame's motion (roll, torsion, stretch), so the sampling is
  spent on the residual (a shear patch, markers at the edges, spurious detections) and not
  on the bulk motion; near half a pitch the smaller of two fits one grid step apart is
  kept, as p_ij would. `prior="none"` is the paper's form.
- The fill. The paper's d_i of an unmatched marker divides the matched neighbours' sum by
  |N_i|; here by the number of matched neighbours (their mean, as its text says).
- The sampling. Nearly every draw repeats the most probable choice, so an assignment is
  kept as the most probable one-to-one assignment (the "mode") plus its differing draws:
  per marker, how many samples differ (binomial), which ones and what they took, the law
  of independent draws. One-to-one is enforced in rounds: where markers of a sample claim
  the same current marker (or the one the mode gives to another), the one earlier in that
  sample's order keeps it and the others draw again among what is still free. A sample's
  order is one random ranking of the markers, rotated by a random offset per sample. Each
  assignment's L is the mode's plus the change on the neighbour pairs its draws touch, so
  the cost grows with the number of uncertain markers, not with samples x markers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree
from scipy.special import expit

from trrg_bt.sensors.markers.motion_prior import motion_prior
from trrg_bt.sensors.markers.points import as_complex, as_points, checked_points, small_median
from trrg_bt.sensors.markers.random_optimization import (
    MatchingProblem,
    fill_unmatched,
    random_optimization,
)

# Tracking defaults.
DEFAULT_THRESHOLD_PX = 6.0
DEFAULT_K_MISMATCH = 20.0
DEFAULT_SAMPLES = 200
DEFAULT_MAX_CANDIDATES = 4
SEARCH_MARGIN_PX = 8.0  # candidates farther than T + this have p_ij < 3.4e-4: left out
NEIGHBOUR_RADIUS_PER_SPACING = 1.3  # 4-neighbours of a square grid, not the diagonals
PRIORS = ("affine", "translation", "none")


@dataclass(frozen=True)
class MarkerTrack:
    """Where each reference marker went.

    Attributes:
        match: (s,) int, index into the current markers, -1 where unmatched.
        displacement_px: (s, 2) current - reference position; for unmatched markers the
            mean displacement of their matched neighbours (the motion prior if none).
        matched: (s,) bool, `match >= 0`.
        loss: L of the returned assignment (smoothness + K_mismatch * unmatched), px.
        smoothness_loss: its smoothness part, px.
        prior_displacement_px: (s, 2) the displacement the matching was centred on (the
            motion prior; zeros for `prior="none"` and for `track_nearest`).
    """

    match: np.ndarray
    displacement_px: np.ndarray
    matched: np.ndarray
    loss: float
    smoothness_loss: float
    prior_displacement_px: np.ndarray

    @property
    def n_unmatched(self) -> int:
        """Reference markers left without a partner."""
        return int(np.count_nonzero(~self.matched))


@dataclass(frozen=True)
class ReferenceMarkers:
    """Reference markers with their neighbourhoods N_i worked out, to reuse across frames.

    Build one with `reference_markers`; `track` and `track_nearest` take it in place of the
    (s, 2) array when one reference frame is matched against many current frames.

    Attributes:
        xy: (s, 2) marker centres, px.
        spacing_px: median distance to the nearest other marker (0 if fewer than 2).
        neighbour_radius_px: the radius of N_i.
        edges: (E, 2) neighbour pairs (i < n), each once.
        neighbours: (s, M) neighbour indices, padded with the marker's own index.
        incident: (s, M) edge indices, padded with -1.
        grid_steps: the lattice's grid steps (complex px), worked out on first use and kept
            (a moved copy from `dataclasses.replace` shares them: they do not move).
    """

    xy: np.ndarray
    spacing_px: float
    neighbour_radius_px: float
    edges: np.ndarray
    neighbours: np.ndarray
    incident: np.ndarray
    grid_steps: list = field(default_factory=list, compare=False, repr=False)

    def __len__(self) -> int:
        return len(self.xy)


def reference_markers(
    reference_xy: np.ndarray, *, neighbour_radius_px: float | None = None
) -> ReferenceMarkers:
    """The reference markers and their neighbourhoods N_i, for `track` / `track_nearest`.

    Args:
        reference_xy: (s, 2) marker centres, px.
        neighbour_radius_px: N_i radius; None takes 1.3 x the median spacing of the
            markers (the 4 grid neighbours, not the diagonals).

    Raises:
        ValueError: on NaN or inf coordinates, a wrong shape or a negative radius.
    """
    if neighbour_radius_px is not None and not neighbour_radius_px >= 0:
        raise ValueError(f"neighbour_radius_px must be >= 0, got {neighbour_radius_px}")
    ref = checked_points("reference_xy", reference_xy)
    n = len(ref)
    if n < 2:
        radius = 0.0 if neighbour_radius_px is None else float(neighbour_radius_px)
        return _reference_from_edges(ref, np.zeros((0, 2), dtype=np.int64), 0.0, radius)
    tree = cKDTree(ref, balanced_tree=False, compact_nodes=False)  # built for one search
    # One pair search, out to 1.5 x the spacing of a lattice of n markers over this extent.
    span = ref.max(axis=0) - ref.min(axis=0)
    guess = max(math.sqrt(span[0] * span[1] / n), span.max() / n, 1e-6)
    reach = max(1.5 * guess, neighbour_radius_px or 0.0)
    pairs = tree.query_pairs(reach, output_type="ndarray")
    ref_c = as_complex(ref)
    length = np.abs(ref_c[pairs[:, 0]] - ref_c[pairs[:, 1]])
    nearest = np.full(n, np.inf)
    np.minimum.at(nearest, pairs.ravel(), np.repeat(length, 2))
    if np.count_nonzero(np.isfinite(nearest)) < 0.5 * n:  # far from a lattice: ask the tree
        nearest = tree.query(ref, k=2)[0][:, 1]
    spacing = small_median(nearest[np.isfinite(nearest)])
    radius = NEIGHBOUR_RADIUS_PER_SPACING * spacing
    if neighbour_radius_px is not None:
        radius = float(neighbour_radius_px)
    if radius > reach:
        pairs = tree.query_pairs(radius, output_type="ndarray")
        length = np.abs(ref_c[pairs[:, 0]] - ref_c[pairs[:, 1]])
    edges = pairs[length <= radius].astype(np.int64)
    return _reference_from_edges(ref, edges, spacing, radius)


def track(
    reference: np.ndarray | ReferenceMarkers,
    current_xy: np.ndarray,
    *,
    threshold_px: float = DEFAULT_THRESHOLD_PX,
    k_mismatch: float = DEFAULT_K_MISMATCH,
    samples: int = DEFAULT_SAMPLES,
    neighbour_radius_px: float | None = None,
    search_radius_px: float | None = None,
    max_candidates: int = DEFAULT_MAX_CANDIDATES,
    prior: str = "affine",
    seed: int = 0,
) -> MarkerTrack:
    """Match reference markers to current ones by Random Optimization (see the module doc).

    Args:
        reference: (s, 2) reference marker centres, px, or a `ReferenceMarkers`.
        current_xy: (k, 2) current marker centres, px; k need not equal s.
        threshold_px: T, the distance from the centre c_i at which p_ij = 0.5.
        k_mismatch: K_mismatch, the loss of leaving a marker unmatched, px.
        samples: assignments drawn; the least-loss one is returned.
        neighbour_radius_px: N_i radius; None takes 1.3 x the median marker spacing.
            Give it to `reference_markers` instead when passing a `ReferenceMarkers`.
        search_radius_px: current markers farther than this from c_i are not candidates
            (p_ij taken as 0); None takes T + 8 px, where p_ij < 3.4e-4.
        max_candidates: at most this many nearest candidates per reference marker.
        prior: what c_i is: "affine" (u'_i moved by a consensus affine fit of the frame's
            motion), "translation" (by its consensus shift), "none" (c_i = u'_i, the
            paper's form; keep the motion well under T with it).
        seed: the random stream; the same inputs and seed give the same result.

    With the defaults T = 6 px and a motion prior, frames moving up to just under half a
    marker pitch between them are matched, however much of that is roll or torsion; the
    residual the sampling has to find (a shear patch) should stay under ~T.

    Returns:
        The least-loss assignment of the `samples` drawn.

    Raises:
        ValueError: on NaN or inf coordinates, wrong shapes or out-of-range settings.
    """
    ref = _as_reference(reference, neighbour_radius_px)
    cur = checked_points("current_xy", current_xy)
    _check_track_settings(threshold_px, k_mismatch, samples, max_candidates, prior)
    search = threshold_px + SEARCH_MARGIN_PX if search_radius_px is None else search_radius_px
    if not search > 0:
        raise ValueError(f"search_radius_px must be > 0, got {search_radius_px}")
    n_ref, n_cur = len(ref), len(cur)
    if n_ref == 0:
        return _empty_track()
    ref_c, cur_c = as_complex(ref.xy), as_complex(cur)
    if n_cur == 0:
        return _assemble(ref, ref_c, cur_c, np.full(n_ref, -1), k_mismatch, np.zeros(n_ref))

    tree = cKDTree(cur, balanced_tree=False, compact_nodes=False)  # built for a few queries
    predicted = ref_c
    if prior != "none" and ref.spacing_px > 0:
        predicted = motion_prior(ref, ref_c, cur, cur_c, tree, prior)
    n_cand = int(max_candidates)
    dist, cand = tree.query(
        as_points(predicted),
        k=min(n_cand, n_cur),
        distance_upper_bound=search,
    )
    weight = np.zeros((n_ref, n_cand + 1))
    weight[:, : min(n_cand, n_cur)] = expit(threshold_px - dist.reshape(n_ref, -1))
    weight[:, n_cand] = expit(-threshold_px)
    cand_ext = np.full((n_ref, n_cand + 1), n_cur, dtype=np.int64)
    cand_ext[:, : min(n_cand, n_cur)] = cand.reshape(n_ref, -1)
    problem = MatchingProblem(
        ref=ref,
        ref_c=ref_c,
        cur_c=cur_c,
        cand_ext=cand_ext,
        probability=weight / weight.sum(axis=1, keepdims=True),
        prior_c=predicted - ref_c,
        k_mismatch=float(k_mismatch),
    )
    match = random_optimization(problem, int(samples), np.random.default_rng(seed))
    return _assemble(ref, ref_c, cur_c, match, k_mismatch, problem.prior_c)


def track_nearest(
    reference: np.ndarray | ReferenceMarkers,
    current_xy: np.ndarray,
    max_distance_px: float,
    *,
    neighbour_radius_px: float | None = None,
    k_mismatch: float = DEFAULT_K_MISMATCH,
) -> MarkerTrack:
    """Nearest-neighbour matching, the baseline of the paper: pairs closer than
    `max_distance_px` are taken shortest first, each marker at most once (greedy).

    Unmatched markers' displacements and the loss are worked out as for `track`, with the
    same `neighbour_radius_px` and `k_mismatch`, so the two compare directly.

    Raises:
        ValueError: on NaN or inf coordinates, wrong shapes or max_distance_px <= 0.
    """
    ref = _as_reference(reference, neighbour_radius_px)
    cur = checked_points("current_xy", current_xy)
    if not max_distance_px > 0:
        raise ValueError(f"max_distance_px must be > 0, got {max_distance_px}")
    if len(ref) == 0:
        return _empty_track()
    match = np.full(len(ref), -1)
    if len(cur):
        pairs = cKDTree(ref.xy).sparse_distance_matrix(
            cKDTree(cur), max_distance_px, output_type="ndarray"
        )
        order = np.lexsort((pairs["j"], pairs["i"], pairs["v"]))
        cur_taken = np.zeros(len(cur), dtype=bool)
        for i, j in zip(pairs["i"][order].tolist(), pairs["j"][order].tolist(), strict=True):
            if match[i] < 0 and not cur_taken[j]:
                match[i] = j
                cur_taken[j] = True
    ref_c = as_complex(ref.xy)
    return _assemble(ref, ref_c, as_complex(cur), match, k_mismatch, np.zeros(len(ref)))


def _as_reference(reference, neighbour_radius_px) -> ReferenceMarkers:
    if isinstance(reference, ReferenceMarkers):
        if neighbour_radius_px is not None:
            raise ValueError(
                "neighbour_radius_px is fixed by reference_markers(); pass it there, not with"
                " a ReferenceMarkers"
            )
        return reference
    return reference_markers(reference, neighbour_radius_px=neighbour_radius_px)


def _check_track_settings(threshold_px, k_mismatch, samples, max_candidates, prior) -> None:
    if not threshold_px > 0:
        raise ValueError(f"threshold_px must be > 0, got {threshold_px}")
    if not k_mismatch >= 0:
        raise ValueError(f"k_mismatch must be >= 0, got {k_mismatch}")
    if int(samples) < 1:
        raise ValueError(f"samples must be >= 1, got {samples}")
    if int(max_candidates) < 1:
        raise ValueError(f"max_candidates must be >= 1, got {max_candidates}")
    if prior not in PRIORS:
        raise ValueError(f"prior must be one of {PRIORS}, got {prior!r}")


def _empty_track() -> MarkerTrack:
    return MarkerTrack(
        match=np.zeros(0, dtype=np.int64),
        displacement_px=np.zeros((0, 2)),
        matched=np.zeros(0, dtype=bool),
        loss=0.0,
        smoothness_loss=0.0,
        prior_displacement_px=np.zeros((0, 2)),
    )


def _reference_from_edges(ref, edges, spacing, radius) -> ReferenceMarkers:
    n = len(ref)
    source = np.concatenate([edges[:, 0], edges[:, 1]])
    target = np.concatenate([edges[:, 1], edges[:, 0]])
    edge_id = np.tile(np.arange(len(edges)), 2)
    # stable: a marker's neighbours in edge order (16-bit keys sort by radix)
    order = np.argsort(source.astype(np.uint16) if n <= 1 << 16 else source, kind="stable")
    source, target, edge_id = source[order], target[order], edge_id[order]
    degree = np.bincount(source, minlength=n)
    width = max(int(degree.max()) if n else 0, 1)
    rank = np.arange(len(source)) - np.repeat(np.cumsum(degree) - degree, degree)
    neighbours = np.repeat(np.arange(n)[:, None], width, axis=1)
    neighbours.ravel()[source * width + rank] = target
    incident = np.full((n, width), -1)
    incident.ravel()[source * width + rank] = edge_id
    return ReferenceMarkers(ref, spacing, radius, edges, neighbours, incident)


def _assemble(ref: ReferenceMarkers, ref_c, cur_c, match, k_mismatch, prior_c) -> MarkerTrack:
    match = np.asarray(match, dtype=np.int64)
    matched = match >= 0
    disp = np.where(matched, cur_c[np.maximum(match, 0)] if len(cur_c) else 0, 0) - ref_c
    prior_c = np.asarray(prior_c, dtype=complex)  # (s,): every caller gives one a marker
    disp = fill_unmatched(disp, matched, ref.neighbours, prior_c)
    smooth = 2.0 * float(np.abs(disp[ref.edges[:, 0]] - disp[ref.edges[:, 1]]).sum())
    return MarkerTrack(
        match=match,
        displacement_px=as_points(disp),
        matched=matched,
        loss=smooth + float(k_mismatch) * int(np.count_nonzero(~matched)),
        smoothness_loss=smooth,
        prior_displacement_px=as_points(prior_c),
    )
