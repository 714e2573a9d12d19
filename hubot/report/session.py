"""A recorded session read back for the report: events, truth, hand samples, camera frames, episodes.

An *episode* is one gesture the motion process cut from the hand stream: its camera frames,
the sim's name for it (the gesture the person was drawing on most of those frames), what
the robot made of it (trial or recognition) and when the robot's arm played its answer.
"""
from __future__ import annotations

import collections
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hubot import mcap_io

#: The player holds a clip's last configuration this long before it counts as played (motion_cpu/actuation/player.py).
HOLD_END_S = 0.3
RESULT_EVENTS = ("trial", "recognised", "unknown_gesture", "trial_failed", "answer_failed")
PLAYED_EVENTS = ("reproduced", "answered")
#: ``source`` of a ``trial`` event that interaction's background refinement sent: not a gesture's result
#: (that gesture was answered); the report shows these trials in their own figure (``figures.fig_refine``).
REFINE = "refine"


def is_refinement(kind: str, detail: dict) -> bool:
    """Whether an event is the trial of a background refinement."""
    return kind == "trial" and detail.get("source") == REFINE


@dataclass
class Episode:
    """One gesture and the robot's response to it."""

    index: int
    frames: tuple[int, int]
    t_ns: int                      # when the motion process announced the gesture
    behaviour: str
    duration_s: float
    name: str | None = None        # the sim's truth
    result: str | None = None      # trial, recognised, unknown_gesture, ...
    detail: dict[str, Any] = field(default_factory=dict)
    result_t_ns: int | None = None
    played_t_ns: int | None = None
    #: When the played gesture itself began (after the approach to its first configuration) and how long it
    #: ran, from the motion's events; arms that started later by a phase delay have it in ``delays_s``.
    play_start_t_ns: int | None = None
    play_s: float | None = None
    delays_s: dict[str, float] = field(default_factory=dict)

    @property
    def node(self) -> int | None:
        return self.detail.get("node", self.detail.get("nearest_node"))


@dataclass
class Session:
    """Everything the report needs from one recording."""

    path: Path
    prefix: str
    events: list[tuple[int, str, dict]] = field(default_factory=list)
    truth: list[tuple[int, dict]] = field(default_factory=list)           # (log time ns, SimTruth dict)
    hands: dict[int, dict] = field(default_factory=dict)                  # frame -> HandSample dict
    camera: dict[int, bytes] = field(default_factory=dict)                # frame -> recorded CompressedImage JSON
    camera_t_ns: dict[int, int] = field(default_factory=dict)             # frame -> log time ns
    heads: list[tuple[int, bytes]] = field(default_factory=list)          # (log time ns, HeadPose JSON)
    behaviours: list[tuple[int, str, str]] = field(default_factory=list)  # (t ns, mode, behaviour)
    sensing_fps: list[float] = field(default_factory=list)
    sim_rtf: list[float] = field(default_factory=list)
    counts: collections.Counter = field(default_factory=collections.Counter)
    episodes: list[Episode] = field(default_factory=list)
    t0_ns: int = 0
    t1_ns: int = 0
    #: One line per damaged chunk of the recording that was skipped (the report is built from the rest).
    damage: list[str] = field(default_factory=list)

    @property
    def duration_s(self) -> float:
        return (self.t1_ns - self.t0_ns) / 1e9

    def frame_image(self, frame: int) -> np.ndarray | None:
        data = self.camera.get(frame)
        return None if data is None else mcap_io.decode_camera(data).image

    def truth_between(self, t0_ns: int, t1_ns: int) -> list[dict]:
        return [t for ts, t in self.truth if t0_ns <= ts <= t1_ns]

    def truth_of_frames(self, first: int, last: int) -> list[dict]:
        return [t for _, t in self.truth if first <= t.get("frame", -1) <= last]

    def trial_events(self) -> list[tuple[int, dict, str | None]]:
        """Every committed trial, imitation's and the background refinements', in order: (t ns, detail,
        the sim's name for its gesture, from its frames or its episode)."""
        gesture_at = _gesture_at(self)
        by_trial = {e.detail.get("trial"): e.name for e in self.episodes if e.result == "trial"}
        out = []
        for t_ns, kind, d in self.events:
            if kind != "trial":
                continue
            frames = d.get("frames")
            name = (_name_of(self, gesture_at, int(frames[0]), int(frames[1])) if frames and len(frames) >= 2
                    else by_trial.get(d.get("trial")))
            out.append((t_ns, d, name))
        return out


