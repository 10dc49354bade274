"""MJCF for the things the hand handles: pen, card deck, sphere, prism, planar ellipse, cable.

Each object kind turns its config into worldbody XML and says which of its bodies ground
truth reports. Objects are free bodies (a cable is a 1D flexcomp) resting on posts or on
the table, so a scene starts at rest and the hand has to pick things up.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .config import (
    CableConfig,
    CardDeckConfig,
    EllipseConfig,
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
        base_half = (half[0], half[1], deck.base_height_m / 2)
        bodies.append(
            f'<geom name="deck_base" type="box" size="{fmt(*base_half)}"'
            f' pos="{fmt(cx, cy, table_z_m + base_half[2])}" quat="{fmt(*quat)}"'
            f' {_friction(deck.base_friction)} rgba="0.8 0.8 0.85 1"/>'
        )
    bottom_z_m = table_z_m + deck.base_height_m
    for i in range(deck.n_cards):
        z = bottom_z_m + (deck.n_cards - i - 0.5) * deck.card_thickness_m
        shade = 0.95 - 0.05 * (i % 2)
        bodies.append(
            f'<body name="card_{i}" pos="{fmt(cx, cy, z)}" quat="{fmt(*quat)}">'
            f'<freejoint name="card_{i}"/>'
            f'<geom name="card_{i}" type="box" size="{fmt(*half)}" mass="{fmt(deck.card_mass_kg)}"'
            f' {_friction(deck.card_frictions[i])} rgba="{shade} {shade} 0.9 1"/>'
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


def _cable(cable: CableConfig, table_z_m: float) -> ObjectMjcf:
    """A rod hanging down from a pinned top end (flexcomp dim=1, elastic, inextensible)."""
    spacing_m = cable.length_m / (cable.n_vertices - 1)
    x, y, z = cable.anchor_m
    if z - cable.length_m <= table_z_m:
        raise ValueError("the cable is longer than its anchor is high above the table")
    # the grid is centred on its body and runs along x; the turn about y stands it up,
    # point 0 (pinned) on top at the anchor
    body = (
        f'<body name="cable_mid" pos="{fmt(x, y, z - cable.length_m / 2)}"'
        f' euler="0 {fmt(math.pi / 2)} 0">'
        f'<flexcomp name="cable" type="grid" dim="1" count="{cable.n_vertices} 1 1"'
        f' spacing="{fmt(spacing_m, spacing_m, spacing_m)}" radius="{fmt(cable.radius_m)}"'
        f' mass="{fmt(cable.mass_kg)}" rgba="0.2 0.2 0.2 1">'
        f'<pin id="0"/>'
        f'<elasticity young="{fmt(cable.young_pa)}" poisson="0.3" damping="0.002"/>'
        f'<edge equality="true" solref="0.002 1"/>'
        f'<contact condim="4" {_friction(cable.friction)} solref="0.004 1"/>'
        f"</flexcomp>"
        f"</body>"
    )
    bodies = tuple(f"cable_{i}" for i in range(1, cable.n_vertices))
    return ObjectMjcf("", body, bodies)
