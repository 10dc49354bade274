"""Scenes: named set-ups (a card deck, a pen...) that backends know how to build."""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import numpy as np

SceneBuilder = Callable[["np.random.Generator"], Any]


@dataclass(frozen=True)
class Scene:
    """A scene and, per backend, a function from a seeded RNG to that backend's config.

    The config type belongs to the backend; randomisation within the scene's stated
    ranges happens in the builder so that the same seed gives the same scene. A builder
    may be given as `"package.module:function"`, imported when the scene is first built:
    commands that only list or validate never import a backend's config types.
    """

    name: str
    doc: str
    builders: dict[str, SceneBuilder | str] = field(default_factory=dict)

    def with_builders(self, builders: dict[str, SceneBuilder | str]) -> Scene:
        """This scene with more backends' set-ups (another plugin's)."""
        return Scene(self.name, self.doc, {**self.builders, **builders})

    def builder(self, backend: str) -> SceneBuilder:
        """The function that builds this scene's config for `backend`."""
        if backend not in self.builders:
            supported = ", ".join(sorted(self.builders)) or "none"
            raise KeyError(
                f"scene '{self.name}' has no set-up for backend '{backend}' (it has: {supported})"
            )
        found = self.builders[backend]
        if not isinstance(found, str):
            return found
        module_name, _, attribute = found.partition(":")
        return getattr(importlib.import_module(module_name), attribute)

    def build(self, backend: str, seed: int) -> Any:
        import numpy as np

        return self.builder(backend)(np.random.default_rng(seed))
