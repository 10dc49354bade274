"""Photometric stereo for the roller gel: colour -> surface slope -> indentation depth in mm.

The gel's shading encodes its slope, but how depends on the lights, the camera and the place
in the image; presses of a ball of known radius label every contact pixel, and a small network
learns the mapping (numpy only). `PhotometricModel.depth` is the per-frame path.

Conventions:

- Images are (H, W, 3), uint8 or float on the same 0-255 scale, channels in any fixed order
  (calibrate and measure with the same one). `background` is the gel with nothing touching.
- Pixel positions are (col, row); slopes are d(depth_mm)/d(x_mm) along columns (`gx`) and
  along rows (`gy`), dimensionless; depth is positive into the gel.
- Per-pixel features: the colour difference frame - background, the same difference averaged
  over a small box (noise), the background colour, and the normalised pixel position (the
  lighting changes across the image). Shading depends on the local slope alone, so the model
  must too: with wider neighbourhoods (to 29 px) it learned the calibration ball's size and
  read a 25 mm sphere 2-5x too deep.
- Markers (black dots printed on the gel) carry no shading: they are found as small spots much
  darker than their surroundings, left out of the calibration samples, and filled from their
  neighbours before features are computed.
- Depth is integrated (`poisson.integrate`) from the slopes inside the contact only (slopes
  outside count as zero), in a window around it with zero depth on the window's border. The
  contact is the colour threshold's, grown into the gentle slopes round it (hysteresis): a
  more smoothed change above the lower `grow_threshold`, connected to it. Without that,
  slopes around the roller (lit by the weaker red and blue bars) fall below the threshold,
  and a pen or a card pressed flat came out a third to a half as deep as it is.

Speed (the per-frame path, most frames without contact). The colour-threshold contact is
what the whole-image computation would give, but it is worked out only where a cheap test on
the raw images (`PhotometricModel._candidate_boxes`, no marker fill) finds candidates: a
frame without any gives zeros at once. Round each candidate both images are filled on a crop
wide enough that the fill there is the whole image's (`_fill_reach_px`), and the features,
the network and the integration only ever see the contact's window.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import cv2
import numpy as np

from trrg_bt.sensors.poisson import integrate

FORMAT_VERSION = 2  # 2: grow_threshold
FORMAT_NAME = "trrg-bt photometric model"

BOX_WIDTHS_PX = (5,)  # neighbourhood averages (two box passes each): sigma ~2 px
DEFAULT_MARKER_SIZE_PX = 15  # larger than a marker dot, smaller than a contact
MARKER_CONTRAST = 0.25  # a marker pixel is this much darker (relative) than its surroundings
MARKER_GROW_PX = 1  # blur and dot edges around a detected marker
COLOUR_UNIT = 64.0  # colour levels per feature unit before standardisation
MIN_CONTACT_AREA_PX = 20
CONTACT_THRESHOLD_FLOOR = 8.0  # colour levels; never threshold below the noise of a good camera
GROW_SMOOTHING_PX = 11  # box the signed change is averaged over to grow a contact
GROW_REACH_PX = 24  # how far (3 mm at 8 px/mm) past the thresholded contact it may grow
GROW_THRESHOLD_FLOOR = 3.0  # colour levels of the smoothed change
POISSON_MARGIN_PX = 16  # integration window beyond the contact's bounding box
# The cheap contact test (`PhotometricModel._candidate_boxes`): next to marker dots, where
# the fill's effect is only estimated, it thresholds at this share of `contact_threshold`;
# dots are looked for with this lower contrast than MARKER_CONTRAST (a superset of them).
_CANDIDATE_RATIO = 0.9
_CANDIDATE_CONTRAST = 0.2
_CANDIDATE_AVERAGE_PX = 13  # the box the change next to dots is averaged over
_CANDIDATE_GROW_PX = 12  # a candidate's box is grown this much to be sure it holds its region
_LARGE_CANDIDATE_PX = 256  # a candidate box this large is likely a contact
_CONTACT_SLACK_PX = 4  # how far past a large candidate's box its contact is allowed for
_SPARSE_FILL_COST = 2  # pixels left x box area under 1/this of the image's: fill them alone
_CLOSING_REACH_PX = 2  # `_solid_regions`' closing (a 5 px disc) dilates, then erodes, this far
_SMOOTHING_REACH_PX = 2  # and the 5 px box the colour change is smoothed with
_MODEL_KEYS = (
    "image_shape",
    "mm_per_px",
    "contact_threshold",
    "grow_threshold",
    "marker_size_px",
    "box_widths_px",
    "weight_0",
)


class BallPress(NamedTuple):
    """The ideal gel surface under a ball press (all (H, W) arrays)."""

    depth_mm: np.ndarray  # indentation of the gel surface, 0 on and outside the contact circle
    slope_x: np.ndarray  # d depth / d x (along columns), dimensionless
    slope_y: np.ndarray  # d depth / d y (along rows)
    contact: np.ndarray  # bool, inside the contact circle


def ball_press(
    image_shape: tuple[int, int],
    center_px: tuple[float, float],
    radius_px: float,
    ball_radius_mm: float,
    mm_per_px: float,
) -> BallPress:
    """The spherical cap of a ball whose contact circle is `center_px` (col, row), `radius_px`.

    Raises:
        ValueError: if the contact radius is not positive or not smaller than the ball's.
    """
    contact_radius_mm = float(radius_px) * mm_per_px
    if not np.all(np.isfinite(center_px)):
        raise ValueError(f"contact centre must be finite, got {center_px}")
    if not (ball_radius_mm > 0 and mm_per_px > 0):
        raise ValueError(
            f"ball_radius_mm and mm_per_px must be > 0, got {ball_radius_mm} and {mm_per_px}"
        )
    if not 0 < contact_radius_mm < ball_radius_mm:
        raise ValueError(
            f"contact radius {radius_px:g} px = {contact_radius_mm:.3f} mm must be > 0 and"
            f" smaller than the ball radius {ball_radius_mm:g} mm (check mm_per_px)"
        )
    rows, cols = np.mgrid[0 : image_shape[0], 0 : image_shape[1]]
    x_mm = (cols - center_px[0]) * mm_per_px
    y_mm = (rows - center_px[1]) * mm_per_px
    r2_mm2 = x_mm**2 + y_mm**2
    contact = r2_mm2 < contact_radius_mm**2
    height_mm = np.sqrt(np.maximum(ball_radius_mm**2 - r2_mm2, 0.0))
    rim_height_mm = np.sqrt(ball_radius_mm**2 - contact_radius_mm**2)
    safe_height_mm = np.where(contact, height_mm, 1.0)
    return BallPress(
        depth_mm=np.where(contact, height_mm - rim_height_mm, 0.0),
        slope_x=np.where(contact, -x_mm / safe_height_mm, 0.0),
        slope_y=np.where(contact, -y_mm / safe_height_mm, 0.0),
        contact=contact,
    )


def marker_mask(image: np.ndarray, marker_size_px: int = DEFAULT_MARKER_SIZE_PX) -> np.ndarray:
    """Pixels of marker dots: spots smaller than `marker_size_px` and much darker than around.

    Returns an (H, W) bool mask, grown by `MARKER_GROW_PX` to cover the dots' blurred edges.
    """
    return _marker_mask(_as_image(image, "image"), marker_size_px)


@dataclass(frozen=True, eq=False)
class PhotometricModel:
    """Calibrated colour -> slope mapping for one sensor; make with `calibrate` or `load`."""

    image_shape: tuple[int, int]
    mm_per_px: float
    contact_threshold: float  # colour levels of |frame - background| that count as contact
    grow_threshold: float  # colour levels of the smoothed change that extend a contact
    marker_size_px: int
    box_widths_px: tuple[int, ...]
    weights: tuple[np.ndarray, ...]  # layer matrices and biases, alternating; raw features in
    _background_cache: dict = field(default_factory=dict, init=False, repr=False)

    def contact(self, frame: np.ndarray, background: np.ndarray) -> np.ndarray:
        """Contact mask from the colour difference alone: (H, W) bool, holes filled.

        Raises:
            ValueError: for images of the wrong shape or type.
        """
        frame, background = self._check_pair(frame, background)
        return self._threshold_contact(frame, background).mask

    def gradients(
        self,
        frame: np.ndarray,
        background: np.ndarray,
        contact_mask: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Surface slopes (gx, gy) of the depth, (H, W) float64 each, zero outside the contact.

        Args:
            frame: the tactile image.
            background: the same sensor with nothing touching.
            contact_mask: (H, W) bool, where to estimate slopes; default `self.contact(...)`.
                Pass an all-True mask for slopes everywhere.

        Raises:
            ValueError: for images of the wrong shape or type, or a mask of the wrong shape.
        """
        slopes = self._slopes(frame, background, contact_mask)
        slope_x = np.zeros(self.image_shape)
        slope_y = np.zeros(self.image_shape)
        if slopes.values is not None:
            slope_x[slopes.window][slopes.inside] = slopes.values[:, 0]
            slope_y[slopes.window][slopes.inside] = slopes.values[:, 1]
        return slope_x, slope_y

    def depth(
        self,
        frame: np.ndarray,
        background: np.ndarray,
        contact_mask: np.ndarray | None = None,
    ) -> np.ndarray:
        """Indentation depth in mm (positive into the gel), (H, W) float64.

        Slopes are integrated inside the contact (the mask, or the colour threshold) over its
        bounding box grown by `POISSON_MARGIN_PX`; depth is 0 on that window's border and
        outside it. (On the real-press benchmark a 0, 16 or 64 px margin, or the whole image,
        change the depth RMSE by under 4 µm; a small window is several times faster.)

        Raises:
            ValueError: as `gradients`.
        """
        return self.depth_and_window(frame, background, contact_mask)[0]

    def save(self, path: str | Path) -> Path:
        """Write the model to an .npz file (suffix added if missing); returns the path."""
        path = Path(path)
        if path.suffix != ".npz":
            path = path.with_name(path.name + ".npz")
        arrays = {f"weight_{k}": w for k, w in enumerate(self.weights)}
        np.savez(
            path,
            format_name=np.array(FORMAT_NAME),
            format_version=np.array(FORMAT_VERSION),
            image_shape=np.array(self.image_shape),
            mm_per_px=np.array(self.mm_per_px),
            contact_threshold=np.array(self.contact_threshold),
            grow_threshold=np.array(self.grow_threshold),
            marker_size_px=np.array(self.marker_size_px),
            box_widths_px=np.array(self.box_widths_px),
            **arrays,
        )
        return path

    @classmethod
    def load(cls, path: str | Path) -> PhotometricModel:
        """Read a model written by `save`.

        Raises:
            FileNotFoundError: if there is no such file.
            ValueError: if the file is not a photometric model, or of another format version.
        """
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"no photometric model file at {path}")
        try:
            data = np.load(path, allow_pickle=False)
        except (OSError, ValueError) as error:
            raise ValueError(f"{path} is not a readable .npz file: {error}") from error
        if not isinstance(data, np.lib.npyio.NpzFile):
            raise ValueError(f"{path} holds a single array, not a {FORMAT_NAME} .npz")
        with data:
            if "format_name" not in data.files or str(data["format_name"]) != FORMAT_NAME:
                raise ValueError(f"{path} is not a {FORMAT_NAME} file (no format_name)")
            version = int(data["format_version"])
            if version != FORMAT_VERSION:
                raise ValueError(
                    f"{path} is format version {version}; this code reads version"
                    f" {FORMAT_VERSION}: recalibrate, or load it with a matching trrg-bt"
                )
            missing = [key for key in _MODEL_KEYS if key not in data.files]
            if missing:
                raise ValueError(f"{path} lacks {', '.join(missing)} (truncated or edited file?)")
            n_weights = sum(1 for key in data.files if key.startswith("weight_"))
            model = cls(
                image_shape=tuple(int(v) for v in data["image_shape"]),
                mm_per_px=float(data["mm_per_px"]),
                contact_threshold=float(data["contact_threshold"]),
                grow_threshold=float(data["grow_threshold"]),
                marker_size_px=int(data["marker_size_px"]),
                box_widths_px=tuple(int(v) for v in data["box_widths_px"]),
                weights=tuple(data[f"weight_{k}"] for k in range(n_weights)),
            )
        n_features = 3 * (len(model.box_widths_px) + 2) + 2
        shapes = [w.shape for w in model.weights]
        if len(shapes) < 2 or shapes[0][:1] != (n_features,) or shapes[-1] != (2,):
            raise ValueError(f"{path}: network weights of shapes {shapes} do not fit the features")
        return model

    def _check_pair(self, frame, background) -> tuple[np.ndarray, np.ndarray]:
        """Both images checked (shape, type, finite values), as given: uint8 or float."""
        frame = _checked_image(frame, "frame")
        background = _checked_image(background, "background")
        for name, image in (("frame", frame), ("background", background)):
            if image.shape[:2] != self.image_shape:
                raise ValueError(
                    f"{name} is {image.shape[0]}x{image.shape[1]} px (rows x cols) but the model"
                    f" was calibrated on {self.image_shape[0]}x{self.image_shape[1]} px images"
                )
        return frame, background

    def depth_and_window(
        self, frame, background, contact_mask=None
    ) -> tuple[np.ndarray, tuple[slice, slice] | None]:
        """`depth`, and the window outside which it is 0 (None if there is no contact), so
        that later stages need not search the whole map."""
        slopes = self._slopes(frame, background, contact_mask)
        depth_mm = np.zeros(self.image_shape)
        if slopes.values is None:
            return depth_mm, None
        rows, cols = np.nonzero(slopes.inside)
        rows += slopes.window[0].start
        cols += slopes.window[1].start
        window = _window(rows, cols, POISSON_MARGIN_PX, self.image_shape)
        shape = (window[0].stop - window[0].start, window[1].stop - window[1].start)
        slope_x, slope_y = np.zeros(shape), np.zeros(shape)
        at = (rows - window[0].start, cols - window[1].start)
        slope_x[at] = slopes.values[:, 0]
        slope_y[at] = slopes.values[:, 1]
        depth_mm[window] = integrate(slope_x * self.mm_per_px, slope_y * self.mm_per_px)
        return depth_mm, window

    def _slopes(self, frame, background, contact_mask) -> _Slopes:
        """The network's slopes on the contact, and where they are."""
        frame, background = self._check_pair(frame, background)
        margin = max(self.box_widths_px)
        if contact_mask is None:
            found = self._threshold_contact(frame, background)
            if found.crop is None:
                return _Slopes(found.mask, None, None, None)
            contact, grown_window, frame_grown, background_grown = self._grown_contact(
                found, frame, background
            )
            rows, cols = _bounds(contact)
            window = _window(rows, cols, margin, self.image_shape)
            inner = _inner(window, grown_window)
            frame_window, background_window = frame_grown[inner], background_grown[inner]
        else:
            contact = np.asarray(contact_mask)
            if contact.shape != self.image_shape:
                raise ValueError(
                    f"contact_mask shape {contact.shape} does not match the image"
                    f" {self.image_shape}"
                )
            contact = contact.astype(bool)
            if not contact.any():
                return _Slopes(contact, None, None, None)
            rows, cols = _bounds(contact)
            window = _window(rows, cols, margin, self.image_shape)
            # the frame's markers filled within the window, the background's as on the whole
            frame_window = _fill_markers(frame[window], self.marker_size_px)
            background_window = self._filled_part(background, window, cache=True)
        inside = contact[window]
        features = _features(
            frame_window,
            background_window,
            inside,
            window,
            self.image_shape,
            self.box_widths_px,
        )
        return _Slopes(contact, window, inside, _forward(self.weights, features))

    def _grown_contact(self, found: _Contact, frame, background):
        """The thresholded contact grown by hysteresis (module docstring): the mask, and the
        window round it with both images' markers filled there."""
        strong = found.mask
        rows, cols = _bounds(strong)
        reach = _window(rows, cols, GROW_REACH_PX, self.image_shape)
        window = _window(rows, cols, GROW_REACH_PX + max(self.box_widths_px), self.image_shape)
        exact = _grown(window, _fill_reach_px(self.marker_size_px), self.image_shape)
        if _holds(found.crop, exact):  # the threshold's crop, filled as the whole image is
            inner = _inner(window, found.crop)
            frame_f, background_f = found.frame[inner], found.background[inner]
        else:
            frame_f = self._filled_part(frame, window)
            background_f = self._filled_part(background, window, cache=True)
        size = (GROW_SMOOTHING_PX, GROW_SMOOTHING_PX)
        change = np.abs(cv2.blur(frame_f - background_f, size)).max(axis=2)
        within = np.zeros(change.shape, bool)
        within[_inner(reach, window)] = True
        seeds = strong[window]
        weak = ((change > self.grow_threshold) & within) | seeds
        _, labels = cv2.connectedComponents(weak.view(np.uint8))
        kept = np.unique(labels[seeds])
        grown = np.zeros(self.image_shape, bool)
        grown[window] = _solid_regions(np.isin(labels, kept[kept > 0])) | seeds
        return grown, window, frame_f, background_f

    def _filled_part(
        self, image: np.ndarray, window: tuple[slice, slice], cache: bool = False
    ) -> np.ndarray:
        """`_fill_markers` of the whole image, on `window` only (filled on a crop that
        holds everything that reaches the window; a background's through the cache)."""
        crop = _grown(window, _fill_reach_px(self.marker_size_px), self.image_shape)
        if cache:
            return self._filled_background(image, crop)[_inner(window, crop)]
        return _fill_markers(image[crop], self.marker_size_px)[_inner(window, crop)]

    def _filled_background(self, background: np.ndarray, crop: tuple[slice, slice]) -> np.ndarray:
        """`_fill_markers(background[crop])`, or the part of the last filled background crop
        that holds `crop` if the background there has not changed (a roller at rest keeps
        its reference): the same values where either is exact, `_fill_reach_px` inside."""
        last = self._background_cache.get("last")
        if last is not None:
            last_crop, last_part, last_filled = last
            if _holds(last_crop, crop) and np.array_equal(background[last_crop], last_part):
                return last_filled[_inner(crop, last_crop)]
        part = background[crop]
        filled = _fill_markers(part, self.marker_size_px)
        self._background_cache["last"] = (crop, np.array(part, copy=True), filled)
        return filled

    def _threshold_contact(self, frame, background) -> _Contact:
        """The colour-threshold contact: the solid regions where the largest channel of
        |frame - background|, both with their markers filled, smoothed over 5 px, exceeds
        `contact_threshold`.

        Worked out only round the candidates of `_candidate_boxes` (a cheap test meant to
        find every such region and some more): both images are filled on a crop round each
        group of them, wide enough for the fill there to be the whole image's, and the change
        is thresholded inside the candidates' boxes grown by `_CANDIDATE_GROW_PX` (the
        regions found there are whole). A large candidate, likely a contact, gets a crop
        wide enough for `_features` round it too.
        """
        fill_reach = _fill_reach_px(self.marker_size_px)
        margin = max(self.box_widths_px)
        reach = _CANDIDATE_GROW_PX + _SMOOTHING_REACH_PX + fill_reach  # round a candidate
        # and for `_features` round the contact in it (most reach a few px past the box)
        wide = max(reach, _CONTACT_SLACK_PX + margin + fill_reach)
        mask = np.zeros(self.image_shape, bool)
        crops = []
        boxes = self._candidate_boxes(frame, background)
        for box, large in _merged(boxes, wide):
            crop = _grown(box, wide if large else reach, self.image_shape)
            frame_f = _fill_markers(frame[crop], self.marker_size_px)
            background_f = self._filled_background(background, crop)
            zone = _grown(box, _CANDIDATE_GROW_PX, self.image_shape)
            # what the smoothing and the closing of the change in the zone look at
            around = _SMOOTHING_REACH_PX + 2 * _CLOSING_REACH_PX
            seen = _inner(_grown(zone, around, self.image_shape), crop)
            change = _box(_largest_channel(cv2.absdiff(frame_f[seen], background_f[seen])), 5)
            inner = _inner(_inner(zone, crop), seen)
            above = np.zeros(change.shape, bool)
            above[inner] = change[inner] > self.contact_threshold
            found = _solid_regions(above)
            if found.any():
                mask[crop][seen] |= found
                crops.append((crop, frame_f, background_f))
        if not crops:
            return _Contact(mask, None, None, None)
        rows, cols = _bounds(mask)
        needed = _window(rows, cols, margin + fill_reach, self.image_shape)
        for crop, frame_f, background_f in crops:
            if _holds(crop, needed):
                return _Contact(mask, crop, frame_f, background_f)
        window = _window(rows, cols, margin, self.image_shape)
        frame_f = self._filled_part(frame, window)
        return _Contact(mask, window, frame_f, self._filled_part(background, window, cache=True))

    def _candidate_boxes(self, frame, background) -> list[tuple[tuple[slice, slice], bool]]:
        """Boxes that hold every region `_threshold_contact` can find, each with whether it
        is large; from the raw images, without filling their markers.

        Away from the marker dots of either image the fill changes neither, so there the
        smoothed change is the exact one, held to the same threshold. On and next to the
        dots (`_marker_superset`, a superset of both images' marker masks), the filled
        change is estimated by the change averaged over the gel pixels of a box round them
        (in a large dot's core, the largest such estimate round it), and held to
        `_CANDIDATE_RATIO` of the threshold. The regions are then closed as
        `_solid_regions` closes them, and kept if their box could hold one it keeps.
        """
        if frame.dtype != np.uint8 or background.dtype != np.uint8:
            frame, background = _to_float(frame), _to_float(background)
        change = _largest_channel(cv2.absdiff(frame, background))
        # where the images differ at all (the pipeline's agree outside the gel region)
        col, row, width, height = cv2.boundingRect(
            change if change.dtype == np.uint8 else cv2.compare(change, 0.0, cv2.CMP_GT)
        )
        if width == 0:
            return []
        extent = _grown(
            (slice(row, row + height), slice(col, col + width)),
            self.marker_size_px + _CANDIDATE_AVERAGE_PX,
            self.image_shape,
        )
        change = change[extent]
        spots = _marker_superset(cv2.min(frame[extent], background[extent]), self.marker_size_px)
        off = cv2.bitwise_not(spots)
        weight = _box_of(off, _CANDIDATE_AVERAGE_PX)
        total = _box_of(cv2.copyTo(change, off), _CANDIDATE_AVERAGE_PX)
        estimate = change.copy()
        depth = cv2.CV_8U if change.dtype == np.uint8 else cv2.CV_32F
        cv2.copyTo(cv2.divide(total, weight, scale=255.0, dtype=depth), spots, estimate)
        core = cv2.bitwise_and(spots, cv2.compare(weight, 0.0, cv2.CMP_LE))
        col, row, width, height = cv2.boundingRect(core)
        if width:  # no gel pixel in the box: the largest estimate round
            reach = _CANDIDATE_AVERAGE_PX // 2
            part = _grown((slice(row, row + height), slice(col, col + width)), reach, core.shape)
            kernel = np.ones((2 * reach + 1, 2 * reach + 1), np.uint8)
            around = cv2.dilate(cv2.copyTo(estimate[part], cv2.bitwise_not(core[part])), kernel)
            estimate[part] = cv2.copyTo(around, core[part], estimate[part].copy())
        smooth = _box_of(estimate, 5)
        above = cv2.compare(smooth, self.contact_threshold, cv2.CMP_GT)
        near = cv2.dilate(spots, np.ones((5, 5), np.uint8))
        weak = cv2.compare(smooth, _CANDIDATE_RATIO * self.contact_threshold, cv2.CMP_GT)
        cv2.bitwise_or(above, cv2.bitwise_and(near, weak), dst=above)
        closed = cv2.morphologyEx(above, cv2.MORPH_CLOSE, _disc(5))
        contours, _ = cv2.findContours(closed, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
        boxes = []
        for contour in contours:
            col, row, width, height = cv2.boundingRect(contour)
            if width * height >= MIN_CONTACT_AREA_PX:
                row += extent[0].start
                col += extent[1].start
                box = (slice(row, row + height), slice(col, col + width))
                boxes.append((box, width * height >= _LARGE_CANDIDATE_PX))
        return boxes


class _Slopes(NamedTuple):
    mask: np.ndarray  # (H, W) bool, the contact
    window: tuple[slice, slice] | None  # the features' window round it (None: no contact)
    inside: np.ndarray | None  # mask[window]
    values: np.ndarray | None  # (n, 2) float32 slopes of the inside pixels, in raster order


class _Contact(NamedTuple):
    mask: np.ndarray  # (H, W) bool
    crop: tuple[slice, slice] | None  # where the filled images are (None: no contact)
    frame: np.ndarray | None  # float32, the frame on `crop`, its markers filled
    background: np.ndarray | None  # the background, likewise


def calibrate(
    background: np.ndarray,
    frames: Sequence[np.ndarray] | np.ndarray,
    centers_px: Sequence[tuple[float, float]] | np.ndarray,
    radii_px: Sequence[float] | np.ndarray,
    ball_radius_mm: float,
    mm_per_px: float,
    *,
    hidden_units: int = 24,
    epochs: int = 300,
    max_samples: int = 100_000,
    seed: int = 0,
    marker_size_px: int = DEFAULT_MARKER_SIZE_PX,
) -> PhotometricModel:
    """Learn colour -> slope from ball presses with known contact circles.

    Args:
        background: the no-contact image, (H, W, 3).
        frames: one image per press, each (H, W, 3).
        centers_px: contact circle centre of each press, (col, row) pixels.
        radii_px: contact circle radius of each press, pixels.
        ball_radius_mm: radius of the pressed ball.
        mm_per_px: image scale on the gel surface.
        hidden_units, epochs, max_samples, seed: network size and training (deterministic for
            a given seed); samples are drawn evenly from all contact pixels. A few presses
            give only ~10^4 pixels: at 20 epochs the network still read slopes around the
            roller at half their size.
        marker_size_px: upper bound on the diameter of a marker dot.

    Raises:
        ValueError: for images of mismatched shape or unsupported type, counts that disagree,
            non-positive scales, or a contact radius not smaller than the ball radius.
    """
    background_f = _as_image(background, "background")
    image_shape = background_f.shape[:2]
    frames = list(frames)
    centers = np.asarray(centers_px, dtype=float)
    radii = np.asarray(radii_px, dtype=float)
    if not frames:
        raise ValueError("need at least one press frame")
    if centers.shape != (len(frames), 2) or radii.shape != (len(frames),):
        raise ValueError(
            f"need one (col, row) centre and one radius per frame: {len(frames)} frames,"
            f" centres of shape {centers.shape}, radii of shape {radii.shape}"
        )
    background_markers = marker_mask(background_f, marker_size_px)
    background_f = _fill_markers(background_f, marker_size_px)
    feature_rows, slope_rows, outside_change, outside_smoothed = [], [], [], []
    for k, frame in enumerate(frames):
        frame_f = _as_image(frame, f"frames[{k}]")
        if frame_f.shape != background_f.shape:
            raise ValueError(
                f"frames[{k}] has shape {frame_f.shape} but the background {background_f.shape}"
            )
        try:
            press = ball_press(image_shape, centers[k], radii[k], ball_radius_mm, mm_per_px)
        except ValueError as error:
            raise ValueError(f"press {k}: {error}") from error
        usable = press.contact & ~marker_mask(frame_f, marker_size_px) & ~background_markers
        filled = _fill_markers(frame_f, marker_size_px)
        if not usable.any():
            raise ValueError(
                f"press {k}: the contact circle at (col, row) {tuple(centers[k])} px, radius"
                f" {radii[k]:g} px has no marker-free pixel inside the"
                f" {image_shape[0]}x{image_shape[1]} px image"
            )
        rows, cols = _bounds(press.contact)
        window = _window(rows, cols, max(BOX_WIDTHS_PX), image_shape)
        features = _features(
            filled[window], background_f[window], usable[window], window, image_shape, BOX_WIDTHS_PX
        )
        feature_rows.append(features)
        slope_rows.append(np.stack([press.slope_x[usable], press.slope_y[usable]], axis=1))
        far = ~cv2.dilate(press.contact.astype(np.uint8), _disc(2 * radii[k])).astype(bool)
        outside_change.append(_box(_largest_channel(np.abs(filled - background_f)), 5)[far])
        smoothed = cv2.blur(filled - background_f, (GROW_SMOOTHING_PX, GROW_SMOOTHING_PX))
        outside_smoothed.append(np.abs(smoothed).max(axis=2)[far])
    features = np.concatenate(feature_rows)
    slopes = np.concatenate(slope_rows)
    rng = np.random.default_rng(seed)
    if len(features) > max_samples:
        keep = rng.choice(len(features), max_samples, replace=False)
        features, slopes = features[keep], slopes[keep]
    feature_mean = features.mean(axis=0)
    feature_scale = features.std(axis=0) + 1e-6
    weights = _train((features - feature_mean) / feature_scale, slopes, hidden_units, epochs, rng)
    # Fold the standardisation into the first layer: the model takes raw features.
    weights[0] = weights[0] / feature_scale[:, None]
    weights[1] = weights[1] - feature_mean @ weights[0]
    # the noise far from each press, typical over the presses: a deep press's rim or a roller
    # pushed back shows in a few of them
    noise_level = float(np.median([np.percentile(o, 99.5) for o in outside_change]))
    smoothed_noise = float(np.median([np.percentile(o, 99.5) for o in outside_smoothed]))
    return PhotometricModel(
        image_shape=image_shape,
        mm_per_px=float(mm_per_px),
        contact_threshold=max(CONTACT_THRESHOLD_FLOOR, 1.5 * noise_level),
        grow_threshold=max(GROW_THRESHOLD_FLOOR, 1.5 * smoothed_noise),
        marker_size_px=int(marker_size_px),
        box_widths_px=BOX_WIDTHS_PX,
        weights=tuple(w.astype(np.float32) for w in weights),
    )


def _features(frame_f, background_f, inside, window, image_shape, box_widths_px) -> np.ndarray:
    """Features of the `inside` pixels of an image window (markers filled), (n, n_f) float32.

    The neighbourhood averages (two passes of a box over the window, reflected at its
    edges) are worked out only as far round the inside pixels as they reach.
    """
    difference = (frame_f - background_f) * (1.0 / COLOUR_UNIT)
    rows, cols = np.nonzero(inside)
    span = (np.array([rows.min(), rows.max()]), np.array([cols.min(), cols.max()]))
    parts = [difference[rows, cols]]
    for width in box_widths_px:
        reach = width // 2
        outer = _window(*span, 2 * reach, inside.shape)
        inner = _window(*span, reach, inside.shape)
        once = _box(difference[outer], width)
        twice = _box(once[_inner(inner, outer)], width)
        parts.append(twice[rows - inner[0].start, cols - inner[1].start])
    parts.append(background_f[rows, cols] * (1.0 / COLOUR_UNIT))
    n_colour = 3 * len(parts)
    features = np.empty((len(rows), n_colour + 2), dtype=np.float32)
    features[:, :n_colour] = np.concatenate(parts, axis=1)
    features[:, n_colour] = 2.0 * (cols + window[1].start) / max(image_shape[1] - 1, 1) - 1.0
    features[:, n_colour + 1] = 2.0 * (rows + window[0].start) / max(image_shape[0] - 1, 1) - 1.0
    return features


def _fill_markers(image: np.ndarray, marker_size_px: int) -> np.ndarray:
    """The image (uint8 or float32) with marker dots replaced by the mean of the nearest gel
    around them, as float32.

    Normalised box averages of the valid pixels, from 3 px wide up to twice the marker size:
    each marker pixel takes the smallest average that reaches a valid pixel. (The last few
    pixels' boxes are summed on their own: the same sums.)
    """
    if image.dtype != np.uint8:
        image = _to_float(image)
    markers = _marker_mask(image, marker_size_px)
    image_f = _to_float(image)
    if not markers.any():
        return image_f
    valid_u8 = (~markers).view(np.uint8)
    valid = valid_u8.astype(np.float32)
    valid_colour = cv2.copyTo(image_f, valid_u8)  # zero on the markers
    filled = image_f.copy()
    missing = markers.view(np.uint8).copy()
    widths = _fill_widths(marker_size_px)
    for k, width in enumerate(widths):
        left = cv2.countNonZero(missing)
        if left == 0:
            break
        if left * width * width * _SPARSE_FILL_COST < missing.size:
            _fill_sparse(filled, valid, valid_colour, missing, widths[k:])
            break
        weight = _box(valid, width)
        reached = cv2.bitwise_and(missing, (weight > 1e-3).view(np.uint8))
        if cv2.countNonZero(reached) == 0:
            continue
        mean = _box(valid_colour, width)
        with np.errstate(divide="ignore", invalid="ignore"):  # where not reached
            np.divide(mean, cv2.merge((weight, weight, weight)), out=mean)
        cv2.copyTo(mean, reached, filled)
        cv2.subtract(missing, reached, dst=missing)
    return filled


def _fill_sparse(filled, valid, valid_colour, missing, widths) -> None:
    """`_fill_markers`' remaining widths at its few `missing` pixels, into `filled`: each
    box summed from the reflected image round the pixel (in float64, so that the sums are
    the box filter's) and scaled as `_box` scales it."""
    points = cv2.findNonZero(missing).reshape(-1, 2)
    cols, rows = points[:, 0], points[:, 1]
    height, width = missing.shape
    flat_valid, flat_colour = valid.reshape(-1), valid_colour.reshape(-1)
    for size in widths:
        offsets = np.arange(size) - size // 2
        box_rows = _reflected(rows[:, None] + offsets, height)
        box_cols = _reflected(cols[:, None] + offsets, width)
        index = (box_rows[:, :, None] * width + box_cols[:, None, :]).reshape(len(rows), -1)
        scale = 1.0 / (size * size)
        weight = (flat_valid[index].sum(axis=1, dtype=np.float64) * scale).astype(np.float32)
        reached = weight > 1e-3
        index = index[reached] * 3
        total = np.stack(
            [flat_colour[index + c].sum(axis=1, dtype=np.float64) for c in range(3)], axis=1
        )
        mean = (total * scale).astype(np.float32)
        filled[rows[reached], cols[reached]] = mean / weight[reached, None]
        rows, cols = rows[~reached], cols[~reached]
        if len(rows) == 0:
            break


def _reflected(index: np.ndarray, size: int) -> np.ndarray:
    """Indices beyond 0..size-1 reflected as cv2.BORDER_REFLECT reflects them (fedcba|abc)."""
    index = np.mod(index, 2 * size)
    return np.where(index < size, index, 2 * size - 1 - index)


def _solid_regions(mask: np.ndarray) -> np.ndarray:
    """Connected regions of `mask` larger than a speck, with their holes filled."""
    mask_u8 = cv2.morphologyEx(mask.astype(np.uint8), cv2.MORPH_CLOSE, _disc(5))
    contours, _ = cv2.findContours(mask_u8, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    solid = np.zeros_like(mask_u8)
    big = [c for c in contours if cv2.contourArea(c) >= MIN_CONTACT_AREA_PX]
    cv2.drawContours(solid, big, -1, 1, thickness=cv2.FILLED)
    return solid.astype(bool)


def _bounds(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """First and last row, first and last column of a non-empty mask."""
    rows = np.flatnonzero(mask.any(axis=1))
    cols = np.flatnonzero(mask.any(axis=0))
    return rows[[0, -1]], cols[[0, -1]]


def _window(rows, cols, margin_px, image_shape) -> tuple[slice, slice]:
    return (
        slice(
            max(int(rows.min()) - margin_px, 0),
            min(int(rows.max()) + margin_px + 1, image_shape[0]),
        ),
        slice(
            max(int(cols.min()) - margin_px, 0),
            min(int(cols.max()) + margin_px + 1, image_shape[1]),
        ),
    )


def _largest_channel(image: np.ndarray) -> np.ndarray:
    channels = cv2.split(image)
    return cv2.max(cv2.max(channels[0], channels[1]), channels[2])


def _box(image: np.ndarray, width: int) -> np.ndarray:
    return cv2.boxFilter(image, -1, (width, width), borderType=cv2.BORDER_REFLECT)


def _disc(diameter_px: float) -> np.ndarray:
    size = max(int(round(diameter_px)) | 1, 3)
    return cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (size, size))


def _checked_image(image: np.ndarray, name: str) -> np.ndarray:
    """An (H, W, 3) colour image, uint8 or float, checked; as given."""
    array = np.asarray(image)
    if array.ndim != 3 or array.shape[2] != 3 or min(array.shape[:2]) < 3:
        raise ValueError(f"{name} must be an (H, W, 3) colour image, got shape {array.shape}")
    if array.dtype != np.uint8 and array.dtype.kind != "f":
        raise ValueError(f"{name} must be uint8 or float (0-255 scale), got dtype {array.dtype}")
    if array.dtype.kind == "f" and not np.all(np.isfinite(array)):
        raise ValueError(f"{name} has non-finite values")
    return array


def _as_image(image: np.ndarray, name: str) -> np.ndarray:
    """An (H, W, 3) colour image as float32, checked."""
    return _to_float(_checked_image(image, name))


def _to_float(image: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(image, dtype=np.float32)


def _marker_mask(colour: np.ndarray, marker_size_px: int) -> np.ndarray:
    """`marker_mask` of a checked (H, W, 3) image, uint8 or float32."""
    channels = cv2.split(colour)
    kernel = cv2.getStructuringElement(cv2.MORPH_RECT, (marker_size_px, marker_size_px))
    if colour.dtype == np.uint8:
        # the channel sum is exact in 16 bits, and x -> float32(x / 3) keeps the order, so
        # the closing can come before the division
        total = cv2.add(
            cv2.add(channels[0], channels[1], dtype=cv2.CV_16U), channels[2], dtype=cv2.CV_16U
        )
        surroundings = cv2.morphologyEx(total, cv2.MORPH_CLOSE, kernel).astype(np.float32)
        np.divide(surroundings, np.float32(3.0), out=surroundings)
        grey = total.astype(np.float32)
    else:
        grey = cv2.add(cv2.add(channels[0], channels[1]), channels[2])
        surroundings = None
    np.divide(grey, np.float32(3.0), out=grey)
    if surroundings is None:
        surroundings = cv2.morphologyEx(grey, cv2.MORPH_CLOSE, kernel)
    darkness = np.subtract(surroundings, grey, out=grey)
    np.maximum(surroundings, np.float32(1e-6), out=surroundings)
    np.multiply(surroundings, np.float32(MARKER_CONTRAST), out=surroundings)
    dark = np.greater(darkness, surroundings).view(np.uint8)
    grow = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * MARKER_GROW_PX + 1,) * 2)
    return cv2.dilate(dark, grow).view(bool)


def _marker_superset(image: np.ndarray, marker_size_px: int) -> np.ndarray:
    """(H, W) uint8, 255 on and round every pixel `marker_mask` could mark and some more:
    darker by `_CANDIDATE_CONTRAST` than the brightest round it (at least the closing) in
    one channel (ink darkens every channel alike), grown by a square."""
    channel = cv2.extractChannel(image, 1)
    kernel = np.ones((marker_size_px, marker_size_px), np.uint8)
    surroundings = cv2.dilate(channel, kernel)  # at least the closing: more pixels dark
    if channel.dtype == np.uint8:
        scaled = cv2.convertScaleAbs(surroundings, alpha=1.0 - _CANDIDATE_CONTRAST)
    else:
        scaled = surroundings * np.float32(1.0 - _CANDIDATE_CONTRAST)
    size = 2 * MARKER_GROW_PX + 1
    return cv2.dilate(cv2.compare(channel, scaled, cv2.CMP_LT), np.ones((size, size), np.uint8))


def _merged(boxes, margin_px: int) -> list[tuple[tuple[slice, slice], bool]]:
    """Boxes (with their large flags) merged while they come within `margin_px` of each
    other: one crop each."""
    boxes = list(boxes)
    merged = True
    while merged and len(boxes) > 1:
        merged = False
        for i in range(len(boxes)):
            for j in range(i + 1, len(boxes)):
                (a, large_a), (b, large_b) = boxes[i], boxes[j]
                if all(
                    p.start - margin_px < q.stop + margin_px
                    and q.start - margin_px < p.stop + margin_px
                    for p, q in zip(a, b, strict=True)
                ):
                    union = tuple(
                        slice(min(p.start, q.start), max(p.stop, q.stop))
                        for p, q in zip(a, b, strict=True)
                    )
                    boxes[i] = (union, large_a or large_b)
                    del boxes[j]
                    merged = True
                    break
            if merged:
                break
    return boxes


def _holds(outer: tuple[slice, slice], inner: tuple[slice, slice]) -> bool:
    return all(o.start <= i.start and i.stop <= o.stop for o, i in zip(outer, inner, strict=True))


def _box_of(image: np.ndarray, width: int) -> np.ndarray:
    """`_box` into float32, whatever the input type."""
    return cv2.boxFilter(image, cv2.CV_32F, (width, width), borderType=cv2.BORDER_REFLECT)


def _fill_widths(marker_size_px: int) -> list[int]:
    """The box widths `_fill_markers` tries, smallest first."""
    widths, width = [], 3
    while width <= 2 * marker_size_px + 1:
        widths.append(width)
        width = 2 * width + 1
    return widths


def _fill_reach_px(marker_size_px: int) -> int:
    """How far `_fill_markers` looks: a filled pixel depends on the image this close
    (Chebyshev distance) and no farther: the widest fill box over the marker mask, which
    sees this far through its closing and growth."""
    mask_reach = 2 * (marker_size_px // 2) + MARKER_GROW_PX
    return max(_fill_widths(marker_size_px), default=1) // 2 + mask_reach


def _grown(window: tuple[slice, slice], margin_px: int, image_shape) -> tuple[slice, slice]:
    """`window` grown by `margin_px` on every side, within the image."""
    rows, cols = window
    first_last = (np.array([rows.start, rows.stop - 1]), np.array([cols.start, cols.stop - 1]))
    return _window(*first_last, margin_px, image_shape)


def _inner(window: tuple[slice, slice], crop: tuple[slice, slice]) -> tuple[slice, slice]:
    """`window` (inside `crop`) in the crop's coordinates."""
    return tuple(
        slice(part.start - outer.start, part.stop - outer.start)
        for part, outer in zip(window, crop, strict=True)
    )


def _forward(weights: tuple[np.ndarray, ...], inputs: np.ndarray) -> np.ndarray:
    """The network: ReLU hidden layers, linear output."""
    hidden = inputs.astype(np.float32, copy=False)
    n_layers = len(weights) // 2
    for layer in range(n_layers):
        hidden = hidden @ weights[2 * layer] + weights[2 * layer + 1]
        if layer < n_layers - 1:
            np.maximum(hidden, 0.0, out=hidden)
    return hidden


def _train(
    inputs: np.ndarray,
    targets: np.ndarray,
    hidden_units: int,
    epochs: int,
    rng: np.random.Generator,
    batch_size: int = 512,
    learning_rate: float = 3e-3,
    weight_decay: float = 1e-3,
) -> list[np.ndarray]:
    """Two-hidden-layer ReLU network fitted by Adam on squared slope error, cosine schedule."""
    sizes = [inputs.shape[1], hidden_units, hidden_units, targets.shape[1]]
    weights: list[np.ndarray] = []
    for k, (n_in, n_out) in enumerate(zip(sizes[:-1], sizes[1:], strict=True)):
        gain = 2.0 if k < len(sizes) - 2 else 1.0
        weights += [rng.normal(0.0, np.sqrt(gain / n_in), (n_in, n_out)), np.zeros(n_out)]
    first_moment = [np.zeros_like(w) for w in weights]
    second_moment = [np.zeros_like(w) for w in weights]
    beta1, beta2, step = 0.9, 0.999, 0
    for epoch in range(epochs):
        rate = learning_rate * 0.5 * (1.0 + np.cos(np.pi * epoch / epochs))
        order = rng.permutation(len(inputs))
        for start in range(0, len(inputs), batch_size):
            batch = order[start : start + batch_size]
            grads = _loss_gradients(weights, inputs[batch], targets[batch])
            step += 1
            for k, grad in enumerate(grads):
                if weights[k].ndim == 2:
                    grad = grad + weight_decay * weights[k]
                first_moment[k] = beta1 * first_moment[k] + (1 - beta1) * grad
                second_moment[k] = beta2 * second_moment[k] + (1 - beta2) * grad * grad
                corrected = first_moment[k] / (1 - beta1**step)
                scale = np.sqrt(second_moment[k] / (1 - beta2**step)) + 1e-8
                weights[k] -= rate * corrected / scale
    return weights


def _loss_gradients(weights, inputs, targets) -> list[np.ndarray]:
    """Gradients of the mean squared error with respect to each weight array."""
    activations = [inputs]
    n_layers = len(weights) // 2
    for layer in range(n_layers):
        out = activations[-1] @ weights[2 * layer] + weights[2 * layer + 1]
        activations.append(np.maximum(out, 0.0) if layer < n_layers - 1 else out)
    delta = 2.0 * (activations[-1] - targets) / len(inputs)
    grads: list[np.ndarray] = [np.empty(0)] * len(weights)
    for layer in reversed(range(n_layers)):
        grads[2 * layer] = activations[layer].T @ delta
        grads[2 * layer + 1] = delta.sum(axis=0)
        if layer:
            delta = (delta @ weights[2 * layer].T) * (activations[layer] > 0)
    return grads
