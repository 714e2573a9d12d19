"""The sensing process on a fixed camera's video, as a user runs it: a clip written from the walk-in scene,
``hubot-sensing --camera file:CLIP`` as a real process at the clip's own rate, its hand samples on Zenoh scored
against the clip's truth; the state names the camera motion model (``fixed`` for a file).

Before the camera motion models, the process followed the view from the image on this clip (follow_view=true,
no head pose for a file) and found the glove on none of the visible frames, and its state had no
``camera_motion``: this test failed there.
"""
from __future__ import annotations

import threading

from common.config import load_config
from common.keys import KeySpace
from common.messages import HandSample, SensingState
from common.zenoh_session import Inbox, get_one, open_session
from evaluation.clips import read_truth, score_hands, write_clip
from helpers import Proc, free_port

PREFIX = "testfixed"


def test_a_fixed_camera_video_through_the_sensing_process(scene_frames, tmp_path):
    clip, truth_file = write_clip(scene_frames("fixed_walk_in"), tmp_path / "walk_in.avi", scene="fixed_walk_in")
    _, truth = read_truth(truth_file)
    entry = f"tcp/127.0.0.1:{free_port()}"
    cfg = load_config(overrides=[f'zenoh.entry="{entry}"', f'zenoh.prefix="{PREFIX}"'])
    keys = KeySpace(PREFIX)
    hands: dict[int, HandSample] = {}
    first = threading.Event()

    def on_hand(h: HandSample) -> None:
        hands[h.frame] = h
        first.set()

    session = open_session(cfg.zenoh, role="listen")
    sub = Inbox().subscribe(session, keys.sensing_hand, HandSample.decode, on_hand)
    sensing = Proc("sensing", ["-m", "sensing_cpu.main", "--connect", entry, "--prefix", PREFIX,
                               "--camera", f"file:{clip}"])
    try:
        assert first.wait(60), f"no hand sample from the sensing process:\n{sensing.output}"
        # The clip plays at its own 30 Hz for 12 s: the process is still running now.
        payload = get_one(session, keys.sensing_state, timeout_s=5.0)
        assert payload is not None, f"no answer on {keys.sensing_state}:\n{sensing.output}"
        state = SensingState.decode(payload)
        code = sensing.proc.wait(timeout=90)  # it ends by itself at the end of the file
    finally:
        sensing.ensure_dead()
        sub.undeclare()
        session.close()
    assert code == 0, sensing.output[-2000:]
    assert state.camera == f"file:{clip}" and state.camera_ok
    assert state.detail.get("camera_motion") == "fixed", state.detail
    s = score_hands(hands.values(), truth)
    assert s["missing"] <= 0.05 * len(truth), s
    assert s["visible_frames"] >= 150, s
    assert s["found_rate"] >= 0.98 and s["median_px"] <= 1.5, s
    assert s["false_glove_rate"] <= 0.01, s
