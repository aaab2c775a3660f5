"""The RX200 as a typed, immutable model read from ``rx200_learn/configs/robot/rx200.yaml`` (mm, rad)."""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from rx200_learn.configio import ConfigReader, config_path, load_yaml_mapping
from rx200_learn.errors import ConfigError

JOINT_NAMES = ("waist", "shoulder", "elbow", "wrist_angle", "wrist_rotate")
LINK_KEYS = ("shoulder_height", "upper_arm_rise", "upper_arm_forward", "forearm", "wrist_to_tool")
TOP_KEYS = (
    "name", "joint_names", "link_lengths", "home_matrix", "screw_axes", "joint_limits", "velocity_limits",
    "acceleration_limits", "sleep_pose", "gripper", "motion",
)
_TOL = 1e-6  # mm / unitless tolerance of the consistency checks


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class LinkLengths:
    """Link lengths in mm (see the YAML for what each one spans)."""

    shoulder_height: float
    upper_arm_rise: float
    upper_arm_forward: float
    forearm: float
    wrist_to_tool: float

    @property
    def upper_arm(self) -> float:
        """Shoulder axis -> elbow axis distance (mm), 205.73 for the RX200."""
        return float(np.hypot(self.upper_arm_rise, self.upper_arm_forward))

    @property
    def upper_arm_angle(self) -> float:
        """Angle of the upper arm above the horizontal at home (rad), atan2(rise, forward)."""
        return float(np.arctan2(self.upper_arm_rise, self.upper_arm_forward))

    @property
    def wrist_height(self) -> float:
        """Height of the wrist pitch axis at home (mm)."""
        return self.shoulder_height + self.upper_arm_rise


@dataclass(frozen=True)
class GripperSpec:
    """Parallel gripper geometry (mm). Normalised command: 0 = closed, 1 = open, linear in jaw gap."""

    finger_travel: tuple[float, float]
    pad_inset: float
    pad_size: tuple[float, float]
    jaw_gap: tuple[float, float]

    def gap_from_command(self, command: float | np.ndarray) -> float | np.ndarray:
        """Jaw gap (mm) for a normalised command in [0, 1] (clipped)."""
        lo, hi = self.jaw_gap
        return lo + (hi - lo) * np.clip(command, 0.0, 1.0)

    def command_from_gap(self, gap: float | np.ndarray) -> float | np.ndarray:
        """Normalised command in [0, 1] for a jaw gap (mm, clipped to the gripper's range)."""
        lo, hi = self.jaw_gap
        return (np.clip(gap, lo, hi) - lo) / (hi - lo)

    def finger_from_gap(self, gap: float | np.ndarray) -> float | np.ndarray:
        """Finger joint position (mm from the centre line) that gives a jaw gap (mm)."""
        return np.asarray(gap) / 2.0 + self.pad_inset


@dataclass(frozen=True)
class PaperTiming:
    """The paper's timing rule: T = max(seconds_per_radian * max|dq|, min_move_time), t_acc = accel_fraction*T."""

    seconds_per_radian: float
    accel_fraction: float
    min_move_time: float


@dataclass(frozen=True)
class RobotModel:
    """Everything the kinematics and motion code needs to know about one arm. Arrays are read-only."""

    name: str
    joint_names: tuple[str, ...]
    links: LinkLengths
    home_matrix: np.ndarray  # (4, 4) M, tool frame at q = 0
    screw_axes: np.ndarray  # (5, 6) space-frame screws (w, v)
    joint_lower: np.ndarray  # (5,) rad
    joint_upper: np.ndarray  # (5,) rad
    velocity_limits: np.ndarray  # (5,) rad/s
    acceleration_limits: np.ndarray  # (5,) rad/s^2
    sleep_pose: np.ndarray  # (5,) rad
    gripper: GripperSpec
    timing: PaperTiming
    source: str = "<memory>"

    @property
    def n_joints(self) -> int:
        return len(self.joint_names)

    def within_limits(self, q: np.ndarray, tol: float = 0.0) -> np.ndarray:
        """True where every joint of q (..., 5) lies inside [lower - tol, upper + tol]."""
        q = np.asarray(q, dtype=float)
        return np.all((q >= self.joint_lower - tol) & (q <= self.joint_upper + tol), axis=-1)

    def limit_violations(self, q: np.ndarray) -> list[str]:
        """Human-readable list of the joints of q (5,) outside their limits."""
        out = []
        for name, value, lo, hi in zip(self.joint_names, q, self.joint_lower, self.joint_upper, strict=True):
            if not lo <= value <= hi:
                out.append(f"{name}={np.degrees(value):.1f} deg outside [{np.degrees(lo):.1f}, {np.degrees(hi):.1f}]")
        return out


def expected_screws(links: LinkLengths) -> np.ndarray:
    """Screw axes of the RX200 topology from its link lengths (v = -w x q)."""
    h, wz = links.shoulder_height, links.wrist_height
    f = links.upper_arm_forward
    axes = [
        ((0, 0, 1), (0, 0, 0)),
        ((-1, 0, 0), (0, 0, h)),
        ((-1, 0, 0), (0, f, wz)),
        ((-1, 0, 0), (0, f + links.forearm, wz)),
        ((0, 1, 0), (0, 0, wz)),
    ]
    rows = [np.concatenate([w, -np.cross(w, q)]) for w, q in (map(np.asarray, a) for a in axes)]
    return np.array(rows, dtype=float)


