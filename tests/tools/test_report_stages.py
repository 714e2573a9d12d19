"""The report's Figs. 3 and 4: frames replayed into a fresh pipeline give human search's stages and SSGA-1's
templates at one frame, drawn as the panels the captions promise; recorded head poses go with their frames."""
from __future__ import annotations

import json

import numpy as np
import pytest

from common.config import load_config
from common.messages import CameraFrame, HeadPose
from common.zenoh_session import open_session
from evaluation.tracking import iou
from helpers import free_port
from hubot import mcap_io
from hubot.record import Recorder
from hubot.report import build_report, figures, stages
from hubot.report.session import Session
from sim.frames import render_sequence

PNG = b"\x89PNG\r\n\x1a\n"
#: After the walk-in, while the person draws their first gesture with the glove in view.
TARGET = 130


@pytest.fixture(scope="module")
def scene():
    cfg = load_config(overrides=["sensing.colour_levels=8"])
    frames = list(render_sequence(cfg.sim, TARGET + 60, hfov_deg=cfg.camera.hfov_deg))
    st = stages.replay(((i, img, None) for i, img, _ in frames), cfg.sensing, cfg.ssga1, cfg.camera.hfov_deg,
                       TARGET)
    return frames, st


def test_replay_keeps_the_stages_of_a_frame_with_the_person_and_the_glove(scene):
    frames, st = scene
    assert st is not None and TARGET <= st.frame < TARGET + stages.LOOK_ON_FRAMES
    truth = frames[st.frame][2]
    assert iou(st.bbox, truth["person_bbox"]) >= 0.5
    assert st.glove is not None and np.hypot(st.glove[0] - truth["glove"]["u"], st.glove[1] - truth["glove"]["v"]) < 3
    assert np.array_equal(st.image, frames[st.frame][1])
    assert st.levels == 8 and all(len(np.unique(st.reduced[..., c])) <= 8 for c in range(3))
    assert set(np.unique(st.foreground)) <= {0, 1} and st.foreground[st.person_mask > 0].all()
    assert st.population is not None and len(st.population) == len(st.fitness) > 1


def test_fig3_has_the_paper_s_panels_with_the_person_s_box(scene, tmp_path):
    _, st = scene
    fig = figures.fig3_figure(st)
    axes = fig.axes
    assert len(axes) == len(figures.FIG3_PANELS) == 6
    assert all(a.get_title().startswith(t) for a, t in zip(axes, figures.FIG3_PANELS))
    assert "8 per channel" in axes[1].get_title()
    shown = [a.images[0].get_array() for a in axes]
    assert np.array_equal(shown[0], st.image) and np.array_equal(shown[1], st.reduced)
    assert np.array_equal(shown[3], st.difference) and np.array_equal(shown[4], st.foreground)
    box = axes[5].patches[0]
    assert (box.get_x() + 0.5, box.get_y() + 0.5, box.get_width(), box.get_height()) == tuple(st.bbox)
    name = figures.fig3(st, tmp_path / "fig3.png")
    assert name == "fig3.png" and (tmp_path / name).read_bytes()[:8] == PNG


def test_fig4_draws_every_template_and_the_best_one_apart(scene, tmp_path):
    _, st = scene
    fig = figures.fig4_figure(st)
    assert [a.get_title() for a in fig.axes] == list(figures.FIG4_PANELS)
    squares = fig.axes[2].patches
    assert len(squares) == len(st.population) + 1  # the population, and the best one's ring
    best = st.population[int(np.argmax(st.fitness))]
    red = [p for p in squares if p.get_linewidth() == 2.0]
    assert len(red) == 1 and np.allclose((red[0].get_x(), red[0].get_y()), best[:2] - best[2])
    # The crop is around the glove, in image pixels.
    x0, x1 = fig.axes[0].get_xlim()
    assert x0 <= st.glove[0] <= x1
    name = figures.fig4(st, tmp_path / "fig4.png")
    assert (tmp_path / name).read_bytes()[:8] == PNG


def test_session_frames_give_each_frame_the_head_pose_the_live_process_took():
    s = Session(path=None, prefix="hubot")
    for n in range(4):
        img = np.full((12, 16, 3), 10 * n, np.uint8)
        s.camera[n] = mcap_io.encode("camera", CameraFrame(n, n / 30, img).encode())[1]
        s.camera_t_ns[n] = int(1e9 + n * 1e8)
    # Poses at 1.05, 1.25 and 1.32 s; frames at 1.0 (none yet), 1.1 and 1.2 (the first one only: the next
    # is further away than the 40 ms the live process waits), 1.3 (between the second and the third).
    s.heads = [(int(1e9 + 0.5e8), HeadPose(0.1, -0.2).encode()), (int(1e9 + 2.5e8), HeadPose(0.3, 0.0).encode()),
               (int(1e9 + 3.2e8), HeadPose(0.5, 0.0).encode())]
    got = list(stages.session_frames(s))
    assert [g[0] for g in got] == [0, 1, 2, 3] and [int(g[1][0, 0, 0]) for g in got] == [0, 10, 20, 30]
    heads = [g[2] for g in got]
    assert heads[0] is None
    assert heads[1] == pytest.approx((-0.1, -0.2)) and heads[2] == pytest.approx((-0.1, -0.2))
    assert heads[3] == pytest.approx((-(0.3 + 0.2 * 5 / 7), 0.0))
    assert all(h is None for _, _, h in stages.session_frames(s, use_head_pose=False))


def test_a_report_of_a_recording_shows_figs_3_and_4_with_their_captions(scene, tmp_path):
    """A recording made of rendered frames (and a still head's poses), no processes: the report's own path."""
    frames, _ = scene
    cfg = load_config(overrides=[f'zenoh.entry="tcp/127.0.0.1:{free_port()}"', f'motion.data_dir="{tmp_path}"'],
                      environ={})
    session = open_session(cfg.zenoh, role="listen")
    path = tmp_path / "s.mcap"
    try:
        rec = Recorder(cfg, path, session=session)
        t0 = 10**18
        for i, img, _ in frames:
            t = t0 + int(i * 1e9 / 30)
            rec.write("hubot/motion/head", HeadPose(0.0, 0.0).encode(), t - 5_000_000)
            rec.write("hubot/sim/camera", CameraFrame(i, i / 30, img).encode(), t)
        rec.close()
    finally:
        session.close()
    index = build_report(path, tmp_path / "report", cfg)
    summary = json.loads((index.parent / "summary.json").read_text())
    figs = {f["id"]: f for f in summary["figures"]}
    assert {"fig3", "fig4"} <= set(figs), summary["notes"]
    assert "Fig. 3" in figs["fig3"]["caption"] and "replaying the recorded frames" in figs["fig3"]["caption"]
    assert "off in this run" in figs["fig3"]["caption"] or "levels per channel" in figs["fig3"]["caption"]
    for f in ("fig3", "fig4"):
        assert (index.parent / figs[f]["file"]).read_bytes()[:8] == PNG
        assert f"<figure id='{f}'><img src='{figs[f]['file']}'" in index.read_text()
