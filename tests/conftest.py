"""Test-wide settings: offline, headless, no state written outside tmp dirs."""

import os

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("MUJOCO_GL", "egl")

import rx200_learn.vision.tags  # noqa: E402, F401  (replaces pupil_apriltags' use-after-free destructor)
