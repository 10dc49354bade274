"""The `trrg-experiment` command: `--list`, or one registered experiment with its options."""

from __future__ import annotations

import sys
from collections.abc import Sequence

from trrg_bt.errors import UsageError, did_you_mean
from trrg_bt.hooks.manager import Plugins, load_plugins
from trrg_bt.tools.cli import _guarded, _Parser


@_guarded
def experiment_main(argv: Sequence[str] | None = None) -> int:
    return run_command(list(sys.argv[1:] if argv is None else argv), load_plugins())


def run_command(args: list[str], plugins: Plugins) -> int:
    """`trrg-experiment ARGS` with these plugins' experiments (tests pass a lab's).

    Raises:
        UsageError: an unknown experiment or option, or a bad value.
    """
    experiments = plugins.experiments
    if not args or args[0] in ("-h", "--help"):
        _top_parser().print_help()
        return 0
    if args[0] == "--list":
        if len(args) > 1:
            raise UsageError(f"--list takes nothing after it, got {' '.join(args[1:])}")
        for entry in experiments.entries():
            print(f"{entry.name:<20} {entry.doc}  [plugin {entry.plugin}]")
        return 0
    name = args[0]
    if name.startswith("-"):
        _top_parser().print_usage(sys.stderr)
        raise UsageError(f"unknown option {name}: give an experiment's name or --list")
    if name not in experiments:
        known = ", ".join(experiments.names()) or "none"
        hint = did_you_mean(name, experiments)
        raise UsageError(f"unknown experiment '{name}'{hint}; installed: {known}")
    experiment = experiments[name]
    parser = _Parser(prog=f"trrg-experiment {name}", description=experiments.entry(name).doc)
    experiment.add_arguments(parser)
    return experiment.run(parser.parse_args(args[1:]), plugins)


def _top_parser() -> _Parser:
    parser = _Parser(
        prog="trrg-experiment",
        usage="trrg-experiment (--list | NAME [options])",
        description=(
            "Run one of the installed experiments (the paper's controlled experiments and"
            " any a plugin adds); `trrg-experiment NAME --help` shows its options."
        ),
    )
    parser.add_argument("--list", action="store_true", help="list the installed experiments")
    return parser
