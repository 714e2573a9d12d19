"""Recordings in the viewer's schemas: Rerun's importer reads them, old ones still replay, damage is one line."""
from __future__ import annotations

import json
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from common.config import load_config
from common.joints import JOINTS
from common.messages import CameraFrame, Event, HandSample, MotionState
from common.zenoh_session import open_session
from helpers import free_port, wait_for
from hubot import mcap_io, replay
from hubot.record import Recorder
from sensing_cpu.sources import SourceContext, open_source

FRAMES = 40  # of noise: ~57 kB of PNG each, so the recording spans several 1 MiB chunks
LIVE: dict = {}  # recording path -> what its recorder handed the live sink: (topic, log time ns)


def _cfg(port: int | None = None, prefix: str = "hubot"):
    return load_config(overrides=[f'zenoh.entry="tcp/127.0.0.1:{port or free_port()}"', f'zenoh.prefix="{prefix}"'],
                       environ={})


def _frames() -> list[bytes]:
    rng = np.random.default_rng(3)
    return [CameraFrame(n, 100.0 + n / 30, rng.integers(0, 255, (120, 160, 3), dtype=np.uint8)).encode()
            for n in range(FRAMES)]


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    """Camera frames, hand samples, motion states and an event, written by the Recorder (no stack)."""
    path = tmp_path_factory.mktemp("rec") / "s.mcap"
    cfg = _cfg()
    session = open_session(cfg.zenoh, role="listen")
    frames = _frames()
    t0 = time.time_ns()
    live: list[tuple[str, int]] = []  # what a live server beside the recorder (hubot demo --view) was handed
    try:
        with Recorder(cfg, path, session=session, on_view=lambda topic, data, t_ns: live.append((topic, t_ns))) as rec:
            for n, payload in enumerate(frames):
                t_ns = t0 + n * 33_000_000
                rec.write("hubot/sim/camera", payload, t_ns)
                rec.write("hubot/sensing/hand", HandSample(n, 100.0 + n / 30, True, 40.0 + n, 60.0, 0.8,
                                                           r_px=4.0).encode(), t_ns + 1)
                joints = {j.name: {"position_rad": 0.01 * n, "velocity_rad_s": 0.0, "target_rad": 0.02 * n}
                          for j in JOINTS}
                rec.write("hubot/motion/state", MotionState("imitation", "imitation", False, joints=joints,
                                                            stamp=t_ns / 1e9).encode(), t_ns + 2)
            rec.write("hubot/motion/events", Event("estop", {"state": "engaged"}, t0 / 1e9).encode(), t0 + 3)
    finally:
        session.close()
    LIVE[path] = live
    return path, frames


def test_the_live_sink_gets_exactly_what_the_recording_holds_of_the_viewer(recording):
    path, _ = recording
    recorded = [(m.topic if m.kind == "view" else "/camera", m.log_time_ns)
                for m in mcap_io.read(path, include_view=True) if m.kind in ("view", "camera")]
    assert sorted(LIVE[path]) == sorted(recorded) and len({t for t, _ in recorded}) >= 8


def _chunks(path):
    with path.open("rb") as fh:
        return sorted(make_reader(fh).get_summary().chunk_indexes, key=lambda c: c.chunk_start_offset)


@pytest.fixture
def rerun_offline(tmp_path, monkeypatch):
    """Rerun's usage analytics off (it would send them off this machine): its config in a private folder."""
    config = tmp_path / "xdg"
    (config / "rerun").mkdir(parents=True)
    (config / "rerun" / "analytics.json").write_text(json.dumps(
        {"analytics_enabled": False, "analytics_id": "0" * 32, "metadata": {},
         "config_file_path": str(config / "rerun" / "analytics.json"), "data_dir_path": str(tmp_path / "rerun-data")}))
    monkeypatch.setenv("XDG_CONFIG_HOME", str(config))
    return config


