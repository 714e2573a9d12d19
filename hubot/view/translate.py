"""Zenoh payloads of a running stack -> the viewer's messages (``hubot/view/topics.py``), one key at a time.

Stateful but pure: no network, no threads. ``translate(key, payload, log_time_ns)`` returns the
encoded messages to write; the live server and the recorder both call it, so a recording holds
what the live view showed. A payload that does not decode is rejected here (MessageError) and
changes nothing.
"""
from __future__ import annotations

import collections
import json
import time
from typing import Callable

from foxglove import messages as fm

from common.joints import BY_NAME, JOINTS
from common.keys import KeySpace
from common.messages import CameraFrame, Event, HandSample, HumanObservation, MotionState, SimTruth
from common.messages import compressed_image
from hubot.view import topics as t

Out = list[tuple[str, bytes]]
JOINT_ORDER = [j.name for j in JOINTS]
#: A glove template drawn this big (half-side, px) when the sensing process does not send its size.
DEFAULT_TEMPLATE_PX = 6.0
#: At most this often the robot is re-posed and redrawn, and the paths redrawn (Hz): the sim's truth and
#: the hand samples come per camera frame.
SCENE_RATE_HZ, PATHS_RATE_HZ = 20.0, 10.0
#: The glove's path is drawn on a vertical board this far in front of the robot (m), this wide (m).
BOARD_X_M, BOARD_WIDTH_M = 1.0, 0.8
RED, GREEN, BLUE, WHITE = (fm.Color(r=1, g=0.1, b=0.1, a=1), fm.Color(r=0.1, g=0.9, b=0.2, a=1),
                           fm.Color(r=0.2, g=0.4, b=1, a=1), fm.Color(r=1, g=1, b=1, a=1))
WARN_EVENTS = {"estop", "peer_lost", "rejected", "person_lost", "gesture_skipped", "unknown_gesture"}
ERROR_EVENTS = {"trial_failed", "answer_failed"}


def ts(stamp_s: float) -> fm.Timestamp:
    sec, nsec = compressed_image.stamp_parts(max(0.0, stamp_s))
    return fm.Timestamp(sec=sec, nsec=nsec)


def event_line(e: Event) -> str:
    """One line a person reads for a motion event: its type and its details."""
    d = e.detail
    if e.type == "estop":
        return f"e-stop {d.get('state')}"
    if e.type == "behaviour_changed":
        return f"behaviour -> {d.get('behaviour')} ({d.get('reason', 'no reason given')})"
    if e.type == "mode_changed":
        return f"mode {d.get('previous')} -> {d.get('mode')} (behaviour {d.get('behaviour')})"
    if e.type == "trial":
        how = ", refined in the background" if d.get("source") == "refine" else ""
        return (f"trial {d.get('trial')}: SOM node {d.get('node')} ({'new' if d.get('new') else 'known'}{how}), "
                f"SSGA-2 fitness {d.get('fitness')}, {d.get('mean_error_mm')} mm, {d.get('plan_ms')} ms")
    if e.type == "answered":
        return f"answered with the motion of node {d.get('node')}"
    details = ", ".join(f"{k}={json.dumps(v, separators=(',', ':'))}" for k, v in d.items())
    return f"{e.type.replace('_', ' ')}" + (f": {details}" if details else "")


