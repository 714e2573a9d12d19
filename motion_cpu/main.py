"""``hubot-motion``: the motion CPU. Listens on the Zenoh entry endpoint, drives the servos over CAN.

This file only wires the parts: the operator's keys (e-stop first), perception in, the
behaviour coordinator and its behaviours, the arbiter and the servo driver, events and state.
"""
from __future__ import annotations

import argparse
import contextlib
import logging
import sys
import threading
import time
from pathlib import Path

import zenoh

from common.camera import CameraModel
from common.cli.flags import add_common_flags
from common.cli.process import beat, load_or_die, run_process
from common.config import Config
from common.can.bus import open_bus
from common.joints import JOINTS
from common.keys import KeySpace
from common.messages import HandSample, HumanObservation, MotionState
from common.modes import MODE_WORDS, BehaviourName, Mode
from common.zenoh_session import Inbox, open_session
from motion_cpu.actuation.arbiter import Arbiter, Channel
from motion_cpu.actuation.player import Player
from motion_cpu.actuation.safety import Safety
from motion_cpu.actuation.servo_driver import ServoDriver
from motion_cpu.behaviour.base import BehaviourContext
from motion_cpu.behaviour.coordinator import Coordinator
from motion_cpu.behaviour.gestures import GestureWorker
from motion_cpu.behaviour.imitation import ImitationBehaviour
from motion_cpu.behaviour.interaction import InteractionBehaviour
from motion_cpu.behaviour.reproduction import ReproductionPolicy
from motion_cpu.behaviour.search import SearchBehaviour
from motion_cpu.learning.segmentation import GestureSegmenter
from motion_cpu.diagnostics import DIAGNOSTICS
from motion_cpu.events import EventSink
from motion_cpu.head_pose import BaseYaw, HeadPosePublisher
from motion_cpu.learning.knowledge_base import KnowledgeBase
from motion_cpu.learning.learner import ImitationLearner
from motion_cpu.operator_keys import OperatorKeys
from motion_cpu.planning.clip import Clip

log = logging.getLogger("hubot.motion")

#: The command thread and the e-stop callback must get the interpreter quickly while a flood of
#: Zenoh callbacks holds it: a waiting thread forces a switch after this long (Python's default 5 ms;
#: 1 ms left the put -> callback p99 at 4-8 ms under a flood, 0.2 ms brings it to 3-4 ms).
SWITCH_INTERVAL_S = 0.0002
#: The command thread counts as stuck (the watchdog goes unfed) after this long without a cycle.
WATCHDOG_STALL_S = 0.5


