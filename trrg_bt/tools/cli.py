"""Command-line entry points: trrg-run, trrg-validate, trrg-nodes, trrg-tree, trrg-calibrate.

Bad input exits 2 with a message and no traceback; run outcomes map to exit codes
0 (success), 1 (tree failure) and 3 (fault, timeout or aborted).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pluggy

from trrg_bt.errors import TreeError, TreeErrors, UsageError, brief
from trrg_bt.hooks.manager import DISABLE_ENV
from trrg_bt.hooks.registries import DuplicateNameError, PluginError
from trrg_bt.runtime.runner import EXIT_BAD_INPUT, EXIT_FAULT
from trrg_bt.tree.yaml_source import parse_value

if TYPE_CHECKING:
    from trrg_bt.runtime.launch import LaunchOptions

DEBUG_ENV = "TRRG_BT_DEBUG"  # set to 1 to see tracebacks of unexpected errors


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # exit 2 with one clear line
        self.print_usage(sys.stderr)
        raise UsageError(message)


def _guarded(main: Callable[[Sequence[str] | None], int]) -> Callable[..., int]:
    """Turn bad input into exit 2 and unexpected errors into exit 3, without tracebacks."""

    def wrapper(argv: Sequence[str] | None = None) -> int:
        try:
            return main(argv)
        except TreeErrors as errors:
            for error in errors.errors:
                print(error, file=sys.stderr)
            count = len(errors.errors)
            print(f"{count} error{'s' if count != 1 else ''}; nothing was run", file=sys.stderr)
            return EXIT_BAD_INPUT
        except UsageError as error:
            print(f"error: {error}", file=sys.stderr)
            return EXIT_BAD_INPUT
        except (PluginError, DuplicateNameError, pluggy.PluginValidationError) as error:
            print(f"error: {error}", file=sys.stderr)
            print(f"(plugins can be left out with {DISABLE_ENV}=name,...)", file=sys.stderr)
            return EXIT_BAD_INPUT
        except KeyboardInterrupt:
            print("interrupted", file=sys.stderr)
            return EXIT_FAULT
        except BrokenPipeError:  # output piped into `head` and the like: stop quietly
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
            return EXIT_FAULT
        except Exception as error:
            if os.environ.get(DEBUG_ENV):
                raise
            print(f"error: {type(error).__name__}: {error}", file=sys.stderr)
            print(f"(set {DEBUG_ENV}=1 for a traceback)", file=sys.stderr)
            return EXIT_FAULT

    def entry(argv: Sequence[str] | None = None) -> int:
        code = wrapper(argv)
        if argv is None:
            sys.exit(code)
        return code

    return entry


def parse_set(items: Sequence[str]) -> dict[str, Any]:
    """`key=value` pairs; values are read as YAML (numbers, lists, true/false), within the
    limits of a tree file. Whether a value fits the parameters reading it is checked with
    the tree."""
    values: dict[str, Any] = {}
    for item in items:
        key, sep, text = item.partition("=")
        if not sep or not key.strip():
            raise UsageError(f"--set expects key=value, got {brief(item)}")
        if not text.strip():
            values[key.strip()] = ""
            continue
        value, errors = parse_value(text, f"--set {key.strip()}")
        if errors:
            first = errors[0]
            where = first.location
            column = "" if where is None else f" (column {where.col})" if where.line == 1 else ""
            raise UsageError(
                f"--set {key.strip()}: cannot read value {brief(text)}: {first.message}{column}"
            )
        values[key.strip()] = value
    return values


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got '{text}'") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"expected a positive number, got '{text}'")
    return value


def whole_number(minimum: int, too_small: str) -> Callable[[str], int]:
    """An argparse type: an integer of at least `minimum`; `too_small` is the message for
    one below it, formatted with `{value}`."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number, got '{text}'") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(too_small.format(value=value))
        return value

    return parse


_seed = whole_number(0, "seeds are 0 or more, got {value}")


