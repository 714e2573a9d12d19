"""The URDF, the joint table and the DBC describe the same robot."""
from __future__ import annotations

import xml.etree.ElementTree as ET

import pybullet as p
import pytest

from common.can import protocol as proto
from common.joints import ARM_JOINTS, BY_NAME, END_EFFECTOR_LINK, JOINTS
from sim.robot import URDF_PATH


@pytest.fixture(scope="module")
def urdf_joints():
    root = ET.parse(URDF_PATH).getroot()
    return {j.get("name"): j for j in root.iter("joint")}


def test_every_servo_is_a_revolute_urdf_joint_with_the_same_limits(urdf_joints):
    for joint in JOINTS:
        el = urdf_joints.get(joint.name)
        assert el is not None, f"{joint.name} missing from the URDF"
        assert el.get("type") == "revolute"
        lim = el.find("limit")
        assert float(lim.get("lower")) == pytest.approx(joint.lower_rad)
        assert float(lim.get("upper")) == pytest.approx(joint.upper_rad)
        assert float(lim.get("velocity")) == pytest.approx(joint.max_velocity_rad_s)


def test_urdf_has_no_servo_the_table_lacks(urdf_joints):
    revolute = {n for n, el in urdf_joints.items() if el.get("type") == "revolute"}
    assert revolute == set(BY_NAME)


def test_robot_structure_matches_the_paper():
    c = p.connect(p.DIRECT)
    try:
        body = p.loadURDF(str(URDF_PATH), useFixedBase=True, physicsClientId=c)
        links = {p.getJointInfo(body, i, physicsClientId=c)[12].decode() for i in range(p.getNumJoints(body, physicsClientId=c))}
        kinds = {p.getJointInfo(body, i, physicsClientId=c)[1].decode(): p.getJointInfo(body, i, physicsClientId=c)[2]
                 for i in range(p.getNumJoints(body, physicsClientId=c))}
    finally:
        p.disconnect(c)
    assert {"camera_link", "r_hand", "l_hand", "r_wheel", "l_wheel"} <= links
    assert set(END_EFFECTOR_LINK.values()) <= links
    assert kinds["r_wheel_joint"] == p.JOINT_REVOLUTE and kinds["l_wheel_joint"] == p.JOINT_REVOLUTE  # continuous
    for arm in ARM_JOINTS.values():
        assert len(arm) == 4


def test_dbc_has_command_state_and_heartbeat_for_every_node():
    db = proto.database()
    ids = {m.frame_id: m.name for m in db.messages}
    assert ids[proto.ESTOP_ID] == "EStop"
    for j in JOINTS:
        assert ids[proto.COMMAND_BASE + j.node_id].startswith("JointCommand")
        assert ids[proto.STATE_BASE + j.node_id].startswith("JointState")
        assert ids[proto.HEARTBEAT_BASE + j.node_id].startswith("Heartbeat")
    assert all(m.length <= 8 and not m.is_extended_frame for m in db.messages)
    # The e-stop outranks every other frame on the bus (lowest ID wins arbitration).
    assert proto.ESTOP_ID == min(ids)


def canopen_predefined_ids() -> set[int]:
    """Every COB-ID of CANopen's pre-defined connection set (CiA 301) for nodes 1-127, and LSS."""
    ids = {0x000, 0x080, 0x100, 0x7E4, 0x7E5}  # NMT, SYNC, TIME, LSS
    for n in range(1, 128):
        ids |= {0x080 + n, 0x700 + n, 0x580 + n, 0x600 + n}  # EMCY, heartbeat, SDO
        ids |= {base + n for base in (0x180, 0x200, 0x280, 0x300, 0x380, 0x400, 0x480, 0x500)}  # TPDO/RPDO 1-4
    return ids


def test_no_hubot_frame_uses_a_canopen_id_so_both_protocols_share_a_wire():
    ours = {m.frame_id for m in proto.database().messages}
    assert len(ours) == 1 + 3 * len(proto.BUS_NODES)
    assert not ours & canopen_predefined_ids(), sorted(hex(i) for i in ours & canopen_predefined_ids())


def test_default_bus_load_is_under_40_percent():
    from common.config import load_config
    c = load_config(environ={}).can
    load = proto.bus_load_fraction(len(proto.BUS_NODES), c.command_rate_hz, c.state_rate_hz, c.heartbeat_rate_hz)
    assert load < 0.40, f"default CAN load {load:.0%} exceeds the 40% budget"
