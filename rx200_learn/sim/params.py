"""Simulator parameters read from rx200_learn/configs/sim/rx200_sim.yaml, rx200_learn/configs/scene/blocks.yaml and
the depth part of rx200_learn/configs/scene/camera.yaml. Units as in the files (SI for MuJoCo physics, mm for
geometry)."""

from __future__ import annotations

import colorsys
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from rx200_learn.configio import ConfigReader, config_path, load_yaml_mapping
from rx200_learn.kinematics.model import JOINT_NAMES

MASS_KEYS = ("base", "shoulder", "upper_arm", "forearm", "wrist", "gripper", "gripper_bar", "finger")
COLOURS = ("red", "orange", "yellow", "green", "blue", "violet")
SIZES = ("large", "small")
DISTRACTORS = ("arch", "semicircle", "cylinder")


@dataclass(frozen=True)
class ServoParams:
    kp: tuple[float, ...]  # N m / rad
    kv: tuple[float, ...]  # N m s / rad, actuator (inside the torque limit)
    damping: tuple[float, ...]  # N m s / rad
    torque: tuple[float, ...]  # N m
    armature: tuple[float, ...]  # kg m^2
    gravity_compensation: bool
    profile_acceleration_factor: float  # servo set-point acceleration / the robot's planning limit


@dataclass(frozen=True)
class GripperParams:
    force: float  # N per finger
    kp: float  # N / m
    damping: float  # N s / m
    pad_thickness: float  # mm
    pad_friction: tuple[float, float, float]
    pad_condim: int


@dataclass(frozen=True)
class PhysicsParams:
    timestep: float  # s
    integrator: str
    cone: str
    impratio: float
    noslip_iterations: int


@dataclass(frozen=True)
class SimParams:
    physics: PhysicsParams
    servos: ServoParams
    masses: dict
    gripper: GripperParams


@dataclass(frozen=True)
class BlockCatalog:
    """Cube sizes (mm) and masses (kg), colours (HSV, OpenCV units), distractor dimensions (mm), friction."""

    cube_edge: dict  # size -> mm
    cube_mass: dict  # size -> kg
    colours_hsv: dict  # name -> (h, s, v)
    distractors: dict  # name -> {dimension: value}
    friction: tuple[float, float, float]

    def rgb(self, colour: str) -> tuple[float, float, float]:
        """RGB in [0, 1] of a colour name."""
        return hsv_to_rgb(*self.colours_hsv[colour])


@dataclass(frozen=True)
class DepthNoise:
    """Depth sensor model (mm): sigma(z) = noise_at_1m (z / 1000)^2, edge and random dropouts, range limits."""

    noise_at_1m: float
    edge_dropout: float
    edge_jump: float
    random_dropout: float
    min_range: float
    max_range: float
    near: float
    far: float


def _joint_tuple(r: ConfigReader, key: str, positive: bool = True) -> tuple[float, ...]:
    s = r.section(key)
    s.keys_exactly(JOINT_NAMES)
    return tuple(s.number(n, positive=positive) for n in JOINT_NAMES)


