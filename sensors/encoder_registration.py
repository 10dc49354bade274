"""Registration of encoder patches along the roller's rows, and what a calibration roll
learns with it: each frame's place on the printed pattern and the rows a full turn takes.

The patches are (row, bin) cells normalised to the bar contrast (`reference`'s encoder
patch). Two patches are compared by a truncated quadratic (`capped_cost`), so that a
contact covering part of the band costs at most the cap a cell; a shift is found at whole
rows first, then refined to a fraction of a row by Gauss-Newton on the Catmull-Rom sampled
rows (`register`).
"""

from __future__ import annotations

import math

import numpy as np

MAX_ROLL_RESIDUAL = 0.2  # of a calibration frame against its keyframe, in units of the cap
WRAP_MAX_RELATIVE_DISTANCE = 0.35  # the roll's repeat of frame 0, vs the median distance
WRAP_CHECK_FRAMES = 5  # early frames registered against their repeats to measure the turn
REFINE_ITERATIONS = 6
REFINE_TOLERANCE_PX = 2e-3


def mean_finite(values: np.ndarray) -> float:
    finite = values[values == values]  # not NaN
    return float(np.add.reduce(finite, axis=None)) / finite.size if finite.size else math.inf


def capped_cost(moving: np.ndarray, fixed: np.ndarray, tau2: float) -> float:
    d = moving - fixed
    d *= d
    return float(np.add.reduce(np.minimum(d, tau2, out=d), axis=None)) / d.size


def register(
    moving: np.ndarray,
    fixed: np.ndarray,
    tau2: float,
    shifts: range | None = None,
    *,
    start_px: float | None = None,
) -> tuple[float, np.ndarray]:
    """Shift s (rows, sub-pixel) with moving(r) ~ fixed(r - s), and the capped squared
    residual of every cell there (NaN in the rows fixed does not reach).

    From `start_px`, or else from the best whole shift of `shifts` refined by a parabola
    through it and its neighbours' costs: Gauss-Newton on the Catmull-Rom interpolation of
    fixed along the rows, the capped cells left out.
    """
    if start_px is None:
        whole, costs = register_whole(moving, fixed, tau2, shifts)
        shift = float(whole)
        k = whole - shifts.start
        if 0 < k < len(costs) - 1:
            left, mid, right = costs[k - 1], costs[k], costs[k + 1]
            curvature = left - 2 * mid + right
            if curvature > 0:
                shift += float(np.clip(0.5 * (left - right) / curvature, -0.5, 0.5))
    else:
        shift = float(start_px)
    for _ in range(REFINE_ITERATIONS):
        rows, sampled, slope = sample_rows(fixed, shift)
        error = moving[rows] - sampled
        slope_in = slope * (error * error < tau2)
        denominator = float(np.vdot(slope_in, slope))
        if denominator <= 1e-9:
            break
        step = -float(np.vdot(slope_in, error)) / denominator
        shift += min(max(step, -1.0), 1.0)
        if abs(step) < REFINE_TOLERANCE_PX:
            break
    rows, sampled, _ = sample_rows(fixed, shift)
    cells = np.full(moving.shape, np.nan, np.float32)
    error = moving[rows] - sampled
    error *= error
    cells[rows] = np.minimum(error, tau2, out=error)
    return shift, cells


def register_whole(
    moving: np.ndarray, fixed: np.ndarray, tau2: float, shifts: range
) -> tuple[int, np.ndarray]:
    """The whole shift of `shifts` with the least capped mean squared difference between
    moving(r) and fixed(r - s), and every shift's cost."""
    n = len(moving)
    costs = np.empty(len(shifts))
    for k, s in enumerate(shifts):
        d = moving[s:] - fixed[: n - s] if s >= 0 else moving[:s] - fixed[-s:]
        d *= d
        costs[k] = np.minimum(d, tau2, out=d).sum() / d.size
    return shifts.start + int(np.argmin(costs)), costs


