"""Forward kinematics from the URDF, checked against PyBullet's link poses."""
import numpy as np
import pybullet as p
import pytest

from common.joints import ARM_JOINTS, END_EFFECTOR_LINK, arm_limits
from motion_cpu.planning import kinematics
from motion_cpu.planning.kinematics import KinematicsError, forward


@pytest.fixture
def bullet():
    client = p.connect(p.DIRECT)
    try:
        robot = p.loadURDF(str(kinematics.URDF_PATH), basePosition=[0, 0, 0], useFixedBase=True,
                           physicsClientId=client)
        yield client, robot
    finally:
        p.disconnect(client)


@pytest.mark.parametrize("arm", ["right", "left"])
def test_fk_matches_pybullet_within_1mm(bullet, arm):
    client, robot = bullet
    info = [p.getJointInfo(robot, i, physicsClientId=client) for i in range(p.getNumJoints(robot, physicsClientId=client))]
    joint = {i[1].decode(): i[0] for i in info}
    link = {i[12].decode(): i[0] for i in info}
    lo, hi = arm_limits(arm)
    q = np.random.default_rng(7).uniform(lo, hi, size=(40, 4))
    ours = forward(arm, q)  # one batch
    for qi, pos in zip(q, ours):
        for name, angle in zip(ARM_JOINTS[arm], qi):
            p.resetJointState(robot, joint[name], float(angle), physicsClientId=client)
        ref = p.getLinkState(robot, link[END_EFFECTOR_LINK[arm]], computeForwardKinematics=True,
                             physicsClientId=client)[4]
        assert np.linalg.norm(pos - np.array(ref)) < 1e-3


def test_fk_shapes_and_known_poses():
    assert forward("right", np.zeros(4)).shape == (3,)
    assert forward("left", np.zeros((2, 5, 4))).shape == (2, 5, 3)
    shoulder = kinematics.chain("right").base_position_m
    down = forward("right", np.zeros(4))
    # Arm hanging: palm straight below the shoulder by upper arm + forearm.
    assert np.allclose(down, shoulder + [0.0, 0.0, -0.38], atol=1e-9)
    # Shoulder pitch +pi/2 points the straight arm forward (+x).
    assert np.allclose(forward("right", [np.pi / 2, 0, 0, 0]), shoulder + [0.38, 0.0, 0.0], atol=1e-9)
    # The arms are mirror images in y at equal joint angles (the URDF mirrors every axis).
    q = np.array([0.7, 0.4, -0.3, 1.1])
    r, l = forward("right", q), forward("left", q)
    assert np.allclose([r[0], -r[1], r[2]], l, atol=1e-9)


@pytest.mark.parametrize("arm", ["right", "left"])
def test_analytic_jacobian_matches_finite_differences(arm):
    lo, hi = arm_limits(arm)
    q = np.random.default_rng(3).uniform(lo, hi, size=(6, 10, 4))
    pos, jac = kinematics.jacobian(arm, q)
    assert np.allclose(pos, forward(arm, q), atol=1e-12)
    eps = 1e-6
    for k in range(4):
        dq = np.zeros(4)
        dq[k] = eps
        numeric = (forward(arm, q + dq) - forward(arm, q - dq)) / (2 * eps)
        assert np.allclose(jac[..., k], numeric, atol=1e-8)
    with pytest.raises(KinematicsError):
        kinematics.jacobian(arm, np.zeros(3))


def test_fk_rejects_bad_input():
    with pytest.raises(KinematicsError):
        forward("middle", np.zeros(4))
    with pytest.raises(KinematicsError):
        forward("right", np.zeros(3))
