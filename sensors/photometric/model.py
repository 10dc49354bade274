"""The photometric model: colour change -> surface slope -> indentation depth in mm, per frame.

The gel's shading encodes its slope, but how depends on the lights, the camera and the place
in the image, so a small network (`network.py`) learns the mapping from ball presses
(`fitting.calibrate`). `PhotometricModel.depth` is the per-frame path: the contact
(`contact_mask.py`), the slopes the network reads inside it from each pixel's features
(`features.py`) with the marker dots filled (`marker_fill.py`), integrated
(`poisson.integrate`) inside the contact only (slopes outside count as zero), in a window
around each separate part of it with zero depth on the window's border. The features, the
network and the integration only ever see the contact's window.

Conventions:

- Images are (H, W, 3), uint8 or float on the same 0-255 scale, channels in any fixed order
  (calibrate and measure with the same one). `background` is the gel with nothing touching.
- Pixel positions are (col, row); slopes are d(depth_mm)/d(x_mm) along columns (`gx`) and
  along rows (`gy`), dimensionless; depth is positive into the gel.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import cv2
import numpy as np

from trrg_bt.sensors.calibration import store
from trrg_bt.sensors.calibration.store import CalibrationError
from trrg_bt.sensors.photometric.contact_mask import (
    GROW_REACH_PX,
    Contact,
    grow_contact,
    shallow_seed,
    threshold_contact,
)
from trrg_bt.sensors.photometric.features import (
    change_feature_count,
    feature_count,
    pixel_features,
)
from trrg_bt.sensors.photometric.images import checked_image, in_crop, mask_bounds, window_around
from trrg_bt.sensors.photometric.marker_fill import WindowFill, fill_markers
from trrg_bt.sensors.photometric.network import forward
from trrg_bt.sensors.poisson import integrate

FORMAT_VERSION = 6  # 2: grow_threshold; 3: seed_threshold; 4-5: presses over the whole gel;
# 6: fitted on the flat gel far from the presses too
FILE_FORMAT = store.FileFormat(
    "photometric model",
    FORMAT_VERSION,
    (
        "image_shape",
        "mm_per_px",
        "contact_threshold",
        "grow_threshold",
        "seed_threshold",
        "marker_size_px",
        "box_widths_px",
        "weight_0",
    ),
)
POISSON_MARGIN_PX = 16  # integration window beyond the contact's bounding box


@dataclass(frozen=True, eq=False)
class PhotometricModel:
    """Calibrated colour -> slope mapping for one sensor; make with
    `fitting.calibrate` or `load`."""

    image_shape: tuple[int, int]
    mm_per_px: float
    contact_threshold: float  # colour levels of |frame - background| that count as contact
    grow_threshold: float  # colour levels of the smoothed change that extend a contact
    seed_threshold: float  # colour levels of the widely smoothed change that seed a shallow one
    marker_size_px: int
    box_widths_px: tuple[int, ...]
    weights: tuple[np.ndarray, ...]  # layer matrices and biases, alternating; raw features in
    _fill: WindowFill = field(init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_fill", WindowFill(self.image_shape, self.marker_size_px))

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
        arrays = {
            "image_shape": np.array(self.image_shape),
            "mm_per_px": np.array(self.mm_per_px),
            "contact_threshold": np.array(self.contact_threshold),
            "grow_threshold": np.array(self.grow_threshold),
            "seed_threshold": np.array(self.seed_threshold),
            "marker_size_px": np.array(self.marker_size_px),
            "box_widths_px": np.array(self.box_widths_px),
        }
        arrays.update({f"weight_{k}": w for k, w in enumerate(self.weights)})
        return store.save_npz(path, FILE_FORMAT, arrays)

    @classmethod
    def load(cls, path: str | Path) -> PhotometricModel:
        """Read a model written by `save`.

        Raises:
            FileNotFoundError: if there is no such file.
            CalibrationError: if the file is not a photometric model, is of another format
                version, or its network does not fit the features.
        """
        data = store.load_npz(path, FILE_FORMAT)
        n_weights = sum(1 for key in data if key.startswith("weight_"))
        model = cls(
            image_shape=tuple(int(v) for v in data["image_shape"]),
            mm_per_px=float(data["mm_per_px"]),
            contact_threshold=float(data["contact_threshold"]),
            grow_threshold=float(data["grow_threshold"]),
            seed_threshold=float(data["seed_threshold"]),
            marker_size_px=int(data["marker_size_px"]),
            box_widths_px=tuple(int(v) for v in data["box_widths_px"]),
            weights=tuple(data[f"weight_{k}"] for k in range(n_weights)),
        )
        n_features = feature_count(model.box_widths_px)
        shapes = [w.shape for w in model.weights]
        if len(shapes) < 2 or shapes[0][:1] != (n_features,) or shapes[-1] != (2,):
            raise CalibrationError(
                f"{path}: network weights of shapes {shapes} do not fit the features"
            )
        return model

    def _threshold_contact(self, frame, background):
        """`contact_mask.threshold_contact` with this model's settings, its filled crop wide
        enough for the growth and the features round it (so neither fills again)."""
        reach = GROW_REACH_PX + max(self.box_widths_px)
        return threshold_contact(frame, background, self._fill, self.contact_threshold, reach)

    def _check_pair(self, frame, background) -> tuple[np.ndarray, np.ndarray]:
        """Both images checked (shape, type, finite values), as given: uint8 or float."""
        frame = checked_image(frame, "frame")
        background = checked_image(background, "background")
        for name, image in (("frame", frame), ("background", background)):
            if image.shape[:2] != self.image_shape:
                raise ValueError(
                    f"{name} is {image.shape[0]}x{image.shape[1]} px (rows x cols) but the model"
                    f" was calibrated on {self.image_shape[0]}x{self.image_shape[1]} px images"
                )
        return frame, background

    def depth_and_window(
        self, frame, background, contact_mask=None, shallow=True
    ) -> tuple[np.ndarray, tuple[slice, slice] | None]:
        """`depth`, and the window outside which it is 0 (None if there is no contact), so
        that later stages need not search the whole map. `shallow=False`: no contact seeded
        from the wide change (`shallow_depth_and_window` is that alone)."""
        slopes = self._slopes(frame, background, contact_mask, shallow)
        return self._integrated(slopes)

    def shallow_depth_and_window(
        self, frame, background
    ) -> tuple[np.ndarray, tuple[slice, slice] | None]:
        """`depth_and_window` of a contact too shallow for the colour threshold, seeded from
        the wide change alone (`contact_mask.shallow_seed`): for a frame in which nothing
        else found one."""
        frame, background = self._check_pair(frame, background)
        seed = shallow_seed(frame, background, self.seed_threshold)
        if seed is None:
            return np.zeros(self.image_shape), None
        found = Contact(seed, None, None, None)
        return self._integrated(self._grown_slopes(found, frame, background))

    def _integrated(self, slopes: _Slopes) -> tuple[np.ndarray, tuple[slice, slice] | None]:
        """The slopes integrated on a window round each separate part of the contact, and
        the window round them all.

        One window round parts far apart would let a small part's error (a marker dot a
        pixel off its reference near the patch's rim) spread over the whole window as a
        wide shallow bump: the integration's least squares has nowhere else to put it.
        Windows of parts apart may still overlap; there their depths add (it is linear).
        """
        depth_mm = np.zeros(self.image_shape)
        if slopes.values is None:
            return depth_mm, None
        rows, cols = np.nonzero(slopes.inside)
        part = _parts(slopes.inside, POISSON_MARGIN_PX)[rows, cols]
        rows += slopes.window[0].start
        cols += slopes.window[1].start
        for index in np.unique(part):
            mine = part == index
            window = window_around(rows[mine], cols[mine], POISSON_MARGIN_PX, self.image_shape)
            shape = (window[0].stop - window[0].start, window[1].stop - window[1].start)
            slope_x, slope_y = np.zeros(shape), np.zeros(shape)
            at = (rows[mine] - window[0].start, cols[mine] - window[1].start)
            slope_x[at] = slopes.values[mine, 0]
            slope_y[at] = slopes.values[mine, 1]
            depth_mm[window] += integrate(slope_x * self.mm_per_px, slope_y * self.mm_per_px)
        return depth_mm, window_around(rows, cols, POISSON_MARGIN_PX, self.image_shape)

    def _slopes(self, frame, background, contact_mask, shallow=True) -> _Slopes:
        """The network's slopes on the contact, and where they are."""
        frame, background = self._check_pair(frame, background)
        margin = max(self.box_widths_px)
        if contact_mask is None:
            found = self._threshold_contact(frame, background)
            if found.crop is None:
                seed = shallow_seed(frame, background, self.seed_threshold) if shallow else None
                if seed is None:
                    return _Slopes(found.mask, None, None, None)
                found = Contact(seed, None, None, None)
            return self._grown_slopes(found, frame, background)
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
            rows, cols = mask_bounds(contact)
            window = window_around(rows, cols, margin, self.image_shape)
            # the frame's markers filled within the window, the background's as on the whole
            frame_window = fill_markers(frame[window], self.marker_size_px)
            background_window = self._fill.background_part(background, window)
        inside = contact[window]
        features = pixel_features(
            frame_window,
            background_window,
            inside,
            window,
            self.image_shape,
            self.box_widths_px,
        )
        return _Slopes(contact, window, inside, self._read(features))

    def _read(self, features: np.ndarray) -> np.ndarray:
        """The network's slopes of pixels with these features, less what it reads on the same
        pixels unchanged (their colour change zero): a flat gel has no slope. A network
        fitted on presses alone was not zero there (on one simulated roller a mean gx of
        -0.05 over a contact at rest, which tilted a pen's felt axis 2 deg); fitted on the
        flat gel too it is near zero, and this makes it exact."""
        unchanged = features.copy()
        unchanged[:, : change_feature_count(self.box_widths_px)] = 0.0
        both = forward(self.weights, np.concatenate([features, unchanged]))
        return both[: len(features)] - both[len(features) :]

    def _grown_slopes(self, found: Contact, frame, background) -> _Slopes:
        """The network's slopes on `found` grown by hysteresis (`contact_mask.grow_contact`)."""
        margin = max(self.box_widths_px)
        contact, grown_at, frame_grown, background_grown = grow_contact(
            found, frame, background, self._fill, self.grow_threshold, margin
        )
        rows, cols = mask_bounds(contact)
        window = window_around(rows, cols, margin, self.image_shape)
        inner = in_crop(window, grown_at)
        inside = contact[window]
        features = pixel_features(
            frame_grown[inner],
            background_grown[inner],
            inside,
            window,
            self.image_shape,
            self.box_widths_px,
        )
        return _Slopes(contact, window, inside, self._read(features))


def _parts(mask: np.ndarray, margin_px: int) -> np.ndarray:
    """A label per pixel of `mask`: pixels within 2 `margin_px` of each other (so that
    their integration windows would overlap) share one."""
    size = 2 * margin_px + 1
    near = cv2.dilate(mask.astype(np.uint8), np.ones((size, size), np.uint8))
    return cv2.connectedComponents(near, connectivity=8)[1]


class _Slopes(NamedTuple):
    mask: np.ndarray  # (H, W) bool, the contact
    window: tuple[slice, slice] | None  # the features' window round it (None: no contact)
    inside: np.ndarray | None  # mask[window]
    values: np.ndarray | None  # (n, 2) float32 slopes of the inside pixels, in raster order
