"""Tick overhead: a 50-node tree loaded from YAML and run by trrg_bt, vs the same tree in py_trees.

Both trees have the same structure and the same leaf classes, and both tick on the mock
backend with its mock tactile sensors, so the ratio of their time per tick is what the
framework costs on top of py_trees:

- ours: YAML text -> `trrg_bt.launch.load_tree` -> `trrg_bt.runner.run_tree` with
  `RunConfig(max_ticks=N)` and no observers. The whole `run_tree` call is timed, so its
  per-run set-up and safe stop count against us.
- baseline: the tree built by hand from py_trees composites and decorators and the same
  leaf classes, ticked by the loop a py_trees user would write: read the hand, publish
  /hand/state and /arm/state, poll the sensors, `root.tick_once()`, write the hand,
  step the backend. Only the loop is timed.

Targets (from the issue): ours/baseline time per tick <= 1.2, and >= 2,000 ticks/s for
ours on one core. The benchmark reports; it exits 0 whatever the numbers (1 on an error).
If a target is missed, or with --profile, it profiles both runs with cProfile and shows
where the extra time goes.

    .venv/bin/python bench/tick_overhead.py [--ticks N] [--repeats R] [--scene card_deck]
"""

from __future__ import annotations

import argparse
import cProfile
import datetime
import gc
import os
import platform
import pstats
import statistics
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from importlib.metadata import version
from pathlib import Path

import py_trees
from py_trees.common import ParallelPolicy, Status

from trrg_bt.blackboard import Blackboard
from trrg_bt.context import RunContext
from trrg_bt.launch import load_tree, make_backend, make_sensors
from trrg_bt.node import Action
from trrg_bt.plugin_manager import Plugins, load_plugins
from trrg_bt.plugins.rolling import Roll
from trrg_bt.plugins.tactile_events import ContactDetected, WatchShearTransient
from trrg_bt.plugins.timing import Wait
from trrg_bt.runner import ARM_STATE_KEY, HAND_STATE_KEY, Run, RunConfig, RunResult, run_tree

N_NODES = 50
BACKEND = "mock"
RATE_HZ = 100.0
SEED = 0
TARGET_RATIO = 1.2
TARGET_TICKS_PER_S = 2000.0
FOREVER_S = 1_000_000.0  # a wait that outlasts any benchmark run

# Four guard blocks of 9 nodes, one shear watch of 8, one idle block of 4, the root and a
# roll: 1 + 1 + 36 + 8 + 4 = 50. Every block turns both SUCCESS and FAILURE of its
# conditions into RUNNING, so the root parallel runs for as long as the roll (for ever).
GUARD_FINGERS = (("A", "B"), ("B", "A"), ("A", "B"), ("B", "A"))


# --- the tree, as YAML ----------------------------------------------------------------------


def tree_yaml() -> str:
    """The benchmark tree in the trrg_bt tree format."""
    guards = "".join(
        f"""
        - success_is_running:
            name: guard_{i}
            child:
              reactive_selector:
                children:
                  - reactive_sequence:
                      children:
                        - inverter:
                            child: {{contact_detected: {{finger: {first}}}}}
                        - inverter:
                            child: {{contact_detected: {{finger: {second}, min_force_n: 0.5}}}}
                        - contact_detected: {{finger: {first}, min_force_n: 30.0}}
                  - wait: {{duration_s: {FOREVER_S:.1f}}}"""
        for i, (first, second) in enumerate(GUARD_FINGERS, start=1)
    )
    return f"""\
version: 1
main: bench
description: tick-overhead benchmark tree ({N_NODES} nodes), never finishes on its own
trees:
  bench:
    parallel:
      policy: success_on_all
      children:
        - roll: {{finger: both, speed_rad_s: 2.0, opposite: true}}{guards}
        - success_is_running:
            name: shear_watch
            child:
              reactive_sequence:
                children:
                  - failure_is_success:
                      child:
                        reactive_selector:
                          children:
                            - contact_detected: {{finger: A, min_force_n: 2.0}}
                            - inverter:
                                child: {{contact_detected: {{finger: B}}}}
                  - watch_shear_transient: {{finger: B, threshold_n_s: 20.0}}
        - success_is_running:
            name: idle
            child:
              reactive_selector:
                children:
                  - contact_detected: {{finger: B, min_force_n: 1.0}}
                  - wait: {{duration_s: {FOREVER_S:.1f}}}
"""


