"""The simulated tactile camera: gel indentation and shear from the MuJoCo world, rendered
by `GelRenderer` and delivered through the HAL's `TactileCamera` with the camera latency.

At each capture (30 Hz per finger, `CameraTiming`) the backend calls `capture`, which
measures the gel's deformation over the sensing patch and keeps it; the frame is rendered
the first time `latest()` hands it out (rendering is deterministic in its inputs and the
frame's seed, so a lazy frame is the same frame; frames nobody reads cost no rendering).
In the camera-calibration scene (`SimSceneConfig.checkerboard`) a frame shows the
calibration tool's checkerboard instead of the gel (calibration_targets.py).

Indentation (the gel-compliance model). The sim's gel is lumped: the roller head sits on
a spring of `HandParams.gel_normal_stiffness_n_m` (k_n), so the object barely penetrates
the roller mesh (MuJoCo's soft-contact penetration is micrometres) while the head moves
back by F_n / k_n. The image shows that compression as an indentation with the object's
shape:
  0. Only the roller's MuJoCo contacts inside the patch (|v| <= 45 deg + 5 deg) count;
     none: a flat gel (the renderer's reference image), and no rays are cast.
  1. Rays from the roller centre (the stator site) outward through the patch grid's
     points of the undeformed surface (`mj_multiRay`; the finger's own roller body,
     visual geoms (group 1) and, unless the rollers touch, the other roller excluded)
     find the nearest object surface; g(u, v) = (hit distance - surface distance) x
     cos(ray, surface normal) is its gap outside the undeformed gel along the normal
     (negative: inside). Coarse to fine: every 4th ray each way, then every ray in the
     box where the gel may be indented (`_gaps`; a test checks it against all rays).
  2. If the object touches the patch (min g < `TOUCH_GAP_M`, 0.25 mm: the roller mesh's
     facets are 0.06 mm off the true surface), it is pressed into the gel until its
     deepest point is d_c = max(-min g, F_n / k_n) deep (F_n: the normal forces of the
     patch's contacts, `mj_contactForce`): raw depth = clip(d_c - (g - min g), 0,
     `MAX_DEPTH_M` = 3 mm). Where the solver's penetration exceeds F_n / k_n (a kinematic
     object pushed hard) the geometry wins. One d_c for the whole patch: two separate
     objects in the patch share it.
  3. The elastomer spreads the indentation: a Gaussian of `GEL_SPREAD_SIGMA_M` (0.3 mm).

Shear. The tangential part (off the depth-weighted mean normal) of the net force of the
patch's contacts on the roller, F_t (world -> stator frame -> the surface's u and v unit
tangents at the deepest point), over
a gel shear stiffness k_s = G A / t (`GEL_SHEAR_STIFFNESS_N_M`: G = 0.1 MPa silicone,
A = 1 cm^2 of contact, t = 1.5 mm gel: 6.7e3 N/m, so 1 N displaces the markers by
0.15 mm) is the displacement of the contact region, capped at `MAX_SHEAR_M`; it falls
off smoothly outside it: the contact mask blurred by a Gaussian of `SHEAR_FALLOFF_SIGMA_M`
(1.5 mm), normalised to 1 at its peak, cut below 2 %.

The frame shows the roller's *true* angle at the capture time (`RollerHistory`); the HAL
reports the motor-side angle now: a latency of motion ahead of the frame, plus the backlash.
The renderer's angle convention (rotor longitude v_rotor seen at v_rotor + angle, see
optics.py) is the opposite sense of the HAL's (a positive HAL angle turns the
roller about stator +z, which lowers v), so the renderer gets -angle.
"""

from __future__ import annotations

import functools
import math
from collections import deque
from dataclasses import dataclass

import cv2
import mujoco
import numpy as np

from trrg_bt.drivers.sim.config import CameraTiming, CheckerboardViews
from trrg_bt.drivers.sim.physics.history import RollerHistory
from trrg_bt.drivers.sim.tactile.calibration_targets import (
    Checkerboard,
    calibration_poses,
    reaching_poses,
    render_checkerboard,
    tool_poses,
)
from trrg_bt.drivers.sim.tactile.capture import SimCamera, SimView
from trrg_bt.drivers.sim.tactile.gel_image import MJPG_STREAMER_QUALITY, GelAppearance, GelRenderer
from trrg_bt.drivers.sim.tactile.optics import MOUNTED_OPTICS, TactileOptics
from trrg_bt.hal.camera import CameraFrame
from trrg_bt.hal.clock import Clock
from trrg_bt.hand_model.limits import FINGERS

