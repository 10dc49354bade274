"""Which checkerboard views a camera calibration on the real hand takes, as a person
presents the board: a view only when the board is held still in a pose unlike the views
taken so far, and the image coverage those views' corners give.

A pose is summed up by the board's outline in the image (its four outer corners, put in
one order whatever corner the detection starts from): where its centre is, how large it
looks, and how it is tilted (the log ratios of opposite sides). Two poses differ by the
sum of those differences; the simulator's calibration views differ by 0.09 or more, a
board moved by a few pixels by under 0.02.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from trrg_bt.hand_model.calibration_board import Checkerboard

MIN_POSE_CHANGE = 0.06  # a new view differs from every taken one by at least this
STILL_PX = 2.0  # the outline moved less than this (mean, px) between frames: held still
GRID_CELLS = 3  # coverage is counted on a GRID_CELLS x GRID_CELLS grid of the image
MIN_FREE_VIEWS = 15
CELLS_WANTED = 7  # of the 9: a roller's patch, seen in its mirror, seldom fills the corners
STALE_VIEWS = 5  # this many views in a row adding no cell: the coverage is what it can be


def board_outline(corners_px: np.ndarray, board: Checkerboard) -> np.ndarray:
    """The board's four outer inner corners (4 x 2 px), clockwise on the image from the
    one nearest its top left, whatever order the detection listed the corners in."""
    cols, _ = board.pattern_size
    corners = np.asarray(corners_px, float).reshape(-1, 2)
    quad = corners[[0, cols - 1, len(corners) - 1, len(corners) - cols]]
    if _signed_area(quad) < 0:  # counter-clockwise with y down: turn it round
        quad = quad[::-1]
    return np.roll(quad, -int(np.argmin(quad.sum(axis=1))), axis=0)


def pose_signature(outline_px: np.ndarray, image_size_px: tuple[int, int]) -> np.ndarray:
    """(centre x / width, centre y / height, sqrt(area / image area), log(left / right
    side), log(top / bottom side)) of a board outline."""
    width, height = image_size_px
    sides = np.linalg.norm(np.roll(outline_px, -1, axis=0) - outline_px, axis=1)
    top, right, bottom, left = sides
    centre = outline_px.mean(axis=0)
    return np.array(
        [
            centre[0] / width,
            centre[1] / height,
            math.sqrt(abs(_signed_area(outline_px)) / (width * height)),
            math.log(left / right),
            math.log(top / bottom),
        ]
    )


def pose_change(a: np.ndarray, b: np.ndarray) -> float:
    """How different two pose signatures are (see the module docstring)."""
    return float(np.abs(np.asarray(a) - np.asarray(b)).sum())


def outline_motion_px(a: np.ndarray, b: np.ndarray) -> float:
    """Mean distance (px) between two outlines' corners."""
    return float(np.linalg.norm(np.asarray(a) - np.asarray(b), axis=1).mean())


def image_cells(corners_px: np.ndarray, image_size_px: tuple[int, int]) -> np.ndarray:
    """Which cells of the GRID_CELLS x GRID_CELLS image grid (rows, cols) hold a corner."""
    width, height = image_size_px
    corners = np.asarray(corners_px, float).reshape(-1, 2)
    cols = np.clip((corners[:, 0] * GRID_CELLS / width).astype(int), 0, GRID_CELLS - 1)
    rows = np.clip((corners[:, 1] * GRID_CELLS / height).astype(int), 0, GRID_CELLS - 1)
    cells = np.zeros((GRID_CELLS, GRID_CELLS), bool)
    cells[rows, cols] = True
    return cells


def coverage_map(cells: np.ndarray) -> str:
    """The grid as lines of `#` (corners seen there) and `.`, the image's top first."""
    return "\n".join("".join("#" if seen else "." for seen in row) for row in cells)


@dataclass
class ViewCollector:
    """The free views of one camera taken so far, and whether they are enough.

    `offer` is given every detected board in turn; it takes the board once it is held
    still in a new pose. Enough: at least `min_views` views, and corners in `cells_wanted`
    cells of the grid, or no new cell from the last `stale_views` views (the patch does
    not reach the rest of the image).
    """

    image_size_px: tuple[int, int]
    board: Checkerboard = field(default_factory=Checkerboard)
    min_views: int = MIN_FREE_VIEWS
    cells_wanted: int = CELLS_WANTED
    stale_views: int = STALE_VIEWS
    min_pose_change: float = MIN_POSE_CHANGE
    images: list[np.ndarray] = field(default_factory=list)
    signatures: list[np.ndarray] = field(default_factory=list)
    cells: np.ndarray = field(default_factory=lambda: np.zeros((GRID_CELLS, GRID_CELLS), bool))
    views_without_new_cell: int = 0
    _previous: np.ndarray | None = None  # the last offered outline
    _taken: np.ndarray | None = None  # the outline of the last view taken

    def __post_init__(self) -> None:
        if self.min_views < 3:
            raise ValueError(f"a camera calibration needs >= 3 free views, not {self.min_views}")
        if not 1 <= self.cells_wanted <= GRID_CELLS**2:
            raise ValueError(f"cells_wanted must be 1..{GRID_CELLS**2}, not {self.cells_wanted}")

    @property
    def enough(self) -> bool:
        covered = int(self.cells.sum()) >= self.cells_wanted
        stale = self.views_without_new_cell >= self.stale_views
        return len(self.images) >= self.min_views and (covered or stale)

    def offer(self, image: np.ndarray, corners_px: np.ndarray) -> Offer:
        """Judge a frame's detected board: taken, too like a taken view (its index), moving,
        or still where the last view was taken."""
        outline = board_outline(corners_px, self.board)
        previous, self._previous = self._previous, outline
        if previous is None or outline_motion_px(outline, previous) >= STILL_PX:
            return Offer("moving")
        if self._taken is not None and outline_motion_px(outline, self._taken) < STILL_PX:
            return Offer("unmoved")
        signature = pose_signature(outline, self.image_size_px)
        if self.signatures:
            changes = [pose_change(signature, taken) for taken in self.signatures]
            nearest = int(np.argmin(changes))
            if changes[nearest] < self.min_pose_change:
                return Offer("like", nearest)
        new_cells = image_cells(corners_px, self.image_size_px) & ~self.cells
        self.cells |= new_cells
        self.views_without_new_cell = 0 if new_cells.any() else self.views_without_new_cell + 1
        self.images.append(image)
        self.signatures.append(signature)
        self._taken = outline
        return Offer("taken", len(self.images) - 1)

    def lost(self) -> None:
        """No board in the latest frame: the next one seen must be held still again."""
        self._previous = None


@dataclass(frozen=True)
class Offer:
    """What `ViewCollector.offer` made of a board: `taken` (as view `view`), `like` (too
    like view `view`), `moving` (not held still yet) or `unmoved` (where the last view
    was taken)."""

    outcome: str
    view: int | None = None


def _signed_area(quad: np.ndarray) -> float:
    x, y = quad[:, 0], quad[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))
