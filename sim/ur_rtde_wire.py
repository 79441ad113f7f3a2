"""RTDE packet encoding and decoding for the UR controller emulator.

The Real-Time Data Exchange protocol (UR's RTDE guide, protocol version 2) is a
stream of packets on TCP port 30004::

    uint16 size   (big-endian, includes this 3-byte header)
    uint8  type   ('V' 86, 'v' 118, 'O' 79, 'I' 73, 'S' 83, 'P' 80, 'U' 85, 'M' 77)
    payload

This module is the server side only: it parses what a client sends and builds
what a controller replies. It has no sockets in it (see ``sim.ur_emulator``).
All multi-byte fields are big-endian ("network order").
"""
from __future__ import annotations

import struct
from dataclasses import dataclass

HEADER = struct.Struct(">HB")
HEADER_SIZE = HEADER.size

REQUEST_PROTOCOL_VERSION = ord("V")
GET_URCONTROL_VERSION = ord("v")
TEXT_MESSAGE = ord("M")
DATA_PACKAGE = ord("U")
SETUP_OUTPUTS = ord("O")
SETUP_INPUTS = ord("I")
START = ord("S")
PAUSE = ord("P")

# Wire format of each RTDE data type (UR RTDE guide, "Data types").
TYPE_FORMATS: dict[str, str] = {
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
# Controller outputs (UR RTDE guide, "Robot controller outputs"), name -> type.
OUTPUT_TYPES: dict[str, str] = {
    "timestamp": "DOUBLE",
    "target_q": _V6, "target_qd": _V6, "target_qdd": _V6, "target_current": _V6,
    "target_moment": _V6, "actual_q": _V6, "actual_qd": _V6, "actual_current": _V6,
    "actual_current_window": _V6, "actual_current_as_torque": _V6,
    "joint_control_output": _V6, "actual_TCP_pose": _V6, "actual_TCP_speed": _V6,
    "actual_TCP_force": _V6, "target_TCP_pose": _V6, "target_TCP_speed": _V6,
    "actual_digital_input_bits": "UINT64", "joint_temperatures": _V6,
    "actual_execution_time": "DOUBLE", "robot_mode": "INT32",
    "joint_mode": "VECTOR6INT32", "safety_mode": "INT32", "safety_status": "INT32",
    "actual_tool_accelerometer": "VECTOR3D", "speed_scaling": "DOUBLE",
    "target_speed_fraction": "DOUBLE", "actual_momentum": "DOUBLE",
    "actual_main_voltage": "DOUBLE", "actual_robot_voltage": "DOUBLE",
    "actual_robot_current": "DOUBLE", "actual_joint_voltage": _V6,
    "actual_digital_output_bits": "UINT64", "runtime_state": "UINT32",
    "elbow_position": "VECTOR3D", "elbow_velocity": "VECTOR3D",
    "robot_status_bits": "UINT32", "safety_status_bits": "UINT32",
    "analog_io_types": "UINT32", "standard_analog_input0": "DOUBLE",
    "standard_analog_input1": "DOUBLE", "standard_analog_output0": "DOUBLE",
    "standard_analog_output1": "DOUBLE", "io_current": "DOUBLE",
    "euromap67_input_bits": "UINT32", "euromap67_output_bits": "UINT32",
    "euromap67_24V_voltage": "DOUBLE", "euromap67_24V_current": "DOUBLE",
    "tool_mode": "UINT32", "tool_analog_input_types": "UINT32",
    "tool_analog_input0": "DOUBLE", "tool_analog_input1": "DOUBLE",
    "tool_output_voltage": "INT32", "tool_output_current": "DOUBLE",
    "tool_temperature": "DOUBLE", "tcp_force_scalar": "DOUBLE",
    "output_bit_registers0_to_31": "UINT32", "output_bit_registers32_to_63": "UINT32",
    "input_bit_registers0_to_31": "UINT32", "input_bit_registers32_to_63": "UINT32",
    "tool_output_mode": "UINT8", "tool_digital_output0_mode": "UINT8",
    "tool_digital_output1_mode": "UINT8", "payload": "DOUBLE",
    "payload_cog": "VECTOR3D", "payload_inertia": _V6, "script_control_line": "UINT32",
    "ft_raw_wrench": _V6, "joint_position_deviation_ratio": "DOUBLE",
    "collision_detection_ratio": "DOUBLE", "time_scale_source": "INT32",
}
# Controller inputs (UR RTDE guide, "Robot controller inputs"), name -> type.
INPUT_TYPES: dict[str, str] = {
    "speed_slider_mask": "UINT32", "speed_slider_fraction": "DOUBLE",
    "standard_digital_output_mask": "UINT8", "standard_digital_output": "UINT8",
    "configurable_digital_output_mask": "UINT8", "configurable_digital_output": "UINT8",
    "tool_digital_output_mask": "UINT8", "tool_digital_output": "UINT8",
    "standard_analog_output_mask": "UINT8", "standard_analog_output_type": "UINT8",
    "standard_analog_output_0": "DOUBLE", "standard_analog_output_1": "DOUBLE",
    "input_bit_registers0_to_31": "UINT32", "input_bit_registers32_to_63": "UINT32",
    "external_force_torque": _V6,
}
for _i in range(48):
    OUTPUT_TYPES[f"output_int_register_{_i}"] = "INT32"
    OUTPUT_TYPES[f"output_double_register_{_i}"] = "DOUBLE"
    OUTPUT_TYPES[f"input_int_register_{_i}"] = "INT32"
    OUTPUT_TYPES[f"input_double_register_{_i}"] = "DOUBLE"
    INPUT_TYPES[f"input_int_register_{_i}"] = "INT32"
    INPUT_TYPES[f"input_double_register_{_i}"] = "DOUBLE"
for _i in range(64, 128):
    OUTPUT_TYPES[f"output_bit_register_{_i}"] = "BOOL"
    OUTPUT_TYPES[f"input_bit_register_{_i}"] = "BOOL"
    INPUT_TYPES[f"input_bit_register_{_i}"] = "BOOL"


class WireError(ValueError):
    """A packet the protocol does not allow (the emulator drops the client)."""


@dataclass(frozen=True)
class Recipe:
    """A negotiated output or input recipe: id, variable names, wire format."""
    recipe_id: int
    names: tuple[str, ...]
    types: tuple[str, ...]

    @property
    def struct(self) -> struct.Struct:
        return struct.Struct(">" + "".join(TYPE_FORMATS[t] for t in self.types))


def pack(ptype: int, payload: bytes = b"") -> bytes:
    """One packet: header (size includes the header) + payload."""
    size = HEADER_SIZE + len(payload)
    if size > 0xFFFF:
        raise WireError(f"packet too large: {size} bytes")
    return HEADER.pack(size, ptype) + payload


class PacketReader:
    """Incremental parser: feed bytes, take complete (type, payload) packets."""

    def __init__(self) -> None:
        self._buf = bytearray()

    def feed(self, data: bytes) -> list[tuple[int, bytes]]:
        self._buf += data
        out = []
        while len(self._buf) >= HEADER_SIZE:
            size, ptype = HEADER.unpack_from(self._buf, 0)
            if size < HEADER_SIZE:
                raise WireError(f"packet size {size} smaller than the header")
            if len(self._buf) < size:
                break
            out.append((ptype, bytes(self._buf[HEADER_SIZE:size])))
            del self._buf[:size]
        return out


def _names(payload: bytes) -> tuple[str, ...]:
    text = payload.decode("ascii", errors="strict")
    return tuple(n.strip() for n in text.split(",") if n.strip())


def parse_protocol_request(payload: bytes) -> int:
    if len(payload) != 2:
        raise WireError(f"'V' payload must be 2 bytes, got {len(payload)}")
    return struct.unpack(">H", payload)[0]


def reply_protocol(accepted: bool) -> bytes:
    return pack(REQUEST_PROTOCOL_VERSION, struct.pack(">B", 1 if accepted else 0))


def reply_version(major: int, minor: int, bugfix: int, build: int) -> bytes:
    return pack(GET_URCONTROL_VERSION, struct.pack(">IIII", major, minor, bugfix, build))


def parse_output_setup(payload: bytes) -> tuple[float, tuple[str, ...]]:
    """Protocol 2 'O' request: double frequency, then comma-separated names."""
    if len(payload) < 8:
        raise WireError("'O' payload shorter than its frequency field")
    (freq,) = struct.unpack(">d", payload[:8])
    return freq, _names(payload[8:])


def parse_input_setup(payload: bytes) -> tuple[str, ...]:
    return _names(payload)


def reply_setup(ptype: int, recipe_id: int, types: list[str]) -> bytes:
    """'O' or 'I' reply: uint8 recipe id, then the types (or NOT_FOUND / IN_USE)."""
    return pack(ptype, struct.pack(">B", recipe_id) + ",".join(types).encode("ascii"))


def reply_ok(ptype: int, ok: bool = True) -> bytes:
    """'S' / 'P' reply: uint8 accepted."""
    return pack(ptype, struct.pack(">B", 1 if ok else 0))


def text_message(message: str, source: str = "viper-emulator", level: int = 1) -> bytes:
    """Protocol 2 'M': uint8 len, message, uint8 len, source, uint8 warning level."""
    m = message.encode()[:255]
    s = source.encode()[:255]
    return pack(TEXT_MESSAGE, bytes([len(m)]) + m + bytes([len(s)]) + s + bytes([level]))


def _flatten(values: list, types: tuple[str, ...]) -> list:
    flat: list = []
    for v, t in zip(values, types):
        if t.startswith("VECTOR"):
            flat.extend(v)
        else:
            flat.append(v)
    return flat


def encode_data(recipe: Recipe, values: list) -> bytes:
    """'U' output package: uint8 recipe id, then the values in recipe order."""
    return pack(DATA_PACKAGE, struct.pack(">B", recipe.recipe_id)
                + recipe.struct.pack(*_flatten(values, recipe.types)))


def decode_data(payload: bytes, recipes: dict[int, Recipe]) -> tuple[Recipe, dict[str, object]]:
    """'U' input package -> (recipe, {name: value}), by the recipe id it carries."""
    if not payload:
        raise WireError("empty data package")
    rid = payload[0]
    recipe = recipes.get(rid)
    if recipe is None:
        raise WireError(f"data package for unknown input recipe id {rid}")
    st = recipe.struct
    if len(payload) - 1 != st.size:
        raise WireError(f"recipe {rid} expects {st.size} data bytes, got {len(payload) - 1}")
    flat = list(st.unpack_from(payload, 1))
    out: dict[str, object] = {}
    for name, t in zip(recipe.names, recipe.types):
        n = int(TYPE_FORMATS[t][0]) if TYPE_FORMATS[t][0].isdigit() else 1
        vals = flat[:n]
        del flat[:n]
        out[name] = list(vals) if n > 1 else vals[0]
    return recipe, out
