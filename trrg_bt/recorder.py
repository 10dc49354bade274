"""Records a run to a Rerun file (.rrd): node statuses, the hand, the arm, blackboard keys.

Rerun is imported only when a recorder is made, so runs without `--record` never load it.
Values are buffered per tick as plain rows and sent to Rerun as columns, one entity per
call, spread over the following ticks: the cost per tick stays small and even.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import numbers
import time
import uuid
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from operator import attrgetter
from pathlib import Path
from typing import Any

import numpy as np
from py_trees.common import Status

from trrg_bt.display import format_summary, render_tree
from trrg_bt.hal import FINGERS, ArmState, HandCommand, HandState
from trrg_bt.runner import ARM_STATE_KEY, HAND_COMMAND_KEY, HAND_STATE_KEY, Run, RunResult
from trrg_bt.tactile import TactileFrame

APPLICATION_ID = "trrg_bt"

STATUS_VALUES: dict[Status, float] = {
    Status.INVALID: 0.0,
    Status.RUNNING: 1.0,
    Status.SUCCESS: 2.0,
    Status.FAILURE: 3.0,
}

FINGER_STATE_FIELDS = (
    "grip_position_m",
    "grip_force_n",
    "pivot_rad",
    "roller_angle_rad",
    "roller_velocity_rad_s",
)
FINGER_COMMAND_FIELDS = (
    "grip_position_m",
    "grip_force_limit_n",
    "pivot_rad",
    "roller_velocity_rad_s",
)
ROLLER_ANGLE_COMMAND = "roller_angle_rad"  # recorded only while the roller is in position mode
TCP_AXES = ("x_m", "y_m", "z_m", "rx_rad", "ry_rad", "rz_rad")
ARM_FLAGS = ("moving", "protective_stop")
MAX_VECTOR_LENGTH = 16  # longer sequences on the blackboard are not plotted

_finger_state_values = attrgetter(*FINGER_STATE_FIELDS)
_finger_command_values = attrgetter(*FINGER_COMMAND_FIELDS)


@dataclass
class _Series:
    """One entity's values that arrive now and then (blackboard keys, events)."""

    rows: list[int] = field(default_factory=list)
    values: list[Any] = field(default_factory=list)
    levels: list[str] = field(default_factory=list)  # text series only


@dataclass
class _Group:
    """Entities written together, one row per tick: cheap to buffer every tick.

    A row repeated as the same object (statuses that did not change) is converted once.
    """

    entities: tuple[str, ...]
    row_to_floats: Callable[[Sequence[Any]], Sequence[float]] | None = None
    rows: list[int] = field(default_factory=list)
    values: list[Sequence[Any]] = field(default_factory=list)


class _GroupTable:
    """A group's batch of rows as a float table, computed once, on first use."""

    def __init__(self, values: list[Sequence[Any]], row_to_floats: Any):
        self._values = values
        self._row_to_floats = row_to_floats
        self._table: np.ndarray | None = None

    def column(self, index: int) -> np.ndarray:
        if self._table is None:
            self._table = self._convert()
        return np.ascontiguousarray(self._table[:, index])

    def _convert(self) -> np.ndarray:
        values = self._values
        distinct = [values[0]]
        starts = [0]
        for i in range(1, len(values)):
            if values[i] is not values[i - 1]:
                distinct.append(values[i])
                starts.append(i)
        if self._row_to_floats is not None:
            distinct = [self._row_to_floats(row) for row in distinct]
        table = np.asarray(distinct, dtype=np.float64)
        if len(distinct) == len(values):
            return table
        return np.repeat(table, np.diff([*starts, len(values)]), axis=0)