def _existing_file(text: str) -> Path:
    path = Path(text)
    if path.is_dir():
        raise UsageError(f"'{text}' is a directory, not a tree file")
    if path.is_symlink() and not path.exists():
        raise UsageError(f"tree file '{text}' is a symlink to nothing (a loop or a lost target)")
    if not path.is_file():
        raise UsageError(f"tree file '{text}' not found")
    return path


# --- what trrg-run and trrg-trials share -----------------------------------------------
def add_launch_flags(
    parser: argparse.ArgumentParser, timeout_s: float | None = None, tree_optional: bool = False
) -> None:
    """The tree and the flags that say where and how it runs, for every command that
    starts runs; `timeout_s` is the command's default run-time limit (None: no limit);
    `tree_optional` for a command that may run trees named elsewhere."""
    parser.add_argument("tree", nargs="?" if tree_optional else None, help="tree file (YAML)")
    parser.add_argument(
        "--backend",
        help="backend to run on (trrg-nodes lists them; default: sim if installed, else mock)",
    )
    parser.add_argument("--scene", help="scene to set up (default: the tree file's 'scene')")
    parser.add_argument(
        "--hardware",
        metavar="FILE",
        help="the hand's hardware file, for --backend hardware (docs/hardware.md)",
    )
    parser.add_argument("--rate-hz", type=_positive, default=100.0, help="tick rate (default 100)")
    parser.add_argument(
        "--timeout-s",
        type=_positive,
        default=timeout_s,
        help="stop a run after this much run time"
        + (f" (default {timeout_s:g})" if timeout_s is not None else ""),
    )
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="set a blackboard value (repeatable)",
    )
    parser.add_argument(
        "--ideal-hand",
        action="store_true",
        help="simulated: the nominal hand, exact kinematics, and no pushes on the object"
        " (default: the hand with the build errors each seed draws, and the pushes the pen"
        " and planar scenes draw)",
    )
    parser.add_argument(
        "--no-pokes",
        action="store_true",
        help="simulated: leave out the pushes on the object",
    )
    parser.add_argument(
        "--hand-errors",
        metavar="NAME,...",
        help="simulated: keep only these of the seed's build errors (pivot_zero,"
        " roller_radius, roller_motion, grip_zero, backlash; none: the nominal hand with the"
        " seed's pokes), the rest nominal",
    )


def launch_options(args: argparse.Namespace, seed: int) -> LaunchOptions:
    """The run that the flags of `add_launch_flags` describe, with `seed`.

    Raises:
        UsageError: the tree file is missing or a --set is malformed.
    """
    from trrg_bt.runtime.launch import LaunchOptions

    return LaunchOptions(
        tree=_existing_file(args.tree),
        backend=args.backend,
        scene=args.scene,
        seed=seed,
        rate_hz=args.rate_hz,
        timeout_s=args.timeout_s,
        sets=parse_set(args.set),
        hardware_file=None if args.hardware is None else _existing_file(args.hardware),
        ideal_hand=args.ideal_hand,
        undisturbed=args.ideal_hand or args.no_pokes,
        hand_errors=_hand_errors(args),
    )


def _hand_errors(args: argparse.Namespace) -> tuple[str, ...] | None:
    if args.hand_errors is None:
        return None
    if args.ideal_hand:
        raise UsageError("--hand-errors picks errors of the imperfect hand; --ideal-hand has none")
    names = tuple(name.strip() for name in args.hand_errors.split(",") if name.strip())
    if not names:
        raise UsageError("--hand-errors expects one or more names, comma-separated, or none")
    return () if names == ("none",) else names


