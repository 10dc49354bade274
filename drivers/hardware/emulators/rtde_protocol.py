"""RTDE, protocol version 2, as the emulated UR controller speaks it: the message types,
the variable types and their binary formats, the output and input variables a recipe may
name, how each output is read off the emulated robot, and a recipe's packing."""

from __future__ import annotations

import struct
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from trrg_bt.drivers.hardware.emulators.ur_robot import Robot

RTDE_REQUEST_PROTOCOL_VERSION = 86  # 'V'
RTDE_GET_URCONTROL_VERSION = 118  # 'v'
RTDE_TEXT_MESSAGE = 77  # 'M'
RTDE_DATA_PACKAGE = 85  # 'U'
RTDE_CONTROL_PACKAGE_SETUP_OUTPUTS = 79  # 'O'
RTDE_CONTROL_PACKAGE_SETUP_INPUTS = 73  # 'I'
RTDE_CONTROL_PACKAGE_START = 83  # 'S'
RTDE_CONTROL_PACKAGE_PAUSE = 80  # 'P'

TYPE_FORMATS = {
    "BOOL": "?",
    "UINT8": "B",
    "UINT32": "I",
    "UINT64": "Q",
    "INT32": "i",
    "DOUBLE": "d",
    "VECTOR3D": "3d",
    "VECTOR6D": "6d",
    "VECTOR6INT32": "6i",
    "VECTOR6UINT32": "6I",
}

# Output variables of the RTDE guide (e-Series) and their types.
OUTPUT_TYPES: dict[str, str] = {
    "timestamp": "DOUBLE",
    **{
        name: "VECTOR6D"
        for name in (
            "target_q",
            "target_qd",
            "target_qdd",
            "target_current",
            "target_moment",
            "actual_q",
            "actual_qd",
            "actual_current",
            "actual_current_window",
            "joint_control_output",
            "actual_TCP_pose",
            "actual_TCP_speed",
            "actual_TCP_force",
            "target_TCP_pose",
            "target_TCP_speed",
            "joint_temperatures",
            "actual_joint_voltage",
            "ft_raw_wrench",
            "payload_inertia",
            "actual_current_as_torque",
            "joint_position_deviation_ratio",
        )
    },
    "actual_digital_input_bits": "UINT64",
    "actual_digital_output_bits": "UINT64",
    "actual_execution_time": "DOUBLE",
    "robot_mode": "INT32",
    "joint_mode": "VECTOR6INT32",
    "safety_mode": "INT32",
    "safety_status": "INT32",
    "actual_tool_accelerometer": "VECTOR3D",
    "speed_scaling": "DOUBLE",
    "target_speed_fraction": "DOUBLE",
    "actual_momentum": "DOUBLE",
    "actual_main_voltage": "DOUBLE",
    "actual_robot_voltage": "DOUBLE",
    "actual_robot_current": "DOUBLE",
    "runtime_state": "UINT32",
    "elbow_position": "VECTOR3D",
    "elbow_velocity": "VECTOR3D",
    "robot_status_bits": "UINT32",
    "safety_status_bits": "UINT32",
    "analog_io_types": "UINT32",
    "standard_analog_input0": "DOUBLE",
    "standard_analog_input1": "DOUBLE",
    "standard_analog_output0": "DOUBLE",
    "standard_analog_output1": "DOUBLE",
    "io_current": "DOUBLE",
    "tool_mode": "UINT32",
    "tool_analog_input_types": "UINT32",
    "tool_analog_input0": "DOUBLE",
    "tool_analog_input1": "DOUBLE",
    "tool_output_voltage": "INT32",
    "tool_output_current": "DOUBLE",
    "tool_temperature": "DOUBLE",
    "tcp_force_scalar": "DOUBLE",
    "payload": "DOUBLE",
    "payload_cog": "VECTOR3D",
    "script_control_line": "UINT32",
    "collision_detection_ratio": "DOUBLE",
    "output_bit_registers0_to_31": "UINT32",
    "output_bit_registers32_to_63": "UINT32",
    "input_bit_registers0_to_31": "UINT32",
    "input_bit_registers32_to_63": "UINT32",
    **{f"output_int_register_{i}": "INT32" for i in range(48)},
    **{f"output_double_register_{i}": "DOUBLE" for i in range(48)},
    **{f"input_int_register_{i}": "INT32" for i in range(48)},
    **{f"input_double_register_{i}": "DOUBLE" for i in range(48)},
}
INPUT_TYPES: dict[str, str] = {
    "input_bit_registers0_to_31": "UINT32",
    "input_bit_registers32_to_63": "UINT32",
    **{f"input_int_register_{i}": "INT32" for i in range(48)},
    **{f"input_double_register_{i}": "DOUBLE" for i in range(48)},
    **{
        name: "UINT8"
        for name in (
            "standard_digital_output_mask",
            "standard_digital_output",
            "configurable_digital_output_mask",
            "configurable_digital_output",
            "tool_digital_output_mask",
            "tool_digital_output",
            "standard_analog_output_mask",
            "standard_analog_output_type",
        )
    },
    "standard_analog_output_0": "DOUBLE",
    "standard_analog_output_1": "DOUBLE",
    "speed_slider_mask": "UINT32",
    "speed_slider_fraction": "DOUBLE",
    "external_force_torque": "VECTOR6D",
}


