"""Point clouds as PLY files (ASCII or binary little-endian), x y z in metres with an
optional 8-bit colour per point."""

from __future__ import annotations

from pathlib import Path

import numpy as np

FORMATS = ("ascii", "binary")


def write_ply(
    path: str | Path,
    points_m: np.ndarray,
    colours: np.ndarray | None = None,
    format: str = "binary",
) -> Path:
    """Write `points_m` (N x 3) and `colours` (N x 3 uint8, or None) to `path`.

    Raises:
        ValueError: wrong shapes or an unknown format.
    """
    points = np.asarray(points_m, dtype="<f4")
    if points.ndim != 2 or points.shape[1] != 3:
        raise ValueError(f"points must be N x 3, got shape {points.shape}")
    if colours is not None and np.shape(colours) != points.shape:
        raise ValueError(f"colours must be N x 3 like the points, got {np.shape(colours)}")
    if format not in FORMATS:
        raise ValueError(f"PLY format '{format}': use one of {', '.join(FORMATS)}")
    header = ["ply", f"format {'ascii' if format == 'ascii' else 'binary_little_endian'} 1.0"]
    header += ["comment trrg-bt tactile scan, metres", f"element vertex {len(points)}"]
    header += [f"property float {axis}" for axis in "xyz"]
    if colours is not None:
        header += [f"property uchar {channel}" for channel in ("red", "green", "blue")]
    header.append("end_header")
    path = Path(path)
    with path.open("wb") as out:
        out.write(("\n".join(header) + "\n").encode("ascii"))
        if format == "ascii":
            rows = [" ".join(f"{c:.6g}" for c in p) for p in points]
            if colours is not None:
                rows = [
                    f"{r} {a} {b} {c}"
                    for r, (a, b, c) in zip(rows, np.asarray(colours, int), strict=True)
                ]
            out.write(("\n".join(rows) + ("\n" if rows else "")).encode("ascii"))
        else:
            fields = [("x", "<f4"), ("y", "<f4"), ("z", "<f4")]
            if colours is not None:
                fields += [("red", "u1"), ("green", "u1"), ("blue", "u1")]
            table = np.empty(len(points), dtype=fields)
            for i, axis in enumerate("xyz"):
                table[axis] = points[:, i]
            if colours is not None:
                for i, channel in enumerate(("red", "green", "blue")):
                    table[channel] = np.asarray(colours)[:, i]
            out.write(table.tobytes())
    return path


def read_ply(path: str | Path) -> tuple[np.ndarray, np.ndarray | None]:
    """The points (N x 3, float) and colours (N x 3 uint8 or None) of a PLY file this module
    wrote (for checks and for the scorers).

    Raises:
        ValueError: a file that is not such a PLY.
    """
    data = Path(path).read_bytes()
    end = data.find(b"end_header\n")
    if not data.startswith(b"ply\n") or end < 0:
        raise ValueError(f"{path}: not a PLY file")
    header = data[:end].decode("ascii").splitlines()
    count = next(
        (int(line.split()[2]) for line in header if line.startswith("element vertex")), None
    )
    if count is None:
        raise ValueError(f"{path}: no vertex element")
    coloured = any(line.endswith(" red") for line in header)
    body = data[end + len(b"end_header\n") :]
    if "format ascii 1.0" in header:
        values = np.array(body.split(), float).reshape(count, 6 if coloured else 3)
        colours = values[:, 3:].astype(np.uint8) if coloured else None
        return values[:, :3], colours
    fields = [("x", "<f4"), ("y", "<f4"), ("z", "<f4")]
    if coloured:
        fields += [("red", "u1"), ("green", "u1"), ("blue", "u1")]
    table = np.frombuffer(body, dtype=fields, count=count)
    points = np.stack([table[a] for a in "xyz"], axis=1).astype(float)
    colours = np.stack([table[c] for c in ("red", "green", "blue")], axis=1) if coloured else None
    return points, colours
