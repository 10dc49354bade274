"""MJCF for the things the hand handles: pen, card deck, sphere, prism, planar ellipse, cable,
irregular planar discs, a credit card, a cup on a turntable, and the calibration ball.

Each object kind turns its config into worldbody XML and says which of its bodies ground
truth reports. Objects are free bodies (a cable is a 1D flexcomp) resting on posts or on
the table, so a scene starts at rest and the hand has to pick things up.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from trrg_bt.drivers.sim.config import (
    CableConfig,
    CalibBallConfig,
    CardDeckConfig,
    CreditCardConfig,
    CupTurntableConfig,
    EllipseConfig,
    IrregularConfig,
    PenConfig,
    PrismConfig,
    SceneObject,
    SphereConfig,
)

POST_HALF_WIDTH_M = 0.004  # stand posts: 8 mm square
_AXIS_Y_QUAT = (math.cos(math.pi / 4), math.sin(math.pi / 4), 0.0, 0.0)  # local z -> world -y


@dataclass(frozen=True)
class ObjectMjcf:
    """One object's XML: assets (meshes) and worldbody elements; `bodies` are reported."""

    assets: str
    worldbody: str
    bodies: tuple[str, ...]


def fmt(*values: float) -> str:
    """Numbers for MJCF attributes: full precision, so the XML is a faithful copy."""
    return " ".join(repr(float(v)) for v in values)


def yaw_quat(yaw_rad: float) -> tuple[float, float, float, float]:
    return (math.cos(yaw_rad / 2), 0.0, 0.0, math.sin(yaw_rad / 2))


def quat_multiply(a: tuple[float, ...], b: tuple[float, ...]) -> tuple[float, float, float, float]:
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    )


def object_mjcf(obj: SceneObject, table_z_m: float) -> ObjectMjcf:
    """The XML of one scene object standing on a table whose top is at `table_z_m`."""
    builders = {
        PenConfig: _pen,
        CardDeckConfig: _deck,
        SphereConfig: _sphere,
        PrismConfig: _prism,
        EllipseConfig: _ellipse,
        CableConfig: _cable,
        IrregularConfig: _irregular,
        CreditCardConfig: _credit_card,
        CupTurntableConfig: _cup_turntable,
        CalibBallConfig: _calib_ball,
    }
    builder = builders.get(type(obj))
    if builder is None:
        raise TypeError(f"the simulator has no model for a {type(obj).__name__}")
    return builder(obj, table_z_m)


def _post(
    name: str,
    x_m: float,
    y_m: float,
    bottom_z_m: float,
    top_z_m: float,
    friction: float,
    half_width_m: tuple[float, float] = (POST_HALF_WIDTH_M, POST_HALF_WIDTH_M),
) -> str:
    """A post from the table up to `top_z_m` (a static world geom)."""
    half_h = (top_z_m - bottom_z_m) / 2
    if half_h <= 0:
        raise ValueError(f"{name}: the object is below the table top")
    return (
        f'<geom name="{name}" type="box" size="{fmt(*half_width_m, half_h)}"'
        f' pos="{fmt(x_m, y_m, bottom_z_m + half_h)}" {_friction(friction)} rgba="0.5 0.5 0.5 1"/>'
    )


def _friction(value: float) -> str:
    return f'friction="{fmt(value)}"'


def _pen(pen: PenConfig, table_z_m: float) -> ObjectMjcf:
    quat = quat_multiply(yaw_quat(pen.yaw_rad), _AXIS_Y_QUAT)
    x, y, z = pen.center_m
    body = (
        f'<body name="pen" pos="{fmt(x, y, z)}" quat="{fmt(*quat)}">'
        f'<freejoint name="pen"/>'
        f'<geom name="pen" type="capsule" size="{fmt(pen.radius_m, pen.length_m / 2)}"'
        f' mass="{fmt(pen.mass_kg)}" {_friction(pen.friction)} rgba="0.1 0.3 0.8 1"/>'
        f"</body>"
    )
    posts = []
    for i, side in enumerate((-1.0, 1.0)):
        along = side * pen.post_spacing_m / 2  # along the pen's axis (world y at yaw 0)
        px, py = x - along * math.sin(pen.yaw_rad), y + along * math.cos(pen.yaw_rad)
        posts.append(_post(f"pen_post_{i}", px, py, table_z_m, z - pen.radius_m, pen.post_friction))
    return ObjectMjcf("", body + "".join(posts), ("pen",))


