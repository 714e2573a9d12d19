"""``hubot-sim``: the PyBullet Hubot stepped in real time, its servos on the CAN bus, truth on Zenoh."""
from __future__ import annotations

import argparse
import contextlib
import logging
import sys
import threading
import time

import pybullet as p

from common.cli.flags import add_common_flags
from common.cli.process import beat, load_or_die, run_process
from common.config import Config
from common.can.bus import open_bus
from common.can.protocol import WHEEL_FRAME_IDS
from common.can.io import Every, FixedRateLoop, Receiver, Sender
from common.joints import JOINTS
from common.keys import KeySpace
from common.messages import CameraFrame, SimState, SimTruth
from common.zenoh_session import open_session
from sim.robot import SimRobot
from sim.servo_bank import ServoBank

log = logging.getLogger("hubot.sim")


class Sim:
    """The simulation loop: physics, servo bank, truth, camera."""

    def __init__(self, cfg: Config, stop: threading.Event, stack: contextlib.ExitStack) -> None:
        self.cfg, self.stop = cfg, stop
        self.keys = KeySpace(cfg.zenoh.prefix)
        self.client = p.connect(p.DIRECT)
        stack.callback(p.disconnect, self.client)
        p.setGravity(0, 0, -9.81, physicsClientId=self.client)
        p.setTimeStep(1.0 / cfg.sim.physics_rate_hz, physicsClientId=self.client)
        self.robot = SimRobot(self.client)
        self.world = None
        if cfg.sim.camera_enabled:
            from sim.world import World  # the room, the person and the head camera
            self.world = World(self.client, self.robot, cfg.sim, cfg.camera.hfov_deg)
        cia402 = cfg.can.protocol == "cia402"
        self.bank = ServoBank(cfg.can.watchdog_timeout_ms / 1000.0, wheels_only=cia402)
        self.bus = open_bus(cfg.can)
        stack.callback(self.bus.shutdown)
        #: The joints as CiA 402 drives (``can.protocol = cia402``); the wheels stay in ``bank``.
        self.drives = None
        if cia402:
            from sim.cia402_drive import Cia402DriveBank
            self.drives = Cia402DriveBank(self.bus, cfg.cia402.counts_per_rad, now_s=time.monotonic())
            stack.callback(self.drives.close)
        self.session = open_session(cfg.zenoh)
        stack.callback(self.session.close)
        self.token = self.session.liveliness().declare_token(self.keys.alive("sim"))
        self.truth_pub = self.session.declare_publisher(self.keys.sim_truth)
        self.camera_pub = self.session.declare_publisher(self.keys.sim_camera)
        self.queryable = self.session.declare_queryable(self.keys.sim_state, self._on_state_query)
        self.tx = Sender(self.bus, "sim-tx")
        self.rx = Receiver(self.bus, self._handle, "sim-rx")
        stack.callback(self.rx.stop)
        self.sim_time_s = 0.0
        self.camera_frames = 0
        self.rtf = 1.0
        self.last_truth: dict = {}

    def _handle(self, msg, now_s: float) -> None:
        """A frame to the CiA 402 drives or to the Hubot servos, by its ID (docs/can.md, "ID plan")."""
        if self.drives is not None and msg.arbitration_id not in WHEEL_FRAME_IDS:
            self.drives.handle(msg, now_s)
        else:
            self.bank.handle(msg, now_s)

    def _on_state_query(self, query) -> None:
        c = self.bank.counters
        servos, can_report, rejected = self.bank.summary(), self.bank.bus_report(), c.rejected + c.refused
        if self.drives is not None:
            servos.update(self.drives.summary())
            can_report = dict(can_report, cia402=self.drives.bus_report())
            rejected += self.drives.counters.rejected
        state = SimState(sim_time_s=round(self.sim_time_s, 4), real_time_factor=round(self.rtf, 3),
                         estop=self.bank.estop, servos=servos, rejected_frames=rejected,
                         frames_received=c.frames, camera_frames=self.camera_frames,
                         scene=dict(self.world.describe() if self.world else {}, base=self.robot.base_pose(),
                                    can=can_report), stamp=time.time())
        query.reply(self.keys.sim_state, state.encode())

    def run(self) -> None:
        dt = 1.0 / self.cfg.sim.physics_rate_hz
        t0 = time.monotonic()
        state_every = Every(self.cfg.can.state_rate_hz, t0)
        hb_every = Every(self.cfg.can.heartbeat_rate_hz, t0)
        truth_every = Every(self.cfg.sim.truth_rate_hz, t0)
        # The camera is part of the simulated world: it runs on sim time, so a sim that falls
        # behind real time shows the world at its own pace instead of slowing it down on screen.
        camera_every = Every(self.cfg.sim.camera_rate_hz, 0.0)
        log.info("simulation running at %.0f Hz", self.cfg.sim.physics_rate_hz)
        # Far behind (a loaded machine): drop the debt rather than race.
        for now in FixedRateLoop(self.cfg.sim.physics_rate_hz, self.stop, max_lag_s=0.25):
            beat()  # the service manager's watchdog: fed while this loop runs
            pos, vel = self.robot.read()
            self.bank.tick(now, pos)
            if self.drives is not None:
                self.drives.tick(now, pos)
                target, vmax = self.drives.setpoints()
            else:
                target, vmax = self.bank.setpoints()
            self.robot.command(target, vmax)
            self.robot.command_wheels(self.bank.wheel_setpoints())
            if self.world is not None:
                self.world.step(self.sim_time_s)
            p.stepSimulation(physicsClientId=self.client)
            wheels = self.robot.read_wheels()
            self.robot.drive_base(dt, wheels)  # the base turns; the head camera rides on it
            self.sim_time_s += dt
            changed = self.bank.take_changed()
            if changed:
                self.tx.send_batch(self.bank.state_frames(pos, vel, only=changed, wheel_velocities=wheels))
            if state_every.due(now):
                self.tx.send_batch(self.bank.state_frames(pos, vel, wheel_velocities=wheels))
            if hb_every.due(now):
                self.tx.send_batch(self.bank.heartbeat_frames())
            if self.world is not None and camera_every.due(self.sim_time_s):
                self._publish_camera()
            if truth_every.due(now) and self.world is None:  # with a camera, truth goes out per frame
                self._publish_truth(pos)
            elapsed = time.monotonic() - t0
            self.rtf = self.sim_time_s / elapsed if elapsed > 0 else 1.0

    def _publish_camera(self) -> None:
        image, scene_truth = self.world.render()
        self.camera_frames += 1
        frame_no = self.camera_frames - 1
        self.last_truth = dict(scene_truth, frame=frame_no)
        self.camera_pub.put(CameraFrame(frame=frame_no, stamp=self.sim_time_s, image=image).encode())
        # Truth for exactly this frame, so sensing can be checked frame by frame.
        self._publish_truth(None)

    def _publish_truth(self, pos) -> None:
        if pos is None:
            pos, _ = self.robot.read()
        truth = SimTruth(stamp=time.time(), sim_time_s=round(self.sim_time_s, 4),
                         end_effectors=self.robot.end_effectors(),
                         joints={j.name: round(float(x), 5) for j, x in zip(JOINTS, pos)},
                         frame=self.last_truth.get("frame", -1), glove=self.last_truth.get("glove"),
                         person_bbox=self.last_truth.get("person_bbox"), gesture=self.last_truth.get("gesture"),
                         person=self.last_truth.get("person"))
        self.truth_pub.put(truth.encode())


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="hubot-sim", description=__doc__)
    add_common_flags(parser)
    parser.add_argument("--no-camera", action="store_true", help="do not render or publish camera frames")
    args = parser.parse_args(argv)
    cfg = load_or_die(args, ["sim.camera_enabled=false"] if args.no_camera else [])
    return run_process("sim", cfg, Sim)


if __name__ == "__main__":
    sys.exit(main())
