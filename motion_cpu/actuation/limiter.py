"""The online trajectory generator on the actuator path: every command within the joint table's limits.

Ruckig (the generator MoveIt 2 and Franka use) computes, each command period, the next
state of a time-optimal jerk-limited motion from the current position, velocity and
acceleration to the wanted target. So a stop, a mode change, a new clip or a release
never steps past a joint's velocity, acceleration or jerk limit: the command blends from
where the joint is. Position joints (head, arms, grippers) take a position target; the
wheels take a velocity target. Joints move independently (no time synchronisation), each
time-optimally. A position target that is one period away within the joint's speed,
acceleration and jerk limits is taken as it is, so a stream that fits the limits (a smoothed
clip) is followed exactly; every other target is approached to arrive at rest.
"""
from __future__ import annotations

import logging
import math
from typing import Mapping, Sequence

from ruckig import ControlInterface, InputParameter, OutputParameter, Result, Ruckig, Synchronization, Trajectory

from common.joints import Joint
from common.ratelimit import RateLimitedLog

log = logging.getLogger(__name__)

#: Rounding allowance on the position-limit check (rad).
LIMIT_SLACK_RAD = 1e-6


class JointLimiter:
    """Ruckig OTG over a set of joints; ``step(wanted)`` returns the command one period later."""

    def __init__(self, joints: Sequence[Joint], period_s: float) -> None:
        self.joints = tuple(joints)
        self.period_s = period_s
        self.names = [j.name for j in self.joints]
        self._velocity_joint = [j.group == "base" for j in self.joints]
        n = len(self.joints)
        self._otg = Ruckig(n, period_s)
        self._inp = InputParameter(n)
        self._out = OutputParameter(n)
        self._inp.max_velocity = [j.max_velocity_rad_s for j in self.joints]
        self._inp.max_acceleration = [j.max_acceleration_rad_s2 for j in self.joints]
        self._inp.max_jerk = [j.max_jerk_rad_s3 for j in self.joints]
        self._inp.per_dof_control_interface = [ControlInterface.Velocity if v else ControlInterface.Position
                                               for v in self._velocity_joint]
        self._inp.synchronization = Synchronization.No
        self._wanted = [0.0] * n
        self.errors = 0
        self.braked = 0
        #: Periods in which a joint stepped straight to its wanted value (a stream within the limits).
        self.passed = 0
        #: At rest on the wanted values (zero velocity, acceleration and step): a step that keeps the same
        #: wanted values is the same state again, so it is answered without the generator.
        self._resting = False
        # One-joint velocity-interface generator that plans stops (for the position-limit check).
        self._brake_otg = Ruckig(1, period_s)
        self._brake_inp = InputParameter(1)
        self._brake_out = OutputParameter(1)
        self._brake_inp.control_interface = ControlInterface.Velocity
        self._brake_inp.target_velocity = [0.0]
        self._brake_inp.target_acceleration = [0.0]
        self._rlog = RateLimitedLog(log, period_s=5.0)
        self.reset({})

    def reset(self, positions: Mapping[str, float]) -> None:
        """Start at rest at ``positions`` (a joint left out keeps its commanded position; wheels stop)."""
        pos = list(self._inp.current_position)
        for i, (name, is_wheel) in enumerate(zip(self.names, self._velocity_joint)):
            if is_wheel:
                pos[i] = 0.0
            elif positions.get(name) is not None and math.isfinite(positions[name]):
                pos[i] = self.joints[i].clamp(float(positions[name]))
        n = len(self.joints)
        self._inp.current_position = pos
        self._inp.current_velocity = [0.0] * n
        self._inp.current_acceleration = [0.0] * n
        self._step_velocity = [0.0] * n
        # Wanted: hold here (position joints) and stand still (wheels).
        self._wanted = [0.0 if w else p for p, w in zip(pos, self._velocity_joint)]
        self._resting = True

    @property
    def commanded(self) -> dict[str, float]:
        """The last command: positions (rad) for position joints, velocities (rad/s) for the wheels."""
        return {n: (v if w else p) for n, p, v, w in zip(self.names, self._inp.current_position,
                                                       self._inp.current_velocity, self._velocity_joint)}

    @property
    def velocities(self) -> dict[str, float]:
        return dict(zip(self.names, self._inp.current_velocity))

    def time_to_reach(self, goal: Mapping[str, float]) -> float:
        """Time (s) the generator needs from its current state to come to rest at ``goal`` (its position joints
        named there, clamped to their limits), at the joint table's limits: a joint still moving the other
        way first has to stop, which a distance alone does not tell."""
        longest = 0.0
        for i, joint in enumerate(self.joints):
            value = goal.get(joint.name)
            if self._velocity_joint[i] or value is None or not math.isfinite(value):
                continue
            inp = InputParameter(1)
            inp.current_position = [self._inp.current_position[i]]
            inp.current_velocity = [self._inp.current_velocity[i]]
            inp.current_acceleration = [self._inp.current_acceleration[i]]
            inp.target_position, inp.target_velocity, inp.target_acceleration = [joint.clamp(float(value))], [0.0], [0.0]
            inp.max_velocity = [joint.max_velocity_rad_s]
            inp.max_acceleration = [max(joint.max_acceleration_rad_s2, abs(inp.current_acceleration[0]))]
            inp.max_jerk = [joint.max_jerk_rad_s3]
            trajectory = Trajectory(1)
            if Ruckig(1).calculate(inp, trajectory) in (Result.Working, Result.Finished):
                longest = max(longest, trajectory.duration)
        return longest

    def _target(self, wanted: Mapping[str, float]) -> None:
        """Take the finite wanted values (clamped to the limits); others keep their last value."""
        for i, (joint, is_wheel) in enumerate(zip(self.joints, self._velocity_joint)):
            value = wanted.get(joint.name)
            if value is None or not isinstance(value, (int, float)) or not math.isfinite(value):
                continue
            if is_wheel:
                self._wanted[i] = max(-joint.max_velocity_rad_s, min(joint.max_velocity_rad_s, float(value)))
            else:
                self._wanted[i] = joint.clamp(float(value))

    def step(self, wanted: Mapping[str, float]) -> dict[str, float]:
        """Advance one period towards ``wanted``; returns :attr:`commanded`."""
        before = list(self._wanted)
        self._target(wanted)
        if self._resting and self._wanted == before:
            self.passed += 1  # what the direct step would count: the joint steps to where it is
            return self.commanded
        n = len(self.joints)
        target_pos, target_vel = [], []
        for i, (joint, is_wheel) in enumerate(zip(self.joints, self._velocity_joint)):
            if is_wheel:
                target_pos.append(0.0)
                target_vel.append(self._wanted[i])
                continue
            # A target the joint can step to within its limits is taken as it is (a smoothed clip
            # being played: followed exactly, every joint in step). Any other is approached to
            # arrive at rest: arriving with a stream's own velocity instead made the time-optimal
            # move back away for a run-up wherever that velocity jumped, and the arm drew strokes
            # that were not in the clip (docs/behaviour.md, "Following a clip").
            target_pos.append(self._wanted[i])
            target_vel.append(0.0)
        self._inp.target_position = target_pos
        self._inp.target_velocity = target_vel
        self._inp.target_acceleration = [0.0] * n
        previous = (list(self._inp.current_position), list(self._inp.current_velocity),
                    list(self._inp.current_acceleration))
        direct = self._direct_steps()
        if len(direct) < n:  # some joint needs the generator (every joint stepping directly needs none)
            result = self._otg.update(self._inp, self._out)
            if result not in (Result.Working, Result.Finished):
                # No valid motion from here (should not happen within limits): brake to a stop in place.
                self.errors += 1
                self._rlog.warning("otg", "trajectory generator: %s; braking in place", result)
                self._brake()
                direct = None
            else:
                self._out.pass_to_input(self._inp)
        if direct is not None:
            if direct:
                pos, vel, acc = (list(self._inp.current_position), list(self._inp.current_velocity),
                                 list(self._inp.current_acceleration))
                for i, (p, v, a) in direct.items():
                    pos[i], vel[i], acc[i] = p, v, a
                self._inp.current_position, self._inp.current_velocity, self._inp.current_acceleration = pos, vel, acc
                self.passed += 1
            self._keep_stoppable(previous)
        position = self._inp.current_position
        self._step_velocity = [(p1 - p0) / self.period_s for p0, p1 in zip(previous[0], position)]
        self._resting = (not any(self._step_velocity) and not any(self._inp.current_velocity)
                         and not any(self._inp.current_acceleration)
                         and all(x == 0.0 if w else p == x for p, x, w in zip(position, self._wanted, self._velocity_joint)))
        return self.commanded

    def _direct_steps(self) -> dict[int, tuple[float, float, float]]:
        """Position joints whose wanted value is one period away within the velocity, acceleration and jerk
        limits (finite differences, as a servo or a monitor sees the stream): their next state, by index."""
        out = {}
        dt = self.period_s
        for i, joint in enumerate(self.joints):
            if self._velocity_joint[i]:
                continue
            p, v, a = self._inp.current_position[i], self._inp.current_velocity[i], self._inp.current_acceleration[i]
            nv = (self._wanted[i] - p) / dt
            na = (nv - v) / dt
            seen = (nv - self._step_velocity[i]) / dt  # the acceleration a monitor of the stream would see
            if abs(nv) <= joint.max_velocity_rad_s and abs(na) <= joint.max_acceleration_rad_s2 \
                    and abs(seen) <= joint.max_acceleration_rad_s2 and abs(na - a) <= joint.max_jerk_rad_s3 * dt:
                out[i] = (self._wanted[i], nv, na)
        return out

    def _stop_extent(self, i: int, p: float, v: float, a: float, steps: int = 0) -> tuple[float, float, float, float]:
        """Braking joint ``i`` to rest from (p, v, a): the range it sweeps, and its state one period on."""
        inp = self._brake_inp
        inp.current_position, inp.current_velocity, inp.current_acceleration = [p], [v], [a]
        joint = self.joints[i]
        inp.max_velocity = [max(joint.max_velocity_rad_s, abs(v))]
        inp.max_acceleration = [max(joint.max_acceleration_rad_s2, abs(a))]
        inp.max_jerk = [joint.max_jerk_rad_s3]
        result = self._brake_otg.update(inp, self._brake_out)
        if result not in (Result.Working, Result.Finished):
            return p, p, p, 0.0
        ext = self._brake_out.trajectory.position_extrema[0]
        return ext.min, ext.max, self._brake_out.new_position[0], self._brake_out.new_velocity[0]

    def _keep_stoppable(self, previous: tuple[list[float], list[float], list[float]]) -> None:
        """A joint whose new state could no longer stop before its position limit brakes instead.

        Ruckig (community) plans without position limits, and a target that changes while a
        joint moves fast towards a limit could carry it past. Every state the limiter commands is
        one from which a jerk-limited stop stays within the limits; from the previous such state,
        braking keeps that true.
        """
        pos, vel, acc = (list(self._inp.current_position), list(self._inp.current_velocity),
                         list(self._inp.current_acceleration))
        changed = False
        for i, joint in enumerate(self.joints):
            if self._velocity_joint[i]:
                continue
            lo, hi, _, _ = self._stop_extent(i, pos[i], vel[i], acc[i])
            if lo >= joint.lower_rad - LIMIT_SLACK_RAD and hi <= joint.upper_rad + LIMIT_SLACK_RAD:
                continue
            p0, v0, a0 = previous[0][i], previous[1][i], previous[2][i]
            self._stop_extent(i, p0, v0, a0)
            out = self._brake_out
            pos[i], vel[i], acc[i] = out.new_position[0], out.new_velocity[0], out.new_acceleration[0]
            self.braked += 1
            changed = True
        if changed:
            self._inp.current_position, self._inp.current_velocity, self._inp.current_acceleration = pos, vel, acc

    def _brake(self) -> None:
        """Decelerate every joint within its limits for one period, aiming at zero velocity."""
        pos = list(self._inp.current_position)
        vel = list(self._inp.current_velocity)
        for i, joint in enumerate(self.joints):
            dv = joint.max_acceleration_rad_s2 * self.period_s
            v = vel[i]
            v = max(0.0, v - dv) if v > 0 else min(0.0, v + dv)
            if not self._velocity_joint[i]:
                pos[i] = joint.clamp(pos[i] + v * self.period_s)
            vel[i] = v
        self._inp.current_position = pos
        self._inp.current_velocity = vel
        self._inp.current_acceleration = [0.0] * len(self.joints)