def test_rerun_importer_finds_the_images_and_the_lens_export_plots_joints(recording, tmp_path, rerun_offline):
    pytest.importorskip("rerun")
    from rerun.chunk import McapReader, RrdReader
    path, frames = recording
    found: dict[str, dict[str, int]] = {}
    for chunk in McapReader(path).stream():  # Rerun's own MCAP importer, as `rerun s.mcap` runs it
        found.setdefault(chunk.entity_path, {})
        for name in chunk.to_record_batch().schema.names:
            found[chunk.entity_path][name] = found[chunk.entity_path].get(name, 0) + chunk.num_rows
    assert found["/camera"]["EncodedImage:blob"] == FRAMES          # images, decoded natively
    assert found["/log"]["TextLog:text"] >= 2                       # the event and the first state line
    assert found["/joints"]["foxglove.JointStates:message"] == FRAMES  # kept as a struct, not a series
    assert not any("Scalars:scalars" in cols for cols in found.values())  # the measured reason for `hubot rrd`
    out = tmp_path / "s.rrd"
    r = subprocess.run([sys.executable, "-m", "hubot.cli", "rrd", str(path), "--out", str(out)],
                       capture_output=True, text=True, timeout=120, stdin=subprocess.DEVNULL)
    assert r.returncode == 0, r.stderr
    series: dict[str, list[float]] = {}
    images = 0
    for chunk in RrdReader(out).stream():
        batch = chunk.to_record_batch()
        if "Scalars:scalars" in batch.schema.names:
            series.setdefault(chunk.entity_path, []).extend(
                v[0] for v in batch.column(batch.schema.names.index("Scalars:scalars")).to_pylist())
        if "EncodedImage:blob" in batch.schema.names:
            images += chunk.num_rows
    assert images == FRAMES
    assert sorted(series["/joints/position/r_elbow"]) == pytest.approx([0.01 * n for n in range(FRAMES)])
    assert sorted(series["/joints/command/r_elbow"]) == pytest.approx([0.02 * n for n in range(FRAMES)])


def _damage(path, tmp_path, chunk_number: int):
    data = bytearray(path.read_bytes())
    chunks = _chunks(path)
    assert len(chunks) >= 3, "the fixture must span several chunks"
    c = chunks[chunk_number - 1]
    middle = c.chunk_start_offset + c.chunk_length // 2
    data[middle:middle + 64] = bytes(64)  # header and footer intact, one chunk's compressed data not
    bad = tmp_path / "damaged.mcap"
    bad.write_bytes(bytes(data))
    return bad, len(chunks)


def test_a_damaged_chunk_is_named_in_one_line_and_replay_publishes_nothing(recording, tmp_path):
    path, _ = recording
    bad, n = _damage(path, tmp_path, 2)
    cfg = _cfg()
    session = open_session(cfg.zenoh, role="listen")
    seen = []
    sub = session.declare_subscriber("hubot/**", lambda s: seen.append(str(s.key_expr)))
    try:
        with pytest.raises(mcap_io.DamagedChunk, match=f"chunk 2 of {n} is damaged"):
            replay.replay(cfg, str(bad), rate=0, keys=["**"], session=session)
        time.sleep(0.3)  # anything published would have arrived on the loopback by now
    finally:
        sub.undeclare()
        session.close()
    assert seen == []
    r = subprocess.run([sys.executable, "-m", "hubot.cli", "replay", str(bad), "--connect",
                        f"tcp/127.0.0.1:{free_port()}"], capture_output=True, text=True, timeout=60,
                       stdin=subprocess.DEVNULL)
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert r.returncode == 2 and len(lines) == 1 and f"chunk 2 of {n} is damaged" in lines[0], r.stderr
    assert "Traceback" not in r.stderr and "publishing" not in r.stdout


def test_the_report_is_built_from_what_could_be_read(recording, tmp_path):
    path, _ = recording
    bad, n = _damage(path, tmp_path, 2)
    skipped = []
    kept = list(mcap_io.read(bad, on_damage=lambda err: skipped.append(str(err))))
    assert len(skipped) == 1 and f"chunk 2 of {n}" in skipped[0]
    assert 0 < sum(m.topic == "hubot/sim/camera" for m in kept) < FRAMES
    out = tmp_path / "report"
    r = subprocess.run([sys.executable, "-m", "hubot.cli", "report", str(bad), "--out", str(out)],
                       capture_output=True, text=True, timeout=240, stdin=subprocess.DEVNULL)
    warnings = [ln for ln in r.stderr.splitlines() if "damaged" in ln]
    assert r.returncode == 0 and len(warnings) == 1 and f"chunk 2 of {n}" in warnings[0], r.stderr
    assert "Traceback" not in r.stderr
    notes = json.loads((out / "summary.json").read_text())["notes"]
    assert any(f"chunk 2 of {n} is damaged" in note for note in notes)


