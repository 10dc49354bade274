"""What a backend can show of its world in 3-D: the solids, their poses now, the contacts.

A simulated world knows all of it; the real one does not (`Backend.scene_view()` is None
there). The recorder reads it to draw a replay of the hand, the arm's flange and the
objects beside the tactile images.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal, Protocol

if TYPE_CHECKING:
    import numpy as np

ShapeKind = Literal["box", "sphere", "capsule", "cylinder", "ellipsoid", "mesh"]


@dataclass(frozen=True)
class Shape:
    """One solid in its own frame (poses place that frame in the world).

    `size_m`: box and ellipsoid: the three half-extents; sphere: (radius,); capsule and
    cylinder: (radius, half-length along z). A mesh has `vertices_m` (N x 3) and
    `triangles` (M x 3 vertex indices) instead.
    """

    name: str  # unique in the scene, "/"-separated like a path
    kind: ShapeKind
    size_m: tuple[float, ...] = ()
    rgba: tuple[float, float, float, float] = (0.7, 0.7, 0.7, 1.0)
    vertices_m: np.ndarray | None = None
    triangles: np.ndarray | None = None
    moves: bool = True  # False: fixed in the world, drawn once


@dataclass(frozen=True)
class ContactMark:
    """A contact point and the force one solid exerts on the other there."""

    position_m: tuple[float, float, float]
    force_n: tuple[float, float, float]


class SceneView(Protocol):
    """The world's solids (in a fixed order) and, at any moment, where they are."""

    def shapes(self) -> Sequence[Shape]: ...

    def poses(self) -> tuple[np.ndarray, np.ndarray]:
        """(N x 3 positions in m, N x 4 quaternions x, y, z, w), in `shapes()` order."""
        ...

    def contacts(self) -> Sequence[ContactMark]: ...
