"""Scan scorers: a tactile scan judged against the simulator's true surface.

`scan_card`: the credit card's stacked picture (`/scan/card`, written by `write_scan`)
against the card's true relief, drawn from the scene's digits at the scan's scale:
the normalised cross-correlation of the scan's relief with the true one at their best
alignment, and the fraction of digits a template matcher reads right there (each digit's
box matched against the ten seven-segment digits; a box whose best match correlates less
than `DIGIT_MIN_NCC` is read as nothing). Along the roller the alignment is sought only
within `LINE_SEARCH_MM` of where the world put the digit line against roller A's middle
at the start: a scan that felt three of the four digits would otherwise match the true
line as well one digit along, and every digit would be read against its neighbour's
box. The run succeeds when at least `CARD_MIN_DIGITS_READ` of the digits are read right.

`scan_cup`: the cup's point cloud (`/scan/cup`) against the cup's true outer surface (its
wall facets and the logo's raised faces) put into the scan's frame from the world as it
was at the scan's first frame (the turntable's angle, the roller's height): the Chamfer
distance (the mean of the two directed mean nearest distances, mm) over the part of the
surface the scan spans, and the coverage, the share of that part (and of the logo's faces)
with a scan point within `CUP_COVERED_M`. The run succeeds when the Chamfer distance is
under `CUP_MAX_CHAMFER_MM` and the coverage over `CUP_MIN_COVERAGE`.

This module must not import MuJoCo at import time: plugins register scorers on every
run, simulated or not.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from trrg_bt.errors import UsageError
from trrg_bt.hand_model.contact_kinematics import roller_axis
from trrg_bt.hand_model.rotations import rotation_matrix
from trrg_bt.runtime.scoring import SampledScorer, Scorer, Verdict, ground_truth_of
from trrg_bt.sensors.scan.sharpening import relief_mm

CARD_SCAN_KEY = "/scan/card"
CUP_SCAN_KEY = "/scan/cup"
CUP_TRUTH_STEP_M = 0.00025  # spacing of the true surface's points
CUP_COVERED_M = 0.0005
CUP_MAX_CHAMFER_MM = 0.5
CUP_MIN_COVERAGE = 0.5
CUP_SAMPLE_EVERY_TICKS = 2
CARD_MIN_DIGITS_READ = 0.75
DIGIT_MIN_NCC = 0.3
TRUTH_MARGIN_M = 0.001  # round the digit line in the true picture
DIGIT_SEARCH_PX = 2  # a digit's box is matched this far either way of where it should be
LINE_SEARCH_MM = 1.0  # the digit line is sought this far either way of where the world put it
FLAT_FRACTION = 0.05  # a window varying less than this share of the whole scan is flat


@dataclass(frozen=True)
class CardScanScore:
    """How the card's scan compares with its true relief."""

    ncc: float  # at the best alignment
    digits_true: tuple[int, ...]
    digits_read: tuple[int | None, ...]  # None: nothing legible in that digit's box

    @property
    def fraction_read(self) -> float:
        right = sum(r == t for r, t in zip(self.digits_read, self.digits_true, strict=True))
        return right / len(self.digits_true)

    def detail(self) -> str:
        read = "".join("?" if d is None else str(d) for d in self.digits_read)
        truth = "".join(str(d) for d in self.digits_true)
        return (
            f"relief NCC {self.ncc:.2f}; digits read {read} of {truth}"
            f" ({self.fraction_read:.0%} right)"
        )


