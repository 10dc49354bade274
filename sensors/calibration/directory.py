"""One roller sensor's calibration directory: where it is, which file each stage writes
there, and the whole set checked (cheaply) or loaded, with the command to run when a file
is missing or was made for other hardware.

A sensor's calibration is five files in one directory per finger (each written and read
through `store`), plus the unwarp scale they were made at (settings.json):

    camera.npz       intrinsics, distortion, stator pose    (trrg-calibrate camera)
    reference.npz    no-contact references by encoder band  (trrg-calibrate reference)
    markers.json     the gel's marker size, pitch, darkness (trrg-calibrate reference)
    photometric.npz  colour -> gradient model               (trrg-calibrate photometric)
    stiffness.json   gel normal and shear stiffness          (trrg-calibrate photometric)

under `<root>/<backend>/<sensor id>/<finger>/`, with <root> `$TRRG_BT_CALIBRATION_DIR` or
`~/.cache/trrg-bt/calibration`. The sensor id names the physical sensor (for the
simulator, a fingerprint of its optics), so files made for one sensor are never applied
to another. A directory made before markers.json existed still loads: `markers` is then
None, and the pipeline measures the geometry from the reference table itself.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from trrg_bt.sensors import forces, markers, reference
from trrg_bt.sensors.calibration import camera, store
from trrg_bt.sensors.calibration.camera import CameraCalibration
from trrg_bt.sensors.calibration.store import CalibrationError
from trrg_bt.sensors.forces import GelStiffness
from trrg_bt.sensors.markers import MarkerGeometry
from trrg_bt.sensors.photometric import model
from trrg_bt.sensors.photometric.model import PhotometricModel
from trrg_bt.sensors.reference import ReferenceTable

CALIBRATION_DIR_ENV = "TRRG_BT_CALIBRATION_DIR"
STAGES = ("camera", "reference", "photometric")
CAMERA_FILE = "camera.npz"
REFERENCE_FILE = "reference.npz"
PHOTOMETRIC_FILE = "photometric.npz"
STIFFNESS_FILE = "stiffness.json"
MARKERS_FILE = "markers.json"
SETTINGS_FILE = "settings.json"
UNWARP_PX_PER_MM = 8.0  # the unwarped image's scale, both ways


@dataclass(frozen=True)
class _StageFile:
    name: str
    stage: str  # the `trrg-calibrate` stage that writes it
    form: store.FileFormat
    load: Callable[[Path], Any]


_FILES = (
    _StageFile(CAMERA_FILE, "camera", camera.FILE_FORMAT, CameraCalibration.load),
    _StageFile(REFERENCE_FILE, "reference", reference.FILE_FORMAT, ReferenceTable.load),
    _StageFile(PHOTOMETRIC_FILE, "photometric", model.FILE_FORMAT, PhotometricModel.load),
    _StageFile(STIFFNESS_FILE, "photometric", forces.FILE_FORMAT, GelStiffness.load),
)


_MARKERS = _StageFile(MARKERS_FILE, "reference", markers.FILE_FORMAT, MarkerGeometry.load)


class CalibrationMissing(CalibrationError):
    """A stage's files are absent or unusable; the message names the command to run."""


def calibration_root() -> Path:
    override = os.environ.get(CALIBRATION_DIR_ENV)
    return Path(override) if override else Path.home() / ".cache" / "trrg-bt" / "calibration"


def sensor_dir(backend: str, sensor_id: str, finger: str, root: Path | None = None) -> Path:
    return (root or calibration_root()) / backend / sensor_id / finger


def command_for(stage: str, backend: str) -> str:
    return f"trrg-calibrate {stage} --backend {backend}"


@dataclass(frozen=True)
class SensorCalibration:
    """Everything the perception pipeline needs for one roller's sensor."""

    finger: str
    camera: CameraCalibration
    reference: ReferenceTable
    photometric: PhotometricModel
    stiffness: GelStiffness
    markers: MarkerGeometry | None = None  # None: made before the geometry was stored
    px_per_mm: float = UNWARP_PX_PER_MM

    @classmethod
    def load(cls, directory: Path, finger: str, backend: str) -> SensorCalibration:
        """Load all stages from `directory`.

        Raises:
            CalibrationMissing: naming the first missing or unreadable stage and the
                `trrg-calibrate` command that makes it.
        """
        loaded = [_usable(directory, file, backend, file.load) for file in _FILES]
        geometry = None
        if (directory / MARKERS_FILE).exists():
            geometry = _usable(directory, _MARKERS, backend, MarkerGeometry.load)
        px_per_mm = UNWARP_PX_PER_MM
        settings = directory / SETTINGS_FILE
        if settings.exists():
            px_per_mm = float(json.loads(settings.read_text()).get("px_per_mm", px_per_mm))
        return cls(finger, *loaded, geometry, px_per_mm)

    @staticmethod
    def check(directory: Path, backend: str) -> None:
        """Raise what `load` would raise for a missing file or one of another kind or
        format version, without reading the files' arrays.

        Raises:
            CalibrationMissing: as `load`.
        """
        for file in _FILES:
            _usable(directory, file, backend, lambda path, form=file.form: store.check(path, form))
        if (directory / MARKERS_FILE).exists():
            _usable(directory, _MARKERS, backend, lambda path: store.check(path, _MARKERS.form))


def _usable(directory: Path, file: _StageFile, backend: str, read: Callable[[Path], Any]):
    """`read(directory / file.name)`, its failures turned into the command to run."""
    path = directory / file.name
    command = command_for(file.stage, backend)
    if not path.exists():
        raise CalibrationMissing(f"no {file.stage} calibration at {path}: run `{command}`")
    try:
        return read(path)
    except (OSError, ValueError, KeyError) as error:
        raise CalibrationMissing(
            f"{path} cannot be used ({error}): run `{command}` again"
        ) from None


def write_settings(directory: Path, px_per_mm: float = UNWARP_PX_PER_MM) -> None:
    """The unwarped image's scale, written whole like the stages' files (the cache is
    shared: a process loading it must not read half of this one)."""
    directory.mkdir(parents=True, exist_ok=True)
    store.save_text(directory / SETTINGS_FILE, json.dumps({"px_per_mm": px_per_mm}, indent=2))