GRID_SHAPE = (120, 80)  # patch grid (along u, along v): ~0.48 mm x 1.1 deg cells
MAX_DEPTH_M = 0.003  # the gel is ~3 mm thick: deeper objects bottom out
RAY_REACH_M = 0.004  # rays look this far beyond the undeformed surface
GEL_SPREAD_SIGMA_M = 0.0003  # elastomer spreading of the indentation
GEL_SHEAR_STIFFNESS_N_M = 6.7e3  # G A / t = 0.1 MPa x 1 cm^2 / 1.5 mm
MAX_SHEAR_M = 0.0015  # the gel tears loose / slips beyond this
SHEAR_FALLOFF_SIGMA_M = 0.0015
_SHEAR_CUT = 0.02
COARSE_STEP = 4  # the coarse ray pass: every 4th grid ray each way (~2 mm apart)
COARSE_MARGIN_M = 0.001  # what the coarse rays may miss of a surface's nearest point
TOUCH_GAP_M = 0.00025  # an object this close counts as touching (the mesh's facets: 0.06 mm)
_VISUAL_GROUP = 1  # model.py's "visual" default class
ROLLER_GROUP = 2  # the rollers' geoms, moved here by `attach_tactile_cameras` (see there)


@functools.cache
def sensor_fingerprint() -> str:
    """A short hash of everything that shapes the simulated sensors' images (both
    fingers' optics as mounted)."""
    import hashlib

    optics = tuple(MOUNTED_OPTICS[f] for f in FINGERS)
    text = repr((optics, GelAppearance(), GRID_SHAPE, MJPG_STREAMER_QUALITY))
    return "sim-" + hashlib.sha1(text.encode()).hexdigest()[:12]


@functools.cache
def shared_renderer(finger: str = FINGERS[0]) -> GelRenderer:
    """The renderer of `finger`'s sensor as mounted (1.3 s to build), shared by every
    simulated camera of that finger."""
    return GelRenderer(MOUNTED_OPTICS[finger])


@dataclass(frozen=True)
class TactileCapture:
    """What one frame was rendered from: ground truth, for tests and scoring only."""

    finger: str
    sequence: int
    capture_time_s: float
    depth_m: np.ndarray | None  # n_u x n_v, None: flat gel
    shear_m: np.ndarray | None  # n_u x n_v x 2 (along u, along v), None: no shear
    roller_angle_rad: float  # true (gel-side) angle at the capture
    motor_angle_rad: float  # what the HAL's encoder read at the capture
    normal_force_n: float
    tangential_force_n: tuple[float, float]  # on the roller, along u and along v
    max_penetration_m: float  # -min g: how far the object's surface is inside the gel mesh

    @property
    def max_depth_m(self) -> float:
        return 0.0 if self.depth_m is None else float(self.depth_m.max())


class PatchRays:
    """The patch grid's rays in the stator frame, worked out once per grid shape."""

    def __init__(self, optics: TactileOptics, grid_shape: tuple[int, int]):
        n_u, n_v = grid_shape
        u, v = optics.patch_grid(n_u, n_v)
        grid_u, grid_v = np.meshgrid(u, v, indexing="ij")
        points = optics.surface_points(grid_u, grid_v)  # n_u x n_v x 3
        normals = optics.roller.normal(grid_u, grid_v)
        self.shape = grid_shape
        self.surface_distance_m = np.linalg.norm(points, axis=-1)
        self.directions = points / self.surface_distance_m[..., None]
        self.cos_normal = np.sum(self.directions * normals, axis=-1)
        self.cutoff_m = float(self.surface_distance_m.max()) + RAY_REACH_M
        # unit tangents along u and v, and the cell sizes (m) for the Gaussian kernels
        du = np.gradient(points, axis=0)
        dv = np.gradient(points, axis=1)
        self.tangent_u = du / np.linalg.norm(du, axis=-1, keepdims=True)
        self.tangent_v = dv / np.linalg.norm(dv, axis=-1, keepdims=True)
        self.normals = normals
        self.cell_u_m = optics.roller.r0_m * (u[1] - u[0])
        self.cell_v_m = optics.roller.mid_radius_m * (v[1] - v[0])
        self.v_range = (float(v[0]), float(v[-1]))
        # the coarse pass's rows and columns: every COARSE_STEP-th, both ends included
        self.coarse = tuple(
            np.unique(np.r_[np.arange(0, n, COARSE_STEP), n - 1]) for n in grid_shape
        )
        self._coarse_block = self._block(np.ix_(*self.coarse))

    def block(self, rows, cols) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The rays of grid rows x cols (index arrays or slices): their directions (k x 3,
        stator frame), surface distances and normal cosines (rows x cols each). The
        coarse pass's block is worked out once."""
        if rows is self.coarse[0] and cols is self.coarse[1]:
            return self._coarse_block
        if isinstance(rows, slice) and isinstance(cols, slice):
            return self._block((rows, cols))
        return self._block(np.ix_(rows, cols))

    def _block(self, index) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        directions = np.ascontiguousarray(self.directions[index].reshape(-1, 3))
        return directions, self.surface_distance_m[index], self.cos_normal[index]


