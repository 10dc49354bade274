"""Run the calibration stages for a backend's tactile sensors and write their files.

`trrg-calibrate` and the simulator's first tactile run (through
`TactileSensor.calibrate`) both come here. Stages build on each other: the reference
table is recorded through the calibrated camera's unwarp, the photometric model from
presses looked up in the reference table. What each stage measures comes from a
`Procedures`: the simulator's calibration scenes (`procedures.py`), or a person at the
real hand (`guided.py`); the files and their order are the same.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Protocol

from trrg_bt.hal.sensor import OpenScene
from trrg_bt.hand_model.limits import FINGERS
from trrg_bt.hand_model.roller_geometry import RollerGeometry
from trrg_bt.sensors.calibration import procedures
from trrg_bt.sensors.calibration.camera import CameraCalibration
from trrg_bt.sensors.calibration.directory import (
    CAMERA_FILE,
    MARKERS_FILE,
    PHOTOMETRIC_FILE,
    REFERENCE_FILE,
    STAGES,
    STIFFNESS_FILE,
    UNWARP_PX_PER_MM,
    CalibrationMissing,
    sensor_dir,
    write_settings,
)
from trrg_bt.sensors.forces import GelStiffness
from trrg_bt.sensors.photometric.model import PhotometricModel
from trrg_bt.sensors.reference import ReferenceTable, measure_marker_geometry
from trrg_bt.sensors.roller_print import gel_region
from trrg_bt.sensors.unwarp import Unwarper


class Procedures(Protocol):
    """What each stage measures, for both fingers."""

    def cameras(self) -> dict[str, CameraCalibration]: ...

    def references(
        self, unwarpers: dict[str, Unwarper], px_per_mm: float
    ) -> dict[str, ReferenceTable]: ...

    def photometric(
        self,
        unwarpers: dict[str, Unwarper],
        tables: dict[str, ReferenceTable],
        px_per_mm: float,
    ) -> dict[str, tuple[PhotometricModel, GelStiffness]]: ...


class SceneProcedures:
    """The stages on a simulated backend's calibration scenes (`procedures.py`)."""

    def __init__(self, open_scene: OpenScene):
        self.open_scene = open_scene

    def cameras(self) -> dict[str, CameraCalibration]:
        return procedures.calibrate_cameras(self.open_scene)

    def references(self, unwarpers, px_per_mm):
        return procedures.calibrate_references(self.open_scene, unwarpers, px_per_mm)

    def photometric(self, unwarpers, tables, px_per_mm):
        return procedures.calibrate_photometric(self.open_scene, unwarpers, tables, px_per_mm)


def calibrate(
    measure: Procedures,
    backend_name: str,
    sensor_ids: dict[str, str],
    stages: Sequence[str] = STAGES,
    root: Path | None = None,
    report: Callable[[str], None] = lambda line: print(line, file=sys.stderr),
) -> dict[str, Path]:
    """Run `stages` (in their natural order) for both fingers with the measurements of
    `measure` (`SceneProcedures` on a simulator); returns each finger's dir. Later stages
    read the files of earlier ones, so `photometric` alone needs `camera` and `reference`
    done before: what a stage needs is checked before it measures anything.

    Raises:
        CalibrationMissing: a stage needs an earlier stage's files that are not there.
        procedures.ProcedureError: a procedure did not get what it needs.
    """
    unknown = sorted(set(stages) - set(STAGES))
    if unknown:
        raise ValueError(f"unknown calibration stage(s) {unknown}; the stages are {STAGES}")
    dirs = {f: sensor_dir(backend_name, sensor_ids[f], f, root) for f in FINGERS}
    for directory in dirs.values():
        write_settings(directory, UNWARP_PX_PER_MM)
    px_per_mm = UNWARP_PX_PER_MM
    if "camera" in stages:
        report(f"calibrating the {backend_name} tactile cameras from the checkerboard views")
        for finger, camera in measure.cameras().items():
            camera.save(dirs[finger] / CAMERA_FILE)
            report(f"  {finger}: reprojection {camera_rms(camera):.3f} px")
    if "reference" in stages or "photometric" in stages:
        unwarpers = {f: _unwarper(dirs[f], backend_name, px_per_mm) for f in FINGERS}
    if "reference" in stages:
        report("recording the reference frames: both rollers turning slowly, nothing in contact")
        tables = measure.references(unwarpers, px_per_mm)
        for finger, table in tables.items():
            table.save(dirs[finger] / REFERENCE_FILE)
            region = gel_region(unwarpers[finger].visible_mask, px_per_mm)
            try:
                geometry = measure_marker_geometry(table, region)
            except ValueError as error:
                raise procedures.ProcedureError(f"finger {finger}: {error}") from None
            geometry.save(dirs[finger] / MARKERS_FILE)
            report(
                f"  {finger}: {len(table)} references; markers"
                f" {geometry.diameter_px / px_per_mm:.2f} mm across,"
                f" {geometry.pitch_px / px_per_mm:.2f} mm apart, {geometry.darkness:.2f} dark"
            )
    if "photometric" in stages:
        report("pressing the calibration ball: colour-to-gradient model and gel stiffness")
        tables = {f: _table(dirs[f], backend_name) for f in FINGERS}
        fitted = measure.photometric(unwarpers, tables, px_per_mm)
        for finger, (model, stiffness) in fitted.items():
            model.save(dirs[finger] / PHOTOMETRIC_FILE)
            stiffness.save(dirs[finger] / STIFFNESS_FILE)
            report(
                f"  {finger}: normal {stiffness.normal_n_per_mm:.2f} N/mm,"
                f" shear {stiffness.shear_n_per_mm:.2f} N/mm"
            )
    return dirs


def check_inputs(
    backend_name: str,
    sensor_ids: dict[str, str],
    stages: Sequence[str],
    root: Path | None = None,
) -> None:
    """What `calibrate` would find missing, found before anything is started: an earlier
    stage's file that a stage reads and that neither exists nor is made on the way.

    Raises:
        CalibrationMissing: naming the file and the command that makes it.
    """
    needs = []
    if ("reference" in stages or "photometric" in stages) and "camera" not in stages:
        needs.append((CAMERA_FILE, "camera"))
    if "photometric" in stages and "reference" not in stages:
        needs.append((REFERENCE_FILE, "reference"))
    for finger in FINGERS:
        directory = sensor_dir(backend_name, sensor_ids[finger], finger, root)
        for name, stage in needs:
            if not (directory / name).exists():
                raise CalibrationMissing(
                    f"no {stage} calibration at {directory / name}: run `trrg-calibrate"
                    f" {stage} --backend {backend_name}` first"
                )


def camera_rms(camera: CameraCalibration) -> float:
    quality = getattr(camera, "quality", None)
    return float(getattr(quality, "reprojection_rms_px", float("nan")))


def _unwarper(directory: Path, backend_name: str, px_per_mm: float) -> Unwarper:
    path = directory / CAMERA_FILE
    if not path.exists():
        raise CalibrationMissing(
            f"no camera calibration at {path}: run `trrg-calibrate camera --backend"
            f" {backend_name}` first"
        )
    return Unwarper(CameraCalibration.load(path), RollerGeometry(), px_per_mm)


def _table(directory: Path, backend_name: str) -> ReferenceTable:
    path = directory / REFERENCE_FILE
    if not path.exists():
        raise CalibrationMissing(
            f"no reference table at {path}: run `trrg-calibrate reference --backend"
            f" {backend_name}` first"
        )
    return ReferenceTable.load(path)
