"""Wire a run together: plugins, tree, backend, scene, sensors, observers.

The CLI and tests both start runs through here, so they cannot drift apart.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from trrg_bt.errors import UsageError, did_you_mean
from trrg_bt.hal.backend import Backend, BackendOptions
from trrg_bt.hal.sensor import OpenScene, Sensor
from trrg_bt.hal.tactile_frame import tactile_key
from trrg_bt.hand_model.limits import FINGERS
from trrg_bt.hooks.manager import Plugins, load_plugins
from trrg_bt.runtime.runner import RunConfig, RunObserver, RunResult, run_tree
from trrg_bt.tree.builder import BuiltTree, build
from trrg_bt.tree.document import Catalogue
from trrg_bt.tree.loader import load
from trrg_bt.tree.node import Action

TACTILE_PREFIX = tactile_key("")

# The simulator is the default once it is installed; until then the mock backend.
DEFAULT_BACKENDS = ("sim", "mock")


@dataclass
class LaunchOptions:
    tree: Path
    backend: str | None = None
    scene: str | None = None
    seed: int = 0
    rate_hz: float = 100.0
    timeout_s: float | None = None
    max_ticks: int | None = None
    sets: Mapping[str, Any] = field(default_factory=dict)
    hardware_file: Path | None = None
    tick_budget_s: float | None = None  # RunConfig.tick_budget_s
    # A simulated run is on the imperfect hand its seed draws, with the scene's pushes on
    # the object (docs/simulator.md): the trees are tuned there; the nominal hand, exact
    # kinematics, is asked for.
    ideal_hand: bool = False  # a simulated hand without its build's drawn errors
    undisturbed: bool = False  # a simulated scene without its pushes on the object
    hand_errors: tuple[str, ...] | None = None  # of the drawn errors, keep only these


def catalogue(plugins: Plugins, extra_nodes: Iterable[type] = ()) -> Catalogue:
    """The node types trees may use: the plugins' and `extra_nodes` (tests add theirs)."""
    leaves = {name: plugins.nodes[name] for name in plugins.nodes}
    leaves.update({cls.type_name: cls for cls in extra_nodes})
    return Catalogue(leaves)


def load_tree(path: Path, plugins: Plugins, sets: Mapping[str, Any] | None = None) -> BuiltTree:
    """Load, validate and build a tree file (raises TreeErrors)."""
    nodes = catalogue(plugins)
    return build(load(path, nodes), nodes, sets)


def default_backend(plugins: Plugins) -> str:
    for name in DEFAULT_BACKENDS:
        if name in plugins.backends:
            return name
    if plugins.backends.names():
        return plugins.backends.names()[0]
    raise UsageError("no backend is installed (is a plugin disabled?)")


def make_backend(
    plugins: Plugins,
    name: str | None,
    scene: str | None,
    seed: int,
    rate_hz: float,
    hardware_file: Path | None = None,
    ideal_hand: bool = False,
    undisturbed: bool = False,
    hand_errors: tuple[str, ...] | None = None,
    **overrides: Any,
) -> Backend:
    """The backend `name` (or the default) set up with `scene` built from `seed`.

    `overrides` replace fields of the scene's config (tests use this to script signals
    or inject faults). A backend of the real world takes no scene (a tree's `scene:` is
    for simulated runs) and reads its devices from `hardware_file`. A simulated scene has
    the imperfect hand its seed draws and its pokes; `ideal_hand` builds it on the nominal
    hand and `undisturbed` leaves its pokes out (`scene_variant`); `hand_errors` keeps only
    the named errors of the drawn build.
    """
    name = name or default_backend(plugins)
    if name not in plugins.backends:
        hint = did_you_mean(name, plugins.backends)
        known = ", ".join(plugins.backends.names())
        raise UsageError(f"unknown backend '{name}'{hint}; installed: {known}")
    backend_cls = plugins.backends[name]
    scene = (scene or backend_cls.default_scene) if backend_cls.uses_scenes else None
    config = None
    if scene is not None:
        if scene not in plugins.scenes:
            hint = did_you_mean(scene, plugins.scenes)
            known = ", ".join(plugins.scenes.names()) or "none"
            raise UsageError(f"unknown scene '{scene}'{hint}; installed: {known}")
        try:
            config = plugins.scenes[scene].build(name, seed)
        except KeyError as error:
            raise UsageError(str(error.args[0])) from None
        try:
            config = scene_variant(config, ideal_hand, undisturbed, hand_errors)
        except ValueError as error:
            raise UsageError(f"--hand-errors: {error}") from None
        if overrides:
            config = dataclasses.replace(config, **overrides)
    elif overrides:
        raise ValueError("config overrides need a scene to override")
    elif ideal_hand or hand_errors is not None:
        flag = "--ideal-hand" if ideal_hand else "--hand-errors"
        raise UsageError(f"{flag} is for a simulated hand; backend '{name}' is a real one")
    return backend_cls(
        BackendOptions(
            seed=seed,
            scene=scene,
            scene_config=config,
            rate_hz=rate_hz,
            hardware_file=hardware_file,
        )
    )


def scene_variant(
    config: Any, ideal_hand: bool, undisturbed: bool, hand_errors: tuple[str, ...] | None = None
) -> Any:
    """A scene's config on the nominal hand (or one with only `hand_errors` of its build's)
    and without its pokes, as asked.

    A simulated backend whose scenes draw a hand's build errors and pushes per seed (the
    simulator's) gives its configs `ideal_hand()`, `keeping_errors()` and `undisturbed()`;
    a backend whose configs have none (the mock) has an exact hand and no pokes already.
    """
    if ideal_hand and hasattr(config, "ideal_hand"):
        config = config.ideal_hand()
    elif hand_errors is not None and hasattr(config, "keeping_errors"):
        config = config.keeping_errors(hand_errors)
    if undisturbed and hasattr(config, "undisturbed"):
        config = config.undisturbed()
    return config


