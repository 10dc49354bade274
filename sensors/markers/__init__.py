"""The marker stage of the tactile pipeline: the gel's black markers found in an unwarped
tactile image (`detection`), set from the gel's geometry that calibration measures
(`geometry`), and each reference-frame marker matched to where it is in the current frame
(`tracking`, after the paper's Random Optimization: its `motion_prior` and its sampler in
`random_optimization`). Shear is read from the matched markers' displacement field.

numpy, scipy and OpenCV only; no state (the sampler reuses its lookup tables between calls,
one set per thread, and leaves them empty), no runner needed. Coordinates are pixels,
(col, row) = (x, y), pixel centres at integer coordinates.
"""

from trrg_bt.sensors.markers.detection import (
    DEFAULT_BACKGROUND_PX,
    DEFAULT_DARKNESS_THRESHOLD,
    DEFAULT_MAX_AREA_PX,
    DEFAULT_MAX_ELONGATION,
    DEFAULT_MIN_AREA_PX,
    DEFAULT_MIN_FILL,
    detect,
)
from trrg_bt.sensors.markers.geometry import FILE_FORMAT, MarkerGeometry, measure_geometry
from trrg_bt.sensors.markers.tracking import (
    DEFAULT_K_MISMATCH,
    DEFAULT_MAX_CANDIDATES,
    DEFAULT_SAMPLES,
    DEFAULT_THRESHOLD_PX,
    NEIGHBOUR_RADIUS_PER_SPACING,
    PRIORS,
    SEARCH_MARGIN_PX,
    MarkerTrack,
    ReferenceMarkers,
    reference_markers,
    track,
    track_nearest,
)

__all__ = [
    "DEFAULT_BACKGROUND_PX",
    "DEFAULT_DARKNESS_THRESHOLD",
    "DEFAULT_K_MISMATCH",
    "DEFAULT_MAX_AREA_PX",
    "DEFAULT_MAX_CANDIDATES",
    "DEFAULT_MAX_ELONGATION",
    "DEFAULT_MIN_AREA_PX",
    "DEFAULT_MIN_FILL",
    "DEFAULT_SAMPLES",
    "DEFAULT_THRESHOLD_PX",
    "FILE_FORMAT",
    "NEIGHBOUR_RADIUS_PER_SPACING",
    "PRIORS",
    "SEARCH_MARGIN_PX",
    "MarkerGeometry",
    "MarkerTrack",
    "ReferenceMarkers",
    "detect",
    "measure_geometry",
    "reference_markers",
    "track",
    "track_nearest",
]
