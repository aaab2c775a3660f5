"""Run a stock LeRobot entry point against the fake servo chain's pty and a fake L515:
``python run_stock.py lerobot_rollout --robot.type=rx200_follower ...``. What differs from the installed command:
the status timeout (500 ms: the fake's thread may be late on a busy box) and the camera driver (fake_realsense,
a grey board 1 m away)."""

import importlib
import sys

import numpy as np
from fake_realsense import FakeL515, FakeRS
from lerobot.motors import SerialMotorsBus

from rx200_learn.cameras.l515 import camera_realsense  # LeRobot's, imported where pyrealsense2 cannot load too

SerialMotorsBus.default_timeout = 500
colour = np.full((720, 1280, 3), 128, np.uint8)
depth_mm = np.full((720, 1280), 1000.0, np.float32)
camera_realsense.rs = FakeRS(FakeL515(colour, depth_mm, 900.0, 900.0, 640.0, 360.0))
importlib.import_module(f"lerobot.scripts.{sys.argv.pop(1)}").main()
