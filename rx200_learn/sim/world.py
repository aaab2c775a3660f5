"""SimWorld: the RX200 on the Armlab board in MuJoCo, driven like the real arm (joint position targets and a
normalised gripper command) and observed like it (RGB-D frames, joint state).

Ground-truth block poses are available for success checks and tests only; experts must not read them.
Units: mm and rad in this API; metres only inside MuJoCo.
"""

from __future__ import annotations

import atexit
import math
import weakref
from contextlib import contextmanager
from dataclasses import dataclass, field, replace

import cv2
import mujoco
import numpy as np

from rx200_learn.kinematics.model import RobotModel, default_model
from rx200_learn.schema import CAMERA
from rx200_learn.sim import camera_realism, mjcf
from rx200_learn.sim.camera_realism import EpisodeDraw, RealismProfile, SetupDraw
from rx200_learn.sim.layout import Layout, PlacedBlock
from rx200_learn.sim.params import (
    BlockCatalog,
    DepthNoise,
    SimParams,
    default_block_catalog,
    default_depth_noise,
    default_sim_params,
    hsv_to_rgb,
)
from rx200_learn.sim.textures import board_texture
from rx200_learn.vision.board import BoardSpec, load_board
from rx200_learn.vision.camera import NO_DISTORTION, CameraModel, Intrinsics, load_camera

_LIVE_WORLDS: weakref.WeakSet = weakref.WeakSet()
PARKED_GROUP = 5  # geom group of the parked pool bodies, which MuJoCo's default visual options do not draw
STATIC_GROUP = 2  # geom group of the table and the board (drawn by default; the composited renders split on it)
# Sides and rings of the cylinders, capsules and spheres (the arm's links) in the dataset camera's images (MuJoCo's
# defaults, 28 and 16, everywhere else: the perceived state's and the expert's RGB-D frames, the GUI). At the
# dataset sizes a link spans at most ~60 px, where 12 sides differ from 28 in a few hundred arm-edge pixels of a
# 320x240 image, and software OpenGL draws the observation about twice as fast (benchmarks/results/record).
OBSERVATION_SLICES, OBSERVATION_STACKS = 12, 6


@atexit.register
def _close_live_worlds() -> None:
    """Release every render context before interpreter teardown (EGL may be gone by the time finalizers run)."""
    for w in list(_LIVE_WORLDS):
        w.close()


@dataclass(frozen=True)
class Randomization:
    """Domain randomisation, all off by default; drawn from the reset seed.

    lighting: relative jitter of the light intensity (0.2 = +-20 %) and direction (same fraction of a radian);
    colour_hue: hue jitter in OpenCV units (kept inside the colour's band by the caller's choice of size);
    camera_position_mm / camera_rotation_deg: uniform jitter of the camera pose;
    board_tint: relative jitter of the board colour per channel."""

    lighting: float = 0.0
    colour_hue: float = 0.0
    camera_position_mm: float = 0.0
    camera_rotation_deg: float = 0.0
    board_tint: float = 0.0


@dataclass(frozen=True)
class SimConfig:
    """Construction options of a SimWorld."""

    obs_width: int = 320  # dataset camera resolution (same optics as the 1280x720 colour stream, scaled)
    obs_height: int = 180
    obs_crop: bool = False  # True: the centre crop of the 16:9 view at obs_width x obs_height (e.g. 4:3)
    shadows: bool = False  # render quality: shadows cost ~10x in software rendering
    multisample: int = 0  # MSAA samples (0 = off)
    tag_family: str | None = None  # None: rx200_learn/configs/scene/board.yaml's family
    depth_noise: bool = True
    # True: the camera as imperfect as the real L515 (lens distortion, colour noise, exposure and white-balance
    # drift, vignetting, compression; time-of-flight depth noise, flying pixels, holes, misalignment, scale error:
    # rx200_learn.sim.camera_realism); its depth model replaces depth_noise's. False: the ideal rendered camera.
    realism: bool = False
    board_px_per_mm: float = 2.0
    pool_large: int = 12
    pool_small: int = 12
    pool_each_distractor: int = 2
    randomization: Randomization = field(default_factory=Randomization)


@dataclass(frozen=True)
class BlockState:
    """Ground truth of one block: index in the layout, its spec, centre (mm), quaternion (w, x, y, z), yaw (rad),
    velocity (mm/s)."""

    index: int
    block: PlacedBlock
    position: np.ndarray
    quaternion: np.ndarray
    yaw: float
    velocity: np.ndarray  # (3,) mm/s of the centre

    @property
    def tilt(self) -> float:
        """Angle between the block's z axis and the world's (rad)."""
        w, x, y, z = self.quaternion
        return float(math.acos(np.clip(1 - 2 * (x * x + y * y), -1.0, 1.0)))


