"""A planar calibration checkerboard seen by the overhead camera, for intrinsic calibration in simulation.

A standalone MJCF (no arm, no workspace): the overhead camera (``mjcf.camera_xml``), a headlight and one
directional light (no shadows), and the checkerboard as a thin textured box on a mocap body whose +z face is the
pattern plane (board frame: origin at the pattern centre, x along the long side, z out of the printed face).
MuJoCo renders an ideal pinhole camera, so the true lens distortion of these views is zero, unless a
``RealismProfile`` is given: then each view is rendered wide enough, warped through the profile's lens and degraded
like the workspace camera's frames (rx200_learn.sim.camera_realism). mm and rad in the API; metres only in the MJCF.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import cv2
import mujoco
import numpy as np

from rx200_learn.schema import CAMERA
from rx200_learn.sim import camera_realism, mjcf
from rx200_learn.sim.camera_realism import RealismProfile
from rx200_learn.vision.camera import CameraModel, load_camera


@dataclass(frozen=True)
class Checkerboard:
    """A printed checkerboard: squares (columns, rows), square edge, white margin around the squares and board
    thickness (mm); the texture has ``texture_px_per_mm`` texels per mm (square edges fall on texel edges)."""

    squares: tuple[int, int] = (10, 7)
    square_mm: float = 25.0
    margin_mm: float = 25.0
    thickness_mm: float = 3.0
    texture_px_per_mm: float = 4.0

    def __post_init__(self):
        if min(self.squares) < 3:
            raise ValueError(f"a checkerboard needs at least 3 x 3 squares, got {self.squares}")
        if not (self.square_mm > 0 and self.margin_mm >= 0 and self.thickness_mm > 0):
            raise ValueError("square_mm and thickness_mm must be positive and margin_mm non-negative")

    @property
    def pattern(self) -> tuple[int, int]:
        """Inner corners (columns, rows): OpenCV's ``patternSize``."""
        return self.squares[0] - 1, self.squares[1] - 1

    @property
    def size_mm(self) -> tuple[float, float]:
        """Outer size of the board including the margin (mm)."""
        return (self.squares[0] * self.square_mm + 2 * self.margin_mm,
                self.squares[1] * self.square_mm + 2 * self.margin_mm)

    def inner_corners(self) -> np.ndarray:
        """(N, 3) inner corners in the board frame (mm, z = 0), row by row from (-x, -y)."""
        nx, ny = self.pattern
        i, j = np.meshgrid(np.arange(nx), np.arange(ny))
        x = (i.ravel() - (nx - 1) / 2) * self.square_mm
        y = (j.ravel() - (ny - 1) / 2) * self.square_mm
        return np.stack([x, y, np.zeros_like(x)], -1)

    def outline(self, margin_fraction: float = 1.0) -> np.ndarray:
        """(4, 3) corners of the squares' outer edge grown by ``margin_fraction`` of the margin (mm)."""
        hx = self.squares[0] * self.square_mm / 2 + margin_fraction * self.margin_mm
        hy = self.squares[1] * self.square_mm / 2 + margin_fraction * self.margin_mm
        return np.array([[-hx, -hy, 0], [hx, -hy, 0], [hx, hy, 0], [-hx, hy, 0]], float)

    def texture(self) -> np.ndarray:
        """(H, W, 3) uint8 RGB image of the printed face; row 0 is the +y edge, column 0 the -x edge."""
        s = self.texture_px_per_mm
        sq, mg = round(self.square_mm * s), round(self.margin_mm * s)
        nx, ny = self.squares
        r, c = np.mgrid[0:ny * sq, 0:nx * sq]
        black = ((r // sq) + (c // sq)) % 2 == 0
        img = np.full((ny * sq + 2 * mg, nx * sq + 2 * mg), 255, np.uint8)
        img[mg:mg + ny * sq, mg:mg + nx * sq][black] = 0
        return np.repeat(img[..., None], 3, axis=2)


def checkerboard_xml(board: Checkerboard, camera: CameraModel, multisample: int = 4) -> str:
    """The standalone scene: camera, lights (no shadows) and the board on a mocap body (texture 'checker.png')."""
    k = camera.intrinsics
    hx, hy = (v / 2 for v in board.size_mm)
    t = board.thickness_mm
    axis = camera.camera_to_world[:3, 2]  # the optical axis in the world
    return f"""<mujoco model="rx200 checkerboard calibration">
  <visual>
    <global offwidth="{k.width}" offheight="{k.height}"/>
    <quality shadowsize="0" offsamples="{int(multisample)}"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.35 0.35 0.35" specular="0 0 0"/>
    <map znear="0.01" zfar="20"/>
  </visual>
  <asset>
    <texture name="checker" type="2d" file="checker.png"/>
    <material name="checker" texture="checker" texrepeat="1 1" texuniform="false" specular="0" shininess="0"
              reflectance="0"/>
  </asset>
  <worldbody>
    <light name="key" pos="{mjcf._m(camera.position)}" dir="{mjcf._f(axis)}" directional="true"
           diffuse="0.25 0.25 0.25" specular="0 0 0" castshadow="false"/>
    {mjcf.camera_xml(camera, CAMERA)}
    <body name="checkerboard" mocap="true" pos="0 0 0">
      <geom name="checkerboard" type="box" material="checker" size="{mjcf._m([hx, hy, t / 2])}"
            pos="{mjcf._m([0, 0, -t / 2])}" contype="0" conaffinity="0"/>
    </body>
  </worldbody>
</mujoco>
"""


def _axis_angle(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rotation matrix of ``angle`` rad about a unit ``axis`` (Rodrigues)."""
    R, _ = cv2.Rodrigues(np.asarray(axis, float) * angle)
    return R


class CheckerboardScene:
    """Renders the checkerboard at given poses through the overhead camera (at ``width`` x ``height``); with
    ``realism``, through that profile's lens and sensor (noise drawn from ``rng``)."""

    def __init__(self, board: Checkerboard | None = None, camera: CameraModel | None = None,
                 width: int = 1280, height: int = 720, multisample: int = 4,
                 realism: RealismProfile | None = None, rng: np.random.Generator | None = None):
        self.board = board or Checkerboard()
        cam = camera or load_camera()
        self.camera = cam.at_resolution(width, height)
        self.realism = realism
        self._rng = rng if rng is not None else np.random.default_rng(0)
        render_camera = self.camera
        if realism is not None:
            self.camera = replace(self.camera, distortion=realism.distortion)
            self._maps = camera_realism.lens_maps(self.camera.intrinsics, realism)
            self._draw = realism.draw_episode(self._rng)
            render_camera = replace(self.camera, intrinsics=self._maps.render, distortion=(0.0,) * 5)
        ok, png = cv2.imencode(".png", self.board.texture())
        if not ok:
            raise RuntimeError("could not encode the checkerboard texture")
        xml = checkerboard_xml(self.board, render_camera, multisample)
        self.model = mujoco.MjModel.from_xml_string(xml, {"checker.png": png.tobytes()})
        self.data = mujoco.MjData(self.model)
        self._mocap = self.model.body("checkerboard").mocapid[0]
        self._renderer = mujoco.Renderer(self.model, height=height, width=width)

    def close(self) -> None:
        self._renderer.close()

    def __enter__(self) -> CheckerboardScene:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def corners_px(self, board_to_world: np.ndarray) -> np.ndarray:
        """(N, 2) true pixel positions of the inner corners (OpenCV convention) at a board pose (4, 4) mm."""
        T = np.asarray(board_to_world, float)
        pts = self.board.inner_corners() @ T[:3, :3].T + T[:3, 3]
        return self.camera.project(pts)[0]

    def visible(self, board_to_world: np.ndarray, border_px: float = 10.0, max_view_deg: float = 75.0) -> bool:
        """Whether the whole board (squares and half the margin) is in the image ``border_px`` inside its edge,
        in front of the camera, with its printed face toward it (viewing angle < ``max_view_deg``)."""
        T = np.asarray(board_to_world, float)
        pts = self.board.outline(0.5) @ T[:3, :3].T + T[:3, 3]
        uv, z = self.camera.project(pts)
        k = self.camera.intrinsics
        if np.any(z < 100.0):
            return False
        if np.any(uv < border_px) or np.any(uv[:, 0] > k.width - 1 - border_px) \
                or np.any(uv[:, 1] > k.height - 1 - border_px):
            return False
        to_camera = self.camera.position - T[:3, 3]
        cos_view = T[:3, 2] @ to_camera / np.linalg.norm(to_camera)
        return bool(cos_view > math.cos(math.radians(max_view_deg)))

    def sample_pose(self, rng: np.random.Generator, distance_mm: tuple[float, float] = (400.0, 1000.0),
                    max_tilt_deg: float = 45.0, border_px: float = 10.0, max_tries: int = 2000) -> np.ndarray:
        """A random board pose (4, 4) board -> world, mm, with the whole board in view: centre at a depth in
        ``distance_mm`` along the optical axis, any in-plane rotation, tilted up to ``max_tilt_deg`` from facing
        the camera about a random in-plane axis."""
        k = self.camera.intrinsics
        for _ in range(max_tries):
            d = rng.uniform(*distance_mm)
            u, v = rng.uniform(0.15, 0.85) * k.width, rng.uniform(0.15, 0.85) * k.height
            centre = np.array([(u - k.cx) / k.fx * d, (v - k.cy) / k.fy * d, d])
            yaw = rng.uniform(-math.pi, math.pi)
            phi = rng.uniform(-math.pi, math.pi)
            tilt = math.radians(rng.uniform(0.0, max_tilt_deg))
            R = (np.diag([1.0, -1.0, -1.0])  # facing the camera: board z toward it, board y up the image
                 @ _axis_angle(np.array([math.cos(phi), math.sin(phi), 0.0]), tilt)
                 @ _axis_angle(np.array([0.0, 0.0, 1.0]), yaw))
            T_cam = np.eye(4)
            T_cam[:3, :3], T_cam[:3, 3] = R, centre
            T = self.camera.camera_to_world @ T_cam
            if self.visible(T, border_px):
                return T
        raise RuntimeError(f"no board pose with the whole board in view after {max_tries} tries; widen "
                           f"distance_mm {distance_mm} or use a smaller board")

    def render(self, board_to_world: np.ndarray) -> np.ndarray:
        """(H, W, 3) uint8 RGB image with the board at a pose (4, 4) board -> world, mm."""
        T = np.asarray(board_to_world, float)
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, np.ascontiguousarray(T[:3, :3]).ravel())
        self.data.mocap_pos[self._mocap] = T[:3, 3] / 1000.0
        self.data.mocap_quat[self._mocap] = quat
        mujoco.mj_forward(self.model, self.data)  # kinematics and camera poses (mj_camlight)
        self._renderer.update_scene(self.data, camera=CAMERA)
        rgb = self._renderer.render()
        if self.realism is None:
            return rgb
        rgb = camera_realism.warp_colour(rgb, self._maps)
        return camera_realism.degrade_colour(rgb, self.realism, self._draw, self._rng, self._maps.radius2)


def render_checkerboard_views(n: int, rng: np.random.Generator, width: int = 1280, height: int = 720, *,
                              board: Checkerboard | None = None, camera: CameraModel | None = None,
                              realism: RealismProfile | None = None) -> list[np.ndarray]:
    """``n`` RGB (H, W, 3) uint8 views of the checkerboard (default 10 x 7 squares of 25 mm, 9 x 6 inner
    corners) at random poses, each showing the whole board: 0.4-1.0 m from the camera, tilted up to 45 deg.
    The camera defaults to rx200_learn/configs/scene/camera.yaml; its true distortion is zero, or ``realism``'s
    (whose sensor effects then apply too, their noise drawn from the same ``rng``)."""
    if n < 0:
        raise ValueError(f"n must be >= 0, got {n}")
    with CheckerboardScene(board, camera, width, height, realism=realism, rng=rng) as scene:
        return [scene.render(scene.sample_pose(rng)) for _ in range(n)]