# --- the same tree, by hand in py_trees -----------------------------------------------------


def _ports(cls: type[Action]) -> dict[str, str]:
    """A leaf's ports bound to their default keys, as the builder binds them in the main tree."""
    return {p.name: p.default_key or "/" + p.name for p in (*cls.inputs, *cls.outputs)}


def _contact(finger: str, min_force_n: float | None = None) -> ContactDetected:
    params: dict[str, object] = {"finger": finger}
    if min_force_n is not None:
        params["min_force_n"] = min_force_n
    return ContactDetected("contact_detected", params=params, ports=_ports(ContactDetected))


def _wait() -> Wait:
    return Wait("wait", params={"duration_s": FOREVER_S}, ports=_ports(Wait))


def hand_built_tree() -> py_trees.behaviour.Behaviour:
    """The tree of `tree_yaml()`, written the way a py_trees user would write it."""
    composites, decorators = py_trees.composites, py_trees.decorators
    children: list[py_trees.behaviour.Behaviour] = [
        Roll(
            "roll",
            params={"finger": "both", "speed_rad_s": 2.0, "opposite": True},
            ports=_ports(Roll),
        )
    ]
    for i, (first, second) in enumerate(GUARD_FINGERS, start=1):
        checks = composites.Sequence(
            "reactive_sequence",
            memory=False,
            children=[
                decorators.Inverter("inverter", _contact(first)),
                decorators.Inverter("inverter_2", _contact(second, 0.5)),
                _contact(first, 30.0),
            ],
        )
        fallback = composites.Selector(
            "reactive_selector", memory=False, children=[checks, _wait()]
        )
        children.append(decorators.SuccessIsRunning(f"guard_{i}", fallback))
    either = composites.Selector(
        "reactive_selector",
        memory=False,
        children=[_contact("A", 2.0), decorators.Inverter("inverter", _contact("B"))],
    )
    watch = WatchShearTransient(
        "watch_shear_transient",
        params={"finger": "B", "threshold_n_s": 20.0},
        ports=_ports(WatchShearTransient),
    )
    shear = composites.Sequence(
        "reactive_sequence",
        memory=False,
        children=[decorators.FailureIsSuccess("failure_is_success", either), watch],
    )
    children.append(decorators.SuccessIsRunning("shear_watch", shear))
    idle = composites.Selector(
        "reactive_selector", memory=False, children=[_contact("B", 1.0), _wait()]
    )
    children.append(decorators.SuccessIsRunning("idle", idle))
    return composites.Parallel(
        "bench", policy=ParallelPolicy.SuccessOnAll(synchronise=True), children=children
    )


def preorder(node: py_trees.behaviour.Behaviour) -> Iterator[py_trees.behaviour.Behaviour]:
    yield node
    for child in node.children:
        yield from preorder(child)


# --- the loops -----------------------------------------------------------------------------


@dataclass(frozen=True)
class Timing:
    """One timed run: wall time (perf_counter, what the targets are judged on) and the CPU
    time of this process over the same span, which other processes on the core do not
    inflate."""

    wall_s: float
    cpu_s: float


class _Stopwatch:
    def start(self) -> None:
        self._cpu = time.process_time()
        self._wall = time.perf_counter()

    def stop(self) -> Timing:
        wall_s = time.perf_counter() - self._wall
        return Timing(wall_s, time.process_time() - self._cpu)


def _backend_and_sensors(plugins: Plugins, scene: str | None):
    backend = make_backend(plugins, BACKEND, scene, SEED, RATE_HZ)
    return backend, make_sensors(plugins, backend)


