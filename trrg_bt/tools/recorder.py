"""Records a run to a Rerun file (.rrd): node statuses, the hand, the arm, blackboard keys,
and the tactile sensors' images.

Rerun is imported only when a recorder is made, so runs without `--record` never load it.
A tick only appends a row to plain lists (one row for the entities written together, such
as all node statuses); every `flush_every_ticks` ticks and at the end the rows go to Rerun
as columns, one `send_columns` per entity, and Rerun batches the writing itself.

The images of a TactileFrame are too big to buffer: they are logged as they arrive, once
per camera frame. Camera images are stored as JPEG at `JPEG_QUALITY` (a simulated 640 x 480
frame shrinks from 900 KiB to about 40 KiB and its markers and encoder bars stay sharp to
the eye; the features were computed from the exact pixels, which a recording does not
need). Depth maps are stored as 16-bit micrometres, exact to 1 um from 0 to 65 mm (depth
is positive into the gel: the rare values below 0 show as 0); pixel noise in float maps
defeats the file's compression, in whole micrometres it costs a few bits.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import numbers
import uuid
from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from py_trees.common import Status

from trrg_bt.hal.tactile_frame import TactileFrame, tactile_key
from trrg_bt.hand_model.limits import FINGERS
from trrg_bt.hand_model.roller_geometry import RollerGeometry
from trrg_bt.runtime.runner import Run, RunResult
from trrg_bt.sensors.scan.recording import ScanResult
from trrg_bt.tools.display import format_summary, render_tree
from trrg_bt.tools.scene_recording import SCENE_ROOT, SceneRecording
from trrg_bt.tree.blackboard import ARM_STATE_KEY, HAND_COMMAND_KEY, HAND_STATE_KEY

APPLICATION_ID = "trrg_bt"
STATUS_VALUES = {Status.INVALID: 0.0, Status.RUNNING: 1.0, Status.SUCCESS: 2.0, Status.FAILURE: 3.0}
JOINT = ("grip_position_m", "grip_force_n", "pivot_rad")
JOINT += ("roller_angle_rad", "roller_velocity_rad_s")
COMMAND = ("grip_position_m", "grip_force_limit_n", "pivot_rad", "roller_velocity_rad_s")
HAND = tuple(f"hand/{finger}/{name}" for finger in FINGERS for name in JOINT)
HAND_COMMAND = tuple(f"hand/{finger}/command/{name}" for finger in FINGERS for name in COMMAND)
ARM = tuple(f"arm/tcp/{axis}" for axis in ("x_m", "y_m", "z_m", "rx_rad", "ry_rad", "rz_rad"))
ARM += ("arm/moving", "arm/protective_stop")
MAX_VECTOR_LENGTH = 16  # longer sequences on the blackboard are not plotted
TACTILE_KEYS = tuple(tactile_key(finger) for finger in FINGERS)
JPEG_QUALITY = 85  # raw and unwarped tactile images
MARKER_MAGNIFICATION = 5.0  # marker displacement arrows are drawn this many times longer
DEPTH_UNITS_PER_M = 1_000_000  # depth maps are stored in micrometres (uint16)
# The unwarped image spans the roller's whole length: its width in pixels over this arc
# length (mm) is its scale, which turns the contact's axis lengths into pixels.
_ROLLER = RollerGeometry()
ROLLER_ARC_LENGTH_MM = 2.0 * _ROLLER.u_max * _ROLLER.r0_m * 1000.0


class RerunRecorder:
    """A run observer that writes everything worth plotting to a Rerun recording file.

    Timelines: `tick` (sequence) and `sim_time` (duration). Entities:
    `tree/<node path>` status (0 invalid, 1 running, 2 success, 3 failure),
    `tree/events` status changes, `tree/structure` the tree drawn as text,
    `hand/<finger>/<joint field>`, `hand/<finger>/command/<field>`, `arm/tcp/<axis>`,
    `arm/moving`, `arm/protective_stop`, `blackboard/<key>[/<field>]` for each of
    `blackboard_keys`, and `run/result`.

    The tactile keys `/tactile/A` and `/tactile/B` are recorded too unless `tactile` is
    False (in a run without tactile sensors they are never written, so they cost two
    lookups a tick). A key holding TactileFrames gives `blackboard/<key>/<feature>`
    scalars (see `scalar_fields`) and, once per camera frame (a new `sequence`), at the
    frame's capture time: `<key>/raw` and `<key>/unwarped` images, `<key>/depth` (depth
    image), `<key>/unwarped/markers` (arrows from each marker's reference position, its
    displacement times `MARKER_MAGNIFICATION`) and `<key>/unwarped/contact` (the centroid
    and arrows along the principal axes, as long as the contact's semi-axes), each
    cleared when a frame no longer has it. A frame published again with the same
    sequence (a sensor flagging it stale) adds only scalars, at the tick it came.

    At the end, every finished tactile scan on the blackboard (`write_scan`'s result at
    `/scan/<name>`) is logged: its picture at `scan/<name>/image` and its points (m) at
    `scan/<name>/points`.
    """

    def __init__(
        self,
        path: str | Path,
        blackboard_keys: tuple[str, ...] | list[str] = (),
        flush_every_ticks: int = 1000,
        tactile: bool = True,
    ):
        """Checks the path and keys now, so that a bad `--record` fails before the run:
        ValueError for a path that cannot be written or a relative key, ImportError
        without rerun-sdk."""
        self.path = Path(path)
        if self.path.is_dir():
            raise ValueError(f"recording path {self.path} is a directory; give a file name")
        if not self.path.parent.is_dir():
            folder = self.path.parent
            raise ValueError(f"recording path {self.path}: directory {folder} does not exist")
        for key in blackboard_keys:
            if not key.startswith("/"):
                raise ValueError(f"blackboard key '{key}' to record must be absolute ('/{key}')")
        if flush_every_ticks < 1:
            raise ValueError(f"flush_every_ticks must be at least 1, got {flush_every_ticks}")
        try:
            import rerun as rr
        except ImportError as error:
            message = f"recording needs the rerun-sdk package ({error}); pip install rerun-sdk"
            raise ImportError(message) from error
        self._rr, self._stream = rr, None
        extra = TACTILE_KEYS if tactile else ()
        self.blackboard_keys = tuple(dict.fromkeys((*blackboard_keys, *extra)))
        self.flush_every_ticks = flush_every_ticks
        # since the last flush: entities written together -> [(tick, sim time, values)], and
        # text entity -> [(tick, sim time, text, level)]
        self._scalars: defaultdict[tuple[str, ...], list[tuple]] = defaultdict(list)
        self._texts: defaultdict[str, list[tuple]] = defaultdict(list)
        # blackboard versions last recorded, for the devices and for `blackboard_keys` (a
        # key can be both: /hand/command)
        self._device_versions: dict[str, int] = {}
        self._key_versions: dict[str, int] = {}
        self._last_text: dict[str, str] = {}  # blackboard key -> the text last logged for it
        self._frame_sequences: dict[str, int] = {}  # key -> TactileFrame sequence logged
        self._overlays: set[str] = set()  # tactile overlay entities showing something
        self._scene: SceneRecording | None = None

    def on_start(self, run: Run) -> None:
        view = run.backend.scene_view()
        self._open(layout(self._rr, with_scene=view is not None))
        if view is not None:
            self._scene = SceneRecording(self._rr, self._stream, view)
            self._scene.start()
        self._nodes = run.tree.nodes  # TreeNodes, pre-order
        self._node_entities = tuple(_entity("tree", *node.path.split("/")) for node in self._nodes)
        self._statuses = [Status.INVALID] * len(self._nodes)  # at the last tick
        self._status_values = [STATUS_VALUES[Status.INVALID]] * len(self._nodes)  # as plotted
        structure = self._rr.TextDocument(render_tree(run.tree))
        self._stream.log("tree/structure", structure, static=True)

    def on_tick(self, run: Run) -> None:
        self._row = (run.tick, run.now_s)
        self._record_statuses()
        board, seen = run.context.blackboard, self._device_versions
        if (hand := self._changed(board, HAND_STATE_KEY, seen)) is not None:
            self._append(HAND, _finger_values(hand.fingers, JOINT))
        if (command := self._changed(board, HAND_COMMAND_KEY, seen)) is not None:
            self._append(HAND_COMMAND, _finger_values(command.fingers, COMMAND))
            for finger, wanted in command.fingers.items():
                if wanted.roller_angle_rad is not None:  # the roller is in position mode
                    entity = f"hand/{finger}/command/roller_angle_rad"
                    self._append((entity,), (wanted.roller_angle_rad,))
        if (arm := self._changed(board, ARM_STATE_KEY, seen)) is not None:
            pose, flags = arm.tcp_pose, (float(arm.moving), float(arm.protective_stop))
            self._append(ARM, (*pose.position_m, *pose.rotation_rad, *flags))
        for key in self.blackboard_keys:
            if (value := self._changed(board, key, self._key_versions)) is not None:
                if isinstance(value, TactileFrame):
                    self._record_tactile(key, value, run.tick)
                else:
                    self._record_value(key, value)
        if self._scene is not None:
            self._scene.record(run.tick, run.now_s)
        if run.tick % self.flush_every_ticks == 0:
            self._flush()

    def on_end(self, run: Run, result: RunResult) -> None:
        if self._stream is None:  # the run failed before it started: still record why
            self._open()
        try:
            self._flush()
            self._stream.set_time("tick", sequence=run.tick)
            self._stream.set_time("sim_time", duration=result.sim_time_s)
            self._log_scans(run.context.blackboard)
            level = {"success": "INFO", "failure": "WARN"}.get(result.outcome, "ERROR")
            summary = self._rr.TextLog(format_summary(result, run), level=level)
            self._stream.log("run/result", summary)
            self._stream.flush()
        finally:
            self._stream.disconnect()

    def _log_scans(self, board: Any) -> None:
        """Every finished tactile scan on the blackboard (`write_scan`'s results): its
        picture at `scan/<name>/image` and its points (m) at `scan/<name>/points`."""
        for key, value in board.items():
            if isinstance(value, ScanResult):
                root = _entity("scan", *key.strip("/").split("/")[1:])
                self._stream.log(f"{root}/image", self._rr.Image(value.image))
                points = self._rr.Points3D(value.points_m, colors=value.colours, radii=0.0001)
                self._stream.log(f"{root}/points", points)

    def _record_statuses(self) -> None:
        """Every node's status every tick (so plots have no gaps), an event per change."""
        statuses = [node.behaviour.status for node in self._nodes]
        if statuses != self._statuses:  # compares by identity first: cheap on most ticks
            for node, before, now in zip(self._nodes, self._statuses, statuses, strict=True):
                if now is not before:
                    text = f"{node.path}  {before.name} -> {now.name}"
                    if node.behaviour.feedback_message:
                        text += f"  ({node.behaviour.feedback_message})"
                    self._text("tree/events", text, "WARN" if now == Status.FAILURE else "INFO")
            self._statuses = statuses
            self._status_values = [STATUS_VALUES[status] for status in statuses]
        self._append(self._node_entities, self._status_values)

    def _record_value(self, key: str, value: Any) -> None:
        """A chosen key: numbers as scalars; strings as text, and once a warning for the rest."""
        parts = [part for part in key.split("/") if part]
        fields = None if isinstance(value, str) else scalar_fields(value)
        if fields is not None:
            entities = tuple(_entity("blackboard", *parts, *suffix) for suffix, _ in fields)
            self._append(entities, [number for _, number in fields])
            return
        text, level = value, "INFO"
        if not isinstance(value, str):
            text, level = f"{key}: values of type {type(value).__name__} are not recorded", "WARN"
        if self._last_text.get(key) != text:  # strings when they change, the warning once
            self._last_text[key] = text
            self._text(_entity("blackboard", *parts), text, level)

    def _record_tactile(self, key: str, frame: TactileFrame, tick: int) -> None:
        """A TactileFrame's scalars; for a new camera frame, at its capture time and with
        its images and overlays."""
        parts = [part for part in key.split("/") if part]
        fields = scalar_fields(frame)
        entities = tuple(_entity("blackboard", *parts, *suffix) for suffix, _ in fields)
        values = [number for _, number in fields]
        if self._frame_sequences.get(key) == frame.sequence:  # the same frame again
            self._append(entities, values)
            return
        self._frame_sequences[key] = frame.sequence
        self._scalars[entities].append((tick, frame.capture_time_s, values))
        has_pictures = frame.raw_image is not None or frame.unwarped_image is not None
        has_pictures = has_pictures or frame.depth_mm is not None
        if has_pictures or frame.marker_positions_px is not None or self._overlays:
            self._log_tactile_pictures(_entity(*parts), frame, tick)

    def _log_tactile_pictures(self, root: str, frame: TactileFrame, tick: int) -> None:
        rr, stream = self._rr, self._stream
        stream.set_time("tick", sequence=tick)
        stream.set_time("sim_time", duration=frame.capture_time_s)
        if frame.raw_image is not None:
            stream.log(f"{root}/raw", _image(rr, frame.raw_image))
        if frame.unwarped_image is not None:
            stream.log(f"{root}/unwarped", _image(rr, frame.unwarped_image))
        if frame.depth_mm is not None:
            stream.log(f"{root}/depth", _depth_image(rr, frame.depth_mm))
        self._overlay(f"{root}/unwarped/markers", *_marker_arrows(rr, frame))
        self._overlay(f"{root}/unwarped/contact", *_contact_marks(rr, frame))

    def _overlay(self, entity: str, *archetypes: Any) -> None:
        """Log the overlay; with nothing to show, clear what the last frame showed."""
        if archetypes:
            self._stream.log(entity, *archetypes)
            self._overlays.add(entity)
        elif entity in self._overlays:
            self._stream.log(entity, self._rr.Clear(recursive=False))
            self._overlays.discard(entity)

    @staticmethod
    def _changed(board: Any, key: str, versions: dict[str, int]) -> Any:
        """The value of `key` if it was written since `versions` saw it, else None."""
        version = board.version(key)
        if version == versions.get(key, 0):
            return None
        versions[key] = version
        return board.get(key)

    def _append(self, entities: tuple[str, ...], values: Sequence[float]) -> None:
        """One row for entities written together: one append a tick, however many they are."""
        self._scalars[entities].append((*self._row, values))

    def _text(self, entity: str, text: str, level: str) -> None:
        self._texts[entity].append((*self._row, text, level))

    def _flush(self) -> None:
        """Send what was buffered, one `send_columns` per entity, then start again empty."""
        rr = self._rr
        for entities, rows in self._scalars.items():
            ticks, times_s, values = zip(*rows, strict=True)
            index = self._index(ticks, times_s)
            table = np.array(values, dtype=np.float64)  # a row per tick, a column per entity
            for entity, column in zip(entities, table.T, strict=True):
                # ComponentColumn costs a quarter of what Scalars.columns does, per call
                batch = rr.components.ScalarBatch(np.ascontiguousarray(column))
                scalars = rr.ComponentColumn(rr.Scalars.descriptor_scalars(), batch)
                self._stream.send_columns(entity, index, [scalars])
        for entity, rows in self._texts.items():
            ticks, times_s, texts, levels = zip(*rows, strict=True)
            columns = rr.TextLog.columns(text=texts, level=levels)
            self._stream.send_columns(entity, self._index(ticks, times_s), columns)
        self._scalars.clear()
        self._texts.clear()
        if self._scene is not None:
            self._scene.flush()

    def _index(self, ticks: Sequence[int], times_s: Sequence[float]) -> list:
        return [
            self._rr.TimeColumn("tick", sequence=np.asarray(ticks, dtype=np.int64)),
            self._rr.TimeColumn("sim_time", duration=np.asarray(times_s, dtype=np.float64)),
        ]

    def _open(self, blueprint: Any = None) -> None:
        self._stream = self._rr.RecordingStream(APPLICATION_ID, recording_id=uuid.uuid4())
        self._stream.save(self.path, default_blueprint=blueprint)


def layout(rr: Any, with_scene: bool) -> Any:
    """The viewer's opening layout: the 3-D scene (when there is one) beside both fingers'
    tactile images over the tree's statuses and the tactile features in time."""
    import rerun.blueprint as rrb

    tactile = [
        rrb.Spatial2DView(origin=f"/tactile/{finger}/unwarped", name=f"tactile {finger}")
        for finger in FINGERS
    ]
    plots = rrb.Vertical(
        rrb.Horizontal(*tactile),
        rrb.TimeSeriesView(origin="/tree", name="tree statuses"),
        rrb.TimeSeriesView(origin="/blackboard/tactile", name="tactile features"),
    )
    if not with_scene:
        return rrb.Blueprint(plots, collapse_panels=True)
    scene = rrb.Spatial3DView(origin=f"/{SCENE_ROOT}", name="scene")
    return rrb.Blueprint(rrb.Horizontal(scene, plots, column_shares=[3, 2]), collapse_panels=True)


def _finger_values(fingers: dict[str, Any], fields: tuple[str, ...]) -> list[float]:
    """Joint states or commands, finger by finger; a missing finger plots as a gap (NaN)."""
    return [
        getattr(fingers[f], name) if f in fingers else math.nan for f in FINGERS for name in fields
    ]


def _image(rr: Any, pixels: np.ndarray) -> Any:
    """A camera image, JPEG-compressed if it is 8-bit grey or RGB (else as it is)."""
    image = rr.Image(pixels)
    if pixels.dtype == np.uint8 and (pixels.ndim == 2 or pixels.shape[-1] == 3):
        return image.compress(jpeg_quality=JPEG_QUALITY)
    return image


def _depth_image(rr: Any, depth_mm: np.ndarray) -> Any:
    """A depth map (mm) as 16-bit micrometres: exact to 1 um, 0 to 65.5 mm."""
    micrometres = np.nan_to_num(np.asarray(depth_mm, dtype=np.float64) * 1000.0)
    micrometres = np.clip(np.rint(micrometres), 0, np.iinfo(np.uint16).max).astype(np.uint16)
    return rr.DepthImage(micrometres, meter=DEPTH_UNITS_PER_M)


def _marker_arrows(rr: Any, frame: TactileFrame) -> tuple:
    """Each tracked marker as an arrow from its reference position (nothing if untracked)."""
    positions, displacements = frame.marker_positions_px, frame.marker_displacements_px
    if positions is None or displacements is None or len(positions) == 0:
        return ()
    positions = np.asarray(positions, dtype=np.float32).reshape(-1, 2)
    vectors = np.asarray(displacements, dtype=np.float32).reshape(-1, 2) * MARKER_MAGNIFICATION
    finite = np.isfinite(positions).all(axis=1) & np.isfinite(vectors).all(axis=1)
    return (rr.Arrows2D(origins=positions[finite], vectors=vectors[finite]),)


def _contact_marks(rr: Any, frame: TactileFrame) -> tuple:
    """The contact centroid and its principal axes, in unwarped pixels (nothing without a
    contact, or without an image to take the scale from)."""
    shaped = frame.unwarped_image if frame.unwarped_image is not None else frame.depth_mm
    if not frame.contact or shaped is None:
        return ()
    px_per_mm = shaped.shape[1] / ROLLER_ARC_LENGTH_MM
    centroid = np.asarray(frame.contact_centroid_px, dtype=np.float32)
    # axes: rows of (x, y) surface components; y runs around the roller, up the image
    axes = np.asarray(frame.contact_axes, dtype=np.float32)[:2] * np.float32([1.0, -1.0])
    semi_axes_px = np.asarray(frame.contact_axis_lengths_mm, dtype=np.float32) / 2 * px_per_mm
    vectors = axes * semi_axes_px[:, None]
    return (
        rr.Points2D([centroid], labels=["contact"]),
        rr.Arrows2D(origins=[centroid, centroid], vectors=vectors, labels=["major", "minor"]),
    )


@functools.cache
def _entity(*parts: str) -> str:
    """An escaped entity path, so that node names with spaces or dots stay one part."""
    import rerun as rr

    return "/".join(rr.escape_entity_path_part(part) for part in parts)


def scalar_fields(value: Any) -> list[tuple[tuple[str, ...], float]] | None:
    """A blackboard value as named scalars, or None if it is nothing to plot.

    Numbers and bools give one scalar; short sequences of numbers one per element
    (suffix `0`, `1`, ...); a TactileFrame gives contact, normal force, shear, its
    transient, torsion and the quality flags (0 or 1); another dataclass its fields that
    are numbers or short sequences of them.
    """
    if isinstance(value, TactileFrame):
        quality = value.quality
        return [
            (("contact",), float(value.contact)),
            (("normal_force_n",), float(value.normal_force_n)),
            (("shear_n", "x"), float(value.shear_n[0])),
            (("shear_n", "y"), float(value.shear_n[1])),
            (("shear_transient_n_s",), float(value.shear_transient_n_s)),
            (("torsion_n_m",), float(value.torsion_n_m)),
            (("quality", "stale"), float(quality.stale)),
            (("quality", "low_encoder_confidence"), float(quality.low_encoder_confidence)),
            (("quality", "too_few_markers"), float(quality.too_few_markers)),
        ]
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        fields = []
        for spec in dataclasses.fields(value):
            member = _numbers(getattr(value, spec.name)) or []
            fields += [((spec.name, *suffix), number) for suffix, number in member]
        return fields or None
    return _numbers(value)


def _numbers(value: Any) -> list[tuple[tuple[str, ...], float]] | None:
    """A number as one scalar, a short 1-d sequence of numbers as one each, else None."""
    is_number = (bool, np.bool_, numbers.Real)
    if isinstance(value, is_number):
        return [((), float(value))]
    if isinstance(value, np.ndarray) and value.ndim == 1:
        value = value.tolist()
    if isinstance(value, (tuple, list)) and 0 < len(value) <= MAX_VECTOR_LENGTH:
        if all(isinstance(v, is_number) for v in value):
            return [((str(i),), float(v)) for i, v in enumerate(value)]
    return None
