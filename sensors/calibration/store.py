"""How every calibration file is written and read: one format version per kind of file, one
error type, and one rule on a mismatch (the file is not read: recalibrate).

A calibration file is an .npz of named arrays or a small JSON object (by its suffix), with
its kind's format version under `FileFormat.version_key`. `check` looks at a file without
reading its arrays, so that `launch` can decide cheaply whether a calibration must run
before the sensors load; `load_npz` and `load_json` check the same and return the contents.
"""

from __future__ import annotations

import json
import os
import tempfile
import zipfile
from collections.abc import Callable, Collection, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np


class CalibrationError(ValueError):
    """Calibration input or a calibration file that cannot be used: which, why, what to do."""


@dataclass(frozen=True)
class FileFormat:
    """One kind of calibration file: what it holds (for messages), its format version, the
    fields it must have besides the version, and the key the version is stored under."""

    kind: str
    version: int
    fields: tuple[str, ...]
    version_key: str = "format_version"


def save_npz(
    path: str | Path, form: FileFormat, arrays: Mapping[str, Any], *, compressed: bool = False
) -> Path:
    """Write `arrays` and the format version to the .npz at `path`; returns the path."""
    writer = np.savez_compressed if compressed else np.savez
    return _write_whole(
        Path(path),
        lambda file: writer(file, **{form.version_key: np.int64(form.version)}, **arrays),
    )


def load_npz(path: str | Path, form: FileFormat) -> dict[str, np.ndarray]:
    """Every array of a file written by `save_npz` with `form` (the version's included).

    Raises:
        FileNotFoundError: there is no such file.
        CalibrationError: not such a file, of another format version, or lacking fields.
    """
    with _open_npz(Path(path), form) as data:
        return dict(data)


def save_json(path: str | Path, form: FileFormat, values: Mapping[str, Any]) -> Path:
    """Write `values` and the format version as a JSON object; returns the path."""
    return save_text(path, json.dumps({form.version_key: form.version, **values}, indent=2))


def save_text(path: str | Path, text: str) -> Path:
    """Write `text` (UTF-8) whole, as the other files are; returns the path."""
    return _write_whole(Path(path), lambda file: file.write(text.encode()))


def _write_whole(path: Path, write: Callable[[BinaryIO], object]) -> Path:
    """`write(file)` into a file beside `path`, then renamed onto it: a reader (a trial
    worker loading the cache while another process calibrates) sees the old file or the
    new one, never half of one, and a write that fails leaves the old file as it was."""
    handle, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    try:
        with os.fdopen(handle, "wb") as file:
            write(file)
        os.chmod(temporary, 0o644)  # as an ordinary file, not mkstemp's owner-only
        os.replace(temporary, path)
    except BaseException:
        os.unlink(temporary)
        raise
    return path


def load_json(path: str | Path, form: FileFormat) -> dict[str, Any]:
    """The values of a file written by `save_json` with `form` (the version's included).

    Raises:
        FileNotFoundError: there is no such file.
        CalibrationError: not such a file, of another format version, or lacking fields.
    """
    path = Path(path)
    _check_exists(path, form)
    try:
        values = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise CalibrationError(
            f"{path}: not a {form.kind} file (not readable JSON: {error})"
        ) from error
    if not isinstance(values, dict):
        raise CalibrationError(f"{path}: not a {form.kind} file (not a JSON object)")
    _check_contents(path, form, values.get(form.version_key), values)
    return values


def check(path: str | Path, form: FileFormat) -> None:
    """Raise what loading `path` as `form` would raise for its kind, version or fields,
    without reading its arrays."""
    path = Path(path)
    if path.suffix == ".json":
        load_json(path, form)
        return
    with _open_npz(path, form):
        pass


def _check_exists(path: Path, form: FileFormat) -> None:
    if not path.is_file():
        raise FileNotFoundError(f"no {form.kind} file at {path}")


def _check_contents(path: Path, form: FileFormat, version: Any, names: Collection[str]) -> None:
    """The version found (None: none stored) is `form`'s, and every field is there."""
    if version is None:
        raise CalibrationError(f"{path}: not a {form.kind} file (no {form.version_key})")
    if version != form.version:
        raise CalibrationError(
            f"{path}: {form.kind} of format {version}; this code reads format {form.version}:"
            " recalibrate, or read it with the trrg-bt version that wrote it"
        )
    missing = [name for name in form.fields if name not in names]
    if missing:
        raise CalibrationError(
            f"{path}: calibration file lacks {', '.join(missing)}: a damaged {form.kind}"
        )


def _open_npz(path: Path, form: FileFormat) -> np.lib.npyio.NpzFile:
    """The open .npz at `path`, its version and field names checked (arrays not read)."""
    _check_exists(path, form)
    try:
        data = np.load(path, allow_pickle=False)
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as error:
        raise CalibrationError(
            f"{path}: not a {form.kind} file (not a readable .npz file: {error})"
        ) from error
    if not isinstance(data, np.lib.npyio.NpzFile):
        raise CalibrationError(f"{path}: not a {form.kind} file (a single array, not an .npz)")
    try:
        version = int(data[form.version_key]) if form.version_key in data.files else None
        _check_contents(path, form, version, data.files)
    except BaseException:
        data.close()
        raise
    return data
