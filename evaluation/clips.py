"""Rendered scenes as video clips a user's camera could have made, with their truth beside them, and the score
of a sensing run on one.

``write_clip`` writes frames losslessly (FFV1 in AVI, which OpenCV's bundled FFmpeg writes and reads back
pixel for pixel) and a sidecar ``<clip>.truth.jsonl``: a header line (``{"clip": {...}}``), then one line per
frame (``frame`` from 0, as ``hubot-sensing --camera file:CLIP`` numbers them, glove, person box, blue
distractors). ``score_hands`` scores HandSamples against it.

    python -m evaluation.clips write fixed_walk_in walk_in.avi     # a named scene (sim/scenes.py) to a clip
    python -m evaluation.clips score walk_in.truth.jsonl --listen tcp/127.0.0.1:7447 &  # scores live ...
    hubot-sensing --camera file:walk_in.avi                         # ... the user's run
    python -m evaluation.clips score walk_in.truth.jsonl --hands hands.jsonl            # or from a file
"""
from __future__ import annotations

import argparse
import json
import sys
import threading
from pathlib import Path
from typing import Any, Iterable

import cv2
import numpy as np

from common.messages import HandSample
from evaluation.tracking import GloveScore

#: Lossless, and written by the FFmpeg inside opencv-python: what is read back is what was rendered.
FOURCC = "FFV1"
TRUTH_SUFFIX = ".truth.jsonl"


def truth_path(clip: str | Path) -> Path:
    """The sidecar of ``clip``: the same path with ``.truth.jsonl`` for its suffix."""
    clip = Path(clip)
    return clip.with_name(clip.stem + TRUTH_SUFFIX)


def _plain(value: Any) -> Any:
    """JSON for numpy scalars and tuples inside a truth dict."""
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"not JSON: {type(value).__name__}")


def write_clip(frames: Iterable[tuple[int, np.ndarray, dict[str, Any]]], path: str | Path, fps: float = 30.0,
               **header: Any) -> tuple[Path, Path]:
    """Write RGB ``frames`` (frame, image, truth) to a lossless video at ``path`` and the truth beside it.

    Frames are renumbered from 0 in the order given (a video file's frames are); ``header`` goes in the
    sidecar's first line with the size, rate and frame count. Returns (clip, truth) paths.
    """
    path = Path(path)
    frames = list(frames)
    if not frames:
        raise ValueError("write_clip: no frames")
    h, w = frames[0][1].shape[:2]
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*FOURCC), float(fps), (w, h))
    if not writer.isOpened():
        raise OSError(f"OpenCV cannot write {FOURCC} video to {path}")
    sidecar = truth_path(path)
    try:
        with sidecar.open("w", encoding="utf-8") as out:
            meta = dict(header, width=w, height=h, fps=float(fps), frames=len(frames), fourcc=FOURCC)
            out.write(json.dumps({"clip": meta}, default=_plain) + "\n")
            for k, (_, image, truth) in enumerate(frames):
                if image.shape[:2] != (h, w):
                    raise ValueError(f"write_clip: frame {k} is {image.shape[1]}x{image.shape[0]}, the clip {w}x{h}")
                writer.write(cv2.cvtColor(image, cv2.COLOR_RGB2BGR))
                out.write(json.dumps(dict(truth, frame=k), default=_plain) + "\n")
    finally:
        writer.release()
    return path, sidecar


def read_clip(path: str | Path) -> list[np.ndarray]:
    """Every frame of a video as RGB, as the ``file:`` camera source reads it."""
    cap = cv2.VideoCapture(str(path))
    try:
        images = []
        while True:
            ok, image = cap.read()
            if not ok:
                return images
            images.append(cv2.cvtColor(image, cv2.COLOR_BGR2RGB))
    finally:
        cap.release()


def read_truth(path: str | Path) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """The sidecar's header and its per-frame truth, in frame order."""
    header, rows = {}, []
    with Path(path).open(encoding="utf-8") as lines:
        for line in lines:
            if not line.strip():
                continue
            row = json.loads(line)
            if "clip" in row and "frame" not in row:
                header = row["clip"]
            else:
                rows.append(row)
    rows.sort(key=lambda r: r["frame"])
    return header, rows


def score_hands(hands: Iterable[HandSample], truth: list[dict[str, Any]]) -> dict[str, Any]:
    """Score hand samples against a clip's truth, matched by frame number (``GloveScore``'s figures, false
    gloves included), plus how many truth frames got no sample (``missing``)."""
    by_frame = {h.frame: h for h in hands}
    score, missing = GloveScore(), 0
    for row in truth:
        hand = by_frame.get(row["frame"])
        if hand is None:
            missing += 1
            continue
        score.add(hand.found, hand.u, hand.v, row.get("glove"))
    return dict(score.summary(), frames=len(truth), missing=missing)


def _listen(endpoint: str, role: str, prefix: str, idle_s: float, first_s: float) -> list[HandSample]:
    """Hand samples from a running ``hubot-sensing`` until none came for ``idle_s`` (the clip ended), or for
    ``first_s`` before the first. ``role``: ``connect`` to an entry someone listens on (hubot-motion), or
    ``listen`` on it (the sensing process alone connects to it)."""
    from common.config import load_config
    from common.keys import KeySpace
    from common.zenoh_session import Inbox, open_session

    cfg = load_config(overrides=[f'zenoh.entry="{endpoint}"', f'zenoh.prefix="{prefix}"'])
    hands: list[HandSample] = []
    came = threading.Event()

    def on_hand(h: HandSample) -> None:
        hands.append(h)
        came.set()
    session = open_session(cfg.zenoh, role=role)
    try:
        sub = Inbox().subscribe(session, KeySpace(prefix).sensing_hand, HandSample.decode, on_hand)
        while came.wait(idle_s if hands else first_s):
            came.clear()
        sub.undeclare()
    finally:
        session.close()
    return hands


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m evaluation.clips", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="cmd", required=True)
    wr = sub.add_parser("write", help="render a named scene (sim/scenes.py) to a clip and its truth")
    wr.add_argument("scene")
    wr.add_argument("clip", help="output video, e.g. walk_in.avi")
    sc = sub.add_parser("score", help="score hubot/sensing/hand samples against a clip's truth")
    sc.add_argument("truth", help="the clip's .truth.jsonl")
    src = sc.add_mutually_exclusive_group(required=True)
    src.add_argument("--hands", help="a file of HandSample JSON lines")
    src.add_argument("--connect", metavar="ENDPOINT", help="connect to this entry (hubot-motion listens on it)")
    src.add_argument("--listen", metavar="ENDPOINT", help="listen on this entry (hubot-sensing alone; start this first)")
    sc.add_argument("--prefix", default="hubot")
    sc.add_argument("--idle-s", type=float, default=3.0, help="the run is over after this long without a sample")
    args = parser.parse_args(argv)
    if args.cmd == "write":
        from sim.scenes import scene

        recipe = scene(args.scene)
        clip, truth = write_clip(recipe.render(), args.clip, scene=recipe.name, camera_motion=recipe.model,
                                 doc=recipe.doc)
        print(f"{clip} ({recipe.frames} frames), truth {truth}")
        return 0
    _, truth = read_truth(args.truth)
    if args.hands:
        with open(args.hands, encoding="utf-8") as lines:
            hands = [HandSample.decode(line.encode()) for line in lines if line.strip()]
    else:
        role, endpoint = ("connect", args.connect) if args.connect else ("listen", args.listen)
        hands = _listen(endpoint, role, args.prefix, args.idle_s, first_s=60.0)
    print(json.dumps(score_hands(hands, truth), indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
