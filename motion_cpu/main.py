"""``hubot-motion``: the motion CPU. Listens on the Zenoh entry endpoint, drives the servos over CAN."""
from __future__ import annotations

import argparse
import contextlib
import logging
import sys
import threading
import time
from pathlib import Path

import zenoh

from common.cli.flags import add_common_flags
from common.cli.process import load_or_die, run_process
from common.config import Config
from common.can.bus import open_bus
from common.errors import MessageError
from common.joints import JOINTS
from common.keys import KeySpace
from common.modes import MODE_WORDS
from common.messages import Event, HandSample, MotionState, parse_estop, parse_mode
from common.zenoh_session import Inbox, open_session
from motion_cpu.behaviour.gestures import GestureBehaviour
from motion_cpu.diagnostics import DIAGNOSTICS
from motion_cpu.learning.learner import ImitationLearner
from motion_cpu.learning.knowledge_base import KnowledgeBase
from motion_cpu.behaviour.segmentation import GestureSegmenter
from motion_cpu.playback import Player
from motion_cpu.mode import ModeState
from motion_cpu.actuation.servo_driver import ServoDriver

log = logging.getLogger("hubot.motion")

#: Peers whose loss makes the behaviour layer fall back to human search.
NEEDED_PEERS = ("sensing",)


class Motion:
    """The motion process: mode and e-stop keys, state queryable, servo driver, gesture behaviours."""

    def __init__(self, cfg: Config, stop: threading.Event, stack: contextlib.ExitStack) -> None:
        self.cfg, self.stop = cfg, stop
        self.keys = KeySpace(cfg.zenoh.prefix)
        self.modes = ModeState(cfg.motion.mode)
        self.inbox = Inbox()
        self.peers: set[str] = set()
        self._peers_lock = threading.Lock()
        self.session = open_session(cfg.zenoh, role="listen")
        stack.callback(self.session.close)
        self.events = self.session.declare_publisher(self.keys.motion_events,
                                                     congestion_control=zenoh.CongestionControl.BLOCK)
        self.state_pub = self.session.declare_publisher(self.keys.motion_state)
        self.bus = open_bus(cfg.can)
        stack.callback(self.bus.shutdown)
        self.kb = KnowledgeBase(Path(cfg.motion.data_dir).expanduser(), cfg.som.knowledge_file)
        stack.callback(self.kb.close)
        self.player = Player(DIAGNOSTICS[cfg.motion.diagnostic](time.monotonic()))
        self.driver = ServoDriver(self.bus, cfg.can, self.player).start()
        stack.callback(self.driver.close)
        seg = cfg.segmentation
        learner = ImitationLearner(cfg, self.kb, (seg.image_width_px, seg.image_height_px))
        self.gestures = GestureBehaviour(learner, GestureSegmenter(seg), self.player, cfg.motion.imitation_arm,
                                         behaviour=lambda: None if self.driver.estop else self.modes.snapshot()[1],
                                         measured=self.driver.measured, emit=self.emit)
        stack.callback(self.gestures.close)
        self.inbox.subscribe(self.session, self.keys.sensing_hand, HandSample.decode, self.gestures.on_hand)
        self.inbox.subscribe(self.session, self.keys.motion_mode, parse_mode, self._on_mode, self._on_rejected)
        self.inbox.subscribe(self.session, self.keys.motion_estop, parse_estop, self._on_estop, self._on_rejected)
        self.session.liveliness().declare_subscriber(self.keys.alive_all, self._on_liveliness, history=True)
        self.session.declare_queryable(self.keys.motion_state, self._on_state_query)
        self.token = self.session.liveliness().declare_token(self.keys.alive("motion"))
        self.emit("started", mode=self.modes.mode, diagnostic=cfg.motion.diagnostic)

    def emit(self, kind: str, **detail: object) -> None:
        """Publish one event on hubot/motion/events (and log it)."""
        log.info("event %s %s", kind, detail)
        self.events.put(Event(type=kind, detail=dict(detail), stamp=time.time()).encode())

    # -- operator keys -----------------------------------------------------------------------------
    def _on_mode(self, mode: str) -> None:
        previous, behaviour = self.modes.set_mode(mode)
        self.emit("mode_changed", previous=previous, mode=mode, behaviour=behaviour)
        self.publish_state()

    def _on_estop(self, word: str) -> None:
        if word == "engage":
            self.player.stop()
            self.driver.engage_estop()
        else:
            self.driver.release_estop()
        self.emit("estop", state=word)
        self.publish_state()

    def _on_rejected(self, key: str, err: MessageError) -> None:
        self.emit("rejected", key=key, reason=str(err))

    def _on_liveliness(self, sample: zenoh.Sample) -> None:
        process = self.keys.process_of(str(sample.key_expr))
        if sample.kind == zenoh.SampleKind.PUT:
            with self._peers_lock:
                self.peers.add(process)
            self.emit("peer_up", process=process)
            return
        behaviour = None
        if process in NEEDED_PEERS:
            # Fall back before the peer leaves the state, so no reader sees one without the other.
            self.player.stop()  # stop the arms: what they were reproducing came from sensing
            behaviour = self.modes.fall_back()
        with self._peers_lock:
            self.peers.discard(process)
        self.emit("peer_lost", process=process)
        if behaviour is not None:
            self.emit("behaviour_changed", behaviour=behaviour, reason=f"{process} lost")

    # -- state -------------------------------------------------------------------------------------
    def state(self) -> MotionState:
        mode, behaviour = self.modes.snapshot()
        joints = self.driver.joints_report(time.monotonic())
        with self._peers_lock:
            peers = sorted(self.peers)
        return MotionState(mode=mode, behaviour=behaviour, estop=self.driver.estop,
                           diagnostic=self.cfg.motion.diagnostic, joints=joints,
                           servos_alive=sum(1 for j in joints.values() if j["alive"]), servos_total=len(JOINTS),
                           peers=peers, rejected_messages=self.inbox.total_rejected,
                           rejected_frames=self.driver.rejected_frames, learning=self.gestures.summary(),
                           stamp=time.time())

    def _on_state_query(self, query: zenoh.Query) -> None:
        query.reply(self.keys.motion_state, self.state().encode())

    def publish_state(self) -> None:
        self.state_pub.put(self.state().encode())

    def run(self) -> None:
        while not self.stop.wait(self.cfg.motion.state_period_s):
            self.publish_state()
        self.emit("stopping")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="hubot-motion", description=__doc__)
    add_common_flags(parser)
    parser.add_argument("--mode", choices=MODE_WORDS, help="start-up mode (motion.mode)")
    parser.add_argument("--diagnostic", choices=sorted(DIAGNOSTICS), help="run a diagnostic motion (motion.diagnostic)")
    args = parser.parse_args(argv)
    cfg = load_or_die(args, [f'motion.{k}="{getattr(args, k)}"' for k in ("mode", "diagnostic") if getattr(args, k)])
    return run_process("motion", cfg, Motion, banner=f"listening on {cfg.zenoh.entry}")


if __name__ == "__main__":
    sys.exit(main())
