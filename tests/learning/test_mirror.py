"""The left arm mirrors the right through the body's sagittal plane, in the URDF and in joint space."""
import numpy as np
import pybullet as p
import pytest

from common.joints import ARM_JOINTS, END_EFFECTOR_LINK, arm_limits
from motion_cpu.planning import kinematics
from motion_cpu.planning.kinematics import KinematicsError, forward, mirror_to_other_arm

REFLECT = np.array([1.0, -1.0, 1.0])  # through the base frame's x-z plane


def test_fk_of_the_mirrored_configuration_is_the_reflected_hand_position():
    lo, hi = arm_limits("right")
    q = np.random.default_rng(11).uniform(lo, hi, size=(500, 4))
    left_q = mirror_to_other_arm(q)
    l_lo, l_hi = arm_limits("left")
    assert np.all(left_q >= l_lo) and np.all(left_q <= l_hi)  # a mirrored motion is within the left arm's limits
    assert np.allclose(forward("left", left_q), forward("right", q) * REFLECT, atol=1e-12)
    # And back: the map is its own inverse.
    assert np.allclose(mirror_to_other_arm(left_q), q)
    assert np.allclose(forward("right", mirror_to_other_arm(left_q)), forward("left", left_q) * REFLECT, atol=1e-12)


def test_the_mirror_holds_along_a_whole_trajectory_and_in_pybullet():
    # The same check on the simulator's own kinematics (the URDF as PyBullet reads it).
    lo, hi = arm_limits("right")
    traj = np.random.default_rng(12).uniform(lo, hi, size=(12, 4))
    client = p.connect(p.DIRECT)
    try:
        robot = p.loadURDF(str(kinematics.URDF_PATH), useFixedBase=True, physicsClientId=client)
        count = p.getNumJoints(robot, physicsClientId=client)
        info = [p.getJointInfo(robot, i, physicsClientId=client) for i in range(count)]
        joint = {i[1].decode(): i[0] for i in info}
        link = {i[12].decode(): i[0] for i in info}

        def hand(arm, q):
            for name, angle in zip(ARM_JOINTS[arm], q):
                p.resetJointState(robot, joint[name], float(angle), physicsClientId=client)
            return np.array(p.getLinkState(robot, link[END_EFFECTOR_LINK[arm]], computeForwardKinematics=True,
                                           physicsClientId=client)[4])

        for q in traj:
            assert np.allclose(hand("left", mirror_to_other_arm(q)), hand("right", q) * REFLECT, atol=1e-6)
    finally:
        p.disconnect(client)


def test_equal_joint_angles_give_mirror_image_poses():
    # The URDF's left arm is a true mirror (every axis reflected), so the joint-space mirror is the identity.
    lo, hi = arm_limits("right")
    q = np.random.default_rng(13).uniform(lo, hi, size=(200, 4))
    assert np.array_equal(mirror_to_other_arm(q), q)
    assert np.allclose(forward("left", q), forward("right", q) * REFLECT, atol=1e-12)


def test_mirror_rejects_bad_shapes():
    with pytest.raises(KinematicsError):
        mirror_to_other_arm(np.zeros(3))
    assert mirror_to_other_arm(np.zeros((2, 5, 4))).shape == (2, 5, 4)
