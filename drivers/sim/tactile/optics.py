"""The simulated tactile camera's optics: a wide-angle Raspberry Pi camera that sees the
roller's sensing patch in a flat mirror, and the maps between roller (u, v) and pixels.

These are the simulator's ground-truth numbers. Only the renderers use them; perception
code must never receive them and calibrates its own from images, as on the real hand.

Frames (the stator frame, the paper's A5/B5): z along the rolling axis, the camera at the
bottom (-z) end; x from the axis towards the middle of the sensing patch. Roller surface
points are the paper's f(u, v) in this frame, with v the *stator* longitude: the patch is
|v| <= 45 deg, the full 56 mm length. A point printed on the rotor at longitude v_rotor is
seen at v = v_rotor + roller_angle.

Layout (paper, Fig. 2D): the camera is tilted 20 deg off the rolling axis towards a mirror
lying behind the axis at 20 deg to it; the mirror folds the central ray to 60 deg from the
axis (30 deg off the patch normal), so the patch is seen obliquely, its near (-z) end
larger than its far end, and mirror-reversed. Refraction in the acrylic and the gel is
not modelled (a calibrated camera absorbs most of it).

The two simulated sensors are not built to the drawing: each camera sits a little off
its nominal place and turned a little (`MOUNTED_OPTICS`, per finger), as a camera board
screwed into a printed stator does, and only calibration from images knows where.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np

from trrg_bt.hand_model.limits import FINGERS
from trrg_bt.hand_model.roller_geometry import RollerGeometry
from trrg_bt.hand_model.rotations import rotation_matrix

# Pixel classes of `PixelSurfaceMap.view`.
VIEW_HOUSING = 0  # the stator's housing, seen directly or past the mirror's ends
VIEW_GEL = 1  # the coated gel, seen in the mirror
VIEW_END_CAP = 2  # an acrylic end ring of the roller (z = +-28 mm), seen in the mirror
VIEW_LED_BAR_POS_V = 3  # the LED bar on the mirror's +v edge (red)
VIEW_LED_BAR_NEG_V = 4  # the LED bar on the mirror's -v edge (blue)


@dataclass(frozen=True)
class LensModel:
    """Pinhole + Brown-Conrady distortion (OpenCV's 5-coefficient model), 640 x 480.

    106 deg x 80 deg, 120 deg across the diagonal: the paper's 120 deg lens. Strong barrel
    distortion (a point 50 deg off axis lands 26 % nearer the centre than a pinhole
    would put it), monotonic out to the image corners.
    """

    width_px: int = 640
    height_px: int = 480
    fx_px: float = 340.0
    fy_px: float = 340.0
    cx_px: float = 322.4
    cy_px: float = 236.9
    k1: float = -0.280
    k2: float = 0.075
    p1: float = 0.0006
    p2: float = -0.0004
    k3: float = -0.0060

    def camera_matrix(self) -> np.ndarray:
        return np.array(
            [[self.fx_px, 0.0, self.cx_px], [0.0, self.fy_px, self.cy_px], [0.0, 0.0, 1.0]]
        )

    def distortion_coefficients(self) -> np.ndarray:
        """(k1, k2, p1, p2, k3), the order cv2.calibrateCamera returns."""
        return np.array([self.k1, self.k2, self.p1, self.p2, self.k3])

    def distort(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Ideal normalised coordinates -> distorted normalised coordinates."""
        r2 = x * x + y * y
        radial = 1.0 + r2 * (self.k1 + r2 * (self.k2 + r2 * self.k3))
        xd = x * radial + 2 * self.p1 * x * y + self.p2 * (r2 + 2 * x * x)
        yd = y * radial + self.p1 * (r2 + 2 * y * y) + 2 * self.p2 * x * y
        return xd, yd

    def undistort(self, xd: np.ndarray, yd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Distorted -> ideal normalised coordinates (Newton's method, to ~1e-12)."""
        xd, yd = np.asarray(xd, float), np.asarray(yd, float)
        x, y = xd.copy(), yd.copy()
        for _ in range(30):
            r2 = x * x + y * y
            radial = 1.0 + r2 * (self.k1 + r2 * (self.k2 + r2 * self.k3))
            slope = self.k1 + r2 * (2 * self.k2 + 3 * self.k3 * r2)  # d radial / d r2
            fx, fy = self.distort(x, y)
            ex, ey = xd - fx, yd - fy
            a = radial + 2 * x * x * slope + 2 * self.p1 * y + 6 * self.p2 * x
            b = 2 * x * y * slope + 2 * self.p1 * x + 2 * self.p2 * y
            d = radial + 2 * y * y * slope + 6 * self.p1 * y + 2 * self.p2 * x
            det = a * d - b * b
            x = x + (d * ex - b * ey) / det
            y = y + (a * ey - b * ex) / det
            if max(np.abs(ex).max(initial=0.0), np.abs(ey).max(initial=0.0)) < 1e-13:
                break
        return x, y

    def to_pixels(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Ideal normalised coordinates -> pixels (..., 2), OpenCV's convention."""
        xd, yd = self.distort(x, y)
        return np.stack([self.fx_px * xd + self.cx_px, self.fy_px * yd + self.cy_px], axis=-1)

    def from_pixels(self, pixels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pixels (..., 2) -> ideal normalised coordinates."""
        pixels = np.asarray(pixels, float)
        xd = (pixels[..., 0] - self.cx_px) / self.fx_px
        yd = (pixels[..., 1] - self.cy_px) / self.fy_px
        return self.undistort(xd, yd)

    def field_of_view_deg(self) -> tuple[float, float, float]:
        """(horizontal, vertical, diagonal) field of view across the image."""
        w, h = self.width_px - 1, self.height_px - 1
        corners = np.array([[0, self.cy_px], [w, self.cy_px], [self.cx_px, 0], [self.cx_px, h]])
        corners = np.vstack([corners, [[0, 0], [w, h]]])
        x, y = self.from_pixels(corners)
        ang = np.degrees(np.arctan(np.hypot(x, y)))
        return float(ang[0] + ang[1]), float(ang[2] + ang[3]), float(ang[4] + ang[5])


@dataclass(frozen=True)
class FlatMirror:
    """A trapezoid in a plane: `point`, unit `normal` (reflective side), `tangent`, `lateral`.

    It spans `along_m` on the tangent (from `point`); its half-width grows linearly from
    `half_width_m[0]` at the near (camera) end to `half_width_m[1]` at the far end.
    """

    point_m: np.ndarray
    normal: np.ndarray
    tangent: np.ndarray
    lateral: np.ndarray
    along_m: tuple[float, float]
    half_width_m: tuple[float, float]

    def reflect_points(self, points: np.ndarray) -> np.ndarray:
        offset = (points - self.point_m) @ self.normal
        return points - 2.0 * offset[..., None] * self.normal

    def reflect_directions(self, directions: np.ndarray) -> np.ndarray:
        return directions - 2.0 * (directions @ self.normal)[..., None] * self.normal

    def local(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(along, lateral) coordinates of points in the mirror's plane."""
        rel = points - self.point_m
        return rel @ self.tangent, rel @ self.lateral

    def contains(self, along: np.ndarray, lateral: np.ndarray) -> np.ndarray:
        lo, hi = self.along_m
        w_lo, w_hi = self.half_width_m
        half_width = w_lo + (w_hi - w_lo) * (along - lo) / (hi - lo)
        return (along >= lo) & (along <= hi) & (np.abs(lateral) <= half_width)


@dataclass(frozen=True)
class PixelSurfaceMap:
    """What every pixel of the raw frame sees (arrays H x W).

    `u_rad`, `v_rad`: surface coordinates of the gel point seen (stator longitude; NaN
    where no gel is seen); `view`: a VIEW_* class; `mirror_along_m`, `mirror_lateral_m`:
    where the pixel's ray meets the mirror's plane (NaN if it does not reach it);
    `mirror_hit_m`: that crossing point and `view_dir` the ray's direction after the
    mirror (stator frame, H x W x 3); `exit_m`: where the ray leaves the roller's inside.
    """

    u_rad: np.ndarray
    v_rad: np.ndarray
    view: np.ndarray
    mirror_along_m: np.ndarray
    mirror_lateral_m: np.ndarray
    mirror_hit_m: np.ndarray
    view_dir: np.ndarray
    exit_m: np.ndarray


@dataclass(frozen=True)
class TactileOptics:
    """Camera + mirror + roller: the optical layout of one finger's tactile sensor.

    All lengths in metres, angles in radians. The defaults are the simulated TRRG sensor.
    """

    roller: RollerGeometry = field(default_factory=RollerGeometry)
    lens: LensModel = field(default_factory=LensModel)
    camera_position_m: tuple[float, float, float] = (-0.002, 0.0, -0.022)
    camera_tilt_rad: float = math.radians(20.0)  # optical axis off the rolling axis
    # How the camera as mounted is turned from the drawing's: a rotation vector in the
    # camera's own frame (x image right, y image down, z the optical axis).
    camera_mount_rotation_rad: tuple[float, float, float] = (0.0, 0.0, 0.0)
    mirror_angle_rad: float = math.radians(20.0)  # mirror plane to the rolling axis
    mirror_point_m: tuple[float, float, float] = (-0.006, 0.0, -0.010)
    mirror_along_m: tuple[float, float] = (-0.0110, 0.0355)  # from mirror_point, up the roller
    mirror_half_width_m: tuple[float, float] = (0.0061, 0.0128)  # near and far end
    patch_half_angle_rad: float = math.pi / 4  # the 90 deg sensing patch
    # The gel is seen out to +-50 deg; the LED bars along the mirror's long edges hide
    # 50..56 deg (red on the +v side, blue on the -v side); beyond is the housing.
    visible_half_angle_rad: float = math.radians(50.0)
    led_bar_half_angle_rad: float = math.radians(56.0)
    # The encoder band, as arc length from the roller's bottom (-z) end along u.
    encoder_band_m: tuple[float, float] = (0.0006, 0.0041)

    # --- the layout -------------------------------------------------------------------
    @cached_property
    def camera_rotation(self) -> np.ndarray:
        """Rows: the camera's x (image right), y (image down) and optical axis, in stator
        coordinates; it maps stator directions to camera directions."""
        c, s = math.cos(self.camera_tilt_rad), math.sin(self.camera_tilt_rad)
        drawn = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
        return rotation_matrix(self.camera_mount_rotation_rad).T @ drawn

    @cached_property
    def camera_center(self) -> np.ndarray:
        return np.asarray(self.camera_position_m, float)

    @cached_property
    def mirror(self) -> FlatMirror:
        c, s = math.cos(self.mirror_angle_rad), math.sin(self.mirror_angle_rad)
        return FlatMirror(
            point_m=np.asarray(self.mirror_point_m, float),
            normal=np.array([c, 0.0, -s]),
            tangent=np.array([s, 0.0, c]),
            lateral=np.array([0.0, 1.0, 0.0]),
            along_m=self.mirror_along_m,
            half_width_m=self.mirror_half_width_m,
        )

    @property
    def u_range_rad(self) -> tuple[float, float]:
        return -self.roller.u_max, self.roller.u_max

    @property
    def v_range_rad(self) -> tuple[float, float]:
        """The sensing patch's stator longitudes."""
        return -self.patch_half_angle_rad, self.patch_half_angle_rad

    @property
    def encoder_band_u_rad(self) -> tuple[float, float]:
        lo = -self.roller.u_max + self.encoder_band_m[0] / self.roller.r0_m
        hi = -self.roller.u_max + self.encoder_band_m[1] / self.roller.r0_m
        return lo, hi

    def patch_grid(self, n_u: int, n_v: int) -> tuple[np.ndarray, np.ndarray]:
        """The (u, v) sample points of an n_u x n_v map over the patch (both ends included).

        Depth and shear maps given to the renderer are sampled on this grid: row i at
        u_i = linspace(-u_max, u_max, n_u)[i], column j at v_j = linspace(-45, 45 deg, n_v)[j].
        """
        if n_u < 2 or n_v < 2:
            raise ValueError(f"a patch grid needs at least 2 x 2 points, got {n_u} x {n_v}")
        return np.linspace(*self.u_range_rad, n_u), np.linspace(*self.v_range_rad, n_v)

    # --- surface -> pixels ------------------------------------------------------------
    def project_points(self, points_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pixels (..., 2) at which stator-frame points are seen in the mirror, and whether
        they are (in front of the camera, the line of sight inside the mirror)."""
        points = np.asarray(points_m, float)
        mirror = self.mirror
        virtual = mirror.reflect_points(points)  # the camera sees the mirrored scene
        rel = virtual - self.camera_center
        cam = rel @ self.camera_rotation.T
        depth = cam[..., 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            x, y = cam[..., 0] / depth, cam[..., 1] / depth
            pixels = self.lens.to_pixels(x, y)
            # where the line of sight camera -> virtual point crosses the mirror's plane
            t = ((mirror.point_m - self.camera_center) @ mirror.normal) / (rel @ mirror.normal)
            crossing = self.camera_center + t[..., None] * rel
        along, lateral = mirror.local(crossing)
        visible = (depth > 0) & (t > 0) & (t < 1) & mirror.contains(along, lateral)
        return pixels, visible

    def surface_points(self, u: np.ndarray, v: np.ndarray, depth_m: np.ndarray | float = 0.0):
        """Stator-frame points of the gel surface at (u, v), indented by `depth_m`."""
        u, v, depth = np.broadcast_arrays(np.asarray(u, float), np.asarray(v, float), depth_m)
        return self.roller.point(u, v) - depth[..., None] * self.roller.normal(u, v)

    def project_surface(
        self, u: np.ndarray, v: np.ndarray, depth_m: np.ndarray | float = 0.0
    ) -> tuple[np.ndarray, np.ndarray]:
        """Pixels (..., 2) of gel points (u, v) (indented by `depth_m`), and visibility."""
        return self.project_points(self.surface_points(u, v, depth_m))

    # --- pixels -> surface ------------------------------------------------------------
    @cached_property
    def pixel_normalised(self) -> tuple[np.ndarray, np.ndarray]:
        """Ideal normalised coordinates (x, y) of every pixel centre, H x W each."""
        lens = self.lens
        cols, rows = np.meshgrid(np.arange(lens.width_px), np.arange(lens.height_px))
        return lens.from_pixels(np.stack([cols, rows], axis=-1).astype(float))

    def vignetting(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Relative illumination at normalised coordinates: 0.35 + 0.65 cos^3(field angle),
        1 on the axis, ~0.5 at the image's side edges."""
        return 0.35 + 0.65 / (1.0 + x * x + y * y) ** 1.5

    @cached_property
    def pixel_surface_map(self) -> PixelSurfaceMap:
        """Ray-traces every pixel centre once: camera -> mirror -> roller's inside."""
        x, y = self.pixel_normalised
        rays_cam = np.stack([x, y, np.ones_like(x)], axis=-1)
        rays = rays_cam @ self.camera_rotation  # camera -> stator directions
        rays /= np.linalg.norm(rays, axis=-1, keepdims=True)
        mirror = self.mirror
        origin = self.camera_center
        toward = rays @ mirror.normal
        with np.errstate(divide="ignore", invalid="ignore"):
            t = ((mirror.point_m - origin) @ mirror.normal) / toward
        reaches = (toward < 0) & (t > 0)
        t = np.where(reaches, t, 0.0)
        hits = origin + t[..., None] * rays
        along, lateral = mirror.local(hits)
        along = np.where(reaches, along, np.nan)
        lateral = np.where(reaches, lateral, np.nan)
        in_mirror = reaches & mirror.contains(along, lateral)
        directions = mirror.reflect_directions(rays)
        exit_m, through_side = self._leave_roller(hits, directions)
        u, v = self.roller.surface_coordinates(exit_m)
        view = np.full(x.shape, VIEW_HOUSING, np.int8)
        side = in_mirror & through_side
        view[side & (np.abs(v) <= self.visible_half_angle_rad)] = VIEW_GEL
        bar = side & (np.abs(v) > self.visible_half_angle_rad)
        bar &= np.abs(v) <= self.led_bar_half_angle_rad
        view[bar & (v > 0)] = VIEW_LED_BAR_POS_V
        view[bar & (v < 0)] = VIEW_LED_BAR_NEG_V
        view[in_mirror & ~through_side] = VIEW_END_CAP
        gel = view == VIEW_GEL
        return PixelSurfaceMap(
            u_rad=np.where(gel, u, np.nan),
            v_rad=np.where(gel, v, np.nan),
            view=view,
            mirror_along_m=along,
            mirror_lateral_m=lateral,
            mirror_hit_m=hits,
            view_dir=directions,
            exit_m=exit_m,
        )

    def _leave_roller(self, origins: np.ndarray, directions: np.ndarray):
        """Where rays from inside the roller leave it (bisection; the inside is convex), and
        whether through the gel (True) or an end ring (False)."""
        half_m = self.roller.r0_m * math.sin(self.roller.u_max)

        def inside(points):
            z = points[..., 2]
            rho = np.hypot(points[..., 0], points[..., 1])
            surface = np.sqrt(np.maximum(self.roller.r0_m**2 - z * z, 0.0)) - self.roller.d0_m
            return (np.abs(z) < half_m) & (rho < surface)

        lo = np.zeros(origins.shape[:-1])
        hi = np.full(origins.shape[:-1], 0.2)
        for _ in range(48):
            mid = 0.5 * (lo + hi)
            ok = inside(origins + mid[..., None] * directions)
            lo = np.where(ok, mid, lo)
            hi = np.where(ok, hi, mid)
        points = origins + hi[..., None] * directions
        through_side = np.abs(points[..., 2]) < half_m - 1e-7
        return points, through_side

    def patch_mask(self) -> np.ndarray:
        """Pixels (H x W bool) that see the 90 deg x 56 mm sensing patch."""
        m = self.pixel_surface_map
        with np.errstate(invalid="ignore"):
            return (m.view == VIEW_GEL) & (np.abs(m.v_rad) <= self.patch_half_angle_rad)

    def encoder_mask(self) -> np.ndarray:
        """Pixels (H x W bool) that see the encoder band (within the patch)."""
        lo, hi = self.encoder_band_u_rad
        u = self.pixel_surface_map.u_rad
        with np.errstate(invalid="ignore"):
            return self.patch_mask() & (u >= lo) & (u <= hi)

    def pixel_density_px_per_mm(self, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Pixels per millimetre of surface arc at (u, v): (..., 2), along u then along v."""
        u, v = np.broadcast_arrays(np.asarray(u, float), np.asarray(v, float))
        h = 1e-5
        du_m, dv_m = self.roller.r0_m * h, self.roller.radius_at(u) * h
        pu = self.project_surface(u + h, v)[0] - self.project_surface(u - h, v)[0]
        pv = self.project_surface(u, v + h)[0] - self.project_surface(u, v - h)[0]
        along_u = np.linalg.norm(pu, axis=-1) / (2 * du_m * 1000)
        along_v = np.linalg.norm(pv, axis=-1) / (2 * dv_m * 1000)
        return np.stack([along_u, along_v], axis=-1)

    def unwarp_maps(self, px_per_mm: float = 8.0) -> tuple[np.ndarray, np.ndarray]:
        """cv2.remap maps taking a raw frame to the patch as a rectangle (for the docs).

        Columns run along u (bottom end on the left), rows around the roller (+v at the
        top), `px_per_mm` both ways: u as arc along the roller, v as arc at the mid-length
        radius (the paper's "33 mm x 56 mm when stretched to a plane").
        """
        width_mm = (self.u_range_rad[1] - self.u_range_rad[0]) * self.roller.r0_m * 1000
        height_mm = 2 * self.patch_half_angle_rad * self.roller.mid_radius_m * 1000
        cols = round(width_mm * px_per_mm)
        rows = round(height_mm * px_per_mm)
        u = self.u_range_rad[0] + (np.arange(cols) + 0.5) / cols * (
            self.u_range_rad[1] - self.u_range_rad[0]
        )
        v = self.patch_half_angle_rad * (1 - 2 * (np.arange(rows) + 0.5) / rows)
        grid_u, grid_v = np.meshgrid(u, v)
        pixels, visible = self.project_surface(grid_u, grid_v)
        pixels = np.where(visible[..., None], pixels, -1.0).astype(np.float32)
        return pixels[..., 0], pixels[..., 1]


@dataclass(frozen=True)
class CameraMountError:
    """How far one built sensor's camera is from the drawing: moved by `offset_m` (stator
    frame) and turned by `rotation_rad` (a rotation vector in the camera's frame)."""

    offset_m: tuple[float, float, float]
    rotation_rad: tuple[float, float, float]

    def applied_to(self, optics: TactileOptics) -> TactileOptics:
        moved = np.asarray(optics.camera_position_m) + np.asarray(self.offset_m)
        return replace(
            optics,
            camera_position_m=tuple(float(p) for p in moved),
            camera_mount_rotation_rad=self.rotation_rad,
        )


# The simulated hand's cameras as built (docs/simulator.md, "The imperfect hand"): a few
# tenths of a millimetre and about a degree each way, differently per finger. Fixed, not
# drawn per seed: a sensor is calibrated once (and the calibration cached by its optics).
CAMERA_MOUNT_ERRORS = {
    "A": CameraMountError(
        offset_m=(0.0003, -0.0002, 0.0004),
        rotation_rad=(math.radians(0.6), math.radians(-0.9), math.radians(1.1)),
    ),
    "B": CameraMountError(
        offset_m=(-0.0002, 0.0003, -0.0003),
        rotation_rad=(math.radians(-0.8), math.radians(0.5), math.radians(-1.3)),
    ),
}
MOUNTED_OPTICS = {f: CAMERA_MOUNT_ERRORS[f].applied_to(TactileOptics()) for f in FINGERS}
