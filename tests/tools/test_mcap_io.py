"""Recording and reading back MCAP without processes: payloads come back exact; bad files give one line."""
from __future__ import annotations

import subprocess
import sys
import threading

import numpy as np
import pytest
from mcap.reader import make_reader

from common.config import load_config
from common.messages import CameraFrame, Event, HandSample
from common.zenoh_session import open_session
from helpers import free_port, wait_for
from hubot import mcap_io, replay
from hubot.record import Recorder
from sensing_cpu.sources import SourceContext, SourceError, open_source


def _cfg(port: int, prefix: str = "hubot"):
    return load_config(overrides=[f'zenoh.entry="tcp/127.0.0.1:{port}"', f'zenoh.prefix="{prefix}"'], environ={})


def _frame(n: int) -> CameraFrame:
    rng = np.random.default_rng(n)
    return CameraFrame(n, 12.5 + n / 30, rng.integers(0, 255, (120, 160, 3), dtype=np.uint8))


@pytest.fixture
def recording(tmp_path):
    """A recording of camera frames, hand samples, events and a bare word, made through Zenoh."""
    cfg = _cfg(free_port())
    session = open_session(cfg.zenoh, role="listen")
    path = tmp_path / "s.mcap"
    payloads = {"hubot/sim/camera": [_frame(n).encode() for n in range(5)],
                "hubot/sensing/hand": [HandSample(n, 1.0 + n, True, 10.0 + n, 20.5).encode() for n in range(5)],
                "hubot/motion/events": [Event("trial", {"node": 3, "new": True}, 5.0).encode()],
                "hubot/motion/mode": [b"imitation"]}
    try:
        rec = Recorder(cfg, path, session=session)
        for key, items in payloads.items():
            for p in items:
                session.put(key, p)
        wait_for(lambda: rec.total >= sum(len(v) for v in payloads.values()), 10, "every payload recorded")
        rec.close()
    finally:
        session.close()
    return path, payloads


def test_recorded_payloads_come_back_exactly_and_open_as_foxglove_channels(recording):
    path, payloads = recording
    got: dict[str, list[bytes]] = {}
    for msg in mcap_io.read(path):
        got.setdefault(msg.topic, []).append(mcap_io.to_payload(msg.kind, msg.data))
    assert got == payloads
    with path.open("rb") as fh:
        summary = make_reader(fh).get_summary()
    by_topic = {c.topic: c for c in summary.channels.values()}
    camera = by_topic["/camera"]  # the viewer's camera topic is the recording of the camera key
    assert summary.schemas[camera.schema_id].name == "foxglove.CompressedImage"
    assert (camera.message_encoding, summary.schemas[camera.schema_id].encoding) == ("protobuf", "protobuf")
    assert camera.metadata == {"hubot_payload": "camera", "hubot_key": "hubot/sim/camera"}
    hand = by_topic["hubot/sensing/hand"]
    assert (summary.schemas[hand.schema_id].name, hand.message_encoding) == ("hubot.HandSample", "json")
    assert by_topic["/camera/annotations"].metadata == {"hubot_payload": "view"}
    with path.open("rb") as fh:
        assert mcap_io.recording_version(make_reader(fh)) == mcap_io.RECORDING_VERSION


def test_sensing_source_reads_the_recorded_camera(recording, tmp_path):
    path, payloads = recording
    cfg = load_config(overrides=[f'sensing.camera="mcap:{path}"', "sensing.realtime=false"], environ={})
    with open_source(cfg.sensing.camera, SourceContext(cfg.sensing)) as src:
        frames = [src.read(0.1) for _ in range(6)]
    want = [CameraFrame.decode(p) for p in payloads["hubot/sim/camera"]]
    assert [f.frame for f in frames[:5]] == [w.frame for w in want] and frames[5] is None and src.ended
    assert all(np.array_equal(f.image, w.image) and f.stamp == w.stamp for f, w in zip(frames, want))


def test_replay_publishes_the_chosen_keys_with_their_timing(recording):
    path, payloads = recording
    cfg = _cfg(free_port(), prefix="other")
    session = open_session(cfg.zenoh, role="listen")
    seen: list[tuple[str, bytes]] = []
    lock = threading.Lock()

    def on(sample):
        with lock:
            seen.append((str(sample.key_expr), sample.payload.to_bytes()))
    sub = session.declare_subscriber("other/**", on)
    try:
        counts = replay.replay(cfg, str(path), rate=0, keys=["sensing/hand", "motion/**"], session=session)
        wait_for(lambda: len(seen) >= 6, 10, "the replayed messages")
    finally:
        sub.undeclare()
        session.close()
    assert counts == {"other/sensing/hand": 5, "other/motion/events": 1, "other/motion/mode": 1}
    assert [p for k, p in seen if k == "other/sensing/hand"] == payloads["hubot/sensing/hand"]
    assert not any(k.endswith("sim/camera") for k, _ in seen)


def _bad_files(tmp_path, good):
    data = good.read_bytes()
    truncated = tmp_path / "cut.mcap"
    truncated.write_bytes(data[: len(data) // 2])
    foreign = tmp_path / "photo.mcap"
    foreign.write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(200))
    return {"truncated": truncated, "not an MCAP file": foreign}


def test_truncated_and_foreign_files_give_one_clear_line(recording, tmp_path):
    path, _ = recording
    for says, bad in _bad_files(tmp_path, path).items():
        for argv in (["-m", "hubot.cli", "replay", str(bad), "--connect", f"tcp/127.0.0.1:{free_port()}"],
                     ["-m", "hubot.cli", "report", str(bad), "--out", str(tmp_path / "r")]):
            r = subprocess.run([sys.executable, *argv], capture_output=True, text=True, timeout=60,
                               stdin=subprocess.DEVNULL)
            lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
            assert r.returncode == 2 and len(lines) == 1 and says in lines[0], (argv, r.stdout, r.stderr)
        cfg = load_config(overrides=[f'sensing.camera="mcap:{bad}"'], environ={})
        with pytest.raises(SourceError, match=says):
            open_source(cfg.sensing.camera, SourceContext(cfg.sensing))
