"""The gel's marker geometry (size, pitch, darkness), measured from no-contact frames at
calibration and stored with it, so that detection and tracking need no hand-set
parameters on a gel with other markers or an image at another scale."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from trrg_bt.sensors.calibration import store
from trrg_bt.sensors.markers.detection import (
    BACKGROUND_PER_DIAMETER,
    DEFAULT_MAX_ELONGATION,
    DEFAULT_MIN_FILL,
    blob_centres,
    checked_image,
    darkness_image,
    settings_for_markers,
    summed_channels,
)

# The scale search of `measure_geometry`.
_TRIAL_DIAMETERS_PX = 1.5 * 1.3 ** np.arange(16)  # 1.5-78 px
_TRIAL_DARKNESS = 0.36  # with settings 1/3 of it: pixels 0.12 dark
_MIN_MEASURED_MARKERS = 8
_LATTICE_TOLERANCE = 0.25  # a marker whose nearest neighbour is this near the median pitch

FILE_FORMAT = store.FileFormat("marker geometry", 1, ("diameter_px", "pitch_px", "darkness"))


@dataclass(frozen=True)
class MarkerGeometry:
    """How a gel's markers look in its unwarped images: what `measure_geometry` learns from
    no-contact frames at calibration, and what detection and tracking are set from, so
    that a gel with other markers (size, pitch, ink) or an image at another scale needs no
    hand-set parameters.

    Attributes:
        diameter_px: a marker's width where it is half as dark as at its centre (median).
        pitch_px: the distance from a marker to the nearest other one (median).
        darkness: 1 - I / B at a marker's centre, with B the gel around it (median; ~0.9
            for black ink on the gray coating, less where the ink is thin or blurred).
    """

    diameter_px: float
    pitch_px: float
    darkness: float

    def __post_init__(self) -> None:
        values = (self.diameter_px, self.pitch_px, self.darkness)
        if not all(math.isfinite(v) for v in values):
            raise ValueError(f"marker geometry must be finite, got {values}")
        if not 0 < self.diameter_px < self.pitch_px:
            raise ValueError(
                f"marker diameter {self.diameter_px:g} px must be > 0 and under the pitch"
                f" {self.pitch_px:g} px"
            )
        if not 0 < self.darkness <= 1:
            raise ValueError(f"marker darkness must be in (0, 1], got {self.darkness:g}")

    def detection_settings(self) -> dict[str, float]:
        """`detect`'s settings for these markers: a closing 2.7 diameters wide, blob areas
        from a quarter to 3.6 x a marker's disc, a third of its darkness (on this hand's
        gel, 5.5 px markers 0.92 dark, within 4 % of the DEFAULT_ settings)."""
        return settings_for_markers(self.diameter_px, self.darkness)

    def save(self, path: str | Path) -> Path:
        return store.save_json(path, FILE_FORMAT, asdict(self))

    @classmethod
    def load(cls, path: str | Path) -> MarkerGeometry:
        """Reads a file written by `save`.

        Raises:
            FileNotFoundError: no such file.
            CalibrationError: not a marker geometry file, another format version, or
                values no gel has.
        """
        data = store.load_json(path, FILE_FORMAT)
        try:
            return cls(*(float(data[name]) for name in FILE_FORMAT.fields))
        except (TypeError, ValueError) as error:
            raise store.CalibrationError(f"{path}: {error}") from None


def measure_geometry(
    images: np.ndarray | list[np.ndarray], *, mask: np.ndarray | None = None
) -> MarkerGeometry:
    """The markers' size, pitch and darkness in unwarped no-contact frames of one gel.

    The scale is found first: detection is tried with settings for a series of marker
    diameters (1.5-78 px, at a low darkness), and the diameter whose detections form the
    most regular lattice (nearest neighbours within 25 % of their median distance) is taken
    as a first guess. The markers found with it then give the measures: the darkness at
    each centre, the disc of pixels at least half that dark, the nearest-neighbour
    distances; medians over every frame, measured once more with the closing the first
    measure sets.

    Args:
        images: one frame (H x W x 3 or H x W) or several of the same shape (e.g. a few
            references spread over a turn).
        mask: H x W bool, where the gel is (without the encoder band); None: everywhere.

    Raises:
        ValueError: images of the wrong shape, or no lattice of markers found in them.
    """
    frames = [images] if isinstance(images, np.ndarray) and images.ndim <= 3 else list(images)
    if not frames:
        raise ValueError("measure_geometry needs at least one image")
    checked = []
    for frame in frames:
        frame, frame_mask = checked_image(frame, mask, 3)
        if frame.size == 0:
            raise ValueError("measure_geometry needs non-empty images")
        checked.append((summed_channels(frame), frame_mask))
    gray, first_mask = checked[0]
    counts = []
    for diameter in _TRIAL_DIAMETERS_PX:
        if diameter * BACKGROUND_PER_DIAMETER > min(gray.shape) / 2:
            break
        settings = settings_for_markers(float(diameter), _TRIAL_DARKNESS)
        counts.append(_lattice_count(_detect_gray(gray, settings, first_mask)))
    if not counts or max(counts) < _MIN_MEASURED_MARKERS:
        raise ValueError(
            f"no lattice of markers found in the image (at most {max(counts, default=0)}"
            " regular dark dots at any trial size): is the gel in view and lit, and the mask"
            " on the gel?"
        )
    plateau = np.flatnonzero(np.asarray(counts) >= 0.8 * max(counts))
    diameter = float(_TRIAL_DIAMETERS_PX[int(np.median(plateau))])
    geometry = None
    for _ in range(2):
        diameters, pitches, darkness = [], [], []
        settings = settings_for_markers(diameter, _TRIAL_DARKNESS)
        for frame_gray, frame_mask in checked:
            dark = darkness_image(frame_gray, int(settings["background_px"]))
            centres = blob_centres(
                dark, settings, DEFAULT_MAX_ELONGATION, DEFAULT_MIN_FILL, frame_mask, True
            )
            if len(centres) < 2:
                continue
            peak, width = _marker_profiles(dark, centres, diameter)
            darkness.append(peak)
            diameters.append(width)
            pitches.append(cKDTree(centres).query(centres, k=2)[0][:, 1])
        if not diameters:
            break
        diameter = float(np.median(np.concatenate(diameters)))
        pitch = float(np.median(np.concatenate(pitches)))
        measured = float(np.clip(np.median(np.concatenate(darkness)), 1e-3, 1.0))
        geometry = MarkerGeometry(diameter, max(pitch, 1.01 * diameter), measured)
    if geometry is None:
        raise ValueError("no markers found in the image to measure")
    return geometry


def _detect_gray(gray, settings, mask) -> np.ndarray:
    dark = darkness_image(gray, int(settings["background_px"]))
    return blob_centres(dark, settings, DEFAULT_MAX_ELONGATION, DEFAULT_MIN_FILL, mask, True)


def _lattice_count(centres: np.ndarray) -> int:
    """How many detections have their nearest neighbour near the median such distance."""
    if len(centres) < 3:
        return 0
    nearest = cKDTree(centres).query(centres, k=2)[0][:, 1]
    typical = float(np.median(nearest))
    return int(np.count_nonzero(np.abs(nearest - typical) <= _LATTICE_TOLERANCE * typical))


def _marker_profiles(darkness, centres, diameter_px):
    """Each marker's darkness at its centre (the 3 x 3 mean) and its width: the diameter of
    a disc of the pixels within one guessed diameter that are at least half that dark."""
    height, width = darkness.shape
    reach = max(2, math.ceil(diameter_px))
    offset = np.arange(-reach, reach + 1)
    d_row, d_col = np.meshgrid(offset, offset, indexing="ij")
    inside = (d_row**2 + d_col**2 <= reach**2).ravel()
    d_row, d_col = d_row.ravel()[inside], d_col.ravel()[inside]
    row = np.rint(centres[:, 1]).astype(np.int64)
    col = np.rint(centres[:, 0]).astype(np.int64)
    rows = np.clip(row[:, None] + d_row, 0, height - 1)
    cols = np.clip(col[:, None] + d_col, 0, width - 1)
    patch = darkness[rows, cols]
    near = (np.abs(d_row) <= 1) & (np.abs(d_col) <= 1)
    peak = patch[:, near].mean(axis=1)
    area = np.count_nonzero(patch >= 0.5 * peak[:, None], axis=1)
    return peak, 2.0 * np.sqrt(area / math.pi)
