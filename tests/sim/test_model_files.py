"""The MJCF is generated from the configs: kinematics equal the PoE model, masses and servo limits follow
the configs, and the committed Menagerie-style files are what the generator writes."""

import math

import mujoco
import numpy as np
import pytest

from rx200_learn.kinematics import default_model, forward
from rx200_learn.sim.layout import Layout
from rx200_learn.sim.mjcf import ASSETS, asset_files
from rx200_learn.sim.params import default_sim_params

M = default_model()


def test_tool_site_equals_poe_forward_kinematics(world):
    m, d = world.model, world.data
    rng = np.random.default_rng(0)
    for q in rng.uniform(M.joint_lower, M.joint_upper, (300, 5)):
        d.qpos[world._arm_qadr] = q
        mujoco.mj_kinematics(m, d)
        T_sim, T = world.tool_pose(), forward(q)
        assert np.linalg.norm(T_sim[:3, 3] - T[:3, 3]) < 0.1  # mm
        cos = np.clip((np.trace(T_sim[:3, :3].T @ T[:3, :3]) - 1) / 2, -1, 1)
        assert math.degrees(math.acos(cos)) < 0.01


def test_joint_names_limits_and_servo_parameters(world):
    m = world.model
    p = default_sim_params()
    for i, name in enumerate(M.joint_names):
        j = m.joint(name)
        np.testing.assert_allclose(j.range, [M.joint_lower[i], M.joint_upper[i]])
        a = m.actuator(name)
        np.testing.assert_allclose(a.forcerange, [-p.servos.torque[i], p.servos.torque[i]])
        assert a.gainprm[0] == pytest.approx(p.servos.kp[i])


def test_link_masses_follow_the_config(world):
    m = world.model
    masses = default_sim_params().masses
    by_body = {
        "base_link": masses["base"], "shoulder_link": masses["shoulder"], "upper_arm_link": masses["upper_arm"],
        "forearm_link": masses["forearm"], "wrist_link": masses["wrist"],
        "gripper_link": masses["gripper"] + masses["gripper_bar"],
        "left_finger_link": masses["finger"], "right_finger_link": masses["finger"],
    }
    for body, mass in by_body.items():
        assert m.body(body).mass[0] == pytest.approx(mass, rel=1e-6)
    assert 1.7 < sum(by_body.values()) < 1.9  # ~1.8 kg in all


def test_committed_asset_files_are_up_to_date():
    """Regenerate with `python -m rx200_learn.sim.write_assets` after changing a config."""
    for name, data in asset_files().items():
        committed = (ASSETS / name).read_bytes()
        if name.endswith(".png"):
            import cv2
            a = cv2.imdecode(np.frombuffer(committed, np.uint8), cv2.IMREAD_COLOR)
            b = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
            assert np.array_equal(a, b), name
        else:
            assert committed == data, f"{name} is stale: run python -m rx200_learn.sim.write_assets"


def test_committed_scene_file_loads_in_mujoco():
    m = mujoco.MjModel.from_xml_path(str(ASSETS / "scene.xml"))
    assert m.camera("overhead").id >= 0
    assert m.site("tool").id >= 0


def test_arm_does_not_collide_with_itself_in_the_sleep_pose(world):
    world.reset(Layout())
    world.step(0.5)
    m, d = world.model, world.data
    arm_bodies = {m.body(n).id for n in ("base_link", "shoulder_link", "upper_arm_link", "forearm_link",
                                         "wrist_link", "gripper_link", "left_finger_link", "right_finger_link")}
    for c in d.contact[: d.ncon]:
        pair = {m.geom_bodyid[c.geom1], m.geom_bodyid[c.geom2]}
        assert not pair <= arm_bodies