# --- trrg-run ------------------------------------------------------------------------
@_guarded
def run_main(argv: Sequence[str] | None = None) -> int:
    from trrg_bt.hooks.manager import load_plugins
    from trrg_bt.runtime.launch import launch
    from trrg_bt.tools import display

    parser = _Parser(prog="trrg-run", description="Run a YAML behaviour tree.")
    add_launch_flags(parser)
    parser.add_argument("--seed", type=_seed, default=0, help="randomisation seed (default 0)")
    parser.add_argument("--record", metavar="FILE.rrd", help="write a rerun recording")
    parser.add_argument(
        "--record-key",
        action="append",
        default=[],
        metavar="KEY",
        help="blackboard key to record (repeatable)",
    )
    parser.add_argument(
        "--groot-log",
        metavar="FILE.btlog",
        help="write the nodes' status changes for Groot2's replay (BehaviorTree.CPP's format)",
    )
    parser.add_argument(
        "--quiet", action="store_true", help="one-line progress instead of the tree"
    )
    args = parser.parse_args(argv)
    plugins = load_plugins()
    options = launch_options(args, args.seed)
    view = display.ProgressLine(sys.stdout) if args.quiet else display.LiveTreeView(sys.stdout)
    observers: list[Any] = [view]
    if args.record:
        from trrg_bt.tools.recorder import RerunRecorder

        try:
            observers.append(RerunRecorder(args.record, blackboard_keys=args.record_key))
        except ValueError as error:
            raise UsageError(f"--record: {error}") from None
    if args.groot_log:
        from trrg_bt.tools.groot_log import GrootLog

        try:
            observers.append(GrootLog(args.groot_log))
        except ValueError as error:
            raise UsageError(f"--groot-log: {error}") from None
    header = _RunHeader(f"trrg-run {args.tree}, seed {args.seed}")
    result = launch(options, [header, *observers], plugins, warn=_warn)
    print(display.format_summary(result, header.run), flush=True)
    if args.record:
        print(f"recording written to {args.record}")
    if args.groot_log:
        print(f"Groot2 log written to {args.groot_log}")
    return result.exit_code


def _warn(message: str) -> None:
    print(f"warning: {message}", file=sys.stderr, flush=True)


class _RunHeader:
    """Says what is about to run, once it has loaded, and keeps the run for the summary."""

    def __init__(self, text: str):
        self.text = text
        self.run = None

    def on_start(self, run) -> None:
        self.run = run
        from trrg_bt.runtime.launch import hand_build
        from trrg_bt.tools.trials.results import format_hand_build

        scene = run.backend.options.scene or "no scene"
        print(f"{self.text}: backend '{run.backend.name}', scene '{scene}'", flush=True)
        build = hand_build(run.backend)
        if build is not None:
            print(format_hand_build(build), flush=True)

    def on_tick(self, run) -> None:
        pass

    def on_end(self, run, result) -> None:
        self.run = run


# --- trrg-validate -------------------------------------------------------------------
@_guarded
def validate_main(argv: Sequence[str] | None = None) -> int:
    from trrg_bt.hooks.manager import load_plugins
    from trrg_bt.runtime.launch import load_tree

    parser = _Parser(prog="trrg-validate", description="Check tree files without running them.")
    parser.add_argument("trees", nargs="+", help="tree files")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    args = parser.parse_args(argv)
    plugins = load_plugins()
    sets = parse_set(args.set)
    problems: list[TreeError] = []
    for name in args.trees:
        try:
            tree = load_tree(_existing_file(name), plugins, sets)
            print(f"{name}: ok ({len(tree.nodes)} nodes)")
        except TreeErrors as errors:
            problems += errors.errors
        except UsageError as error:
            problems.append(TreeError(None, str(error)))
    if problems:
        raise TreeErrors(problems)
    return 0