def expected_home(links: LinkLengths) -> np.ndarray:
    """Home tool pose M from the link lengths: axes aligned with the world, tool point at the fingertip."""
    m = np.eye(4)
    m[1, 3] = links.upper_arm_forward + links.forearm + links.wrist_to_tool
    m[2, 3] = links.wrist_height
    return m


def _pair(reader: ConfigReader, key: str) -> tuple[float, float]:
    arr = reader.array(key, (2,))
    if not arr[0] < arr[1]:
        raise reader.error(key, "[min, max] with min < max", arr.tolist())
    return float(arr[0]), float(arr[1])


def _per_joint(reader: ConfigReader, key: str, positive: bool) -> np.ndarray:
    sec = reader.section(key)
    sec.keys_exactly(JOINT_NAMES)
    return np.array([sec.number(n, positive=positive) for n in JOINT_NAMES])


def parse_robot_model(data: dict, path: str | Path = "<memory>") -> RobotModel:
    """Build a RobotModel from a parsed YAML mapping, validating types, shapes and consistency."""
    r = ConfigReader(path, data)
    r.keys_exactly(TOP_KEYS)
    names = r.string_list("joint_names", 5)
    if names != JOINT_NAMES:
        raise r.error("joint_names", f"exactly {list(JOINT_NAMES)} in this order", list(names))

    ls = r.section("link_lengths")
    ls.keys_exactly(LINK_KEYS)
    links = LinkLengths(**{k: ls.number(k, positive=True) for k in LINK_KEYS})

    m = r.array("home_matrix", (4, 4))
    m_expected = expected_home(links)
    if not np.allclose(m, m_expected, atol=_TOL, rtol=0):
        raise r.error(
            "home_matrix", f"the pose implied by link_lengths {m_expected[:3, 3].round(4).tolist()} "
            f"with identity rotation", m.round(4).tolist())
    screws = r.array("screw_axes", (5, 6))
    s_expected = expected_screws(links)
    for i, name in enumerate(JOINT_NAMES):
        if not np.allclose(screws[i], s_expected[i], atol=_TOL, rtol=0):
            raise ConfigError(
                f"{r.path}: key 'screw_axes[{i}]' ({name}): expected {s_expected[i].round(4).tolist()} "
                f"(unit axis w and v = -w x q from link_lengths), got {screws[i].tolist()}."
            )

    lim = r.section("joint_limits")
    lim.keys_exactly(JOINT_NAMES)
    bounds = np.array([_pair(lim, n) for n in JOINT_NAMES])
    for n, (lo, hi) in zip(JOINT_NAMES, bounds, strict=True):
        if lo < -np.pi or hi > np.pi:
            raise lim.error(n, "limits inside [-pi, pi]", [lo, hi])

    sleep = r.array("sleep_pose", (5,))
    bad = [n for n, v, (lo, hi) in zip(JOINT_NAMES, sleep, bounds, strict=True) if not lo <= v <= hi]
    if bad:
        raise r.error("sleep_pose", f"a pose inside joint_limits ({', '.join(bad)} outside)", sleep.tolist())

    g = r.section("gripper")
    g.keys_exactly(("finger_travel", "pad_inset", "pad_size", "jaw_gap"))
    travel = _pair(g, "finger_travel")
    inset = g.number("pad_inset", positive=True)
    gap = _pair(g, "jaw_gap")
    implied = (2 * (travel[0] - inset), 2 * (travel[1] - inset))
    if not np.allclose(gap, implied, atol=_TOL):
        raise g.error("jaw_gap", f"2 * (finger_travel - pad_inset) = {list(implied)}", list(gap))
    pad = g.array("pad_size", (2,))
    if np.any(pad <= 0):
        raise g.error("pad_size", "two positive numbers", pad.tolist())

    mo = r.section("motion")
    mo.keys_exactly(("seconds_per_radian", "accel_fraction", "min_move_time"))
    timing = PaperTiming(
        seconds_per_radian=mo.number("seconds_per_radian", positive=True),
        accel_fraction=mo.number("accel_fraction", positive=True),
        min_move_time=mo.number("min_move_time", positive=True),
    )
    if timing.accel_fraction > 0.5:
        raise mo.error("accel_fraction", "a fraction in (0, 0.5]", timing.accel_fraction)

    return RobotModel(
        name=r.string("name"),
        joint_names=names,
        links=links,
        home_matrix=_frozen(m),
        screw_axes=_frozen(screws),
        joint_lower=_frozen(bounds[:, 0]),
        joint_upper=_frozen(bounds[:, 1]),
        velocity_limits=_frozen(_per_joint(r, "velocity_limits", positive=True)),
        acceleration_limits=_frozen(_per_joint(r, "acceleration_limits", positive=True)),
        sleep_pose=_frozen(sleep),
        gripper=GripperSpec(travel, inset, (float(pad[0]), float(pad[1])), gap),
        timing=timing,
        source=str(path),
    )


def load_robot_model(path: str | Path | None = None) -> RobotModel:
    """Load a robot model file (default: rx200_learn/configs/robot/rx200.yaml). Raises ConfigError on bad input."""
    if path is None:
        return default_model()
    return parse_robot_model(load_yaml_mapping(path), path)


@lru_cache(maxsize=1)
def default_model() -> RobotModel:
    """The RX200 model from rx200_learn/configs/robot/rx200.yaml (parsed once)."""
    path = config_path("robot/rx200.yaml")
    return parse_robot_model(load_yaml_mapping(path), path)