def hand_build(backend: Backend) -> dict[str, Any] | None:
    """The run's simulated hand as built (its drawn errors) and the scene's pokes, for the
    run's header and trial results; None for a backend that draws neither."""
    record = getattr(backend.options.scene_config, "build_record", None)
    return record() if callable(record) else None


def reads_tactile(tree: BuiltTree) -> bool:
    """Whether any node of `tree` reads TactileFrames (a port on `/tactile/...`)."""
    return any(
        (port.default_key or "").startswith(TACTILE_PREFIX)
        for node in tree.nodes
        for port in getattr(node.behaviour, "inputs", ())
    )


def make_sensors(plugins: Plugins, backend: Backend, tree: BuiltTree | None = None) -> list[Sensor]:
    """One tactile sensor per finger, of the type the backend asks for; none if `tree` is
    given and reads no TactileFrames (the simulator's cameras and the perception pipeline
    then cost nothing).

    A backend that can calibrate its own sensors (the simulator) has them calibrated here
    first if they are not, once: the files are kept for the next runs. Elsewhere a missing
    calibration stops the run in the sensor's constructor, naming the command to run.
    """
    kind = backend.tactile_sensor
    if kind is None or (tree is not None and not reads_tactile(tree)):
        return []
    if kind not in plugins.sensors:
        raise UsageError(f"backend '{backend.name}' needs sensor type '{kind}', not installed")
    sensor_type = plugins.sensors[kind]
    if backend.self_calibrating and not sensor_type.calibrated(backend):
        sensor_type.calibrate(backend, scene_opener(backend.name, plugins))
    return [sensor_type(backend, finger) for finger in FINGERS]


def scene_opener(backend_name: str, plugins: Plugins | None = None) -> OpenScene:
    """Opens scenes on fresh, started backends of the kind `backend_name` names (the
    calibration procedures' scenes), made as `make_backend` makes a run's."""
    plugins = plugins or load_plugins()

    def open_scene(scene: str, seed: int) -> Backend:
        backend = make_backend(plugins, backend_name, scene, seed, 100.0)
        backend.start()
        return backend

    return open_scene


def node_plugins(plugins: Plugins) -> dict[str, str]:
    """Node type -> the plugin that registered it, for the run's fault messages."""
    return {entry.name: entry.plugin for entry in plugins.nodes.entries()}


def can_time_out(tree: BuiltTree) -> bool:
    """Whether anything in `tree` bounds its run: a `timeout` decorator, or a node whose
    `timeout_s` is not null, given or by default (a blackboard-bound one counts)."""
    for node in tree.nodes:
        if node.type_name == "timeout":
            return True
        behaviour = node.behaviour
        if not isinstance(behaviour, Action):
            continue
        spec = next((s for s in behaviour.param_specs() if s.name == "timeout_s"), None)
        if spec is None:
            continue
        if "timeout_s" in behaviour.bound_params:
            return True
        default = None if spec.required else spec.default
        if behaviour.literal_params.get("timeout_s", default) is not None:
            return True
    return False


def unbounded_run_warning(tree: BuiltTree, backend: Backend, options: LaunchOptions) -> str | None:
    """One line when the run may never end and nobody is watching it in real time: no
    --timeout-s, no tick limit, nothing in the tree that times out, a simulated backend."""
    if options.timeout_s is not None or options.max_ticks is not None or backend.realtime:
        return None
    if can_time_out(tree):
        return None
    name = tree.nodes[0].path if tree.nodes else "the tree"
    return (
        f"nothing in tree '{name}' times out (no timeout decorator, no node with a timeout_s)"
        f" and backend '{backend.name}' is simulated: the run may never end; bound it with"
        " --timeout-s"
    )


def make_controllers(plugins: Plugins) -> dict[str, Any]:
    """The run context's controllers: every registered one by name (a replacement in place
    of what it replaced)."""
    return {name: plugins.controllers[name] for name in plugins.controllers}


def launch(
    options: LaunchOptions,
    observers: Iterable[RunObserver] = (),
    plugins: Plugins | None = None,
    warn: Callable[[str], None] | None = None,
) -> RunResult:
    """Load the tree, set up the backend and run; bad input raises before anything moves.

    `warn` is given the one-line warning of a run that may never end (trrg-run prints it).
    """
    plugins = plugins or load_plugins()
    tree = load_tree(options.tree, plugins, options.sets)
    backend = make_backend(
        plugins,
        options.backend,
        options.scene or tree.scene,
        options.seed,
        options.rate_hz,
        options.hardware_file,
        ideal_hand=options.ideal_hand,
        undisturbed=options.undisturbed,
        hand_errors=options.hand_errors,
    )
    warning = unbounded_run_warning(tree, backend, options)
    if warning is not None and warn is not None:
        warn(warning)
    sensors = make_sensors(plugins, backend, tree)
    config = RunConfig(options.rate_hz, options.timeout_s, options.max_ticks, options.tick_budget_s)
    return run_tree(
        tree,
        backend,
        sensors,
        config,
        observers,
        make_controllers(plugins),
        node_plugins=node_plugins(plugins),
    )
