"""The paper's tactile signal processing, raw camera frame in, `TactileFrame` out.

Per frame (Materials and Methods: Encoding, Surface Projection, 3D Reconstruction, Marker
Tracking): unwarp the raw image onto the roller surface; find the no-contact reference
from the encoder band; photometric stereo on the difference -> depth -> contact features;
markers detected and tracked against the reference's, less the motion the indentation
alone makes them seem to have (`parallax.py`) -> shear and torsion; the shear's transient.
The same code runs on the simulator's synthetic frames and the real camera's. The marker
tracker is a constructor parameter (`MarkerTracker`), so a benchmark can run the pipeline
with another one (a baseline, or a wrapper that records the tracker's calls).
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from typing import Protocol

import cv2
import numpy as np

from trrg_bt.hal.tactile_frame import TactileFrame, TactileQuality
from trrg_bt.hand_model.roller_geometry import RollerGeometry
from trrg_bt.sensors import markers
from trrg_bt.sensors.calibration.directory import SensorCalibration
from trrg_bt.sensors.contact import ContactFeatures, contact_features, contact_from_markers
from trrg_bt.sensors.parallax import ParallaxField
from trrg_bt.sensors.reference import measure_marker_geometry
from trrg_bt.sensors.roller_print import encoder_columns, gel_region
from trrg_bt.sensors.shear import ShearFeatures, shear_features
from trrg_bt.sensors.transient import ShearTransientDetector
from trrg_bt.sensors.unwarp import Unwarper

MIN_MARKER_FRACTION = 0.5  # of the reference's markers matched, else too_few_markers
SHEAR_CORE_RADIUS_MM = 3.0  # shear is the mean displacement this close to the contact centre
# The tracker's T, in marker pitches (0.6 mm on this hand's 2 mm grid): displacements up
# to ~half a pitch are matched.
TRACK_THRESHOLD_PER_PITCH = 0.3
STAGES = ("unwarp", "reference", "depth", "markers", "track", "contact", "features")


class MarkerTracker(Protocol):
    """What the pipeline asks of a marker tracker: match the reference's markers (where they
    would be without contact) to the frame's detections. `markers.track` is one."""

    def __call__(
        self,
        reference: markers.ReferenceMarkers,
        current_xy: np.ndarray,
        *,
        threshold_px: float,
        samples: int,
        seed: int,
    ) -> markers.MarkerTrack: ...


