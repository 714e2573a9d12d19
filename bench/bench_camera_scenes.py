"""Camera motion models and blue that is not a glove, on the named scenes of ``sim/scenes.py``.

For each fixed-camera scene, every camera motion model (``fixed``, ``image``, and ``head`` with no
head pose, as a video file would give it); for the hand-held scene ``image``; for each blue scene its
own model (``fixed``, or ``head`` with the head's pose while it pans). Prints found / median error /
false-glove rate / person box / frames with a view turn, writes bench/results/camera_scenes.json.

Run ``python bench/bench_camera_scenes.py [SCENE ...]``.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(REPO), str(REPO / "tests" / "sensing")]

from bench.report import write_json  # noqa: E402
from camera_runs import run, score  # noqa: E402
from sim.scenes import SCENES, render_named  # noqa: E402

MODELS = ("fixed", "image", "head")
#: The fixed-camera scenes of the issue (a person walks in, across, two people, a light drop, a blue ball, leaves).
FIXED_CAMERA = ("fixed_walk_in", "fixed_walk_across", "fixed_two_people", "fixed_light_drop", "fixed_blue_ball",
                "fixed_leave")


def runs_for(name: str) -> list[str]:
    """The camera motion models a scene is run under: all on a fixed camera's, else its own."""
    return list(MODELS) if name in FIXED_CAMERA else [SCENES[name].model]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenes", nargs="*", help="scene names (default: all)")
    parser.add_argument("--quick", action="store_true", help="accepted for run-bench (the scenes are short)")
    args = parser.parse_args(argv)
    names = args.scenes or list(SCENES)
    unknown = [n for n in names if n not in SCENES]
    if unknown:
        parser.error(f"unknown scene(s) {', '.join(unknown)}; scenes are: {', '.join(SCENES)}")
    out: dict[str, dict[str, dict]] = {}
    print(f"{'scene':>22} {'model':>6} | {'found|vis':>9} {'median px':>9} {'false':>6} {'box ok':>6} {'turned':>6}")
    for name in names:
        frames = render_named(name)
        for model in runs_for(name):
            head_poses = model == "head" and SCENES[name].model == "head"
            s = score(run(frames, head_poses=head_poses, camera_motion=model), SCENES[name].settled_from)
            out.setdefault(name, {})[model] = s
            print(f"{name:>22} {model:>6} | {s['found_rate']:9.3f} {s['median_px']:9.2f} {s['false_glove_rate']:6.3f} "
                  f"{s['person_iou_ok']:6.2f} {s['view_turn_frames']:6d}", flush=True)
    write_json(REPO / "bench" / "results" / "camera_scenes.json", out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