def run_ours(
    plugins: Plugins,
    tree_file: Path,
    scene: str | None,
    ticks: int,
    observers: tuple = (),
    profiler: cProfile.Profile | None = None,
) -> Timing:
    """One `run_tree` call of `ticks` ticks (its set-up and safe stop included)."""
    tree = load_tree(tree_file, plugins)
    if len(tree.nodes) != N_NODES:
        raise RuntimeError(f"the YAML tree has {len(tree.nodes)} nodes, not {N_NODES}")
    backend, sensors = _backend_and_sensors(plugins, scene)
    config = RunConfig(rate_hz=RATE_HZ, max_ticks=ticks)
    controllers = {name: plugins.controllers[name] for name in plugins.controllers}
    gc.collect()
    watch = _Stopwatch()
    if profiler is not None:
        profiler.enable()
    watch.start()
    result = run_tree(tree, backend, sensors, config, observers, controllers)
    elapsed = watch.stop()
    if profiler is not None:
        profiler.disable()
    expected = f"stopped after {ticks} ticks"
    if result.outcome != "timeout" or result.ticks != ticks or result.message != expected:
        raise RuntimeError(
            f"the trrg_bt run ended early or badly: {result.outcome} after {result.ticks}"
            f" ticks: {result.message}"
        )
    return elapsed


def run_baseline(
    plugins: Plugins,
    scene: str | None,
    ticks: int,
    tick_and_record: Callable[[py_trees.behaviour.Behaviour], object] | None = None,
    profiler: cProfile.Profile | None = None,
) -> Timing:
    """`ticks` ticks of the hand-built tree in a minimal py_trees loop.

    The equivalence check passes `tick_and_record(root)` to tick and record in one.
    """
    root = hand_built_tree()
    tick = root.tick_once
    if tick_and_record is not None:
        tick = lambda: tick_and_record(root)  # noqa: E731
    backend, sensors = _backend_and_sensors(plugins, scene)
    devices = backend.devices
    hand, arm, clock = devices.hand, devices.arm, devices.clock
    blackboard = Blackboard()
    context = RunContext(devices, blackboard, RATE_HZ)
    dt_s = 1.0 / RATE_HZ
    backend.start()
    for node in preorder(root):
        node.setup(context=context)
    gc.collect()
    watch = _Stopwatch()
    if profiler is not None:
        profiler.enable()
    watch.start()
    for _ in range(ticks):
        blackboard.set(HAND_STATE_KEY, hand.read())
        blackboard.set(ARM_STATE_KEY, arm.read())
        now_s = clock.now_s()
        for sensor in sensors:
            value = sensor.poll(now_s)
            if value is not None:
                blackboard.set(sensor.key, value)
        tick()  # root.tick_once()
        hand.write()
        backend.step(dt_s)
    elapsed = watch.stop()
    if profiler is not None:
        profiler.disable()
    status = root.status
    root.stop(Status.INVALID)
    for sensor in sensors:
        sensor.close()
    backend.close()
    if status != Status.RUNNING:
        raise RuntimeError(f"the hand-built tree finished early ({status.name})")
    return elapsed


_DUMMIES = {
    Status.RUNNING: py_trees.behaviours.Running,
    Status.SUCCESS: py_trees.behaviours.Success,
    Status.FAILURE: py_trees.behaviours.Failure,
    Status.INVALID: py_trees.behaviours.Failure,
}


def floor_tree(statuses: list[Status]) -> py_trees.behaviour.Behaviour:
    """The hand-built tree with each leaf swapped for a py_trees dummy that returns the status
    the real leaf had (`statuses`, in pre-order): what py_trees alone costs for this shape."""
    root = hand_built_tree()
    for node, status in zip(list(preorder(root)), statuses, strict=True):
        if not isinstance(node, Action):
            continue
        dummy = _DUMMIES[status](node.name)
        parent = node.parent
        if isinstance(parent, py_trees.decorators.Decorator):
            parent.decorated = dummy
            parent.children = [dummy]
        else:
            parent.children[parent.children.index(node)] = dummy
        dummy.parent = parent
    return root


