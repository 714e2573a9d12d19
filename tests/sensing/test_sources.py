"""Camera sources: the registry, video files (frames from 0, fast or real time), clear errors."""
from __future__ import annotations

import subprocess
import sys

import cv2
import numpy as np
import pytest

from common.config.perception import SensingConfig
from common.errors import ConfigError
from sensing_cpu.sources import SourceContext, SourceError, open_source


@pytest.fixture()
def video(tmp_path):
    path = tmp_path / "clip.avi"
    out = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 30.0, (160, 120))
    for i in range(12):
        img = np.zeros((120, 160, 3), np.uint8)
        img[:, :, 2] = 200  # BGR red
        img[:10, : 10 * (i + 1)] = 255
        out.write(img)
    out.release()
    return path


def test_file_source_reads_every_frame_from_0_as_rgb(video):
    ctx = SourceContext(SensingConfig(camera=f"file:{video}", realtime=False))
    with open_source(f"file:{video}", ctx) as src:
        frames = []
        while (f := src.read(0.1)) is not None:
            frames.append(f)
        assert src.ended and not src.delivering()
    assert [f.frame for f in frames] == list(range(12))
    assert frames[0].image.shape == (120, 160, 3)
    assert frames[0].image[60, 80, 0] > 150 and frames[0].image[60, 80, 2] < 60  # red in RGB order


def test_file_source_resizes_when_asked(video):
    ctx = SourceContext(SensingConfig(camera=f"file:{video}", realtime=False, frame_width=80, frame_height=60))
    with open_source(f"file:{video}", ctx) as src:
        assert src.read(0.1).image.shape == (60, 80, 3)


@pytest.mark.parametrize("spec,words", [("file:/no/such/clip.mp4", "no such file"), ("device:97", "cannot open"),
                                        ("laser:1", "unknown kind")])
def test_bad_sources_are_clear_errors(spec, words):
    with pytest.raises(SourceError, match=words):
        open_source(spec, SourceContext(SensingConfig()))


def test_unreadable_file_is_a_clear_error(tmp_path):
    junk = tmp_path / "junk.mp4"
    junk.write_bytes(b"not a video at all")
    with pytest.raises(SourceError, match="cannot read"):
        open_source(f"file:{junk}", SourceContext(SensingConfig()))


def test_process_with_missing_file_exits_with_one_line(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "sensing_cpu.main", "--camera", f"file:{tmp_path}/none.mp4",
                           "--connect", "tcp/127.0.0.1:1"], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    assert "no such file" in proc.stderr and "Traceback" not in proc.stderr


@pytest.mark.parametrize("key,value", [("camera", "webcam"), ("hue_max", 500), ("sat_min", -1),
                                       ("background_rate", 0.0), ("frame_width", 100)])
def test_sensing_config_rejects_bad_values(key, value):
    with pytest.raises(ConfigError, match=key):
        SensingConfig(**{key: value})


class _Inbox:
    """Stands in for the validating inbox: keeps the handler so the test delivers frames itself."""

    def subscribe(self, session, key, decode, handler):
        self.handler = handler
        return None


def test_sim_source_stamps_a_frame_when_it_came_in_not_when_it_is_read():
    """The head pose is looked up at arrival: a frame that waited must not get a newer pose."""
    import time

    from common.messages import CameraFrame
    inbox = _Inbox()
    source = open_source("sim", SourceContext(SensingConfig(), session=object(), key="k", inbox=inbox))
    inbox.handler(CameraFrame(frame=0, stamp=0.0, image=np.zeros((120, 160, 3), np.uint8)))
    between = time.monotonic()
    inbox.handler(CameraFrame(frame=1, stamp=0.033, image=np.zeros((120, 160, 3), np.uint8)))
    after = time.monotonic()
    frame = source.read(1.0)
    assert frame.frame == 1 and source.drops == 1
    assert between <= source.arrived_s <= after <= source.last_frame_s