def _blur(field: np.ndarray, sigma_u_cells: float, sigma_v_cells: float) -> np.ndarray:
    return cv2.GaussianBlur(
        field, (0, 0), sigmaX=sigma_v_cells, sigmaY=sigma_u_cells, borderType=cv2.BORDER_CONSTANT
    )


class SimTactileCamera(SimCamera):
    """One finger's simulated tactile camera (HAL `TactileCamera`, latest-frame semantics).

    `latest()` returns the newest frame whose capture_time + latency <= now, or None
    before the first one is due.
    """

    def __init__(
        self,
        finger: str,
        timing: CameraTiming,
        clock: Clock,
        history: RollerHistory,
        gel_stiffness_n_m: float,
        seed: int = 0,
        grid_shape: tuple[int, int] = GRID_SHAPE,
        renderer: GelRenderer | None = None,
        jpeg_quality: int | None = MJPG_STREAMER_QUALITY,
        checkerboard: CheckerboardViews | None = None,
    ):
        super().__init__(finger, timing)
        if gel_stiffness_n_m <= 0:
            raise ValueError(f"gel_stiffness_n_m must be > 0, got {gel_stiffness_n_m}")
        self._clock = clock
        self._history = history
        self._gel_stiffness = gel_stiffness_n_m
        self._seed = seed
        self._renderer = renderer if renderer is not None else shared_renderer(finger)
        self._rays = PatchRays(self._renderer.optics, grid_shape)
        self._jpeg_quality = jpeg_quality
        self._board_views = _board_views(self._renderer.optics, checkerboard, finger)
        self._geomgroup = np.ones(6, np.uint8)  # what the rays see: objects, not rollers
        self._geomgroup[[_VISUAL_GROUP, ROLLER_GROUP]] = 0
        self._geomgroup_rollers = self._geomgroup.copy()  # ... and the other roller
        self._geomgroup_rollers[ROLLER_GROUP] = 1
        self._pending: deque[TactileCapture] = deque()
        self._latest: tuple[TactileCapture, CameraFrame | None] | None = None
        self.truth: deque[TactileCapture] = deque(maxlen=64)  # for tests; not for behaviours

    # --- HAL -------------------------------------------------------------------------
    def latest(self) -> CameraFrame | None:
        self._deliver(self._clock.now_s())
        if self._latest is None:
            return None
        capture, frame = self._latest
        if frame is None:
            frame = CameraFrame(self.render(capture), capture.capture_time_s, capture.sequence)
            self._latest = (capture, frame)
        return frame

    def render(self, capture: TactileCapture) -> np.ndarray:
        """The raw frame of `capture` (deterministic: the rng is seeded per frame)."""
        rng = np.random.default_rng([self._seed, FINGERS.index(self.finger), capture.sequence])
        if self._board_views is not None:
            board, poses = self._board_views
            pose = poses[capture.sequence % len(poses)]
            return render_checkerboard(self._renderer.optics, board, pose, rng, self._jpeg_quality)
        return self._renderer.render(
            capture.depth_m,
            capture.shear_m,
            -capture.roller_angle_rad,  # see the module docstring
            rng,
            self._jpeg_quality,
        )

    def _deliver(self, now_s: float) -> None:
        latency = self.timing.latency_s
        while self._pending and self._pending[0].capture_time_s + latency <= now_s + 1e-9:
            self._latest = (self._pending.popleft(), None)

    # --- the simulator's side ----------------------------------------------------------
    def capture(self, view: SimView, index: int) -> None:
        self._deliver(view.time_s)  # keeps the queue as short as the latency
        capture = self.measure(view, index)
        self._pending.append(capture)
        self.truth.append(capture)

    def measure(self, view: SimView, index: int) -> TactileCapture:
        """The gel's indentation and shear now (see the module docstring)."""
        model, data = view.model, view.data
        ids = view.scene.fingers[self.finger]
        rays = self._rays
        origin = np.array(data.site_xpos[ids.stator_site])
        rotation = data.site_xmat[ids.stator_site].reshape(3, 3).copy()
        normal_n, force_world, contact_points, rollers_touch = self._patch_contacts(
            model, data, ids.roller_geom, origin, rotation
        )
        force_press = normal_n / self._gel_stiffness
        true_angle, motor_angle = self._history.angles_at(self.finger, view.time_s)
        if contact_points:  # nothing indents a gel that touches nothing: no rays
            gap, hit = self._gaps(
                model,
                data,
                origin,
                rotation,
                ids.roller_body,
                contact_points,
                force_press,
                rollers_touch,
            )
            min_gap = float(gap.min())
        else:
            gap = hit = None
            min_gap = math.inf
        penetration = max(0.0, -min_gap) if math.isfinite(min_gap) else 0.0
        press = max(penetration, force_press)
        depth = shear = None
        tangential = (0.0, 0.0)
        if press > 0.0 and min_gap < TOUCH_GAP_M:
            raw = np.clip(press - (gap - min_gap), 0.0, MAX_DEPTH_M)
            raw[~hit] = 0.0
            depth = _blur(
                raw.astype(np.float32),
                GEL_SPREAD_SIGMA_M / rays.cell_u_m,
                GEL_SPREAD_SIGMA_M / rays.cell_v_m,
            )
            depth[depth < 1e-7] = 0.0  # 0.1 um: keep the renderer's contact box tight
            if not depth.any():
                depth = None
        if depth is not None:
            shear, tangential = self._shear(depth, rotation.T @ force_world)
        return TactileCapture(
            finger=self.finger,
            sequence=index,
            capture_time_s=view.time_s,
            depth_m=depth,
            shear_m=shear,
            roller_angle_rad=true_angle,
            motor_angle_rad=motor_angle,
            normal_force_n=normal_n,
            tangential_force_n=tangential,
            max_penetration_m=penetration,
        )

    def _patch_contacts(self, model, data, roller_geom, origin, rotation):
        """The roller's contacts inside the sensing patch (with a 5 deg margin): their normal
        forces' sum, net force (world), points, and whether one is with the other roller.
        Contacts elsewhere on the roller (e.g. its bottom on a table) leave no image."""
        contacts = _roller_contacts(model, data, roller_geom)
        optics = self._renderer.optics
        limit = optics.patch_half_angle_rad + math.radians(5.0)
        normal_n, net, points, rollers = 0.0, np.zeros(3), [], False
        for f_n, force, point, other_roller in contacts:
            _, v = optics.roller.surface_coordinates((point - origin) @ rotation)
            if abs(float(v)) > limit:
                continue
            normal_n += f_n
            net += force
            points.append(point)
            rollers |= other_roller
        return normal_n, net, points, rollers

    def _gaps(
        self,
        model,
        data,
        origin,
        rotation,
        roller_body,
        contact_points,
        force_press,
        rollers_touch=False,
    ):
        """g(u, v) (inf where no ray hit) where the gel may be indented, coarse to fine:
        every `COARSE_STEP`-th ray first, then every ray in the box (one coarse step wider)
        around the coarse rays that may be indented (gap < the touching gap + the force's
        press + `COARSE_MARGIN_M`) and around the roller's contact points in the patch.
        Gaps elsewhere are left inf (nothing that can indent the gel)."""
        rays = self._rays
        n_u, n_v = rays.shape
        gap = np.full(rays.shape, np.inf)
        hit = np.zeros(rays.shape, bool)
        rows_c, cols_c = rays.coarse
        cast = functools.partial(
            self._cast, model, data, origin, rotation, roller_body, rollers=rollers_touch
        )
        g_c, h_c = cast(rows_c, cols_c)
        reach = min(TOUCH_GAP_M, float(g_c.min())) + force_press + COARSE_MARGIN_M
        near_i, near_j = np.nonzero(h_c & (g_c < reach))
        i_lo, i_hi, j_lo, j_hi = [], [], [], []
        if near_i.size:
            i_lo.append(rows_c[near_i.min()] - COARSE_STEP)
            i_hi.append(rows_c[near_i.max()] + COARSE_STEP)
            j_lo.append(cols_c[near_j.min()] - COARSE_STEP)
            j_hi.append(cols_c[near_j.max()] + COARSE_STEP)
        if contact_points:
            local = (np.asarray(contact_points) - origin) @ rotation  # world -> stator
            u, v = self._renderer.optics.roller.surface_coordinates(local)
            (u0, u1), (v0, v1) = self._renderer.optics.u_range_rad, rays.v_range
            i = np.round((u - u0) / (u1 - u0) * (n_u - 1)).astype(int)
            j = np.round((v - v0) / (v1 - v0) * (n_v - 1)).astype(int)
            inside = (j >= 0) & (j <= n_v - 1)
            if inside.any():
                i_lo.append(i[inside].min() - COARSE_STEP)
                i_hi.append(i[inside].max() + COARSE_STEP)
                j_lo.append(j[inside].min() - COARSE_STEP)
                j_hi.append(j[inside].max() + COARSE_STEP)
        if not i_lo:
            return gap, hit
        rows = slice(max(0, min(i_lo)), min(n_u, max(i_hi) + 1))
        cols = slice(max(0, min(j_lo)), min(n_v, max(j_hi) + 1))
        if rows.start < rows.stop and cols.start < cols.stop:
            g, h = cast(rows, cols)
            gap[rows, cols] = g
            hit[rows, cols] = h
        return gap, hit

    def _cast(self, model, data, origin, rotation, roller_body, rows, cols, rollers=True):
        """Gaps and hits of the rays of grid rows x cols (index arrays or slices; one
        mj_multiRay call); the other roller is seen only with `rollers` (its mesh costs 5x
        the rest of a scene)."""
        rays = self._rays
        directions_stator, surface, cos_normal = rays.block(rows, cols)
        directions = directions_stator @ rotation.T
        n = directions.shape[0]
        geomid = np.empty(n, np.int32)
        dist = np.empty(n, np.float64)
        mujoco.mj_multiRay(
            model,
            data,
            origin,
            np.ascontiguousarray(directions.ravel()),
            self._geomgroup_rollers if rollers else self._geomgroup,
            1,
            roller_body,
            geomid,
            dist,
            None,
            n,
            rays.cutoff_m,
        )
        dist = np.where(geomid >= 0, dist, np.inf)
        if model.nflex:
            dist = np.minimum(dist, _flex_ray_distances(model, data, origin, directions))
        dist[dist > rays.cutoff_m] = np.inf
        shape = surface.shape
        hit = np.isfinite(dist).reshape(shape)
        gap = np.where(hit, (dist.reshape(shape) - surface) * cos_normal, np.inf)
        return gap, hit

    def _shear(self, depth: np.ndarray, force_stator: np.ndarray):
        rays = self._rays
        weights = depth / depth.sum()
        i, j = np.unravel_index(int(np.argmax(depth)), depth.shape)
        normal = np.tensordot(weights, rays.normals, axes=([0, 1], [0, 1]))
        normal /= np.linalg.norm(normal)
        f_t = force_stator - (force_stator @ normal) * normal
        f_u = float(f_t @ rays.tangent_u[i, j])
        f_v = float(f_t @ rays.tangent_v[i, j])
        s = np.array([f_u, f_v]) / GEL_SHEAR_STIFFNESS_N_M
        magnitude = float(np.hypot(*s))
        if magnitude < 1e-7:
            return None, (f_u, f_v)
        if magnitude > MAX_SHEAR_M:
            s *= MAX_SHEAR_M / magnitude
        mask = (depth > 0).astype(np.float32)
        falloff = _blur(
            mask, SHEAR_FALLOFF_SIGMA_M / rays.cell_u_m, SHEAR_FALLOFF_SIGMA_M / rays.cell_v_m
        )
        falloff /= falloff.max()
        falloff[falloff < _SHEAR_CUT] = 0.0
        shear = falloff[..., None] * s.astype(np.float32)  # float32 like the depth
        return shear, (f_u, f_v)


