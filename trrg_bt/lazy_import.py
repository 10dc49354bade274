"""A module that is imported when first used: `np = lazy_module("numpy")`.

numpy costs a third of the start of `trrg-validate`, `trrg-nodes` and `trrg-tree`, which
only read node declarations. The core's and the built-in behaviours' modules that load
with the plugins take numpy through this, so that it is imported the first time a
behaviour, the hand model or a frame actually computes. Any ordinary `import numpy`
elsewhere (a backend, the perception pipeline) imports it at once, as usual.
"""

from __future__ import annotations

import importlib.util
import sys
from types import ModuleType


def lazy_module(name: str) -> ModuleType:
    """`name`, or a stand-in for it in `sys.modules` that imports it on first attribute use."""
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.find_spec(name)
    if spec is None or spec.loader is None:
        raise ModuleNotFoundError(f"No module named {name!r}", name=name)
    spec.loader = importlib.util.LazyLoader(spec.loader)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module
