"""The marker stage of the tactile pipeline: the gel's black markers found in an unwarped
tactile image, and each reference-frame marker matched to where it is in the current frame.

Shear is read from the marker displacement field. While a roller turns, markers leave and
enter the image every frame, so matching each marker to its nearest neighbour breaks down at
large motion and at the edges. `track` is the Random Optimization matcher of the TRRG paper
(section "Marker Tracking"); `track_nearest` the nearest-neighbour matcher it is compared
with; `detect` finds the markers, set from the gel's `MarkerGeometry` (size, pitch,
darkness) that `measure_geometry` learns from no-contact frames at calibration;
`reference_markers` prepares a reference frame that many frames are matched against.
numpy, scipy and OpenCV only; no state (the sampler reuses its lookup tables between calls,
one set per thread, and leaves them empty), no runner needed.

Coordinates are pixels, (col, row) = (x, y), pixel centres at integer coordinates.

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
import threading
from dataclasses import asdict, dataclass, field
from pathlib import Path

import cv2
import numpy as np
from scipy.spatial import cKDTree
from scipy.special import expit

from trrg_bt.sensors.calibration import store

# Detection defaults, for unwarped images at 8 px/mm: markers 0.7 mm across (~5.6 px,
# ~25 px of area), 2 mm apart (~16 px); encoder bars 0.8 mm x 3.5 mm (~180 px).
DEFAULT_MIN_AREA_PX = 6
DEFAULT_MAX_AREA_PX = 90
DEFAULT_DARKNESS_THRESHOLD = 0.3
DEFAULT_BACKGROUND_PX = 15
DEFAULT_MAX_ELONGATION = 2.0
DEFAULT_MIN_FILL = 0.45

# Detection settings from a measured geometry (`MarkerGeometry.detection_settings`).
_MIN_BLOB_PX = 2  # fewer pixels above the threshold: noise, whatever the markers' size
_MIN_AREA_PER_DISC = 0.25
_MAX_AREA_PER_DISC = 3.6
_THRESHOLD_PER_DARKNESS = 1 / 3
_BACKGROUND_PER_DIAMETER = 2.7
# Measuring the geometry: trial diameters (a geometric series; each trial's area range
# spans over 3 steps), the darkness a trial detects at, the markers it needs.
_TRIAL_DIAMETERS_PX = 1.5 * 1.3 ** np.arange(16)  # 1.5-78 px
_TRIAL_DARKNESS = 0.36  # with settings 1/3 of it: pixels 0.12 dark
_MIN_MEASURED_MARKERS = 8
_LATTICE_TOLERANCE = 0.25  # a marker whose nearest neighbour is this near the median pitch

FILE_FORMAT = store.FileFormat("marker geometry", 1, ("diameter_px", "pitch_px", "darkness"))

# Tracking defaults.
DEFAULT_THRESHOLD_PX = 6.0
DEFAULT_K_MISMATCH = 20.0
DEFAULT_SAMPLES = 200
DEFAULT_MAX_CANDIDATES = 4
SEARCH_MARGIN_PX = 8.0  # candidates farther than T + this have p_ij < 3.4e-4: left out
NEIGHBOUR_RADIUS_PER_SPACING = 1.3  # 4-neighbours of a square grid, not the diagonals
PRIORS = ("affine", "translation", "none")

_MIN_LIT = 0.03  # local brightness below this share of the brightest: not lit gel
_HALF_SIZE_BACKGROUNDS = 4  # images this many closings across get B at half resolution
_DENSE_DRAW_ABOVE = 0.1  # markers this likely to differ from the mode are drawn densely
_MAX_CONFLICT_ROUNDS = 32
_PRIOR_SUBSET = 64  # reference markers the motion prior is fitted to
_SHIFT_EXPLAINS = 0.9  # of the prior pairs: the shift is taken without trying triples
_PRIOR_ROUNDS = 3  # rounds of matching the subset again around the affine fit, at most
_NOBODY = np.iinfo(np.int64).max  # "no marker yet" in the first-claimant table
# Triples of prior pairs for the consensus fit (indices taken modulo the number of pairs).
_TRIPLES = np.random.default_rng(20240917).integers(0, 1 << 20, (24, 3))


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


# --------------------------------------------------------------------------- detection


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
        return _detection_settings(self.diameter_px, self.darkness)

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


def _detection_settings(diameter_px: float, darkness: float) -> dict[str, float]:
    disc_px = math.pi / 4 * diameter_px**2
    return {
        "min_area_px": max(_MIN_BLOB_PX, _MIN_AREA_PER_DISC * disc_px),
        "max_area_px": _MAX_AREA_PER_DISC * disc_px,
        "darkness_threshold": darkness * _THRESHOLD_PER_DARKNESS,
        "background_px": max(3, round(_BACKGROUND_PER_DIAMETER * diameter_px) | 1),
    }


def detect(
    image: np.ndarray,
    *,
    geometry: MarkerGeometry | None = None,
    min_area_px: float | None = None,
    max_area_px: float | None = None,
    darkness_threshold: float | None = None,
    background_px: int | None = None,
    max_elongation: float = DEFAULT_MAX_ELONGATION,
    min_fill: float = DEFAULT_MIN_FILL,
    mask: np.ndarray | None = None,
    reject_border: bool = True,
) -> np.ndarray:
    """Sub-pixel centres of the dark round markers in an unwarped tactile image.

    Each pixel's darkness is 1 - I / B, with I the summed channels and B the local gel
    brightness: a square morphological closing wider than a marker (it fills them in), so
    the coloured light gradients and indentation shading divide out. Pixels darker than
    `darkness_threshold` are grouped into 8-connected blobs; blobs with the wrong area, too
    elongated (second moments) or filling too little of their box are dropped (encoder
    bars, creases, noise), and so are blobs touching the image edge or the edge of the
    mask (their centre would be biased). Each kept blob's centre is the darkness-weighted
    mean over the blob grown by one pixel.

    Args:
        image: H x W x 3 RGB (or BGR: channels are summed) or H x W gray, any scale
            (uint8, uint16 or float).
        geometry: the gel's markers as calibration measured them; the four settings below
            that are not given come from it (`MarkerGeometry.detection_settings`), or, with
            no geometry, from this hand's markers (the DEFAULT_ constants: 0.7 mm at 8 px/mm).
        min_area_px, max_area_px: blob area range in pixels above the threshold.
        darkness_threshold: 0..1; marker ink is ~0.9 dark against the coating.
        background_px: closing diameter; must exceed the marker diameter.
        max_elongation: largest ratio of the blob's principal axes.
        min_fill: smallest blob area / bounding-box area (a disc fills 0.79).
        mask: H x W bool, where to look (True = look); None looks everywhere.
        reject_border: drop blobs that touch the image edge or the mask's edge.

    Returns:
        (N, 2) float64 (col, row) centres, in raster order of each blob's first pixel.

    Raises:
        ValueError: if the image has the wrong shape, holds NaN or inf, or the mask does
            not match it.
    """
    settings = _settings(geometry, min_area_px, max_area_px, darkness_threshold, background_px)
    image, mask = _checked_image(image, mask, settings["background_px"])
    if image.size == 0:
        return np.zeros((0, 2))
    darkness = _darkness(_summed_channels(image), int(settings["background_px"]))
    return _blob_centres(darkness, settings, max_elongation, min_fill, mask, reject_border)


def _settings(geometry, min_area_px, max_area_px, darkness_threshold, background_px) -> dict:
    """The detection settings given, the rest from the geometry (or the defaults)."""
    if geometry is None:
        base = {
            "min_area_px": DEFAULT_MIN_AREA_PX,
            "max_area_px": DEFAULT_MAX_AREA_PX,
            "darkness_threshold": DEFAULT_DARKNESS_THRESHOLD,
            "background_px": DEFAULT_BACKGROUND_PX,
        }
    else:
        base = geometry.detection_settings()
    given = {
        "min_area_px": min_area_px,
        "max_area_px": max_area_px,
        "darkness_threshold": darkness_threshold,
        "background_px": background_px,
    }
    return {key: base[key] if value is None else value for key, value in given.items()}


def _checked_image(image, mask, background_px):
    image = np.asarray(image)
    if image.ndim == 3 and image.shape[2] == 1:
        image = image[..., 0]
    if image.ndim not in (2, 3) or (image.ndim == 3 and image.shape[2] != 3):
        raise ValueError(f"image must be H x W x 3 or H x W, got shape {image.shape}")
    if image.size == 0:
        return image, mask
    if image.dtype.kind == "f" and not np.all(np.isfinite(image)):
        raise ValueError("image holds NaN or inf pixels; detect() needs finite intensities")
    if image.dtype not in (np.uint8, np.uint16, np.float32, np.float64):
        image = image.astype(np.float32)
    if background_px < 3:
        raise ValueError(f"background_px must be >= 3, got {background_px}")
    if mask is not None:
        mask = np.asarray(mask, dtype=bool)
        if mask.shape != image.shape[:2]:
            raise ValueError(f"mask shape {mask.shape} does not match image {image.shape[:2]}")
    return image, mask


def _blob_centres(darkness, settings, max_elongation, min_fill, mask, reject_border):
    """The kept blobs' darkness-weighted centres (detect's second half)."""
    height, width = darkness.shape
    min_area_px, max_area_px = settings["min_area_px"], settings["max_area_px"]
    binary = darkness > settings["darkness_threshold"]
    if mask is not None:
        binary &= mask
    # 16-bit labels when they cannot run out (8-connected blobs are at least 2 px apart)
    small = ((height + 1) // 2) * ((width + 1) // 2) < np.iinfo(np.uint16).max
    n_labels, labels, stats, centroids = cv2.connectedComponentsWithStats(
        binary.view(np.uint8), connectivity=8, ltype=cv2.CV_16U if small else cv2.CV_32S
    )
    left, top = stats[:, cv2.CC_STAT_LEFT], stats[:, cv2.CC_STAT_TOP]
    box_w, box_h = stats[:, cv2.CC_STAT_WIDTH], stats[:, cv2.CC_STAT_HEIGHT]
    area = stats[:, cv2.CC_STAT_AREA]
    keep = (area >= min_area_px) & (area <= max_area_px) & (area >= min_fill * box_w * box_h)
    pixel = np.flatnonzero(binary)
    label = labels.ravel()[pixel]
    if reject_border:
        keep &= (left > 0) & (top > 0) & (left + box_w < width) & (top + box_h < height)
        if mask is not None:  # and those the mask cuts (pixels on its rim)
            inner = cv2.erode(mask.view(np.uint8), np.ones((3, 3), np.uint8))
            keep[label[inner.ravel()[pixel] == 0]] = False
    keep[0] = False  # the background
    if not keep.any():
        return np.zeros((0, 2))

    # Shape: the blob's second moments.
    row = pixel // width
    col = (pixel - row * width).astype(np.float64)
    row = row.astype(np.float64)
    count = np.maximum(area, 1).astype(np.float64)
    mean_x, mean_y = centroids[:, 0], centroids[:, 1]  # the blobs' mean col and row
    var_x = np.bincount(label, col * col, n_labels) / count - mean_x**2
    var_y = np.bincount(label, row * row, n_labels) / count - mean_y**2
    cov = np.bincount(label, col * row, n_labels) / count - mean_x * mean_y
    half_gap = np.sqrt(((var_x - var_y) / 2) ** 2 + cov**2)
    major = (var_x + var_y) / 2 + half_gap
    minor = np.maximum((var_x + var_y) / 2 - half_gap, 1e-3)
    keep &= major <= max_elongation**2 * minor
    if not keep.any():
        return np.zeros((0, 2))

    # Centre: darkness-weighted over the kept blobs grown by one pixel (where two grown
    # blobs meet, the later label takes the pixel).
    kept_labels = np.zeros(labels.shape, np.uint16 if small else np.float32)
    kept_labels.ravel()[pixel] = np.where(keep[label], label, 0)
    grown = cv2.dilate(kept_labels, np.ones((3, 3), np.uint8)).ravel()
    pixel = np.flatnonzero(grown != 0)
    label = grown[pixel].astype(np.int64)
    weight = np.clip(darkness.ravel()[pixel], 0.0, 1.0).astype(np.float64)
    row = pixel // width
    col = pixel - row * width
    total = np.bincount(label, weight, n_labels)
    centre_x = np.bincount(label, weight * col, n_labels)
    centre_y = np.bincount(label, weight * row, n_labels)
    kept = np.flatnonzero(keep & (total > 0))
    return np.column_stack([centre_x[kept] / total[kept], centre_y[kept] / total[kept]])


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
        frame, frame_mask = _checked_image(frame, mask, 3)
        if frame.size == 0:
            raise ValueError("measure_geometry needs non-empty images")
        checked.append((_summed_channels(frame), frame_mask))
    gray, first_mask = checked[0]
    counts = []
    for diameter in _TRIAL_DIAMETERS_PX:
        if diameter * _BACKGROUND_PER_DIAMETER > min(gray.shape) / 2:
            break
        settings = _detection_settings(float(diameter), _TRIAL_DARKNESS)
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
        settings = _detection_settings(diameter, _TRIAL_DARKNESS)
        for frame_gray, frame_mask in checked:
            dark = _darkness(frame_gray, int(settings["background_px"]))
            centres = _blob_centres(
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
    dark = _darkness(gray, int(settings["background_px"]))
    return _blob_centres(dark, settings, DEFAULT_MAX_ELONGATION, DEFAULT_MIN_FILL, mask, True)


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


def _summed_channels(image: np.ndarray) -> np.ndarray:
    """The channels' sum (or the gray image) as float32."""
    if image.ndim == 2:
        return image.astype(np.float32)
    if image.dtype == np.uint8:  # sums of small integers: exact whatever the order
        first, second, third = cv2.split(image)
        return cv2.add(cv2.add(first, second, dtype=cv2.CV_32F), third, dtype=cv2.CV_32F)
    gray = cv2.add(image[..., 0], image[..., 1], dtype=cv2.CV_32F)
    return cv2.add(gray, image[..., 2].astype(np.float32), dtype=cv2.CV_32F)