class Translator:
    """Keeps what it needs between messages (the person's box, the paths, the robot's pose)."""

    def __init__(self, prefix: str, path_s: float = 6.0, clock: Callable[[], float] = time.monotonic) -> None:
        self.keys = KeySpace(prefix)
        self.path_s, self.clock = path_s, clock
        self._handlers: dict[str, Callable[[bytes], Out]] = {
            self.keys.sim_camera: lambda p: self._camera(p, t.CAMERA),
            self.keys.sensing_debug: lambda p: self._camera(p, t.DEBUG_CAMERA),
            self.keys.sensing_human: self._human, self.keys.sensing_hand: self._hand,
            self.keys.motion_state: self._state, self.keys.motion_events: self._event,
            self.keys.sim_truth: self._truth}
        self._person: HumanObservation | None = None
        self._glove: collections.deque[tuple[float, float, float, int, int]] = collections.deque()  # stamp, u, v, w, h
        self._hands: collections.deque[tuple[float, dict]] = collections.deque()  # clock s, {arm: xyz}
        self._status: dict | None = None
        self._truth_at = -1e9
        self._scene_at = self._paths_at = -1e9
        self._model = None  # hubot.view.robot.RobotModel, made on the first joints (PyBullet loads only then)
        self._board_z = 0.0

    @property
    def keys_wanted(self) -> list[str]:
        """The Zenoh keys this translator reads."""
        return list(self._handlers)

    def translate(self, key: str, payload: bytes) -> Out:
        """The viewer messages for one sample: [(topic, encoded message)]; MessageError if it does not decode."""
        handler = self._handlers.get(key)
        return handler(payload) if handler is not None else []

    # -- camera and sensing ---------------------------------------------------------------------

    def _camera(self, payload: bytes, topic: str) -> Out:
        return [(topic, compressed_image.encode(CameraFrame.decode(payload)))]

    def _human(self, payload: bytes) -> Out:
        self._person = HumanObservation.decode(payload)
        return []

    def _hand(self, payload: bytes) -> Out:
        h = HandSample.decode(payload)
        if h.found:
            self._glove.append((h.stamp, float(h.u), float(h.v), h.width, h.height))
        while self._glove and (h.stamp - self._glove[0][0] > self.path_s or self._glove[0][0] > h.stamp):
            self._glove.popleft()
        stamp = ts(h.stamp)
        points, circles, texts = [], [], []
        person = self._person
        if person is not None and person.detected and person.bbox and abs(person.frame - h.frame) <= 2:
            x, y, w, hh = person.bbox
            points.append(fm.PointsAnnotation(timestamp=stamp, type=fm.PointsAnnotationType.LineLoop, thickness=1.5,
                                              outline_color=GREEN, points=[fm.Point2(x=x, y=y), fm.Point2(x=x + w, y=y),
                                                                           fm.Point2(x=x + w, y=y + hh),
                                                                           fm.Point2(x=x, y=y + hh)]))
            texts.append(fm.TextAnnotation(timestamp=stamp, position=fm.Point2(x=x, y=max(0.0, y - 2)), text="person",
                                           font_size=9, text_color=GREEN))
        if len(self._glove) > 1:
            points.append(fm.PointsAnnotation(timestamp=stamp, type=fm.PointsAnnotationType.LineStrip, thickness=1.0,
                                              outline_color=BLUE,
                                              points=[fm.Point2(x=u, y=v) for _, u, v, _, _ in self._glove]))
        if h.found:
            r = h.r_px if h.r_px else DEFAULT_TEMPLATE_PX
            u, v = float(h.u), float(h.v)
            points.append(fm.PointsAnnotation(timestamp=stamp, type=fm.PointsAnnotationType.LineLoop, thickness=1.0,
                                              outline_color=WHITE, points=[fm.Point2(x=u - r, y=v - r),
                                                                           fm.Point2(x=u + r, y=v - r),
                                                                           fm.Point2(x=u + r, y=v + r),
                                                                           fm.Point2(x=u - r, y=v + r)]))
            circles.append(fm.CircleAnnotation(timestamp=stamp, position=fm.Point2(x=u, y=v), diameter=2 * r + 4,
                                               thickness=2.0, outline_color=RED))
            texts.append(fm.TextAnnotation(timestamp=stamp, position=fm.Point2(x=u + r + 2, y=v), font_size=9,
                                           text=f"glove {h.score:.2f}", text_color=RED))
        out = [(t.ANNOTATIONS, fm.ImageAnnotations(timestamp=stamp, circles=circles, points=points, texts=texts).encode())]
        return out + self._paths(stamp)

    # -- motion -----------------------------------------------------------------------------------

    def _state(self, payload: bytes) -> Out:
        st = MotionState.decode(payload)
        stamp = ts(st.stamp or time.time())
        # The joint table's order first, so the i-th joint of every message is the same joint (a Rerun lens
        # picks series by index: hubot/view/rerun_export.py).
        names = [n for n in JOINT_ORDER if isinstance(st.joints.get(n), dict)] + \
            [n for n in st.joints if n not in BY_NAME and isinstance(st.joints[n], dict)]
        measured = fm.JointStates(timestamp=stamp, joints=[
            fm.JointState(name=n, position=_num(st.joints[n].get("position_rad")),
                          velocity=_num(st.joints[n].get("velocity_rad_s"))) for n in names])
        command = fm.JointStates(timestamp=stamp, joints=[
            fm.JointState(name=n, position=_num(st.joints[n].get("target_rad"))) for n in names])
        limits = {n: {"lower_rad": BY_NAME[n].lower_rad, "upper_rad": BY_NAME[n].upper_rad} for n in names if n in BY_NAME}
        learning = st.learning or {}
        status = {"mode": st.mode, "behaviour": st.behaviour, "estop": st.estop, "trials": int(learning.get("trials", 0)),
                  "answered": int(learning.get("answered", 0)), "nodes_used": int(learning.get("nodes_used", 0))}
        out: Out = [(t.JOINTS, measured.encode()), (t.COMMANDS, command.encode()),
                    (t.LIMITS, json.dumps({"joints": limits}).encode()), (t.STATUS, json.dumps(status).encode())]
        old, self._status = self._status, status
        if old is None or any(old[k] != status[k] for k in ("mode", "behaviour", "estop")):
            line = f"mode {st.mode}, behaviour {st.behaviour}, e-stop {'engaged' if st.estop else 'released'}"
            out.append((t.LOG, fm.Log(timestamp=stamp, level=fm.LogLevel.Warning if st.estop else fm.LogLevel.Info,
                                      message=line, name="state").encode()))
        if self.clock() - self._truth_at > 1.0:  # no sim truth: the robot is drawn from the measured joints
            positions = {n: st.joints[n].get("position_rad") for n in names}
            out += self._robot({n: v for n, v in positions.items() if isinstance(v, (int, float))}, stamp)
        return out

    def _event(self, payload: bytes) -> Out:
        e = Event.decode(payload)
        level = fm.LogLevel.Error if e.type in ERROR_EVENTS else (
            fm.LogLevel.Warning if e.type in WARN_EVENTS else fm.LogLevel.Info)
        return [(t.LOG, fm.Log(timestamp=ts(e.stamp), level=level, message=event_line(e), name="motion").encode())]

    def _truth(self, payload: bytes) -> Out:
        truth = SimTruth.decode(payload)
        self._truth_at = self.clock()
        return self._robot(truth.joints, ts(truth.stamp))

    # -- the 3D scene -------------------------------------------------------------------------------

    def _robot(self, joints_rad: dict[str, float], stamp: fm.Timestamp) -> Out:
        now = self.clock()
        if not joints_rad or now - self._scene_at < 1.0 / SCENE_RATE_HZ:
            return []
        self._scene_at = now
        if self._model is None:
            from hubot.view.robot import RobotModel
            self._model = RobotModel()
            self._board_z = self._model._link_pose(self._model.link_index["camera_link"])[0][2]
        self._model.set_joints(joints_rad)
        self._hands.append((now, self._model.hands()))
        while self._hands and now - self._hands[0][0] > self.path_s:
            self._hands.popleft()
        scene = fm.SceneUpdate(entities=[self._model.entity(stamp)])
        return [(t.ROBOT, scene.encode())] + self._paths(stamp)

    def _paths(self, stamp: fm.Timestamp) -> Out:
        """The glove's path (on a board in front of the robot, as the camera saw it) and each hand's path."""
        now = self.clock()
        if now - self._paths_at < 1.0 / PATHS_RATE_HZ:
            return []
        self._paths_at = now
        lines = []
        if len(self._glove) > 1:
            lines.append(fm.LinePrimitive(type=fm.LinePrimitiveLineType.LineStrip, thickness=0.01, color=BLUE, points=[
                fm.Point3(x=BOARD_X_M, y=-(u / w - 0.5) * BOARD_WIDTH_M,
                          z=self._board_z - (v / h - 0.5) * BOARD_WIDTH_M * h / w)
                for _, u, v, w, h in self._glove]))
        for arm, colour in (("right", RED), ("left", GREEN)):
            pts = [hands[arm] for _, hands in self._hands if arm in hands]
            if len(pts) > 1:
                lines.append(fm.LinePrimitive(type=fm.LinePrimitiveLineType.LineStrip, thickness=0.006, color=colour,
                                              points=[fm.Point3(x=x, y=y, z=z) for x, y, z in pts]))
        entity = fm.SceneEntity(timestamp=stamp, frame_id=t.FRAME, id="paths", lines=lines)
        return [(t.PATHS, fm.SceneUpdate(entities=[entity]).encode())]

    def close(self) -> None:
        if self._model is not None:
            self._model.close()
            self._model = None


def _num(value: object) -> float | None:
    return float(value) if isinstance(value, (int, float)) and not isinstance(value, bool) else None