class _TimeIndex:
    """The ticks and sim times of one batch of rows, as Rerun time columns."""

    def __init__(self, rr: Any, ticks: list[int], times_s: list[float]):
        self._rr = rr
        self.ticks = np.asarray(ticks, dtype=np.int64)
        self.times_s = np.asarray(times_s, dtype=np.float64)
        self._every_row: list[Any] | None = None

    def columns(self, rows: list[int]) -> list[Any]:
        rr = self._rr
        if len(rows) == len(self.ticks):
            if self._every_row is None:
                self._every_row = [
                    rr.TimeColumn("tick", sequence=self.ticks),
                    rr.TimeColumn("sim_time", duration=self.times_s),
                ]
            return self._every_row
        picked = np.asarray(rows, dtype=np.int64)
        return [
            rr.TimeColumn("tick", sequence=self.ticks[picked]),
            rr.TimeColumn("sim_time", duration=self.times_s[picked]),
        ]


@dataclass
class _Outgoing:
    """One entity's share of a batch, sent by one `send_columns` call."""

    entity: str
    index: _TimeIndex
    rows: list[int]
    scalars: list[float] | tuple[_GroupTable, int] | None = None
    texts: tuple[list[str], list[str]] | None = None  # (texts, levels)

    def send(self, stream: Any, rr: Any) -> None:
        index = self.index.columns(self.rows)
        if self.texts is not None:
            text, level = self.texts
            stream.send_columns(self.entity, index, rr.TextLog.columns(text=text, level=level))
            return
        if isinstance(self.scalars, tuple):
            table, column = self.scalars
            values = table.column(column)
        else:
            values = np.asarray(self.scalars, dtype=np.float64)
        batch = rr.ComponentColumn(
            rr.Scalars.descriptor_scalars(), rr.components.ScalarBatch(values)
        )
        stream.send_columns(self.entity, index, [batch])


class _Columns:
    """Values of the ticks since the last batch, per entity, to be sent as Rerun columns."""

    def __init__(self) -> None:
        self.ticks: list[int] = []
        self.times_s: list[float] = []
        self.groups: dict[str, _Group] = {}
        self.scalars: dict[str, _Series] = {}
        self.texts: dict[str, _Series] = {}

    def __len__(self) -> int:
        return len(self.ticks)

    def next_row(self, tick: int, time_s: float) -> None:
        self.ticks.append(tick)
        self.times_s.append(time_s)

    def add_group(self, name: str, group: _Group) -> None:
        self.groups[name] = group

    def group_row(self, name: str, values: Sequence[Any]) -> None:
        group = self.groups[name]
        group.rows.append(len(self.ticks) - 1)
        group.values.append(values)

    def scalar(self, entity: str, value: float) -> None:
        series = self.scalars.get(entity)
        if series is None:
            series = self.scalars[entity] = _Series()
        series.rows.append(len(self.ticks) - 1)
        series.values.append(value)

    def text(self, entity: str, text: str, level: str) -> None:
        series = self.texts.get(entity)
        if series is None:
            series = self.texts[entity] = _Series()
        series.rows.append(len(self.ticks) - 1)
        series.values.append(text)
        series.levels.append(level)

    def take(self, rr: Any) -> list[_Outgoing]:
        """The buffered rows as one send per entity; the buffer starts again empty."""
        if not self.ticks:
            return []
        index = _TimeIndex(rr, self.ticks, self.times_s)
        out = []
        for group in self.groups.values():
            if group.rows:
                table = _GroupTable(group.values, group.row_to_floats)
                for column, entity in enumerate(group.entities):
                    out.append(_Outgoing(entity, index, group.rows, scalars=(table, column)))
                group.rows, group.values = [], []
        for entity, series in self.scalars.items():
            out.append(_Outgoing(entity, index, series.rows, scalars=series.values))
        for entity, series in self.texts.items():
            out.append(_Outgoing(entity, index, series.rows, texts=(series.values, series.levels)))
        self.ticks, self.times_s = [], []
        self.scalars, self.texts = {}, {}
        return out


def status_values(statuses: Sequence[Status]) -> list[float]:
    """py_trees statuses as the numbers plotted for them."""
    return [STATUS_VALUES[status] for status in statuses]