def _darkness(gray: np.ndarray, background_px: int) -> np.ndarray:
    """1 - I / B with B the closing of the lightly smoothed image (markers filled in),
    blurred; 0 where B is unlit.

    B is smooth on the scale of a marker, so on images much larger than the closing it is
    worked out at half resolution (2 x 2 means, the closing and blur halved) and brought
    back bilinearly: marker centres move by ~0.002 px (median; under 0.1 px), at a
    quarter of the cost.
    """
    height, width = gray.shape
    if min(height, width) >= _HALF_SIZE_BACKGROUNDS * background_px:
        background = _half_resolution_background(gray, background_px)
    else:
        kernel = np.ones((background_px, background_px), np.uint8)  # square: separable
        smooth = cv2.GaussianBlur(gray, (0, 0), 1.0)
        background = cv2.morphologyEx(smooth, cv2.MORPH_CLOSE, kernel)
        background = cv2.GaussianBlur(background, (0, 0), background_px / 6)
    unlit = cv2.compare(background, _MIN_LIT * float(background.max()), cv2.CMP_LE)
    darkness = cv2.subtract(1.0, cv2.divide(gray, background))
    darkness[unlit.view(bool)] = 0.0
    return darkness


def _half_resolution_background(gray: np.ndarray, background_px: int) -> np.ndarray:
    """`_darkness`'s B from the image's 2 x 2 means (an odd last row or column repeats the
    one before it)."""
    height, width = gray.shape
    even = (height - height % 2, width - width % 2)
    small = cv2.resize(
        gray[: even[0], : even[1]], (even[1] // 2, even[0] // 2), interpolation=cv2.INTER_AREA
    )
    small = cv2.GaussianBlur(small, (0, 0), 0.5)
    size = background_px // 2 | 1
    small = cv2.morphologyEx(small, cv2.MORPH_CLOSE, np.ones((size, size), np.uint8))
    small = cv2.GaussianBlur(small, (0, 0), background_px / 12)
    background = cv2.resize(small, (even[1], even[0]), interpolation=cv2.INTER_LINEAR)
    if even != (height, width):
        background = cv2.copyMakeBorder(
            background, 0, height - even[0], 0, width - even[1], cv2.BORDER_REPLICATE
        )
    return background


# --------------------------------------------------------------------------- tracking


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
    ref = _points("reference_xy", reference_xy)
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
    ref_c = _complex(ref)
    length = np.abs(ref_c[pairs[:, 0]] - ref_c[pairs[:, 1]])
    nearest = np.full(n, np.inf)
    np.minimum.at(nearest, pairs.ravel(), np.repeat(length, 2))
    if np.count_nonzero(np.isfinite(nearest)) < 0.5 * n:  # far from a lattice: ask the tree
        nearest = tree.query(ref, k=2)[0][:, 1]
    spacing = _median(nearest[np.isfinite(nearest)])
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
    cur = _points("current_xy", current_xy)
    _check_track_settings(threshold_px, k_mismatch, samples, max_candidates, prior)
    search = threshold_px + SEARCH_MARGIN_PX if search_radius_px is None else search_radius_px
    if not search > 0:
        raise ValueError(f"search_radius_px must be > 0, got {search_radius_px}")
    n_ref, n_cur = len(ref), len(cur)
    if n_ref == 0:
        return _empty_track()
    ref_c, cur_c = _complex(ref.xy), _complex(cur)
    if n_cur == 0:
        return _assemble(ref, ref_c, cur_c, np.full(n_ref, -1), k_mismatch, np.zeros(n_ref))

    tree = cKDTree(cur, balanced_tree=False, compact_nodes=False)  # built for a few queries
    predicted = ref_c
    if prior != "none" and ref.spacing_px > 0:
        predicted = _motion_prior(ref, ref_c, cur, cur_c, tree, prior)
    n_cand = int(max_candidates)
    dist, cand = tree.query(
        _pairs(predicted),
        k=min(n_cand, n_cur),
        distance_upper_bound=search,
    )
    weight = np.zeros((n_ref, n_cand + 1))
    weight[:, : min(n_cand, n_cur)] = expit(threshold_px - dist.reshape(n_ref, -1))
    weight[:, n_cand] = expit(-threshold_px)
    cand_ext = np.full((n_ref, n_cand + 1), n_cur, dtype=np.int64)
    cand_ext[:, : min(n_cand, n_cur)] = cand.reshape(n_ref, -1)
    problem = _Problem(
        ref=ref,
        ref_c=ref_c,
        cur_c=cur_c,
        cand_ext=cand_ext,
        probability=weight / weight.sum(axis=1, keepdims=True),
        prior_c=predicted - ref_c,
        k_mismatch=float(k_mismatch),
    )
    match = _random_optimization(problem, int(samples), np.random.default_rng(seed))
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
    cur = _points("current_xy", current_xy)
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
    ref_c = _complex(ref.xy)
    return _assemble(ref, ref_c, _complex(cur), match, k_mismatch, np.zeros(len(ref)))


# ----------------------------------------------------------------- tracking internals


@dataclass(frozen=True)
class _Problem:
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


def _points(name: str, xy) -> np.ndarray:
    points = np.ascontiguousarray(xy, dtype=np.float64)  # C order: `_complex` views it
    if points.size == 0:
        return np.zeros((0, 2))
    if points.ndim != 2 or points.shape[1] != 2:
        raise ValueError(f"{name} must be an (N, 2) array of (col, row) px, got {points.shape}")
    if np.isfinite(points).all():
        return points
    bad = ~np.isfinite(points).all(axis=1)
    if bad.any():
        row = int(np.flatnonzero(bad)[0])
        raise ValueError(
            f"{name} has {int(bad.sum())} non-finite point(s), first at row {row}:"
            f" {points[row].tolist()}; leave undetected markers out instead of passing NaN"
        )
    return points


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


def _complex(xy: np.ndarray) -> np.ndarray:
    """(n, 2) points as n complex numbers (a view where the points are C-ordered float64)."""
    if xy.dtype == np.float64 and xy.flags.c_contiguous:
        return xy.view(np.complex128)[:, 0]
    return xy[:, 0] + 1j * xy[:, 1]


def _pairs(values: np.ndarray) -> np.ndarray:
    """n complex numbers as (n, 2) points (a copy: results must not share memory)."""
    return np.ascontiguousarray(values, dtype=np.complex128).view(np.float64).reshape(-1, 2).copy()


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


def _motion_prior(ref: ReferenceMarkers, ref_c, cur, cur_c, tree, prior) -> np.ndarray:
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
    shift = complex(_median(moved.real[agree]), _median(moved.imag[agree]))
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
        _, nearest = tree.query(_pairs(predicted), k=1, distance_upper_bound=gate)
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
        complex(_median(offset.real[sector == k]), _median(offset.imag[sector == k]))
        for k in np.flatnonzero(count >= 0.1 * len(offset))
    ]
    ref.grid_steps.append(steps)
    return steps