def _deck(deck: CardDeckConfig, table_z_m: float) -> ObjectMjcf:
    cx, cy = deck.center_m
    quat = yaw_quat(deck.yaw_rad)
    half = (deck.card_size_m[0] / 2, deck.card_size_m[1] / 2, deck.card_thickness_m / 2)
    bodies, names = [], []
    if deck.base_height_m > 0:
        base_half = (half[0] - deck.base_inset_m / 2, half[1], deck.base_height_m / 2)
        c, s = math.cos(deck.yaw_rad), math.sin(deck.yaw_rad)
        bx, by = cx + c * deck.base_inset_m / 2, cy + s * deck.base_inset_m / 2
        bodies.append(
            f'<geom name="deck_base" type="box" size="{fmt(*base_half)}"'
            f' pos="{fmt(bx, by, table_z_m + base_half[2])}" quat="{fmt(*quat)}"'
            f' {_friction(deck.base_friction)} rgba="0.8 0.8 0.85 1"/>'
        )
    bottom_z_m = table_z_m + deck.base_height_m
    # solmix 0: card_solref sets card-card contacts only (see CardDeckConfig)
    for i in range(deck.n_cards):
        z = bottom_z_m + (deck.n_cards - i - 0.5) * deck.card_thickness_m
        shade = 0.95 - 0.05 * (i % 2)
        bodies.append(
            f'<body name="card_{i}" pos="{fmt(cx, cy, z)}" quat="{fmt(*quat)}">'
            f'<freejoint name="card_{i}"/>'
            f'<geom name="card_{i}" type="box" size="{fmt(*half)}" mass="{fmt(deck.card_mass_kg)}"'
            f' {_friction(deck.card_frictions[i])} solref="{fmt(*deck.card_solref)}" solmix="0"'
            f' rgba="{shade} {shade} 0.9 1"/>'
            f"</body>"
        )
        names.append(f"card_{i}")
    return ObjectMjcf("", "".join(bodies), tuple(names))


def _sphere(sphere: SphereConfig, table_z_m: float) -> ObjectMjcf:
    x, y, z = sphere.center_m
    body = (
        f'<body name="sphere" pos="{fmt(x, y, z)}">'
        f'<freejoint name="sphere"/>'
        f'<geom name="sphere" type="sphere" size="{fmt(sphere.radius_m)}"'
        f' mass="{fmt(sphere.mass_kg)}" {_friction(sphere.friction)} rgba="0.7 0.9 1 0.6"/>'
        f"</body>"
    )
    post = _post("sphere_post", x, y, table_z_m, z - sphere.radius_m, sphere.post_friction)
    return ObjectMjcf("", body + post, ("sphere",))


def _prism(prism: PrismConfig, table_z_m: float) -> ObjectMjcf:
    x, y = prism.center_m
    z = table_z_m + prism.half_size_m[2]
    body = (
        f'<body name="prism" pos="{fmt(x, y, z)}" quat="{fmt(*yaw_quat(prism.yaw_rad))}">'
        f'<freejoint name="prism"/>'
        f'<geom name="prism" type="box" size="{fmt(*prism.half_size_m)}"'
        f' mass="{fmt(prism.mass_kg)}" {_friction(prism.friction)} rgba="0.9 0.6 0.2 1"/>'
        f"</body>"
    )
    return ObjectMjcf("", body, ("prism",))


def ellipse_vertices(semi_axes_m: tuple[float, float], thickness_m: float, n: int) -> np.ndarray:
    """An elliptic prism's vertices (n x 2 rings), the ellipse in the local x-z plane."""
    angles = np.linspace(0.0, 2 * math.pi, n, endpoint=False)
    a, b = semi_axes_m
    ring = np.stack([a * np.cos(angles), np.zeros(n), b * np.sin(angles)], axis=1)
    front, back = ring.copy(), ring.copy()
    front[:, 1], back[:, 1] = thickness_m / 2, -thickness_m / 2
    return np.vstack([front, back])