class RerunRecorder:
    """A run observer that writes everything worth plotting to a Rerun recording file.

    Timelines: `tick` (sequence) and `sim_time` (duration). Entities:
    `tree/<node path>` status (0 invalid, 1 running, 2 success, 3 failure),
    `tree/events` status changes, `tree/structure` the tree drawn as text,
    `hand/<finger>/<joint field>`, `hand/<finger>/command/<field>`, `arm/tcp/<axis>`,
    `blackboard/<key>[/<field>]` for each of `blackboard_keys`, and `run/result`.
    """

    def __init__(
        self,
        path: str | Path,
        blackboard_keys: tuple[str, ...] | list[str] = (),
        flush_every_ticks: int = 1000,
        send_budget_s: float = 0.0005,
    ):
        """Args:
        path: the .rrd file to write; its directory must exist.
        blackboard_keys: absolute blackboard keys (`/tactile/A`) to record as well.
        flush_every_ticks: ticks buffered per batch; a batch is handed to Rerun one
            entity at a time over the following ticks.
        send_budget_s: wall time per tick spent sending beyond the minimum share.

        Raises: ValueError for a path that cannot be written, ImportError without rerun-sdk.
        """
        self.path = Path(path)
        if self.path.is_dir():
            raise ValueError(f"recording path {self.path} is a directory; give a file name")
        if not self.path.parent.is_dir():
            raise ValueError(
                f"recording path {self.path}: directory {self.path.parent} does not exist"
            )
        for key in blackboard_keys:
            if not key.startswith("/"):
                raise ValueError(f"blackboard key '{key}' to record must be absolute ('/{key}')")
        if flush_every_ticks < 1:
            raise ValueError(f"flush_every_ticks must be at least 1, got {flush_every_ticks}")
        try:
            import rerun as rr
        except ImportError as error:
            raise ImportError(
                f"recording needs the rerun-sdk package ({error}); pip install rerun-sdk"
            ) from error
        self._rr = rr
        self.blackboard_keys = tuple(blackboard_keys)
        self.flush_every_ticks = flush_every_ticks
        self.send_budget_s = send_budget_s
        self._outbox: deque[_Outgoing] = deque()
        self._sends_per_tick = 1
        self._stream: Any = None
        self._columns = _Columns()
        self._behaviours: list[Any] = []  # the tree's nodes, pre-order
        self._statuses: list[Status] = []  # at the last tick
        self._device_versions: dict[str, int] = {}  # blackboard versions last recorded
        self._chosen_versions: dict[str, int] = {}
        self._strings: dict[str, str] = {}
        self._entity_cache: dict[tuple[str, ...], str] = {}
        self._warned: set[str] = set()

    # --- observer --------------------------------------------------------------------
    def on_start(self, run: Run) -> None:
        self._open()
        nodes = run.tree.nodes
        self._behaviours = [node.behaviour for node in nodes]
        self._statuses = [Status.INVALID] * len(nodes)
        add = self._columns.add_group
        tree_entities = tuple(self._entity("tree", *node.path.split("/")) for node in nodes)
        add("tree", _Group(tree_entities, row_to_floats=status_values))
        add(
            "hand",
            _Group(tuple(f"hand/{f}/{name}" for f in FINGERS for name in FINGER_STATE_FIELDS)),
        )
        add(
            "command",
            _Group(
                tuple(f"hand/{f}/command/{name}" for f in FINGERS for name in FINGER_COMMAND_FIELDS)
            ),
        )
        add(
            "arm",
            _Group(
                (*(f"arm/tcp/{axis}" for axis in TCP_AXES), *(f"arm/{flag}" for flag in ARM_FLAGS))
            ),
        )
        rr = self._rr
        self._stream.log("tree/structure", rr.TextDocument(render_tree(run.tree)), static=True)
        # pay Rerun's first-use costs (lazy imports) now rather than in the middle of a run
        _TimeIndex(rr, [0], [0.0]).columns([0])
        rr.ComponentColumn(rr.Scalars.descriptor_scalars(), rr.components.ScalarBatch([0.0]))

    def on_tick(self, run: Run) -> None:
        columns = self._columns
        columns.next_row(run.tick, run.now_s)
        self._record_statuses(run)
        blackboard = run.context.blackboard
        for key, record in (
            (HAND_STATE_KEY, self._record_hand_state),
            (HAND_COMMAND_KEY, self._record_hand_command),
            (ARM_STATE_KEY, self._record_arm_state),
        ):
            if self._changed(blackboard, key, self._device_versions):
                record(blackboard.get(key))
        for key in self.blackboard_keys:
            if self._changed(blackboard, key, self._chosen_versions):
                self._record_value(key, blackboard.get(key))
        if len(columns) >= self.flush_every_ticks:
            self._outbox.extend(columns.take(self._rr))
            # spread the sending over the next half batch of ticks, so no tick stalls
            self._sends_per_tick = math.ceil(len(self._outbox) / (self.flush_every_ticks / 2))
        if self._outbox:
            self._send_some()

    def on_end(self, run: Run, result: RunResult) -> None:
        if self._stream is None:  # the run failed before it started: still record why
            self._open()
        rr = self._rr
        try:
            self._outbox.extend(self._columns.take(rr))
            while self._outbox:
                self._outbox.popleft().send(self._stream, rr)
            self._stream.set_time("tick", sequence=run.tick)
            self._stream.set_time("sim_time", duration=result.sim_time_s)
            level = {"success": "INFO", "failure": "WARN"}.get(result.outcome, "ERROR")
            self._stream.log("run/result", rr.TextLog(format_summary(result, run), level=level))
            self._stream.flush()
        finally:
            self._stream.disconnect()

    # --- what gets recorded ----------------------------------------------------------
    def _record_statuses(self, run: Run) -> None:
        statuses = [behaviour.status for behaviour in self._behaviours]
        if statuses == self._statuses:  # compares by identity first: cheap
            self._columns.group_row("tree", self._statuses)  # the same row, converted once
            return
        self._columns.group_row("tree", statuses)
        for node, before, status in zip(run.tree.nodes, self._statuses, statuses, strict=True):
            if status is not before:
                text = f"{node.path}  {before.name} -> {status.name}"
                message = node.behaviour.feedback_message
                if message:
                    text += f"  ({message})"
                level = "WARN" if status == Status.FAILURE else "INFO"
                self._columns.text("tree/events", text, level)
        self._statuses = statuses

    def _record_hand_state(self, state: HandState) -> None:
        values: list[float] = []
        for finger in FINGERS:
            joint = state.fingers.get(finger)
            if joint is None:
                values += [math.nan] * len(FINGER_STATE_FIELDS)
            else:
                values += _finger_state_values(joint)
        self._columns.group_row("hand", values)

    def _record_hand_command(self, command: HandCommand) -> None:
        values: list[float] = []
        for finger in FINGERS:
            wanted = command.fingers.get(finger)
            if wanted is None:
                values += [math.nan] * len(FINGER_COMMAND_FIELDS)
                continue
            values += _finger_command_values(wanted)
            if wanted.roller_angle_rad is not None:
                entity = f"hand/{finger}/command/{ROLLER_ANGLE_COMMAND}"
                self._columns.scalar(entity, wanted.roller_angle_rad)
        self._columns.group_row("command", values)

    def _record_arm_state(self, state: ArmState) -> None:
        pose = state.tcp_pose
        self._columns.group_row(
            "arm",
            (
                *pose.position_m,
                *pose.rotation_rad,
                float(state.moving),
                float(state.protective_stop),
            ),
        )

    def _record_value(self, key: str, value: Any) -> None:
        """A chosen blackboard key: numbers as scalars, strings as text, frames as fields."""
        parts = tuple(part for part in key.split("/") if part)
        if isinstance(value, str):
            if self._strings.get(key) != value:
                self._strings[key] = value
                self._columns.text(self._entity("blackboard", *parts), value, "INFO")
            return
        fields = scalar_fields(value)
        if fields is None:
            if key not in self._warned:
                self._warned.add(key)
                self._columns.text(
                    self._entity("blackboard", *parts),
                    f"{key}: values of type {type(value).__name__} are not recorded",
                    "WARN",
                )
            return
        for suffix, number in fields:
            self._columns.scalar(self._entity("blackboard", *parts, *suffix), number)

    # --- plumbing --------------------------------------------------------------------
    def _send_some(self) -> None:
        """Send a few buffered entities: at least the quota, more while within budget."""
        started_s = time.perf_counter()
        for sent in itertools.count():
            if not self._outbox:
                return
            if sent >= self._sends_per_tick and (
                time.perf_counter() - started_s > self.send_budget_s
            ):
                return
            self._outbox.popleft().send(self._stream, self._rr)

    def _open(self) -> None:
        rr = self._rr
        self._stream = rr.RecordingStream(APPLICATION_ID, recording_id=uuid.uuid4())
        self._stream.save(self.path)

    @staticmethod
    def _changed(blackboard: Any, key: str, versions: dict[str, int]) -> bool:
        """True when `key` was written since the last tick (and holds something)."""
        version = blackboard.version(key)
        if version == versions.get(key, 0):
            return False
        versions[key] = version
        return blackboard.get(key) is not None

    def _entity(self, *parts: str) -> str:
        """An escaped entity path, so that node names with spaces or dots stay one part."""
        entity = self._entity_cache.get(parts)
        if entity is None:
            entity = "/".join(self._rr.escape_entity_path_part(part) for part in parts)
            self._entity_cache[parts] = entity
        return entity


