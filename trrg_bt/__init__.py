"""trrg-bt: YAML behaviour trees for the Tactile-Reactive Roller Grasper.

The core package: plugins, tree loading, the hardware abstraction and the runner.
It imports no hardware or simulator SDK.
"""

__version__ = "0.1.0"