@dataclass
class StageTimes:
    """Seconds spent per stage on the last frame (for benchmarks and the recorder)."""

    seconds: dict[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class FrameImages:
    """The intermediate images of the last frame, for display and recording."""

    unwarped: np.ndarray
    background: np.ndarray
    depth_mm: np.ndarray
    contact_mask: np.ndarray


class TactilePipeline:
    """Processes one roller's frames in capture order; keeps the little state the paper's
    scheme needs (the last reference index, the transient filter).

    `tracker` matches the markers (default: the paper's Random Optimization,
    `markers.track`), called with `tracker_samples` samples and seed `seed` + the frame's
    sequence number.
    """

    def __init__(
        self,
        calibration: SensorCalibration,
        geometry: RollerGeometry | None = None,
        tracker_samples: int = 200,
        seed: int = 0,
        tracker: MarkerTracker = markers.track,
    ):
        self.calibration = calibration
        self.geometry = geometry or RollerGeometry()
        self.unwarper = Unwarper(calibration.camera, self.geometry, calibration.px_per_mm)
        self.parallax = ParallaxField(self.unwarper)
        self.px_per_mm = calibration.px_per_mm
        self.tracker = tracker
        self.tracker_samples = tracker_samples
        self.seed = seed
        self.detector = ShearTransientDetector()
        self.times = StageTimes()
        self.images: FrameImages | None = None
        self._previous_index: int | None = None
        self._reference_markers: dict[int, markers.ReferenceMarkers] = {}
        self.encoder_columns = encoder_columns(self.px_per_mm)
        self.region = gel_region(self.unwarper.visible_mask, self.px_per_mm)
        self._region_u8 = self.region.view(np.uint8)
        # the gel's markers as calibrated (measured from the references if the calibration
        # predates markers.json); detection and the tracker's T follow them
        self.marker_geometry = calibration.markers or measure_marker_geometry(
            calibration.reference, self.region
        )
        self.track_threshold_px = TRACK_THRESHOLD_PER_PITCH * self.marker_geometry.pitch_px

    def process(self, image: np.ndarray, capture_time_s: float, sequence: int, finger: str):
        """One raw frame (H x W x 3 uint8 RGB, the calibrated size) to a TactileFrame.

        Raises:
            ValueError: an image of the wrong size or dtype.
        """
        clock = _StageClock()
        unwarped = self.unwarper(image)
        clock.lap(self.times, "unwarp")
        table = self.calibration.reference
        match = table.lookup(unwarped, self._previous_index)
        low_confidence = not match.reliable
        self._previous_index = None if low_confidence else match.index
        background = table.background(match)
        clock.lap(self.times, "reference")
        measured = cv2.copyTo(unwarped, self._region_u8, background.copy())
        photometric = self.calibration.photometric
        depth_mm, depth_window = photometric.depth_and_window(measured, background, shallow=False)
        clock.lap(self.times, "depth")
        current = markers.detect(unwarped, mask=self.region, geometry=self.marker_geometry)
        # the reference's markers where the frame's would be without contact
        prepared = self._markers_of(match.index)
        reference = prepared.xy + np.array([0.0, match.row_offset_px])
        prepared = dataclasses.replace(prepared, xy=reference)
        clock.lap(self.times, "markers")
        track = self.tracker(
            prepared,
            current,
            threshold_px=self.track_threshold_px,
            samples=self.tracker_samples,
            seed=self.seed + sequence,
        )
        clock.lap(self.times, "track")
        contact = self._depth_contact(depth_mm, depth_window)
        if not contact.found:  # a light, sliding touch may show only in the markers
            pitch_mm = self.marker_geometry.pitch_px / self.px_per_mm
            contact = contact_from_markers(
                reference, track.displacement_px, depth_mm.shape, self.px_per_mm, pitch_mm
            )
        if not contact.found:  # too shallow for both: seeded from the wide colour change
            depth_mm, depth_window = photometric.shallow_depth_and_window(measured, background)
            contact = self._depth_contact(depth_mm, depth_window)
        clock.lap(self.times, "contact")
        frame = self._frame(
            finger, capture_time_s, sequence, match, contact, depth_mm, reference, track
        )
        frame = dataclasses.replace(
            frame,
            raw_image=image,
            unwarped_image=unwarped,
            quality=TactileQuality(
                low_encoder_confidence=low_confidence,
                too_few_markers=_matched_fraction(track.match) < MIN_MARKER_FRACTION,
            ),
        )
        clock.lap(self.times, "features")
        self.images = FrameImages(unwarped, background, depth_mm, contact.mask)
        return frame

    # --- parts --------------------------------------------------------------------------
    def _frame(
        self,
        finger,
        capture_time_s,
        sequence,
        match,
        contact: ContactFeatures,
        depth_mm,
        reference,
        track,
    ) -> TactileFrame:
        stiffness = self.calibration.stiffness
        shear = self.marker_shear(reference, track.displacement_px, depth_mm, contact)
        shear_n = stiffness.shear_n(shear.shear_mm) if contact.found else (0.0, 0.0)
        if contact.found:
            transient = self.detector.update(capture_time_s, shear_n)
        else:
            self.detector.reset()
            transient = 0.0
        centroid_uv = (
            self.unwarper.pixel_to_uv(*contact.centroid_px) if contact.found else (0.0, 0.0)
        )
        return TactileFrame(
            finger=finger,
            capture_time_s=capture_time_s,
            sequence=sequence,
            reference_index=int(match.index),
            reference_confidence=float(match.confidence),
            contact=contact.found,
            contact_centroid_px=contact.centroid_px,
            contact_centroid_uv=(float(centroid_uv[0]), float(centroid_uv[1])),
            contact_centroid_mm=_pair(self.unwarper.uv_to_mm(*centroid_uv))
            if contact.found
            else (0.0, 0.0),
            contact_area_mm2=contact.area_mm2,
            contact_axes=contact.axes * np.array([1.0, -1.0]),  # (x, y) mm components
            contact_axis_lengths_mm=contact.axis_lengths_mm,
            depth_mm=depth_mm,
            normal_force_n=stiffness.normal_force_n(contact.peak_depth_mm)
            if contact.found
            else 0.0,
            marker_positions_px=reference,
            marker_displacements_px=track.displacement_px,
            shear_mm=shear.shear_mm if contact.found else (0.0, 0.0),
            shear_n=shear_n,
            torsion_n_m=stiffness.torsion_n_m(shear.moment_mm2) if contact.found else 0.0,
            shear_transient_n_s=transient,
        )

    def marker_shear(
        self,
        reference_px: np.ndarray,
        displacement_px: np.ndarray,
        depth_mm: np.ndarray,
        contact: ContactFeatures,
        parallax: bool = True,
    ) -> ShearFeatures:
        """Shear features of the tracked marker motion over `contact`, less the motion the
        indentation alone makes the markers seem to have (`parallax=False`: left in, to
        compare)."""
        if parallax:
            displacement_px = displacement_px - self.parallax.displacement_px(
                reference_px, depth_mm
            )
        return shear_features(
            reference_px,
            displacement_px,
            self.px_per_mm,
            contact.mask if contact.found else None,
            contact.centroid_px if contact.found else None,
            core_radius_mm=SHEAR_CORE_RADIUS_MM,
        )

    def _depth_contact(self, depth_mm: np.ndarray, window) -> ContactFeatures:
        """`contact_features` of the depth map, worked out on the window outside which the
        depth is 0 (None: all of it is)."""
        if window is None:
            return ContactFeatures(False, np.zeros(depth_mm.shape, bool))
        found = contact_features(depth_mm[window], self.px_per_mm)
        mask = np.zeros(depth_mm.shape, bool)
        mask[window] = found.mask
        if not found.found:
            return ContactFeatures(False, mask)
        col, row = found.centroid_px
        return dataclasses.replace(
            found,
            mask=mask,
            centroid_px=(col + window[1].start, row + window[0].start),
        )

    def _markers_of(self, index: int) -> markers.ReferenceMarkers:
        """The reference image's markers and their neighbourhoods (once per reference)."""
        if index not in self._reference_markers:
            image = self.calibration.reference.images[index]
            detected = markers.detect(image, mask=self.region, geometry=self.marker_geometry)
            self._reference_markers[index] = markers.reference_markers(detected)
        return self._reference_markers[index]


def _pair(values) -> tuple[float, float]:
    return (float(values[0]), float(values[1]))


def _matched_fraction(match: np.ndarray) -> float:
    return float(np.mean(np.asarray(match) >= 0)) if len(match) else 0.0


class _StageClock:
    def __init__(self) -> None:
        self._last = time.perf_counter()

    def lap(self, times: StageTimes, stage: str) -> None:
        now = time.perf_counter()
        times.seconds[stage] = now - self._last
        self._last = now