def _flex_ray_distances(
    model: mujoco.MjModel, data: mujoco.MjData, origin: np.ndarray, directions: np.ndarray
) -> np.ndarray:
    """Distances along unit rays from `origin` to the scene's 1-D flexes (cables), each a
    chain of capsules through its vertices; inf where a ray misses. MuJoCo's ray casts do
    not see flexes, and a cable must show in the gel like any other object."""
    best = np.full(len(directions), np.inf)
    origin = np.asarray(origin, float)
    for flex in range(model.nflex):
        if model.flex_dim[flex] != 1:
            continue
        first, count = model.flex_vertadr[flex], model.flex_vertnum[flex]
        vertices = data.flexvert_xpos[first : first + count]
        start, along = vertices[:-1], np.diff(vertices, axis=0)  # segments: start + s along
        radius = float(model.flex_radius[flex])
        to_origin = origin - start  # (S, 3)
        length2 = np.einsum("ij,ij->i", along, along)  # (S,)
        d_along = directions @ along.T  # (N, S)
        d_origin = directions @ to_origin.T  # (N, S)
        a_origin = np.einsum("ij,ij->i", along, to_origin)  # (S,)
        denominator = np.maximum(length2 - d_along**2, 1e-18)
        s = np.clip((a_origin - d_along * d_origin) / denominator, 0.0, 1.0)
        t = np.maximum(s * d_along - d_origin, 0.0)  # the ray's point nearest that one
        s = np.clip((a_origin + t * d_along) / np.maximum(length2, 1e-18), 0.0, 1.0)
        gap = (
            to_origin[None, :, :]
            + t[:, :, None] * directions[:, None, :]
            - s[:, :, None] * along[None, :, :]
        )
        miss2 = np.einsum("nsk,nsk->ns", gap, gap)
        inside = miss2 < radius**2
        entry = np.where(inside, t - np.sqrt(np.maximum(radius**2 - miss2, 0.0)), np.inf)
        entry[entry < 0] = np.inf
        best = np.minimum(best, entry.min(axis=1))
    return best


