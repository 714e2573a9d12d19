"""Every payload on Zenoh, typed and validated. See docs/keys.md for the key each one travels on."""
from common.messages._json import JsonMessage
from common.messages.camera import CameraFrame
from common.messages.motion import MODES, ESTOP_WORDS, Event, HeadPose, MotionState, parse_estop, parse_mode
from common.messages.sensing import HandSample, HumanObservation, SensingState
from common.messages.sim import SimState, SimTruth

__all__ = [
    "JsonMessage", "CameraFrame", "MODES", "ESTOP_WORDS", "Event", "HeadPose", "MotionState", "parse_mode",
    "parse_estop", "HandSample", "HumanObservation", "SensingState", "SimState", "SimTruth",
]
