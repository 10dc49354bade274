"""The `tactile` sensor: a roller camera's frames through the perception pipeline onto the
blackboard, at camera rate, latest frame only, whatever the tick rate."""

from __future__ import annotations

import dataclasses
import sys

from trrg_bt.errors import UsageError
from trrg_bt.hal.backend import Backend
from trrg_bt.hal.sensor import OpenScene, Sensor
from trrg_bt.hal.tactile_frame import TactileFrame, tactile_key
from trrg_bt.hand_model.limits import FINGERS
from trrg_bt.sensors.calibration import stages
from trrg_bt.sensors.calibration.directory import (
    STAGES,
    CalibrationMissing,
    SensorCalibration,
    sensor_dir,
)
from trrg_bt.sensors.pipeline import TactilePipeline

STALE_AFTER_S = 0.1  # three frame periods at 30 Hz without a new frame


class TactileSensor(Sensor):
    """Publishes `finger`'s TactileFrame at `/tactile/<finger>` for every new camera frame;
    if frames stop coming, the last one is published again once, flagged stale."""

    def __init__(self, backend: Backend, finger: str):
        if finger not in FINGERS:
            raise ValueError(f"no finger '{finger}': the fingers are A and B")
        directory = sensor_dir(
            backend.name, backend.sensor_id(finger), finger, backend.calibration_root()
        )
        try:
            calibration = SensorCalibration.load(directory, finger, backend.name)
        except CalibrationMissing as error:
            raise UsageError(f"tactile sensor {finger}: {error}") from None
        self.backend = backend
        self.finger = finger
        self.key = tactile_key(finger)
        self.pipeline = TactilePipeline(calibration, seed=backend.options.seed)
        backend.use_tactile_cameras()
        self._last_sequence = -1
        self._last_frame: TactileFrame | None = None
        self._stale_sent = False

    @classmethod
    def calibrated(cls, backend: Backend) -> bool:
        """Whether both fingers' calibration files for `backend`'s sensors are there and of
        the current formats (their arrays are not read)."""
        for finger in FINGERS:
            directory = sensor_dir(
                backend.name, backend.sensor_id(finger), finger, backend.calibration_root()
            )
            try:
                SensorCalibration.check(directory, backend.name)
            except CalibrationMissing:
                return False
        return True

    @classmethod
    def calibrate(cls, backend: Backend, open_scene: OpenScene) -> None:
        """Run every calibration stage for both of `backend`'s sensors, on the scenes
        `open_scene` opens, and keep the files where the constructor looks."""
        ids = {f: backend.sensor_id(f) for f in FINGERS}
        root = backend.calibration_root()
        kept_in = sensor_dir(backend.name, ids[FINGERS[0]], FINGERS[0], root).parent.parent
        print(
            f"the {backend.name} tactile sensors are not calibrated yet: calibrating them once"
            f" (cached in {kept_in})",
            file=sys.stderr,
        )
        stages.calibrate(stages.SceneProcedures(open_scene), backend.name, ids, STAGES, root)

    def poll(self, now_s: float) -> TactileFrame | None:
        camera = self.backend.devices.cameras.get(self.finger)
        frame = camera.latest() if camera is not None else None
        if frame is not None and frame.sequence > self._last_sequence:
            self._last_sequence = frame.sequence
            self._stale_sent = False
            self._last_frame = self.pipeline.process(
                frame.image, frame.capture_time_s, frame.sequence, self.finger
            )
            return self._last_frame
        last = self._last_frame
        overdue = last is not None and now_s - last.capture_time_s > STALE_AFTER_S
        if overdue and not self._stale_sent:
            self._stale_sent = True
            quality = dataclasses.replace(last.quality, stale=True)
            return dataclasses.replace(last, quality=quality)
        return None
