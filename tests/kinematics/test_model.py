"""The robot config loads into an immutable model, and every malformed or inconsistent file says what is wrong."""

import dataclasses

import numpy as np
import pytest
import yaml

from rx200_learn.configio import config_path
from rx200_learn.errors import ConfigError
from rx200_learn.kinematics import default_model, load_robot_model

PAPER_M = np.array([[1, 0, 0, 0], [0, 1, 0, 424.15], [0, 0, 1, 303.91], [0, 0, 0, 1]], float)
PAPER_S = np.array([
    [0, 0, 1, 0, 0, 0],
    [-1, 0, 0, 0, -103.91, 0],
    [-1, 0, 0, 0, -303.91, 50],
    [-1, 0, 0, 0, -303.91, 250],
    [0, 1, 0, -303.91, 0, 0],
], float)


def test_default_model_holds_the_papers_numbers():
    m = default_model()
    np.testing.assert_allclose(m.home_matrix, PAPER_M)
    np.testing.assert_allclose(m.screw_axes, PAPER_S)
    assert m.joint_names == ("waist", "shoulder", "elbow", "wrist_angle", "wrist_rotate")
    np.testing.assert_allclose(m.sleep_pose, [0, -1.80, 1.55, 0.8, 0])
    assert m.gripper.jaw_gap == (12.0, 56.0)
    assert m.within_limits(m.sleep_pose)
    assert m.links.wrist_to_tool == pytest.approx(174.15)


def test_model_is_immutable():
    m = default_model()
    with pytest.raises(dataclasses.FrozenInstanceError):
        m.name = "other"  # type: ignore[misc]
    with pytest.raises(ValueError):
        m.home_matrix[0, 0] = 2.0
    with pytest.raises(ValueError):
        m.joint_lower[0] = 0.0


def test_gripper_command_maps_linearly_to_the_jaw_gap():
    g = default_model().gripper
    assert g.gap_from_command(0.0) == pytest.approx(12.0)
    assert g.gap_from_command(1.0) == pytest.approx(56.0)
    assert g.command_from_gap(g.gap_from_command(0.3)) == pytest.approx(0.3)
    assert g.finger_from_gap(25.0) == pytest.approx(21.5)  # the facts sheet: a 25 mm cube at q ~ 21.5


def _write(tmp_path, mutate):
    data = yaml.safe_load(config_path("robot/rx200.yaml").read_text())
    mutate(data)
    path = tmp_path / "robot.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def _set(keys, value):
    def mutate(d):
        for k in keys[:-1]:
            d = d[k]
        d[keys[-1]] = value
    return mutate


def _delete(keys):
    def mutate(d):
        for k in keys[:-1]:
            d = d[k]
        del d[keys[-1]]
    return mutate


@pytest.mark.parametrize(
    "mutate, key, expected",
    [
        (_delete(["home_matrix"]), "home_matrix", "missing"),
        (_set(["home_matrix"], [[1, 0, 0], [0, 1, 0]]), "home_matrix", "shape (4, 4)"),
        (_set(["home_matrix", 1, 3], 400.0), "home_matrix", "link_lengths"),
        (_set(["screw_axes", 2, 4], -300.0), "screw_axes[2]", "elbow"),
        (_set(["screw_axes", 0], "z axis"), "screw_axes", "numbers"),
        (_set(["link_lengths", "forearm"], -200.0), "link_lengths.forearm", "positive"),
        (_set(["link_lengths", "forearm"], "long"), "link_lengths.forearm", "finite number"),
        (_set(["joint_limits", "elbow"], [1.0, -1.0]), "joint_limits.elbow", "min < max"),
        (_set(["joint_limits", "waist"], [-4.0, 4.0]), "joint_limits.waist", "[-pi, pi]"),
        (_delete(["joint_limits", "elbow"]), "joint_limits", "missing ['elbow']"),
        (_set(["velocity_limits", "sholder"], 1.0), "velocity_limits", "unknown ['sholder']"),
        (_set(["velocity_limits", "waist"], 0.0), "velocity_limits.waist", "positive"),
        (_set(["sleep_pose"], [0, -3.0, 1.55, 0.8, 0]), "sleep_pose", "shoulder outside"),
        (_set(["gripper", "jaw_gap"], [10.0, 56.0]), "gripper.jaw_gap", "pad_inset"),
        (_set(["motion", "accel_fraction"], 0.8), "motion.accel_fraction", "(0, 0.5]"),
        (_set(["joint_names"], ["a", "b", "c", "d", "e"]), "joint_names", "exactly"),
        (_set(["extra_key"], 1), "top level", "unknown ['extra_key']"),
    ],
)
def test_bad_config_names_file_key_and_expectation(tmp_path, mutate, key, expected):
    path = _write(tmp_path, mutate)
    with pytest.raises(ConfigError) as err:
        load_robot_model(path)
    msg = str(err.value)
    assert str(path) in msg
    assert key in msg
    assert expected in msg


def test_unparseable_and_missing_files(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("home_matrix: [1, 2\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_robot_model(bad)
    lst = tmp_path / "list.yaml"
    lst.write_text("- 1\n- 2\n")
    with pytest.raises(ConfigError, match="mapping"):
        load_robot_model(lst)
    with pytest.raises(ConfigError, match="cannot read"):
        load_robot_model(tmp_path / "nope.yaml")


def test_round_trip_of_the_shipped_file_through_yaml(tmp_path):
    path = _write(tmp_path, lambda d: None)
    m = load_robot_model(path)
    np.testing.assert_array_equal(m.screw_axes, default_model().screw_axes)
