"""`TactileFrame`: what one roller's tactile sensor reports, the only view behaviours get.

Sensors publish one per camera frame on the blackboard at `/tactile/<finger>`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from trrg_bt.lazy_import import lazy_module

np = lazy_module("numpy")


def tactile_key(finger: str) -> str:
    """The blackboard key of a finger's latest TactileFrame."""
    return f"/tactile/{finger}"


@dataclass(frozen=True)
class TactileQuality:
    stale: bool = False  # no new camera frame within the expected period
    low_encoder_confidence: bool = False
    too_few_markers: bool = False

    @property
    def ok(self) -> bool:
        return not (self.stale or self.low_encoder_confidence or self.too_few_markers)


@dataclass(frozen=True)
class TactileFrame:
    """Contact, force and shear features of one camera frame of one roller.

    Surface coordinates follow the paper's roller map: `u` along the roller's axis
    (latitude), `v` around it (longitude); millimetres are arc lengths on the surface,
    x along the roller's axis and y around it. `shear_n` is the tangential force the object
    exerts on the gel (x along +u, y along +v); a positive roller speed moves the surface
    towards -v, so a roller dragged against a held object feels +y.
    """

    finger: str
    capture_time_s: float
    sequence: int
    reference_index: int = -1
    reference_confidence: float = 0.0
    contact: bool = False
    contact_centroid_px: tuple[float, float] = (0.0, 0.0)  # unwarped image (col, row)
    contact_centroid_uv: tuple[float, float] = (0.0, 0.0)  # surface coordinates, rad
    contact_centroid_mm: tuple[float, float] = (0.0, 0.0)  # on the roller surface
    contact_area_mm2: float = 0.0
    contact_axes: np.ndarray = field(default_factory=lambda: np.eye(2))  # rows: major, minor
    contact_axis_lengths_mm: tuple[float, float] = (0.0, 0.0)
    depth_mm: np.ndarray | None = None
    normal_force_n: float = 0.0
    marker_positions_px: np.ndarray | None = None  # N x 2
    marker_displacements_px: np.ndarray | None = None  # N x 2
    shear_mm: tuple[float, float] = (0.0, 0.0)  # mean marker displacement, x and y
    shear_n: tuple[float, float] = (0.0, 0.0)
    torsion_n_m: float = 0.0
    shear_transient_n_s: float = 0.0  # magnitude of the shear's high-passed rate of change
    quality: TactileQuality = field(default_factory=TactileQuality)
    # The images the features came from, for display and recording (not copied): the raw
    # camera frame and the unwarped one (rows around the roller, +v at the top).
    raw_image: np.ndarray | None = field(default=None, repr=False, compare=False)
    unwarped_image: np.ndarray | None = field(default=None, repr=False, compare=False)