def _ellipse(ellipse: EllipseConfig, table_z_m: float) -> ObjectMjcf:
    vertices = ellipse_vertices(ellipse.semi_axes_m, ellipse.thickness_m, ellipse.n_vertices)
    asset = f'<mesh name="ellipse" vertex="{fmt(*vertices.ravel())}"/>'  # convex hull
    x, y, z = ellipse.center_m
    body = (
        f'<body name="ellipse" pos="{fmt(x, y, z)}">'
        f'<freejoint name="ellipse"/>'
        f'<geom name="ellipse" type="mesh" mesh="ellipse" mass="{fmt(ellipse.mass_kg)}"'
        f' {_friction(ellipse.friction)} rgba="0.3 0.8 0.3 1"/>'
        f"</body>"
    )
    a_m, b_m = ellipse.semi_axes_m
    post_half_m = (POST_HALF_WIDTH_M / 2, 0.010)
    inner_x_m = a_m / 2 - post_half_m[0]  # the rim is lowest over the post's inner edge
    top_z_m = z - b_m * math.sqrt(1.0 - (inner_x_m / a_m) ** 2)
    posts = [  # under the lower rim, halfway out: it rests on two edges, 20 mm wide
        _post(
            f"ellipse_post_{i}",
            x + side * a_m / 2,
            y,
            table_z_m,
            top_z_m,
            ellipse.post_friction,
            half_width_m=post_half_m,
        )
        for i, side in enumerate((-1.0, 1.0))
    ]
    return ObjectMjcf(asset, body + "".join(posts), ("ellipse",))


# as hard as the other contacts (ContactConfig.solimp): at MuJoCo's default impedance for
# flexes the pinched cable sank 1.7 mm into the rollers at 2 N (the gel itself gives 0.13 mm),
# and the tactile image showed that as a 1.7 mm deep indentation
CABLE_CONTACT_SOLIMP = (0.99, 0.999, 0.0001, 0.5, 2.0)


def _cable(cable: CableConfig, table_z_m: float) -> ObjectMjcf:
    """A rod from a pinned end along its direction (flexcomp dim=1, elastic, inextensible)."""
    spacing_m = cable.length_m / (cable.n_vertices - 1)
    direction = np.asarray(cable.direction, float)
    if not math.isclose(float(np.linalg.norm(direction)), 1.0, abs_tol=1e-6):
        raise ValueError(f"the cable's direction {cable.direction} is not a unit vector")
    anchor = np.asarray(cable.anchor_m, float)
    free_end = anchor + cable.length_m * direction
    if min(anchor[2], free_end[2]) <= table_z_m:
        raise ValueError("the cable would start below the table")
    # the grid is centred on its body and runs along local x: turned onto the direction,
    # point 0 (pinned) at the anchor
    mid = anchor + cable.length_m / 2 * direction
    body = (
        f'<body name="cable_mid" pos="{fmt(*mid)}" quat="{fmt(*_x_onto_quat(direction))}">'
        f'<flexcomp name="cable" type="grid" dim="1" count="{cable.n_vertices} 1 1"'
        f' spacing="{fmt(spacing_m, spacing_m, spacing_m)}" radius="{fmt(cable.radius_m)}"'
        f' mass="{fmt(cable.mass_kg)}" rgba="0.2 0.2 0.2 1">'
        f'<pin id="0"/>'
        f'<elasticity young="{fmt(cable.young_pa)}" poisson="0.3" damping="0.002"/>'
        f'<edge equality="true" solref="0.002 1"/>'
        f'<contact condim="4" {_friction(cable.friction)} solref="0.004 1"'
        f' solimp="{fmt(*CABLE_CONTACT_SOLIMP)}"/>'
        f"</flexcomp>"
        f"</body>"
    )
    bodies = tuple(f"cable_{i}" for i in range(1, cable.n_vertices))
    return ObjectMjcf("", body, bodies)


def _x_onto_quat(direction: np.ndarray) -> tuple[float, float, float, float]:
    """The shortest turn (w, x, y, z) taking local +x onto the unit `direction`."""
    x = np.array([1.0, 0.0, 0.0])
    cross = np.cross(x, direction)
    dot = float(x @ direction)
    if dot < -1.0 + 1e-9:  # opposite: half a turn about z
        return (0.0, 0.0, 0.0, 1.0)
    q = np.array([1.0 + dot, *cross])
    return tuple((q / np.linalg.norm(q)).tolist())


