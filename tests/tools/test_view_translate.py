"""The viewer's translation without processes: camera bytes as the SDK writes them, overlays, joints, log, layout."""
from __future__ import annotations

import json

import numpy as np
import pytest
from foxglove import messages as fm

from common.config import load_config
from common.errors import ConfigError, MessageError
from common.joints import JOINTS
from common.messages import CameraFrame, Event, HandSample, HumanObservation, MotionState, compressed_image
from common.messages.compressed_image import read_fields
from helpers import REPO
from hubot.view import layout, topics as t
from hubot.view.translate import Translator


def _frame(n: int = 4, stamp: float = 12.345678901) -> CameraFrame:
    return CameraFrame(n, stamp, np.random.default_rng(n).integers(0, 255, (120, 160, 3), dtype=np.uint8))


def _state(position: float, stamp: float = 1765634000.0) -> MotionState:
    joints = {j.name: {"position_rad": position, "velocity_rad_s": 0.0, "target_rad": position + 0.1}
              for j in reversed(JOINTS)}  # not the table's order: the translator must put it back
    return MotionState("imitation", "imitation", False, joints=joints, stamp=stamp)


@pytest.fixture
def translator():
    tr = Translator("hubot", path_s=5.0)
    yield tr
    tr.close()


def test_camera_message_is_the_sdks_compressed_image_and_comes_back_exactly():
    frame = _frame()
    data = compressed_image.encode(frame)
    sec, nsec = compressed_image.stamp_parts(frame.stamp)
    sdk = fm.CompressedImage(timestamp=fm.Timestamp(sec=sec, nsec=nsec), frame_id="head_camera",
                             data=compressed_image.png_with_header(frame), format="png").encode()
    assert data == sdk
    back = compressed_image.decode(data)
    assert back.encode() == frame.encode()  # frame number, f64 stamp and every pixel
    assert compressed_image.frame_number(data) == frame.frame


def test_a_malformed_image_message_is_refused():
    with pytest.raises(MessageError):
        compressed_image.decode(b"\x12\xff\xff\xff")
    with pytest.raises(MessageError, match="does not decode"):
        compressed_image.decode(b"\x12\x03abc")


def test_annotations_draw_person_glove_and_template_at_the_images_timestamp(translator):
    frame = _frame(10, 3.25)
    (topic, image), = translator.translate("hubot/sim/camera", frame.encode())
    assert topic == t.CAMERA
    translator.translate("hubot/sensing/human", HumanObservation(10, 3.25, True, [20, 10, 40, 90], [40, 55]).encode())
    for k, u in enumerate((50.0, 55.0, 60.0)):
        out = dict(translator.translate("hubot/sensing/hand",
                                        HandSample(8 + k, 3.25 - 0.1 * (2 - k), True, u, 60.0, 0.9, r_px=5.0).encode()))
    ann = read_fields(out[t.ANNOTATIONS])
    # ImageAnnotations: circles 1, points 2, texts 3; each annotation's timestamp is its field 1.
    assert read_fields(read_fields(image)[1][0]) == read_fields(read_fields(ann[1][0])[1][0])  # same stamp: in sync
    circle = read_fields(ann[1][0])
    centre = read_fields(circle[2][0])
    assert len(ann[1]) == 1 and (centre[1], centre[2]) == ([60.0], [60.0])  # the glove, at the last (u, v)
    shapes = [read_fields(p) for p in ann[2]]
    loops = [s for s in shapes if s.get(2) == [2]]  # LineLoop: the person's box and the template square
    strips = [s for s in shapes if s.get(2) == [3]]  # LineStrip: the glove's path
    assert len(loops) == 2 and len(strips) == 1 and len(strips[0][3]) == 3
    texts = [read_fields(x)[3][0] for x in ann[3]]
    assert b"person" in texts and any(x.startswith(b"glove 0.90") for x in texts)


def test_template_falls_back_to_a_fixed_square_and_an_old_frames_box_is_not_drawn(translator):
    translator.translate("hubot/sensing/human", HumanObservation(1, 0.1, True, [20, 10, 40, 90], [40, 55]).encode())
    out = dict(translator.translate("hubot/sensing/hand", HandSample(9, 0.5, True, 50.0, 60.0, 0.7).encode()))
    shapes = [read_fields(p) for p in read_fields(out[t.ANNOTATIONS])[2]]
    assert [s.get(2) for s in shapes] == [[2]]  # only the template square: the box is 8 frames old


def test_motion_state_gives_joint_states_commands_limits_and_one_log_line_per_change(translator):
    first = dict(translator.translate("hubot/motion/state", _state(0.25).encode()))
    assert {t.JOINTS, t.COMMANDS, t.LIMITS, t.STATUS, t.LOG, t.ROBOT} <= set(first)
    joints = [read_fields(j) for j in read_fields(first[t.JOINTS])[2]]
    assert [j[1][0].decode() for j in joints] == [j.name for j in JOINTS]  # the table's order
    assert all(j[2] == [0.25] for j in joints)  # JointState.position
    commands = [read_fields(j) for j in read_fields(first[t.COMMANDS])[2]]
    assert [c[1][0].decode() for c in commands] == [j.name for j in JOINTS]
    limits = json.loads(first[t.LIMITS])["joints"]
    assert limits["r_elbow"] == {"lower_rad": 0.0, "upper_rad": 2.4}
    assert b"mode imitation, behaviour imitation, e-stop released" in first[t.LOG]
    second = dict(translator.translate("hubot/motion/state", _state(0.3, 1765634000.5).encode()))
    assert t.LOG not in second  # nothing changed
    engaged = _state(0.3, 1765634001.0)
    engaged.estop = True
    assert b"e-stop engaged" in dict(translator.translate("hubot/motion/state", engaged.encode()))[t.LOG]


def test_events_become_log_lines_with_a_level(translator):
    (topic, data), = translator.translate("hubot/motion/events", Event("estop", {"state": "engaged"}, 5.0).encode())
    log = read_fields(data)
    assert topic == t.LOG and log[3] == [b"e-stop engaged"] and log[2] == [3]  # LogLevel.Warning
    (_, data), = translator.translate("hubot/motion/events", Event("trial", {"trial": 2, "node": 1, "new": True,
                                                                          "fitness": 0.2}, 6.0).encode())
    assert read_fields(data)[3][0].startswith(b"trial 2: SOM node 1 (new)")


def test_bad_payloads_are_refused_and_change_nothing(translator):
    for key, payload in (("hubot/sim/camera", b"HBCF"), ("hubot/sensing/hand", b'{"frame": 1}'),
                         ("hubot/motion/state", b"not json")):
        with pytest.raises(MessageError):
            translator.translate(key, payload)
    assert translator.translate("hubot/sim/state", b"{}") == []  # not a key the viewer shows


def test_the_shipped_layout_is_current_and_names_only_written_topics():
    shipped = (REPO / "docs" / "foxglove-layout.json").read_text()
    assert shipped == layout.layout_json(), "regenerate: python -m hubot.view.layout > docs/foxglove-layout.json"
    used = layout.topics_used(json.loads(shipped))
    assert {t.CAMERA, t.ANNOTATIONS, t.JOINTS, t.COMMANDS, t.LIMITS, t.ROBOT, t.PATHS, t.LOG} <= used <= set(t.CHANNELS)


@pytest.mark.parametrize("host", ["0.0.0.0", "::", "[::]", ""])
def test_a_wildcard_bind_for_the_viewer_is_refused(host):
    with pytest.raises(ConfigError, match=r"config \[view\] host = .*wildcard"):
        load_config(overrides=[f'view.host="{host}"'], environ={})
