"""Tactile scans (paper, Fig. 5): a roller's frames recorded while other nodes move the
surface past it, then made into a picture or a point cloud and written to files.

`record_scan` runs beside the motion (in a `parallel`) and keeps every new frame of its
finger with the roller readings that place it; `write_scan` then hands the recording to
the run's `surface_scan` controller (the built-in one is `trrg_bt.sensors.scan`'s,
registered by name: a lab replaces it with `controllers.replace`), which
stacks or reconstructs and writes the files, and publishes the result for the scorers
and the recorder.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

from py_trees.common import Status

from trrg_bt.plugins.base import HAND_STATE, SINGLE_FINGER_CHOICES, TACTILE, TimedAction, hand_state
from trrg_bt.plugins.controllers import require_controllers
from trrg_bt.tree.node import Action, Port
from trrg_bt.tree.params import param

SURFACE_SCAN = "surface_scan"  # the controller's name
SURFACE_SCANNER = "trrg_bt.sensors.scan.recording:SURFACE_SCANNER"  # the built-in one
SURFACE_SCAN_DOC = "tactile scans: frames stacked into a picture of a surface, or its points"
SCAN_KINDS = ("strip", "surface")
SCAN_RECORDING = Port(
    "recording", "the scan being recorded (frames and roller readings)", "/scan/{scan}/recording"
)
SCAN_RESULT = Port("result", "the finished scan: picture, depth, points, files", "/scan/{scan}")
REVERSAL_RAD = 0.02  # the roller turned back this far: with new_pass_on_reverse, a new pass


class ScanRecording(Protocol):
    """What `record_scan` gives a recording: roller readings, frames, pass boundaries."""

    def read_roller(
        self, time_s: float, roller_angle_rad: float, pivot_rad: float, grip_width_m: float
    ) -> None: ...

    def add(self, frame: Any) -> bool: ...

    def next_pass(self) -> None: ...


class SurfaceScanController(Protocol):
    """The `surface_scan` controller: recordings, and the scans made from them.

    `finish` raises ValueError for a recording it cannot make a scan of and OSError for
    files it cannot write; its result has a `summary` line and the `files` written.
    """

    def new_recording(self, finger: str) -> ScanRecording: ...

    def finish(self, recording: ScanRecording, kind: str, output_dir: str, name: str) -> Any: ...


class RecordScan(TimedAction):
    """Keep each new tactile frame of a finger, with its roller's angle, for a scan; RUNNING."""

    type_name = "record_scan"

    @dataclass(frozen=True)
    class Params:
        finger: str = param("whose roller's sensor scans", "A", choices=SINGLE_FINGER_CHOICES)
        scan: str = param("the scan's name: its blackboard keys are under /scan/<scan>", "scan")
        new_pass_on_reverse: bool = param(
            "start a new pass each time the roller turns back (a scan in passes)", False
        )

    inputs = (HAND_STATE, TACTILE)
    outputs = (SCAN_RECORDING,)

    def setup(self, **kwargs: Any) -> None:
        """The `surface_scan` controller must be loaded; a run without it fails here."""
        super().setup(**kwargs)
        require_controllers(self, (SURFACE_SCAN,))

    def start(self) -> None:
        assert self.ctx is not None
        scanner: SurfaceScanController = self.ctx.controllers[SURFACE_SCAN]
        self.recording = scanner.new_recording(self.params.finger)
        self.write(SCAN_RECORDING.name, self.recording)
        self.kept = 0
        self._direction = 0.0  # sign of the roller's last clear motion
        self._turning_point_rad: float | None = None

    def update(self) -> Status:
        assert self.ctx is not None
        p = self.params
        fingers = hand_state(self).fingers
        finger = fingers[p.finger]
        angle_rad = finger.roller_angle_rad
        if p.new_pass_on_reverse:
            self._follow_direction(angle_rad)
        width_m = sum(f.grip_position_m for f in fingers.values())
        self.recording.read_roller(self.ctx.clock.now_s(), angle_rad, finger.pivot_rad, width_m)
        frame = self.read(TACTILE.name)
        if frame is not None and self.recording.add(frame):
            self.kept += 1
        self.feedback_message = f"{self.kept} frames of finger {p.finger} for scan '{p.scan}'"
        return Status.RUNNING

    def _follow_direction(self, angle_rad: float) -> None:
        """A new pass once the roller has turned `REVERSAL_RAD` back from its last turning
        point."""
        if self._turning_point_rad is None:
            self._turning_point_rad = angle_rad
            return
        moved = angle_rad - self._turning_point_rad
        if self._direction * moved < 0 and abs(moved) >= REVERSAL_RAD:
            self.recording.next_pass()
        if abs(moved) >= REVERSAL_RAD and self._direction * moved <= 0:
            self._direction = 1.0 if moved > 0 else -1.0
        if (angle_rad - self._turning_point_rad) * self._direction > 0:
            self._turning_point_rad = angle_rad


class WriteScan(Action):
    """Make the scan record_scan kept and write its files; FAILURE if the frames make none."""

    type_name = "write_scan"

    @dataclass(frozen=True)
    class Params:
        scan: str = param("the scan's name, as record_scan has it", "scan")
        kind: str = param(
            "strip: a flat face rolled past, stacked into one picture; surface: a round"
            " one in passes, made into a point cloud",
            "strip",
            choices=SCAN_KINDS,
        )
        output_dir: str = param("folder for the files (made if missing)", "scans")

    inputs = (SCAN_RECORDING,)
    outputs = (SCAN_RESULT,)

    def setup(self, **kwargs: Any) -> None:
        """The `surface_scan` controller must be loaded; a run without it fails here."""
        super().setup(**kwargs)
        require_controllers(self, (SURFACE_SCAN,))

    def update(self) -> Status:
        assert self.ctx is not None
        p = self.params
        recording = self.read(SCAN_RECORDING.name)
        if recording is None:
            self.feedback_message = f"no recording of scan '{p.scan}': run record_scan first"
            return Status.FAILURE
        scanner: SurfaceScanController = self.ctx.controllers[SURFACE_SCAN]
        try:
            result = scanner.finish(recording, p.kind, p.output_dir, p.scan)
        except (ValueError, OSError) as error:
            self.feedback_message = f"scan '{p.scan}' not made: {error}"
            return Status.FAILURE
        self.write(SCAN_RESULT.name, result)
        written = ", ".join(str(path) for path in result.files.values())
        self.feedback_message = f"scan '{p.scan}': {result.summary}; wrote {written}"
        return Status.SUCCESS