def whole_shift_cells(moving: np.ndarray, fixed: np.ndarray, tau2: float, s: int) -> np.ndarray:
    """Capped squared differences of moving(r) and fixed(r - s), NaN beyond the overlap."""
    n = len(moving)
    cells = np.full(moving.shape, np.nan, np.float32)
    if s >= 0:
        d = moving[s:] - fixed[: n - s]
        cells[s:] = np.minimum(d * d, tau2)
    else:
        d = moving[:s] - fixed[-s:]
        cells[:s] = np.minimum(d * d, tau2)
    return cells


def shift_range(max_shift_px: float, n: int) -> range:
    reach = int(min(math.ceil(max_shift_px), n // 4))
    return range(-reach, reach + 1)


def sample_rows(fixed: np.ndarray, shift: float) -> tuple[slice, np.ndarray, np.ndarray]:
    """fixed and its slope along the rows at r - shift (Catmull-Rom cubic), for the rows r
    where the cubic's four samples lie inside fixed."""
    n = len(fixed)
    whole = math.floor(shift)
    # row r samples fixed at r - whole - t: between p1 = fixed[r - whole - 1] and
    # p2 = fixed[r - whole], a fraction u = 1 - t of the way from p1
    u = 1.0 - (shift - whole)
    first = max(whole + 2, 0)
    last = min(n - 1 + whole, n)  # exclusive
    lo, hi = first - whole, last - whole
    p0, p1, p2, p3 = (
        fixed[lo - 2 : hi - 2],
        fixed[lo - 1 : hi - 1],
        fixed[lo:hi],
        fixed[lo + 1 : hi + 1],
    )
    u2, u3 = u * u, u * u * u
    sampled = (
        np.float32(0.5 * (-u + 2 * u2 - u3)) * p0
        + np.float32(0.5 * (2 - 5 * u2 + 3 * u3)) * p1
        + np.float32(0.5 * (u + 4 * u2 - 3 * u3)) * p2
        + np.float32(0.5 * (u3 - u2)) * p3
    )
    # the slope: central differences at p1 and p2, interpolated linearly (smoother than
    # the cubic's own derivative, and less biased on the bars' sharp edges)
    slope = np.float32(0.5 * (1 - u)) * (p2 - p0) + np.float32(0.5 * u) * (p3 - p1)
    return slice(first, last), sampled, slope


# --- the calibration roll -----------------------------------------------------------------
def roll_positions(patches: np.ndarray, max_step_px: float, tau2: float) -> np.ndarray:
    """Pattern displacement of every calibration frame from frame 0 (rows, downwards).

    Each frame is registered to a keyframe, renewed once the pattern has moved
    `max_step_px` / 2 from it, so the registrations' small biases add up over a few
    dozen links a turn instead of over every frame.
    """
    n = patches.shape[1]
    full = shift_range(max_step_px, n)
    spacing = max_step_px / 2
    position = np.zeros(len(patches))
    key = 0
    for k in range(1, len(patches)):
        # from the last frame's offset to the keyframe and its last step
        last_step = position[k - 1] - position[k - 2] if k >= 2 else 0.0
        predicted = position[k - 1] + last_step - position[key]
        centre = round(predicted)
        near = range(max(centre - 3, full.start), min(centre + 4, full.stop))
        whole, _ = register_whole(patches[k], patches[key], tau2, near)
        shifts = near if near.start < whole < near.stop - 1 else full
        offset, cells = register(patches[k], patches[key], tau2, shifts)
        position[k] = position[key] + offset
        step = position[k] - position[k - 1]
        if abs(step) > max_step_px - 1.0 or abs(offset) > full.stop - 2:
            raise ValueError(
                f"calibration frames {k - 1} and {k} are {abs(step):.1f} rows of pattern apart,"
                f" at the limit max_step_px={max_step_px:g}: roll slower (1-2 deg a frame) or"
                " raise max_step_px"
            )
        if mean_finite(cells) > MAX_ROLL_RESIDUAL * tau2:
            raise ValueError(
                f"calibration frame {k} does not line up with frame {key} (the band differs"
                f" in {mean_finite(cells) / tau2:.0%} of its cells): the pattern moved more"
                f" than max_step_px={max_step_px:g} rows between frames, or something touched"
                " the roller"
            )
        if abs(position[k] - position[key]) >= spacing:
            key = k
    return position


def distance_to_first(patches: np.ndarray, reach: int, tau2: float) -> np.ndarray:
    """Every frame's least capped mean squared difference to frame 0 over whole shifts
    within +-reach rows."""
    first = patches[0]
    n = len(first)
    best = np.full(len(patches), np.inf)
    for s in range(-reach, reach + 1):
        if s >= 0:
            d = patches[:, s:] - first[None, : n - s]
        else:
            d = patches[:, :s] - first[None, -s:]
        np.square(d, out=d)
        np.minimum(d, tau2, out=d)
        np.minimum(best, d.reshape(len(d), -1).mean(axis=1), out=best)
    return best


def measure_turn(
    patches: np.ndarray, position: np.ndarray, max_step_px: float, tau2: float
) -> tuple[float, int]:
    """(rows a full turn displaces the pattern by, index of the first frame of the second
    turn), from where the roll's patches repeat its first ones."""
    steps = np.abs(np.diff(position))
    reach = math.ceil(float(np.median(steps)) / 2) + 1
    distance = distance_to_first(patches, reach, tau2)
    typical = float(np.median(distance))
    away = np.flatnonzero(distance > 0.5 * typical)
    if typical <= 0 or away.size == 0:
        raise ValueError("the calibration frames do not change: did the roller turn?")
    start = int(away[0])
    near = distance[start:] < WRAP_MAX_RELATIVE_DISTANCE * typical
    if not near.any():
        raise ValueError(
            "the calibration roll never comes back to its first frame: record a little more"
            f" than one full turn (got {len(patches)} frames over"
            f" {abs(position[-1] - position[0]):.0f} rows of pattern)"
        )
    # the first run of frames near frame 0 again (a roll over two turns repeats twice)
    run_start = start + int(np.argmax(near))
    run = np.flatnonzero(~near[run_start - start :])
    run_stop = run_start + (int(run[0]) if run.size else len(patches) - run_start)
    repeat = run_start + int(np.argmin(distance[run_start:run_stop]))
    turns = []
    for j in range(WRAP_CHECK_FRAMES):
        if repeat + j >= len(patches):
            break
        offset, _ = register(
            patches[repeat + j], patches[j], tau2, shift_range(max_step_px, patches.shape[1])
        )
        turns.append(position[repeat + j] - position[j] - offset)
    turn = float(np.median(turns))
    if abs(turn) < 4 * max_step_px:
        raise ValueError(f"the calibration roll's turn measured {turn:.1f} rows: too short")
    # the first turn ends half a step before the pattern has moved a full turn
    moved = np.abs(position - position[0])
    half_step = 0.5 * float(np.median(steps))
    beyond = np.flatnonzero(moved >= abs(turn) - half_step)
    first_repeat = int(beyond[0]) if beyond.size else len(patches)
    return abs(turn), first_repeat


def spread(positions: np.ndarray, turn: float, count: int) -> np.ndarray:
    """Indices into sorted `positions` of at most `count` references spread evenly over
    the turn (all of them if there are no more than `count`); distinct, increasing."""
    if len(positions) <= count:
        keep = np.flatnonzero(np.diff(positions, prepend=-math.inf) > 1e-6)
        return keep
    targets = positions[0] + turn * np.arange(count) / count
    nearest = np.clip(np.searchsorted(positions, targets), 1, len(positions) - 1)
    below = positions[nearest - 1]
    above = positions[nearest]
    nearest = np.where(targets - below < above - targets, nearest - 1, nearest)
    return np.unique(nearest)
