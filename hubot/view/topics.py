"""The viewer's channels: one topic, schema and encoding each, shared by the live server and the recorder.

Topics do not carry the Zenoh prefix, so one Foxglove layout (``docs/foxglove-layout.json``)
fits every stack and every recording. Foxglove's well-known schemas travel as Protobuf (the SDK's
own descriptors), which Foxglove and Rerun both decode; the two hubot-only ones are JSON.
"""
from __future__ import annotations

import json
from dataclasses import dataclass

from foxglove import messages as fm

CAMERA = "/camera"
DEBUG_CAMERA = "/camera/debug"
ANNOTATIONS = "/camera/annotations"
JOINTS = "/joints"
COMMANDS = "/joints/command"
LIMITS = "/joints/limits"
ROBOT = "/robot"
PATHS = "/paths"
LOG = "/log"
STATUS = "/status"
#: The 3D scene's frame: the robot's base (x forward, y left, z up), as in the URDF.
FRAME = "base"


@dataclass(frozen=True)
class ChannelSpec:
    """How one topic is written: schema name, schema encoding and bytes, message encoding."""

    topic: str
    schema_name: str
    schema_encoding: str
    schema: bytes
    message_encoding: str


def _protobuf(topic: str, cls) -> ChannelSpec:
    s = cls.get_schema()
    return ChannelSpec(topic, s.name, s.encoding, bytes(s.data), "protobuf")


def _json(topic: str, title: str, description: str, properties: dict) -> ChannelSpec:
    schema = {"title": title, "description": description, "type": "object", "properties": properties}
    return ChannelSpec(topic, title, "jsonschema", json.dumps(schema).encode(), "json")


_LIMIT = {"type": "object", "properties": {"lower_rad": {"type": "number"}, "upper_rad": {"type": "number"}}}

CHANNELS: dict[str, ChannelSpec] = {spec.topic: spec for spec in (
    _protobuf(CAMERA, fm.CompressedImage),
    _protobuf(DEBUG_CAMERA, fm.CompressedImage),
    _protobuf(ANNOTATIONS, fm.ImageAnnotations),
    _protobuf(JOINTS, fm.JointStates),
    _protobuf(COMMANDS, fm.JointStates),
    _json(LIMITS, "hubot.JointLimits", "each joint's position limits (rad), common/joints.py",
          {"joints": {"type": "object", "additionalProperties": _LIMIT}}),
    _protobuf(ROBOT, fm.SceneUpdate),
    _protobuf(PATHS, fm.SceneUpdate),
    _protobuf(LOG, fm.Log),
    _json(STATUS, "hubot.Status", "mode, behaviour, e-stop and learning counters from the motion state",
          {"mode": {"type": "string"}, "behaviour": {"type": "string"}, "estop": {"type": "boolean"},
           "trials": {"type": "integer"}, "answered": {"type": "integer"}, "nodes_used": {"type": "integer"}}),
)}
