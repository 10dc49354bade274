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
  over three neighbourhood sizes (so the network sees whether a pixel sits on the steep rim of
  a contact or on a gentle slope), the background colour, and the normalised pixel position
  (the lighting changes across the image).
- Markers (black dots printed on the gel) carry no shading: they are found as small spots much
  darker than their surroundings, left out of the calibration samples, and filled from their
  neighbours before features are computed.
- Depth is integrated (`poisson.integrate`) from the slopes inside the contact only (slopes
  outside count as zero), in a window around it with zero depth on the window's border.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import cv2
import numpy as np

from trrg_bt.sensors.poisson import integrate

FORMAT_VERSION = 1
FORMAT_NAME = "trrg-bt photometric model"

BOX_WIDTHS_PX = (5, 11, 29)  # neighbourhood averages (two box passes each): sigma ~2, 4.5, 12 px
DEFAULT_MARKER_SIZE_PX = 15  # larger than a marker dot, smaller than a contact
MARKER_CONTRAST = 0.25  # a marker pixel is this much darker (relative) than its surroundings
MARKER_GROW_PX = 1  # blur and dot edges around a detected marker
COLOUR_UNIT = 64.0  # colour levels per feature unit before standardisation
MIN_CONTACT_AREA_PX = 20
CONTACT_THRESHOLD_FLOOR = 8.0  # colour levels; never threshold below the noise of a good camera
POISSON_MARGIN_PX = 16  # integration window beyond the contact's bounding box
_MODEL_KEYS = (
    "image_shape",
    "mm_per_px",
    "contact_threshold",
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
    colour = _as_image(image, "image")
    grey = (colour[..., 0] + colour[..., 1] + colour[..., 2]) / 3.0
    kernel = cv2.getStructuringElement(cv2.MORPH_RECT, (marker_size_px, marker_size_px))
    surroundings = cv2.morphologyEx(grey, cv2.MORPH_CLOSE, kernel)
    dark = (surroundings - grey) > MARKER_CONTRAST * np.maximum(surroundings, 1e-6)
    grow = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * MARKER_GROW_PX + 1,) * 2)
    return cv2.dilate(dark.astype(np.uint8), grow).astype(bool)


@dataclass(frozen=True, eq=False)
class PhotometricModel:
    """Calibrated colour -> slope mapping for one sensor; make with `calibrate` or `load`."""

    image_shape: tuple[int, int]
    mm_per_px: float
    contact_threshold: float  # colour levels of |frame - background| that count as contact
    marker_size_px: int
    box_widths_px: tuple[int, ...]
    weights: tuple[np.ndarray, ...]  # layer matrices and biases, alternating; raw features in
    _background_cache: dict = field(default_factory=dict, init=False, repr=False)

    def contact(self, frame: np.ndarray, background: np.ndarray) -> np.ndarray:
        """Contact mask from the colour difference alone: (H, W) bool, holes filled.

        Raises:
            ValueError: for images of the wrong shape or type.
        """
        frame_f, background_f = self._check_pair(frame, background)
        return self._contact(_fill_markers(frame_f, self.marker_size_px), background_f)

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
        slope_x, slope_y, _ = self._gradients(frame, background, contact_mask)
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
        slope_x, slope_y, contact = self._gradients(frame, background, contact_mask)
        depth_mm = np.zeros(self.image_shape)
        if not contact.any():
            return depth_mm
        rows, cols = _bounds(contact)
        window = _window(rows, cols, POISSON_MARGIN_PX, self.image_shape)
        depth_mm[window] = integrate(
            slope_x[window] * self.mm_per_px, slope_y[window] * self.mm_per_px
        )
        return depth_mm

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
        """Both images as float32, checked; the background with its markers filled."""
        frame_f = _as_image(frame, "frame")
        background = np.asarray(background)
        for name, image in (("frame", frame_f), ("background", background)):
            if image.shape[:2] != self.image_shape:
                raise ValueError(
                    f"{name} is {image.shape[0]}x{image.shape[1]} px (rows x cols) but the model"
                    f" was calibrated on {self.image_shape[0]}x{self.image_shape[1]} px images"
                )
        cached = self._background_cache.get("raw")
        if (
            cached is None
            or cached.dtype != background.dtype
            or not np.array_equal(cached, background)
        ):
            background_f = _as_image(background, "background")
            self._background_cache["raw"] = np.array(background, copy=True)
            self._background_cache["filled"] = _fill_markers(background_f, self.marker_size_px)
        return frame_f, self._background_cache["filled"]

    def _contact(self, frame_f: np.ndarray, background_f: np.ndarray) -> np.ndarray:
        change = _box(_largest_channel(np.abs(frame_f - background_f)), 5)
        return _solid_regions(change > self.contact_threshold)

    def _gradients(self, frame, background, contact_mask):
        frame_f, background_f = self._check_pair(frame, background)
        filled = contact_mask is None
        if filled:
            frame_f = _fill_markers(frame_f, self.marker_size_px)
            contact = self._contact(frame_f, background_f)
        else:
            contact = np.asarray(contact_mask)
            if contact.shape != self.image_shape:
                raise ValueError(
                    f"contact_mask shape {contact.shape} does not match the image"
                    f" {self.image_shape}"
                )
            contact = contact.astype(bool)
        slope_x = np.zeros(self.image_shape)
        slope_y = np.zeros(self.image_shape)
        if not contact.any():
            return slope_x, slope_y, contact
        rows, cols = _bounds(contact)
        window = _window(rows, cols, max(self.box_widths_px), self.image_shape)
        frame_window = frame_f[window]
        if not filled:
            frame_window = _fill_markers(frame_window, self.marker_size_px)
        inside = contact[window]
        features = _features(
            frame_window,
            background_f[window],
            inside,
            window,
            self.image_shape,
            self.box_widths_px,
        )
        slopes = _forward(self.weights, features)
        slope_x[window][inside] = slopes[:, 0]
        slope_y[window][inside] = slopes[:, 1]
        return slope_x, slope_y, contact