def load(path: str | Path, prefix: str = "hubot") -> Session:
    """Read a recording (RecordingError on a bad file) and cut it into episodes."""
    s = Session(Path(path), prefix)
    for msg in mcap_io.read(path, on_damage=lambda err: s.damage.append(str(err))):
        suffix = mcap_io.suffix_of(msg.topic, prefix)
        s.counts[suffix] += 1
        s.t0_ns = msg.log_time_ns if not s.t0_ns else min(s.t0_ns, msg.log_time_ns)
        s.t1_ns = max(s.t1_ns, msg.log_time_ns)
        if msg.kind == "camera" and suffix == "sim/camera":
            frame = mcap_io.camera_frame_number(msg.data)
            if frame is not None:
                s.camera[int(frame)] = msg.data
                s.camera_t_ns[int(frame)] = msg.log_time_ns
            continue
        if suffix == "motion/head":  # kept as its Zenoh payload, whatever schema recorded it
            s.heads.append((msg.log_time_ns, mcap_io.to_payload(msg.kind, msg.data)))
            continue
        if msg.kind != "json":
            continue
        d = msg.json()
        if suffix == "motion/events":
            s.events.append((msg.log_time_ns, d.get("type", "?"), d.get("detail", {})))
        elif suffix == "sim/truth":
            s.truth.append((msg.log_time_ns, d))
        elif suffix == "sensing/hand":
            s.hands[int(d.get("frame", -1))] = d
        elif suffix == "motion/state":
            s.behaviours.append((msg.log_time_ns, d.get("mode", "?"), d.get("behaviour", "?")))
        elif suffix == "sensing/state" and d.get("fps"):
            s.sensing_fps.append(float(d["fps"]))
        elif suffix == "sim/state" and d.get("real_time_factor"):
            s.sim_rtf.append(float(d["real_time_factor"]))
    s.episodes = episodes(s)
    return s


def _name_of(s: Session, gesture_at: dict[int, str], first: int, last: int) -> str | None:
    names = collections.Counter(gesture_at[f] for f in range(first, last + 1) if f in gesture_at)
    return names.most_common(1)[0][0] if names else None


def _gesture_at(s: Session) -> dict[int, str]:
    return {t["frame"]: t["gesture"]["name"] for _, t in s.truth
            if t.get("frame", -1) >= 0 and t.get("gesture") and t["gesture"].get("name")}


def episodes(s: Session) -> list[Episode]:
    """Pair each ``gesture`` event with the result and the played event that follow it (a background
    refinement's trial is no gesture's result)."""
    gesture_at = _gesture_at(s)
    out: list[Episode] = []
    by_frames: dict[tuple[int, int], Episode] = {}

    def episode_of(d: dict) -> Episode | None:
        """The gesture an event names by its frames (a gesture may wait while another is answered);
        the latest one for events that name none (recordings made before they did)."""
        frames = d.get("frames")
        if isinstance(frames, list) and len(frames) >= 2:
            return by_frames.get((int(frames[0]), int(frames[1])))
        return out[-1] if out else None

    for t_ns, kind, d in s.events:
        if kind == "gesture":
            first, last = (d.get("frames") or [0, 0])[:2]
            ep = Episode(len(out), (int(first), int(last)), t_ns, d.get("behaviour", "?"),
                         float(d.get("duration_s", 0.0)), _name_of(s, gesture_at, int(first), int(last)))
            out.append(ep)
            by_frames[ep.frames] = ep
            continue
        ep = episode_of(d) if kind in (*RESULT_EVENTS, "answering", *PLAYED_EVENTS) else None
        if ep is None:
            continue
        if kind in RESULT_EVENTS and ep.result is None and not is_refinement(kind, d):
            ep.result, ep.detail, ep.result_t_ns = kind, dict(d), t_ns
        elif kind == "answering" and ep.result == "recognised" and ep.play_start_t_ns is None:
            ep.play_start_t_ns = t_ns + int(float(d.get("approach_s", 0.0)) * 1e9)
            ep.play_s = float(d.get("duration_s", ep.duration_s))
            ep.delays_s = dict(zip(d.get("arms") or [], d.get("delays_s") or []))
        elif kind in PLAYED_EVENTS and ep.played_t_ns is None and ep.result is not None:
            ep.played_t_ns = t_ns
            if ep.play_start_t_ns is None and "duration_s" in d:  # a trial: the clip ended HOLD_END_S before this
                ep.play_s = float(d["duration_s"])
                ep.play_start_t_ns = t_ns - int((HOLD_END_S + ep.play_s) * 1e9)
    return out
