"""A path through waypoints at a constant speed, along one axis or in a plane: what a node
commands and what a scorer judges the object's motion against, from one definition.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from itertools import pairwise


@dataclass(frozen=True)
class WaypointPath:
    """Positions (m) from the start, visited in order at `speed_m_s`; it starts at 0."""

    waypoints_m: tuple[float, ...]
    speed_m_s: float

    def __post_init__(self) -> None:
        if not self.waypoints_m:
            raise ValueError("a path needs at least one waypoint")
        if not all(math.isfinite(w) for w in self.waypoints_m):
            raise ValueError(f"waypoints must be finite, got {self.waypoints_m}")
        if not (math.isfinite(self.speed_m_s) and self.speed_m_s > 0):
            raise ValueError(f"speed_m_s must be positive, got {self.speed_m_s}")

    @classmethod
    def through(cls, waypoints_m: Sequence[float], speed_m_s: float) -> WaypointPath:
        return cls(tuple(float(w) for w in waypoints_m), float(speed_m_s))

    @property
    def points_m(self) -> tuple[float, ...]:
        return (0.0, *self.waypoints_m)

    @property
    def duration_s(self) -> float:
        points = self.points_m
        return sum(abs(b - a) for a, b in pairwise(points)) / self.speed_m_s

    def position_m(self, time_s: float) -> float:
        """Where the path is `time_s` after its start (its end once it is over)."""
        travelled = max(time_s, 0.0) * self.speed_m_s
        points = self.points_m
        for a, b in pairwise(points):
            leg = abs(b - a)
            if travelled <= leg:
                return a + math.copysign(travelled, b - a)
            travelled -= leg
        return points[-1]

    def velocity_m_s(self, time_s: float) -> float:
        """The path's velocity at `time_s` (0 before the start and after the end)."""
        if time_s < 0:
            return 0.0
        travelled = time_s * self.speed_m_s
        points = self.points_m
        for a, b in pairwise(points):
            leg = abs(b - a)
            if travelled < leg:
                return math.copysign(self.speed_m_s, b - a)
            travelled -= leg
        return 0.0


@dataclass(frozen=True)
class PlanePath:
    """Points (m, two coordinates) from the start, visited in straight legs at
    `speed_m_s`; it starts at (0, 0). A path in a plane, as `WaypointPath` is along a line."""

    waypoints_m: tuple[tuple[float, float], ...]
    speed_m_s: float

    def __post_init__(self) -> None:
        if not self.waypoints_m:
            raise ValueError("a path needs at least one waypoint")
        for point in self.waypoints_m:
            if len(point) != 2 or not all(math.isfinite(c) for c in point):
                raise ValueError(f"each waypoint must be 2 finite numbers, got {point}")
        if not (math.isfinite(self.speed_m_s) and self.speed_m_s > 0):
            raise ValueError(f"speed_m_s must be positive, got {self.speed_m_s}")

    @classmethod
    def through(cls, waypoints_m: Sequence[Sequence[float]], speed_m_s: float) -> PlanePath:
        try:
            points = tuple((float(a), float(b)) for a, b in waypoints_m)
        except (TypeError, ValueError):
            raise ValueError(
                f"waypoints must be pairs of numbers, [[a, b], ...], got {waypoints_m!r}"
            ) from None
        return cls(points, float(speed_m_s))

    @property
    def points_m(self) -> tuple[tuple[float, float], ...]:
        return ((0.0, 0.0), *self.waypoints_m)

    @property
    def length_m(self) -> float:
        return sum(math.dist(a, b) for a, b in pairwise(self.points_m))

    @property
    def duration_s(self) -> float:
        return self.length_m / self.speed_m_s

    def position_m(self, time_s: float) -> tuple[float, float]:
        """Where the path is `time_s` after its start (its end once it is over)."""
        travelled = max(time_s, 0.0) * self.speed_m_s
        for a, b in pairwise(self.points_m):
            leg = math.dist(a, b)
            if travelled <= leg and leg > 0:
                share = travelled / leg
                return (a[0] + share * (b[0] - a[0]), a[1] + share * (b[1] - a[1]))
            travelled -= leg
        return self.points_m[-1]

    def velocity_m_s(self, time_s: float) -> tuple[float, float]:
        """The path's velocity at `time_s` ((0, 0) before the start and after the end)."""
        if time_s < 0:
            return (0.0, 0.0)
        travelled = time_s * self.speed_m_s
        for a, b in pairwise(self.points_m):
            leg = math.dist(a, b)
            if travelled < leg:
                scale = self.speed_m_s / leg
                return ((b[0] - a[0]) * scale, (b[1] - a[1]) * scale)
            travelled -= leg
        return (0.0, 0.0)
