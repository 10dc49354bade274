"""Every hook a trrg-bt plugin can implement.

A plugin is any module or object with functions marked `@trrg_bt.hooks.specs.hookimpl`,
exposed through the `trrg_bt` entry-point group. Each hook receives a registry to fill;
names must be unique across all plugins of a run.

Registering must be cheap: every command loads every plugin, and `trrg-validate` only
reads trees. Backends, sensors, controllers and scorers whose modules import something
heavy (a simulator, OpenCV, scipy) are registered with
`registry.add_lazy("name", "package.module:attribute", doc="one line")`, imported on first
use; node types are classes and scenes `Scene` objects, from modules that import no more
than numpy.
"""

from __future__ import annotations

import pluggy

PROJECT = "trrg_bt"
hookspec = pluggy.HookspecMarker(PROJECT)
hookimpl = pluggy.HookimplMarker(PROJECT)


@hookspec
def trrg_register_nodes(nodes):
    """Add leaf node types: `nodes.add(MyBehaviour)`, a `trrg_bt.tree.node.Action` subclass.

    The class's `type_name` is the key trees use in YAML.
    """


@hookspec
def trrg_register_backends(backends):
    """Add backends: `backends.add("name", BackendClass)`, a `trrg_bt.hal.backend.Backend`.

    `trrg-run --backend name` then selects it.
    """


@hookspec
def trrg_register_sensors(sensors):
    """Add sensor types: `sensors.add("name", factory)`.

    `factory(backend, finger)` returns a `trrg_bt.hal.sensor.Sensor`; a backend names the
    sensor type that reads its tactile cameras in `Backend.tactile_sensor`.
    """


@hookspec
def trrg_register_controllers(controllers):
    """Add controllers: `controllers.add("name", obj)`; behaviours find them in the run
    context (`self.ctx.controllers["name"]`).

    A controller is control law that behaviours call but do not own; the built-in ones,
    `contact_kinematics` and `centring_loop`, and what each must provide are in
    `trrg_bt.plugins.controllers`. `controllers.replace("name", obj)` puts `obj` in place
    of the one another plugin adds under that name, whichever plugin loads first (two
    plugins adding, or two replacing, one name is still an error). A node that needs a
    controller no plugin registers fails at set-up, naming the node and the controller.
    """


@hookspec
def trrg_register_scenes(scenes):
    """Add scenes: `scenes.add("name", trrg_bt.hal.scene.Scene(...))`, chosen by `--scene`
    or a tree file's `scene:` key."""


@hookspec
def trrg_register_scorers(scorers):
    """Add task scorers: `scorers.add("name", factory)`, chosen by `trrg-trials --scorer
    name` or a tree file's `scorer:` key.

    `factory(tree, backend)` returns a `trrg_bt.runtime.scoring.Scorer`, a run observer that
    judges the run from the backend's ground truth and gives a `Verdict`; it raises
    `trrg_bt.errors.UsageError` if the backend has no ground truth it can read (a hardware
    backend) or the scene is not one it can judge.
    """


@hookspec
def trrg_register_experiments(experiments):
    """Add experiments: `experiments.add("name", obj)` (a lower-case name, words joined by
    hyphens), run with `trrg-experiment name`, listed by `trrg-experiment --list`.

    `obj` has a one-line `doc`, `add_arguments(parser)` (its options, on an argparse
    parser) and `run(args, plugins) -> int` (the exit code); the built-in
    `roll-vs-regrasp` in `trrg_bt.tools.experiments.roll_vs_regrasp` is one. An experiment
    typically runs trees over seeds through `trrg_bt.tools.trials` and tabulates what its
    scorers recorded (`Verdict.data`).
    """
