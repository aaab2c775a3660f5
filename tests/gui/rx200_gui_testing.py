"""Helpers of the control-panel tests: the panel config, a JSON client, Chromium discovery / install, screenshots."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import time
import urllib.error
import urllib.request
from pathlib import Path

import pytest

from rx200_learn.gui.controller import GuiConfig

ROOT = Path(__file__).resolve().parents[2]
ARTIFACTS = ROOT / "outputs" / "gui_test_artifacts"  # screenshots, kept for people to look at
CHROMIUM_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync"]
APT_TIMEOUT_S = 600


def panel_config(tmp: Path, **kw) -> GuiConfig:
    """A panel on 640x360 frames, the sim at up to 4x real time, writing under ``tmp``."""
    base = {"port": 0, "camera_width": 640, "camera_height": 360, "speed": 4.0, "fps": 10.0, "output_dir": str(tmp),
            "task": "click_to_grab", "level": 2, "seed": 0}
    base.update(kw)
    return GuiConfig(**base)


class Client:
    """JSON over HTTP to a panel: ``get(path)``, ``post(path, body)`` -> (status, dict)."""

    def __init__(self, url: str):
        self.url = url

    def _do(self, req) -> tuple[int, dict]:
        try:
            with urllib.request.urlopen(req, timeout=60) as r:
                return r.status, json.loads(r.read())
        except urllib.error.HTTPError as e:
            return e.code, json.loads(e.read())

    def get(self, path: str) -> tuple[int, dict]:
        return self._do(urllib.request.Request(self.url + path))

    def raw(self, path: str) -> tuple[int, str, bytes]:
        try:
            with urllib.request.urlopen(self.url + path, timeout=60) as r:
                return r.status, r.headers["Content-Type"], r.read()
        except urllib.error.HTTPError as e:
            return e.code, e.headers["Content-Type"], e.read()

    def post(self, path: str, body: dict | None = None, data: bytes | None = None) -> tuple[int, dict]:
        payload = data if data is not None else json.dumps(body or {}).encode()
        return self._do(urllib.request.Request(self.url + path, payload, {"Content-Type": "application/json"}))

    def state(self) -> dict:
        status, s = self.get("/api/state")
        assert status == 200, s
        return s

    def wait(self, pred, timeout: float = 60.0, what: str = "condition") -> dict:
        """Poll the state until ``pred(state)``; fail with the last state's log otherwise."""
        t_end = time.monotonic() + timeout
        while True:
            s = self.state()
            if pred(s):
                return s
            if time.monotonic() > t_end:
                pytest.fail(f"timed out after {timeout:.0f} s waiting for {what}; log: {s['log'][-5:]}")
            time.sleep(0.1)

    def wait_idle(self, timeout: float = 60.0) -> dict:
        return self.wait(lambda s: s["busy"] is None, timeout, "the arm to be idle")


def find_chromium() -> str | None:
    for p in (os.environ.get("RX200_CHROMIUM"), "/usr/bin/chromium", shutil.which("chromium"),
              shutil.which("chromium-browser")):
        if p and Path(p).exists():
            return p
    return None


def install_chromium() -> str:
    """apt-get install chromium (root only), once; returns '' or why it could not."""
    if os.name != "posix" or os.geteuid() != 0:
        return "not root, so apt-get cannot install it; run: sudo apt-get install -y chromium"
    if not shutil.which("apt-get"):
        return "no apt-get on this machine; install Chromium and set RX200_CHROMIUM=/path/to/chromium"
    env = {**os.environ, "DEBIAN_FRONTEND": "noninteractive"}
    try:
        for cmd in (["apt-get", "update", "-qq"], ["apt-get", "install", "-y", "-qq", "chromium"]):
            subprocess.run(cmd, check=True, capture_output=True, timeout=APT_TIMEOUT_S, env=env)
    except (subprocess.CalledProcessError, subprocess.TimeoutExpired) as exc:
        out = getattr(exc, "stderr", b"") or b""
        return f"apt-get install chromium failed: {exc}; {out.decode(errors='replace')[-300:]}"
    return ""


def save_screenshot(page, artifacts: Path, name: str) -> Path:
    path = artifacts / name
    page.screenshot(path=str(path), full_page=True)
    try:
        ARTIFACTS.mkdir(parents=True, exist_ok=True)
        shutil.copy(path, ARTIFACTS / name)
    except OSError:
        pass  # a read-only checkout still has the tmp copy
    return path


class _FakeBus:
    """The follower's bus as the panel uses it (torque_off, hold, torque_on), recording the calls."""

    def __init__(self, env):
        self.env, self.calls = env, []

    def torque_off(self) -> None:
        self.calls.append("torque_off")

    def hold(self):
        self.calls.append("hold")
        return self.env.unwrapped.world.joint_positions()

    def torque_on(self) -> None:
        self.calls.append("torque_on")


class FakeRealArm:
    """A stand-in for rx200_learn.hardware.backend.RealArmBackend with its gym-like interface (reset, step, close,
    ``robot.model``, ``robot.arm`` torque calls, ``camera.intrinsics``), driven by the sim (the click_to_grab env
    with depth), so the panel's real-arm path runs here without an arm."""

    instances: list = []

    def __init__(self, obs_width: int, obs_height: int, fps: int, include_depth: bool, **kw):
        from types import SimpleNamespace

        import gymnasium as gym

        import rx200_learn  # noqa: F401

        self.env = gym.make("rx200_learn/ClickToGrab-v0", level=1, obs_width=obs_width, obs_height=obs_height,
                            control_hz=float(fps), include_depth=include_depth)
        w = self.env.unwrapped.world
        self.robot = SimpleNamespace(model=w.robot, arm=_FakeBus(self.env))
        self.camera = SimpleNamespace(intrinsics=w.camera.intrinsics.scaled(obs_width, obs_height))
        from scripted_experts.perception import SimCamera

        self.camera_source, self.fps = SimCamera(w), float(fps)  # what the real-arm expert looks through
        self.kwargs = kw
        self.actions = 0
        self.closed = False
        FakeRealArm.instances.append(self)

    def reset(self, seed=None, options=None):
        return self.env.reset(seed=0 if seed is None else seed, options=options)

    def step(self, action):
        self.actions += 1
        return self.env.step(action)

    def close(self) -> None:
        self.closed = True
        self.env.close()