def run_floor(statuses: list[Status], ticks: int) -> Timing:
    """`ticks` bare `tick_once()` calls of `floor_tree` (no backend, no sensors)."""
    root = floor_tree(statuses)
    gc.collect()
    watch = _Stopwatch()
    watch.start()
    for _ in range(ticks):
        root.tick_once()
    return watch.stop()


# --- checks that the two do the same work ---------------------------------------------------


def _shape(nodes: list[py_trees.behaviour.Behaviour]) -> list[tuple[str, str]]:
    return [(type(n).__qualname__, n.name) for n in nodes]


class _StatusTrace:
    """Observer recording every node's status after each tick (for the check, not timed)."""

    def __init__(self) -> None:
        self.ticks: list[list[Status]] = []
        self.shape: list[tuple[str, str]] = []

    def on_start(self, run: Run) -> None:
        self.shape = _shape([n.behaviour for n in run.tree.nodes])

    def on_tick(self, run: Run) -> None:
        self.ticks.append([n.behaviour.status for n in run.tree.nodes])

    def on_end(self, run: Run, result: RunResult) -> None:
        pass


def check_equivalent(
    plugins: Plugins, tree_file: Path, scene: str | None, ticks: int
) -> tuple[int, list[Status]]:
    """Same node classes and names in the same order, and the same statuses tick by tick.

    Returns how many nodes are ticked on the last tick, and every node's status then.
    """
    trace = _StatusTrace()
    run_ours(plugins, tree_file, scene, ticks, observers=(trace,))
    if _shape(list(preorder(hand_built_tree()))) != trace.shape:
        raise RuntimeError("the hand-built tree differs from the YAML tree in structure")
    recorded: list[list[Status]] = []
    ticked: list[int] = []

    def record(root: py_trees.behaviour.Behaviour) -> None:
        ticked.append(len({id(node) for node in root.tick()}))  # each ticked node yields once
        recorded.append([node.status for node in preorder(root)])

    run_baseline(plugins, scene, ticks, tick_and_record=record)
    for tick, (ours, theirs) in enumerate(zip(trace.ticks, recorded, strict=True), 1):
        if ours != theirs:
            raise RuntimeError(f"node statuses differ between the two runs at tick {tick}")
    return ticked[-1], recorded[-1]


# --- measurement ----------------------------------------------------------------------------


def _load() -> str:
    try:
        return f"{os.getloadavg()[0]:.2f}"
    except OSError:
        return "unknown"


def pin_to_one_core() -> str:
    if not hasattr(os, "sched_setaffinity"):
        return "not pinned (no sched_setaffinity on this platform)"
    try:
        os.sched_setaffinity(0, {0})
    except OSError as error:
        return f"not pinned ({error})"
    return "pinned to CPU 0"


def measure(
    plugins: Plugins, tree_file: Path, scene: str | None, statuses: list[Status], args
) -> dict[str, list[Timing]]:
    """Every timed run of each loop; repetitions interleaved, the order alternating."""
    run_ours(plugins, tree_file, scene, args.warmup)
    run_baseline(plugins, scene, args.warmup)
    run_floor(statuses, args.warmup)
    times: dict[str, list[Timing]] = {"ours": [], "baseline": [], "floor": []}
    for rep in range(args.repeats):
        order = ("ours", "baseline") if rep % 2 == 0 else ("baseline", "ours")
        for which in order:
            if which == "ours":
                times[which].append(run_ours(plugins, tree_file, scene, args.ticks))
            else:
                times[which].append(run_baseline(plugins, scene, args.ticks))
        times["floor"].append(run_floor(statuses, args.ticks))
    return times


# --- profile --------------------------------------------------------------------------------

_OTHER = "stdlib and builtins"
_CATEGORIES = (
    ("trrg_bt core", "/trrg_bt/"),
    ("leaf nodes (plugins/)", "/plugins/"),
    ("mock backend and sensor", "/drivers/"),
    ("mock backend and sensor", "/sensors/"),
    ("py_trees", "/py_trees/"),
)

