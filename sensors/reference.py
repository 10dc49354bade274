"""Reference images for a rolling sensor: which no-contact image matches a frame, told by
the optical encoder band printed on the rotor, as backlash and latency spoil the motor's.

The paper's scheme ("Encoding"). Calibration: the roller turns slowly with nothing in
contact and the frames are kept with their encoder patches (`ReferenceTable.build`). In
operation the frame's encoder patch is compared with the table's by L2 distance, and the
closest reference is its no-contact background (`ReferenceTable.lookup`, then
`ReferenceTable.background`): the image to subtract for photometric stereo and the
markers to track against.

Everything here works on *unwarped* frames (rows around the roller, columns along it; e.g.
from `trrg_bt.sensors.unwarp`). The hardware facts used are the band's columns in that
image and its bar count, both arguments; everything else is learnt from the roll.

Encoder patch. The band's pixels, channels averaged, are averaged into `column_bins`
bins along the roller (the bars run along it, so this only lowers the noise), every row
kept. Each (row, bin) cell is then normalised by the roll's own flat field: over a turn
every cell sees both the gray coating and the black ink, so a low and a high percentile
of the cell over the roll are its ink and coating levels, and a cell reads ~0 on a bar,
~1 on the coating. The lights are fixed to the stator, so one flat field serves every
angle (the exposure must stay fixed, as the difference images need anyway).

Robust distance. A cell's squared difference is capped at `outlier_contrast`^2 (a
truncated quadratic), so a contact covering part of the band adds at most that much a
covered cell instead of dominating the sum. `ReferenceMatch.distance` = sqrt(mean capped
squared difference), in units of the bar contrast.

Row positions. A reference's `row_position_px` is how far its printed pattern is moved
down the image from reference 0's; a full turn moves it `rows_per_turn_px`. Both come
from the roll: each frame's shift from a keyframe a few frames back (1-D registration of
their patches, sub-pixel), chained, and the turn from where the roll's patches repeat its
first ones. `angle_rad` is the same as an angle (with +v at the top of the unwarped image,
the HAL's positive roller sense).

Lookup, in short: robust distances to the candidates (each at the best of a few
whole-row shifts, so a frame between two references still lines up with one); the best
few places on the roller, further apart than an alignment reaches, aligned to the frame
with sub-pixel 1-D registration along the rows; the least residual wins; then the
reference nearest the frame's aligned position is taken. The confidence is worked out on
the visible band only: the rows the chosen reference explains in stretches longer than a
wrong one could (the bars are a maximal-length sequence), so a contact covering part of
the band lowers `visible_fraction`, not the choice.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from trrg_bt.sensors.calibration import store
from trrg_bt.sensors.calibration.store import CalibrationError
from trrg_bt.sensors.encoder_registration import (
    capped_cost,
    mean_finite,
    measure_turn,
    register,
    register_whole,
    roll_positions,
    spread,
    whole_shift_cells,
)
from trrg_bt.sensors.markers import MarkerGeometry, measure_geometry

FORMAT_VERSION = 1
DEFAULT_ENCODER_BITS = 127  # bars around the roller (a maximal-length sequence)
DEFAULT_COLUMN_BINS = 4
DEFAULT_MAX_REFERENCES = 180  # 2 deg apart or closer; ~62 MB of 454 x 251 RGB references
DEFAULT_MAX_STEP_PX = 24.0  # largest pattern shift between consecutive calibration frames
DEFAULT_OUTLIER_CONTRAST = 0.3  # a cell's difference is capped here (bar contrast = 1)
DEFAULT_MIN_CONFIDENCE = 0.5
DEFAULT_MIN_VISIBLE_FRACTION = 0.25  # of the band's cells (8 of the ~32 bars in view)
DEFAULT_SEARCH_WINDOW_RAD = math.radians(20.0)  # +- around the previous reference
_FLAT_FIELD_PERCENTILES = (5.0, 95.0)  # a cell's ink and coating levels over the roll
_MIN_CELL_CONTRAST_DN = 8.0  # coating minus ink the band's cells must show
_CANDIDATE_PLACES = 4  # places on the roller aligned per lookup
_RIVALS = 8  # more candidates the confidence compares with, best coarse cost first
_TIE_PX = 0.25  # a neighbour predicted this close to as near is aligned to, to decide
_GEOMETRY_REFERENCES = 8  # references, spread over the turn, the markers are measured in


FILE_FORMAT = store.FileFormat(
    "reference table",
    FORMAT_VERSION,
    (
        "images",
        "encoder_patches",
        "row_position_px",
        "rows_per_turn_px",
        "source_frame_index",
        "ink_level_dn",
        "coating_level_dn",
        "encoder_columns",
        "encoder_rows",
        "encoder_bits",
        "outlier_contrast",
        "min_confidence",
        "min_visible_fraction",
        "search_window_rad",
    ),
)


@dataclass(frozen=True)
class ReferenceMatch:
    """The reference a frame matches, and how well.

    Attributes:
        index: the reference (into `ReferenceTable.images`) nearest the frame's angle.
        confidence: 0..1, on the visible band (below): 1 - e_chosen / e_other, with e a
            mean capped squared difference of encoder patches, e_chosen the chosen
            reference's after the fine alignment and e_other the least of the best
            references that put the frame more than a bar from that angle. 0: another
            angle fits as well (or a window held no other); ~1: nothing else comes close.
        distance: the robust L2 distance (module docstring) of the chosen reference's
            encoder patch to the frame's, before the fine alignment.
        row_offset_px: the frame's pattern is the reference's moved this many rows down
            (frame row r ~ reference row r - row_offset_px), sub-pixel.
        searched: "window" (around `previous_index`) or "full" (every reference).
        reliable: confidence >= the table's `min_confidence` and visible_fraction >= its
            `min_visible_fraction`; if False, do not trust `index` (the band is covered,
            or this is not the table's roller or unwarp).
        visible_fraction: share of the band's cells in the visible band: rows the
            chosen reference explains in unbroken stretches longer than any wrong
            reference can match (`ReferenceTable._visible_cells`); a contact on the band
            lowers it.
    """

    index: int
    confidence: float
    distance: float
    row_offset_px: float
    searched: str
    reliable: bool
    visible_fraction: float


class ReferenceTable:
    """No-contact reference images of one turn of the roller, indexed by their encoder band.

    Make one with `build` (from a calibration roll) or `load`; `lookup` a frame, then take
    its `background`. Attributes (arrays are read-only by convention):
        images: M x H x W (x C) uint8, the unwarped references, in order of row position.
        encoder_patches: M x rows x column_bins float32, normalised (module docstring).
        row_position_px, angle_rad: M, each reference's pattern displacement from
            reference 0 (increasing, < one turn).
        rows_per_turn_px: pattern displacement of a full turn.
        source_frame_index: M, which calibration frame each reference is.
        encoder_columns, encoder_rows: (start, stop) of the band in the unwarped image.
    """

    def __init__(
        self,
        images: np.ndarray,
        encoder_patches: np.ndarray,
        row_position_px: np.ndarray,
        rows_per_turn_px: float,
        source_frame_index: np.ndarray,
        ink_level_dn: np.ndarray,
        coating_level_dn: np.ndarray,
        encoder_columns: tuple[int, int],
        encoder_rows: tuple[int, int],
        *,
        encoder_bits: int = DEFAULT_ENCODER_BITS,
        outlier_contrast: float = DEFAULT_OUTLIER_CONTRAST,
        min_confidence: float = DEFAULT_MIN_CONFIDENCE,
        min_visible_fraction: float = DEFAULT_MIN_VISIBLE_FRACTION,
        search_window_rad: float = DEFAULT_SEARCH_WINDOW_RAD,
    ):
        self.images = images
        self.encoder_patches = encoder_patches
        self.row_position_px = np.asarray(row_position_px, np.float64)
        self.rows_per_turn_px = float(rows_per_turn_px)
        self.source_frame_index = np.asarray(source_frame_index, np.int64)
        self.encoder_columns = (int(encoder_columns[0]), int(encoder_columns[1]))
        self.encoder_rows = (int(encoder_rows[0]), int(encoder_rows[1]))
        self.encoder_bits = _check_encoder_bits(encoder_bits)
        self.outlier_contrast = float(outlier_contrast)
        self.min_confidence = float(min_confidence)
        self.min_visible_fraction = float(min_visible_fraction)
        self.search_window_rad = float(search_window_rad)
        self._ink = np.asarray(ink_level_dn, np.float32)
        self._inverse_contrast = 1.0 / (np.asarray(coating_level_dn, np.float32) - self._ink)
        self._inverse_contrast = self._inverse_contrast.astype(np.float32)
        self._coating = np.asarray(coating_level_dn, np.float32)
        self._bin_starts = _bin_starts(self.encoder_columns, encoder_patches.shape[2])
        self._pooled_patches = _pool(encoder_patches)
        count = len(images)
        # neighbour spacing: step_px[i] from reference i to i + 1 (the last wraps around)
        self.step_px = np.diff(self.row_position_px, append=self.rows_per_turn_px)
        self.step_px[-1] += self.row_position_px[0]
        self.angle_rad = 2 * math.pi * self.row_position_px / self.rows_per_turn_px
        self.bar_pitch_px = self.rows_per_turn_px / self.encoder_bits
        # a window must hold other places than the frame's, to be confident about it
        self.min_search_window = math.ceil(
            (float(self.step_px.max()) + 3.0 + 2 * self.bar_pitch_px) / self.row_step_px
        )
        self.search_window = max(
            math.ceil(self.search_window_rad / (2 * math.pi) * count), self.min_search_window
        )
        self._check()

    # --- calibration ------------------------------------------------------------------
    @classmethod
    def build(
        cls,
        frames: Sequence[np.ndarray] | np.ndarray,
        encoder_columns: tuple[int, int],
        *,
        encoder_rows: tuple[int, int] | None = None,
        encoder_bits: int = DEFAULT_ENCODER_BITS,
        column_bins: int = DEFAULT_COLUMN_BINS,
        max_references: int = DEFAULT_MAX_REFERENCES,
        max_step_px: float = DEFAULT_MAX_STEP_PX,
        outlier_contrast: float = DEFAULT_OUTLIER_CONTRAST,
        min_confidence: float = DEFAULT_MIN_CONFIDENCE,
        min_visible_fraction: float = DEFAULT_MIN_VISIBLE_FRACTION,
        search_window_rad: float = DEFAULT_SEARCH_WINDOW_RAD,
    ) -> ReferenceTable:
        """The table from a calibration roll: unwarped no-contact frames, in capture order,
        covering a little more than one turn (each frame's pattern at most `max_step_px`
        rows from the previous one; direction and speed roughly constant).

        Args:
            frames: N frames, H x W x C or H x W uint8, all the same shape.
            encoder_columns: (start, stop) columns of the encoder band; keep a pixel or two
                inside its printed edges.
            encoder_rows: (start, stop) rows to use; None: all (rows must see the gel).
            encoder_bits: bars around the roller (a bar's width sets what counts as
                "another place on the roller" for the confidence).
            column_bins: bins the band is averaged into along the roller.
            max_references: keep at most this many references (evenly spread over the
                turn); bounds the memory (`nbytes`).
            max_step_px: the most the pattern may move between consecutive frames (rows).
            outlier_contrast: the cap of a cell's difference (module docstring).
            min_confidence, min_visible_fraction: what `ReferenceMatch.reliable` needs.
            search_window_rad: `lookup`'s window around the previous reference.
        Raises:
            ValueError: frames of the wrong type, shape or dtype; a band outside the image
                or without bar contrast; a roll that does not come back to its start (less
                than a turn) or moves too far between frames.
        """
        frames = _check_frames(frames)
        _check_encoder_bits(encoder_bits)
        height, width = frames[0].shape[:2]
        columns = _check_range("encoder_columns", encoder_columns, width)
        rows = _check_range("encoder_rows", encoder_rows or (0, height), height)
        if not 1 <= column_bins <= columns[1] - columns[0]:
            raise ValueError(
                f"column_bins must be 1..{columns[1] - columns[0]} (the band's width in"
                f" columns), got {column_bins}"
            )
        if max_references < 8:
            raise ValueError(f"max_references must be >= 8, got {max_references}")
        if rows[1] - rows[0] < 4 * max_step_px:
            raise ValueError(
                f"the band's {rows[1] - rows[0]} rows are too few for max_step_px"
                f" {max_step_px:g} (need >= 4x)"
            )
        starts = _bin_starts(columns, column_bins)
        raw = np.stack([_band_cells(f, columns, rows, starts) for f in frames])
        ink, coating = np.percentile(raw, _FLAT_FIELD_PERCENTILES, axis=0).astype(np.float32)
        contrast = coating - ink
        if float(np.median(contrast)) < _MIN_CELL_CONTRAST_DN:
            raise ValueError(
                f"the encoder band at columns {columns} shows no bars over the roll (median"
                f" coating - ink {float(np.median(contrast)):.1f} DN < {_MIN_CELL_CONTRAST_DN}):"
                " check encoder_columns and that the roller turned"
            )
        contrast = np.maximum(contrast, _MIN_CELL_CONTRAST_DN)
        patches = ((raw - ink) / contrast).astype(np.float32)
        tau2 = outlier_contrast**2
        position = roll_positions(patches, max_step_px, tau2)
        turn, first_repeat = measure_turn(patches, position, max_step_px, tau2)
        one_turn = np.arange(first_repeat)
        order = np.argsort(np.mod(position[one_turn], turn), kind="stable")
        kept = spread(np.mod(position[order], turn), turn, max_references)
        chosen = order[kept]
        chosen_position = np.mod(position[chosen], turn)
        chosen_position -= chosen_position[0]
        return cls(
            images=np.stack([frames[k] for k in chosen]),
            encoder_patches=np.ascontiguousarray(patches[chosen]),
            row_position_px=chosen_position,
            rows_per_turn_px=turn,
            source_frame_index=chosen,
            ink_level_dn=ink,
            coating_level_dn=ink + contrast,
            encoder_columns=columns,
            encoder_rows=rows,
            encoder_bits=encoder_bits,
            outlier_contrast=outlier_contrast,
            min_confidence=min_confidence,
            min_visible_fraction=min_visible_fraction,
            search_window_rad=search_window_rad,
        )

    # --- operation --------------------------------------------------------------------
    def encoder_patch(self, frame: np.ndarray) -> np.ndarray:
        """The frame's normalised encoder patch (rows x column_bins float32)."""
        self._check_frame(frame)
        raw = _band_cells(frame, self.encoder_columns, self.encoder_rows, self._bin_starts)
        return (raw - self._ink) * self._inverse_contrast

    def lookup(
        self,
        frame: np.ndarray,
        previous_index: int | None = None,
        *,
        window: int | None = None,
    ) -> ReferenceMatch:
        """The reference nearest the frame's angle, with its fine offset.

        With `previous_index` (the last frame's match) only references within +-`window`
        of it are compared first (default `search_window`, from `search_window_rad`; at
        least `min_search_window`); if the match found there is not reliable or lies on
        the window's edge, every reference is.

        Args:
            frame: an unwarped frame, the shape and dtype the table was built from.
            previous_index: the previous frame's `ReferenceMatch.index`, or None.
            window: references either side of `previous_index` to compare first.
        Raises:
            ValueError: a frame of another type, shape or dtype; an index out of range.
        """
        patch = self.encoder_patch(frame)
        count = len(self)
        if previous_index is not None:
            if not 0 <= int(previous_index) < count:
                raise ValueError(
                    f"previous_index must be 0..{count - 1} (the table's references), got"
                    f" {previous_index}"
                )
            window = self.search_window if window is None else int(window)
            window = max(window, self.min_search_window)
            if 2 * window + 1 < count:
                candidates = np.arange(previous_index - window, previous_index + window + 1)
                candidates %= count
                match, edge = self._match(patch, candidates, "window")
                if match.reliable and not edge:
                    return match
        return self._match(patch, np.arange(count), "full")[0]

    def background(
        self, match: ReferenceMatch, *, interpolation: int = cv2.INTER_LINEAR
    ) -> np.ndarray:
        """The matched reference image moved `row_offset_px` rows down (sub-pixel), so its
        pattern and markers sit where the frame's would without contact.

        Rows the shift brings in from beyond the image's top or bottom edge repeat the edge
        row (cv2.BORDER_REPLICATE): at most half a reference step, a few rows.
        """
        image = self.images[self._check_index(match.index)]
        if match.row_offset_px == 0.0:
            return image.copy()
        h, w = image.shape[:2]
        shift = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, match.row_offset_px]])
        return cv2.warpAffine(
            image, shift, (w, h), flags=interpolation, borderMode=cv2.BORDER_REPLICATE
        )

    def match_angle_rad(self, match: ReferenceMatch) -> float:
        """The frame's roller angle (same origin and sense as `angle_rad`), in [0, 2 pi)."""
        rows = self.row_position_px[self._check_index(match.index)] + match.row_offset_px
        return float(2 * math.pi * (rows % self.rows_per_turn_px) / self.rows_per_turn_px)

    # --- storage ----------------------------------------------------------------------
    def save(self, path: str | Path, *, compressed: bool = False) -> Path:
        """Write the table to an .npz file (`load` reads it back); returns the path. The
        images are noisy, so compression saves ~20 % for ~30x the time."""
        arrays = {
            "images": self.images,
            "encoder_patches": self.encoder_patches,
            "row_position_px": self.row_position_px,
            "rows_per_turn_px": np.float64(self.rows_per_turn_px),
            "source_frame_index": self.source_frame_index,
            "ink_level_dn": self._ink,
            "coating_level_dn": self._coating,
            "encoder_columns": np.asarray(self.encoder_columns, np.int64),
            "encoder_rows": np.asarray(self.encoder_rows, np.int64),
            "encoder_bits": np.int64(self.encoder_bits),
            "outlier_contrast": np.float64(self.outlier_contrast),
            "min_confidence": np.float64(self.min_confidence),
            "min_visible_fraction": np.float64(self.min_visible_fraction),
            "search_window_rad": np.float64(self.search_window_rad),
        }
        return store.save_npz(path, FILE_FORMAT, arrays, compressed=compressed)

    @classmethod
    def load(
        cls,
        path: str | Path,
        *,
        frame_shape: tuple[int, ...] | None = None,
        encoder_columns: tuple[int, int] | None = None,
    ) -> ReferenceTable:
        """A table saved by `save`.

        Args:
            frame_shape, encoder_columns: what the caller's unwarp produces; if given and
                the table was made for another, loading fails instead of matching garbage.
        Raises:
            FileNotFoundError: there is no such file.
            CalibrationError: not a reference table, another format version, or made for
                another frame shape or band.
        """
        data = store.load_npz(path, FILE_FORMAT)
        table = cls(
            images=data["images"],
            encoder_patches=data["encoder_patches"],
            row_position_px=data["row_position_px"],
            rows_per_turn_px=float(data["rows_per_turn_px"]),
            source_frame_index=data["source_frame_index"],
            ink_level_dn=data["ink_level_dn"],
            coating_level_dn=data["coating_level_dn"],
            encoder_columns=tuple(int(c) for c in data["encoder_columns"]),
            encoder_rows=tuple(int(r) for r in data["encoder_rows"]),
            encoder_bits=int(data["encoder_bits"]),
            outlier_contrast=float(data["outlier_contrast"]),
            min_confidence=float(data["min_confidence"]),
            min_visible_fraction=float(data["min_visible_fraction"]),
            search_window_rad=float(data["search_window_rad"]),
        )
        if frame_shape is not None and tuple(frame_shape) != table.frame_shape:
            raise CalibrationError(
                f"{path} was built for {table.frame_shape} frames, not {tuple(frame_shape)}:"
                " recalibrate with this unwarp"
            )
        if encoder_columns is not None and tuple(encoder_columns) != table.encoder_columns:
            raise CalibrationError(
                f"{path} was built for the encoder band at columns {table.encoder_columns},"
                f" not {tuple(encoder_columns)}: recalibrate with this unwarp"
            )
        return table

    # --- properties -------------------------------------------------------------------
    def __len__(self) -> int:
        return len(self.images)

    @property
    def frame_shape(self) -> tuple[int, ...]:
        return tuple(self.images.shape[1:])

    @property
    def row_step_px(self) -> float:
        """Mean pattern displacement from one reference to the next."""
        return self.rows_per_turn_px / len(self)

    @property
    def nbytes(self) -> int:
        """Memory the table's arrays take."""
        arrays = (
            self.images,
            self.encoder_patches,
            self.row_position_px,
            self.source_frame_index,
            self.step_px,
            self.angle_rad,
            self._ink,
            self._coating,
            self._inverse_contrast,
            self._pooled_patches,
        )
        return sum(a.nbytes for a in arrays)

    # --- internals --------------------------------------------------------------------
    def _match(
        self, patch: np.ndarray, candidates: np.ndarray, searched: str
    ) -> tuple[ReferenceMatch, bool]:
        """The candidate nearest the frame's angle, and whether it lies on the candidates'
        edge (a window's, so the true one may be outside).

        1. Coarse robust distance to every candidate (`_coarse_cost`); the
           `_CANDIDATE_PLACES` best that lie further apart than an alignment reaches
           (different angles) are aligned to the frame (`register`); the least mean
           residual wins and moves to the reference nearest the frame
           (`_nearest_reference`).
        2. The visible band is what the chosen reference explains in long unbroken
           stretches (`_visible_cells`); the confidence compares, there only, its residual
           with the best any other angle does (more than a bar away: the other places,
           and the next best candidates by coarse cost, each at its whole shift).
        """
        tau2 = self.outlier_contrast**2
        cost, coarse_shift = self._coarse_cost(patch, candidates)
        separation = float(self.step_px.max()) + 3.0 + self.bar_pitch_px
        order = np.argsort(cost, kind="stable")
        places: list[tuple[int, int]] = []  # (reference, coarse shift)
        turn = self.rows_per_turn_px
        taken: list[float] = []  # their row positions
        order_rows = self.row_position_px[candidates[order]].tolist()
        for at, rows in zip(order.tolist(), order_rows, strict=True):
            if all(abs((rows - q + turn / 2) % turn - turn / 2) > separation for q in taken):
                places.append((int(candidates[at]), int(coarse_shift[at])))
                taken.append(rows)
                if len(places) == _CANDIDATE_PLACES:
                    break
        # each place at its best whole shift near the coarse one; the winner sub-pixel
        whole = [self._align_whole(patch, index, guess) for index, guess in places]
        winner = int(np.argmin([mean_finite(cells) for _, cells in whole]))
        index, guess = places[winner][0], whole[winner][0]
        offset, cells = self._align(patch, index, range(guess - 1, guess + 2))
        index, offset, cells = self._nearest_reference(patch, index, offset, cells)
        visible = self._visible_cells(cells)
        visible_fraction = float(np.count_nonzero(visible)) / visible.size
        confidence = 0.0
        if visible_fraction > 0:
            # rivals: the places, and the best other candidates by coarse cost, each at its
            # shift, that would put the frame more than a bar from the chosen angle
            frame_rows = self.row_position_px[index] + offset
            rivals = [
                (place, s, other) for (place, _), (s, other) in zip(places, whole, strict=True)
            ]
            implied = self.row_position_px[candidates] + coarse_shift - frame_rows
            elsewhere = order[self._around(implied[order]) > self.bar_pitch_px]
            for at in elsewhere[:_RIVALS]:
                candidate, s = int(candidates[at]), int(coarse_shift[at])
                fixed = self.encoder_patches[candidate]
                rivals.append((candidate, s, whole_shift_cells(patch, fixed, tau2, s)))
            others = [
                mean_finite(other[visible])
                for place, s, other in rivals
                if self._around(self.row_position_px[place] + s - frame_rows) > self.bar_pitch_px
            ]
            second = min(others, default=0.0)  # no rival in a window: no confidence
            if second > 0:
                residual = mean_finite(cells[visible])
                confidence = min(max(1.0 - residual / second, 0.0), 1.0)
        at = np.flatnonzero(candidates == index)
        edge = searched == "window" and (at.size == 0 or at[0] in (0, len(candidates) - 1))
        match = ReferenceMatch(
            index=index,
            confidence=confidence,
            distance=math.sqrt(capped_cost(patch, self.encoder_patches[index], tau2)),
            row_offset_px=float(offset),
            searched=searched,
            reliable=confidence >= self.min_confidence
            and visible_fraction >= self.min_visible_fraction,
            visible_fraction=visible_fraction,
        )
        return match, edge

    def _visible_cells(self, cells: np.ndarray) -> np.ndarray:
        """The band cells the chosen reference explains, given its capped squared
        residuals: rows with fewer than half their cells capped, in unbroken stretches
        longer than any a wrong reference can explain.

        The bars are a maximal-length sequence of order n (2^n - 1 bars): a shifted copy
        agrees with it wherever their sum (mod 2), itself the sequence shifted, is 0, and
        the sequence has no run of more than n - 1 zeros. So a reference a bar or more
        off matches at most n - 1 consecutive bars; stretches of n + 1 bars or more are
        the frame's own, and a contact on the band only shortens or splits them."""
        capped = ~(cells < self.outlier_contrast**2)  # NaN (beyond the reference) counts
        explained = np.add.reduce(capped, axis=1) * 2 < cells.shape[1]
        edges = np.flatnonzero(np.diff(np.concatenate([[0], explained.view(np.int8), [0]])))
        starts, stops = edges[::2], edges[1::2]
        rows = np.zeros(len(cells), bool)
        shortest = (self.encoder_bits.bit_length() + 1) * self.bar_pitch_px
        for start, stop in zip(starts.tolist(), stops.tolist(), strict=True):
            if stop - start >= shortest:
                rows[start:stop] = True
        return rows[:, None] & (cells == cells)

    def _nearest_reference(
        self, patch: np.ndarray, index: int, offset: float, cells: np.ndarray
    ) -> tuple[int, float, np.ndarray]:
        """From an aligned reference to the one nearest the frame: jump to the reference
        whose row position is nearest the frame's (position + offset) while that shrinks
        the offset, then settle a near-tie with a neighbour by aligning to both."""
        for _ in range(4):
            frame_rows = self.row_position_px[index] + offset
            target = int(np.argmin(self._around(self.row_position_px - frame_rows)))
            if target == index:
                break
            guess = offset - self._signed_rows(target, index)
            moved, moved_cells = self._align(patch, target, start_px=guess)
            if abs(moved) >= abs(offset):
                break
            index, offset, cells = target, moved, moved_cells
        for neighbour in ((index + 1) % len(self), (index - 1) % len(self)):
            predicted = offset - self._signed_rows(neighbour, index)
            if abs(predicted) < abs(offset) + _TIE_PX:
                moved, moved_cells = self._align(patch, neighbour, start_px=predicted)
                if abs(moved) < abs(offset):
                    index, offset, cells = neighbour, moved, moved_cells
                break
        return index, offset, cells

    def _coarse_cost(
        self, patch: np.ndarray, candidates: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Each candidate's least capped mean squared difference to the frame on the
        pooled patches (2 rows x 2 bins a cell) over whole shifts two rows apart reaching
        half the widest reference step (so a frame between two references still lines up
        with one to within a row), and the shift that gave it, in rows (the `register`
        convention)."""
        tau2 = np.float32(self.outlier_contrast**2)
        frame = _pool(patch)
        patches = self._pooled_patches[candidates]
        best = np.full(len(candidates), np.inf, np.float32)
        best_shift = np.zeros(len(candidates), np.int64)
        reach = math.ceil(float(self.step_px.max()) / 4)  # pooled rows
        for s in sorted(range(-reach, reach + 1), key=abs):
            # frame row r against reference row r - s
            if s >= 0:
                d = patches[:, : len(frame) - s] - frame[None, s:]
            else:
                d = patches[:, -s:] - frame[None, :s]
            np.square(d, out=d)
            np.minimum(d, tau2, out=d)
            cost = np.add.reduce(d.reshape(len(d), -1), axis=1) / np.float32(d[0].size)
            better = cost < best
            best[better] = cost[better]
            best_shift[better] = 2 * s
        return best, best_shift

    def _align(
        self,
        patch: np.ndarray,
        index: int,
        shifts: range | None = None,
        *,
        start_px: float | None = None,
    ) -> tuple[float, np.ndarray]:
        """`register` of the frame's patch to reference `index`."""
        tau2 = self.outlier_contrast**2
        return register(patch, self.encoder_patches[index], tau2, shifts, start_px=start_px)

    def _align_whole(self, patch: np.ndarray, index: int, guess: int) -> tuple[int, np.ndarray]:
        """The best whole shift within a row of `guess` of the frame's patch to reference
        `index`, and its capped squared differences."""
        tau2 = self.outlier_contrast**2
        fixed = self.encoder_patches[index]
        s, _ = register_whole(patch, fixed, tau2, range(guess - 1, guess + 2))
        return s, whole_shift_cells(patch, fixed, tau2, s)

    def _signed_rows(self, index: int, origin: int) -> float:
        """Row position of reference `index` minus that of `origin`, the short way round."""
        turn = self.rows_per_turn_px
        delta = self.row_position_px[index] - self.row_position_px[origin]
        return float((delta + turn / 2) % turn - turn / 2)

    def _row_distance(self, positions: np.ndarray, origin: int) -> np.ndarray:
        """|row position - that of reference `origin`|, the short way round the turn."""
        return self._around(positions - self.row_position_px[origin])

    def _around(self, delta_px):
        """|delta| in rows of pattern, the short way round the turn."""
        turn = self.rows_per_turn_px
        return np.abs((delta_px + turn / 2) % turn - turn / 2)

    def _check_index(self, index: int) -> int:
        if not 0 <= int(index) < len(self):
            raise ValueError(f"reference index must be 0..{len(self) - 1}, got {index}")
        return int(index)

    def _check_frame(self, frame: np.ndarray) -> None:
        if not isinstance(frame, np.ndarray):
            raise ValueError(f"frame must be a numpy array, got {type(frame).__name__}")
        if frame.dtype != np.uint8:
            raise ValueError(f"frame must be uint8 (an unwarped camera frame), got {frame.dtype}")
        if frame.shape != self.frame_shape:
            raise ValueError(
                f"frame has shape {frame.shape}; this table was built for {self.frame_shape}"
                " frames (another unwarp or camera?)"
            )

    def _check(self) -> None:
        count = len(self.images)
        if self.images.dtype != np.uint8 or self.images.ndim not in (3, 4) or count < 8:
            raise ValueError("images must be M x H x W (x C) uint8, M >= 8")
        rows = self.encoder_rows[1] - self.encoder_rows[0]
        expected = (count, rows, len(self._bin_starts))
        if self.encoder_patches.shape != expected:
            raise ValueError(
                f"encoder_patches have shape {self.encoder_patches.shape}, expected {expected}"
            )
        if self._ink.shape != expected[1:] or self._coating.shape != expected[1:]:
            raise ValueError("the flat field does not match the encoder patches")
        if self.row_position_px.shape != (count,) or self.source_frame_index.shape != (count,):
            raise ValueError("row_position_px and source_frame_index need one entry a reference")
        if not np.all(np.diff(self.row_position_px) > 0) or not (
            0 <= self.row_position_px[-1] < self.rows_per_turn_px
        ):
            raise ValueError("row positions must increase within one turn")


# --- the encoder patch --------------------------------------------------------------------
def _bin_starts(columns: tuple[int, int], bins: int) -> np.ndarray:
    """First column (relative to the band) of each of `bins` near-equal column bins."""
    width = columns[1] - columns[0]
    return np.round(np.arange(bins) * width / bins).astype(np.intp)


def _band_cells(
    frame: np.ndarray, columns: tuple[int, int], rows: tuple[int, int], starts: np.ndarray
) -> np.ndarray:
    """Mean DN of the band's (row, column bin) cells, channels averaged: rows x bins."""
    band = frame[rows[0] : rows[1], columns[0] : columns[1]]
    if band.ndim == 3 and band.dtype == np.uint8:
        # the channel sum is exact in 16 bits; float32 / 3 is then what .mean(axis=2) gives
        total = band[..., 0].astype(np.uint16) + band[..., 1] + band[..., 2]
        band = total.astype(np.float32) / np.float32(band.shape[2])
    else:
        band = band.astype(np.float32)
        if band.ndim == 3:
            band = band.mean(axis=2)
    sums = np.add.reduceat(band, starts, axis=1)
    widths = np.diff(starts, append=columns[1] - columns[0]).astype(np.float32)
    return sums / widths


def measure_marker_geometry(table: ReferenceTable, region: np.ndarray) -> MarkerGeometry:
    """The gel's marker size, pitch and darkness (`markers.measure_geometry`), measured in
    a few of the table's no-contact references spread over the turn.

    Args:
        region: H x W bool, where the references show gel (e.g. `roller_print.gel_region`).
    Raises:
        ValueError: the references show no lattice of markers in `region`.
    """
    step = max(1, len(table) // _GEOMETRY_REFERENCES)
    images = [table.images[k] for k in range(0, len(table), step)][:_GEOMETRY_REFERENCES]
    try:
        return measure_geometry(images, mask=region)
    except ValueError as error:
        raise ValueError(f"the reference frames' markers cannot be measured: {error}") from None


# --- 1-D registration along rows ----------------------------------------------------------
def _pool(patches: np.ndarray) -> np.ndarray:
    """Patches (..., rows, bins) averaged over pairs of rows and pairs of bins."""
    rows, bins = patches.shape[-2:]
    pairs = patches[..., : rows - rows % 2, :].reshape(*patches.shape[:-2], rows // 2, 2, bins)
    if patches.dtype == np.float32 and bins % 2 == 0:
        # what .mean(axis=-2) and reduceat over pairs of bins give: sums of two, halved
        pooled = (pairs[..., 0, :] + pairs[..., 1, :]) / np.float32(2)
        return (pooled[..., 0::2] + pooled[..., 1::2]) / np.float32(2)
    pooled = pairs.mean(axis=-2)
    starts = np.arange(0, bins, 2)
    widths = np.diff(starts, append=bins).astype(np.float32)
    return (np.add.reduceat(pooled, starts, axis=-1) / widths).astype(np.float32)


def _check_frames(frames: Sequence[np.ndarray] | np.ndarray) -> Sequence[np.ndarray]:
    """The frames, checked (not copied: a slow roll's frames can be hundreds of MB)."""
    if isinstance(frames, np.ndarray) and frames.ndim not in (3, 4):
        raise ValueError(f"frames must be N x H x W or N x H x W x 3, got shape {frames.shape}")
    frames = frames if isinstance(frames, np.ndarray) else list(frames)
    if len(frames) < 16:
        raise ValueError(
            f"{len(frames)} frames are too few for a calibration roll (a turn at 1-2 deg a"
            " frame is 180-360)"
        )
    first = frames[0]
    for k, f in enumerate(frames):
        if not isinstance(f, np.ndarray):
            raise ValueError(f"frame {k} is a {type(f).__name__}, not a numpy array")
        if f.dtype != np.uint8:
            raise ValueError(
                f"frames must be uint8 (unwarped camera frames), frame {k} is {f.dtype}"
            )
        if f.shape != first.shape:
            raise ValueError(
                f"frame {k} has shape {f.shape}, frame 0 {first.shape}: all frames of a roll"
                " must share one unwarp"
            )
    if first.ndim not in (2, 3) or (first.ndim == 3 and first.shape[2] != 3):
        raise ValueError(f"frames must be H x W or H x W x 3, got {first.shape}")
    return frames


def _check_encoder_bits(encoder_bits: int) -> int:
    bits = int(encoder_bits)
    if bits < 7 or (bits + 1) & bits:
        raise ValueError(
            f"encoder_bits must be 2^n - 1 >= 7 (a maximal-length sequence), got {encoder_bits}"
        )
    return bits


def _check_range(name: str, value: tuple[int, int], size: int) -> tuple[int, int]:
    try:
        start, stop = (int(v) for v in value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be (start, stop) pixel indices, got {value!r}") from None
    if not 0 <= start < stop <= size:
        raise ValueError(f"{name} {value!r} must satisfy 0 <= start < stop <= {size}")
    return start, stop