def calibrate(
    background: np.ndarray,
    frames: Sequence[np.ndarray] | np.ndarray,
    centers_px: Sequence[tuple[float, float]] | np.ndarray,
    radii_px: Sequence[float] | np.ndarray,
    ball_radius_mm: float,
    mm_per_px: float,
    *,
    hidden_units: int = 24,
    epochs: int = 20,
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
            a given seed); samples are drawn evenly from all contact pixels.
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
    feature_rows, slope_rows, outside_change = [], [], []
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
    noise_level = float(np.percentile(np.concatenate(outside_change), 99.5))
    return PhotometricModel(
        image_shape=image_shape,
        mm_per_px=float(mm_per_px),
        contact_threshold=max(CONTACT_THRESHOLD_FLOOR, 1.5 * noise_level),
        marker_size_px=int(marker_size_px),
        box_widths_px=BOX_WIDTHS_PX,
        weights=tuple(w.astype(np.float32) for w in weights),
    )


def _features(frame_f, background_f, inside, window, image_shape, box_widths_px) -> np.ndarray:
    """Features of the `inside` pixels of an image window (markers filled), (n, n_f) float32."""
    difference = (frame_f - background_f) * (1.0 / COLOUR_UNIT)
    averages = [_box(_box(difference, width), width) for width in box_widths_px]
    stack = cv2.merge([difference, *averages, background_f * (1.0 / COLOUR_UNIT)])
    n_colour = stack.shape[2]
    pixels = np.flatnonzero(inside)
    rows, cols = np.divmod(pixels, inside.shape[1])
    features = np.empty((len(pixels), n_colour + 2), dtype=np.float32)
    features[:, :n_colour] = stack.reshape(-1, n_colour)[pixels]
    features[:, n_colour] = 2.0 * (cols + window[1].start) / max(image_shape[1] - 1, 1) - 1.0
    features[:, n_colour + 1] = 2.0 * (rows + window[0].start) / max(image_shape[0] - 1, 1) - 1.0
    return features


def _fill_markers(image_f: np.ndarray, marker_size_px: int) -> np.ndarray:
    """The image with marker dots replaced by the mean of the nearest gel around them.

    Normalised box averages of the valid pixels, from 3 px wide up to twice the marker size:
    each marker pixel takes the smallest average that reaches a valid pixel.
    """
    markers = marker_mask(image_f, marker_size_px)
    if not markers.any():
        return image_f
    valid = (~markers).astype(np.float32)
    valid_colour = image_f * valid[..., None]
    filled = image_f.copy()
    missing = markers
    width = 3
    while missing.any() and width <= 2 * marker_size_px + 1:
        weight = _box(valid, width)
        reached = missing & (weight > 1e-3)
        filled[reached] = _box(valid_colour, width)[reached] / weight[reached][:, None]
        missing = missing & ~reached
        width = 2 * width + 1
    return filled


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
    return np.maximum(np.maximum(image[..., 0], image[..., 1]), image[..., 2])


def _box(image: np.ndarray, width: int) -> np.ndarray:
    return cv2.boxFilter(image, -1, (width, width), borderType=cv2.BORDER_REFLECT)


def _disc(diameter_px: float) -> np.ndarray:
    size = max(int(round(diameter_px)) | 1, 3)
    return cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (size, size))


def _as_image(image: np.ndarray, name: str) -> np.ndarray:
    """An (H, W, 3) colour image as float32, checked."""
    array = np.asarray(image)
    if array.ndim != 3 or array.shape[2] != 3 or min(array.shape[:2]) < 3:
        raise ValueError(f"{name} must be an (H, W, 3) colour image, got shape {array.shape}")
    if array.dtype != np.uint8 and array.dtype.kind != "f":
        raise ValueError(f"{name} must be uint8 or float (0-255 scale), got dtype {array.dtype}")
    if array.dtype.kind == "f" and not np.all(np.isfinite(array)):
        raise ValueError(f"{name} has non-finite values")
    return array.astype(np.float32, copy=False)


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