# Known hotspots in our own code and what would make them cheaper (shown when they show up).
HINTS = {
    ("node.py", "port_key"): (
        "Action.port_key formats '/tactile/{finger}' with dataclasses.asdict(self.params) (a"
        " recursive deep copy) on every read()/write(): resolve each port's key once when the"
        " params are known (__init__ for literal params, initialise() for bound ones) and"
        " keep a port -> key dict; read() is then one dict lookup."
    ),
    ("runner.py", "_publish_inputs"): (
        "_publish_inputs reaches hand, arm and clock through RunContext properties every tick;"
        " binding them to locals once per run saves about 1 us per tick (small)."
    ),
    ("blackboard.py", "set"): (
        "the runner writes /hand/command to the blackboard every tick (one Blackboard.set"
        " with its version count); cheap, and only worth skipping if nothing records it."
    ),
}


def _category(filename: str) -> str:
    path = filename.replace(os.sep, "/")
    for name, marker in _CATEGORIES:
        if marker in path:
            return name
    return _OTHER


Key = tuple[str, int, str]


def _owners(stats: dict, key: Key, memo: dict, active: set) -> dict[Key, float]:
    """The project functions (ours, py_trees, mock) on whose behalf stdlib `key` ran, as
    fractions of its own time, following callers up through other stdlib functions."""
    if _category(key[0]) != _OTHER:
        return {key: 1.0}
    if key in memo:
        return memo[key]
    if key in active or key not in stats:
        return {}
    active.add(key)
    callers = stats[key][4]
    weights = {caller: value[2] for caller, value in callers.items()}  # own time per caller
    total = sum(weights.values())
    if total <= 0:
        weights = {caller: value[0] for caller, value in callers.items()}  # call counts
        total = sum(weights.values()) or 1
    owners: dict[Key, float] = {}
    for caller, weight in weights.items():
        for owner, share in _owners(stats, caller, memo, active).items():
            owners[owner] = owners.get(owner, 0.0) + share * weight / total
    active.discard(key)
    memo[key] = owners
    return owners


def _own_time_us(profiler: cProfile.Profile, ticks: int) -> dict[Key, float]:
    """Microseconds per tick spent in each project function, counting the stdlib and
    builtin calls it makes (dataclasses.asdict, f-string formatting...) as its own."""
    stats = pstats.Stats(profiler).stats  # type: ignore[attr-defined]
    memo: dict = {}
    times: dict[Key, float] = {}
    for key, value in stats.items():
        owners = _owners(stats, key, memo, set()) or {("~", 0, "(unattributed)"): 1.0}
        for owner, share in owners.items():
            times[owner] = times.get(owner, 0.0) + value[2] * share / ticks * 1e6
    return times


def _calls(profiler: cProfile.Profile) -> dict[Key, int]:
    return {key: value[1] for key, value in pstats.Stats(profiler).stats.items()}  # type: ignore[attr-defined]


def _label(key: Key) -> str:
    file, line, func = key
    path = file.replace(os.sep, "/")
    for marker in ("/trrg_bt/", "/plugins/", "/drivers/", "/sensors/", "/py_trees/"):
        if marker in path:
            return f"{marker.strip('/')}/{path.split(marker, 1)[1]}:{line} {func}"
    return func if file == "~" else f"{Path(file).name}:{line} {func}"


