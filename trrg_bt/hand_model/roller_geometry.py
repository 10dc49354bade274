"""The roller's surface: the paper's coordinate patch f(u, v) and its differential geometry.

    f(u, v) = ((R0 cos u - D0) cos v, -(R0 cos u - D0) sin v, R0 sin u)

in the roller frame (z along the rolling axis). `u` runs along the roller (latitude),
`v` around it (longitude). With R0 = 100 mm and D0 = 80 mm the roller is a slightly convex
barrel, 20 mm in radius at mid-length; D0 = 0 gives a sphere, u -> 0 a cylinder. The
simulator's mesh, the tactile pipeline's unwarping and the contact-kinematics controller
all use this one description.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TypeAlias

from trrg_bt.lazy_import import lazy_module

np = lazy_module("numpy")


ArrayLike: TypeAlias = "float | np.ndarray"  # quoted: numpy loads on use


@dataclass(frozen=True)
class RollerGeometry:
    """Dimensions from the paper (Table 1: R = 100 mm, D = 80 mm) and the 56 mm length."""

    r0_m: float = 0.100
    d0_m: float = 0.080
    length_m: float = 0.056

    def __post_init__(self) -> None:
        if self.r0_m <= 0 or self.length_m <= 0 or self.length_m / 2 >= self.r0_m:
            raise ValueError("need r0_m > 0 and 0 < length_m < 2 r0_m")
        if self.r0_m * math.cos(self.u_max) <= self.d0_m:  # radius_at(u_max), without numpy
            raise ValueError("d0_m leaves no roller at its ends (R0 cos u_max <= D0)")

    @property
    def u_max(self) -> float:
        """Largest |u| on the roller: where z = R0 sin u reaches half the length."""
        return math.asin(self.length_m / 2 / self.r0_m)

    @property
    def mid_radius_m(self) -> float:
        return self.r0_m - self.d0_m

    def radius_at(self, u: ArrayLike) -> ArrayLike:
        """Distance from the rolling axis to the surface at latitude `u`."""
        return self.r0_m * np.cos(u) - self.d0_m

    def point(self, u: ArrayLike, v: ArrayLike) -> np.ndarray:
        """f(u, v): surface points, shape (..., 3), in metres."""
        u, v = np.broadcast_arrays(np.asarray(u, float), np.asarray(v, float))
        rho = self.radius_at(u)
        return np.stack([rho * np.cos(v), -rho * np.sin(v), self.r0_m * np.sin(u)], axis=-1)

    def normal(self, u: ArrayLike, v: ArrayLike) -> np.ndarray:
        """Outward unit normals, shape (..., 3)."""
        u, v = np.broadcast_arrays(np.asarray(u, float), np.asarray(v, float))
        return np.stack([np.cos(u) * np.cos(v), -np.cos(u) * np.sin(v), np.sin(u)], axis=-1)

    def surface_coordinates(self, point: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(u, v) of points on (or near) the surface, the inverse of `point`."""
        point = np.asarray(point, float)
        x, y, z = point[..., 0], point[..., 1], point[..., 2]
        v = np.arctan2(-y, x)
        u = np.arcsin(np.clip(z / self.r0_m, -1.0, 1.0))
        return u, v

    # --- Montana's forms, as the paper gives them ---------------------------------------
    def curvature(self, u: float) -> np.ndarray:
        """Curvature form K at latitude `u` (1/m)."""
        return np.diag([1.0 / self.r0_m, math.cos(u) / self.radius_at(u)])

    def torsion(self, u: float) -> np.ndarray:
        """Torsion form T at latitude `u` (1/m), a 1 x 2 row."""
        return np.array([[0.0, math.sin(u) / (self.d0_m - self.r0_m * math.cos(u))]])

    def metric(self, u: float) -> np.ndarray:
        """Metric M at latitude `u` (m): arc length per unit of u and of v."""
        return np.diag([self.r0_m, self.radius_at(u)])

    # --- a mesh for the simulator ------------------------------------------------------
    def mesh(self, n_u: int = 9, n_v: int = 48) -> tuple[np.ndarray, np.ndarray]:
        """Vertices (N x 3, m) and triangles (M x 3) of the closed barrel, convex."""
        if n_u < 2 or n_v < 3:
            raise ValueError("need n_u >= 2 and n_v >= 3")
        us = np.linspace(-self.u_max, self.u_max, n_u)
        vs = np.linspace(0.0, 2 * math.pi, n_v, endpoint=False)
        grid_u, grid_v = np.meshgrid(us, vs, indexing="ij")
        vertices = self.point(grid_u, grid_v).reshape(-1, 3)
        faces = []
        for i in range(n_u - 1):
            for j in range(n_v):
                a, b = i * n_v + j, i * n_v + (j + 1) % n_v
                c, d = a + n_v, b + n_v
                faces += [(a, c, b), (b, c, d)]
        bottom, top = len(vertices), len(vertices) + 1
        half_m = self.r0_m * math.sin(self.u_max)
        vertices = np.vstack([vertices, [0.0, 0.0, -half_m], [0.0, 0.0, half_m]])
        last = (n_u - 1) * n_v
        for j in range(n_v):
            faces.append((bottom, j, (j + 1) % n_v))
            faces.append((top, last + (j + 1) % n_v, last + j))
        return vertices, np.asarray(faces, dtype=np.int32)