def _median(values: np.ndarray) -> float:
    """np.median of a small 1-D array, without its overhead."""
    ordered = np.sort(values)
    n = len(ordered)
    return float(ordered[(n - 1) // 2] + ordered[n // 2]) / 2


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


def _fill(disp: np.ndarray, matched: np.ndarray, neighbours: np.ndarray, prior_c) -> np.ndarray:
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


def _assemble(ref: ReferenceMarkers, ref_c, cur_c, match, k_mismatch, prior_c) -> MarkerTrack:
    match = np.asarray(match, dtype=np.int64)
    matched = match >= 0
    disp = np.where(matched, cur_c[np.maximum(match, 0)] if len(cur_c) else 0, 0) - ref_c
    prior_c = np.asarray(prior_c, dtype=complex)  # (s,): every caller gives one a marker
    disp = _fill(disp, matched, ref.neighbours, prior_c)
    smooth = 2.0 * float(np.abs(disp[ref.edges[:, 0]] - disp[ref.edges[:, 1]]).sum())
    return MarkerTrack(
        match=match,
        displacement_px=_pairs(disp),
        matched=matched,
        loss=smooth + float(k_mismatch) * int(np.count_nonzero(~matched)),
        smoothness_loss=smooth,
        prior_displacement_px=_pairs(prior_c),
    )


def _random_optimization(p: _Problem, n_samples: int, rng) -> np.ndarray:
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
    disp = _fill(slot_disp[row_base + slot], matched, p.ref.neighbours, p.prior_c)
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


def _one_to_one(p: _Problem, mode: _Mode, draws: _Draws, order: _Order, rng) -> None:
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


def _redraw(p: _Problem, mode: _Mode, draws: _Draws, redo, rng) -> None:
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


def _loss_change(p: _Problem, mode: _Mode, draws: _Draws) -> np.ndarray:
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
