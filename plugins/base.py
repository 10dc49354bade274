"""What the built-in node types share: the inputs the runner publishes, finger choices, run time.

Declared once here so every node names its blackboard inputs and its fingers the same way.
"""

from __future__ import annotations

from typing import Any

from py_trees.common import Status

from trrg_bt.hal.arm import ArmState
from trrg_bt.hal.hand import HandState
from trrg_bt.hal.tactile_frame import TactileFrame
from trrg_bt.hand_model.limits import FINGERS
from trrg_bt.tree.blackboard import ARM_STATE_KEY, HAND_STATE_KEY
from trrg_bt.tree.node import Action, Port

# Comparisons of run time tolerate float rounding of the summed tick periods.
TIME_EPSILON_S = 1e-9

FINGER_CHOICES = ("A", "B", "both")  # for nodes that command one or both fingers
SINGLE_FINGER_CHOICES = FINGERS  # for nodes that read one roller's tactile sensor

HAND_STATE = Port(
    "hand_state", "joint states of both fingers (HandState), published every tick", HAND_STATE_KEY
)
ARM_STATE = Port(
    "arm_state", "TCP pose and motion of the arm (ArmState), every tick", ARM_STATE_KEY
)
TACTILE = Port("tactile", "latest TactileFrame of the finger's roller", "/tactile/{finger}")


class MissingInputError(RuntimeError):
    """A blackboard input the runner always publishes was absent: the node ran outside it."""


def finger_names(choice: str) -> tuple[str, ...]:
    """The fingers a `finger` parameter selects: ("A",), ("B",) or ("A", "B")."""
    return FINGERS if choice == "both" else (choice,)


def finger_label(fingers: tuple[str, ...]) -> str:
    """'finger A' or 'fingers A and B', for feedback messages."""
    return f"finger {fingers[0]}" if len(fingers) == 1 else "fingers " + " and ".join(fingers)


def required_input(node: Action, port: str) -> Any:
    """The value at `port`, or a MissingInputError saying which key was absent."""
    value = node.read(port)
    if value is None:
        raise MissingInputError(
            f"{node.path}: no value at '{node.port_key(port)}' ({port});"
            " run the node through trrg_bt.runtime.runner, which publishes it every tick"
        )
    return value


def hand_state(node: Action) -> HandState:
    """This tick's measured hand state (the node must declare the HAND_STATE input)."""
    return required_input(node, HAND_STATE.name)


def arm_state(node: Action) -> ArmState:
    """This tick's measured arm state (the node must declare the ARM_STATE input)."""
    return required_input(node, ARM_STATE.name)


def fresh_contact(frame: TactileFrame | None) -> bool:
    """Whether `frame` reports a contact and is recent enough to act on."""
    return frame is not None and frame.contact and not frame.quality.stale


def run_ends(node: Action, new_status: Status) -> bool:
    """True when `terminate(new_status)` ends a run of `node` that was in progress.

    py_trees also calls terminate(INVALID) on nodes that finished earlier (a parent
    resetting its children); those must not undo what the finished node left in place.
    """
    return new_status != Status.INVALID or node.status == Status.RUNNING


class TimedAction(Action):
    """An Action that measures how long it has been running on the run's clock (never wall time)."""

    started_s: float = 0.0

    def initialise(self) -> None:
        assert self.ctx is not None, "initialise() before setup()"
        self.started_s = self.ctx.clock.now_s()
        super().initialise()

    def elapsed_s(self) -> float:
        """Run time since this node started."""
        assert self.ctx is not None, "elapsed_s() before setup()"
        return self.ctx.clock.now_s() - self.started_s

    def timed_out(self, timeout_s: float | None) -> bool:
        """True once `timeout_s` of run time has passed (never, for None)."""
        return timeout_s is not None and self.elapsed_s() >= timeout_s - TIME_EPSILON_S

    def reached(self, message: str) -> Status:
        """SUCCESS: the target is reached, as `message` says."""
        self.feedback_message = message
        return Status.SUCCESS

    def not_yet(self, timeout_s: float | None, progress: str, timed_out: str) -> Status:
        """The target is not reached yet: RUNNING, saying `progress`, until `timeout_s` of
        run time has passed; then FAILURE, saying `timed_out`.

        The one shape of every node that drives a joint or the arm to a target within a
        tolerance (grasp, release, pivot, move_linear, rotate_wrist).
        """
        if self.timed_out(timeout_s):
            self.feedback_message = timed_out
            return Status.FAILURE
        self.feedback_message = progress
        return Status.RUNNING