def irregular_outline(
    radii_m: tuple[float, ...], phase_rad: float, n: int, span_m: tuple[float, float] | None = None
) -> np.ndarray:
    """A smooth convex outline (k x 2, x and z, counter-clockwise) from control radii.

    The control radii sit at equal angles from `phase_rad`; trigonometric interpolation
    (zero-padded FFT) gives a smooth, band-limited r(angle) at `n` angles. Its first
    harmonic is dropped (r = c + a cos(angle) is only a shifted circle), and the curve is
    stretched so r spans `span_m` (default: the control radii's min and max). Its points
    are convex-hulled (where the curve dents, the hull bridges it with a flat) and
    re-centred on the polygon's area centroid, so an extrusion's centre of mass is the
    local origin.
    """
    k = len(radii_m)
    spectrum = np.fft.rfft(np.asarray(radii_m, dtype=float))
    spectrum[1] = 0.0
    shape = np.fft.irfft(spectrum, n) * (n / k)
    lo, hi = span_m if span_m is not None else (min(radii_m), max(radii_m))
    if shape.max() - shape.min() > 1e-12:
        radii = lo + (hi - lo) * (shape - shape.min()) / (shape.max() - shape.min())
    else:
        radii = np.full(n, (lo + hi) / 2)
    angles = phase_rad + np.linspace(0.0, 2 * math.pi, n, endpoint=False)
    points = np.stack([radii * np.cos(angles), radii * np.sin(angles)], axis=1)
    hull = _convex_hull(points)
    return hull - _polygon_centroid(hull)


def _convex_hull(points: np.ndarray) -> np.ndarray:
    """Andrew's monotone chain: the hull's vertices, counter-clockwise."""
    ordered = sorted(map(tuple, points))

    def half(sequence):
        chain: list[tuple[float, float]] = []
        for p in sequence:
            while len(chain) >= 2:
                (ax, az), (bx, bz) = chain[-2], chain[-1]
                if (bx - ax) * (p[1] - az) - (bz - az) * (p[0] - ax) > 0:
                    break
                chain.pop()
            chain.append(p)
        return chain[:-1]

    return np.array(half(ordered) + half(reversed(ordered)))


def _polygon_centroid(polygon: np.ndarray) -> np.ndarray:
    x, z = polygon[:, 0], polygon[:, 1]
    cross = x * np.roll(z, -1) - np.roll(x, -1) * z
    area = cross.sum() / 2
    return np.array(
        [((x + np.roll(x, -1)) * cross).sum(), ((z + np.roll(z, -1)) * cross).sum()]
    ) / (6 * area)


def lower_rim_z(polygon: np.ndarray, x_m: float) -> float:
    """The lowest z of a convex polygon's boundary at `x_m` (inside its x range)."""
    best = math.inf
    for (ax, az), (bx, bz) in zip(polygon, np.roll(polygon, -1, axis=0), strict=True):
        if ax != bx and min(ax, bx) <= x_m <= max(ax, bx):
            best = min(best, az + (bz - az) * (x_m - ax) / (bx - ax))
    return best


def _irregular(shape: IrregularConfig, table_z_m: float) -> ObjectMjcf:
    outline = irregular_outline(shape.radii_m, shape.phase_rad, shape.n_vertices)
    ring = np.stack([outline[:, 0], np.zeros(len(outline)), outline[:, 1]], axis=1)
    front, back = ring.copy(), ring.copy()
    front[:, 1], back[:, 1] = shape.thickness_m / 2, -shape.thickness_m / 2
    vertices = np.vstack([front, back])
    name = shape.name
    asset = f'<mesh name="{name}" vertex="{fmt(*vertices.ravel())}"/>'  # convex hull
    x, y, z = shape.center_m
    body = (
        f'<body name="{name}" pos="{fmt(x, y, z)}">'
        f'<freejoint name="{name}"/>'
        f'<geom name="{name}" type="mesh" mesh="{name}" mass="{fmt(shape.mass_kg)}"'
        f' {_friction(shape.friction)} rgba="0.8 0.4 0.7 1"/>'
        f"</body>"
    )
    post_half_m = (POST_HALF_WIDTH_M / 2, 0.010)
    posts = []
    for i, side in enumerate((-1.0, 1.0)):
        reach_m = outline[:, 0].max() if side > 0 else -outline[:, 0].min()
        centre_x = side * reach_m / 2
        lo, hi = centre_x - post_half_m[0], centre_x + post_half_m[0]
        # the lower rim is convex: its lowest point over the post is at an end or a vertex
        candidates = [lo, hi, *(v for v in outline[:, 0] if lo < v < hi)]
        top_z_m = z + min(lower_rim_z(outline, c) for c in candidates)
        posts.append(
            _post(
                f"{name}_post_{i}",
                x + centre_x,
                y,
                table_z_m,
                top_z_m,
                shape.post_friction,
                half_width_m=post_half_m,
            )
        )
    return ObjectMjcf(asset, body + "".join(posts), (name,))


