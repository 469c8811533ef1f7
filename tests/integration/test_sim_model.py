"""The Spot model has Spot's joint names, limits, masses and kinematics; the gait's leg IK inverts the URDF."""

import numpy as np
import pybullet as p
import pytest

from spot_vapor.core.types import JOINT_NAMES, LEGS
from spot_vapor.sim import spot_model


@pytest.fixture(scope="module")
def robot():
    client = p.connect(p.DIRECT)
    uid = p.loadURDF(str(spot_model.urdf_path()), physicsClientId=client)
    yield client, uid
    p.disconnect(client)


def test_the_shipped_urdf_is_the_generated_one():
    assert spot_model.urdf_path().read_text() == spot_model.urdf_text()


def test_joints_are_named_and_limited_as_the_sdk_reports_them(robot):
    client, uid = robot
    assert p.getNumJoints(uid, physicsClientId=client) == 12
    for j, name in enumerate(JOINT_NAMES):
        info = p.getJointInfo(uid, j, physicsClientId=client)
        assert info[1].decode() == name
        kind = name.split(".")[1]
        lo, hi = spot_model.JOINT_LIMITS[kind]
        assert (info[8], info[9], info[10]) == pytest.approx((lo, hi, spot_model.JOINT_EFFORT[kind]))
    total = sum(p.getDynamicsInfo(uid, link, physicsClientId=client)[0] for link in range(-1, 12))
    assert total == pytest.approx(32.5)


def test_leg_fk_matches_the_urdf_and_ik_inverts_it(robot):
    client, uid = robot
    rng = np.random.default_rng(0)
    for i, leg in enumerate(LEGS):
        for _ in range(20):
            q = np.array([rng.uniform(-0.5, 0.5), rng.uniform(-0.3, 1.5), rng.uniform(-2.4, -0.5)])
            for k in range(3):
                p.resetJointState(uid, 3 * i + k, q[k], physicsClientId=client)
            knee_link = p.getLinkState(uid, 3 * i + 2, computeForwardKinematics=1, physicsClientId=client)
            # the foot centre is 0.3365 m down the lower leg from the knee joint
            foot_world, _ = p.multiplyTransforms(knee_link[4], knee_link[5], [0, 0, -spot_model.LOWER_LEG],
                                                 [0, 0, 0, 1])
            expected = spot_model.hip_x_position(leg) + spot_model.leg_fk(leg, q)
            assert np.allclose(foot_world, expected, atol=1e-6)
            assert np.allclose(spot_model.leg_ik(leg, spot_model.leg_fk(leg, q)), q, atol=1e-6)
