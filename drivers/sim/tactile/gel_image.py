"""Raw tactile frames as the roller's camera takes them: the indented, sheared gel under the
sensor's red, green and blue lights, with the rotor's markers and encoder band, seen through
the lens and mirror, vignetted, noisy and JPEG-compressed like the mjpg_streamer stream.

Everything that depends only on the optics is worked out once in `GelRenderer(...)`: the
pixel -> surface map, the light fields, the rotor's print as a texture. A frame then is
array work on a 0.1 mm (u, v) raster of the visible gel -- shading only inside the
contact's bounding box, the print shifted by the roller angle and displaced there by shear
and by the oblique line of sight onto the indented surface -- and one `cv2.remap` from
the raster to the frame. An untouched gel's noiseless frame is kept by the print's shift
and reused (the same pixels); noise and JPEG are every frame's own.

Photometric model (per point of the coated surface, seen from inside the roller):
  DN_c = albedo * (max(0, n . E_c) + ambient_c)            for c in (red, green, blue)
with n the unit normal of the indented surface and E_c the irradiance vector of light c
(the sum over its LEDs of power * emission lobe * direction / distance^1.6 -- the acrylic
and the gel guide some light -- with the lens's vignetting folded in), albedo that of the
gray Lambertian coating or of the black ink of a marker or encoder bit. The red LED bar
lies along the mirror's +v edge, the blue one along its -v edge (directional light from the
two sides around the roller), the green ring below the roller's bottom (-z) end (light from
along the roller).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np

from trrg_bt.drivers.sim.tactile.optics import (
    VIEW_END_CAP,
    VIEW_GEL,
    VIEW_HOUSING,
    VIEW_LED_BAR_NEG_V,
    VIEW_LED_BAR_POS_V,
    TactileOptics,
)

FRAME_RATE_HZ = 30.0  # the paper's stream: 640 x 480 at 30 Hz through mjpg_streamer
MJPG_STREAMER_QUALITY = 80
TEXEL_COLUMNS_PER_TURN = 1280  # the rotor's texture: 0.28125 deg a texel, ~0.1 mm
TEXEL_ROWS = 569  # along the roller, node-aligned with both ends: ~0.1 mm a texel
LIGHT_FALLOFF = 1.6  # irradiance ~ 1 / distance^1.6
_NOISE_MARGIN = 64  # the noise bank is this much larger than a frame each way
_ROTOR_MARGIN = 256  # texels of shear or parallax the texture can be displaced by
_IMREAD_RGB = getattr(cv2, "IMREAD_COLOR_RGB", None)  # OpenCV >= 4.10
_FLAT_FRAMES_KEPT = 4  # untouched-gel frames kept (two cameras share a renderer)


@dataclass(frozen=True)
class GelAppearance:
    """Coating, markers, encoder band, lights and camera noise of one simulated sensor.

    Markers (paper: laser-etched through the gray coating, filled with black silicone ink):
    a grid printed on the rotor, `marker_columns` around the roller at equal angles
    (5.625 deg: 1.96 mm of arc at mid-length, 1.57 mm at the ends) by rows every
    `marker_pitch_u_m` along it, starting `marker_first_row_m` from the bottom end. In the
    patch: 16 columns x 26 rows.

    Encoder band: `encoder_bits` black/gray bars around the roller (2.83 deg, ~0.8 mm
    each) in the band of `TactileOptics.encoder_band_m` (3.5 mm wide at the bottom end),
    bit k black if bit k of a maximal-length LFSR sequence is 1: every 7 consecutive bars
    occur once per turn, so the ~32 bars in the 90 deg window tell the absolute angle and
    their edges the fine angle. It shares no period with the markers.

    Sensor noise comes from a fixed bank of Gaussian noise (`noise_dn`, from `seed`); each
    frame's rng picks a window of it and its sign, so frames are reproducible per seed and
    cost no noise generation.
    """

    coating_albedo: float = 0.80
    ink_albedo: float = 0.07
    marker_columns: int = 64
    marker_pitch_u_m: float = 0.0020
    marker_first_row_m: float = 0.0056
    marker_rows: int = 26
    marker_diameter_m: float = 0.0007
    encoder_bits: int = 127
    # Flat-gel brightness of each light where it is brightest in the patch (DN at albedo 1),
    # and the light scattered inside the gel (ambient, DN).
    red_peak_dn: float = 200.0
    green_peak_dn: float = 170.0
    blue_peak_dn: float = 200.0
    ambient_dn: tuple[float, float, float] = (22.0, 26.0, 24.0)
    noise_dn: float = 2.0  # read noise, one sigma, every channel
    housing_dn: tuple[float, float, float] = (34.0, 31.0, 36.0)
    seed: int = 0  # draws the noise bank


@dataclass
class _Contact:
    """One frame's contact region in raster cells: rows i0:i1, columns j0:j1."""

    i0: int
    i1: int
    j0: int
    j1: int


