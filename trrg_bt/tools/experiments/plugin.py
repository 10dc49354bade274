"""Registers the built-in experiments, through the hook an outside plugin uses."""

from __future__ import annotations

from trrg_bt.hooks.specs import hookimpl

ROLL_VS_REGRASP_DOC = (
    "the paper's Fig. 6A: the prism turned by rolling and by regrasping, with and without"
    " touch; a plot of v_s over time and a table of revolutions before loss"
)


@hookimpl
def trrg_register_experiments(experiments) -> None:
    experiments.add_lazy(
        "roll-vs-regrasp",
        "trrg_bt.tools.experiments.roll_vs_regrasp:EXPERIMENT",
        doc=ROLL_VS_REGRASP_DOC,
    )