def value_count(type_name: str) -> int:
    fmt = TYPE_FORMATS[type_name]
    return int(fmt[:-1]) if len(fmt) > 1 else 1


def output_getters(robot: Robot) -> dict[str, Callable[[], Any]]:
    """How each output variable is read off the robot (the rest report zeros)."""
    arm, regs = robot.arm, robot.registers

    def q() -> list[float]:
        return arm.q.tolist()

    def pose() -> list[float]:
        return arm.pose().as_list()

    getters: dict[str, Callable[[], Any]] = {
        "timestamp": lambda: robot.time_s,
        "actual_q": q,
        "target_q": q,
        "actual_TCP_pose": pose,
        "target_TCP_pose": pose,
        "actual_TCP_speed": arm.tcp_speed,
        "target_TCP_speed": arm.tcp_speed,
        "robot_mode": lambda: robot.robot_mode,
        "safety_mode": lambda: robot.safety_mode,
        "safety_status": lambda: robot.safety_mode,
        "runtime_state": lambda: robot.runtime_state,
        "robot_status_bits": lambda: robot.robot_status_bits,
        "safety_status_bits": lambda: robot.safety_status_bits,
        "joint_mode": lambda: [253] * 6,  # JOINT_RUNNING_MODE
        "joint_temperatures": lambda: [32.0] * 6,
        "actual_main_voltage": lambda: 48.0,
        "actual_robot_voltage": lambda: 48.0,
        "speed_scaling": lambda: 1.0,
        "target_speed_fraction": lambda: 1.0,
        "actual_execution_time": lambda: 0.2,
        "output_bit_registers0_to_31": lambda: regs.output_bits & 0xFFFFFFFF,
        "output_bit_registers32_to_63": lambda: regs.output_bits >> 32,
        "input_bit_registers0_to_31": lambda: regs.input_bits & 0xFFFFFFFF,
        "input_bit_registers32_to_63": lambda: regs.input_bits >> 32,
    }
    for i in range(48):
        getters[f"output_int_register_{i}"] = lambda i=i: regs.output_int[i]
        getters[f"output_double_register_{i}"] = lambda i=i: regs.output_double[i]
        getters[f"input_int_register_{i}"] = lambda i=i: regs.input_int[i]
        getters[f"input_double_register_{i}"] = lambda i=i: regs.input_double[i]
    for name, type_name in OUTPUT_TYPES.items():
        if name not in getters:
            zero = 0.0 if TYPE_FORMATS[type_name][-1] == "d" else 0
            count = value_count(type_name)
            value = zero if count == 1 else [zero] * count
            getters[name] = lambda v=value: v
    return getters


@dataclass
class Recipe:
    recipe_id: int
    names: list[str]
    types: list[str]
    struct: struct.Struct
    frequency_hz: float = 125.0
    due: float = 0.0  # frames accumulate frequency / 500 until a package is due


def make_recipe(recipe_id: int, names: list[str], types: list[str], frequency: float) -> Recipe:
    fmt = ">B" + "".join(TYPE_FORMATS[t] for t in types)
    return Recipe(recipe_id, names, types, struct.Struct(fmt), frequency)


def rtde_message(kind: int, payload: bytes) -> bytes:
    return struct.pack(">HB", len(payload) + 3, kind) + payload