@dataclass
class GelRenderer:
    """Renders raw RGB frames of one finger's tactile camera.

    Inputs of `render` are sampled on `optics.patch_grid(n_u, n_v)`: any grid size works
    (maps are cached per size); 0.1 mm cells (569 x 321) resolve embossed digits.
    """

    optics: TactileOptics = field(default_factory=TactileOptics)
    appearance: GelAppearance = field(default_factory=GelAppearance)

    def __post_init__(self) -> None:
        o = self.optics
        self._du = (o.u_range_rad[1] - o.u_range_rad[0]) / (TEXEL_ROWS - 1)
        self._dv = 2 * math.pi / TEXEL_COLUMNS_PER_TURN
        half = math.ceil(o.visible_half_angle_rad / self._dv) + 2
        self._center_col = half
        self._patch_cols = round(o.patch_half_angle_rad / self._dv)
        self._raster_u = o.u_range_rad[0] + self._du * np.arange(TEXEL_ROWS)
        self._raster_v = self._dv * (np.arange(2 * half + 1) - half)
        self._row_radius_m = np.asarray(o.roller.radius_at(self._raster_u), float)
        self._grid_maps: dict[tuple[int, int], tuple[np.ndarray, np.ndarray]] = {}
        self._build_frame_maps()
        self._build_lighting()
        self._build_parallax()
        # the rotor's texture, wrapped around with margins so a turn is a column shift
        rotor = rotor_texture(o, self.appearance)
        self._rotor_pad = half + _ROTOR_MARGIN
        self._rotor = np.hstack([rotor[:, -self._rotor_pad :], rotor, rotor[:, : self._rotor_pad]])
        rows, cols = len(self._raster_u), len(self._raster_v)
        self._base_tex_x = np.tile((np.arange(cols) - half).astype(np.float32), (rows, 1))
        self._base_tex_y = np.tile(np.arange(rows, dtype=np.float32)[:, None], (1, cols))
        self._cell_cols = np.arange(cols, dtype=np.float32)[None, :]  # a box's own cells
        self._cell_rows = np.arange(rows, dtype=np.float32)[:, None]
        self._background = self._build_background()
        self._noise_pos, self._noise_neg = _noise_bank(
            self.appearance.noise_dn, self.appearance.seed, o.lens.height_px, o.lens.width_px
        )
        self._flat_frames: dict[tuple[int, float], np.ndarray] = {}  # see `_flat_frame`

    # --- per frame ----------------------------------------------------------------------
    def render(
        self,
        depth_m: np.ndarray | None = None,
        shear_m: np.ndarray | None = None,
        roller_angle_rad: float = 0.0,
        rng: np.random.Generator | None = None,
        jpeg_quality: int | None = MJPG_STREAMER_QUALITY,
    ) -> np.ndarray:
        """One raw frame, uint8 H x W x 3 RGB.

        Args:
            depth_m: indentation (m, >= 0, into the roller) on the patch grid, n_u x n_v.
            shear_m: in-surface displacement of the gel (m of arc), n_u x n_v x 2: along u
                then along v; the markers move with it.
            roller_angle_rad: the rotor's angle; rotor point v_rotor is seen at v_rotor + it.
            rng: draws the frame's sensor noise; None renders without noise.
            jpeg_quality: the stream's JPEG quality; None skips the compression.
        Raises:
            ValueError: maps of the wrong shape, non-finite or negative depth.
        """
        contact = None
        fields = _check_fields(depth_m, shear_m)
        if fields is not None:
            contact, shading, offsets = self._contact(*fields)
        if contact is None:
            frame = self._flat_frame(roller_angle_rad)
            if rng is None and jpeg_quality is None:
                frame = frame.copy()  # the kept frame is never handed out
        else:
            frame = self._compose(shading, self._albedo(roller_angle_rad, contact, offsets))
        if rng is not None:
            frame = self._add_noise(frame, rng)
        if jpeg_quality is not None:
            frame = jpeg_round_trip(frame, jpeg_quality)
        return frame

    def _contact(self, depth: np.ndarray | None, shear: np.ndarray | None):
        """Shading, and the print's offsets (along u, along v) in the bounding box of the
        contact."""
        grid_shape = (depth if depth is not None else shear).shape[:2]
        box = _nonzero_box(depth, shear)
        if box is None:
            return None, self._reference_shading, None
        map_x, map_y = self._grid_map(grid_shape)
        # raster cells to work on: the grid box, the parallax reach and a stencil margin
        reach = 3
        if depth is not None:
            reach += math.ceil(float(depth.max()) * self._parallax_max_cells)
        n_u, n_v = grid_shape
        rows_per_cell = (TEXEL_ROWS - 1) / (n_u - 1)
        cols_per_cell = 2 * self._patch_cols / (n_v - 1)
        j_lo = self._center_col - self._patch_cols
        # a non-zero grid cell reaches one cell further by interpolation
        i0 = max(0, math.floor((box[0] - 1) * rows_per_cell) - reach)
        i1 = min(TEXEL_ROWS, math.ceil((box[1] + 1) * rows_per_cell) + reach + 1)
        j0 = max(0, j_lo + math.floor((box[2] - 1) * cols_per_cell) - reach)
        j1 = min(len(self._raster_v), j_lo + math.ceil((box[3] + 1) * cols_per_cell) + reach + 1)
        contact = _Contact(i0, i1, j0, j1)
        mx, my = map_x[i0:i1, j0:j1], map_y[i0:i1, j0:j1]
        rows = slice(i0, i1)
        radius = self._row_radius_m[rows, None].astype(np.float32)
        ds_u = np.float32(self.optics.roller.r0_m * self._du)
        # the print's texel offsets along u (rows) and along v (columns)
        offset_u = np.zeros((i1 - i0, j1 - j0), np.float32)
        offset_v = np.zeros_like(offset_u)
        shading = self._reference_shading.copy()
        if depth is not None:
            d = cv2.remap(depth, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
            grad_u = np.gradient(d, axis=0) / ds_u
            grad_v = np.gradient(d, axis=1) / (radius * np.float32(self._dv))
            inv = 1.0 / np.sqrt(1.0 + grad_u * grad_u + grad_v * grad_v)
            box_light = [[c[rows, j0:j1] for c in e] for e in self._irradiance]
            channels = []
            scratch = np.empty_like(grad_v)
            for c, (e_u, e_v, e_n) in enumerate(box_light):
                # max(0, (e_n - grad_u e_u - grad_v e_v) inv) + ambient, in place
                lit = np.multiply(grad_u, e_u)
                np.subtract(e_n, lit, out=lit)
                lit -= np.multiply(grad_v, e_v, out=scratch)
                lit *= inv
                np.maximum(lit, 0.0, out=lit)
                lit += np.float32(self.appearance.ambient_dn[c])
                channels.append(lit)
            box_shading = np.dstack(channels)
            # the camera sees the indented surface along its oblique line of sight
            par_i = d * self._parallax[0][rows, j0:j1]
            par_j = d * self._parallax[1][rows, j0:j1]
            box_shading = cv2.remap(
                box_shading,
                par_j + self._cell_cols[:, : j1 - j0],
                par_i + self._cell_rows[: i1 - i0],
                cv2.INTER_LINEAR,
                borderMode=cv2.BORDER_REPLICATE,
            )
            shading[rows, j0:j1] = np.clip(box_shading, 0, 255).astype(np.uint8)
            offset_u += par_i
            offset_v += par_j
        if shear is not None:
            s = cv2.remap(shear, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
            offset_u -= s[..., 0] / ds_u
            offset_v -= s[..., 1] / (radius * np.float32(self._dv))
        return contact, shading, (offset_u, offset_v)

    def _compose(self, shading: np.ndarray, albedo: np.ndarray) -> np.ndarray:
        """The noiseless frame: the shaded print on the raster, seen through the optics."""
        surface = cv2.multiply(shading, cv2.merge([albedo, albedo, albedo]), scale=1 / 255)
        r0, r1, c0, c1 = self._frame_roi
        frame = self._background.copy()
        frame[r0:r1, c0:c1] = cv2.remap(
            surface,
            self._frame_map1,
            self._frame_map2,
            cv2.INTER_LINEAR,
            dst=frame[r0:r1, c0:c1].copy(),
            borderMode=cv2.BORDER_TRANSPARENT,
        )
        return frame

    def _flat_frame(self, roller_angle_rad: float) -> np.ndarray:
        """The noiseless frame of the untouched gel. It depends on the print's column shift
        alone, so the last few are kept by shift: a roller standing still (or turned by a
        whole texture period) reuses its frame, the same pixels without the work."""
        whole, fraction = self._turn(roller_angle_rad)
        key = (whole % TEXEL_COLUMNS_PER_TURN, fraction)
        frame = self._flat_frames.get(key)
        if frame is None:
            frame = self._compose(self._reference_shading, self._albedo(roller_angle_rad))
            frame.flags.writeable = False
            if len(self._flat_frames) >= _FLAT_FRAMES_KEPT:
                del self._flat_frames[next(iter(self._flat_frames))]  # the oldest
            self._flat_frames[key] = frame
        return frame

    def _turn(self, roller_angle_rad: float) -> tuple[int, float]:
        """The print's shift on the raster for a roller angle: whole texels and a fraction."""
        shift = (-roller_angle_rad / self._dv) % TEXEL_COLUMNS_PER_TURN
        whole = math.floor(shift)
        return whole, shift - whole

    def _albedo(self, roller_angle_rad: float, contact=None, offsets=None) -> np.ndarray:
        """The rotor's print on the raster: turned by the roller angle (a column shift),
        displaced by shear and parallax inside the contact box."""
        whole, fraction = self._turn(roller_angle_rad)
        shift = whole + fraction
        start = self._rotor_pad + whole - self._center_col
        width = len(self._raster_v)
        albedo = cv2.addWeighted(
            self._rotor[:, start : start + width],
            1.0 - fraction,
            self._rotor[:, start + 1 : start + 1 + width],
            fraction,
            0.0,
        )
        if contact is not None:
            c = contact
            x = self._base_tex_x[c.i0 : c.i1, c.j0 : c.j1] + offsets[1]
            x += np.float32(shift + self._rotor_pad)
            y = self._base_tex_y[c.i0 : c.i1, c.j0 : c.j1] + offsets[0]
            albedo[c.i0 : c.i1, c.j0 : c.j1] = cv2.remap(
                self._rotor, x, y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
            )
        return albedo

    def _add_noise(self, frame: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        h, w = frame.shape[:2]
        dy, dx = (int(a) for a in rng.integers(0, _NOISE_MARGIN + 1, 2))
        pos = self._noise_pos[dy : dy + h, dx : dx + w]
        neg = self._noise_neg[dy : dy + h, dx : dx + w]
        if rng.integers(2):
            pos, neg = neg, pos
        return cv2.subtract(cv2.add(frame, pos), neg)

    def _grid_map(self, grid_shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
        """Raster cell -> (column, row) of a patch grid of this shape (node-aligned)."""
        if grid_shape not in self._grid_maps:
            n_u, n_v = grid_shape
            j = np.arange(len(self._raster_v)) - (self._center_col - self._patch_cols)
            map_x = j.astype(np.float32) * np.float32((n_v - 1) / (2 * self._patch_cols))
            map_y = np.arange(TEXEL_ROWS, dtype=np.float32) * np.float32(
                (n_u - 1) / (TEXEL_ROWS - 1)
            )
            self._grid_maps[grid_shape] = (
                np.tile(map_x, (TEXEL_ROWS, 1)),
                np.tile(map_y[:, None], (1, len(map_x))),
            )
        return self._grid_maps[grid_shape]

    # --- once, from the optics ------------------------------------------------------------
    def _build_frame_maps(self) -> None:
        """Pixel -> raster (column, row) for the pixels seeing the gel, over the bounding
        box of those pixels (`_frame_roi`); other pixels map far outside the raster."""
        m = self.optics.pixel_surface_map
        gel = m.view == VIEW_GEL
        rows, cols = np.flatnonzero(gel.any(axis=1)), np.flatnonzero(gel.any(axis=0))
        h, w = gel.shape
        r0, r1 = max(0, rows[0] - 2), min(h, rows[-1] + 3)
        c0, c1 = max(0, cols[0] - 2), min(w, cols[-1] + 3)
        self._frame_roi = (int(r0), int(r1), int(c0), int(c1))
        gel = gel[r0:r1, c0:c1]
        u, v = m.u_rad[r0:r1, c0:c1], m.v_rad[r0:r1, c0:c1]
        map_x = np.where(gel, v / self._dv + self._center_col, -1000.0)
        map_y = np.where(gel, (u - self.optics.u_range_rad[0]) / self._du, -1000.0)
        self._frame_map1, self._frame_map2 = cv2.convertMaps(
            map_x.astype(np.float32), map_y.astype(np.float32), cv2.CV_16SC2
        )

    def _vignetting(self, pixels: np.ndarray) -> np.ndarray:
        return self.optics.vignetting(*self.optics.lens.from_pixels(pixels))

    def _build_lighting(self) -> None:
        """Irradiance vectors E_c of the three lights at every raster cell, in the local
        frame (along u, along v, inward normal), scaled to the appearance's peak levels."""
        o, a = self.optics, self.appearance
        step = 4  # the light fields are smooth: compute on every 4th cell, then resize
        uu, vv = np.meshgrid(self._raster_u[::step], self._raster_v[::step], indexing="ij")
        points = o.surface_points(uu, vv)
        normal_in = -o.roller.normal(uu, vv)
        e_u = np.stack([-np.sin(uu) * np.cos(vv), np.sin(uu) * np.sin(vv), np.cos(uu)], -1)
        e_v = np.stack([-np.sin(vv), -np.cos(vv), np.zeros_like(vv)], -1)
        pixels, _ = o.project_surface(uu, vv)
        vignette = self._vignetting(pixels)
        in_patch = np.abs(vv) <= o.patch_half_angle_rad
        peaks = (a.red_peak_dn, a.green_peak_dn, a.blue_peak_dn)
        self._irradiance = []
        full = (len(self._raster_v), len(self._raster_u))
        for sources, peak in zip(led_sources(o), peaks, strict=True):
            e = _irradiance(points, sources) * vignette[..., None]
            flat = np.einsum("...k,...k->...", e, normal_in)
            e *= peak / np.percentile(flat[in_patch], 99.5)
            comps = [np.einsum("...k,...k->...", e, axis) for axis in (e_u, e_v, normal_in)]
            self._irradiance.append(
                tuple(
                    cv2.resize(c.astype(np.float32), full, interpolation=cv2.INTER_LINEAR)
                    for c in comps
                )
            )
        ref = [e_n + amb for (_, _, e_n), amb in zip(self._irradiance, a.ambient_dn, strict=True)]
        self._reference_shading = np.clip(np.dstack(ref), 0, 255).astype(np.uint8)

    def _build_parallax(self) -> None:
        """Raster cells the seen point moves per metre of indentation (rows, columns)."""
        o = self.optics
        uu, vv = np.meshgrid(self._raster_u, self._raster_v, indexing="ij")
        points = o.surface_points(uu, vv)
        eye = o.mirror.reflect_points(o.camera_center)  # the camera's mirror image
        ray = points - eye
        ray /= np.linalg.norm(ray, axis=-1, keepdims=True)
        n_out = o.roller.normal(uu, vv)
        e_u = np.stack([-np.sin(uu) * np.cos(vv), np.sin(uu) * np.sin(vv), np.cos(uu)], -1)
        e_v = np.stack([-np.sin(vv), -np.cos(vv), np.zeros_like(vv)], -1)
        along_n = np.einsum("...k,...k->...", ray, n_out)
        ds_u = -np.einsum("...k,...k->...", ray, e_u) / along_n  # m of arc per m of depth
        ds_v = -np.einsum("...k,...k->...", ray, e_v) / along_n
        rows = ds_u / (o.roller.r0_m * self._du)
        cols = ds_v / (self._row_radius_m[:, None] * self._dv)
        self._parallax = (rows.astype(np.float32), cols.astype(np.float32))
        self._parallax_max_cells = float(np.hypot(rows, cols).max())

    def _build_background(self) -> np.ndarray:
        """Everything but the gel: housing, LED bars, end rings, vignetted."""
        o, a = self.optics, self.appearance
        m = o.pixel_surface_map
        h, w = m.view.shape
        vignette = o.vignetting(*o.pixel_normalised)[..., None]
        image = np.empty((h, w, 3), np.float64)
        image[:] = a.housing_dn
        with np.errstate(invalid="ignore"):
            z = m.exit_m[..., 2]
            bottom = (m.view == VIEW_END_CAP) & (z < 0)
            top = (m.view == VIEW_END_CAP) & (z > 0)
        image[bottom] = (30.0, 175.0, 60.0)  # the bottom ring, lit by the green LED ring
        image[top] = (60.0, 52.0, 66.0)
        image[m.view == VIEW_LED_BAR_POS_V] = (255.0, 70.0, 45.0)
        image[m.view == VIEW_LED_BAR_NEG_V] = (40.0, 80.0, 255.0)
        image[m.view == VIEW_HOUSING] = a.housing_dn
        image = cv2.GaussianBlur(image, (0, 0), 1.2)  # glow, and soft edges
        return np.clip(image * vignette, 0, 255).astype(np.uint8)


def rotor_texture(optics: TactileOptics, appearance: GelAppearance) -> np.ndarray:
    """The rotor's printed surface (albedo, uint8, 255 = white): rows along u, node-aligned
    with both ends; columns around the roller, column k at v_rotor = k * 2 pi / 1280."""
    a = appearance
    roller = optics.roller
    du = (optics.u_range_rad[1] - optics.u_range_rad[0]) / (TEXEL_ROWS - 1)
    dv = 2 * math.pi / TEXEL_COLUMNS_PER_TURN
    u = optics.u_range_rad[0] + du * np.arange(TEXEL_ROWS)
    s_u = (u - u[0]) * roller.r0_m  # arc from the bottom end
    v = dv * np.arange(TEXEL_COLUMNS_PER_TURN)
    radius = np.asarray(roller.radius_at(u), float)[:, None]
    texel_m = roller.r0_m * du
    ink = np.zeros((TEXEL_ROWS, TEXEL_COLUMNS_PER_TURN))
    # markers: distance (arc) to the nearest marker centre, anti-aliased over a texel
    pitch_v = 2 * math.pi / a.marker_columns
    rows = a.marker_first_row_m + a.marker_pitch_u_m * np.arange(a.marker_rows)
    if rows.size:
        near_row = rows[np.abs(s_u[:, None] - rows[None, :]).argmin(axis=1)]
        d_u = (s_u - near_row)[:, None]
        d_v = radius * (np.mod(v, pitch_v) - pitch_v / 2)[None, :]  # columns at (k + 1/2) pitch
        dist = np.hypot(d_u, d_v)
        ink = np.maximum(ink, np.clip((a.marker_diameter_m / 2 - dist) / texel_m + 0.5, 0, 1))
    # encoder: maximal-length sequence bars across the band
    bits = encoder_sequence(a.encoder_bits)
    lo, hi = optics.encoder_band_m
    in_band = np.clip(np.minimum(s_u - lo, hi - s_u) / texel_m + 0.5, 0, 1)[:, None]
    bit_pos = v / (2 * math.pi) * a.encoder_bits
    # box-filter each bar over the texel's width: sample at 8 sub-positions
    sub = (np.arange(8) + 0.5) / 8 - 0.5
    samples = bits[
        np.floor(bit_pos[:, None] + sub[None, :] * a.encoder_bits / TEXEL_COLUMNS_PER_TURN).astype(
            int
        )
        % a.encoder_bits
    ]
    ink = np.maximum(ink, in_band * samples.mean(axis=1)[None, :])
    albedo = a.coating_albedo + (a.ink_albedo - a.coating_albedo) * ink
    return np.clip(albedo * 255, 0, 255).astype(np.uint8)


def encoder_sequence(length: int = 127) -> np.ndarray:
    """A maximal-length binary sequence (Fibonacci LFSR), length 2^n - 1, as 0/1 ints."""
    taps = {31: (5, 3), 63: (6, 5), 127: (7, 6), 255: (8, 6, 5, 4), 511: (9, 5)}
    if length not in taps:
        raise ValueError(f"encoder_bits must be one of {sorted(taps)}, got {length}")
    n = length.bit_length()
    state = [1] * n
    out = []
    for _ in range(length):
        out.append(state[-1])
        feedback = 0
        for t in taps[length]:
            feedback ^= state[t - 1]
        state = [feedback, *state[:-1]]
    return np.asarray(out, dtype=int)


def led_sources(optics: TactileOptics) -> list[list[tuple[np.ndarray, np.ndarray, float, float]]]:
    """The three lights as LEDs: (position, emission axis, power, lobe exponent) each.

    Red bar along the mirror's +v edge and blue along its -v edge, 12 LEDs each, aimed
    across at the patch's middle line; green ring of 16 LEDs under the bottom end, aimed
    up the roller.
    """
    m = optics.mirror
    lo, hi = m.along_m
    w_lo, w_hi = m.half_width_m
    bars = []
    for side in (-1.0, 1.0):  # lateral -1 is stator -y: the +v side (red)
        leds = []
        for along in np.linspace(lo + 0.002, hi - 0.002, 12):
            half = w_lo + (w_hi - w_lo) * (along - lo) / (hi - lo)
            pos = m.point_m + along * m.tangent + side * (half + 0.0008) * m.lateral
            pos = pos + 0.0015 * m.normal
            target = np.array([optics.roller.mid_radius_m, 0.0, pos[2]])
            axis = (target - pos) / np.linalg.norm(target - pos)
            leds.append((pos, axis, 1.0, 1.0))
        bars.append(leds)
    half_m = optics.roller.r0_m * math.sin(optics.roller.u_max)
    ring = []
    for k in range(16):
        phi = 2 * math.pi * (k + 0.5) / 16
        pos = np.array([0.012 * math.cos(phi), 0.012 * math.sin(phi), -half_m - 0.003])
        ring.append((pos, np.array([0.0, 0.0, 1.0]), 1.0, 2.0))
    return [bars[0], ring, bars[1]]


def _irradiance(points: np.ndarray, leds, falloff: float = LIGHT_FALLOFF) -> np.ndarray:
    """Irradiance vectors at points from point LEDs; the acrylic tube and the gel guide
    part of the light, so it falls off slower than 1/distance^2."""
    total = np.zeros_like(points)
    for pos, axis, power, lobe in leds:
        to_led = pos - points
        dist = np.linalg.norm(to_led, axis=-1, keepdims=True)
        direction = to_led / dist
        emit = np.maximum(-(direction @ axis), 0.0)[..., None] ** lobe
        total += power * emit * direction / dist**falloff
    return total


def jpeg_round_trip(image_rgb: np.ndarray, quality: int = MJPG_STREAMER_QUALITY) -> np.ndarray:
    """The frame as the stream delivers it: JPEG-encoded at `quality`, decoded (RGB).

    OpenCV's codec is libjpeg-turbo (SIMD); decoding straight to RGB where OpenCV can
    gives the same pixels as decoding to BGR and swapping, one pass fewer.
    """
    ok, buffer = cv2.imencode(
        ".jpg", cv2.cvtColor(image_rgb, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, quality]
    )
    if not ok:
        raise RuntimeError("JPEG encoding failed")
    if _IMREAD_RGB is not None:
        return cv2.imdecode(buffer, _IMREAD_RGB)
    return cv2.cvtColor(cv2.imdecode(buffer, cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)


def _noise_bank(sigma_dn: float, seed: int, height: int, width: int):
    """Gaussian noise split into its positive and negative parts (uint8), 64 px larger than
    a frame each way; a frame takes a window at an offset its rng draws."""
    rng = np.random.default_rng([seed, 0x6E01])
    noise = rng.normal(0.0, sigma_dn, (height + _NOISE_MARGIN, width + _NOISE_MARGIN, 3))
    noise = np.round(noise)
    return (
        np.clip(noise, 0, 255).astype(np.uint8),
        np.clip(-noise, 0, 255).astype(np.uint8),
    )


def _check_fields(depth_m, shear_m):
    if depth_m is None and shear_m is None:
        return None
    depth = None if depth_m is None else np.asarray(depth_m, dtype=np.float32)
    shear = None if shear_m is None else np.asarray(shear_m, dtype=np.float32)
    if depth is not None:
        if depth.ndim != 2 or min(depth.shape) < 2:
            raise ValueError(f"depth_m must be an n_u x n_v map, got shape {depth.shape}")
        if not np.isfinite(depth).all() or depth.min() < 0:
            raise ValueError("depth_m must be finite and >= 0 (indentation into the roller)")
    if shear is not None:
        if shear.ndim != 3 or shear.shape[2] != 2 or min(shear.shape[:2]) < 2:
            raise ValueError(f"shear_m must be n_u x n_v x 2, got shape {shear.shape}")
        if not np.isfinite(shear).all():
            raise ValueError("shear_m must be finite")
    if depth is not None and shear is not None and shear.shape[:2] != depth.shape:
        raise ValueError(
            f"depth_m {depth.shape} and shear_m {shear.shape[:2]} must share the patch grid"
        )
    return depth, shear


def _nonzero_box(depth, shear):
    """(row0, row1, col0, col1) inclusive bounds of the non-zero cells, or None."""
    mask = None
    if depth is not None:
        mask = depth > 0
    if shear is not None:
        moved = (shear != 0).any(axis=2)
        mask = moved if mask is None else mask | moved
    rows = np.flatnonzero(mask.any(axis=1))
    if rows.size == 0:
        return None
    cols = np.flatnonzero(mask.any(axis=0))
    return int(rows[0]), int(rows[-1]), int(cols[0]), int(cols[-1])