def card_relief_m(card, px_per_mm: tuple[float, float], digits=None) -> tuple[np.ndarray, list]:
    """The card's true relief round its digit line (m; rows up the face, top = up,
    columns along it as the digits read), and each digit's box (row, col, rows, cols).

    `digits` replaces the card's own (the matcher's candidates); the layout is the card's.
    """
    from trrg_bt.drivers.sim.physics.objects import digit_strokes

    px_u, px_v = px_per_mm
    digits = card.digits if digits is None else digits
    n = len(card.digits)
    width_m, height_m = card.digit_size_m
    line_half_m = ((n - 1) * card.digit_pitch_m + width_m) / 2 + TRUTH_MARGIN_M
    half_up_m = height_m / 2 + TRUTH_MARGIN_M
    cols = round(2 * line_half_m * 1000 * px_u)
    rows = round(2 * half_up_m * 1000 * px_v)
    relief = np.zeros((rows, cols), np.float32)
    boxes = []
    for i, digit in enumerate(digits):
        along_c = (i - (n - 1) / 2) * card.digit_pitch_m
        for (along, up), (half_along, half_up) in digit_strokes(
            digit, width_m, height_m, card.stroke_m
        ):
            c0 = (along_c + along - half_along + line_half_m) * 1000 * px_u
            c1 = (along_c + along + half_along + line_half_m) * 1000 * px_u
            r0 = (half_up_m - (up + half_up)) * 1000 * px_v
            r1 = (half_up_m - (up - half_up)) * 1000 * px_v
            relief[round(r0) : round(r1), round(c0) : round(c1)] = card.relief_m
        c = (along_c - width_m / 2 + line_half_m) * 1000 * px_u
        r = (half_up_m - height_m / 2) * 1000 * px_v
        boxes.append(
            (round(r), round(c), round(height_m * 1000 * px_v), round(width_m * 1000 * px_u))
        )
    return relief, boxes


def card_line_column(card, roller_middle_m, roller_axis_world, px_per_mm_u: float, cols: int):
    """The scan column of the middle of the card's digit line: how far along roller A's
    axis it is from the roller's middle, at the scan's scale (the patch's columns run along
    the roller's axis, its middle at the patch's middle)."""
    along_m = card.digits_center_m[0]
    line_m = np.asarray(card.center_m, float) + along_m * np.array(
        [-np.sin(card.yaw_rad), np.cos(card.yaw_rad), 0.0]
    )
    off_m = float((line_m - np.asarray(roller_middle_m, float)) @ roller_axis_world)
    return cols / 2 + off_m * 1000 * px_per_mm_u


def score_card_scan(
    scan_relief_mm: np.ndarray,
    card,
    px_per_mm: tuple[float, float],
    line_column: float | None = None,
) -> CardScanScore:
    """Compare a scan's relief picture (mm; as `write_scan` orients it) with the card's;
    with `line_column` (`card_line_column`), the line is sought only within
    `LINE_SEARCH_MM` of that column."""
    truth, boxes = card_relief_m(card, px_per_mm)
    scan = np.asarray(scan_relief_mm, np.float32)
    # the scan must hold the truth's picture: pad it where it is smaller
    pad_r = max(0, truth.shape[0] - scan.shape[0] + 1)
    pad_c = max(0, truth.shape[1] - scan.shape[1] + 1)
    scan = np.pad(scan, ((pad_r, pad_r), (pad_c, pad_c)))
    match = normalised_match(scan, truth)
    if line_column is not None:
        # match column c puts the line's middle at scan column c + width / 2 - pad
        middles = np.arange(match.shape[1]) + truth.shape[1] / 2 - pad_c
        far = np.abs(middles - line_column) > LINE_SEARCH_MM * px_per_mm[0]
        match[:, far] = -1.0
    _, ncc, _, (col0, row0) = cv2.minMaxLoc(match)
    read = []
    candidates = [
        card_relief_m(card, px_per_mm, digits=(d,) * len(card.digits))[0] for d in range(10)
    ]
    for r, c, h, w in boxes:
        m = DIGIT_SEARCH_PX
        top, left = row0 + r - m, col0 + c - m
        if (
            top < 0
            or left < 0
            or top + h + 2 * m > scan.shape[0]
            or left + w + 2 * m > scan.shape[1]
        ):
            read.append(None)
            continue
        window = scan[top : top + h + 2 * m, left : left + w + 2 * m]
        if float(np.ptp(window)) <= 0:
            read.append(None)
            continue
        scores = [
            float(normalised_match(window, cand[r : r + h, c : c + w]).max()) for cand in candidates
        ]
        best = int(np.argmax(scores))
        read.append(best if scores[best] >= DIGIT_MIN_NCC else None)
    return CardScanScore(float(ncc), tuple(card.digits), tuple(read))