# --- trrg-nodes ----------------------------------------------------------------------
@_guarded
def nodes_main(argv: Sequence[str] | None = None) -> int:
    from trrg_bt.hooks.manager import load_plugins
    from trrg_bt.runtime.launch import catalogue
    from trrg_bt.tools.node_docs import describe_node, node_table, plugin_table
    from trrg_bt.tree.schema import tree_schema

    parser = _Parser(prog="trrg-nodes", description="List node types and what plugins provide.")
    parser.add_argument("type", nargs="?", help="show one node type in detail")
    parser.add_argument("--json-schema", action="store_true", help="print the tree JSON Schema")
    args = parser.parse_args(argv)
    plugins = load_plugins()
    nodes = catalogue(plugins)
    if args.json_schema:
        print(json.dumps(tree_schema(nodes), indent=2))
    elif args.type:
        print(describe_node(args.type, nodes, plugins))
    else:
        print(node_table(nodes, plugins))
        print()
        print(plugin_table(plugins))
    return 0


# --- trrg-tree -----------------------------------------------------------------------
@_guarded
def tree_main(argv: Sequence[str] | None = None) -> int:
    from trrg_bt.hooks.manager import load_plugins
    from trrg_bt.runtime.launch import load_tree
    from trrg_bt.tools import display

    parser = _Parser(prog="trrg-tree", description="Print a tree file's tree.")
    parser.add_argument("tree", help="tree file")
    parser.add_argument(
        "--format",
        choices=("text", "dot", "btcpp"),
        default="text",
        help="text (default), Graphviz DOT, or BehaviorTree.CPP v4 XML (for Groot2)",
    )
    parser.add_argument("--dot", action="store_true", help="same as --format dot")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    args = parser.parse_args(argv)
    chosen = "dot" if args.dot else args.format
    path, plugins = _existing_file(args.tree), load_plugins()
    if chosen == "btcpp":
        from trrg_bt.runtime.launch import catalogue
        from trrg_bt.tree.btcpp import to_xml
        from trrg_bt.tree.loader import load

        if args.set:
            raise UsageError("--set changes a run's values; the XML keeps the file's own")
        nodes = catalogue(plugins)
        print(to_xml(load(path, nodes), nodes), end="")
        return 0
    tree = load_tree(path, plugins, parse_set(args.set))
    print(display.render_dot(tree) if chosen == "dot" else display.render_tree(tree))
    return 0


@_guarded
def calibrate_main(argv: Sequence[str] | None = None) -> int:
    """trrg-calibrate: run the tactile sensors' calibration procedures, write their files."""
    from trrg_bt.hooks.manager import load_plugins
    from trrg_bt.runtime.launch import default_backend

    stages = ("camera", "reference", "photometric")
    parser = _Parser(
        prog="trrg-calibrate",
        description="Calibrate the roller sensors: camera (checkerboard views), reference"
        " (slow roll, nothing in contact), photometric (ball presses: colour-to-gradient"
        " model and gel stiffness). Each stage reads the files of the ones before it. On the"
        " real hand (--backend hardware) a person at the hand is asked, on this terminal, to"
        " present the checkerboard, clear the rollers and place the calibration ball.",
    )
    parser.add_argument("stage", choices=[*stages, "all"], help="what to calibrate")
    parser.add_argument("--backend", help="backend whose sensors to calibrate (default: sim)")
    parser.add_argument(
        "--dir",
        type=Path,
        help="calibration root (default: the hardware file's calibration.dir, else"
        " $TRRG_BT_CALIBRATION_DIR or the cache)",
    )
    parser.add_argument(
        "--hardware",
        metavar="FILE",
        help="the hand's hardware file, for --backend hardware (docs/hardware.md)",
    )
    parser.add_argument(
        "--answers-on-stdin",
        action="store_true",
        help="(--backend hardware) stdin is not a terminal but the prompts are answered"
        " on it (by a script that does what they ask)",
    )
    args = parser.parse_args(argv)
    plugins = load_plugins()
    name = args.backend or default_backend(plugins)
    if name not in plugins.backends:
        known = ", ".join(plugins.backends.names())
        raise UsageError(f"backend '{name}' is not installed (installed: {known})")
    backend_cls = plugins.backends[name]
    if backend_cls.tactile_sensor != "tactile":
        raise UsageError(f"backend '{name}' has no tactile cameras to calibrate")
    chosen = stages if args.stage == "all" else (args.stage,)
    if not backend_cls.uses_scenes:
        return _calibrate_with_person(name, plugins, chosen, args)
    from trrg_bt.runtime.launch import scene_opener
    from trrg_bt.sensors.calibration.directory import CalibrationMissing
    from trrg_bt.sensors.calibration.procedures import ProcedureError
    from trrg_bt.sensors.calibration.stages import SceneProcedures, calibrate

    probe = scene_opener(name, plugins)("empty", 0)
    try:
        ids = {f: probe.sensor_id(f) for f in ("A", "B")}
    finally:
        probe.close()
    try:
        dirs = calibrate(SceneProcedures(scene_opener(name, plugins)), name, ids, chosen, args.dir)
    except (CalibrationMissing, ProcedureError) as error:
        raise UsageError(str(error)) from None
    for finger, directory in dirs.items():
        print(f"{finger}: {directory}")
    return 0


