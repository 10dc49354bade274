"""The photometric calibration's ball presses: a press the load cell says did not reach the
ball is left out and another place pressed instead; a ball that is never reached stops the
procedure with a message."""

import numpy as np
import pytest

from trrg_bt.sensors.calibration import procedures
from trrg_bt.sensors.calibration.procedures import (
    MAX_PRESS_ATTEMPTS_PER_PRESS,
    MIN_PRESS_FORCE_SHARE,
    PRESS_FORCES_N,
    PRESSES_PER_FORCE,
    Press,
    ProcedureError,
)


def _scripted_presses(monkeypatch, read_n):
    """`procedures._press` replaced: the press at scene seed s reads `read_n(s, force_n)` N."""
    seeds = []

    def press(open_scene, seed, finger, force_n, unwarpers, references):
        seeds.append(seed)
        image = np.zeros((4, 4, 3), np.uint8)
        return Press(image, image, np.ones((4, 4), bool), read_n(seed, force_n))

    monkeypatch.setattr(procedures, "_press", press)
    return seeds


def test_every_press_kept_when_the_load_cell_reads_its_force(monkeypatch):
    seeds = _scripted_presses(monkeypatch, lambda seed, force_n: force_n)
    presses = procedures._pressed_home(None, "A", {}, {})
    wanted = [f for f in PRESS_FORCES_N for _ in range(PRESSES_PER_FORCE)]
    assert [p.normal_n for p in presses] == wanted
    assert seeds == list(range(len(wanted)))


def test_a_press_that_missed_the_ball_is_replaced_by_the_next_place(monkeypatch):
    missed = {1, 4, 5}  # seed 5 right after 4: two misses in a row for one press

    def read_n(seed, force_n):
        return 0.0 if seed in missed else force_n

    seeds = _scripted_presses(monkeypatch, read_n)
    presses = procedures._pressed_home(None, "A", {}, {})
    wanted = [f for f in PRESS_FORCES_N for _ in range(PRESSES_PER_FORCE)]
    assert [p.normal_n for p in presses] == wanted  # every force still pressed as often
    assert seeds == list(range(len(wanted) + len(missed)))


def test_a_press_under_the_force_share_counts_as_missed(monkeypatch):
    first = PRESS_FORCES_N[0]
    reads = {0: 0.9 * MIN_PRESS_FORCE_SHARE * first}  # a light graze, not a press
    seeds = _scripted_presses(monkeypatch, lambda seed, force_n: reads.get(seed, force_n))
    presses = procedures._pressed_home(None, "A", {}, {})
    assert presses[0].normal_n == first and seeds[:2] == [0, 1]


def test_a_ball_never_reached_stops_the_procedure(monkeypatch):
    seeds = _scripted_presses(monkeypatch, lambda seed, force_n: 0.0)
    with pytest.raises(ProcedureError, match="finger B: .* presses in a row"):
        procedures._pressed_home(None, "B", {}, {})
    assert seeds == list(range(MAX_PRESS_ATTEMPTS_PER_PRESS))