def scalar_fields(value: Any) -> list[tuple[tuple[str, ...], float]] | None:
    """A blackboard value as named scalars, or None if it is nothing to plot.

    Numbers and bools give one scalar; short sequences of numbers one per element
    (suffix `0`, `1`, ...); a TactileFrame gives contact, normal force, shear and its
    transient; another dataclass its fields that are numbers or short sequences of them.
    """
    number = _number(value)
    if number is not None:
        return [((), number)]
    if isinstance(value, TactileFrame):
        return [
            (("contact",), float(value.contact)),
            (("normal_force_n",), float(value.normal_force_n)),
            (("shear_n", "x"), float(value.shear_n[0])),
            (("shear_n", "y"), float(value.shear_n[1])),
            (("shear_transient_n_s",), float(value.shear_transient_n_s)),
        ]
    vector = _vector(value)
    if vector is not None:
        return [((str(i),), v) for i, v in enumerate(vector)]
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        fields = []
        for spec in dataclasses.fields(value):
            member = getattr(value, spec.name)
            number = _number(member)
            if number is not None:
                fields.append(((spec.name,), number))
            else:
                vector = _vector(member)
                if vector is not None:
                    fields += [((spec.name, str(i)), v) for i, v in enumerate(vector)]
        return fields or None
    return None


def _number(value: Any) -> float | None:
    if isinstance(value, (bool, np.bool_, numbers.Real)):
        return float(value)
    return None


def _vector(value: Any) -> list[float] | None:
    """A short tuple, list or 1-d array of numbers as floats, else None."""
    if isinstance(value, np.ndarray):
        if value.ndim != 1 or not np.issubdtype(value.dtype, np.number):
            return None
        value = value.tolist()
    if isinstance(value, (tuple, list)) and 0 < len(value) <= MAX_VECTOR_LENGTH:
        numbers_only = [_number(v) for v in value]
        if all(v is not None for v in numbers_only):
            return numbers_only  # type: ignore[return-value]
    return None