def profile_report(
    plugins: Plugins,
    tree_file: Path,
    scene: str | None,
    ticks: int,
    cpu_us: dict[str, float],
) -> None:
    """Where the time of a tick goes, ours next to the baseline.

    Profiled times are scaled to the measured CPU time per tick (`cpu_us`), since cProfile
    slows every call down: read the figures as estimates, the shares as measured.
    """
    # CPU time as the profiler's clock, so other processes on the core do not skew it.
    ours_profiler = cProfile.Profile(time.process_time)
    base_profiler = cProfile.Profile(time.process_time)
    run_ours(plugins, tree_file, scene, ticks, profiler=ours_profiler)
    run_baseline(plugins, scene, ticks, profiler=base_profiler)
    ours, base = _own_time_us(ours_profiler, ticks), _own_time_us(base_profiler, ticks)
    ours_calls, base_calls = _calls(ours_profiler), _calls(base_profiler)
    ours_scale = cpu_us["ours"] / sum(ours.values())
    base_scale = cpu_us["baseline"] / sum(base.values())
    ours = {key: us * ours_scale for key, us in ours.items()}
    base = {key: us * base_scale for key, us in base.items()}

    print(f"\nProfile: cProfile of both tick loops, {ticks} ticks each. Each function's time")
    print("includes the stdlib and builtin calls it makes; us are the profile's shares of")
    print("the measured CPU time per tick.")
    print(f"    {'':26} {'ours us':>8} {'share':>6} {'baseline us':>12} {'share':>6}")
    totals: dict[str, list[float]] = {}
    for table, column in ((ours, 0), (base, 1)):
        for key, us in table.items():
            totals.setdefault(_category(key[0]), [0.0, 0.0])[column] += us
    for name, (a, b) in sorted(totals.items(), key=lambda item: -item[1][0]):
        if max(a, b) < 0.05:
            continue
        print(
            f"    {name:26} {a:8.1f} {a / cpu_us['ours']:6.1%}"
            f" {b:12.1f} {b / cpu_us['baseline']:6.1%}"
        )

    print("  trrg_bt functions that ours calls more often than the baseline (us per tick):")
    extra = {
        key: us - base.get(key, 0.0)
        for key, us in ours.items()
        if _category(key[0]) == "trrg_bt core" and ours_calls[key] > base_calls.get(key, 0)
    }
    for key, us in sorted(extra.items(), key=lambda item: -item[1]):
        if us >= 0.05:
            calls = f"{ours_calls[key] / ticks:g} vs {base_calls.get(key, 0) / ticks:g} calls"
            print(f"    {us:+7.1f}  {_label(key)}  ({calls} per tick)")
    drain = sum(us for key, us in base.items() if key[2] == "tick_once")
    print(
        f"    (run_tree's own time includes draining the root's tick generator, which the"
        f"\n     baseline does inside py_trees' tick_once: {drain:.1f} us there)"
    )

    print("  top functions in ours (Action, Blackboard and HAL methods run in the baseline too,")
    print("  which ticks the same leaves):")
    for key, us in sorted(ours.items(), key=lambda item: -item[1])[:15]:
        print(f"    {us:7.1f} us {us / cpu_us['ours']:6.1%}  {_label(key)}")

    core = {key: us for key, us in ours.items() if _category(key[0]) == "trrg_bt core"}
    hints = [
        text
        for (file, func), text in HINTS.items()
        if any(k[0].endswith(file) and k[2] == func and us >= 1.0 for k, us in core.items())
    ]
    if hints:
        print("  in trrg_bt core (not changed by this benchmark):")
        for text in hints:
            print(f"    - {text}")


