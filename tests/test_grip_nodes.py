"""grasp, centre_pinch and release (plugins/grip.py): their success and failure paths on the
mock backend."""

from __future__ import annotations

import pytest
from node_helpers import TICK_S, fingers, run_yaml, tree

from trrg_bt.hand_model.limits import MAX_GRIP_POSITION_M
from trrg_bt.plugins.grip import Grasp, Release
from trrg_bt.testing import run_behaviour

# --- grasp --------------------------------------------------------------------------------


def test_grasp_presses_both_fingers_with_force_n_and_keeps_rollers_locked(mock_backend):
    backend = mock_backend("pen")
    result, blackboard = run_behaviour(Grasp("grasp", params={"force_n": 8.0}), backend)
    assert result.outcome == "success", result.message
    for state in fingers(blackboard).values():
        assert state.grip_force_n == pytest.approx(8.0, abs=1.0)
    assert backend.ground_truth().pen.held
    for command in backend.hand_commands()[:-1]:  # the last is the run's safe stop
        for finger in command.fingers.values():
            assert finger.grip_force_limit_n == 8.0
            assert finger.roller_angle_rad is not None  # position mode: locked


def test_grasp_to_width_m_stops_there(mock_backend):
    result, blackboard = run_behaviour(
        Grasp("grasp", params={"width_m": 0.03}), mock_backend("pen")
    )
    assert result.outcome == "success", result.message
    for state in fingers(blackboard).values():
        assert state.grip_position_m == pytest.approx(0.015, abs=0.0005)


def test_grasp_to_a_width_the_object_blocks_fails_at_the_timeout(mock_backend):
    grasp = Grasp("grasp", params={"width_m": 0.004, "timeout_s": 1.5})
    result, _ = run_behaviour(grasp, mock_backend("pen"))
    assert result.outcome == "failure"
    assert "pressing at the force_n limit" in result.message
    assert result.message.endswith("after 1.5 s")
    assert result.sim_time_s == pytest.approx(1.5, abs=TICK_S)


def test_grasp_times_out_naming_the_fingers_without_contact(mock_backend):
    result, _ = run_behaviour(Grasp("grasp", params={"timeout_s": 0.2}), mock_backend("pen"))
    assert result.outcome == "failure"
    assert result.message == "no contact on fingers A and B after 0.2 s"
    assert result.failing_path == "grasp"
    assert result.sim_time_s == pytest.approx(0.2, abs=TICK_S)


def test_grasp_on_nothing_fails_once_both_fingers_have_closed(mock_backend):
    result, _ = run_behaviour(Grasp("grasp", params={"timeout_s": 5.0}), mock_backend("empty"))
    assert result.outcome == "failure"
    assert result.message == "both fingers closed fully without touching anything"
    assert result.sim_time_s < 1.0  # 80 mm at 0.1 m/s, long before the timeout


def test_grasp_force_n_below_its_tolerance_is_rejected():
    with pytest.raises(ValueError, match="must exceed force_tolerance_n"):
        Grasp("grasp", params={"force_n": 0.5})


# --- centre_pinch -------------------------------------------------------------------------

# Finger B starts nearer: it reaches the pen first and pushes it towards A before A closes.
OFF_CENTRE_START_M = (0.035, 0.006)


def _pinch_centre_m(blackboard) -> float:
    state = fingers(blackboard)
    return (state["A"].grip_position_m - state["B"].grip_position_m) / 2


def _grasp_then_centre(stiffness_n_m: float) -> str:
    return tree(f"""
        sequence:
          children:
            - grasp: {{force_n: 6.0}}
            - parallel:
                policy: success_on_one
                children:
                  - centre_pinch: {{stiffness_n_m: {stiffness_n_m}}}
                  - wait: {{duration_s: 1.0}}
        """)


def test_grasp_from_an_uneven_start_leaves_the_pinch_off_the_mid_plane(mock_backend, trrg_plugins):
    backend = mock_backend("pen", grip_start_m=OFF_CENTRE_START_M)
    run = run_yaml(_grasp_then_centre(0.0), backend, trrg_plugins)
    assert run.result.outcome == "success", run.result.message
    assert _pinch_centre_m(run.blackboard) > 0.003  # without a spring nothing brings it back


def test_centre_pinch_brings_the_pinch_back_and_keeps_the_squeeze(mock_backend, trrg_plugins):
    backend = mock_backend("pen", grip_start_m=OFF_CENTRE_START_M)
    run = run_yaml(_grasp_then_centre(300.0), backend, trrg_plugins)
    assert run.result.outcome == "success", run.result.message
    assert abs(_pinch_centre_m(run.blackboard)) < 0.001
    for state in fingers(run.blackboard).values():
        assert state.grip_force_n == pytest.approx(6.0, abs=1.0)
    commands = [c.fingers for c in backend.hand_commands()[:-1]]  # the last: the safe stop
    splits = [c["A"].grip_force_limit_n - c["B"].grip_force_limit_n for c in commands]
    assert max(splits) > 1.0  # A, which the pen was pushed towards, pressed harder ...
    for c in commands:  # ... out of the same squeeze, never more than the split allows
        assert (c["A"].grip_force_limit_n + c["B"].grip_force_limit_n) / 2 == pytest.approx(6.0)
        assert abs(c["A"].grip_force_limit_n - c["B"].grip_force_limit_n) <= 2 * 2.0 + 1e-9
    assert commands[-1]["A"].grip_force_limit_n == commands[-1]["B"].grip_force_limit_n == 6.0


# --- release ------------------------------------------------------------------------------


def test_release_opens_both_fingers_fully(mock_backend):
    backend = mock_backend("empty", grip_start_m=(0.01, 0.01))
    result, blackboard = run_behaviour(Release("release"), backend)
    assert result.outcome == "success", result.message
    for state in fingers(blackboard).values():
        assert state.grip_position_m == pytest.approx(MAX_GRIP_POSITION_M, abs=0.002)
    assert result.sim_time_s == pytest.approx(0.7, abs=0.05)  # 70 mm at 0.1 m/s


def test_release_one_finger_to_a_width_leaves_the_other(mock_backend):
    backend = mock_backend("empty", grip_start_m=(0.01, 0.02))
    release = Release("release", params={"finger": "A", "width_m": 0.05})
    result, blackboard = run_behaviour(release, backend)
    assert result.outcome == "success", result.message
    assert fingers(blackboard)["A"].grip_position_m == pytest.approx(0.03, abs=0.002)
    assert fingers(blackboard)["B"].grip_position_m == pytest.approx(0.02)


def test_release_never_closes_a_finger(mock_backend):
    backend = mock_backend("empty", grip_start_m=(0.06, 0.06))
    result, _ = run_behaviour(Release("release", params={"position_m": 0.03}), backend)
    assert result.outcome == "success"
    assert result.ticks == 1
    for command in backend.hand_commands():
        assert all(f.grip_position_m >= 0.06 for f in command.fingers.values())


def test_release_fails_if_the_fingers_are_not_open_by_the_timeout(mock_backend):
    backend = mock_backend("empty", grip_start_m=(0.01, 0.01))
    result, _ = run_behaviour(Release("release", params={"timeout_s": 0.1}), backend)
    assert result.outcome == "failure"
    assert "finger A at 20.0 mm, 60.0 mm short of 80.0 mm" in result.message
    assert result.message.endswith("after 0.1 s")


def test_release_takes_a_position_or_a_width_not_both():
    with pytest.raises(ValueError, match="position_m or width_m, not both"):
        Release("release", params={"position_m": 0.03, "width_m": 0.06})