def normalised_match(image: np.ndarray, template: np.ndarray) -> np.ndarray:
    """Normalised cross-correlation of `template` at every place in `image` (OpenCV's
    TM_CCOEFF_NORMED), -1 where the image is flat: there the ratio is noise over noise."""
    match = cv2.matchTemplate(image, template, cv2.TM_CCOEFF_NORMED)
    h, w = template.shape
    mean = cv2.boxFilter(image, -1, (w, h), normalize=True, borderType=cv2.BORDER_CONSTANT)
    mean_sq = cv2.boxFilter(
        image * image, -1, (w, h), normalize=True, borderType=cv2.BORDER_CONSTANT
    )
    spread = np.sqrt(np.maximum(mean_sq - mean * mean, 0.0))
    # the window whose top-left corner is (r, c) is centred at (r + h // 2, c + w // 2)
    spread = spread[h // 2 : h // 2 + match.shape[0], w // 2 : w // 2 + match.shape[1]]
    flat = spread < FLAT_FRACTION * max(float(image.std()), 1e-12)
    match[flat] = -1.0
    return match


class CardScanScorer(Scorer):
    """Reads the card's scan after the run and scores it (see the module docstring)."""

    def __init__(self, card, truth, roller_center_z_m: float, key: str = CARD_SCAN_KEY):
        self.card = card
        self.truth = truth  # the backend's ground_truth
        self.roller_center_z_m = roller_center_z_m  # the rollers' centres, down tool z
        self.key = key
        self.score: CardScanScore | None = None
        self._detail = f"no scan at {key}: did the tree's write_scan run?"
        self._time_s: float | None = None
        self._roller: tuple[np.ndarray, np.ndarray] | None = None  # A's middle, axis (world)

    def on_start(self, run) -> None:
        """Where roller A's middle is and which way its axis points, before the feed."""
        world = self.truth()
        tool = rotation_matrix(world.tcp_pose.rotation_rad)
        axis = tool @ roller_axis("A", world.fingers["A"].pivot_rad)
        middle = world.tcp_pose.position_m + tool @ np.array([0.0, 0.0, self.roller_center_z_m])
        self._roller = (middle, axis)

    def on_end(self, run, result) -> None:
        scan = run.context.blackboard.get(self.key)
        if scan is None:
            return
        relief = relief_mm(scan.depth_mm, scan.px_per_mm[1])
        column = None
        if self._roller is not None:
            column = card_line_column(self.card, *self._roller, scan.px_per_mm[0], relief.shape[1])
        self.score = score_card_scan(relief, self.card, scan.px_per_mm, column)
        self._detail = self.score.detail()
        self._time_s = run.now_s

    def verdict(self) -> Verdict:
        if self.score is None:
            return Verdict(False, None, self._detail)
        ok = self.score.fraction_read >= CARD_MIN_DIGITS_READ
        return Verdict(ok, self._time_s if ok else None, self._detail)


def scan_card_scorer(tree, backend) -> CardScanScorer:
    """The `scan_card` scorer for a run of `tree` on `backend` (the simulator only)."""
    truth = ground_truth_of(backend, "scan_card")
    card = _scene_object(backend, "scan_card", "CreditCardConfig", "credit_card")
    return CardScanScorer(card, truth, backend.config.hand.roller_center_z_m)


def _scene_object(backend, scorer: str, config_type: str, scene: str):
    """The scene's object config of `config_type`, or a UsageError naming the scene needed."""
    from trrg_bt.drivers.sim.backend import SimBackend

    if not isinstance(backend, SimBackend):
        raise UsageError(
            f"scorer '{scorer}' reads the simulator's true surface; backend '{backend.name}'"
            " is not the simulator: use --backend sim"
        )
    found = [o for o in backend.config.objects if type(o).__name__ == config_type]
    if not found:
        have = backend.options.scene or "no scene"
        raise UsageError(f"scorer '{scorer}' needs scene '{scene}'; this run's scene is '{have}'")
    return found[0]


@dataclass(frozen=True)
class CupScanScore:
    """How the cup's point cloud compares with its true surface."""

    chamfer_mm: float
    accuracy_mm: float  # scan points to the surface, mean
    completeness_mm: float  # the spanned surface to the scan points, mean
    coverage: float  # of the spanned surface
    logo_coverage: float  # of the logo's faces (0 when it is outside the span)
    points: int

    def detail(self) -> str:
        return (
            f"Chamfer {self.chamfer_mm:.2f} mm (scan to surface {self.accuracy_mm:.2f},"
            f" surface to scan {self.completeness_mm:.2f}); coverage {self.coverage:.0%},"
            f" logo {self.logo_coverage:.0%}; {self.points} points"
        )


def cup_surface_m(cup, turned_rad: float) -> tuple[np.ndarray, np.ndarray]:
    """The cup's outer surface as points (N x 3, m; from its bottom centre, z up, turned
    by `turned_rad` about its axis), and which of them are on the logo's faces."""
    from trrg_bt.drivers.sim.physics.objects import LOGO_BOXES

    step = CUP_TRUTH_STEP_M
    r_out, height = cup.outer_radius_m, cup.height_m
    half_tangent = r_out * np.tan(np.pi / cup.n_segments)
    t = np.arange(-half_tangent, half_tangent, step)
    z = np.arange(0.0, height, step)
    tt, zz = np.meshgrid(t, z)
    faces, logo = [], []
    boxes = [
        (tangential, height / 2 + up, half_t, half_up)
        for (tangential, up), (half_t, half_up) in LOGO_BOXES
    ]
    for k in range(cup.n_segments):
        angle = cup.logo_angle_rad + 2 * np.pi * k / cup.n_segments
        under = np.zeros(tt.shape, bool)
        if k == 0:  # the logo is on the facet facing logo_angle_rad
            for tangential, centre_z, half_t, half_up in boxes:
                under |= (np.abs(tt - tangential) <= half_t) & (np.abs(zz - centre_z) <= half_up)
        radial = np.where(under, r_out + cup.logo_relief_m, r_out)
        c, s = np.cos(angle + turned_rad), np.sin(angle + turned_rad)
        x = c * radial - s * tt
        y = s * radial + c * tt
        faces.append(np.stack([x.ravel(), y.ravel(), zz.ravel()], axis=1))
        logo.append(under.ravel())
    return np.concatenate(faces), np.concatenate(logo)


def cup_surface_in_scan_frame(cup, turned_rad: float, roller_along_m: float, roller_up_m: float):
    """`cup_surface_m` in a surface scan's frame (sensors/scan/surface_scan.py), given the
    world at the scan's first frame: the cup turned by `turned_rad`, the scanning roller's
    mid-length `roller_along_m` along its axis from the cup's axis and its centre
    `roller_up_m` above the cup's bottom (roller A facing the cup along world x)."""
    truth, on_logo = cup_surface_m(cup, turned_rad)
    truth[:, 2] -= roller_up_m
    offset = roller_along_m / cup.outer_radius_m
    c, s = np.cos(-offset), np.sin(-offset)
    truth[:, :2] = truth[:, :2] @ np.array([[c, s], [-s, c]])
    return truth, on_logo


def score_cup_scan(points_m: np.ndarray, truth_m: np.ndarray, on_logo: np.ndarray) -> CupScanScore:
    """Chamfer distance and coverage of scan points against true surface points (one frame)."""
    from scipy.spatial import cKDTree

    points = np.asarray(points_m, float)
    angle = np.arctan2(points[:, 1], points[:, 0])
    truth_angle = np.arctan2(truth_m[:, 1], truth_m[:, 0])
    # the part of the surface the scan spans: its angles and heights
    lo_a, hi_a = np.percentile(angle, [0.5, 99.5])
    lo_z, hi_z = np.percentile(points[:, 2], [0.5, 99.5])
    spanned = (truth_angle >= lo_a) & (truth_angle <= hi_a)
    spanned &= (truth_m[:, 2] >= lo_z) & (truth_m[:, 2] <= hi_z)
    part = truth_m[spanned]
    to_surface, _ = cKDTree(truth_m).query(points)
    to_scan, _ = cKDTree(points).query(part)
    accuracy, completeness = float(to_surface.mean()), float(to_scan.mean())
    logo = on_logo[spanned]
    logo_total = int(on_logo.sum())
    logo_covered = int(np.count_nonzero(to_scan[logo] <= CUP_COVERED_M))
    return CupScanScore(
        chamfer_mm=500.0 * (accuracy + completeness),
        accuracy_mm=1000.0 * accuracy,
        completeness_mm=1000.0 * completeness,
        coverage=float(np.mean(to_scan <= CUP_COVERED_M)) if len(part) else 0.0,
        logo_coverage=logo_covered / logo_total if logo_total else 0.0,
        points=len(points),
    )


class CupScanScorer(SampledScorer):
    """Follows the roller's height and the turntable; scores the cup's scan at the end."""

    def __init__(self, cup, roller_center_z_m: float, key: str = CUP_SCAN_KEY):
        super().__init__(CUP_SAMPLE_EVERY_TICKS)
        self.cup = cup
        self.roller_center_z_m = roller_center_z_m
        self.key = key
        self.history: list[tuple[float, float, float, float, float, float]] = []
        self.score: CupScanScore | None = None
        self._detail = f"no scan at {key}: did the tree's write_scan run?"

    def sample(self, run) -> None:
        truth = run.backend.ground_truth()
        cup = truth.objects["cup"]
        turned = float(np.arctan2(cup.rotation[1, 0], cup.rotation[0, 0]))
        x, y, z = truth.tcp_pose.position_m
        self.history.append((truth.time_s, turned, y, z, cup.position_m[1], cup.position_m[2]))

    def on_end(self, run, result) -> None:
        super().on_end(run, result)
        scan = run.context.blackboard.get(self.key)
        recording = run.context.blackboard.get(self.key + "/recording")
        if scan is None or recording is None or not recording.samples or not self.history:
            return
        start_s = recording.samples[0].capture_time_s
        times, turned, tcp_y, tcp_z, cup_y, cup_z = (
            np.array(c) for c in zip(*self.history, strict=True)
        )
        at = {
            name: float(np.interp(start_s, times, values))
            for name, values in (
                ("turned", turned),
                ("tcp_y", tcp_y),
                ("tcp_z", tcp_z),
                ("cup_y", cup_y),
                ("cup_z", cup_z),
            )
        }
        truth, on_logo = cup_surface_in_scan_frame(
            self.cup,
            at["turned"],
            at["tcp_y"] - at["cup_y"],
            at["tcp_z"] - self.roller_center_z_m - at["cup_z"],
        )
        self.score = score_cup_scan(scan.points_m, truth, on_logo)
        self._detail = self.score.detail()

    def verdict(self) -> Verdict:
        if self.score is None:
            return Verdict(False, None, self._detail)
        ok = self.score.chamfer_mm < CUP_MAX_CHAMFER_MM and self.score.coverage > CUP_MIN_COVERAGE
        return Verdict(ok, None, self._detail)


def scan_cup_scorer(tree, backend) -> CupScanScorer:
    """The `scan_cup` scorer for a run of `tree` on `backend` (the simulator only)."""
    ground_truth_of(backend, "scan_cup")
    cup = _scene_object(backend, "scan_cup", "CupTurntableConfig", "cup_turntable")
    return CupScanScorer(cup, backend.config.hand.roller_center_z_m)
