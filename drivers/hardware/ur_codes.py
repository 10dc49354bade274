"""The UR e-Series controller's codes as RTDE reports them: its robot modes (one table for
the arm's driver, which names a mode in its messages, and the controller emulator), the
runtime state of a running program, and what the safety status bits say is wrong."""

from __future__ import annotations

ROBOT_MODES = {
    -1: "NO_CONTROLLER",
    0: "DISCONNECTED",
    1: "CONFIRM_SAFETY",
    2: "BOOTING",
    3: "POWER_OFF",
    4: "POWER_ON",
    5: "IDLE",
    6: "BACKDRIVE",
    7: "RUNNING",
    8: "UPDATING_FIRMWARE",
}
ROBOT_MODE_RUNNING = 7
RUNTIME_PLAYING = 2  # runtime_state while a program runs
# safety_status_bits
NORMAL_BIT, REDUCED_BIT, PROTECTIVE_STOP_BIT, EMERGENCY_STOP_BIT = 0, 1, 2, 7
_SAFETY_BIT_NAMES = {
    3: "recovery mode",
    4: "safeguard stop",
    5: "system emergency stop",
    6: "robot emergency stop",
    8: "safety violation",
    9: "safety fault",
}


def safety_problem(bits: int) -> tuple[str, str] | None:
    """What is wrong with the safety status bits and how to fix it, or None when normal."""
    if bits & (1 << PROTECTIVE_STOP_BIT):
        return (
            f"protective stop (safety status bits 0x{bits:x})",
            "Find and remove its cause (a collision, a limit), then unlock the protective stop"
            " on the teach pendant (or the dashboard's 'unlock protective stop')",
        )
    if bits & (1 << EMERGENCY_STOP_BIT):
        return (
            f"emergency stop (safety status bits 0x{bits:x})",
            "Release the emergency stop button, then reset the robot on the teach pendant",
        )
    for bit, name in _SAFETY_BIT_NAMES.items():
        if bits & (1 << bit):
            return (
                f"{name} (safety status bits 0x{bits:x})",
                "Clear it on the teach pendant before running",
            )
    if not bits & ((1 << NORMAL_BIT) | (1 << REDUCED_BIT)):
        return (f"safety status bits 0x{bits:x} are not normal", "Check the teach pendant")
    return None
