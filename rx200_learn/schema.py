"""The names every layer shares (their one home): the camera, the LeRobot feature keys (LeRobot's own constants),
the joint and action names of the sim and the real arm, the datasets' robot type.

Observation and action vectors are ``waist.pos .. wrist_rotate.pos`` (rad) + ``gripper.pos`` (0 closed .. 1 open),
in the sim, in datasets and on the real follower alike.
"""

from __future__ import annotations

from lerobot.utils.constants import ACTION, OBS_ENV_STATE, OBS_IMAGES, OBS_STATE

from rx200_learn.kinematics.model import JOINT_NAMES

CAMERA = "overhead"  # the overhead RGB-D camera (the sim's MuJoCo camera, the real L515)
IMAGE_KEY = f"{OBS_IMAGES}.{CAMERA}"  # observation.images.overhead (video, HWC uint8)
DEPTH_KEY = f"{OBS_IMAGES}.{CAMERA}_depth"  # aligned depth (uint16 mm), optional
STATE_KEY = OBS_STATE  # observation.state: the 6 ACTION_NAMES, measured
ENV_STATE_KEY = OBS_ENV_STATE  # observation.environment_state: the object state (rx200_learn.envs.state_layout)
ACTION_KEY = ACTION
TRUTH_KEY = "truth.environment_state"  # the simulator's truth beside a perceived state: no policy input by default
JOINT_FEATURES = tuple(f"{j}.pos" for j in JOINT_NAMES)
ACTION_NAMES = (*JOINT_FEATURES, "gripper.pos")
ROBOT_TYPE = "rx200"  # the datasets' robot_type, sim and real alike
IMAGE_NAMES = ["height", "width", "channels"]


def dataset_features(height: int, width: int, env_state_names: list[str] | None = None,
                     truth_names: list[str] | None = None, depth: bool = False, video: bool = True) -> dict[str, dict]:
    """Feature spec for ``LeRobotDataset.create`` (the one builder: rx200-record, the LeRobot env config): the
    overhead image (video, or PNG frames without ``video``), state, action, the step's reward / done / success,
    environment_state named ``env_state_names`` and the simulator's truth under TRUTH_KEY named ``truth_names``
    (None: left out), the depth map with ``depth``."""
    names = list(ACTION_NAMES)
    feats: dict[str, dict] = {
        IMAGE_KEY: {"dtype": "video" if video else "image", "shape": (height, width, 3), "names": IMAGE_NAMES},
        STATE_KEY: {"dtype": "float32", "shape": (len(names),), "names": names},
        ACTION_KEY: {"dtype": "float32", "shape": (len(names),), "names": names},
        "next.reward": {"dtype": "float32", "shape": (1,), "names": None},
        "next.done": {"dtype": "bool", "shape": (1,), "names": None},
        "next.success": {"dtype": "bool", "shape": (1,), "names": None},
    }
    if depth:
        feats[DEPTH_KEY] = {"dtype": "video", "shape": (height, width, 1), "names": IMAGE_NAMES,
                            "info": {"is_depth_map": True}}
    for key, names in ((ENV_STATE_KEY, env_state_names), (TRUTH_KEY, truth_names)):
        if names is not None:
            feats[key] = {"dtype": "float32", "shape": (len(names),), "names": list(names)}
    return feats