# seven-segment strokes: a (top), b (top right), c (bottom right), d, e, f, g (middle)
_SEGMENTS = {
    0: "abcdef",
    1: "bc",
    2: "abged",
    3: "abgcd",
    4: "fgbc",
    5: "afgcd",
    6: "afgedc",
    7: "abc",
    8: "abcdefg",
    9: "abcdfg",
}


def digit_strokes(digit: int, width_m: float, height_m: float, stroke_m: float):
    """A digit's strokes as (centre (along, up), half sizes (along, up)), digit-centred."""
    w, h, s = width_m / 2, height_m / 2, stroke_m / 2
    horizontal, vertical = (w, s), (s, h / 2)
    shapes = {
        "a": ((0.0, h - s), horizontal),
        "g": ((0.0, 0.0), horizontal),
        "d": ((0.0, -h + s), horizontal),
        "b": ((w - s, h / 2), vertical),
        "c": ((w - s, -h / 2), vertical),
        "f": ((-w + s, h / 2), vertical),
        "e": ((-w + s, -h / 2), vertical),
    }
    return [shapes[segment] for segment in _SEGMENTS[digit]]


def _rotate_xy(yaw_rad: float, x_m: float, y_m: float) -> tuple[float, float]:
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    return (c * x_m - s * y_m, s * x_m + c * y_m)


def _credit_card(card: CreditCardConfig, table_z_m: float) -> ObjectMjcf:
    """The card (local x: thickness, towards finger A; y: long side; z: up) in its holder."""
    x, y, z = card.center_m
    quat = yaw_quat(card.yaw_rad)
    length_m, height_m = card.size_m
    half_t = card.thickness_m / 2
    strokes = []
    n = len(card.digits)
    along0, up0 = card.digits_center_m
    for i, digit in enumerate(card.digits):
        along_c = along0 + (i - (n - 1) / 2) * card.digit_pitch_m
        for j, ((along, up), (half_along, half_up)) in enumerate(
            digit_strokes(digit, *card.digit_size_m, card.stroke_m)
        ):
            strokes.append(
                f'<geom name="credit_card_digit_{i}_{j}" type="box"'
                f' size="{fmt(card.relief_m / 2, half_along, half_up)}"'
                f' pos="{fmt(half_t + card.relief_m / 2, along_c + along, up0 + up)}"'
                f' density="0" {_friction(card.friction)} rgba="0.85 0.75 0.3 1"/>'
            )
    body = (
        f'<body name="credit_card" pos="{fmt(x, y, z)}" quat="{fmt(*quat)}">'
        f'<freejoint name="credit_card"/>'
        f'<geom name="credit_card" type="box" size="{fmt(half_t, length_m / 2, height_m / 2)}"'
        f' mass="{fmt(card.mass_kg)}" {_friction(card.friction)} rgba="0.2 0.4 0.7 1"/>'
        f"{''.join(strokes)}"
        f"</body>"
    )
    bottom_z = z - height_m / 2
    if bottom_z - table_z_m <= 0:
        raise ValueError("credit_card: the card is below the table top")
    wall_half_m = 0.001
    half_len = length_m / 2 + 0.002
    base_half = (half_t + card.slot_clearance_m + 2 * wall_half_m, half_len)
    base_half_z = (bottom_z - table_z_m) / 2
    holder = [
        f'<geom name="credit_card_holder" type="box" size="{fmt(*base_half, base_half_z)}"'
        f' pos="{fmt(x, y, table_z_m + base_half_z)}" quat="{fmt(*quat)}"'
        f' {_friction(card.holder_friction)} rgba="0.5 0.5 0.5 1"/>'
    ]
    for i, side in enumerate((-1.0, 1.0)):
        dx, dy = _rotate_xy(card.yaw_rad, side * (half_t + card.slot_clearance_m + wall_half_m), 0)
        holder.append(
            f'<geom name="credit_card_slot_{i}" type="box"'
            f' size="{fmt(wall_half_m, half_len, card.slot_depth_m / 2)}"'
            f' pos="{fmt(x + dx, y + dy, bottom_z + card.slot_depth_m / 2)}" quat="{fmt(*quat)}"'
            f' {_friction(card.holder_friction)} rgba="0.5 0.5 0.5 1"/>'
        )
    return ObjectMjcf("", body + "".join(holder), ("credit_card",))


# the logo, on the wall segment facing logo_angle_rad: (tangential, up from mid-height)
_LOGO_BOXES = (
    ((0.0, 0.008), (0.004, 0.001)),
    ((0.0, 0.0), (0.001, 0.006)),
    ((0.0, -0.01), (0.0015, 0.0015)),
)
LOGO_BOXES = _LOGO_BOXES  # public: the scan scorer compares a scan with the true logo


