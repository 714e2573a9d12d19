"""The Foxglove layout of ``docs/foxglove-layout.json``: camera with overlays, the robot in 3D, joint plots, the log.

Built with the SDK's layout types so every panel names only topics of ``hubot/view/topics.py``;
it opens the live server (``hubot view``) and a recording alike. Regenerate the file with
``python -m hubot.view.layout > docs/foxglove-layout.json`` (a test checks it is current).
"""
from __future__ import annotations

import json

import foxglove.layouts as fl

from common.joints import ARM_JOINTS
from hubot.view import topics as t

#: The joints plotted: the right arm's four, measured against commanded, with their limits.
PLOTTED = ARM_JOINTS["right"]


def _joint(topic: str, name: str) -> str:
    return f'{topic}.joints[:]{{name=="{name}"}}.position'


def build() -> fl.Layout:
    """The layout: image (left top), 3D (left bottom), joint plots and state (right top), log (right bottom)."""
    image = fl.ImagePanel(title="head camera: person, glove, SSGA-1 template", config=fl.ImageConfig(
        image_mode=fl.ImageModeConfig(image_topic=t.CAMERA, annotations={t.ANNOTATIONS: fl.ImageAnnotationSettings(
            visible=True)})))
    scene = fl.ThreeDeePanel(title="the robot, the glove's path and the hands' paths", config=fl.ThreeDeeConfig(
        follow_tf=t.FRAME, topics={t.ROBOT: fl.BaseRendererSceneUpdateTopicSettings(visible=True),
                                   t.PATHS: fl.BaseRendererSceneUpdateTopicSettings(visible=True)},
        camera_state=fl.ThreeDeeCameraState(distance=2.6, perspective=True, phi=65.0, theta_offset=150.0,
                                            target=(0.3, 0.0, 0.6))))
    series = []
    for name in PLOTTED:
        series += [fl.PlotSeries(value=_joint(t.JOINTS, name), label=f"{name} measured"),
                   fl.PlotSeries(value=_joint(t.COMMANDS, name), label=f"{name} command")]
    plot = fl.PlotPanel(title="right arm: measured and commanded (rad)", config=fl.PlotConfig(
        paths=series, show_legend=True, following_view_width=30.0))
    limits = fl.PlotPanel(title="r_elbow: position against its limits (rad)", config=fl.PlotConfig(
        paths=[fl.PlotSeries(value=_joint(t.JOINTS, "r_elbow"), label="r_elbow"),
               fl.PlotSeries(value=f"{t.LIMITS}.joints.r_elbow.lower_rad", label="lower limit"),
               fl.PlotSeries(value=f"{t.LIMITS}.joints.r_elbow.upper_rad", label="upper limit")],
        show_legend=True, following_view_width=30.0))
    states = fl.StateTransitionsPanel(title="behaviour and e-stop", config=fl.StateTransitionsConfig(paths=[
        fl.StateTransitionsSeries(value=f"{t.STATUS}.behaviour", label="behaviour"),
        fl.StateTransitionsSeries(value=f"{t.STATUS}.mode", label="mode"),
        fl.StateTransitionsSeries(value=f"{t.STATUS}.estop", label="e-stop")]))
    log = fl.LogPanel(title="behaviour, mode, e-stop, trials and answers", config=fl.LogConfig(
        topic_to_render=t.LOG, show_name=True, show_level=True))

    def split(direction, *items):
        return fl.SplitContainer(direction=direction, items=[fl.SplitItem(proportion=p, content=c) for p, c in items])
    left = split("column", (1.2, image), (1.0, scene))
    right = split("column", (1.0, plot), (0.7, limits), (0.5, states), (0.9, log))
    return fl.Layout(content=split("row", (1.1, left), (1.0, right)))


def layout_json() -> str:
    """The layout as the indented JSON Foxglove imports (Layouts -> Import from file)."""
    return json.dumps(json.loads(build().to_json()), indent=2) + "\n"


def topics_used(layout: dict) -> set[str]:
    """Every viewer topic a layout's panels name (for the test that the layout and the channels agree)."""
    text = json.dumps(layout)
    return {topic for topic in t.CHANNELS if f'"{topic}"' in text or f'"{topic}.' in text}


if __name__ == "__main__":
    print(layout_json(), end="")
