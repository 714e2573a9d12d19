"""A short MP4 (H.264 through imageio-ffmpeg's bundled ffmpeg): the head camera with the overlay, beside
the robot seen from outside, over the first gestures of the session."""
from __future__ import annotations

from pathlib import Path

import cv2
import imageio_ffmpeg
import numpy as np

from common.config.demo import DemoConfig
from hubot.report.robot_view import RobotView
from hubot.report.session import Session



def _overlay(img: np.ndarray, hand: dict | None, truth: dict | None, label: str, side: tuple[int, int]) -> np.ndarray:
    big = cv2.resize(img, side, interpolation=cv2.INTER_NEAREST)
    sx = side[0] / img.shape[1]
    if hand and hand.get("found"):
        cv2.circle(big, (int(hand["u"] * sx), int(hand["v"] * sx)), 10, (255, 0, 0), 2)
    g = (truth or {}).get("gesture") or {}
    cv2.putText(big, f"person: {g.get('name') or '-'} (sim truth)", (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.4,
                (255, 255, 0), 1, cv2.LINE_AA)
    cv2.putText(big, label, (4, side[1] - 6), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (255, 255, 255), 1, cv2.LINE_AA)
    return big


def write_video(s: Session, out: Path, cfg: DemoConfig | None = None, camera_rate_hz: float = 30.0) -> dict:
    """Write ``out`` and return what it holds (frames, seconds); an empty session gives no file.

    ``cfg`` ([demo]) gives the frame rate, the longest length and the size of each pane; frames are
    picked from the recorded camera, which ran at ``camera_rate_hz``.
    """
    cfg = cfg or DemoConfig()
    fps, side = cfg.video_fps, (cfg.video_width, cfg.video_height)
    frames = sorted(s.camera)
    if not frames:
        return {"file": None, "frames": 0, "seconds": 0.0}
    truth_of = {t["frame"]: t for _, t in s.truth if t.get("frame", -1) >= 0}
    start = max(frames[0], (s.episodes[0].frames[0] - 45) if s.episodes else frames[0])
    step = max(1, round(camera_rate_hz / fps))
    picked = [f for f in frames if f >= start][::step][: int(cfg.video_max_s * fps)]
    label = "robot: watching"
    by_frame = {e.frames[1]: e for e in s.episodes}
    writer = imageio_ffmpeg.write_frames(str(out), (2 * side[0], side[1]), fps=fps, quality=7, macro_block_size=16,
                                         ffmpeg_log_level="error")
    writer.send(None)
    last_joints: dict = {}
    with RobotView(*side) as view:
        for f in picked:
            for g in range(f - step + 1, f + 1):
                e = by_frame.get(g)
                if e is not None:
                    label = f"robot: {e.name or 'gesture'} -> node {e.node} ({e.result})"
            truth = truth_of.get(f)
            last_joints = (truth or {}).get("joints") or last_joints
            left = _overlay(s.frame_image(f), s.hands.get(f), truth, label, side)
            writer.send(np.ascontiguousarray(np.hstack([left, view.render(last_joints)])))
    writer.close()
    return {"file": out.name, "frames": len(picked), "seconds": round(len(picked) / fps, 1)}