def test_a_directory_is_named_a_directory(tmp_path):
    for argv in (["replay", str(tmp_path), "--connect", f"tcp/127.0.0.1:{free_port()}"],
                 ["report", str(tmp_path), "--out", str(tmp_path / "r")]):
        r = subprocess.run([sys.executable, "-m", "hubot.cli", *argv], capture_output=True, text=True, timeout=60,
                           stdin=subprocess.DEVNULL)
        lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
        assert r.returncode == 2 and len(lines) == 1 and "is a directory" in lines[0], (argv, r.stderr)


def _version1(tmp_path, frames: list[bytes]):
    """A recording as hubot wrote it before versions: JSON camera on the key's own topic, no metadata."""
    path = tmp_path / "v1.mcap"
    with path.open("wb") as fh:
        w = Writer(fh, compression=CompressionType.ZSTD)
        w.start(profile=mcap_io.PROFILE, library=mcap_io.LIBRARY)
        name, schema, kind = mcap_io.schema_for("sim/camera")
        sid = w.register_schema(name, "jsonschema", json.dumps(schema).encode())
        cid = w.register_channel("hubot/sim/camera", "json", sid, {"hubot_payload": kind})
        for n, p in enumerate(frames):
            w.add_message(cid, log_time=1_000_000 * n, data=mcap_io.encode("camera", p)[1], publish_time=1_000_000 * n)
        w.finish()
    return path


def test_a_version_1_recording_still_replays_exactly_and_feeds_the_camera_source(tmp_path):
    frames = _frames()[:5]
    path = _version1(tmp_path, frames)
    got = [mcap_io.to_payload(m.kind, m.data) for m in mcap_io.read(path)]
    assert got == frames
    cfg = load_config(overrides=[f'sensing.camera="mcap:{path}"', "sensing.realtime=false"], environ={})
    with open_source(cfg.sensing.camera, SourceContext(cfg.sensing)) as src:
        read = [src.read(0.1) for _ in range(5)]
    assert [f.encode() for f in read] == frames


def test_the_camera_source_reads_version_2_exactly(recording):
    path, frames = recording
    cfg = load_config(overrides=[f'sensing.camera="mcap:{path}"', "sensing.realtime=false"], environ={})
    with open_source(cfg.sensing.camera, SourceContext(cfg.sensing)) as src:
        read = [src.read(0.1) for _ in range(FRAMES)]
    assert [f.encode() for f in read] == frames


def test_a_recording_from_a_newer_hubot_is_refused_with_its_version(tmp_path):
    path = tmp_path / "v9.mcap"
    with path.open("wb") as fh:
        w = Writer(fh)
        w.start(profile=mcap_io.PROFILE, library=mcap_io.LIBRARY)
        w.add_metadata(mcap_io.METADATA_NAME, {"recording_version": "9"})
        w.finish()
    r = subprocess.run([sys.executable, "-m", "hubot.cli", "replay", str(path), "--connect",
                        f"tcp/127.0.0.1:{free_port()}"], capture_output=True, text=True, timeout=60,
                       stdin=subprocess.DEVNULL)
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert r.returncode == 2 and len(lines) == 1 and "recording version 9" in lines[0], r.stderr


def test_replay_of_version_2_gives_the_camera_payloads_back(recording):
    path, frames = recording
    cfg = _cfg(prefix="other")
    session = open_session(cfg.zenoh, role="listen")
    seen: list[bytes] = []
    lock = threading.Lock()

    def on(sample):
        with lock:
            seen.append(sample.payload.to_bytes())
    sub = session.declare_subscriber("other/sim/camera", on)
    try:
        counts = replay.replay(cfg, str(path), rate=0, keys=["sim/camera"], session=session)
        wait_for(lambda: len(seen) >= FRAMES, 10, "the replayed frames")
    finally:
        sub.undeclare()
        session.close()
    assert counts == {"other/sim/camera": FRAMES} and seen == frames