def _cup_turntable(cup: CupTurntableConfig, table_z_m: float) -> ObjectMjcf:
    """The pedestal (static), the turntable (hinge about world z) and the cup on it."""
    x, y = cup.center_m
    top_z = table_z_m + cup.pedestal_height_m
    r_out, wall, height = cup.outer_radius_m, cup.wall_m, cup.height_m
    r_mid = r_out - wall / 2
    half_tangent = r_out * math.tan(math.pi / cup.n_segments)
    glass = 'rgba="0.8 0.9 1 0.25"'
    geoms = [
        f'<geom name="cup_base" type="cylinder" size="{fmt(r_out, wall / 2)}"'
        f' pos="{fmt(0, 0, wall / 2)}" density="0" {_friction(cup.friction)} {glass}/>'
    ]
    for k in range(cup.n_segments):
        angle = cup.logo_angle_rad + 2 * math.pi * k / cup.n_segments
        geoms.append(
            f'<geom name="cup_wall_{k}" type="box" size="{fmt(wall / 2, half_tangent, height / 2)}"'
            f' pos="{fmt(r_mid * math.cos(angle), r_mid * math.sin(angle), height / 2)}"'
            f' quat="{fmt(*yaw_quat(angle))}" density="0" {_friction(cup.friction)} {glass}/>'
        )
    r_logo = r_out + cup.logo_relief_m / 2
    for i, ((tangential, up), (half_t, half_up)) in enumerate(_LOGO_BOXES):
        dx, dy = _rotate_xy(cup.logo_angle_rad, r_logo, tangential)
        geoms.append(
            f'<geom name="cup_logo_{i}" type="box"'
            f' size="{fmt(cup.logo_relief_m / 2, half_t, half_up)}"'
            f' pos="{fmt(dx, dy, height / 2 + up)}" quat="{fmt(*yaw_quat(cup.logo_angle_rad))}"'
            f' density="0" {_friction(cup.friction)} rgba="0.9 0.2 0.2 1"/>'
        )
    m, r2 = cup.mass_kg, r_out**2
    i_side = m * (r2 / 2 + height**2 / 12)  # a thin-walled cylinder about its base's axes
    pedestal_r = 0.6 * cup.platter_radius_m
    platter_t = cup.platter_thickness_m
    xml = (
        f'<geom name="turntable_pedestal" type="cylinder"'
        f' size="{fmt(pedestal_r, cup.pedestal_height_m / 2)}"'
        f' pos="{fmt(x, y, table_z_m + cup.pedestal_height_m / 2)}" rgba="0.4 0.4 0.4 1"/>'
        f'<body name="turntable" pos="{fmt(x, y, top_z)}">'
        f'<joint name="turntable" type="hinge" axis="0 0 1"'
        f' damping="{fmt(cup.turntable_damping_n_m_s_rad)}"/>'
        f'<geom name="turntable" type="cylinder" size="{fmt(cup.platter_radius_m, platter_t / 2)}"'
        f' pos="{fmt(0, 0, platter_t / 2)}" mass="{fmt(cup.platter_mass_kg)}"'
        f' rgba="0.3 0.3 0.3 1"/>'
        f'<body name="cup" pos="{fmt(0, 0, platter_t)}">'
        f'<inertial pos="{fmt(0, 0, height / 2)}" mass="{fmt(m)}"'
        f' diaginertia="{fmt(i_side, i_side, m * r2)}"/>'
        f"{''.join(geoms)}"
        f"</body></body>"
    )
    return ObjectMjcf("", xml, ("turntable", "cup"))


def _calib_ball(ball: CalibBallConfig, table_z_m: float) -> ObjectMjcf:
    """The ball and its stand: static, so a press measures the gel, not the stand."""
    x, y, z = ball.center_m
    body = (
        f'<body name="calib_ball" pos="{fmt(x, y, z)}">'
        f'<geom name="calib_ball" type="sphere" size="{fmt(ball.radius_m)}"'
        f' {_friction(ball.friction)} rgba="0.9 0.9 0.9 1"/>'
        f"</body>"
    )
    half = (ball.stand_half_width_m, ball.stand_half_width_m)
    stand = _post("calib_ball_stand", x, y, table_z_m, z - ball.radius_m, 0.3, half_width_m=half)
    return ObjectMjcf("", body + stand, ("calib_ball",))
