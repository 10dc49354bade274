"""trrg-experiment: the paper's controlled experiments, each one command.

An experiment is a plugin contribution (`trrg_register_experiments`): an object with a
one-line `doc`, `add_arguments(parser)` and `run(args, plugins) -> int`. It runs trees
over seeds on the trials' engines and tabulates what their scorers recorded. The
built-in one, `roll-vs-regrasp` (`roll_vs_regrasp.py`), is registered by `plugin.py`
through the same hook a lab's own experiment would use.
"""

from trrg_bt.tools.experiments.command import experiment_main

__all__ = ["experiment_main"]
