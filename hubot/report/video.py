"""A short MP4 (H.264 through imageio-ffmpeg's bundled ffmpeg): the head camera with the overlay, beside
the robot seen from outside, over the first gestures of the session."""
from __future__ import annotations

from pathlib import Path

import cv2
import imageio_ffmpeg
import numpy as np

from hubot.report.robot_view import RobotView
from hubot.report.session import Session

FPS = 15
MAX_S = 30.0
SIDE = (320, 240)


def _overlay(img: np.ndarray, hand: dict | None, truth: dict | None, label: str) -> np.ndarray:
    big = cv2.resize(img, SIDE, interpolation=cv2.INTER_NEAREST)
    sx = SIDE[0] / img.shape[1]
    if hand and hand.get("found"):
        cv2.circle(big, (int(hand["u"] * sx), int(hand["v"] * sx)), 10, (255, 0, 0), 2)
    g = (truth or {}).get("gesture") or {}
    cv2.putText(big, f"person: {g.get('name') or '-'} (sim truth)", (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.4,
                (255, 255, 0), 1, cv2.LINE_AA)
    cv2.putText(big, label, (4, SIDE[1] - 6), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (255, 255, 255), 1, cv2.LINE_AA)
    return big


def write_video(s: Session, out: Path) -> dict:
    """Write ``out`` and return what it holds (frames, seconds); an empty session gives no file."""
    frames = sorted(s.camera)
    if not frames:
        return {"file": None, "frames": 0, "seconds": 0.0}
    truth_of = {t["frame"]: t for _, t in s.truth if t.get("frame", -1) >= 0}
    start = max(frames[0], (s.episodes[0].frames[0] - 45) if s.episodes else frames[0])
    step = max(1, round(30 / FPS))
    picked = [f for f in frames if f >= start][::step][: int(MAX_S * FPS)]
    label = "robot: watching"
    by_frame = {e.frames[1]: e for e in s.episodes}
    writer = imageio_ffmpeg.write_frames(str(out), (2 * SIDE[0], SIDE[1]), fps=FPS, quality=7, macro_block_size=16,
                                         ffmpeg_log_level="error")
    writer.send(None)
    last_joints: dict = {}
    with RobotView(*SIDE) as view:
        for f in picked:
            for g in range(f - step + 1, f + 1):
                e = by_frame.get(g)
                if e is not None:
                    label = f"robot: {e.name or 'gesture'} -> node {e.node} ({e.result})"
            truth = truth_of.get(f)
            last_joints = (truth or {}).get("joints") or last_joints
            left = _overlay(s.frame_image(f), s.hands.get(f), truth, label)
            writer.send(np.ascontiguousarray(np.hstack([left, view.render(last_joints)])))
    writer.close()
    return {"file": out.name, "frames": len(picked), "seconds": round(len(picked) / FPS, 1)}