def parse_sim_params(data: dict, path: str | Path = "<memory>") -> SimParams:
    r = ConfigReader(path, data)
    r.keys_exactly(("physics", "servos", "masses", "gripper"))
    p = r.section("physics")
    p.keys_exactly(("timestep", "integrator", "cone", "impratio", "noslip_iterations"))
    integ = p.string("integrator")
    if integ not in ("Euler", "RK4", "implicit", "implicitfast"):
        raise p.error("integrator", "Euler, RK4, implicit or implicitfast", integ)
    cone = p.string("cone")
    if cone not in ("pyramidal", "elliptic"):
        raise p.error("cone", "pyramidal or elliptic", cone)
    physics = PhysicsParams(p.number("timestep", positive=True), integ, cone, p.number("impratio", positive=True),
                            int(p.number("noslip_iterations")))
    s = r.section("servos")
    s.keys_exactly(("kp", "kv", "damping", "torque", "armature", "gravity_compensation",
                    "profile_acceleration_factor"))
    gc = s.raw("gravity_compensation")
    if not isinstance(gc, bool):
        raise s.error("gravity_compensation", "true or false", gc)
    servos = ServoParams(_joint_tuple(s, "kp"), _joint_tuple(s, "kv"), _joint_tuple(s, "damping"),
                         _joint_tuple(s, "torque"),
                         _joint_tuple(s, "armature"), gc, s.number("profile_acceleration_factor", positive=True))
    m = r.section("masses")
    m.keys_exactly(MASS_KEYS)
    masses = {k: m.number(k, positive=True) for k in MASS_KEYS}
    g = r.section("gripper")
    g.keys_exactly(("force", "kp", "damping", "pad_thickness", "pad_friction", "pad_condim"))
    condim = int(g.number("pad_condim"))
    if condim not in (1, 3, 4, 6):
        raise g.error("pad_condim", "1, 3, 4 or 6", condim)
    gripper = GripperParams(g.number("force", positive=True), g.number("kp", positive=True),
                            g.number("damping", positive=True), g.number("pad_thickness", positive=True),
                            tuple(g.array("pad_friction", (3,)).tolist()), condim)
    return SimParams(physics, servos, masses, gripper)


def parse_block_catalog(data: dict, path: str | Path = "<memory>") -> BlockCatalog:
    r = ConfigReader(path, data)
    r.keys_exactly(("cubes", "colours", "distractors", "friction"))
    cubes = r.section("cubes")
    cubes.keys_exactly(SIZES)
    edge, mass = {}, {}
    for size in SIZES:
        c = cubes.section(size)
        c.keys_exactly(("edge", "mass"))
        edge[size], mass[size] = c.number("edge", positive=True), c.number("mass", positive=True)
    cols = r.section("colours")
    cols.keys_exactly(COLOURS)
    hsv = {}
    for name in COLOURS:
        a = cols.array(name, (3,))
        if not (0 <= a[0] <= 180 and 0 <= a[1] <= 255 and 0 <= a[2] <= 255):
            raise cols.error(name, "OpenCV HSV (H in 0..180, S and V in 0..255)", a.tolist())
        hsv[name] = tuple(float(v) for v in a)
    d = r.section("distractors")
    d.keys_exactly(DISTRACTORS)
    dims = {}
    for name in DISTRACTORS:
        sec = d.section(name)
        dims[name] = {k: sec.number(k, positive=True) for k in sec.data}
    return BlockCatalog(edge, mass, hsv, dims, tuple(r.array("friction", (3,)).tolist()))


def parse_depth_noise(data: dict, path: str | Path = "<memory>") -> DepthNoise:
    r = ConfigReader(path, data)
    d = r.section("depth")
    d.keys_exactly(("noise_at_1m", "edge_dropout", "edge_jump", "random_dropout", "min_range", "max_range"))
    c = r.section("clip")
    c.keys_exactly(("near", "far"))
    for k in ("edge_dropout", "random_dropout"):
        if not 0 <= d.number(k) <= 1:
            raise d.error(k, "a probability in [0, 1]", d.number(k))
    return DepthNoise(d.number("noise_at_1m"), d.number("edge_dropout"), d.number("edge_jump", positive=True),
                      d.number("random_dropout"), d.number("min_range", positive=True),
                      d.number("max_range", positive=True), c.number("near", positive=True),
                      c.number("far", positive=True))


@lru_cache(maxsize=1)
def default_sim_params() -> SimParams:
    path = config_path("sim/rx200_sim.yaml")
    return parse_sim_params(load_yaml_mapping(path), path)


@lru_cache(maxsize=1)
def default_block_catalog() -> BlockCatalog:
    path = config_path("scene/blocks.yaml")
    return parse_block_catalog(load_yaml_mapping(path), path)


@lru_cache(maxsize=1)
def default_depth_noise() -> DepthNoise:
    path = config_path("scene/camera.yaml")
    return parse_depth_noise(load_yaml_mapping(path), path)


def hsv_to_rgb(h: float, s: float, v: float) -> tuple[float, float, float]:
    """OpenCV HSV (H 0..180, S and V 0..255) -> RGB in [0, 1]."""
    return colorsys.hsv_to_rgb(h / 180.0, s / 255.0, v / 255.0)
