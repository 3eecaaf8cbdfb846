"""The RTDE variables the emulated controller knows, their wire types and packing.

Names and types follow Universal Robots' "Real-Time Data Exchange (RTDE) Guide" (the
table of controller outputs and inputs) and ur_rtde's ``robot_state.cpp``, which reads
each variable with the size its type gives. A name not listed here is answered
``NOT_FOUND`` in the setup reply, as the real controller does (ur_rtde then throws).
"""

from __future__ import annotations

import re
import struct
from typing import Any

#: Wire type -> struct format (big-endian, no padding; the header adds ``>``).
FORMATS: dict[str, str] = {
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

_V6 = "VECTOR6D"
OUTPUTS: dict[str, str] = {
    "timestamp": "DOUBLE",
    "target_q": _V6,
    "target_qd": _V6,
    "target_qdd": _V6,
    "target_current": _V6,
    "target_moment": _V6,
    "actual_q": _V6,
    "actual_qd": _V6,
    "actual_current": _V6,
    "actual_current_window": _V6,
    "joint_control_output": _V6,
    "actual_TCP_pose": _V6,
    "actual_TCP_speed": _V6,
    "actual_TCP_force": _V6,
    "target_TCP_pose": _V6,
    "target_TCP_speed": _V6,
    "actual_digital_input_bits": "UINT64",
    "joint_temperatures": _V6,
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
    "actual_joint_voltage": _V6,
    "actual_digital_output_bits": "UINT64",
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
    "output_bit_registers0_to_31": "UINT32",
    "output_bit_registers32_to_63": "UINT32",
    "payload": "DOUBLE",
    "payload_cog": "VECTOR3D",
    "payload_inertia": _V6,
    "script_control_line": "UINT32",
    "ft_raw_wrench": _V6,
    "tcp_offset": _V6,
    "joint_position_deviation_ratio": "DOUBLE",
    "collision_detection_ratio": "DOUBLE",
    "actual_current_as_torque": _V6,
    "tool_output_mode": "UINT8",
    "tool_digital_output0_mode": "UINT8",
    "tool_digital_output1_mode": "UINT8",
    "input_bit_registers0_to_31": "UINT32",
    "input_bit_registers32_to_63": "UINT32",
}

INPUTS: dict[str, str] = {
    "speed_slider_mask": "UINT32",
    "speed_slider_fraction": "DOUBLE",
    "standard_digital_output_mask": "UINT8",
    "standard_digital_output": "UINT8",
    "configurable_digital_output_mask": "UINT8",
    "configurable_digital_output": "UINT8",
    "tool_digital_output_mask": "UINT8",
    "tool_digital_output": "UINT8",
    "standard_analog_output_mask": "UINT8",
    "standard_analog_output_type": "UINT8",
    "standard_analog_output_0": "DOUBLE",
    "standard_analog_output_1": "DOUBLE",
    "input_bit_registers0_to_31": "UINT32",
    "input_bit_registers32_to_63": "UINT32",
    "external_force_torque": _V6,
}

_REGISTER = re.compile(r"^(input|output)_(int|double|bit)_register_(\d+)$")
#: Registers 0-23 are the lower range, 24-47 the upper (PolyScope >= 3.9 / 5.3); bit
#: registers are 64-127 (0-63 are the bit-register words above).
_REGISTER_TYPES = {"int": "INT32", "double": "DOUBLE", "bit": "BOOL"}


def _register_type(name: str, direction: str) -> str | None:
    m = _REGISTER.match(name)
    if not m or m.group(1) != direction:
        return None
    kind, index = m.group(2), int(m.group(3))
    if kind == "bit":
        return "BOOL" if 64 <= index <= 127 else None
    return _REGISTER_TYPES[kind] if 0 <= index <= 47 else None


def output_type(name: str) -> str:
    """The wire type of an output (controller -> client) variable, or ``NOT_FOUND``."""
    if name in OUTPUTS:
        return OUTPUTS[name]
    # A client may also read back an input register or input word as an output.
    return (
        _register_type(name, "output")
        or _register_type(name, "input")
        or (INPUTS.get(name) or "NOT_FOUND")
    )


def input_type(name: str) -> str:
    """The wire type of an input (client -> controller) variable, or ``NOT_FOUND``."""
    return INPUTS.get(name) or _register_type(name, "input") or "NOT_FOUND"


def struct_for(types: list[str]) -> struct.Struct:
    """One big-endian struct for a recipe's types (all known)."""
    return struct.Struct(">" + "".join(FORMATS[t] for t in types))


def zero(type_name: str) -> Any:
    """The value a variable has before anything set it."""
    fmt = FORMATS[type_name]
    if fmt[0].isdigit():
        return [0] * int(fmt[0])
    return False if fmt == "?" else 0


def flatten(values: list[Any]) -> list[Any]:
    """Recipe values (scalars and vectors) as the flat list ``struct.pack`` takes."""
    flat: list[Any] = []
    for v in values:
        if isinstance(v, (list, tuple)) or hasattr(v, "__len__"):
            flat.extend(v)
        else:
            flat.append(v)
    return flat


def unflatten(types: list[str], flat: tuple[Any, ...]) -> list[Any]:
    """Unpacked struct values grouped back into one value per recipe variable."""
    out: list[Any] = []
    i = 0
    for t in types:
        fmt = FORMATS[t]
        n = int(fmt[0]) if fmt[0].isdigit() else 1
        out.append(list(flat[i : i + n]) if n > 1 else flat[i])
        i += n
    return out