class SimWorld:
    """One simulated arm and workspace. Not thread-safe; one per process (each has its own render context)."""

    def __init__(self, config: SimConfig | None = None, robot: RobotModel | None = None,
                 params: SimParams | None = None, catalog: BlockCatalog | None = None,
                 board: BoardSpec | None = None, camera: CameraModel | None = None,
                 depth: DepthNoise | None = None, realism: RealismProfile | None = None):
        self.config = config or SimConfig()
        if not isinstance(self.config.realism, bool):
            raise ValueError(f"SimConfig.realism must be True or False, got {self.config.realism!r}")
        self.realism = realism or RealismProfile()  # used when config.realism is True
        self.robot = robot or default_model()
        self.params = params or default_sim_params()
        self.catalog = catalog or default_block_catalog()
        self.board = board or load_board(family=self.config.tag_family)
        self.camera = camera or load_camera()
        self.depth_model = depth or default_depth_noise()
        self.observation_intrinsics()  # fail early on a bad aspect
        c = self.config
        self.pool = mjcf.default_pool(c.pool_large, c.pool_small, c.pool_each_distractor)
        # with realism the tags are drawn as printed and taped down and the arm's base is tilted (the setup's draw;
        # None on the ideal camera); self.board, what vision calibrates with, keeps the nominal layout
        self.setup: SetupDraw | None = self.realism.draw_setup(len(self.board.tags.ids)) if c.realism else None
        drawn = self.board if self.setup is None else replace(self.board,
                                                               tags=self.setup.printed_tags(self.board.tags))
        texture = board_texture(drawn, c.board_px_per_mm)
        ok, png = cv2.imencode(".png", cv2.cvtColor(texture, cv2.COLOR_RGB2BGR))
        assets = {"rx200.xml": mjcf.robot_xml(self.robot, self.params).encode(), "board.png": png.tobytes()}
        xml = mjcf.scene_xml(self.board, self.camera, self.params, self.catalog, self.pool,
                             shadows=c.shadows, multisample=c.multisample)
        self.model = mujoco.MjModel.from_xml_string(xml, assets)
        self.data = mujoco.MjData(self.model)
        m = self.model
        self._arm_qadr = np.array([m.joint(n).qposadr[0] for n in self.robot.joint_names])
        self._arm_vadr = np.array([m.joint(n).dofadr[0] for n in self.robot.joint_names])
        self._finger_qadr = np.array([m.joint(n).qposadr[0] for n in ("left_finger", "right_finger")])
        self._arm_act = np.array([m.actuator(n).id for n in self.robot.joint_names])
        self._grip_act = m.actuator("gripper").id
        self._tool_site = m.site("tool").id
        if self.setup is not None:  # the arm's base tilted against the board's plane (the world frame)
            m.body_quat[m.body("base_link").id] = self.setup.base_quaternion()
        self._cam_id = m.camera(CAMERA).id
        self._cam_pos0 = m.cam_pos[self._cam_id].copy()
        self._cam_quat0 = m.cam_quat[self._cam_id].copy()
        self._light_dir0 = m.light_dir.copy()
        self._light_diffuse0 = m.light_diffuse.copy()
        self._board_rgba0 = m.mat_rgba[m.material("board").id].copy()
        self._slot_bodies = np.array([m.body(f"block_{i}").id for i in range(len(self.pool))])
        self._slot_geoms = [np.nonzero(m.geom_bodyid == b)[0] for b in self._slot_bodies]
        self._slot_qadr = np.array([m.joint(f"block_{i}").qposadr[0] for i in range(len(self.pool))])
        self._slot_vadr = np.array([m.joint(f"block_{i}").dofadr[0] for i in range(len(self.pool))])
        self._vmax = self.robot.velocity_limits.copy()
        sv = self.params.servos
        self._ff_gain = (np.array(sv.kv) + np.array(sv.damping)) / np.array(sv.kp)  # set-point lead per rad/s
        self._setpoint = self.robot.sleep_pose.copy()
        self._sp_vel = np.zeros(5)
        self._prev_targets = self._setpoint.copy()
        # the servos' own profile acceleration: above the planning limits so that planned trajectories are
        # followed without lag, finite so that target jumps are smoothed
        self._amax = self.robot.acceleration_limits * self.params.servos.profile_acceleration_factor
        self._targets = self.robot.sleep_pose.copy()
        self._gripper_cmd = 1.0
        self._renderers: dict[tuple[int, int, bool], mujoco.Renderer] = {}  # (width, height, coarse)
        self._depth_renderers: dict[tuple[int, int, bool], mujoco.Renderer] = {}
        m.geom_group[m.geom_bodyid == 0] = STATIC_GROUP  # the world body's geoms: table and board
        self._moving_only, self._static_only = mujoco.MjvOption(), mujoco.MjvOption()
        self._moving_only.geomgroup[STATIC_GROUP] = 0
        self._static_only.geomgroup[:] = 0
        self._static_only.geomgroup[STATIC_GROUP] = 1
        self._static_only.sitegroup[:] = 0
        self._backgrounds: dict[tuple, tuple[np.ndarray, np.ndarray]] | None = None  # static passes; None: no
        # episode yet (the table and board are placed by the first reset's mj_forward)
        self._layout = Layout()
        self._active: list[int] = []  # pool slot of each layout block
        self._rng = np.random.default_rng(0)
        self._camera_now = self.camera
        self._episode_draw = EpisodeDraw()
        _LIVE_WORLDS.add(self)

    # ------------------------------------------------------------------------------------------- episode
    def reset(self, layout: Layout, seed: int | None = None, q0=None, gripper: float = 1.0) -> None:
        """Start an episode: arm at ``q0`` (default: sleep pose) holding it, gripper at ``gripper``, blocks of
        ``layout`` (validated) at rest on the board; all other pool bodies parked. ``seed`` seeds the depth
        noise and the domain randomisation."""
        layout.validate(self.board, self.catalog)
        self._rng = np.random.default_rng(seed)
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        q0 = self.robot.sleep_pose if q0 is None else np.asarray(q0, float)
        if q0.shape != (5,) or not self.robot.within_limits(q0):
            raise ValueError(f"q0 must be 5 joint angles inside the limits, got {q0}")
        d.qpos[self._arm_qadr] = q0
        self._targets = q0.copy()
        self._setpoint = q0.copy()
        self._sp_vel = np.zeros(5)
        self._prev_targets = q0.copy()
        self._gripper_cmd = float(np.clip(gripper, 0, 1))
        finger = self._finger_target(self._gripper_cmd)
        d.qpos[self._finger_qadr] = finger
        d.ctrl[self._arm_act] = q0
        d.ctrl[self._grip_act] = finger
        self._assign_slots(layout)
        self._randomize()
        if self.config.realism:
            self._episode_draw = self.realism.draw_episode(self._rng)
        self._backgrounds = {}
        mujoco.mj_forward(m, d)

    def _assign_slots(self, layout: Layout) -> None:
        m = self.model
        free = {}
        for i, slot in enumerate(self.pool):
            free.setdefault(slot.label, []).append(i)
        active = []
        for k, b in enumerate(layout.blocks):
            label = mjcf.PoolSlot(b.spec.kind, b.spec.size if b.spec.is_cube else "").label
            if not free.get(label):
                n = sum(1 for s in self.pool if s.label == label)
                raise ValueError(f"layout block {k}: the world has only {n} bodies of kind {label}; raise "
                                 f"SimConfig.pool_* to use more")
            active.append(free[label].pop(0))
        self._layout, self._active = layout, active
        used = set(active)
        for i in range(len(self.pool)):
            geoms = self._slot_geoms[i]
            on = i in used
            m.geom_contype[geoms] = 1 if on else 0
            m.geom_conaffinity[geoms] = 3 if on else 0
            m.body_gravcomp[self._slot_bodies[i]] = 0.0 if on else 1.0
            m.geom_group[geoms] = 0 if on else PARKED_GROUP  # not drawn: each geom drawn costs CPU in software GL
            if not on:
                self._set_free_pose(i, np.array(mjcf.park_position(i)), 0.0)
        for k, (b, i) in enumerate(zip(layout.blocks, active, strict=True)):
            self._set_free_pose(i, np.array(b.centre(self.catalog)), b.yaw)
            rgba = (*self.catalog.rgb(b.spec.colour), 1.0)
            m.geom_rgba[self._slot_geoms[i]] = rgba
            del k

    def _set_free_pose(self, slot: int, centre_mm: np.ndarray, yaw: float) -> None:
        a = self._slot_qadr[slot]
        self.data.qpos[a:a + 3] = centre_mm / 1000.0
        self.data.qpos[a + 3:a + 7] = [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]
        v = self._slot_vadr[slot]
        self.data.qvel[v:v + 6] = 0.0

    def _randomize(self) -> None:
        m, r, rng = self.model, self.config.randomization, self._rng
        m.cam_pos[self._cam_id] = self._cam_pos0
        m.cam_quat[self._cam_id] = self._cam_quat0
        m.light_dir[:] = self._light_dir0
        m.light_diffuse[:] = self._light_diffuse0
        m.mat_rgba[m.material("board").id] = self._board_rgba0
        if r.lighting > 0:
            m.light_diffuse[:] = np.clip(self._light_diffuse0 * (1 + rng.uniform(-r.lighting, r.lighting)), 0, 1)
            dirs = self._light_dir0 + rng.uniform(-r.lighting, r.lighting, self._light_dir0.shape)
            m.light_dir[:] = dirs / np.linalg.norm(dirs, axis=1, keepdims=True)
        if r.colour_hue > 0:
            for b, i in zip(self._layout.blocks, self._active, strict=True):
                h, s, v = self.catalog.colours_hsv[b.spec.colour]
                h = (h + rng.uniform(-r.colour_hue, r.colour_hue)) % 180
                m.geom_rgba[self._slot_geoms[i]] = (*hsv_to_rgb(h, s, v), 1.0)
        if r.board_tint > 0:
            m.mat_rgba[m.material("board").id][:3] = np.clip(1 + rng.uniform(-r.board_tint, r.board_tint, 3), 0, 1)
        if r.camera_position_mm > 0 or r.camera_rotation_deg > 0:
            m.cam_pos[self._cam_id] = self._cam_pos0 + rng.uniform(-1, 1, 3) * r.camera_position_mm / 1000
            axis = rng.normal(size=3)
            axis /= np.linalg.norm(axis)
            ang = math.radians(rng.uniform(-1, 1) * r.camera_rotation_deg)
            dq = np.array([math.cos(ang / 2), *(math.sin(ang / 2) * axis)])
            out = np.zeros(4)
            mujoco.mju_mulQuat(out, dq, self._cam_quat0)
            m.cam_quat[self._cam_id] = out
        self._camera_now = self._camera_from_model()

    def _camera_from_model(self) -> CameraModel:
        m, i = self.model, self._cam_id
        mat = np.zeros(9)
        mujoco.mju_quat2Mat(mat, m.cam_quat[i])
        R_mj = mat.reshape(3, 3)  # camera (MuJoCo: x right, y up, -z forward) -> world, relative to its body
        R_cv = R_mj @ np.diag([1.0, -1.0, -1.0])
        T = np.eye(4)
        T[:3, :3] = R_cv
        T[:3, 3] = m.cam_pos[i] * 1000.0
        H = np.linalg.inv(T)
        H.setflags(write=False)
        dist = self.realism.distortion if self.config.realism else self.camera.distortion
        return CameraModel(self.camera.intrinsics, H, dist)

    # -------------------------------------------------------------------------------------------- control
    def _finger_target(self, command: float) -> float:
        g = self.robot.gripper
        finger_mm = g.finger_from_gap(g.gap_from_command(command)) - g.finger_travel[0]
        return float(finger_mm) / 1000.0

    def set_joint_targets(self, q) -> None:
        """Goal joint angles (5,) rad; clipped to the limits. The servos move toward them no faster than the
        velocity limits (like a Dynamixel's profile velocity)."""
        q = np.asarray(q, float)
        if q.shape != (5,) or not np.all(np.isfinite(q)):
            raise ValueError(f"joint targets must be 5 finite angles (rad), got {q!r}")
        self._targets = np.clip(q, self.robot.joint_lower, self.robot.joint_upper)

    def set_gripper(self, command: float) -> None:
        """Normalised gripper command: 0 = closed (12 mm jaw gap), 1 = open (56 mm); effort-limited."""
        if not math.isfinite(command):
            raise ValueError(f"gripper command must be finite, got {command!r}")
        self._gripper_cmd = float(np.clip(command, 0.0, 1.0))

    def step(self, dt: float) -> None:
        """Advance the physics by dt seconds (rounded to whole physics steps, at least one).

        Like a Dynamixel running a profile, each servo's set-point moves toward its target within the joint's
        velocity and acceleration limits: it aims to arrive by the end of this step, brakes in time, and never
        overshoots. The PD loop gets the set-point velocity as feed-forward, so planned trajectories inside the
        limits are tracked with little lag and target jumps are smoothed instead of slammed."""
        m, d = self.model, self.data
        h = m.opt.timestep
        n = max(1, int(round(dt / h)))
        tau = n * h
        p, v = self._setpoint, self._sp_vel
        e = self._targets - p
        a = self._amax
        sign = np.sign(e)
        # end velocity of a linear velocity ramp over the step: 2e/tau - v would cover e exactly but rings;
        # blending with e/tau damps that (no lag at constant velocity)
        v_des = 1.5 * e / tau - 0.5 * v
        # brake in time for the target, allowing for the target's own motion since the last step
        v_target = (self._targets - self._prev_targets) / tau
        self._prev_targets = self._targets.copy()
        v_cap = np.minimum(self._vmax, np.abs(v_target) + np.sqrt(2 * a * np.abs(e)))
        v_new = np.clip(np.clip(v_des, -v_cap, v_cap), v - a * tau, v + a * tau)
        t = (np.arange(1, n + 1) * h)[:, None]
        vel = v + (v_new - v) * (t / tau)
        path = p + v * t + (v_new - v) * (t * t / (2 * tau))
        # reached (or would pass) a target that has stopped: hold it exactly
        past = ((self._targets - path) * sign <= 0) & (np.abs(v_target) < 1e-9)
        path = np.where(past, self._targets, path)
        vel = np.where(past, 0.0, vel)
        ctrl = path + vel * self._ff_gain
        d.ctrl[self._grip_act] = self._finger_target(self._gripper_cmd)
        act = self._arm_act
        for k in range(n):
            d.ctrl[act] = ctrl[k]
            mujoco.mj_step(m, d)
        self._setpoint = path[-1].copy()
        self._sp_vel = vel[-1].copy()

    # ------------------------------------------------------------------------------------------- sensing
    @property
    def time(self) -> float:
        """Simulated time since reset (s)."""
        return float(self.data.time)

    def joint_positions(self) -> np.ndarray:
        """Measured arm joint angles (5,) rad."""
        return self.data.qpos[self._arm_qadr].copy()

    def joint_velocities(self) -> np.ndarray:
        return self.data.qvel[self._arm_vadr].copy()

    def joint_targets(self) -> np.ndarray:
        return self._targets.copy()

    def gripper_gap(self) -> float:
        """Measured jaw gap (mm) from the finger joints."""
        g = self.robot.gripper
        fingers = self.data.qpos[self._finger_qadr] * 1000.0 + g.finger_travel[0]
        return float(np.mean(2 * (fingers - g.pad_inset)))

    def gripper_position(self) -> float:
        """Measured gripper opening as the normalised command (0 closed .. 1 open)."""
        return float(self.robot.gripper.command_from_gap(self.gripper_gap()))

    def gripper_command(self) -> float:
        return self._gripper_cmd

    def tool_pose(self) -> np.ndarray:
        """The simulated tool site pose (4, 4), mm."""
        T = np.eye(4)
        T[:3, :3] = self.data.site_xmat[self._tool_site].reshape(3, 3)
        T[:3, 3] = self.data.site_xpos[self._tool_site] * 1000.0
        return T

    def camera_model(self, width: int | None = None, height: int | None = None) -> CameraModel:
        """The true camera (pose after randomisation) at a resolution; for tests and oracle modes only."""
        cam = self._camera_now
        if width is None:
            return cam
        return cam.at_resolution(width, height)

    def _renderer(self, width: int, height: int, depth: bool, coarse: bool = False) -> mujoco.Renderer:
        """A cached renderer of that size; ``coarse``: its round geoms drawn with OBSERVATION_SLICES sides (the
        context builds them from the model's quality settings when it is made)."""
        cache = self._depth_renderers if depth else self._renderers
        r = cache.get((width, height, coarse))
        if r is None:
            q = self.model.vis.quality
            saved = q.numslices, q.numstacks
            if coarse:
                q.numslices, q.numstacks = OBSERVATION_SLICES, OBSERVATION_STACKS
            try:
                r = mujoco.Renderer(self.model, height=height, width=width)
            finally:
                q.numslices, q.numstacks = saved
            if depth:
                r.enable_depth_rendering()
            cache[(width, height, coarse)] = r
        return r

    def render_rgb(self, width: int | None = None, height: int | None = None,
                   rng: np.random.Generator | None = None) -> np.ndarray:
        """Overhead colour image (H, W, 3) uint8; default the 1280x720 colour stream. With ``realism`` the noise is
        drawn from ``rng`` (default: the world's own stream, seeded at reset)."""
        k = self.camera.intrinsics
        w, h = (k.width, k.height) if width is None else (width, height)
        if self.config.realism:
            return self._realistic(k.scaled(w, h), rng or self._rng, depth=False)[0]
        r = self._renderer(w, h, depth=False)
        r.update_scene(self.data, camera=self._cam_id)
        return r.render()

    def observation_intrinsics(self) -> Intrinsics:
        """Intrinsics of the dataset camera image (obs_width x obs_height, centre-cropped with obs_crop)."""
        c = self.config
        if c.obs_crop:
            return self.camera.intrinsics.centre_cropped(c.obs_width, c.obs_height)[0]
        return self.camera.intrinsics.scaled(c.obs_width, c.obs_height)

    def _observation_window(self) -> tuple[int, int, int, int]:
        """(render width, render height, first column, first row kept) of the dataset image."""
        c = self.config
        if not c.obs_crop:
            return c.obs_width, c.obs_height, 0, 0
        return self.camera.intrinsics.centre_cropped(c.obs_width, c.obs_height)[1:]

    def _crop(self, image: np.ndarray) -> np.ndarray:
        c = self.config
        if not c.obs_crop:
            return image
        _, _, x0, y0 = self._observation_window()
        return np.ascontiguousarray(image[y0:y0 + c.obs_height, x0:x0 + c.obs_width])

    def render_observation(self) -> np.ndarray:
        """The dataset camera image (obs_height, obs_width, 3) uint8, its round geoms with OBSERVATION_SLICES
        sides. With obs_crop the crop's own frustum is rendered at obs_width x obs_height (the pixels of the centre
        crop of the 16:9 render, without rendering the columns cut away: 25 % fewer pixels at 320x240)."""
        c = self.config
        if c.realism:
            return self._realistic(self.observation_intrinsics(), self._rng, depth=False, coarse=True)[0]
        if not c.obs_crop:
            return self._render_composited(c.obs_width, c.obs_height, coarse=True)[0]
        with self._camera_as(self.observation_intrinsics()):
            return self._render_composited(c.obs_width, c.obs_height, coarse=True)[0]

    def render_observation_cropped(self) -> np.ndarray:
        """``render_observation`` made the long way (one plain render of the 16:9 size, cropped): the reference it
        is tested against."""
        w, h, _, _ = self._observation_window()
        r = self._renderer(w, h, depth=False, coarse=True)
        r.update_scene(self.data, camera=self._cam_id)
        return self._crop(r.render())

    @contextmanager
    def _camera_as(self, k: Intrinsics):
        """The overhead camera with intrinsics ``k`` (its resolution, focal lengths and principal point, pixel
        pitch kept) for the renders inside the block; the model's own are restored after."""
        m, i = self.model, self._cam_id
        saved = m.cam_resolution[i].copy(), m.cam_sensorsize[i].copy(), m.cam_intrinsic[i].copy()
        pitch = saved[1] / saved[0]  # length per pixel (x, y)
        m.cam_resolution[i] = (k.width, k.height)
        m.cam_sensorsize[i] = (k.width * pitch[0], k.height * pitch[1])
        m.cam_intrinsic[i] = (k.fx * pitch[0], k.fy * pitch[1], ((k.width - 1) / 2 - k.cx) * pitch[0],
                              ((k.height - 1) / 2 - k.cy) * pitch[1])
        try:
            yield
        finally:
            m.cam_resolution[i], m.cam_sensorsize[i], m.cam_intrinsic[i] = saved

    def render_observation_depth(self) -> np.ndarray:
        """Depth (obs_height, obs_width) uint16 mm aligned with ``render_observation`` (rendered the same way)."""
        c = self.config
        if c.realism:
            return self._realistic(self.observation_intrinsics(), self._rng, colour=False, coarse=True)[1]
        if not c.obs_crop:
            return self._depth(c.obs_width, c.obs_height, None, None, coarse=True)
        with self._camera_as(self.observation_intrinsics()):
            return self._depth(c.obs_width, c.obs_height, None, None, coarse=True)

    def render_depth(self, width: int | None = None, height: int | None = None, noise: bool | None = None,
                     rng: np.random.Generator | None = None) -> np.ndarray:
        """Depth along the optical axis (H, W) uint16 mm, aligned with the colour image; 0 = no return. The noise
        is drawn from ``rng`` (default: the world's own stream, seeded at reset)."""
        k = self.camera.intrinsics
        w, h = (k.width, k.height) if width is None else (width, height)
        if self.config.realism:
            return self._realistic(k.scaled(w, h), rng or self._rng, colour=False,
                                   noise=self.config.depth_noise if noise is None else noise)[1]
        return self._depth(w, h, noise, rng)

    def _depth(self, w: int, h: int, noise: bool | None, rng: np.random.Generator | None,
               coarse: bool = False) -> np.ndarray:
        """``render_depth`` without realism, from the ``coarse`` renderer or not."""
        r = self._renderer(w, h, depth=True, coarse=coarse)
        r.update_scene(self.data, camera=self._cam_id)
        z = r.render() * np.float32(1000.0)
        noisy = self.config.depth_noise if noise is None else noise
        return depth_to_uint16(z, self.depth_model, (rng or self._rng) if noisy else None)

    def render_rgbd(self, width: int, height: int, rng: np.random.Generator | None = None
                    ) -> tuple[np.ndarray, np.ndarray]:
        """``(render_rgb(width, height), render_depth(width, height, rng=rng))`` from one composited render (the
        depth read from the colour pass's depth buffer: the same values as the depth pass)."""
        if self.config.realism:
            return self._realistic(self.camera.intrinsics.scaled(width, height), rng or self._rng)
        rgb, raw = self._render_composited(width, height)
        z = _metric_depth(raw, self.model, False) * np.float32(1000.0)
        noisy = self.config.depth_noise
        return rgb, depth_to_uint16(z, self.depth_model, (rng or self._rng) if noisy else None)

    def _realistic(self, k: Intrinsics, rng: np.random.Generator, colour: bool = True, depth: bool = True,
                   noise: bool = True, coarse: bool = False) -> tuple[np.ndarray | None, np.ndarray | None]:
        """The realism profile's colour (H, W, 3) uint8 and depth (H, W) uint16 mm of a ``k`` frame (None where not
        asked for): a pinhole render wide enough for the lens, warped through it, then degraded (colour first,
        then depth, from ``rng``). ``noise=False``: the depth warped and misaligned but not degraded. ``coarse``: as in
        ``_renderer``."""
        maps = camera_realism.lens_maps(k, self.realism)
        with self._camera_as(maps.render):
            rgb, raw, moving = self._render_layers(k.width, k.height, coarse)
        if colour and moving is not None and self.realism.exposure_ms > 0:
            rgb = camera_realism.motion_blur(rgb, moving, self._tool_image_motion(maps.render))
        clean = camera_realism.warp_colour(rgb, maps)
        out_rgb = out_depth = None
        if colour:
            out_rgb = camera_realism.degrade_colour(clean, self.realism, self._episode_draw, rng, maps.radius2)
        if depth:
            z = camera_realism.warp_depth(_metric_depth(raw, self.model, False) * np.float32(1000.0), maps,
                                          self.realism.edge_jump_mm)
            if noise:
                out_depth = camera_realism.degrade_depth(z, self.realism, rng, clean.max(axis=2))
            else:
                out_depth = depth_to_uint16(z, self.depth_model, None)
        return out_rgb, out_depth

    def _tool_image_motion(self, k: Intrinsics) -> tuple[float, float]:
        """(dx, dy) px: how far the tool point moved in a pinhole ``k`` image of the overhead camera over the
        realism profile's colour exposure, up to now (from its linear velocity)."""
        vel = np.zeros(6)
        mujoco.mj_objectVelocity(self.model, self.data, mujoco.mjtObj.mjOBJ_SITE, self._tool_site, vel, 0)
        now = self.data.site_xpos[self._tool_site] * 1000.0  # mm
        before = now - vel[3:] * self.realism.exposure_ms  # m/s x ms = mm
        cam = replace(self._camera_now, intrinsics=k, distortion=NO_DISTORTION)
        uv, _ = cam.project(np.stack([before, now]))
        return float(uv[1, 0] - uv[0, 0]), float(uv[1, 1] - uv[0, 1])

    def _render_composited(self, width: int, height: int, coarse: bool = False) -> tuple[np.ndarray, np.ndarray]:
        return self._render_layers(width, height, coarse)[:2]

    def _render_layers(self, width: int, height: int, coarse: bool = False
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """The overhead camera's colour (H, W, 3) uint8 and raw depth buffer (H, W) float32 (reversed z: larger is
        nearer), made as the moving geoms (arm, blocks) over the static table and board rendered once per episode
        and size. The same pixels as one render of everything (no shadows and no multisampling, so each pixel is
        its nearest geom's colour): the table and the board cover the image and cost half of a render in software
        OpenGL. The third value is the moving geoms' pixels (H, W) bool. With shadows or multisampling on, or before
        the first reset, it is one render and the moving pixels are not known (None). The composite copies only the
        moving pixels (a few thousand of 77k at 320x240) into a copy of the background, in OpenGL's row order, and
        flips once at the end. ``coarse``: as in ``_renderer``."""
        c = self.config
        if c.shadows or c.multisample or self._backgrounds is None:
            rgb, raw = self._render_pass(width, height, None, coarse)
            return np.ascontiguousarray(rgb[::-1]), raw[::-1], None
        m, i = self.model, self._cam_id
        key = (width, height, coarse, *m.cam_resolution[i], *m.cam_intrinsic[i])
        background = self._backgrounds.get(key)
        if background is None:
            background = self._backgrounds[key] = self._render_pass(width, height, self._static_only, coarse)
        rgb, raw = self._render_pass(width, height, self._moving_only, coarse)
        nearer = raw > background[1]
        moving = np.flatnonzero(nearer)
        out_rgb, out_raw = background[0].copy(), background[1].copy()
        out_rgb.reshape(-1, 3)[moving] = rgb.reshape(-1, 3)[moving]
        out_raw.reshape(-1)[moving] = raw.reshape(-1)[moving]
        return np.ascontiguousarray(out_rgb[::-1]), out_raw[::-1], nearer[::-1]

    def _render_pass(self, width: int, height: int, option: mujoco.MjvOption | None, coarse: bool = False
                     ) -> tuple[np.ndarray, np.ndarray]:
        """One render of the geoms ``option`` shows (None: MuJoCo's defaults): colour (H, W, 3) uint8 and raw depth
        buffer (H, W) float32 from one read of the framebuffer, in OpenGL's row order (bottom row first)."""
        r = self._renderer(width, height, depth=False, coarse=coarse)
        r.update_scene(self.data, camera=self._cam_id, scene_option=option)
        rgb = np.empty((height, width, 3), np.uint8)
        raw = np.empty((height, width), np.float32)
        try:
            if r._gl_context:
                r._gl_context.make_current()
            mujoco.mjr_render(r._rect, r._scene, r._mjr_context)
            mujoco.mjr_readPixels(rgb, raw, r._rect, r._mjr_context)
        except AttributeError as exc:
            raise RuntimeError(f"this mujoco ({mujoco.__version__}) has no Renderer._rect/_scene/_mjr_context/"
                               f"_gl_context") from exc
        return rgb, raw

    def block_states(self) -> list[BlockState]:
        """Ground-truth poses of the layout's blocks (success checks and tests only)."""
        out = []
        for k, (b, i) in enumerate(zip(self._layout.blocks, self._active, strict=True)):
            body = self._slot_bodies[i]
            pos = self.data.xpos[body] * 1000.0
            quat = self.data.xquat[body].copy()
            w, x, y, z = quat
            yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
            v = self._slot_vadr[i]
            out.append(BlockState(k, b, pos.copy(), quat, yaw, self.data.qvel[v:v + 3] * 1000.0))
        return out

    @property
    def layout(self) -> Layout:
        return self._layout

    def close(self) -> None:
        for r in (*self._renderers.values(), *self._depth_renderers.values()):
            r.close()
        self._renderers.clear()
        self._depth_renderers.clear()

    def __enter__(self) -> SimWorld:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _metric_depth(buffer: np.ndarray, model: mujoco.MjModel, orthographic: bool) -> np.ndarray:
    """MuJoCo's depth buffer (reversed z, [0, 1]) as distance along the optical axis (m, float32), as
    ``mujoco.Renderer`` converts it in depth mode."""
    near = np.float32(model.vis.map.znear * model.stat.extent)
    far = np.float32(model.vis.map.zfar * model.stat.extent)
    z = buffer.astype(np.float64)
    if orthographic:
        return (far - z * (far - near)).astype(np.float32)
    c = np.float32(-0.5) * (-(far + near) / (far - near)) - np.float32(0.5)
    d = np.float32(-0.5) * (-(np.float32(2) * far * near) / (far - near))
    return (d / (z + c)).astype(np.float32)


def _depth_edges(z: np.ndarray, jump: float) -> np.ndarray:
    """Flat indices of the pixels of depth ``z`` (H, W) mm that differ from a 4-neighbour by more than ``jump`` mm."""
    edge = np.zeros(z.shape, bool)
    dx = z[:, 1:] - z[:, :-1]
    np.abs(dx, out=dx)
    dx = dx > jump
    edge[:, 1:] |= dx
    edge[:, :-1] |= dx
    dy = z[1:] - z[:-1]
    np.abs(dy, out=dy)
    dy = dy > jump
    edge[1:] |= dy
    edge[:-1] |= dy
    return np.flatnonzero(edge)


def depth_to_uint16(z_mm: np.ndarray, model: DepthNoise, rng: np.random.Generator | None) -> np.ndarray:
    """Apply the depth sensor model to true depth (mm): noise growing with z^2, dropouts on depth edges and at
    random, out-of-range returns zeroed, rounded to uint16 mm. ``rng=None`` gives the noiseless depth. (On one
    float32 copy with two full-frame temporaries, the Gaussian and its scale; the dropouts are drawn only where they
    can fall, the edge pixels and a binomial count of random ones: the same distribution as two uniform draws per
    pixel, at a fraction of the cost.)"""
    z = np.array(z_mm, dtype=np.float32)  # mm: float32 resolves 0.001 mm at 9 m, far below the 1 mm rounding
    valid = (z >= model.min_range) & (z <= model.max_range)
    if rng is not None:
        edges = _depth_edges(z, model.edge_jump)  # on the true depth, before the noise
        noise = rng.standard_normal(z.shape, dtype=np.float32)
        scale = np.multiply(z, z)
        scale *= np.float32(model.noise_at_1m / 1e6)  # sigma(z) = noise_at_1m (z / 1000 mm)^2
        scale *= noise
        z += scale
        flat = valid.reshape(-1)
        flat[edges[rng.random(edges.size) < model.edge_dropout]] = False
        n = flat.size  # each pixel drops with probability random_dropout: a binomial count of distinct picks
        flat[rng.choice(n, size=rng.binomial(n, model.random_dropout), replace=False)] = False
    np.rint(z, out=z)
    z[~valid] = 0.0
    np.clip(z, 0.0, 65535.0, out=z)
    return z.astype(np.uint16)
