"""``hubot-sensing``: camera frames -> human search and blue-glove tracking (SSGA-1) -> Zenoh.

Publishes hubot/sensing/human and hubot/sensing/hand per frame, answers hubot/sensing/state,
and announces itself with the liveliness token hubot/alive/sensing.
"""
from __future__ import annotations

import os

#: The pipeline is one core's work: numpy's BLAS runs on one thread (set before numpy loads; a user's own
#: setting is kept). With a thread per core its workers spun in sched_yield beside the other processes.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import contextlib  # noqa: E402
import logging  # noqa: E402
import sys  # noqa: E402
import threading  # noqa: E402
import time  # noqa: E402

import cv2  # noqa: E402

from common.cli.flags import add_common_flags  # noqa: E402
from common.cli.process import beat, load_or_die, run_process  # noqa: E402
from common.config import Config  # noqa: E402
from common.keys import KeySpace  # noqa: E402
from common.messages import HeadPose, SensingState  # noqa: E402
from common.zenoh_session import Inbox, open_session  # noqa: E402
from sensing_cpu import debug_overlay  # noqa: E402
from sensing_cpu.head_prior import HeadPrior, pose_wait_s  # noqa: E402
from sensing_cpu.pipeline import SensingPipeline  # noqa: E402
from sensing_cpu.sources import SourceContext, open_source  # noqa: E402
from sensing_cpu.stats import StageTimer  # noqa: E402

log = logging.getLogger("hubot.sensing")
READ_TIMEOUT_S = 0.2


class Sensing:
    """The sensing process: one camera source, the pipeline, the publishers and the state queryable."""

    def __init__(self, cfg: Config, stop: threading.Event, stack: contextlib.ExitStack) -> None:
        self.cfg, self.stop = cfg, stop
        self.keys = KeySpace(cfg.zenoh.prefix)
        self.inbox = Inbox()
        self.session = open_session(cfg.zenoh)
        stack.callback(self.session.close)
        ctx = SourceContext(cfg.sensing, self.session, self.keys.sim_camera, self.inbox)
        self.source = stack.enter_context(open_source(cfg.sensing.camera, ctx))
        cv2.setNumThreads(1)  # OpenCV's stages on this thread, as the pipeline is measured (docs/sensing.md)
        self.pipeline = SensingPipeline(cfg.sensing, cfg.ssga1, cfg.camera.hfov_deg)
        self.timer = StageTimer()
        self.human_pub = self.session.declare_publisher(self.keys.sensing_human)
        self.hand_pub = self.session.declare_publisher(self.keys.sensing_hand)
        self.debug_pub = self.session.declare_publisher(self.keys.sensing_debug) if cfg.sensing.debug_overlay else None
        self.queryable = self.session.declare_queryable(self.keys.sensing_state, self._on_state_query)
        self.token = self.session.liveliness().declare_token(self.keys.alive("sensing"))
        self.camera_ok = True
        self.head = HeadPrior(cfg.sensing.head_pose_lag_s)
        # While the head turns, a frame waits up to two pose periods for the pose after its moment.
        self._pose_wait_s = pose_wait_s(cfg.motion.head_pose_rate_hz)
        # The head's servo pose moves the view only under the ``head`` camera motion model.
        if self.pipeline.human.motion == "head":
            self.inbox.subscribe(self.session, self.keys.motion_head, HeadPose.decode, self.head.add)

    def state(self) -> SensingState:
        frames, fps, stage_ms = self.timer.snapshot()
        ok = self.source.delivering()
        human = self.pipeline.human
        return SensingState(camera=self.cfg.sensing.camera, camera_ok=ok, frames=frames, fps=fps,
                            drops=self.source.drops, stage_ms=stage_ms, rejected_messages=self.inbox.total_rejected,
                            detail={"source": self.source.describe(), "camera_motion": human.motion,
                                    "background_relearns": human.relearns,
                                    "background_recentres": human.recentres, "unsure_frames": human.unsure_frames,
                                    "head_poses": self.head.received},
                            stamp=time.time())

    def _on_state_query(self, query) -> None:
        query.reply(self.keys.sensing_state, self.state().encode())

    def run(self) -> None:
        log.info("sensing from camera %r, camera motion %r", self.cfg.sensing.camera, self.pipeline.human.motion)
        while not self.stop.is_set():
            beat()  # the service manager's watchdog: fed while this loop runs
            frame = self.source.read(READ_TIMEOUT_S)
            if frame is None:
                if self.source.ended:
                    log.info("camera source ended")
                    return
                self._watch_camera()
                continue
            # Where the head looked when the frame came in (it may have waited here while the last one ran).
            result = self.pipeline.process(frame, self.head.for_frame(self.source.arrived_s, self._pose_wait_s))
            self.human_pub.put(result.human.encode())
            self.hand_pub.put(result.hand.encode())
            if self.debug_pub is not None:
                self.debug_pub.put(debug_overlay.draw(frame, result).encode())
            self.timer.frame_done(result.stage_ms)
            self._watch_camera()

    def _watch_camera(self) -> None:
        """Log once when the camera stops delivering and once when it is back."""
        ok = self.source.delivering()
        if ok != self.camera_ok:
            (log.info if ok else log.warning)("camera %s", "delivering again" if ok else "stopped delivering")
            self.camera_ok = ok


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="hubot-sensing", description=__doc__)
    add_common_flags(parser)  # the CAN flags are accepted (and unused) so every process takes the same flags
    parser.add_argument("--camera", metavar="SOURCE", help="sim | file:PATH | mcap:PATH | device:N (sensing.camera)")
    parser.add_argument("--fast", action="store_true", help="play a file as fast as possible (sensing.realtime=false)")
    parser.add_argument("--debug-overlay", action="store_true", help="publish overlay frames on hubot/sensing/debug")
    args = parser.parse_args(argv)
    extra = []
    if args.camera is not None:
        extra.append(f'sensing.camera="{args.camera}"')
    if args.fast:
        extra.append("sensing.realtime=false")
    if args.debug_overlay:
        extra.append("sensing.debug_overlay=true")
    cfg = load_or_die(args, extra)
    return run_process("sensing", cfg, Sensing, banner=f"camera {cfg.sensing.camera}")


if __name__ == "__main__":
    sys.exit(main())