def _calibrate_with_person(name: str, plugins, chosen: tuple[str, ...], args) -> int:
    """The stages on a backend of the real world: a person at the hand does what the
    calibration scenes do (sensors/calibration/guided.py), asked on this terminal. Faults
    and Ctrl-C end in the safe stop (exit 3)."""
    from trrg_bt.errors import DriverFault, StartupError
    from trrg_bt.runtime.launch import make_backend
    from trrg_bt.runtime.safe_stop import safe_stop
    from trrg_bt.sensors.calibration.directory import CalibrationMissing
    from trrg_bt.sensors.calibration.guided import GuidedProcedures
    from trrg_bt.sensors.calibration.procedures import ProcedureError
    from trrg_bt.sensors.calibration.stages import calibrate, check_inputs
    from trrg_bt.tools.terminal_person import TerminalPerson

    if args.hardware is None:
        raise UsageError(
            f"calibrating on --backend {name} needs the hand's hardware file: --hardware FILE"
            " (docs/hardware.md)"
        )
    hardware_file = Path(args.hardware)
    if not hardware_file.is_file():
        raise UsageError(f"hardware file '{args.hardware}' not found")
    if not sys.stdin.isatty() and not args.answers_on_stdin:
        raise UsageError(
            "calibrating the real hand needs a person at it, answering on this terminal"
            " (presenting the checkerboard, clearing the rollers, placing the calibration"
            " ball), but stdin is not a terminal: run it in one, or give --answers-on-stdin"
            " if a script answers the prompts"
        )
    backend = make_backend(plugins, name, None, 0, 100.0, hardware_file)
    ids = {f: backend.sensor_id(f) for f in ("A", "B")}
    root = args.dir or backend.calibration_root()
    try:
        check_inputs(name, ids, chosen, root)
    except CalibrationMissing as error:
        raise UsageError(str(error)) from None
    measure = GuidedProcedures(backend, TerminalPerson())
    try:
        try:
            measure.start(hand=chosen != ("camera",))  # a camera alone: nothing else powered
        except StartupError as error:
            print(f"FAULT (exit code {EXIT_FAULT})", file=sys.stderr)
            print(f"  message:   start-up check failed: {error}", file=sys.stderr)
            return EXIT_FAULT
        try:
            dirs = calibrate(measure, name, ids, chosen, root)
        except (CalibrationMissing, ProcedureError) as error:
            raise UsageError(str(error)) from None
        except DriverFault as fault:
            print(f"FAULT (exit code {EXIT_FAULT})", file=sys.stderr)
            print(f"  message:   driver fault: {fault}", file=sys.stderr)
            return EXIT_FAULT
    finally:
        measure.stop()
        for problem in safe_stop(backend.devices) if measure.hand_live else []:
            print(f"  safe stop: {problem}", file=sys.stderr)
        backend.close()
    for finger, directory in dirs.items():
        print(f"{finger}: {directory}")
    return 0