# --- main -----------------------------------------------------------------------------------


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ticks", type=int, default=5_000, help="ticks per timed run")
    parser.add_argument("--repeats", type=int, default=7, help="timed runs of each loop")
    parser.add_argument("--warmup", type=int, default=1_000, help="ticks of each warm-up run")
    parser.add_argument("--scene", default="empty", help="mock scene (empty, card_deck, pen)")
    parser.add_argument(
        "--profile", action="store_true", help="profile even when both targets are met"
    )
    parser.add_argument("--no-profile", action="store_true", help="never profile")
    parser.add_argument("--print-yaml", action="store_true", help="print the tree and exit")
    args = parser.parse_args(argv)
    if args.print_yaml:
        print(tree_yaml(), end="")
        return 0
    if min(args.ticks, args.repeats, args.warmup) < 1:
        parser.error("--ticks, --repeats and --warmup must be at least 1")

    pinned = pin_to_one_core()
    plugins = load_plugins()
    for name, cls in (
        ("roll", Roll),
        ("wait", Wait),
        ("contact_detected", ContactDetected),
        ("watch_shear_transient", WatchShearTransient),
    ):
        if plugins.nodes.get(name) is not cls:
            raise RuntimeError(f"node type '{name}' is not {cls.__module__}.{cls.__qualname__}")

    with tempfile.TemporaryDirectory() as tmp:
        tree_file = Path(tmp) / "tick_overhead.yaml"
        tree_file.write_text(tree_yaml(), encoding="utf-8")
        check_ticks = min(args.ticks, 500)
        ticked, statuses = check_equivalent(plugins, tree_file, args.scene, check_ticks)
        setup = run_ours(plugins, tree_file, args.scene, 1)
        times = measure(plugins, tree_file, args.scene, statuses, args)
        wall = {k: statistics.median(t.wall_s for t in v) for k, v in times.items()}
        cpu = {k: statistics.median(t.cpu_s for t in v) for k, v in times.items()}
        ours_rate = args.ticks / wall["ours"]
        ratio = wall["ours"] / wall["baseline"]
        ratio_ok = ratio <= TARGET_RATIO
        rate_ok = ours_rate >= TARGET_TICKS_PER_S

        print(f"Tick overhead: {N_NODES}-node tree, {BACKEND} backend, scene '{args.scene}'")
        print(
            f"  {datetime.date.today().isoformat()}, Python {platform.python_version()},"
            f" py_trees {version('py_trees')}, {platform.machine()}, {os.cpu_count()} CPUs,"
            f" {pinned}, load average {_load()}"
        )
        print(
            f"  {args.ticks} ticks x {args.repeats} repeats, interleaved, after {args.warmup}"
            f" warm-up ticks; {ticked} of {N_NODES} nodes ticked per tick"
        )
        print(f"  the two trees match node for node and status for status over {check_ticks} ticks")
        print()
        print(
            f"  {'':31} {'ticks/s':>8} {'us/tick':>8} {'CPU us/tick':>12}"
            "   all runs (ticks/s, wall)"
        )
        rows = (
            ("trrg_bt: YAML + run_tree", "ours"),
            ("py_trees by hand, same leaves", "baseline"),
            ("py_trees only, dummy leaves *", "floor"),
        )
        for label, key in rows:
            runs = ", ".join(f"{args.ticks / t.wall_s:,.0f}" for t in times[key])
            print(
                f"  {label:31} {args.ticks / wall[key]:8,.0f} {wall[key] / args.ticks * 1e6:8.1f}"
                f" {cpu[key] / args.ticks * 1e6:12.1f}   {runs}"
            )
        print("  (medians; * same shape, py_trees.behaviours leaves returning the same statuses,")
        print("   no backend or sensors: what py_trees itself costs for this tree here)")
        paired = sorted(
            o.wall_s / b.wall_s for o, b in zip(times["ours"], times["baseline"], strict=True)
        )
        print()
        print(
            f"  ratio ours/baseline time per tick: {ratio:.3f}  (target <= {TARGET_RATIO:g})"
            f"  {'PASS' if ratio_ok else 'FAIL'}"
        )
        print(
            f"    paired runs {paired[0]:.3f}..{paired[-1]:.3f};"
            f" by CPU time {cpu['ours'] / cpu['baseline']:.3f}"
        )
        print(
            f"  ours: {ours_rate:,.0f} ticks/s  (target >= {TARGET_TICKS_PER_S:,.0f})"
            f"  {'PASS' if rate_ok else 'FAIL'}"
        )
        print(
            f"  ours is timed over the whole run_tree call: a 1-tick run takes"
            f" {setup.wall_s * 1e3:.2f} ms, {setup.wall_s / wall['ours'] * 100:.2f}% of a timed run"
        )
        busy = max(wall[k] / cpu[k] for k in wall)
        if busy > 1.05:
            print(
                f"  warning: wall time exceeds CPU time by up to {(busy - 1) * 100:.0f}%: other"
                " processes shared the core, so the wall-clock figures are pessimistic"
            )
        if not args.no_profile and (args.profile or not (ratio_ok and rate_ok)):
            cpu_us = {key: cpu[key] / args.ticks * 1e6 for key in cpu}
            profile_report(plugins, tree_file, args.scene, min(args.ticks, 5_000), cpu_us)
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except KeyboardInterrupt:
        sys.exit(130)