def _roller_contacts(model: mujoco.MjModel, data: mujoco.MjData, roller_geom: int):
    """The roller geom's active contacts: (normal force, force on the roller (world),
    point (world), whether the other geom is a roller), from mj_contactForce."""
    if data.ncon == 0:
        return []
    geoms = data.contact.geom
    wrench = np.zeros(6)
    result = []
    for k in np.flatnonzero((geoms == roller_geom).any(axis=1)):
        contact = data.contact[int(k)]
        if contact.efc_address < 0 or contact.geom1 == contact.geom2:
            continue
        mujoco.mj_contactForce(model, data, int(k), wrench)
        frame = np.asarray(contact.frame).reshape(3, 3)
        sign = 1.0 if contact.geom2 == roller_geom else -1.0  # wrench: on geom2
        other = contact.geom1 if contact.geom2 == roller_geom else contact.geom2
        result.append(
            (
                float(wrench[0]),
                sign * (frame.T @ wrench[:3]),
                np.array(contact.pos),
                bool(other >= 0 and model.geom_group[other] == ROLLER_GROUP),  # -1: a flex
            )
        )
    return result


def _board_views(optics: TactileOptics, views: CheckerboardViews | None, finger: str):
    """The checkerboard and its poses per view for the camera-calibration scene, or None."""
    if views is None:
        return None
    board = Checkerboard()
    rng = np.random.default_rng([views.seed, FINGERS.index(finger)])
    free = calibration_poses(optics, board, views.random_views, rng)
    free += reaching_poses(optics, board, rng)[: views.reaching_views]
    return board, [*tool_poses(optics, board), *free]


def attach_tactile_cameras(backend, grid_shape: tuple[int, int] = GRID_SHAPE, **kwargs) -> None:
    """Give a `SimBackend` both fingers' cameras (its `devices.cameras["A"]`, `["B"]`).

    Moves the rollers' geoms to geom group `ROLLER_GROUP` (groups only filter rays and
    the viewer; collisions are unchanged) so the rays skip the other roller's mesh unless
    the rollers touch each other.
    """
    for ids in backend.scene.fingers.values():
        backend.model.geom_group[ids.roller_geom] = ROLLER_GROUP
    seed = getattr(backend.options, "seed", 0) or 0
    for finger in FINGERS:
        backend.attach_camera(
            SimTactileCamera(
                finger,
                backend.config.cameras,
                backend.clock,
                backend.history,
                backend.config.hand.gel_normal_stiffness_n_m,
                seed=seed,
                grid_shape=grid_shape,
                checkerboard=backend.config.checkerboard,
                **kwargs,
            )
        )