class Motion:
    """The motion process: operator keys, perception, coordinator and behaviours, servo driver, state."""

    def __init__(self, cfg: Config, stop: threading.Event, stack: contextlib.ExitStack) -> None:
        sys.setswitchinterval(SWITCH_INTERVAL_S)
        self.cfg, self.stop = cfg, stop
        self.keys = KeySpace(cfg.zenoh.prefix)
        self.inbox = Inbox()
        self.peers: set[str] = set()
        self._peers_lock = threading.Lock()
        # The sensing streams are rate-limited at the door: a flood on them is dropped by Zenoh, not parsed here.
        stream_hz = cfg.zenoh.sensing_ingress_max_hz
        self.session = open_session(cfg.zenoh, role="listen",
                                    ingress_max_hz={self.keys.sensing_hand: stream_hz, self.keys.sensing_human: stream_hz})
        stack.callback(self.session.close)
        self.events = EventSink(self.session, self.keys.motion_events)
        stack.callback(self.events.close)
        self.emit = self.events.emit
        self.state_pub = self.session.declare_publisher(self.keys.motion_state)
        self.bus = open_bus(cfg.can)
        stack.callback(self.bus.shutdown)
        # Holds the data directory's lock for the process's life (`hubot kb reset`/`import` refuse meanwhile);
        # a failed write (read-only or full disk) is one line, an event and a lost trial in the state.
        self.kb = KnowledgeBase(Path(cfg.motion.data_dir).expanduser(), cfg.som.knowledge_file, lock=True,
                                on_write_failed=lambda line: self.emit("knowledge_write_failed", error=line,
                                                                       lost_trials=self.kb.lost_trials))
        stack.callback(self.kb.close)
        self.arbiter = Arbiter()
        # The one owner of the e-stop latch, the safe hold and the resume timer (the driver and the
        # coordinator both obey it).
        self.safety = Safety(resume_after_s=cfg.behaviour.resume_after_s,
                             safe_hold_quiet_s=cfg.behaviour.safe_hold_quiet_s, emit=self.emit)
        stack.callback(self.safety.close)
        self.driver = ServoDriver(self.bus, cfg.can, self.arbiter, emit=self.emit, safety=self.safety,
                                  cia402=cfg.cia402).start()
        stack.callback(self.driver.close)
        if cfg.motion.head_pose_rate_hz > 0:
            head = HeadPosePublisher(self.session, self.keys.motion_head, self.driver.head_pose,
                                     self.driver.wheel_velocities,
                                     BaseYaw(cfg.search.wheel_radius_m, cfg.search.wheel_track_m),
                                     cfg.motion.head_pose_rate_hz)
            stack.callback(head.close)
        self.ctx = BehaviourContext(self.arbiter, self.driver.measured, self.emit, time.monotonic)
        self.coordinator = self._behaviours(cfg)
        stack.callback(self.coordinator.close)
        stack.callback(self.worker.close)
        self.operator = OperatorKeys(self.session, self.keys.motion_estop, self.keys.motion_mode,
                                     estop_now=self.safety.engage, on_estop=self._on_estop,
                                     on_mode=self._on_mode, emit=self.emit)
        stack.callback(self.operator.close)
        self.inbox.subscribe(self.session, self.keys.sensing_hand, HandSample.decode, self.coordinator.on_hand)
        self.inbox.subscribe(self.session, self.keys.sensing_human, HumanObservation.decode, self.coordinator.on_human)
        self.session.liveliness().declare_subscriber(self.keys.alive_all, self._on_liveliness, history=True)
        self.session.declare_queryable(self.keys.motion_state, self._on_state_query)
        self._start_behaviours()
        self.token = self.session.liveliness().declare_token(self.keys.alive("motion"))
        self.emit("started", mode=self.coordinator.mode.value, diagnostic=cfg.motion.diagnostic,
                  session=getattr(self.driver, "session", None))

    def _behaviours(self, cfg: Config) -> Coordinator:
        """The three behaviours over one arbiter, one player, one head servo and one gesture worker."""
        seg = cfg.segmentation
        learner = ImitationLearner(cfg, self.kb, (seg.image_width_px, seg.image_height_px))
        self.player = Player(self.arbiter, self.driver.measured, self.driver.time_to_reach)
        self.worker = GestureWorker(learner, GestureSegmenter(seg), self.player, self.emit)
        search = SearchBehaviour(cfg.search, self.ctx, CameraModel(cfg.camera.hfov_deg, *learner.image_size))
        head = search.servo  # one head servo: the person stays tracked across behaviour changes
        policy = ReproductionPolicy(cfg.behaviour.answer_policy, cfg.behaviour.phase_offset_fraction,
                                    cfg.behaviour.seed, lambda node: self._other_motions(learner, node))
        behaviours = {
            BehaviourName.SEARCH: search,
            BehaviourName.INTERACTION: InteractionBehaviour(self.ctx, self.worker, head, policy, cfg.behaviour),
            BehaviourName.IMITATION: ImitationBehaviour(self.ctx, self.worker, head, cfg.motion.imitation_arm,
                                                        cfg.behaviour),
        }
        return Coordinator(self.ctx, behaviours, cfg.motion.mode, cfg.behaviour, self.safety)

    def _start_behaviours(self) -> None:
        """Coordinate behaviours, or play the diagnostic motion instead (it owns the head and arms)."""
        if self.cfg.motion.diagnostic == "none":
            self.coordinator.start()
            return
        source = DIAGNOSTICS[self.cfg.motion.diagnostic](time.monotonic())
        for channel in (Channel.HEAD, Channel.RIGHT_ARM, Channel.LEFT_ARM):
            self.arbiter.claim("diagnostic", channel, source)

    def _other_motions(self, learner: ImitationLearner, node: int) -> list[Clip]:
        """Every other node's learned motion, for combination answers."""
        out = []
        for other in map(int, learner.som.used().nonzero()[0]):
            motion = self.kb.node(other) if other != node else None
            if motion is not None:
                out.append(Clip.of(motion.arm, motion.trajectory_rad, getattr(motion, "times_s", None),
                                   self.cfg.sim.gesture_duration_s))
        return out

    # -- operator keys (their own thread; an engage has already reached the bus) -----------------
    def _on_mode(self, word: str) -> None:
        previous, behaviour = self.coordinator.request_mode(Mode(word))
        self.emit("mode_changed", previous=previous.value, mode=word, behaviour=behaviour.value)
        self.publish_state()

    def _on_estop(self, word: str) -> None:
        """The rest of an operator's e-stop word (an engage reached the bus in the Zenoh callback)."""
        if word == "release":
            done, why = self.safety.release()
            if not done:
                log.warning("e-stop release refused: %s", why)
                self.emit("estop_release_refused", reason=why)
                self.publish_state()
                return
        self.emit("estop", state=word)
        self.publish_state()

    def _on_liveliness(self, sample: zenoh.Sample) -> None:
        process = self.keys.process_of(str(sample.key_expr))
        up = sample.kind == zenoh.SampleKind.PUT
        if not up:
            # Fall back before the peer leaves the state, so no reader sees one without the other.
            self.coordinator.peer(process, False)
        with self._peers_lock:
            (self.peers.add if up else self.peers.discard)(process)
        self.emit("peer_up" if up else "peer_lost", process=process)
        if up:
            self.coordinator.peer(process, True)

    # -- state -------------------------------------------------------------------------------------
    def state(self) -> MotionState:
        joints = self.driver.joints_report(time.monotonic())
        with self._peers_lock:
            peers = sorted(self.peers)
        summary = self.coordinator.summary()
        behaviours = summary.pop("behaviours")
        return MotionState(mode=summary["mode"], behaviour=summary["behaviour"], estop=self.driver.estop,
                           diagnostic=self.cfg.motion.diagnostic, joints=joints,
                           servos_alive=sum(1 for j in joints.values() if j["alive"]), servos_total=len(JOINTS),
                           peers=peers, rejected_messages=self.inbox.total_rejected + self.operator.total_rejected,
                           rejected_frames=self.driver.rejected_frames,
                           learning=behaviours[BehaviourName.IMITATION.value] | {
                               "answered": behaviours[BehaviourName.INTERACTION.value].get("answered", 0),
                               "lost_trials": self.kb.lost_trials},
                           coordination=summary | {"search": behaviours[BehaviourName.SEARCH.value],
                                                   "interaction": behaviours[BehaviourName.INTERACTION.value]},
                           wheels=self.driver.wheels_report(time.monotonic()), bus=self.driver.bus_report(),
                           stamp=time.time())

    def _on_state_query(self, query: zenoh.Query) -> None:
        query.reply(self.keys.motion_state, self.state().encode())

    def publish_state(self) -> None:
        self.state_pub.put(self.state().encode())

    def _healthy(self, now_s: float) -> bool:
        """The command thread is alive and cycling (the process's watchdog is fed only then)."""
        last = self.driver.last_cycle_s
        return self.driver.running and last is not None and now_s - last < WATCHDOG_STALL_S

    def run(self) -> None:
        now = time.monotonic()
        next_state = now
        while not self.stop.wait(0.05):
            now = time.monotonic()
            beat(healthy=self._healthy(now))
            if now >= next_state:
                next_state = max(next_state + self.cfg.motion.state_period_s, now)
                self.publish_state()
        self.emit("stopping")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="hubot-motion", description=__doc__.splitlines()[0])
    add_common_flags(parser)
    parser.add_argument("--mode", choices=MODE_WORDS, help="start-up mode (motion.mode)")
    parser.add_argument("--diagnostic", choices=sorted(DIAGNOSTICS), help="run a diagnostic motion (motion.diagnostic)")
    args = parser.parse_args(argv)
    cfg = load_or_die(args, [f'motion.{k}="{getattr(args, k)}"' for k in ("mode", "diagnostic") if getattr(args, k)])
    return run_process("motion", cfg, Motion, banner=f"listening on {cfg.zenoh.entry}")


if __name__ == "__main__":
    sys.exit(main())
